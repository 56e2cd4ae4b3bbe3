// The rigid plant of [14.1] + [14.4] as a native FMI 2.0 co-simulation unit over pinocchio.
// The same equations, integrator, sensors and variables as controllers/plant.py (RigidPlant): RK4
// with ceil(h / h_int) equal substeps, friction Fv dq + Fc s + Foff |s|, s = tanh(dq / v_eps) (or
// sign), torque = sat(tau) or sat(N Ka KT u), the encoder's rounding and the velocity noise's
// stream (robot.hpp `standard_normal`). The robot (joints, placements, inertias with the payload
// and parameter error applied, rotor inertia, friction, gravity) is read from resources/model.txt,
// the variables' value references from resources/unit.txt (both written by fmus/native.py from
// the Block declaration). The FMI 2.0 functions: fmi2.hpp, the adapter both native libraries share.
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/energy.hpp>

#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "fmi2.hpp"
#include "robot.hpp"

namespace {

struct Plant {
    pinocchio::Model model;
    pinocchio::Data* data = nullptr;
    int n = 0;
    Eigen::VectorXd Fv, Fc, Foff;
    std::vector<double> values;  // every variable (Real or Integer), by value reference (unit.txt)
    Eigen::VectorXd x;           // [q, dq]
    double t = 0.0;
    bool fresh = false;          // q, dq, tau_applied, q_m, dq_m are up to date
    bool energy_fresh = false;   // E, U are up to date (computed only when read)
    bool accel_fresh = false;    // ddq is up to date with x and the inputs (computed only when read)
    Eigen::VectorXd tau, t2, k1, k2, k3, k4, xs;  // work vectors, allocated once
    bool has_friction = false;                    // any of Fv, Fc, Foff nonzero
    bool initialised = false;                     // past fmi2ExitInitializationMode
    mocosim::Logger log;                          // the importer's logger
    // value references of the declaration's variables (controllers/plant.py RigidPlant)
    int off_q0, off_dq0, off_friction, off_veps, off_hint, off_mode, off_N, off_Ka, off_KT, off_taumax, off_res,
        off_sigma, off_seed, off_tau, off_u;
    int off_q, off_dq, off_tauapp, off_E, off_U, off_qm, off_dqm, off_ddq, first_output;
    double v(int off, int i = 0) const { return values[off + i]; }

