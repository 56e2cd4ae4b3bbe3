// The FMI 3.0 co-simulation interface of a native unit, over its FMI 2.0 functions (included once,
// at the end, by plant.cpp and blocks.cpp: the same library is both an FMI 2.0 and an FMI 3.0
// binary). A vector of the Block declaration is one Float64 (or Int32) array variable whose value
// reference is its first element's in the FMI 2.0 numbering (resources/unit.txt `var`), so a
// get or set of arrays is the FMI 2.0 get or set of their elements. No Event Mode, no early
// return, no clocks (a sampled unit steps at its communication points); the call sequence of the
// standard is enforced and every refusal logged.
#pragma once

#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "fmi3FunctionTypes.h"  // the types only: the entry points are defined here, the refused ones as stubs

namespace mocosim::fmi3 {

enum State { Instantiated, InitializationMode, StepMode, Terminated };

struct Instance {
    fmi2Component inner = nullptr;
    fmi2CallbackFunctions inner_cb{};        // the inner unit's logger: forward_log, to this instance's
    std::map<fmi3ValueReference, int> size;  // a variable's first value reference -> its elements
    State state = Instantiated;
    double t = 0.0;
    fmi3InstanceEnvironment env = nullptr;
    fmi3LogMessageCallback logger = nullptr;
    std::vector<fmi2ValueReference> scalar;  // work: the elements of a call's variables
};

// the FMI 2.0 logger the inner unit calls (a printf format and its arguments): to the FMI 3.0 logger
inline void forward_log(fmi2ComponentEnvironment env, fmi2String, fmi2Status st, fmi2String category, fmi2String fmt,
                        ...) {
    auto* m = static_cast<Instance*>(env);
    if (!m || !m->logger) return;
    char text[2048];
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    m->logger(m->env, st == fmi2OK ? fmi3OK : st == fmi2Warning ? fmi3Warning : fmi3Error, category, text);
}

inline fmi3Status refuse(Instance* m, const char* why) {
    if (m->logger) m->logger(m->env, fmi3Error, "logStatusError", why);
    return fmi3Error;
}

// the elements of the variables vr[0..nvr) (false: an unknown value reference or nValues differs)
inline bool elements(Instance* m, const fmi3ValueReference vr[], size_t nvr, size_t nValues) {
    m->scalar.clear();
    for (size_t i = 0; i < nvr; i++) {
        auto it = m->size.find(vr[i]);
        if (it == m->size.end()) return false;
        for (int e = 0; e < it->second; e++) m->scalar.push_back(vr[i] + e);
    }
    return m->scalar.size() == nValues;
}

inline fmi3Status status(fmi2Status s) { return s == fmi2OK ? fmi3OK : s == fmi2Warning ? fmi3Warning : fmi3Error; }

// a get or set of array variables as the FMI 2.0 call `fn` on their elements
template <class T, class Fn>
inline fmi3Status transfer(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, T v[], size_t nv, bool set,
                           const char* what, Fn fn) {
    auto* m = static_cast<Instance*>(c);
    if (set && m->state == Terminated) return refuse(m, "Illegal call sequence: set after fmi3Terminate");
    if (!elements(m, vr, nvr, nv))
        return refuse(m, (std::string(what) + ": unknown variable or wrong nValues").c_str());
    return status(fn(m->inner, m->scalar.data(), m->scalar.size(), v));
}

}  // namespace mocosim::fmi3

#define MOCOSIM_F3(c) static_cast<mocosim::fmi3::Instance*>(c)
#define MOCOSIM_F3_REQUIRE(m, cond, why) do { if (!(cond)) return mocosim::fmi3::refuse((m), (why)); } while (0)

