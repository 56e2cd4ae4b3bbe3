// The rigid plant of [14.1] + [14.4] as a native FMI 2.0 co-simulation unit over pinocchio.
// The same equations, integrator, sensors and variables as controllers/plant.py (RigidPlant): RK4
// with ceil(h / h_int) equal substeps, friction Fv dq + Fc s + Foff |s|, s = tanh(dq / v_eps) (or
// sign), torque = sat(tau) or sat(N Ka KT u), the encoder's rounding and the velocity noise's
// stream (robot.hpp `standard_normal`). The robot (joints, placements, inertias with the payload
// and parameter error applied, rotor inertia, friction, gravity) is read from resources/model.txt,
// the variables' value references from resources/unit.txt (both written by fmus/native.py from
// the Block declaration).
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
};

bool load(Plant& p, const std::string& dir) {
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

// FMU state: the time, the state x and every variable (doubles: t, x, values)
struct State { std::vector<double> d; };

std::vector<double> pack(const Plant& p) {
    std::vector<double> d{p.t};
    d.insert(d.end(), p.x.data(), p.x.data() + p.x.size());
    d.insert(d.end(), p.values.begin(), p.values.end());
    return d;
}

bool unpack(Plant& p, const std::vector<double>& d) {
    size_t nx = p.x.size(), nv = p.values.size();
    if (d.size() != 1 + nx + nv) return false;
    p.t = d[0];
    for (size_t i = 0; i < nx; i++) p.x[i] = d[1 + i];
    for (size_t i = 0; i < nv; i++) p.values[i] = d[1 + nx + i];
    p.fresh = p.energy_fresh = p.accel_fresh = false;
    return true;
}

}  // namespace

