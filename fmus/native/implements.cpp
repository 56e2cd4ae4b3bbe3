// What the native units' C++ code handles, unit by unit: every variable of its Python declaration
// (parameters, inputs, outputs; a law's payload_mass, payload_com, param_error and param_error_seed
// are its belief, baked into resources/model.txt by fmus/native.py). The compiler holds each list
// equal to the declaration (declared.hpp, generated from controllers/ by fmus/declared.py): a
// variable added to or renamed in a Python Block and not handled here fails the build, naming the
// unit. Compiled first and alone (no pinocchio: under a second), so that the build fails fast.
#include "declared.hpp"

namespace mocosim {

// a law's belief (Law.params: the model's payload and parameter error, handled in fmus/native.py)
#define BELIEF Var::payload_mass, Var::payload_com, Var::param_error, Var::param_error_seed

MOCOSIM_IMPLEMENTS(COMPUTED_TORQUE,
    BELIEF, Var::omega, Var::xi,
    Var::Ki, Var::q, Var::dq, Var::q_d, Var::dq_d, Var::ddq_d, Var::tau, Var::e, Var::de, Var::V, Var::w);
MOCOSIM_IMPLEMENTS(COMPUTED_TORQUE_POSITION,
    BELIEF, Var::omega, Var::xi,
    Var::Ki, Var::q, Var::dq, Var::q_d, Var::dq_d, Var::ddq_d, Var::tau, Var::e, Var::de, Var::V, Var::w);
MOCOSIM_IMPLEMENTS(COMPUTED_TORQUE_PREDICTIVE,
    BELIEF, Var::omega, Var::xi,
    Var::Ki, Var::q, Var::dq, Var::q_d, Var::dq_d, Var::ddq_d, Var::tau, Var::e, Var::de, Var::V, Var::w);
MOCOSIM_IMPLEMENTS(PD_GRAVITY,
    BELIEF, Var::Kp, Var::Kd,
    Var::gravity_at_desired, Var::omega, Var::q, Var::dq, Var::q_d, Var::dq_d, Var::ddq_d, Var::tau, Var::e,
    Var::de, Var::V);
MOCOSIM_IMPLEMENTS(PID,
    BELIEF, Var::omega, Var::Kp,
    Var::Kd, Var::Ki, Var::feedforward, Var::e_int_max, Var::e_int_min, Var::tau_max, Var::q, Var::dq,
    Var::q_d, Var::dq_d, Var::ddq_d, Var::tau, Var::e, Var::de, Var::integral, Var::Kp_used);
MOCOSIM_IMPLEMENTS(PADEN_PANJA,
    BELIEF, Var::Kp, Var::Kd,
    Var::friction_comp, Var::q, Var::dq, Var::q_d, Var::dq_d, Var::ddq_d, Var::tau, Var::e, Var::de, Var::V);
MOCOSIM_IMPLEMENTS(PADEN_PANJA_FILTERED,
    BELIEF, Var::Kp, Var::Kd,
    Var::friction_comp, Var::Lambda, Var::q, Var::dq, Var::q_d, Var::dq_d, Var::ddq_d, Var::tau, Var::e,
    Var::de, Var::V, Var::e_tilde);
MOCOSIM_IMPLEMENTS(PASSIVITY_REFERENCE_VELOCITY,
    BELIEF, Var::Kp, Var::Kd,
    Var::friction_comp, Var::Lambda, Var::q, Var::dq, Var::q_d, Var::dq_d, Var::ddq_d, Var::tau, Var::e,
    Var::de, Var::V, Var::e_r);
MOCOSIM_IMPLEMENTS(LYAPUNOV_WEN,
    BELIEF, Var::Kp, Var::Kd,
    Var::variant, Var::friction_comp, Var::q, Var::dq, Var::q_d, Var::dq_d, Var::ddq_d, Var::tau, Var::e,
    Var::de, Var::V);
MOCOSIM_IMPLEMENTS(ADAPTIVE_SLOTINE_LI,
    BELIEF, Var::gamma, Var::estimate0,
    Var::adapt, Var::Lambda, Var::Kd, Var::q, Var::dq, Var::q_d, Var::dq_d, Var::ddq_d, Var::tau, Var::e,
    Var::de, Var::e_r, Var::V, Var::chi_hat);
MOCOSIM_IMPLEMENTS(ADAPTIVE_SLOTINE_LI_KP,
    BELIEF, Var::gamma, Var::estimate0,
    Var::adapt, Var::Lambda, Var::Kd, Var::Kp, Var::q, Var::dq, Var::q_d, Var::dq_d, Var::ddq_d, Var::tau,
    Var::e, Var::de, Var::e_r, Var::V, Var::chi_hat);
MOCOSIM_IMPLEMENTS(ADAPTIVE_DESIRED_COMPENSATION,
    BELIEF, Var::gamma, Var::estimate0,
    Var::adapt, Var::Lambda, Var::Kd, Var::Kp, Var::Kn, Var::q, Var::dq, Var::q_d, Var::dq_d, Var::ddq_d,
    Var::tau, Var::e, Var::de, Var::e_r, Var::V, Var::chi_hat);
MOCOSIM_IMPLEMENTS(ADAPTIVE_COMPUTED_TORQUE,
    BELIEF, Var::gamma, Var::estimate0,
    Var::adapt, Var::omega, Var::xi, Var::T_acc, Var::acceleration, Var::q, Var::dq, Var::q_d, Var::dq_d,
    Var::ddq_d, Var::ddq, Var::tau, Var::e, Var::de, Var::e_r, Var::V, Var::chi_hat);
MOCOSIM_IMPLEMENTS(TASK_COMPUTED_TORQUE,
    BELIEF, Var::omega, Var::xi,
    Var::damping, Var::q_rest, Var::Kn, Var::Dn, Var::q, Var::dq, Var::X_d, Var::dX_d, Var::ddX_d, Var::tau,
    Var::e_x, Var::de_x, Var::V);
MOCOSIM_IMPLEMENTS(TASK_PID,
    BELIEF, Var::Kp, Var::Kd, Var::Ki,
    Var::Dq, Var::gravity, Var::q, Var::dq, Var::X_d, Var::dX_d, Var::ddX_d, Var::tau, Var::e_x, Var::de_x,
    Var::V);
MOCOSIM_IMPLEMENTS(CONSTANT,
    Var::q_goal, Var::q_d, Var::dq_d, Var::ddq_d);
MOCOSIM_IMPLEMENTS(QUINTIC,
    Var::q_start, Var::q_goal, Var::t_start, Var::T, Var::q_d, Var::dq_d, Var::ddq_d);
MOCOSIM_IMPLEMENTS(SINES,
    Var::q_offset, Var::amplitude, Var::omega, Var::phase, Var::q_d, Var::dq_d, Var::ddq_d);
MOCOSIM_IMPLEMENTS(TASK_QUINTIC,
    Var::q_start, Var::dp, Var::t_start, Var::T, Var::damping, Var::X_d, Var::dX_d, Var::ddX_d, Var::q_d,
    Var::dq_d, Var::ddq_d);
MOCOSIM_IMPLEMENTS(DIFFERENTIATOR,
    Var::T_f, Var::q, Var::dq);
MOCOSIM_IMPLEMENTS(RIGID,
    Var::q0, Var::dq0, Var::friction, Var::v_eps, Var::h_int, Var::input_mode, Var::N, Var::Ka, Var::KT,
    Var::tau_max, Var::encoder_resolution, Var::velocity_noise, Var::noise_seed, Var::payload_mass,
    Var::payload_com, Var::param_error, Var::param_error_seed, Var::tau, Var::u, Var::q, Var::dq,
    Var::tau_applied, Var::E, Var::U, Var::q_m, Var::dq_m, Var::ddq);

MOCOSIM_EVERY_UNIT_IMPLEMENTED();
#undef BELIEF

}  // namespace mocosim