extern "C" {

const char* fmi3GetVersion(void) { return "3.0"; }
fmi3Status fmi3SetDebugLogging(fmi3Instance, fmi3Boolean, size_t, const fmi3String[]) { return fmi3OK; }

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
                                         fmi3Boolean logging, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference[], size_t, fmi3InstanceEnvironment env,
                                         fmi3LogMessageCallback logger, fmi3IntermediateUpdateCallback) {
    auto say = [&](const char* why) { if (logger) logger(env, fmi3Error, "logStatusError", why); };
    if (eventModeUsed) { say("Event Mode is not supported"); return nullptr; }
    if (earlyReturnAllowed) { say("early return is not supported"); return nullptr; }
    if (!resources) { say("no resource path"); return nullptr; }
    mocosim::fmi3::Instance* m = nullptr;
    try {  // no exception crosses the FMI boundary
        mocosim::Layout L;
        if (!mocosim::load_layout(mocosim::resource_dir(resources), L)) { say("resources/unit.txt unreadable"); return nullptr; }
        m = new mocosim::fmi3::Instance();
        for (const auto& kv : L.vars) m->size[(fmi3ValueReference)kv.second.first] = kv.second.second;
        m->env = env;
        m->logger = logger;
        m->inner_cb.logger = mocosim::fmi3::forward_log;
        m->inner_cb.componentEnvironment = m;
        std::string uri = std::string("file://") + resources;
        m->inner = fmi2Instantiate(name, fmi2CoSimulation, token, uri.c_str(), &m->inner_cb, visible, logging);
    } catch (...) {
        delete m;
        say("instantiation failed");
        return nullptr;
    }
    if (!m->inner) { say("the unit cannot load its resources"); delete m; return nullptr; }
    return m;
}
void fmi3FreeInstance(fmi3Instance c) {
    if (!c) return;
    fmi2FreeInstance(MOCOSIM_F3(c)->inner);
    delete MOCOSIM_F3(c);
}
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDef, fmi3Float64 tol, fmi3Float64 start,
                                       fmi3Boolean stopDef, fmi3Float64 stop) {
    auto* m = MOCOSIM_F3(c);
    MOCOSIM_F3_REQUIRE(m, m->state == mocosim::fmi3::Instantiated, "Illegal call sequence: fmi3EnterInitializationMode");
    fmi2Status s = fmi2SetupExperiment(m->inner, tolDef, tol, start, stopDef, stop);
    if (s == fmi2OK) s = fmi2EnterInitializationMode(m->inner);
    m->t = start;
    m->state = mocosim::fmi3::InitializationMode;
    return mocosim::fmi3::status(s);
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    auto* m = MOCOSIM_F3(c);
    MOCOSIM_F3_REQUIRE(m, m->state == mocosim::fmi3::InitializationMode, "Illegal call sequence: fmi3ExitInitializationMode");
    m->state = mocosim::fmi3::StepMode;
    return mocosim::fmi3::status(fmi2ExitInitializationMode(m->inner));
}
fmi3Status fmi3Terminate(fmi3Instance c) {
    auto* m = MOCOSIM_F3(c);
    MOCOSIM_F3_REQUIRE(m, m->state == mocosim::fmi3::StepMode, "Illegal call sequence: fmi3Terminate");
    m->state = mocosim::fmi3::Terminated;
    return mocosim::fmi3::status(fmi2Terminate(m->inner));
}
fmi3Status fmi3Reset(fmi3Instance c) { return mocosim::fmi3::refuse(MOCOSIM_F3(c), "fmi3Reset is not supported"); }

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 v[], size_t nv) {
    return mocosim::fmi3::transfer(c, vr, nvr, v, nv, false, "fmi3GetFloat64", fmi2GetReal);
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 v[], size_t nv) {
    return mocosim::fmi3::transfer(c, vr, nvr, v, nv, true, "fmi3SetFloat64", fmi2SetReal);
}
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 v[], size_t nv) {
    return mocosim::fmi3::transfer(c, vr, nvr, v, nv, false, "fmi3GetInt32", fmi2GetInteger);
}
fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 v[], size_t nv) {
    return mocosim::fmi3::transfer(c, vr, nvr, v, nv, true, "fmi3SetInt32", fmi2SetInteger);
}
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSet, fmi3Boolean* event,
                      fmi3Boolean* terminate, fmi3Boolean* early, fmi3Float64* last) {
    auto* m = MOCOSIM_F3(c);
    MOCOSIM_F3_REQUIRE(m, m->state == mocosim::fmi3::StepMode, "Illegal call sequence: fmi3DoStep outside Step Mode");
    MOCOSIM_F3_REQUIRE(m, h > 0, "fmi3DoStep: communicationStepSize must be > 0");
    fmi2Status s = fmi2DoStep(m->inner, t, h, noSet);
    m->t = t + h;
    *event = false;
    *terminate = false;
    *early = false;
    *last = m->t;
    return mocosim::fmi3::status(s);
}

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState* s) {
    return mocosim::fmi3::status(fmi2GetFMUstate(MOCOSIM_F3(c)->inner, reinterpret_cast<fmi2FMUstate*>(s)));
}
fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState s) {
    return mocosim::fmi3::status(fmi2SetFMUstate(MOCOSIM_F3(c)->inner, static_cast<fmi2FMUstate>(s)));
}
fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState* s) {
    return mocosim::fmi3::status(fmi2FreeFMUstate(MOCOSIM_F3(c)->inner, reinterpret_cast<fmi2FMUstate*>(s)));
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState s, size_t* size) {
    return mocosim::fmi3::status(fmi2SerializedFMUstateSize(MOCOSIM_F3(c)->inner, static_cast<fmi2FMUstate>(s), size));
}
fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState s, fmi3Byte out[], size_t size) {
    return mocosim::fmi3::status(fmi2SerializeFMUstate(MOCOSIM_F3(c)->inner, static_cast<fmi2FMUstate>(s),
                                                       reinterpret_cast<fmi2Byte*>(out), size));
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte in[], size_t size, fmi3FMUState* s) {
    return mocosim::fmi3::status(fmi2DeSerializeFMUstate(MOCOSIM_F3(c)->inner, reinterpret_cast<const fmi2Byte*>(in),
                                                         size, reinterpret_cast<fmi2FMUstate*>(s)));
}