    // the FMI 2.0 adapter's unit (fmi2.hpp)
    static constexpr const char* WHAT = "the plant";
    static constexpr const char* LOAD_ERROR = "resources/model.txt or resources/unit.txt is missing or not a rigid plant's";
    ~Plant() { delete data; }
    bool load(const std::string& dir);
    std::vector<double>& vars() { return values; }
    Eigen::VectorXd& state() { return x; }
    void exit_initialization();
    double read(fmi2ValueReference vr);
    void inputs_set();
    void step(double t, double h);
    void restored() { fresh = energy_fresh = accel_fresh = false; }
};

bool Plant::load(const std::string& dir) {
    Plant& p = *this;
    mocosim::Robot r;
    mocosim::Layout L;
    int slot[mocosim::N_VARS], size[mocosim::N_VARS];
    if (!mocosim::load_robot(dir, r) || !mocosim::load_layout(dir, L) || L.kind != "rigid" || L.n != r.n
        || !mocosim::declared_slots(mocosim::RIGID, L, slot, size)) return false;  // the declaration's variables
    int n = p.n = r.n;
    p.model = r.model;
    p.Fv = r.Fv; p.Fc = r.Fc; p.Foff = r.Foff;
    p.has_friction = (p.Fv.array() != 0).any() || (p.Fc.array() != 0).any() || (p.Foff.array() != 0).any();
    p.data = new pinocchio::Data(p.model);
    p.off_q0 = L.at(mocosim::Var::q0); p.off_dq0 = L.at(mocosim::Var::dq0); p.off_friction = L.at(mocosim::Var::friction); p.off_veps = L.at(mocosim::Var::v_eps);
    p.off_hint = L.at(mocosim::Var::h_int); p.off_mode = L.at(mocosim::Var::input_mode); p.off_N = L.at(mocosim::Var::N); p.off_Ka = L.at(mocosim::Var::Ka);
    p.off_KT = L.at(mocosim::Var::KT); p.off_taumax = L.at(mocosim::Var::tau_max); p.off_res = L.at(mocosim::Var::encoder_resolution);
    p.off_sigma = L.at(mocosim::Var::velocity_noise); p.off_seed = L.at(mocosim::Var::noise_seed); p.off_tau = L.at(mocosim::Var::tau); p.off_u = L.at(mocosim::Var::u);
    p.off_q = L.at(mocosim::Var::q); p.off_dq = L.at(mocosim::Var::dq); p.off_tauapp = L.at(mocosim::Var::tau_applied); p.off_E = L.at(mocosim::Var::E);
    p.off_U = L.at(mocosim::Var::U); p.off_qm = L.at(mocosim::Var::q_m); p.off_dqm = L.at(mocosim::Var::dq_m); p.off_ddq = L.at(mocosim::Var::ddq);
    p.first_output = L.first_output;
    p.values.assign(L.size, 0.0);
    std::copy(L.start.begin(), L.start.end(), p.values.begin());
    p.x = Eigen::VectorXd::Zero(2 * n);
    p.tau = p.t2 = Eigen::VectorXd::Zero(n);
    p.k1 = p.k2 = p.k3 = p.k4 = p.xs = Eigen::VectorXd::Zero(2 * n);
    return true;
}

void applied(const Plant& p, Eigen::VectorXd& tau) {
    bool amplifier = p.v(p.off_mode) != 0;
    for (int i = 0; i < p.n; i++) {
        double raw = amplifier ? p.v(p.off_N, i) * p.v(p.off_Ka, i) * p.v(p.off_KT, i) * p.v(p.off_u, i)
                               : p.v(p.off_tau, i);
        double lim = p.v(p.off_taumax, i) > 0 ? p.v(p.off_taumax, i) : INFINITY;
        tau[i] = std::min(std::max(raw, -lim), lim);
    }
}

// dx = f(x, tau) = [dq, aba(q, dq, tau - friction)] into `out`
void f(Plant& p, const Eigen::VectorXd& x, const Eigen::VectorXd& tau, Eigen::VectorXd& out) {
    int n = p.n;
    p.t2 = tau;
    if (p.v(p.off_friction) != 0 && p.has_friction) {  // (tanh costs: skipped for a robot without friction)
        double veps = p.v(p.off_veps);
        for (int i = 0; i < n; i++) {
            double dq = x[n + i];
            double s = veps > 0 ? std::tanh(dq / veps) : (dq > 0) - (dq < 0);
            p.t2[i] -= p.Fv[i] * dq + p.Fc[i] * s + p.Foff[i] * std::fabs(s);
        }
    }
    pinocchio::aba(p.model, *p.data, mocosim::CRef(x.head(n)), mocosim::CRef(x.tail(n)), mocosim::CRef(p.t2));
    out.head(n) = x.tail(n);
    out.tail(n) = p.data->ddq;
}

// the state [q0, dq0] the start values give: in Initialization Mode the outputs are those of the
// initial state (FMI 2.0 section 4.2.4), recomputed from the start values last set
void start_state(Plant& p) {
    if (p.initialised) return;
    for (int i = 0; i < p.n; i++) { p.x[i] = p.v(p.off_q0, i); p.x[p.n + i] = p.v(p.off_dq0, i); }
}

void refresh(Plant& p) {
    if (p.fresh) return;
    start_state(p);
    int n = p.n;
    applied(p, p.tau);
    bool noisy = false;
    for (int i = 0; i < n; i++) noisy = noisy || p.v(p.off_sigma, i) > 0;
    int64_t t_ns = noisy ? std::llround(p.t * 1e9) : 0;
    for (int i = 0; i < n; i++) {
        double q = p.x[i], dq = p.x[n + i], res = p.v(p.off_res, i);
        p.values[p.off_q + i] = q;
        p.values[p.off_qm + i] = res > 0 ? std::nearbyint(q / res) * res : q;  // the encoder (round half to even)
        p.values[p.off_dq + i] = dq;
        p.values[p.off_dqm + i] = noisy ? dq + p.v(p.off_sigma, i) *
            mocosim::standard_normal((uint64_t)(int64_t)p.v(p.off_seed), t_ns, i) : dq;
        p.values[p.off_tauapp + i] = p.tau[i];
    }
    p.fresh = true;
}

void refresh_energy(Plant& p) {
    if (p.energy_fresh) return;
    start_state(p);
    int n = p.n;
    pinocchio::crba(p.model, *p.data, mocosim::CRef(p.x.head(n)));
    p.data->M.triangularView<Eigen::StrictlyLower>() = p.data->M.transpose().triangularView<Eigen::StrictlyLower>();
    p.values[p.off_E] = 0.5 * p.x.tail(n).dot(p.data->M * p.x.tail(n));
    p.values[p.off_U] = pinocchio::computePotentialEnergy(p.model, *p.data, mocosim::CRef(p.x.head(n)));
    p.energy_fresh = true;
}

// ddq = aba(q, dq, Gamma - friction) under the torque the inputs command now
void refresh_accel(Plant& p) {
    if (p.accel_fresh) return;
    refresh(p);
    f(p, p.x, p.tau, p.k1);
    for (int i = 0; i < p.n; i++) p.values[p.off_ddq + i] = p.k1[p.n + i];
    p.accel_fresh = true;
}

void Plant::exit_initialization() {
    start_state(*this);
    fresh = energy_fresh = accel_fresh = false;
}

double Plant::read(fmi2ValueReference vr) {
    refresh(*this);
    if ((int)vr == off_E || (int)vr == off_U) refresh_energy(*this);
    if ((int)vr >= off_ddq && (int)vr < off_ddq + n) refresh_accel(*this);
    return values[vr];
}

void Plant::inputs_set() {
    fresh = accel_fresh = false;
    if (!initialised) energy_fresh = false;  // q0, dq0 set in Initialization Mode move E and U
}

void Plant::step(double t_now, double h) {
    applied(*this, tau);
    int m = std::max(1, (int)std::ceil(h / v(off_hint) - 1e-9));
    double dt = h / m;
    for (int i = 0; i < m; i++) {  // RK4, torque held over the step
        f(*this, x, tau, k1);
        xs = x + 0.5 * dt * k1;
        f(*this, xs, tau, k2);
        xs = x + 0.5 * dt * k2;
        f(*this, xs, tau, k3);
        xs = x + dt * k3;
        f(*this, xs, tau, k4);
        x += (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4);
    }
    t = t_now + h;
    fresh = energy_fresh = accel_fresh = false;
}

}  // namespace

MOCOSIM_FMI2_UNIT(Plant)

#include "fmi3.hpp"  // the FMI 3.0 interface over the functions above
