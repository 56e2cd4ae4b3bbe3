/* A third-party-style FMI 2.0 co-simulation FMU for the tests: x' = -k x + u, y = x, integrated
   exactly over any step (so split steps give the same answer). Variables (value references):
   0 k (Real, tunable parameter), 1 u (Real input), 2 y (Real output, no feedthrough; initial exact:
   a start set before initialisation is the initial state, as the Reference FMUs' BouncingBall's h),
   3 x0 (Real parameter), 4 n (Integer output: steps taken), 5 hold (Boolean parameter: u ignored),
   6 label (String parameter), 7 t_stop (Real parameter: the FMU asks to stop there: the step
   that would pass it ends at t_stop with fmi2Discard, and fmi2Terminated reads true),
   8 phase (Enumeration parameter of type Phase: a = 1, b = 2, c = 3; tunable), 9 level (Enumeration
   output of type Phase: 1 + (phase + n) % 3); FMI 2.0 transfers enumerations as Integer;
   10 yu (Real output = u, direct feedthrough: read after u is set in the same instant),
   11 stop_after (Boolean parameter: the step that reaches t_stop is made whole, and then it is
   fmi2Discard with fmi2Terminated and the last successful time its end, as the Reference FMUs'
   Stair ends).
   As strict as the standard asks of an FMU: the instantiation token (GUID) and the callbacks are
   checked, the call sequence is enforced (Instantiated -> InitializationMode -> StepMode ->
   Terminated), x0 is fixed once initialised, doStep only at the FMU's own time, within the
   experiment's stop time and with a true fmi2Boolean flag, |u| < 1e6 (a set outside is refused:
   a unit that fails fmi2SetReal; u >= 1e5 is taken with fmi2Warning, u <= -1e5 is not taken:
   fmi2Discard), and every refusal is reported through the logger callback. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

enum { Instantiated, InitializationMode, StepMode, Terminated };
typedef struct {
    double k, u, x, x0, t, t_stop, stop; int n, phase, hold, stop_after, terminated, stop_defined; char label[64];
    int state; fmi2CallbackFunctions cbs; const fmi2CallbackFunctions* cb; char name[64];
} Model;

static fmi2Status refuse(Model* m, const char* why) {
    if (m->cb && m->cb->logger) m->cb->logger(m->cb->componentEnvironment, m->name, fmi2Error, "logStatusError", why);
    return fmi2Error;
}
#define REQUIRE(m, cond, why) do { if (!(cond)) return refuse((m), (why)); } while (0)

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions* cb, fmi2Boolean visible, fmi2Boolean logging) {
    if (!cb || !cb->logger || !cb->allocateMemory || !cb->freeMemory) return NULL;
    if (type != fmi2CoSimulation || !guid || strcmp(guid, "{6b1e3c2a-0d2e-4a8e-9f51-1c1d2a3b4c5d}") != 0) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError", "wrong GUID or FMU type");
        return NULL;
    }
    Model* m = calloc(1, sizeof(Model));
    if (!m) return NULL;
    m->k = 1.0; m->u = 1.0; m->x0 = 0.0; m->t_stop = 1e300; m->phase = 1;
    strcpy(m->label, "none");
    m->cbs = *cb; m->cb = &m->cbs;  /* a copy: the importer's struct need not outlive this call */
    m->state = Instantiated;
    strncpy(m->name, name ? name : "", 63);
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real start, fmi2Boolean sd,
                               fmi2Real stop) {
    Model* m = c;
    REQUIRE(m, m->state == Instantiated, "Illegal call sequence: fmi2SetupExperiment");
    REQUIRE(m, !sd || stop >= start, "fmi2SetupExperiment: stopTime before startTime");
    m->t = start; m->stop_defined = sd; m->stop = stop; return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Model* m = c;
    REQUIRE(m, m->state == Instantiated, "Illegal call sequence: fmi2EnterInitializationMode");
    m->state = InitializationMode; return fmi2OK;
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Model* m = c;
    REQUIRE(m, m->state == InitializationMode, "Illegal call sequence: fmi2ExitInitializationMode");
    m->x = m->x0; m->state = StepMode; return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) {
    Model* m = c;
    REQUIRE(m, m->state == StepMode, "Illegal call sequence: fmi2Terminate");
    m->state = Terminated; return fmi2OK;
}
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Model* m = c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
            case 0: v[i] = m->k; break;
            case 1: v[i] = m->u; break;
            case 2: v[i] = m->x; break;
            case 3: v[i] = m->x0; break;
            case 7: v[i] = m->t_stop; break;
            case 10: v[i] = m->u; break;
            default: return fmi2Error;
        }
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Model* m = c;
    REQUIRE(m, m->state != Terminated, "Illegal call sequence: fmi2SetReal after fmi2Terminate");
    fmi2Status st = fmi2OK;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
            case 0: m->k = v[i]; break;
            case 1: REQUIRE(m, fabs(v[i]) < 1e6, "fmi2SetReal: u out of range (|u| >= 1e6)");
                    if (v[i] <= -1e5) {  /* not taken */
                        m->cb->logger(m->cb->componentEnvironment, m->name, fmi2Discard, "logStatusDiscard",
                                      "fmi2SetReal: u <= -1e5 discarded");
                        return fmi2Discard;
                    }
                    if (v[i] >= 1e5) {  /* taken, with a warning */
                        m->cb->logger(m->cb->componentEnvironment, m->name, fmi2Warning, "logStatusWarning",
                                      "fmi2SetReal: u >= 1e5");
                        st = fmi2Warning;
                    }
                    m->u = v[i]; break;
            case 2: REQUIRE(m, m->state == Instantiated, "fmi2SetReal: y is set only before initialisation");
                    m->x0 = v[i]; break;  /* y's start (initial exact): the initial state, as BouncingBall's h */
            case 3: REQUIRE(m, m->state != StepMode, "fmi2SetReal: x0 is fixed after initialisation");
                    m->x0 = v[i]; break;
            case 7: REQUIRE(m, m->state != StepMode, "fmi2SetReal: t_stop is fixed after initialisation");
                    m->t_stop = v[i]; break;
            default: return fmi2Error;
        }
    }
    return st;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Model* m = c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
            case 4: v[i] = m->n; break;
            case 8: v[i] = m->phase; break;
            case 9: v[i] = 1 + (m->phase + m->n) % 3; break;
            default: return refuse(m, "fmi2GetInteger: not an Integer or Enumeration");
        }
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Model* m = c;
    for (size_t i = 0; i < n; i++) {
        REQUIRE(m, vr[i] == 8, "fmi2SetInteger: not an Integer or Enumeration parameter");
        REQUIRE(m, v[i] >= 1 && v[i] <= 3, "fmi2SetInteger: phase is not an item of Phase");
        m->phase = v[i];
    }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 5 && vr[i] != 11) return fmi2Error;
        v[i] = vr[i] == 5 ? ((Model*)c)->hold : ((Model*)c)->stop_after;
    }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Model* m = c;
    for (size_t i = 0; i < n; i++) {
        REQUIRE(m, vr[i] == 5 || vr[i] == 11, "fmi2SetBoolean: not a Boolean parameter");
        REQUIRE(m, m->state != StepMode, "fmi2SetBoolean: the Boolean parameters are fixed after initialisation");
        if (vr[i] == 5) m->hold = v[i]; else m->stop_after = v[i];
    }
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] != 6) return fmi2Error; v[i] = ((Model*)c)->label; }
    return fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 6) return fmi2Error;
        strncpy(((Model*)c)->label, v[i], 63);
    }
    return fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSet) {
    Model* m = c;
    REQUIRE(m, m->state == StepMode, "Illegal call sequence: fmi2DoStep outside Step Mode");
    REQUIRE(m, fabs(t - m->t) <= 1e-9 * fmax(1.0, fabs(t)), "fmi2DoStep: currentCommunicationPoint is not the FMU's time");
    REQUIRE(m, h > 0, "fmi2DoStep: communicationStepSize must be > 0");
    REQUIRE(m, noSet == fmi2True || noSet == fmi2False, "fmi2DoStep: noSetFMUStatePriorToCurrentPoint is not an fmi2Boolean");
    REQUIRE(m, !m->stop_defined || t + h <= m->stop + 1e-9 * fmax(1.0, fabs(m->stop)),
            "fmi2DoStep: beyond the experiment's stop time");
    REQUIRE(m, !m->terminated, "Illegal call sequence: fmi2DoStep after the FMU asked to terminate");
    int stop = m->stop_after ? t + h >= m->t_stop - 1e-12 : t + h > m->t_stop + 1e-12;
    if (stop && !m->stop_after) h = fmax(m->t_stop - t, 0.0);  /* as far as the FMU goes */
    double u = m->hold ? 0.0 : m->u;
    if (m->k != 0.0) m->x = u / m->k + (m->x - u / m->k) * exp(-m->k * h);
    else m->x += u * h;
    m->t = t + h;
    if (stop) {  /* no log message: one from doStep crashed fmpy.simulate_fmu now and then (seen here) */
        m->terminated = 1;
        if (m->stop_after) m->n += 1;  /* the step was made whole */
        return fmi2Discard;
    }
    m->n += 1;
    return fmi2OK;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* v) {
    Model* m = c;
    REQUIRE(m, s == fmi2Terminated, "fmi2GetBooleanStatus: only fmi2Terminated");
    *v = m->terminated; return fmi2OK;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* v) {
    Model* m = c;
    REQUIRE(m, s == fmi2LastSuccessfulTime, "fmi2GetRealStatus: only fmi2LastSuccessfulTime");
    *v = m->t; return fmi2OK;
}