// the rest of FMI 3.0 (Model Exchange, Scheduled Execution, Event Mode, clocks, the other types):
// refused, declared without their arguments (the loader resolves every symbol; a refused call
// never reads them)
void* fmi3InstantiateModelExchange(void) { return nullptr; }
void* fmi3InstantiateScheduledExecution(void) { return nullptr; }
#define MOCOSIM_F3_REFUSED(name) fmi3Status fmi3##name(void) { return fmi3Error; }
MOCOSIM_F3_REFUSED(EnterEventMode)
MOCOSIM_F3_REFUSED(GetFloat32)
MOCOSIM_F3_REFUSED(GetInt8)
MOCOSIM_F3_REFUSED(GetUInt8)
MOCOSIM_F3_REFUSED(GetInt16)
MOCOSIM_F3_REFUSED(GetUInt16)
MOCOSIM_F3_REFUSED(GetUInt32)
MOCOSIM_F3_REFUSED(GetInt64)
MOCOSIM_F3_REFUSED(GetUInt64)
MOCOSIM_F3_REFUSED(GetBoolean)
MOCOSIM_F3_REFUSED(GetString)
MOCOSIM_F3_REFUSED(GetBinary)
MOCOSIM_F3_REFUSED(GetClock)
MOCOSIM_F3_REFUSED(SetFloat32)
MOCOSIM_F3_REFUSED(SetInt8)
MOCOSIM_F3_REFUSED(SetUInt8)
MOCOSIM_F3_REFUSED(SetInt16)
MOCOSIM_F3_REFUSED(SetUInt16)
MOCOSIM_F3_REFUSED(SetUInt32)
MOCOSIM_F3_REFUSED(SetInt64)
MOCOSIM_F3_REFUSED(SetUInt64)
MOCOSIM_F3_REFUSED(SetBoolean)
MOCOSIM_F3_REFUSED(SetString)
MOCOSIM_F3_REFUSED(SetBinary)
MOCOSIM_F3_REFUSED(SetClock)
MOCOSIM_F3_REFUSED(GetNumberOfVariableDependencies)
MOCOSIM_F3_REFUSED(GetVariableDependencies)
MOCOSIM_F3_REFUSED(GetDirectionalDerivative)
MOCOSIM_F3_REFUSED(GetAdjointDerivative)
MOCOSIM_F3_REFUSED(EnterConfigurationMode)
MOCOSIM_F3_REFUSED(ExitConfigurationMode)
MOCOSIM_F3_REFUSED(GetIntervalDecimal)
MOCOSIM_F3_REFUSED(GetIntervalFraction)
MOCOSIM_F3_REFUSED(GetShiftDecimal)
MOCOSIM_F3_REFUSED(GetShiftFraction)
MOCOSIM_F3_REFUSED(SetIntervalDecimal)
MOCOSIM_F3_REFUSED(SetIntervalFraction)
MOCOSIM_F3_REFUSED(SetShiftDecimal)
MOCOSIM_F3_REFUSED(SetShiftFraction)
MOCOSIM_F3_REFUSED(EvaluateDiscreteStates)
MOCOSIM_F3_REFUSED(UpdateDiscreteStates)
MOCOSIM_F3_REFUSED(EnterContinuousTimeMode)
MOCOSIM_F3_REFUSED(CompletedIntegratorStep)
MOCOSIM_F3_REFUSED(SetTime)
MOCOSIM_F3_REFUSED(SetContinuousStates)
MOCOSIM_F3_REFUSED(GetContinuousStateDerivatives)
MOCOSIM_F3_REFUSED(GetEventIndicators)
MOCOSIM_F3_REFUSED(GetContinuousStates)
MOCOSIM_F3_REFUSED(GetNominalsOfContinuousStates)
MOCOSIM_F3_REFUSED(GetNumberOfEventIndicators)
MOCOSIM_F3_REFUSED(GetNumberOfContinuousStates)
MOCOSIM_F3_REFUSED(EnterStepMode)
MOCOSIM_F3_REFUSED(GetOutputDerivatives)
MOCOSIM_F3_REFUSED(ActivateModelPartition)
}
