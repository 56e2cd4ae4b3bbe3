/* A third-party-style FMI 3.0 co-simulation FMU for the tests with a variable of every type. Each
   input has an output computed from it and the number of steps n at every doStep (discrete, no
   feedthrough); value references:
     0 time (independent)
     inputs   1 f32_in Float32, 2 i8_in Int8, 3 u16_in UInt16, 4 i64_in Int64, 5 b_in Boolean,
              6 e_in Enumeration (Mode: a = 1, b = 2, c = 3), 7 s_in String, 8 bin_in Binary
     outputs  11 f32 = f32_in * (n + 1) (in float32), 12 i8 = i8_in + n % 10, 13 u16 = 2 u16_in,
              14 i64 = gain i64_in + n, 15 b = b_in xor (n odd), 16 e = 1 + (e_in + n) % 3,
              17 s = s_in "#" n, 18 bin = [n % 256, length of bin_in, bin_in...], 19 n (UInt32)
     params   20 gain (Int32, tunable), 21 tag (String, fixed), 22 m (UInt64 structural parameter:
              start 3, at most 8, set only in Configuration Mode, as the reference FMUs do)
     and      23 arr (Float64 output of m elements, its size given by m): arr[j] = n + j / 2
   As strict as the standard's reference FMUs: no Event Mode, the call sequence enforced, each
   fmi3Get/Set of a type only for variables of that type (nValues checked), outputs never set,
   fixed parameters only before initialisation ends, doStep only at the FMU's own time; every
   refusal is logged through the logger callback. */
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void* fmi3Instance;
typedef uint32_t fmi3ValueReference;
typedef const char* fmi3String;
typedef const uint8_t* fmi3Binary;
enum { fmi3OK = 0, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal };
typedef int fmi3Status;
typedef void (*fmi3LogMessageCallback)(void* env, fmi3Status status, fmi3String category, fmi3String message);
enum { Instantiated, ConfigurationMode, InitializationMode, StepMode, Terminated };

typedef struct {
    float f32_in, f32; int8_t i8_in, i8; uint16_t u16_in, u16; int64_t i64_in, i64, e_in, e; bool b_in, b;
    char s_in[64], s[96], tag[64]; uint8_t bin_in[32], bin[34]; size_t bin_in_n, bin_n; uint32_t n; int32_t gain;
    uint64_t m_size; double t; int state; void* env; fmi3LogMessageCallback logger;
} Model;

static fmi3Status refuse(Model* m, const char* why) {
    if (m->logger) m->logger(m->env, fmi3Error, "logStatusError", why);
    return fmi3Error;
}
#define REQUIRE(m, cond, why) do { if (!(cond)) return refuse((m), (why)); } while (0)

static void outputs(Model* m) {
    m->f32 = m->f32_in * (float)(m->n + 1);
    m->i8 = (int8_t)(m->i8_in + (int)(m->n % 10));
    m->u16 = (uint16_t)(2 * m->u16_in);
    m->i64 = m->gain * m->i64_in + (int64_t)m->n;
    m->b = m->b_in != (m->n % 2 == 1);
    m->e = 1 + (m->e_in + (int64_t)m->n) % 3;
    snprintf(m->s, sizeof m->s, "%s#%u", m->s_in, (unsigned)m->n);
    m->bin[0] = (uint8_t)(m->n % 256); m->bin[1] = (uint8_t)m->bin_in_n;
    memcpy(m->bin + 2, m->bin_in, m->bin_in_n); m->bin_n = 2 + m->bin_in_n;
}

