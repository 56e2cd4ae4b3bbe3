/* A third-party-style FMI 3.0 co-simulation FMU for the tests, with array variables:
   x' = -k x + u (x, u in R^2), y = x, integrated exactly over any step. Value references:
   0 k (Float64 tunable parameter), 1 u[2] (input), 2 y[2] (output, no feedthrough),
   3 x0[2] (parameter), 4 n (Int32 output: steps), 5 hold (Boolean parameter), 6 label (String),
   7 time (independent), 8 t_stop (Float64 parameter: the step that reaches it is done, and
   doStep sets terminateSimulation; no doStep after that). A step that ends with |y| > 1000 is
   made, with fmi3Warning and a message. Declared here without fmi3Functions.h: the unused entry points are
   the weak stubs of fmi3_stubs.c (the loader needs every symbol).
   As strict as the standard's reference FMUs: no Event Mode (instantiation with eventModeUsed
   fails), the call sequence is enforced (Instantiated -> InitializationMode -> StepMode ->
   Terminated), fixed parameters only before initialisation ends, doStep only at the FMU's own
   time, and every refusal is logged through the logger callback. */
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

typedef void* fmi3Instance;
typedef uint32_t fmi3ValueReference;
typedef double fmi3Float64;
typedef int32_t fmi3Int32;
typedef bool fmi3Boolean;
typedef const char* fmi3String;
enum { fmi3OK = 0, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal };
typedef int fmi3Status;

typedef void (*fmi3LogMessageCallback)(void* env, fmi3Status status, fmi3String category, fmi3String message);
enum { Instantiated, InitializationMode, StepMode, Terminated };

typedef struct {
    double k, u[2], x[2], x0[2], t, t_stop; int32_t n; bool hold, terminated; char label[64];
    int state; void* env; fmi3LogMessageCallback logger;
} Model;

static fmi3Status refuse(Model* m, const char* why) {
    if (m->logger) m->logger(m->env, fmi3Error, "logStatusError", why);
    return fmi3Error;
}
#define REQUIRE(m, cond, why) do { if (!(cond)) return refuse((m), (why)); } while (0)

const char* fmi3GetVersion(void) { return "3.0"; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String cat[]) { return fmi3OK; }
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
        fmi3Boolean logging, fmi3Boolean eventMode, fmi3Boolean early, const fmi3ValueReference req[], size_t nreq,
        void* env, void* logger, void* intermediate) {
    fmi3LogMessageCallback log = (fmi3LogMessageCallback)logger;
    if (eventMode) {  /* as the reference FMUs: this FMU has no Event Mode */
        if (log) log(env, fmi3Error, "logStatusError", "Event Mode is not supported");
        return NULL;
    }
    if (!token || strcmp(token, "{2f8a6c1e-7b3d-4e59-a0c2-9d8e7f6a5b4c}") != 0) {
        if (log) log(env, fmi3Error, "logStatusError", "wrong instantiation token");
        return NULL;
    }
    Model* m = calloc(1, sizeof(Model));
    m->k = 1.0; m->u[0] = m->u[1] = 1.0; m->t_stop = 1e300;
    strcpy(m->label, "none");
    m->state = Instantiated; m->env = env; m->logger = log;
    return m;
}
void fmi3FreeInstance(fmi3Instance c) { free(c); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean td, fmi3Float64 tol, fmi3Float64 start,
                                       fmi3Boolean sd, fmi3Float64 stop) {
    Model* m = c;
    REQUIRE(m, m->state == Instantiated, "Illegal call sequence: fmi3EnterInitializationMode");
    m->t = start; m->state = InitializationMode; return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    Model* m = c;
    REQUIRE(m, m->state == InitializationMode, "Illegal call sequence: fmi3ExitInitializationMode");
    m->x[0] = m->x0[0]; m->x[1] = m->x0[1]; m->state = StepMode; return fmi3OK;
}
fmi3Status fmi3Terminate(fmi3Instance c) {
    Model* m = c;
    REQUIRE(m, m->state == StepMode, "Illegal call sequence: fmi3Terminate");
    m->state = Terminated; return fmi3OK;
}
fmi3Status fmi3Reset(fmi3Instance c) { return fmi3OK; }