extern "C" {

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String, fmi2String res,
                              const fmi2CallbackFunctions* cb, fmi2Boolean, fmi2Boolean) {
    mocosim::Logger log;
    log.set(cb, name);
    if (type != fmi2CoSimulation) { log.error("only co-simulation is supported"); return nullptr; }
    if (!res) { log.error("no resource location"); return nullptr; }
    Plant* p = nullptr;
    try {  // no exception crosses the FMI boundary (a model pinocchio cannot read, a file not there)
        std::string dir = mocosim::resource_dir(res);
        p = new Plant();
        if (!load(*p, dir)) {
            log.error("resources/model.txt or resources/unit.txt is missing or not a rigid plant's");
            delete p->data; delete p; return nullptr;
        }
    } catch (const std::exception& e) {
        log.error(std::string("the plant cannot be loaded: ") + e.what());
        if (p) { delete p->data; delete p; }
        return nullptr;
    }
    p->log = log;
    return p;
}
void fmi2FreeInstance(fmi2Component c) { auto* p = static_cast<Plant*>(c); delete p->data; delete p; }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean, fmi2Real, fmi2Real start, fmi2Boolean, fmi2Real) {
    static_cast<Plant*>(c)->t = start; return fmi2OK;
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    auto* p = static_cast<Plant*>(c);
    p->initialised = false;
    start_state(*p);
    p->initialised = true;
    p->fresh = p->energy_fresh = p->accel_fresh = false;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real v[]) {
    auto* p = static_cast<Plant*>(c);
    try {  // no exception crosses the FMI boundary
        refresh(*p);
        for (size_t i = 0; i < nvr; i++) {
            if (vr[i] >= p->values.size()) return p->log.error("fmi2GetReal: unknown value reference " + std::to_string(vr[i]));
            if ((int)vr[i] == p->off_E || (int)vr[i] == p->off_U) refresh_energy(*p);
            if ((int)vr[i] >= p->off_ddq && (int)vr[i] < p->off_ddq + p->n) refresh_accel(*p);
            v[i] = p->values[vr[i]];
        }
    } catch (const std::exception& e) { return p->log.error(std::string("fmi2GetReal: ") + e.what()); }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real v[]) {
    auto* p = static_cast<Plant*>(c);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= (fmi2ValueReference)p->first_output)
            return p->log.error("fmi2SetReal: value reference " + std::to_string(vr[i]) + " is an output or unknown");
        p->values[vr[i]] = v[i];
    }
    p->fresh = p->accel_fresh = false;
    if (!p->initialised) p->energy_fresh = false;  // q0, dq0 set in Initialization Mode move E and U
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer v[]) {
    auto* p = static_cast<Plant*>(c);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= (fmi2ValueReference)p->first_output)  // the Integer variables are parameters
            return p->log.error("fmi2GetInteger: value reference " + std::to_string(vr[i]) + " is no Integer");
        v[i] = (fmi2Integer)p->values[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer v[]) {
    auto* p = static_cast<Plant*>(c);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= (fmi2ValueReference)p->first_output)
            return p->log.error("fmi2SetInteger: value reference " + std::to_string(vr[i]) + " is no Integer parameter");
        p->values[vr[i]] = v[i];
    }
    p->fresh = p->accel_fresh = false;
    if (!p->initialised) p->energy_fresh = false;  // q0, dq0 set in Initialization Mode move E and U
    return fmi2OK;
}
static fmi2Status do_step(Plant* p, fmi2Real t, fmi2Real h) {
    applied(*p, p->tau);
    int m = std::max(1, (int)std::ceil(h / p->v(p->off_hint) - 1e-9));
    double dt = h / m;
    Eigen::VectorXd& x = p->x;
    for (int i = 0; i < m; i++) {  // RK4, torque held over the step
        f(*p, x, p->tau, p->k1);
        p->xs = x + 0.5 * dt * p->k1;
        f(*p, p->xs, p->tau, p->k2);
        p->xs = x + 0.5 * dt * p->k2;
        f(*p, p->xs, p->tau, p->k3);
        p->xs = x + dt * p->k3;
        f(*p, p->xs, p->tau, p->k4);
        x += (dt / 6.0) * (p->k1 + 2 * p->k2 + 2 * p->k3 + p->k4);
    }
    p->t = t + h;
    p->fresh = p->energy_fresh = p->accel_fresh = false;
    return fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean) {
    auto* p = static_cast<Plant*>(c);
    try { return do_step(p, t, h); } catch (const std::exception& e) {  // none crosses FMI
        return p->log.error(std::string("fmi2DoStep: ") + e.what());
    }
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) {
    try {
        auto* st = *s ? static_cast<State*>(*s) : new State();
        *s = st;
        st->d = pack(*static_cast<Plant*>(c));
    } catch (...) { return fmi2Error; }  // no exception crosses the FMI boundary
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    return s && unpack(*static_cast<Plant*>(c), static_cast<State*>(s)->d) ? fmi2OK : fmi2Error;
}
fmi2Status fmi2FreeFMUstate(fmi2Component, fmi2FMUstate* s) {
    delete static_cast<State*>(*s);
    *s = nullptr;
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component, fmi2FMUstate s, size_t* size) {
    *size = sizeof(size_t) + sizeof(double) * static_cast<State*>(s)->d.size();
    return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component, fmi2FMUstate s, fmi2Byte out[], size_t size) {
    const auto& d = static_cast<State*>(s)->d;
    size_t n = d.size();
    if (size < sizeof n + sizeof(double) * n) return fmi2Error;
    std::memcpy(out, &n, sizeof n);
    std::memcpy(out + sizeof n, d.data(), sizeof(double) * n);
    return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component, const fmi2Byte in[], size_t size, fmi2FMUstate* s) {
    size_t n;
    if (size < sizeof n) return fmi2Error;
    std::memcpy(&n, in, sizeof n);
    if (!mocosim::holds_doubles(size, sizeof n, n)) return fmi2Error;  // (8 n may wrap around 2^64)
    State* st = nullptr;
    try {
        st = new State();
        st->d.resize(n);
    } catch (...) {  // no exception crosses the FMI boundary
        delete st;
        return fmi2Error;
    }
    std::memcpy(st->d.data(), in + sizeof n, sizeof(double) * n);
    *s = st;
    return fmi2OK;
}

}

MOCOSIM_FMI2_COMMON
MOCOSIM_UNSUPPORTED_FMI2

#include "fmi3.hpp"  // the FMI 3.0 interface over the functions above