const char* fmi3GetVersion(void) { return "3.0"; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, bool on, size_t n, const fmi3String cat[]) { return fmi3OK; }
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res, bool visible,
        bool logging, bool eventMode, bool early, const fmi3ValueReference req[], size_t nreq,
        void* env, void* logger, void* intermediate) {
    fmi3LogMessageCallback log = (fmi3LogMessageCallback)logger;
    if (eventMode) {
        if (log) log(env, fmi3Error, "logStatusError", "Event Mode is not supported");
        return NULL;
    }
    if (!token || strcmp(token, "{8c3f1a2b-4d5e-4f60-9a7b-1c2d3e4f5a6b}") != 0) {
        if (log) log(env, fmi3Error, "logStatusError", "wrong instantiation token");
        return NULL;
    }
    Model* m = calloc(1, sizeof(Model));
    m->f32_in = 0.5f; m->i8_in = -3; m->u16_in = 7; m->i64_in = 1000; m->e_in = 1; m->gain = 1;
    m->m_size = 3; strcpy(m->s_in, "a"); strcpy(m->tag, "none"); m->bin_in[0] = 0; m->bin_in_n = 1;
    m->state = Instantiated; m->env = env; m->logger = log;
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
    outputs(m); m->state = StepMode; return fmi3OK;
}
fmi3Status fmi3Terminate(fmi3Instance c) {
    Model* m = c;
    REQUIRE(m, m->state == StepMode, "Illegal call sequence: fmi3Terminate");
    m->state = Terminated; return fmi3OK;
}
fmi3Status fmi3Reset(fmi3Instance c) { return fmi3OK; }

