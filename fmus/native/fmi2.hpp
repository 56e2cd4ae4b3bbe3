// One FMI 2.0 adapter for both native libraries (libmocosim_plant: the rigid plant, plant.cpp;
// libmocosim_blocks: the laws, trajectories and differentiator, blocks.cpp): instantiation, the
// variables by value reference, doStep and one FMU state format, over a unit type U. fmi3.hpp is
// the FMI 3.0 interface over these functions. U provides
//   static const char* const WHAT;          what it is, in messages ("the plant", "the unit")
//   static const char* const LOAD_ERROR;    why load failed when it returns false
//   bool load(const std::string& dir);      from the FMU's resources (may throw)
//   ~U()                                    frees what load allocated
//   std::vector<double>& vars();            every variable (Real or Integer), by value reference
//   Eigen::VectorXd& state();               its state x
//   double t; bool initialised; int first_output; mocosim::Logger log;
//   void exit_initialization();             its initial state from the parameters (may throw)
//   double read(fmi2ValueReference vr);     the variable, brought up to date where it is an output (may throw)
//   void inputs_set();                      after a value was set
//   void step(double t, double h);          doStep (may throw)
//   void restored();                        after an FMU state was put back
// The FMU state is (t, x, every variable); serialized: nx, nv (size_t), t, x, the variables (doubles).
// No exception crosses the FMI boundary: each is the importer's logged fmi2Error, with its reason.
#pragma once

#include <cstring>
#include <string>
#include <vector>

#include "robot.hpp"

namespace mocosim::fmi2 {

struct State {
    double t = 0.0;
    std::vector<double> x, v;
};

template <class U>
fmi2Component instantiate(fmi2String name, fmi2Type type, fmi2String res, const fmi2CallbackFunctions* cb) {
    mocosim::Logger log;
    log.set(cb, name);
    if (type != fmi2CoSimulation) { log.error("only co-simulation is supported"); return nullptr; }
    if (!res) { log.error("no resource location"); return nullptr; }
    U* u = nullptr;
    try {
        u = new U();
        if (!u->load(mocosim::resource_dir(res))) {
            log.error(U::LOAD_ERROR);
            delete u;
            return nullptr;
        }
    } catch (const std::exception& e) {  // a model pinocchio cannot read, a layout without a declared name
        log.error(std::string(U::WHAT) + " cannot be loaded: " + e.what());
        delete u;
        return nullptr;
    }
    u->log = log;
    return u;
}

template <class U>
fmi2Status exit_initialization(U* u) {
    u->initialised = false;  // (the parameters now set give the initial state)
    try { u->exit_initialization(); } catch (const std::exception& e) {
        return u->log.error(std::string("fmi2ExitInitializationMode: ") + e.what());
    }
    u->initialised = true;
    return fmi2OK;
}

template <class U>
fmi2Status get_real(U* u, const fmi2ValueReference vr[], size_t nvr, fmi2Real out[]) {
    try {
        for (size_t i = 0; i < nvr; i++) {
            if (vr[i] >= u->vars().size())
                return u->log.error("fmi2GetReal: unknown value reference " + std::to_string(vr[i]));
            out[i] = u->read(vr[i]);
        }
    } catch (const std::exception& e) { return u->log.error(std::string("fmi2GetReal: ") + e.what()); }
    return fmi2OK;
}

// Set values: parameters and inputs only (the value references below first_output)
template <class U, class T>
fmi2Status set(U* u, const char* fn, const char* what, const fmi2ValueReference vr[], size_t nvr, const T in[]) {
    for (size_t i = 0; i < nvr; i++) {
        if ((int)vr[i] >= u->first_output)
            return u->log.error(std::string(fn) + ": value reference " + std::to_string(vr[i]) + " is " + what);
        u->vars()[vr[i]] = in[i];
    }
    u->inputs_set();
    return fmi2OK;
}

template <class U>
fmi2Status get_integer(U* u, const fmi2ValueReference vr[], size_t nvr, fmi2Integer out[]) {
    for (size_t i = 0; i < nvr; i++) {
        if ((int)vr[i] >= u->first_output)  // the Integer variables are parameters
            return u->log.error("fmi2GetInteger: value reference " + std::to_string(vr[i]) + " is no Integer");
        out[i] = (fmi2Integer)u->vars()[vr[i]];
    }
    return fmi2OK;
}

template <class U>
fmi2Status do_step(U* u, fmi2Real t, fmi2Real h) {
    try { u->step(t, h); } catch (const std::exception& e) { return u->log.error(std::string("fmi2DoStep: ") + e.what()); }
    return fmi2OK;
}

template <class U>
fmi2Status get_state(U* u, fmi2FMUstate* s) {
    try {
        auto* st = *s ? static_cast<State*>(*s) : new State();
        *s = st;
        st->t = u->t;
        st->x.assign(u->state().data(), u->state().data() + u->state().size());
        st->v = u->vars();
    } catch (...) { return fmi2Error; }
    return fmi2OK;
}

template <class U>
fmi2Status set_state(U* u, fmi2FMUstate s) {
    auto* st = static_cast<State*>(s);
    if (!st || st->v.size() != u->vars().size() || st->x.size() != (size_t)u->state().size())
        return u->log.error("fmi2SetFMUstate: not a state of this unit (its sizes differ)");
    u->t = st->t;
    u->state() = Eigen::Map<const Eigen::VectorXd>(st->x.data(), (Eigen::Index)st->x.size());
    u->vars() = st->v;
    u->restored();
    return fmi2OK;
}

inline size_t serialized_size(const State& st) {
    return 2 * sizeof(size_t) + sizeof(double) * (1 + st.x.size() + st.v.size());
}

inline fmi2Status serialize(const State& st, fmi2Byte out[], size_t size) {
    size_t nx = st.x.size(), nv = st.v.size();
    if (size < serialized_size(st)) return fmi2Error;
    char* p = out;
    std::memcpy(p, &nx, sizeof nx); p += sizeof nx;
    std::memcpy(p, &nv, sizeof nv); p += sizeof nv;
    std::memcpy(p, &st.t, sizeof(double)); p += sizeof(double);
    std::memcpy(p, st.x.data(), nx * sizeof(double)); p += nx * sizeof(double);
    std::memcpy(p, st.v.data(), nv * sizeof(double));
    return fmi2OK;
}

inline fmi2Status deserialize(const fmi2Byte in[], size_t size, fmi2FMUstate* s) {
    size_t nx, nv;
    if (size < 2 * sizeof(size_t)) return fmi2Error;
    std::memcpy(&nx, in, sizeof nx);
    std::memcpy(&nv, in + sizeof nx, sizeof nv);
    // t, then nx and nv doubles: each count checked against what is left (no sum that can wrap;
    // a serialized state may come from a crafted checkpoint)
    if (!mocosim::holds_doubles(size, 2 * sizeof(size_t), 1)) return fmi2Error;
    size_t room = (size - 2 * sizeof(size_t)) / sizeof(double) - 1;
    if (nx > room || nv > room - nx) return fmi2Error;
    const char* p = in + 2 * sizeof(size_t);
    State* st = nullptr;
    try {
        st = new State();
        st->x.resize(nx);
        st->v.resize(nv);
    } catch (...) {
        delete st;
        return fmi2Error;
    }
    std::memcpy(&st->t, p, sizeof(double)); p += sizeof(double);
    std::memcpy(st->x.data(), p, nx * sizeof(double)); p += nx * sizeof(double);
    std::memcpy(st->v.data(), p, nv * sizeof(double));
    *s = st;
    return fmi2OK;
}

}  // namespace mocosim::fmi2

