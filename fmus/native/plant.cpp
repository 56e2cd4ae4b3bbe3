// The rigid plant of [14.1] + [14.4] as a native FMI 2.0 co-simulation unit over pinocchio.
// The same equations, integrator and variables as controllers/plant.py (RigidPlant): RK4 with
// ceil(h / h_int) equal substeps, friction Fv dq + Fc s + Foff |s|, s = tanh(dq / v_eps) (or
// sign), torque = sat(tau) or sat(N Ka KT u). The robot (joints, placements, inertias with the
// payload and parameter error applied, rotor inertia, friction, gravity) is read from
// resources/model.txt, written by fmus/native.py; value references follow the order there.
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
    // parameters, inputs (value references: see fmus/native.py)
    std::vector<double> values;  // every Real variable, by value reference
    std::vector<int> ints;       // Integer parameters: friction, input_mode
    Eigen::VectorXd x;           // [q, dq]
    double t = 0.0;
    bool fresh = false;          // q, dq, tau_applied are up to date
    bool energy_fresh = false;   // E, U are up to date (computed only when read)
    bool accel_fresh = false;    // ddq is up to date with x and the inputs (computed only when read)
    Eigen::VectorXd tau, t2, k1, k2, k3, k4, xs;  // work vectors, allocated once
    bool has_friction = false;                    // any of Fv, Fc, Foff nonzero
    int off_q0, off_dq0, off_veps, off_hint, off_N, off_Ka, off_KT, off_taumax, off_tau, off_u;
    int off_q, off_dq, off_tauapp, off_E, off_U, off_qm, off_dqm, off_ddq, n_real;
};

bool load(Plant& p, const std::string& dir) {
    mocosim::Robot r;
    if (!mocosim::load_robot(dir, r)) return false;
    int n = p.n = r.n;
    p.model = r.model;
    p.Fv = r.Fv; p.Fc = r.Fc; p.Foff = r.Foff;
    p.has_friction = (p.Fv.array() != 0).any() || (p.Fc.array() != 0).any() || (p.Foff.array() != 0).any();
    p.data = new pinocchio::Data(p.model);
    // Real value references, in the order fmus/native.py declares them
    int k = 0;
    p.off_q0 = k; k += n; p.off_dq0 = k; k += n; p.off_veps = k++; p.off_hint = k++;
    p.off_N = k; k += n; p.off_Ka = k; k += n; p.off_KT = k; k += n; p.off_taumax = k; k += n;
    p.off_tau = k; k += n; p.off_u = k; k += n;
    p.off_q = k; k += n; p.off_dq = k; k += n; p.off_tauapp = k; k += n; p.off_E = k++; p.off_U = k++;
    p.off_qm = k; k += n; p.off_dqm = k; k += n; p.off_ddq = k; k += n;
    p.n_real = k;
    p.values.assign(k, 0.0);
    for (int i = 0; i < n; i++) { p.values[p.off_N + i] = p.values[p.off_Ka + i] = p.values[p.off_KT + i] = 1.0; }
    p.values[p.off_veps] = 0.001;
    p.values[p.off_hint] = 2.5e-4;
    p.ints = {1, 0};
    p.x = Eigen::VectorXd::Zero(2 * n);
    p.tau = p.t2 = Eigen::VectorXd::Zero(n);
    p.k1 = p.k2 = p.k3 = p.k4 = p.xs = Eigen::VectorXd::Zero(2 * n);
    return true;
}

void applied(const Plant& p, Eigen::VectorXd& tau) {
    for (int i = 0; i < p.n; i++) {
        double raw = p.ints[1] ? p.values[p.off_N + i] * p.values[p.off_Ka + i] * p.values[p.off_KT + i] * p.values[p.off_u + i]
                               : p.values[p.off_tau + i];
        double lim = p.values[p.off_taumax + i] > 0 ? p.values[p.off_taumax + i] : INFINITY;
        tau[i] = std::min(std::max(raw, -lim), lim);
    }
}

// dx = f(x, tau) = [dq, aba(q, dq, tau - friction)] into `out`
void f(Plant& p, const Eigen::VectorXd& x, const Eigen::VectorXd& tau, Eigen::VectorXd& out) {
    int n = p.n;
    p.t2 = tau;
    if (p.ints[0] && p.has_friction) {  // (tanh costs: skipped for a robot without friction)
        double veps = p.values[p.off_veps];
        for (int i = 0; i < n; i++) {
            double dq = x[n + i];
            double s = veps > 0 ? std::tanh(dq / veps) : (dq > 0) - (dq < 0);
            p.t2[i] -= p.Fv[i] * dq + p.Fc[i] * s + p.Foff[i] * std::fabs(s);
        }
    }
    pinocchio::aba(p.model, *p.data, x.head(n), x.tail(n), p.t2);
    out.head(n) = x.tail(n);
    out.tail(n) = p.data->ddq;
}