/* one getter and one setter per type: vr must be of that type, one value per vr */
#define CHECK_N(m, nvr, nv, what) REQUIRE(m, (nvr) == (nv), what ": nValues must equal nValueReferences")
#define SETTABLE(m) REQUIRE(m, m->state != Terminated && m->state != ConfigurationMode, \
                             "Illegal call sequence: set after fmi3Terminate or in Configuration Mode")

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    Model* m = c;
    REQUIRE(m, m->state == Instantiated, "Illegal call sequence: fmi3EnterConfigurationMode");
    m->state = ConfigurationMode; return fmi3OK;
}
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    Model* m = c;
    REQUIRE(m, m->state == ConfigurationMode, "Illegal call sequence: fmi3ExitConfigurationMode");
    m->state = Instantiated; return fmi3OK;
}
fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, double v[], size_t nv) {
    Model* m = c;
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        REQUIRE(m, vr[i] == 0 || vr[i] == 23, "fmi3GetFloat64: not a Float64");
        if (vr[i] == 0) { REQUIRE(m, k < nv, "fmi3GetFloat64: nValues too small"); v[k++] = m->t; continue; }
        REQUIRE(m, k + m->m_size <= nv, "fmi3GetFloat64: nValues too small for arr[m]");
        for (uint64_t j = 0; j < m->m_size; j++) v[k++] = (double)m->n + 0.5 * (double)j;
    }
    REQUIRE(m, k == nv, "fmi3GetFloat64: nValues is not the number of values");
    return fmi3OK;
}
fmi3Status fmi3GetUInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, uint64_t v[], size_t nv) {
    Model* m = c; CHECK_N(m, nvr, nv, "fmi3GetUInt64");
    for (size_t i = 0; i < nvr; i++) { REQUIRE(m, vr[i] == 22, "fmi3GetUInt64: not a UInt64"); v[i] = m->m_size; }
    return fmi3OK;
}
fmi3Status fmi3SetUInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const uint64_t v[], size_t nv) {
    Model* m = c; CHECK_N(m, nvr, nv, "fmi3SetUInt64");
    REQUIRE(m, m->state == ConfigurationMode, "fmi3SetUInt64: structural parameters can only be set in Configuration Mode");
    for (size_t i = 0; i < nvr; i++) {
        REQUIRE(m, vr[i] == 22, "fmi3SetUInt64: not a UInt64 structural parameter");
        REQUIRE(m, v[i] >= 1 && v[i] <= 8, "fmi3SetUInt64: m must be in 1..8");
        m->m_size = v[i];
    }
    return fmi3OK;
}
fmi3Status fmi3GetFloat32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, float v[], size_t nv) {
    Model* m = c; CHECK_N(m, nvr, nv, "fmi3GetFloat32");
    for (size_t i = 0; i < nvr; i++) {
        REQUIRE(m, vr[i] == 1 || vr[i] == 11, "fmi3GetFloat32: not a Float32");
        v[i] = vr[i] == 1 ? m->f32_in : m->f32;
    }
    return fmi3OK;
}
fmi3Status fmi3SetFloat32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const float v[], size_t nv) {
    Model* m = c; CHECK_N(m, nvr, nv, "fmi3SetFloat32"); SETTABLE(m);
    for (size_t i = 0; i < nvr; i++) { REQUIRE(m, vr[i] == 1, "fmi3SetFloat32: not a Float32 input"); m->f32_in = v[i]; }
    return fmi3OK;
}
#define INT_PAIR(T, CT, IN_VR, OUT_VR, IN, OUT)                                                              \
fmi3Status fmi3Get##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, CT v[], size_t nv) {       \
    Model* m = c; CHECK_N(m, nvr, nv, "fmi3Get" #T);                                                      \
    for (size_t i = 0; i < nvr; i++) {                                                                    \
        REQUIRE(m, vr[i] == IN_VR || vr[i] == OUT_VR, "fmi3Get" #T ": not an " #T);                       \
        v[i] = vr[i] == IN_VR ? (CT)m->IN : (CT)m->OUT;                                                     \
    }                                                                                                     \
    return fmi3OK;                                                                                        \
}                                                                                                         \
fmi3Status fmi3Set##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const CT v[], size_t nv) { \
    Model* m = c; CHECK_N(m, nvr, nv, "fmi3Set" #T); SETTABLE(m);                                          \
    for (size_t i = 0; i < nvr; i++) {                                                                    \
        REQUIRE(m, vr[i] == IN_VR, "fmi3Set" #T ": not an " #T " input");                                 \
        m->IN = v[i];                                                                                     \
    }                                                                                                     \
    return fmi3OK;                                                                                        \
}
INT_PAIR(Int8, int8_t, 2, 12, i8_in, i8)
INT_PAIR(UInt16, uint16_t, 3, 13, u16_in, u16)

/* Int64: i64_in, i64 and the enumeration e_in, e (an FMI 3 Enumeration is transferred as Int64) */
fmi3Status fmi3GetInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, int64_t v[], size_t nv) {
    Model* m = c; CHECK_N(m, nvr, nv, "fmi3GetInt64");
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
            case 4: v[i] = m->i64_in; break;
            case 14: v[i] = m->i64; break;
            case 6: v[i] = m->e_in; break;
            case 16: v[i] = m->e; break;
            default: return refuse(m, "fmi3GetInt64: not an Int64 or Enumeration");
        }
    }
    return fmi3OK;
}
fmi3Status fmi3SetInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const int64_t v[], size_t nv) {
    Model* m = c; CHECK_N(m, nvr, nv, "fmi3SetInt64"); SETTABLE(m);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == 4) m->i64_in = v[i];
        else if (vr[i] == 6) { REQUIRE(m, v[i] >= 1 && v[i] <= 3, "fmi3SetInt64: e_in is not an item of Mode"); m->e_in = v[i]; }
        else return refuse(m, "fmi3SetInt64: not an Int64 or Enumeration input");
    }
    return fmi3OK;
}
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, int32_t v[], size_t nv) {
    Model* m = c; CHECK_N(m, nvr, nv, "fmi3GetInt32");
    for (size_t i = 0; i < nvr; i++) { REQUIRE(m, vr[i] == 20, "fmi3GetInt32: not an Int32"); v[i] = m->gain; }
    return fmi3OK;
}
fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const int32_t v[], size_t nv) {
    Model* m = c; CHECK_N(m, nvr, nv, "fmi3SetInt32"); SETTABLE(m);
    for (size_t i = 0; i < nvr; i++) { REQUIRE(m, vr[i] == 20, "fmi3SetInt32: not an Int32 parameter"); m->gain = v[i]; }
    return fmi3OK;
}
fmi3Status fmi3GetUInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, uint32_t v[], size_t nv) {
    Model* m = c; CHECK_N(m, nvr, nv, "fmi3GetUInt32");
    for (size_t i = 0; i < nvr; i++) { REQUIRE(m, vr[i] == 19, "fmi3GetUInt32: not a UInt32"); v[i] = m->n; }
    return fmi3OK;
}
fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, bool v[], size_t nv) {
    Model* m = c; CHECK_N(m, nvr, nv, "fmi3GetBoolean");
    for (size_t i = 0; i < nvr; i++) {
        REQUIRE(m, vr[i] == 5 || vr[i] == 15, "fmi3GetBoolean: not a Boolean");
        v[i] = vr[i] == 5 ? m->b_in : m->b;
    }
    return fmi3OK;
}
fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const bool v[], size_t nv) {
    Model* m = c; CHECK_N(m, nvr, nv, "fmi3SetBoolean"); SETTABLE(m);
    for (size_t i = 0; i < nvr; i++) { REQUIRE(m, vr[i] == 5, "fmi3SetBoolean: not a Boolean input"); m->b_in = v[i]; }
    return fmi3OK;
}
fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3String v[], size_t nv) {
    Model* m = c; CHECK_N(m, nvr, nv, "fmi3GetString");
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
            case 7: v[i] = m->s_in; break;
            case 17: v[i] = m->s; break;
            case 21: v[i] = m->tag; break;
            default: return refuse(m, "fmi3GetString: not a String");
        }
    }
    return fmi3OK;
}
fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3String v[], size_t nv) {
    Model* m = c; CHECK_N(m, nvr, nv, "fmi3SetString"); SETTABLE(m);
    for (size_t i = 0; i < nvr; i++) {
        REQUIRE(m, v[i] != NULL, "fmi3SetString: a NULL string");
        if (vr[i] == 7) { REQUIRE(m, strlen(v[i]) < 64, "fmi3SetString: s_in too long"); strcpy(m->s_in, v[i]); }
        else if (vr[i] == 21) {
            REQUIRE(m, m->state != StepMode, "fmi3SetString: tag is fixed after initialisation");
            REQUIRE(m, strlen(v[i]) < 64, "fmi3SetString: tag too long"); strcpy(m->tag, v[i]);
        } else return refuse(m, "fmi3SetString: not a String input or parameter");
    }
    return fmi3OK;
}
fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t sizes[], fmi3Binary v[],
                         size_t nv) {
    Model* m = c; CHECK_N(m, nvr, nv, "fmi3GetBinary");
    for (size_t i = 0; i < nvr; i++) {
        REQUIRE(m, vr[i] == 8 || vr[i] == 18, "fmi3GetBinary: not a Binary");
        v[i] = vr[i] == 8 ? m->bin_in : m->bin; sizes[i] = vr[i] == 8 ? m->bin_in_n : m->bin_n;
    }
    return fmi3OK;
}
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t sizes[],
                         const fmi3Binary v[], size_t nv) {
    Model* m = c; CHECK_N(m, nvr, nv, "fmi3SetBinary"); SETTABLE(m);
    for (size_t i = 0; i < nvr; i++) {
        REQUIRE(m, vr[i] == 8, "fmi3SetBinary: not a Binary input");
        REQUIRE(m, sizes[i] <= sizeof m->bin_in && (v[i] != NULL || sizes[i] == 0), "fmi3SetBinary: bad value");
        memcpy(m->bin_in, v[i], sizes[i]); m->bin_in_n = sizes[i];
    }
    return fmi3OK;
}
fmi3Status fmi3DoStep(fmi3Instance c, double t, double h, bool noSet, bool* event, bool* terminate, bool* early,
                      double* last) {
    Model* m = c;
    REQUIRE(m, m->state == StepMode, "Illegal call sequence: fmi3DoStep outside Step Mode");
    REQUIRE(m, fabs(t - m->t) <= 1e-9 * fmax(1.0, fabs(t)), "fmi3DoStep: currentCommunicationPoint is not the FMU's time");
    REQUIRE(m, h > 0, "fmi3DoStep: communicationStepSize must be > 0");
    m->t = t + h; m->n += 1;
    outputs(m);
    *event = false; *terminate = false; *early = false; *last = t + h;
    return fmi3OK;
}