// The FMI 2.0 functions of the library whose unit type is U (its one translation unit writes this once)
#define MOCOSIM_FMI2_UNIT(U)                                                                                     \
    extern "C" {                                                                                                 \
    fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String, fmi2String res,                    \
                                  const fmi2CallbackFunctions* cb, fmi2Boolean, fmi2Boolean) {                   \
        return mocosim::fmi2::instantiate<U>(name, type, res, cb);                                               \
    }                                                                                                            \
    void fmi2FreeInstance(fmi2Component c) { delete static_cast<U*>(c); }                                        \
    fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean, fmi2Real, fmi2Real start, fmi2Boolean, fmi2Real) { \
        static_cast<U*>(c)->t = start;                                                                           \
        return fmi2OK;                                                                                           \
    }                                                                                                            \
    fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return mocosim::fmi2::exit_initialization(static_cast<U*>(c)); } \
    fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real v[]) {           \
        return mocosim::fmi2::get_real(static_cast<U*>(c), vr, nvr, v);                                          \
    }                                                                                                            \
    fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real v[]) {     \
        return mocosim::fmi2::set(static_cast<U*>(c), "fmi2SetReal", "an output or unknown", vr, nvr, v);        \
    }                                                                                                            \
    fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer v[]) {     \
        return mocosim::fmi2::get_integer(static_cast<U*>(c), vr, nvr, v);                                       \
    }                                                                                                            \
    fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer v[]) { \
        return mocosim::fmi2::set(static_cast<U*>(c), "fmi2SetInteger", "no Integer parameter", vr, nvr, v);     \
    }                                                                                                            \
    fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean) {                                \
        return mocosim::fmi2::do_step(static_cast<U*>(c), t, h);                                                 \
    }                                                                                                            \
    fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) { return mocosim::fmi2::get_state(static_cast<U*>(c), s); } \
    fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return mocosim::fmi2::set_state(static_cast<U*>(c), s); } \
    fmi2Status fmi2FreeFMUstate(fmi2Component, fmi2FMUstate* s) {                                                \
        delete static_cast<mocosim::fmi2::State*>(*s);                                                           \
        *s = nullptr;                                                                                            \
        return fmi2OK;                                                                                           \
    }                                                                                                            \
    fmi2Status fmi2SerializedFMUstateSize(fmi2Component, fmi2FMUstate s, size_t* size) {                         \
        *size = mocosim::fmi2::serialized_size(*static_cast<mocosim::fmi2::State*>(s));                          \
        return fmi2OK;                                                                                           \
    }                                                                                                            \
    fmi2Status fmi2SerializeFMUstate(fmi2Component, fmi2FMUstate s, fmi2Byte out[], size_t size) {               \
        return mocosim::fmi2::serialize(*static_cast<mocosim::fmi2::State*>(s), out, size);                      \
    }                                                                                                            \
    fmi2Status fmi2DeSerializeFMUstate(fmi2Component, const fmi2Byte in[], size_t size, fmi2FMUstate* s) {       \
        return mocosim::fmi2::deserialize(in, size, s);                                                          \
    }                                                                                                            \
    }                                                                                                            \
    MOCOSIM_FMI2_COMMON                                                                                          \
    MOCOSIM_UNSUPPORTED_FMI2