#define UNSUPPORTED(name, ...) fmi2Status name(__VA_ARGS__) { return fmi2Error; }
UNSUPPORTED(fmi2GetFMUstate, fmi2Component c, fmi2FMUstate* s)
UNSUPPORTED(fmi2SetFMUstate, fmi2Component c, fmi2FMUstate s)
UNSUPPORTED(fmi2FreeFMUstate, fmi2Component c, fmi2FMUstate* s)
UNSUPPORTED(fmi2SerializedFMUstateSize, fmi2Component c, fmi2FMUstate s, size_t* n)
UNSUPPORTED(fmi2SerializeFMUstate, fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
UNSUPPORTED(fmi2DeSerializeFMUstate, fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* s)
UNSUPPORTED(fmi2GetDirectionalDerivative, fmi2Component c, const fmi2ValueReference a[], size_t na,
            const fmi2ValueReference b[], size_t nb, const fmi2Real dv[], fmi2Real r[])
UNSUPPORTED(fmi2EnterEventMode, fmi2Component c)
UNSUPPORTED(fmi2NewDiscreteStates, fmi2Component c, fmi2EventInfo* e)
UNSUPPORTED(fmi2EnterContinuousTimeMode, fmi2Component c)
UNSUPPORTED(fmi2CompletedIntegratorStep, fmi2Component c, fmi2Boolean b, fmi2Boolean* e, fmi2Boolean* t)
UNSUPPORTED(fmi2SetTime, fmi2Component c, fmi2Real t)
UNSUPPORTED(fmi2SetContinuousStates, fmi2Component c, const fmi2Real x[], size_t n)
UNSUPPORTED(fmi2GetDerivatives, fmi2Component c, fmi2Real d[], size_t n)
UNSUPPORTED(fmi2GetEventIndicators, fmi2Component c, fmi2Real e[], size_t n)
UNSUPPORTED(fmi2GetContinuousStates, fmi2Component c, fmi2Real x[], size_t n)
UNSUPPORTED(fmi2GetNominalsOfContinuousStates, fmi2Component c, fmi2Real x[], size_t n)
UNSUPPORTED(fmi2SetRealInputDerivatives, fmi2Component c, const fmi2ValueReference vr[], size_t n,
            const fmi2Integer o[], const fmi2Real v[])
UNSUPPORTED(fmi2GetRealOutputDerivatives, fmi2Component c, const fmi2ValueReference vr[], size_t n,
            const fmi2Integer o[], fmi2Real v[])
UNSUPPORTED(fmi2CancelStep, fmi2Component c)
UNSUPPORTED(fmi2GetStatus, fmi2Component c, const fmi2StatusKind s, fmi2Status* v)
UNSUPPORTED(fmi2GetIntegerStatus, fmi2Component c, const fmi2StatusKind s, fmi2Integer* v)
UNSUPPORTED(fmi2GetStringStatus, fmi2Component c, const fmi2StatusKind s, fmi2String* v)