static double* slot(Model* m, fmi3ValueReference vr, size_t* n) {
    switch (vr) {
        case 0: *n = 1; return &m->k;
        case 1: *n = 2; return m->u;
        case 2: *n = 2; return m->x;
        case 3: *n = 2; return m->x0;
        case 7: *n = 1; return &m->t;
        case 8: *n = 1; return &m->t_stop;
        default: return NULL;
    }
}
fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 v[], size_t nv) {
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        size_t n; double* p = slot(c, vr[i], &n);
        if (!p || k + n > nv) return fmi3Error;
        for (size_t j = 0; j < n; j++) v[k++] = p[j];
    }
    return k == nv ? fmi3OK : fmi3Error;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 v[], size_t nv) {
    Model* m = c;
    size_t k = 0;
    REQUIRE(m, m->state != Terminated, "Illegal call sequence: fmi3SetFloat64 after fmi3Terminate");
    for (size_t i = 0; i < nvr; i++) {
        size_t n; double* p = slot(c, vr[i], &n);
        if (!p || vr[i] == 2 || vr[i] == 7 || k + n > nv) return refuse(m, "fmi3SetFloat64: not settable");
        REQUIRE(m, (vr[i] != 3 && vr[i] != 8) || m->state != StepMode,
                "fmi3SetFloat64: x0 and t_stop are fixed after initialisation");
        for (size_t j = 0; j < n; j++) p[j] = v[k++];
    }
    return k == nv ? fmi3OK : fmi3Error;
}
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 v[], size_t nv) {
    for (size_t i = 0; i < nvr; i++) { if (vr[i] != 4) return fmi3Error; v[i] = ((Model*)c)->n; }
    return fmi3OK;
}
fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean v[], size_t nv) {
    for (size_t i = 0; i < nvr; i++) { if (vr[i] != 5) return fmi3Error; v[i] = ((Model*)c)->hold; }
    return fmi3OK;
}
fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean v[], size_t nv) {
    for (size_t i = 0; i < nvr; i++) { if (vr[i] != 5) return fmi3Error; ((Model*)c)->hold = v[i]; }
    return fmi3OK;
}
fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3String v[], size_t nv) {
    for (size_t i = 0; i < nvr; i++) { if (vr[i] != 6) return fmi3Error; v[i] = ((Model*)c)->label; }
    return fmi3OK;
}
fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3String v[], size_t nv) {
    for (size_t i = 0; i < nvr; i++) { if (vr[i] != 6) return fmi3Error; strncpy(((Model*)c)->label, v[i], 63); }
    return fmi3OK;
}
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSet, fmi3Boolean* event,
                      fmi3Boolean* terminate, fmi3Boolean* early, fmi3Float64* last) {
    Model* m = c;
    REQUIRE(m, m->state == StepMode, "Illegal call sequence: fmi3DoStep outside Step Mode");
    REQUIRE(m, fabs(t - m->t) <= 1e-9 * fmax(1.0, fabs(t)), "fmi3DoStep: currentCommunicationPoint is not the FMU's time");
    REQUIRE(m, h > 0, "fmi3DoStep: communicationStepSize must be > 0");
    REQUIRE(m, !m->terminated, "Illegal call sequence: fmi3DoStep after terminateSimulation");
    for (int j = 0; j < 2; j++) {
        double u = m->hold ? 0.0 : m->u[j];
        m->x[j] = u / m->k + (m->x[j] - u / m->k) * exp(-m->k * h);
    }
    m->t = t + h; m->n += 1;
    m->terminated = t + h >= m->t_stop - 1e-12;
    *event = false; *terminate = m->terminated; *early = false; *last = t + h;
    if (fabs(m->x[0]) > 1e3 || fabs(m->x[1]) > 1e3) {  /* a warning with its message, the step made */
        if (m->logger) m->logger(m->env, fmi3Warning, "logStatusWarning", "fmi3DoStep: |y| > 1000");
        return fmi3Warning;
    }
    return fmi3OK;
}

