// Native laws, trajectories and the differentiator as FMI 2.0 co-simulation units over
// pinocchio: the same equations and variables as their Python Blocks (controllers/), selected by
// resources/unit.txt (written by fmus/native.py from the declaration; robot.hpp `Layout`)
// and, for laws, resources/model.txt: the robot as the controller believes it (the format of
// plant.cpp's). Every variable (Real or Integer) lives in one array indexed by value reference.
// Outputs are computed on demand from the inputs last set (direct feedthrough); doStep advances
// the state x. The FMI 2.0 functions: fmi2.hpp, the adapter both native libraries share.
// The unit and the other source files: unit.hpp.
#include "fmi2.hpp"
#include "unit.hpp"

namespace mocosim::native {

bool load_model(Unit& u, const std::string& dir) {
    mocosim::Robot r;
    if (!mocosim::load_robot(dir, r) || r.n != u.n) return false;
    u.model = r.model;
    u.Fv = r.Fv; u.Fc = r.Fc; u.Foff = r.Foff;
    u.ee = r.ee;
    u.data = new pinocchio::Data(u.model);
    u.has_model = true;
    return true;
}

bool Unit::load(const std::string& dir) {
    Unit& u = *this;
    mocosim::Layout L;
    if (!mocosim::load_layout(dir, L)) return false;
    auto k = kinds().find(L.kind);
    if (k == kinds().end() || k->second == RIGID) return false;
    u.kind = k->second;
    u.n = L.n;
    if (!declared_slots(u.kind, L, u.slot, u.size)) return false;  // unit.txt's variables: the declaration's
    u.first_output = L.first_output;
    if (!L.bound.empty()) u.a = Eigen::Map<Vec>(L.bound.data(), u.n);
    u.v.assign(L.size, 0.0);
    std::copy(L.start.begin(), L.start.end(), u.v.begin());
    // the state: chi_hat (+ Craig's dq_prev, filtered ddq, has-previous flag), the differentiator's, an integral
    int nc = n_chi(u.kind, u.n);
    int nx = u.kind == ADAPTIVE_COMPUTED_TORQUE ? nc + 2 * u.n + 1 : is_adaptive(u.kind) ? nc
             : u.kind == DIFFERENTIATOR ? 2 * u.n + 2 : u.kind == TASK_PID ? 6 : u.n;
    u.x = Vec::Zero(nx);
    u.w = Vec::Zero(u.n);
    u.tau = Vec::Zero(u.n);
    if (!is_law(u.kind) && u.kind != TASK_QUINTIC) return true;
    if (!load_model(u, dir)) return false;  // the laws' and the IK's robot
    if (is_adaptive(u.kind)) u.chi_b = belief_chi(u);
    return true;
}

// the state the parameters give at the start (chi_hat(0), the warm start, a zero integral): set at
// fmi2ExitInitializationMode, and before each output read in Initialization Mode, so the outputs
// read there are those of the initial state (FMI 2.0 section 4.2.4)
void initial_state(Unit& u) {
    if (is_adaptive(u.kind)) adaptive_initial_state(u);
    else if (u.kind == TASK_QUINTIC) {  // the warm start of the first solve, and the line's start
        u.x = u.vec(Var::q_start);
        u.X0 = pose_vector(u, u.x);
    } else u.x.setZero();
}

void refresh(Unit& u) {
    if (u.fresh) return;
    if (!u.initialised) initial_state(u);
    if (is_law(u.kind)) law_output(u);
    else if (is_trajectory(u.kind)) trajectory_output(u);
    else u.vec(Var::dq) = differentiator_estimate(u);
    u.fresh = true;
}

void Unit::exit_initialization() {
    initial_state(*this);  // the adapt mask of the parameters now set
    fresh = false;
}

double Unit::read(fmi2ValueReference vr) {
    if ((int)vr >= first_output) refresh(*this);
    return v[vr];
}

void Unit::step(double t_now, double h) {
    Unit* u = this;
    double t = t_now;
    if (u->kind == COMPUTED_TORQUE || u->kind == COMPUTED_TORQUE_POSITION || u->kind == COMPUTED_TORQUE_PREDICTIVE) {
        Map Ki = u->vec(Var::Ki);
        if ((Ki.array() != 0).any()) u->x += h * (u->vec(Var::q_d) - u->vec(Var::q));
    } else if (u->kind == PID) {  // the integral, frozen outside [e_int_min, e_int_max] and when saturating
        Map e_max = u->vec(Var::e_int_max), e_min = u->vec(Var::e_int_min), tau_max = u->vec(Var::tau_max);
        Gains g = gains(*u);
        const Vec &Kp = g.Kp, &Kd = g.Kd, &Ki = g.Ki;
        Map q = u->vec(Var::q), dq = u->vec(Var::dq);
        Map qd = u->vec(Var::q_d), dqd = u->vec(Var::dq_d);
        bool ff = *u->at(Var::feedforward) != 0;
        for (int i = 0; i < u->n; i++) {
            double e = qd[i] - q[i], de = dqd[i] - dq[i];
            double raw = Kp[i] * e + Kd[i] * (ff ? de : -dq[i]) + Ki[i] * u->x[i];
            double lim = tau_max[i] > 0 ? tau_max[i] : INFINITY;
            bool active = !(e_max[i] > 0 && std::fabs(e) > e_max[i]) && std::fabs(e) >= e_min[i];
            auto sign = [](double v) { return (v > 0) - (v < 0); };
            if (std::fabs(raw) > lim && sign(raw) == sign(e)) active = false;
            u->x[i] += h * (active ? e : 0.0);
        }
    } else if (u->kind == ADAPTIVE_COMPUTED_TORQUE) {
        craig_step(*u, h);
    } else if (u->kind == TASK_PID) {  // the integral of e_x (when any Ki is nonzero)
        if ((u->full(Var::Ki).array() != 0).any()) u->x += h * task_terms(*u, Vec(u->vec(Var::q)), Vec(u->vec(Var::dq))).e_x;
    } else if (is_adaptive(u->kind)) {
        adaptive_step(*u, h);
    } else if (u->kind == TASK_QUINTIC) {  // the warm start of the next solve: this instant's q_d
        u->x = task_quintic(*u, t).q;
    } else if (u->kind == DIFFERENTIATOR) {
        Vec y = differentiator_estimate(*u);
        int n = u->n;
        u->x.head(n) = u->vec(Var::q);
        u->x.segment(n, n) = y;
        u->x[2 * n] = h;
        u->x[2 * n + 1] = 1.0;
    } else if (u->kind == PADEN_PANJA_FILTERED) {  // de~/dt = -Lambda e~ + de
        Map L = u->vec(Var::Lambda);
        Vec de = u->vec(Var::dq_d) - u->vec(Var::dq);
        u->x += h * (-L.cwiseProduct(u->x) + de);
    }
    u->t = t + h;
    u->fresh = false;
}

}  // namespace mocosim::native

using namespace mocosim;
using namespace mocosim::native;

extern "C" {
// the native units of this build but the plant, comma-separated (declared.hpp `kinds`)
const char* mocosim_native_units() {
    static std::string names;
    if (names.empty())
        for (const auto& k : kinds())
            if (k.second != RIGID) names += (names.empty() ? "" : ",") + k.first;
    return names.c_str();
}
}

MOCOSIM_FMI2_UNIT(Unit)

#include "fmi3.hpp"  // the FMI 3.0 interface over the functions above
