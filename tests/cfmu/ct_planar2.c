/* A controller FMU from elsewhere (FMI 2.0 co-simulation, written in C without mocosim): computed
   torque for the two-link arm (ct_planar2.h). Value references: 0 omega, 1 xi (Real parameters),
   2 variant (Integer parameter: 0 right, 1 Coriolis sign, 2 Kd halved), 3-4 q[1..2], 5-6 dq, 7-8 q_d,
   9-10 dq_d, 11-12 ddq_d (Real inputs), 13-14 tau (Real outputs, direct feedthrough of every input).
   Strict: the GUID and the callbacks are checked, the call sequence enforced, refusals logged. */
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
#include "ct_planar2.h"

enum { Instantiated, InitializationMode, StepMode, Terminated };
typedef struct {
    double v[15]; int variant, state; double t; fmi2CallbackFunctions cbs; char name[64];
} Model;

static fmi2Status refuse(Model* m, const char* why) {
    if (m->cbs.logger) m->cbs.logger(m->cbs.componentEnvironment, m->name, fmi2Error, "logStatusError", why);
    return fmi2Error;
}
#define REQUIRE(m, cond, why) do { if (!(cond)) return refuse((m), (why)); } while (0)

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions* cb, fmi2Boolean visible, fmi2Boolean logging) {
    if (!cb || !cb->logger || !cb->allocateMemory || !cb->freeMemory) return NULL;
    if (type != fmi2CoSimulation || !guid || strcmp(guid, "{9c4d2b7e-1a3f-4c5e-8d6b-2e7f1a0b3c9d}") != 0) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError", "wrong GUID or FMU type");
        return NULL;
    }
    Model* m = calloc(1, sizeof(Model));
    if (!m) return NULL;
    m->v[0] = 20.0; m->v[1] = 1.0;
    m->cbs = *cb; m->state = Instantiated;
    strncpy(m->name, name ? name : "", 63);
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real start, fmi2Boolean sd,
                               fmi2Real stop) {
    Model* m = c;
    REQUIRE(m, m->state == Instantiated, "Illegal call sequence: fmi2SetupExperiment");
    m->t = start; return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Model* m = c;
    REQUIRE(m, m->state == Instantiated, "Illegal call sequence: fmi2EnterInitializationMode");
    m->state = InitializationMode; return fmi2OK;
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Model* m = c;
    REQUIRE(m, m->state == InitializationMode, "Illegal call sequence: fmi2ExitInitializationMode");
    m->state = StepMode; return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) {
    Model* m = c;
    REQUIRE(m, m->state == StepMode, "Illegal call sequence: fmi2Terminate");
    m->state = Terminated; return fmi2OK;
}
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }
static void outputs(Model* m) {
    double* v = m->v;
    ct_planar2(v + 3, v + 5, v + 7, v + 9, v + 11, v[0], v[1], m->variant, v + 13);
}
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real out[]) {
    Model* m = c;
    REQUIRE(m, m->state != Instantiated, "Illegal call sequence: fmi2GetReal before initialisation");
    outputs(m);
    for (size_t i = 0; i < n; i++) {
        REQUIRE(m, vr[i] <= 14 && vr[i] != 2, "fmi2GetReal: unknown value reference");
        out[i] = m->v[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real in[]) {
    Model* m = c;
    REQUIRE(m, m->state != Terminated, "Illegal call sequence: fmi2SetReal after fmi2Terminate");
    for (size_t i = 0; i < n; i++) {
        REQUIRE(m, vr[i] <= 12 && vr[i] != 2, "fmi2SetReal: not an input or a parameter");
        REQUIRE(m, vr[i] >= 3 || m->state != StepMode, "fmi2SetReal: omega and xi are fixed after initialisation");
        m->v[vr[i]] = in[i];
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Model* m = c;
    for (size_t i = 0; i < n; i++) { REQUIRE(m, vr[i] == 2, "fmi2GetInteger: unknown value reference"); v[i] = m->variant; }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Model* m = c;
    for (size_t i = 0; i < n; i++) {
        REQUIRE(m, vr[i] == 2 && m->state != StepMode, "fmi2SetInteger: variant is a fixed parameter");
        m->variant = v[i];
    }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSet) {
    Model* m = c;
    REQUIRE(m, m->state == StepMode, "Illegal call sequence: fmi2DoStep");
    REQUIRE(m, h > 0 && fabs(t - m->t) <= 1e-9 * fmax(1.0, fabs(t)), "fmi2DoStep: not at the FMU's time");
    m->t = t + h; return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* v) { return fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* v) { return fmi2Error; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* v) { return fmi2Error; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* v) { return fmi2Error; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* v) { return fmi2Error; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t* n) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) { return fmi2Error; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[]) { return fmi2Error; }
