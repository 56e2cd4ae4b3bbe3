/* The FMI 3.0 twin of ct_planar2.c (arrays): value references 0 omega, 1 xi (Float64 parameters),
   2 variant (Int32 parameter), 3 q[2], 4 dq[2], 5 q_d[2], 6 dq_d[2], 7 ddq_d[2] (inputs), 8 tau[2]
   (output, direct feedthrough), 100 time. Declared without fmi3Functions.h: the unused entry points
   are the weak stubs of fmi3_stubs.c. No Event Mode; the call sequence is enforced; nValues checked. */
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include "ct_planar2.h"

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
    double omega, xi, in[5][2], tau[2], t; int32_t variant; int state; void* env; fmi3LogMessageCallback logger;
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
    if (eventMode) {
        if (log) log(env, fmi3Error, "logStatusError", "Event Mode is not supported");
        return NULL;
    }
    if (!token || strcmp(token, "{5e2c8a1d-3b7f-4d9e-a1c6-8f0b2d4e6a7c}") != 0) {
        if (log) log(env, fmi3Error, "logStatusError", "wrong instantiation token");
        return NULL;
    }
    Model* m = calloc(1, sizeof(Model));
    m->omega = 20.0; m->xi = 1.0; m->state = Instantiated; m->env = env; m->logger = log;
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
    m->state = StepMode; return fmi3OK;
}
fmi3Status fmi3Terminate(fmi3Instance c) {
    Model* m = c;
    REQUIRE(m, m->state == StepMode, "Illegal call sequence: fmi3Terminate");
    m->state = Terminated; return fmi3OK;
}
fmi3Status fmi3Reset(fmi3Instance c) { return fmi3OK; }
static double* slot(Model* m, fmi3ValueReference vr, size_t* n) {
    if (vr == 0) { *n = 1; return &m->omega; }
    if (vr == 1) { *n = 1; return &m->xi; }
    if (vr >= 3 && vr <= 7) { *n = 2; return m->in[vr - 3]; }
    if (vr == 8) { *n = 2; return m->tau; }
    if (vr == 100) { *n = 1; return &m->t; }
    return NULL;
}
fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 v[], size_t nv) {
    Model* m = c;
    size_t k = 0;
    REQUIRE(m, m->state != Instantiated, "Illegal call sequence: fmi3GetFloat64 before initialisation");
    ct_planar2(m->in[0], m->in[1], m->in[2], m->in[3], m->in[4], m->omega, m->xi, m->variant, m->tau);
    for (size_t i = 0; i < nvr; i++) {
        size_t n; double* p = slot(m, vr[i], &n);
        REQUIRE(m, p && k + n <= nv, "fmi3GetFloat64: unknown value reference or too few values");
        for (size_t j = 0; j < n; j++) v[k++] = p[j];
    }
    REQUIRE(m, k == nv, "fmi3GetFloat64: nValues does not match");
    return fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 v[], size_t nv) {
    Model* m = c;
    size_t k = 0;
    REQUIRE(m, m->state != Terminated, "Illegal call sequence: fmi3SetFloat64 after fmi3Terminate");
    for (size_t i = 0; i < nvr; i++) {
        size_t n; double* p = slot(m, vr[i], &n);
        REQUIRE(m, p && vr[i] != 8 && vr[i] != 100 && k + n <= nv, "fmi3SetFloat64: not settable");
        REQUIRE(m, vr[i] >= 3 || m->state != StepMode, "fmi3SetFloat64: omega and xi are fixed after initialisation");
        for (size_t j = 0; j < n; j++) p[j] = v[k++];
    }
    REQUIRE(m, k == nv, "fmi3SetFloat64: nValues does not match");
    return fmi3OK;
}
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 v[], size_t nv) {
    Model* m = c;
    REQUIRE(m, nvr == nv, "fmi3GetInt32: nValues does not match");
    for (size_t i = 0; i < nvr; i++) { REQUIRE(m, vr[i] == 2, "fmi3GetInt32: unknown value reference"); v[i] = m->variant; }
    return fmi3OK;
}
fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 v[], size_t nv) {
    Model* m = c;
    REQUIRE(m, nvr == nv, "fmi3SetInt32: nValues does not match");
    for (size_t i = 0; i < nvr; i++) {
        REQUIRE(m, vr[i] == 2 && m->state != StepMode, "fmi3SetInt32: variant is a fixed parameter");
        m->variant = v[i];
    }
    return fmi3OK;
}
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSet, fmi3Boolean* event,
                      fmi3Boolean* terminate, fmi3Boolean* early, fmi3Float64* last) {
    Model* m = c;
    REQUIRE(m, m->state == StepMode, "Illegal call sequence: fmi3DoStep outside Step Mode");
    REQUIRE(m, h > 0 && fabs(t - m->t) <= 1e-9 * fmax(1.0, fabs(t)), "fmi3DoStep: not at the FMU's time");
    m->t = t + h;
    *event = false; *terminate = false; *early = false; *last = t + h;
    return fmi3OK;
}
