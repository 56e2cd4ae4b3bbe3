/* A third-party-style FMI 3.0 co-simulation FMU that declares Event Mode (hasEventMode="true"):
   x' = u, and a time event every T seconds (t_j = j T, j >= 1) that halves x and counts itself.
   Value references: 0 time, 1 u (Float64 input), 2 x (Float64 output), 3 count (Int32 output),
   4 T (Float64 fixed parameter, > 0), 5 x0 (Float64 fixed parameter).
   - Instantiated with eventModeUsed = false, it handles each event inside doStep at its exact
     time and never sets eventHandlingNeeded.
   - With eventModeUsed = true (and no early return), a step across an event ends with
     eventHandlingNeeded = true and the event is applied at the step's end by
     fmi3UpdateDiscreteStates in Event Mode; doStep is refused until the importer has entered Event
     Mode, updated the discrete states and entered Step Mode again (FMI 3.0, 4.2.4).
   As strict as the standard's reference FMUs: the call sequence enforced, fixed parameters only
   before initialisation ends, doStep only at the FMU's own time, nValues checked, every refusal
   logged through the logger callback. The other entry points: the weak stubs of fmi3_stubs.c. */
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

typedef void* fmi3Instance;
typedef uint32_t fmi3ValueReference;
typedef const char* fmi3String;
enum { fmi3OK = 0, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal };
typedef int fmi3Status;
typedef void (*fmi3LogMessageCallback)(void* env, fmi3Status status, fmi3String category, fmi3String message);
enum { Instantiated, InitializationMode, StepMode, EventMode, Terminated };

typedef struct {
    double u, x, x0, T, t; int32_t count; long next; /* the next event is t_next = next * T */
    bool event_mode_used, pending, updated; int state; void* env; fmi3LogMessageCallback logger;
} Model;

static fmi3Status refuse(Model* m, const char* why) {
    if (m->logger) m->logger(m->env, fmi3Error, "logStatusError", why);
    return fmi3Error;
}
#define REQUIRE(m, cond, why) do { if (!(cond)) return refuse((m), (why)); } while (0)

static void apply_event(Model* m) { m->x *= 0.5; m->count += 1; m->next += 1; }

