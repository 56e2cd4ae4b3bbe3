// Native laws, trajectories and the differentiator as FMI 2.0 co-simulation units over
// pinocchio: the same equations and variables as their Python Blocks (controllers/), selected by
// resources/unit.txt (written by fmus/native.py from the declaration; robot.hpp `Layout`)
// and, for laws, resources/model.txt: the robot as the controller believes it (the format of
// plant.cpp's). Every variable (Real or Integer) lives in one array indexed by value reference.
// Outputs are computed on demand from the inputs last set (direct feedthrough); doStep advances
// the state x. FMU state get/set/serialize copies (t, x, values).
// The unit and the other source files: unit.hpp.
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

bool load(Unit& u, const std::string& dir) {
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

struct State {
    double t;
    std::vector<double> x, v;
};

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

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String, fmi2String res,
                              const fmi2CallbackFunctions* cb, fmi2Boolean, fmi2Boolean) {
    mocosim::Logger log;
    log.set(cb, name);
    if (type != fmi2CoSimulation) { log.error("only co-simulation is supported"); return nullptr; }
    if (!res) { log.error("no resource location"); return nullptr; }
    Unit* u = nullptr;
    try {
        std::string dir = mocosim::resource_dir(res);
        u = new Unit();
        if (!load(*u, dir)) {
            log.error("resources/unit.txt (or the law's resources/model.txt) is missing or names no unit of this library");
            delete u->data; delete u; return nullptr;
        }
    } catch (const std::exception& e) {  // a layout without a declared name, a file that cannot be read: no exception crosses FMI
        log.error(std::string("the unit cannot be loaded: ") + e.what());
        if (u) { delete u->data; delete u; }
        return nullptr;
    }
    u->log = log;
    return u;
}
void fmi2FreeInstance(fmi2Component c) { auto* u = static_cast<Unit*>(c); delete u->data; delete u; }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean, fmi2Real, fmi2Real start, fmi2Boolean, fmi2Real) {
    static_cast<Unit*>(c)->t = start;
    return fmi2OK;
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    auto* u = static_cast<Unit*>(c);
    u->initialised = false;  // the adapt mask of the parameters now set
    try { initial_state(*u); } catch (const std::exception& e) {  // no exception crosses the FMI boundary
        return u->log.error(std::string("fmi2ExitInitializationMode: ") + e.what());
    }
    u->initialised = true;
    u->fresh = false;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real out[]) {
    auto* u = static_cast<Unit*>(c);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= u->v.size()) return u->log.error("fmi2GetReal: unknown value reference " + std::to_string(vr[i]));
        if ((int)vr[i] >= u->first_output) {
            try { refresh(*u); } catch (const std::exception& e) {  // no exception crosses the FMI boundary
                return u->log.error(std::string("fmi2GetReal: ") + e.what());
            }
        }
        out[i] = u->v[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real in[]) {
    auto* u = static_cast<Unit*>(c);
    for (size_t i = 0; i < nvr; i++) {
        if ((int)vr[i] >= u->first_output)
            return u->log.error("fmi2SetReal: value reference " + std::to_string(vr[i]) + " is an output or unknown");
        u->v[vr[i]] = in[i];
    }
    u->fresh = false;
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer out[]) {
    auto* u = static_cast<Unit*>(c);
    for (size_t i = 0; i < nvr; i++) {
        if ((int)vr[i] >= u->first_output)
            return u->log.error("fmi2GetInteger: value reference " + std::to_string(vr[i]) + " is no Integer");
        out[i] = (fmi2Integer)u->v[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer in[]) {
    auto* u = static_cast<Unit*>(c);
    for (size_t i = 0; i < nvr; i++) {
        if ((int)vr[i] >= u->first_output)
            return u->log.error("fmi2SetInteger: value reference " + std::to_string(vr[i]) + " is no Integer parameter");
        u->v[vr[i]] = in[i];
    }
    u->fresh = false;
    return fmi2OK;
}
static fmi2Status do_step(Unit* u, double t, double h) {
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
    return fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean) {
    auto* u = static_cast<Unit*>(c);
    try { return do_step(u, t, h); } catch (const std::exception& e) {  // none crosses FMI
        return u->log.error(std::string("fmi2DoStep: ") + e.what());
    }
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) {
    auto* u = static_cast<Unit*>(c);
    try {
        auto* st = *s ? static_cast<State*>(*s) : new State();
        *s = st;
        st->t = u->t;
        st->x.assign(u->x.data(), u->x.data() + u->x.size());
        st->v = u->v;
    } catch (...) { return fmi2Error; }  // no exception crosses the FMI boundary
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    auto* u = static_cast<Unit*>(c);
    auto* st = static_cast<State*>(s);
    if (!st || st->v.size() != u->v.size() || st->x.size() != (size_t)u->x.size()) return fmi2Error;
    u->t = st->t;
    u->x = Map(st->x.data(), (int)st->x.size());
    u->v = st->v;
    u->fresh = false;
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component, fmi2FMUstate* s) {
    delete static_cast<State*>(*s);
    *s = nullptr;
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component, fmi2FMUstate s, size_t* size) {
    auto* st = static_cast<State*>(s);
    *size = sizeof(double) * (1 + st->x.size() + st->v.size()) + 2 * sizeof(size_t);
    return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component, fmi2FMUstate s, fmi2Byte out[], size_t size) {
    auto* st = static_cast<State*>(s);
    size_t nx = st->x.size(), nv = st->v.size();
    if (size < sizeof(double) * (1 + nx + nv) + 2 * sizeof(size_t)) return fmi2Error;
    char* p = out;
    std::memcpy(p, &nx, sizeof nx); p += sizeof nx;
    std::memcpy(p, &nv, sizeof nv); p += sizeof nv;
    std::memcpy(p, &st->t, sizeof(double)); p += sizeof(double);
    std::memcpy(p, st->x.data(), nx * sizeof(double)); p += nx * sizeof(double);
    std::memcpy(p, st->v.data(), nv * sizeof(double));
    return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component, const fmi2Byte in[], size_t size, fmi2FMUstate* s) {
    size_t nx, nv;
    if (size < 2 * sizeof(size_t)) return fmi2Error;
    std::memcpy(&nx, in, sizeof nx);
    std::memcpy(&nv, in + sizeof nx, sizeof nv);
    // t, then nx and nv doubles: each count checked against what is left (no sum that can wrap)
    if (!mocosim::holds_doubles(size, 2 * sizeof(size_t), 1)) return fmi2Error;
    size_t room = (size - 2 * sizeof(size_t)) / sizeof(double) - 1;
    if (nx > room || nv > room - nx) return fmi2Error;
    const char* p = in + 2 * sizeof(size_t);
    State* st = nullptr;
    try {
        st = new State();
        std::memcpy(&st->t, p, sizeof(double)); p += sizeof(double);
        st->x.resize(nx);
        st->v.resize(nv);
    } catch (...) {  // no exception crosses the FMI boundary
        delete st;
        return fmi2Error;
    }
    std::memcpy(st->x.data(), p, nx * sizeof(double)); p += nx * sizeof(double);
    std::memcpy(st->v.data(), p, nv * sizeof(double));
    *s = st;
    return fmi2OK;
}

}

MOCOSIM_FMI2_COMMON
MOCOSIM_UNSUPPORTED_FMI2

#include "fmi3.hpp"  // the FMI 3.0 interface over the functions above