void refresh(Plant& p) {
    if (p.fresh) return;
    int n = p.n;
    applied(p, p.tau);
    for (int i = 0; i < n; i++) {
        p.values[p.off_q + i] = p.values[p.off_qm + i] = p.x[i];
        p.values[p.off_dq + i] = p.values[p.off_dqm + i] = p.x[n + i];
        p.values[p.off_tauapp + i] = p.tau[i];
    }
    p.fresh = true;
}

void refresh_energy(Plant& p) {
    if (p.energy_fresh) return;
    int n = p.n;
    pinocchio::crba(p.model, *p.data, p.x.head(n));
    p.data->M.triangularView<Eigen::StrictlyLower>() = p.data->M.transpose().triangularView<Eigen::StrictlyLower>();
    p.values[p.off_E] = 0.5 * p.x.tail(n).dot(p.data->M * p.x.tail(n));
    p.values[p.off_U] = pinocchio::computePotentialEnergy(p.model, *p.data, p.x.head(n));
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

// FMU state: the time, the state x and every variable (doubles: t, x, values, ints)
struct State { std::vector<double> d; };

std::vector<double> pack(const Plant& p) {
    std::vector<double> d{p.t};
    d.insert(d.end(), p.x.data(), p.x.data() + p.x.size());
    d.insert(d.end(), p.values.begin(), p.values.end());
    for (int i : p.ints) d.push_back(i);
    return d;
}

bool unpack(Plant& p, const std::vector<double>& d) {
    size_t nx = p.x.size(), nv = p.values.size(), ni = p.ints.size();
    if (d.size() != 1 + nx + nv + ni) return false;
    p.t = d[0];
    for (size_t i = 0; i < nx; i++) p.x[i] = d[1 + i];
    for (size_t i = 0; i < nv; i++) p.values[i] = d[1 + nx + i];
    for (size_t i = 0; i < ni; i++) p.ints[i] = (int)d[1 + nx + nv + i];
    p.fresh = p.energy_fresh = p.accel_fresh = false;
    return true;
}

}  // namespace

extern "C" {

fmi2Component fmi2Instantiate(fmi2String, fmi2Type type, fmi2String, fmi2String res, const fmi2CallbackFunctions*,
                              fmi2Boolean, fmi2Boolean) {
    if (type != fmi2CoSimulation || !res) return nullptr;
    std::string dir = mocosim::resource_dir(res);
    auto* p = new Plant();
    if (!load(*p, dir)) { delete p; return nullptr; }
    return p;
}
void fmi2FreeInstance(fmi2Component c) { auto* p = static_cast<Plant*>(c); delete p->data; delete p; }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean, fmi2Real, fmi2Real start, fmi2Boolean, fmi2Real) {
    static_cast<Plant*>(c)->t = start; return fmi2OK;
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    auto* p = static_cast<Plant*>(c);
    for (int i = 0; i < p->n; i++) { p->x[i] = p->values[p->off_q0 + i]; p->x[p->n + i] = p->values[p->off_dq0 + i]; }
    p->fresh = p->energy_fresh = false;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real v[]) {
    auto* p = static_cast<Plant*>(c);
    refresh(*p);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= (fmi2ValueReference)p->n_real) return fmi2Error;
        if ((int)vr[i] == p->off_E || (int)vr[i] == p->off_U) refresh_energy(*p);
        if ((int)vr[i] >= p->off_ddq && (int)vr[i] < p->off_ddq + p->n) refresh_accel(*p);
        v[i] = p->values[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real v[]) {
    auto* p = static_cast<Plant*>(c);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= (fmi2ValueReference)p->off_q) return fmi2Error;  // outputs cannot be set
        p->values[vr[i]] = v[i];
    }
    p->fresh = p->accel_fresh = false;
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer v[]) {
    auto* p = static_cast<Plant*>(c);
    for (size_t i = 0; i < nvr; i++) {
        int k = (int)vr[i] - p->n_real;
        if (k < 0 || k > 1) return fmi2Error;
        v[i] = p->ints[k];
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer v[]) {
    auto* p = static_cast<Plant*>(c);
    for (size_t i = 0; i < nvr; i++) {
        int k = (int)vr[i] - p->n_real;
        if (k < 0 || k > 1) return fmi2Error;
        p->ints[k] = v[i];
    }
    p->fresh = p->accel_fresh = false;
    return fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean) {
    auto* p = static_cast<Plant*>(c);
    applied(*p, p->tau);
    int m = std::max(1, (int)std::ceil(h / p->values[p->off_hint] - 1e-9));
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
    p->fresh = p->energy_fresh = false;
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) {
    auto* st = *s ? static_cast<State*>(*s) : new State();
    st->d = pack(*static_cast<Plant*>(c));
    *s = st;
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
    if (size < sizeof n + sizeof(double) * n) return fmi2Error;
    auto* st = new State();
    st->d.resize(n);
    std::memcpy(st->d.data(), in + sizeof n, sizeof(double) * n);
    *s = st;
    return fmi2OK;
}

}

MOCOSIM_FMI2_COMMON
MOCOSIM_UNSUPPORTED_FMI2