const char* fmi3GetVersion(void) { return "3.0"; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, bool on, size_t n, const fmi3String cat[]) { return fmi3OK; }
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res, bool visible,
        bool logging, bool eventMode, bool early, const fmi3ValueReference req[], size_t nreq,
        void* env, void* logger, void* intermediate) {
    fmi3LogMessageCallback log = (fmi3LogMessageCallback)logger;
    if (!token || strcmp(token, "{5d1c9e7a-3b2f-4a86-9c0d-7e6f5a4b3c2d}") != 0) {
        if (log) log(env, fmi3Error, "logStatusError", "wrong instantiation token");
        return NULL;
    }
    Model* m = calloc(1, sizeof(Model));
    m->u = 1.0; m->T = 0.0033; m->next = 1;
    m->event_mode_used = eventMode; m->state = Instantiated; m->env = env; m->logger = log;
    return m;
}
void fmi3FreeInstance(fmi3Instance c) { free(c); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, bool td, double tol, double start, bool sd, double stop) {
    Model* m = c;
    REQUIRE(m, m->state == Instantiated, "Illegal call sequence: fmi3EnterInitializationMode");
    m->t = start; m->state = InitializationMode; return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    Model* m = c;
    REQUIRE(m, m->state == InitializationMode, "Illegal call sequence: fmi3ExitInitializationMode");
    REQUIRE(m, m->T > 0, "T must be > 0");
    m->x = m->x0; m->next = (long)floor(m->t / m->T) + 1;
    m->state = StepMode; return fmi3OK;
}
fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    Model* m = c;
    REQUIRE(m, m->event_mode_used, "Illegal call sequence: fmi3EnterEventMode, but Event Mode was not asked for");
    REQUIRE(m, m->state == StepMode, "Illegal call sequence: fmi3EnterEventMode outside Step Mode");
    m->state = EventMode; m->updated = false; return fmi3OK;
}
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, bool* needUpdate, bool* terminate, bool* nominalsChanged,
                                    bool* valuesChanged, bool* nextDefined, double* next) {
    Model* m = c;
    REQUIRE(m, m->state == EventMode, "Illegal call sequence: fmi3UpdateDiscreteStates outside Event Mode");
    if (m->pending) { apply_event(m); m->pending = false; }
    m->updated = true;
    *needUpdate = false; *terminate = false; *nominalsChanged = false; *valuesChanged = true;
    *nextDefined = true; *next = (double)m->next * m->T;
    return fmi3OK;
}
fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    Model* m = c;
    REQUIRE(m, m->state == EventMode && m->updated, "Illegal call sequence: fmi3EnterStepMode before fmi3UpdateDiscreteStates");
    m->state = StepMode; return fmi3OK;
}
fmi3Status fmi3Terminate(fmi3Instance c) {
    Model* m = c;
    REQUIRE(m, m->state == StepMode || m->state == EventMode, "Illegal call sequence: fmi3Terminate");
    m->state = Terminated; return fmi3OK;
}
fmi3Status fmi3Reset(fmi3Instance c) { return fmi3OK; }

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, double v[], size_t nv) {
    Model* m = c;
    REQUIRE(m, nvr == nv, "fmi3GetFloat64: nValues must equal nValueReferences");
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
            case 0: v[i] = m->t; break;
            case 1: v[i] = m->u; break;
            case 2: v[i] = m->x; break;
            case 4: v[i] = m->T; break;
            case 5: v[i] = m->x0; break;
            default: return refuse(m, "fmi3GetFloat64: not a Float64");
        }
    }
    return fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const double v[], size_t nv) {
    Model* m = c;
    REQUIRE(m, nvr == nv, "fmi3SetFloat64: nValues must equal nValueReferences");
    REQUIRE(m, m->state != Terminated, "Illegal call sequence: set after fmi3Terminate");
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == 1) { m->u = v[i]; continue; }
        REQUIRE(m, vr[i] == 4 || vr[i] == 5, "fmi3SetFloat64: not a Float64 input or parameter");
        REQUIRE(m, m->state == Instantiated || m->state == InitializationMode,
                "fmi3SetFloat64: T and x0 are fixed after initialisation");
        if (vr[i] == 4) m->T = v[i]; else m->x0 = v[i];
    }
    return fmi3OK;
}
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, int32_t v[], size_t nv) {
    Model* m = c;
    REQUIRE(m, nvr == nv, "fmi3GetInt32: nValues must equal nValueReferences");
    for (size_t i = 0; i < nvr; i++) { REQUIRE(m, vr[i] == 3, "fmi3GetInt32: not an Int32"); v[i] = m->count; }
    return fmi3OK;
}
fmi3Status fmi3DoStep(fmi3Instance c, double t, double h, bool noSet, bool* event, bool* terminate, bool* early,
                      double* last) {
    Model* m = c;
    REQUIRE(m, m->state == StepMode, "Illegal call sequence: fmi3DoStep outside Step Mode");
    REQUIRE(m, !m->pending, "Illegal call sequence: fmi3DoStep with an event pending (fmi3EnterEventMode first)");
    REQUIRE(m, fabs(t - m->t) <= 1e-9 * fmax(1.0, fabs(t)), "fmi3DoStep: currentCommunicationPoint is not the FMU's time");
    REQUIRE(m, h > 0, "fmi3DoStep: communicationStepSize must be > 0");
    double end = t + h, now = t;
    if (m->event_mode_used) {  /* no early return: the event waits for the end of the step */
        m->x += m->u * (end - now);
        m->pending = (double)m->next * m->T <= end;
    } else {
        while ((double)m->next * m->T <= end) {  /* each event at its own time */
            double te = (double)m->next * m->T;
            m->x += m->u * (te - now); now = te;
            apply_event(m);
        }
        m->x += m->u * (end - now);
    }
    m->t = end;
    *event = m->pending; *terminate = false; *early = false; *last = end;
    return fmi3OK;
}
