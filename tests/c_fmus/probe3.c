/* Probe3: a small FMI 3.0 FMU (Co-Simulation and Model Exchange) written for the tests.
 *
 * The dynamics of Probe2 (x' = u - k x; a bouncing ball h, v with restitution e; termination
 * at t_term), plus every FMI 3 type: Float32, Int8..UInt64, Boolean, String, Binary and an
 * Enumeration are echoed from inputs to outputs (integers exactly, bit for bit), and an array
 * output arr[3] = (x, 2x, 3x). Getters check nValues as the standard requires.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

/* The model description's instantiationToken, compiled in as exporters do; like a careless
   exporter, the model never compares it with the one it is instantiated with. */
__attribute__((used)) const char PROBE3_TOKEN[] = "{5d1c0b6e-2f11-4c4e-9d1a-0b0e30000003}";

enum { T_, F64, F32, I8, U8, I16, U16, I32, U32, I64, U64, BOOL, STR, BIN, ENUM };
enum { TIME = 0, X = 1, DER_X = 2, U = 3, K = 4, H = 5, V = 6, DER_H = 7, DER_V = 8, G = 9,
       E = 10, T_TERM = 11, F32_IN = 12, F32_OUT = 13, INT_IN = 20, INT_OUT = 30, B_IN = 40,
       B_OUT = 41, S_IN = 42, S_OUT = 43, BIN_IN = 44, BIN_OUT = 45, MODE_IN = 46,
       MODE_OUT = 47, ARR = 48, BOUNCES = 49, Z = 50, NV = 51 };

typedef struct {
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    char name[64];
    int logging, terminated;
    double f[NV];      /* Float64 and Float32 */
    uint64_t n[NV];    /* every integer type, as bits; Enumeration */
    int b[NV];
    char *s[NV];
    uint8_t *bin[NV];
    size_t binlen[NV];
    double arr[3];
} Model;

static int type_of(fmi3ValueReference vr) {
    if (vr == TIME) return T_;
    if (vr <= T_TERM || vr == ARR || vr == Z) return F64;
    if (vr == F32_IN || vr == F32_OUT) return F32;
    if (vr >= INT_IN && vr < INT_IN + 8) return I8 + (int)(vr - INT_IN);
    if (vr >= INT_OUT && vr < INT_OUT + 8) return I8 + (int)(vr - INT_OUT);
    if (vr == B_IN || vr == B_OUT) return BOOL;
    if (vr == S_IN || vr == S_OUT) return STR;
    if (vr == BIN_IN || vr == BIN_OUT) return BIN;
    if (vr == MODE_IN || vr == MODE_OUT) return ENUM;
    if (vr == BOUNCES) return I32;
    return -1;
}

static void logf_(Model *m, fmi3Status status, const char *fmt, ...) {
    char buf[256];
    va_list ap;
    if (status == fmi3OK && !m->logging) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (m->log) m->log(m->env, status, "probe", buf);
}

static char *dup(const char *s) {
    char *d = malloc(strlen(s) + 1);
    strcpy(d, s);
    return d;
}

static void derived(Model *m) {
    int j;
    m->f[DER_X] = m->f[U] - m->f[K] * m->f[X];
    m->f[DER_H] = m->f[V];
    m->f[DER_V] = -m->f[G];
    m->f[Z] = m->f[H];
    m->f[F32_OUT] = (float)(2.0f * (float)m->f[F32_IN]);
    for (j = 0; j < 8; j++) m->n[INT_OUT + j] = m->n[INT_IN + j];
    m->n[MODE_OUT] = m->n[MODE_IN];
    m->b[B_OUT] = !m->b[B_IN];
    free(m->s[S_OUT]);
    m->s[S_OUT] = dup(m->s[S_IN]);
    free(m->bin[BIN_OUT]);
    m->bin[BIN_OUT] = malloc(m->binlen[BIN_IN] + 1);
    memcpy(m->bin[BIN_OUT], m->bin[BIN_IN], m->binlen[BIN_IN]);
    m->binlen[BIN_OUT] = m->binlen[BIN_IN];
    for (j = 0; j < 3; j++) m->arr[j] = (j + 1) * m->f[X];
}

static void advance(Model *m, double dt) {
    double *r = m->f, rem = dt;
    int guard;
    if (r[K] > 0) {
        double xi = r[U] / r[K];
        r[X] = xi + (r[X] - xi) * exp(-r[K] * dt);
    } else {
        r[X] += r[U] * dt;
    }
    for (guard = 0; guard < 10000 && rem > 0; guard++) {
        double disc = r[V] * r[V] + 2 * r[G] * r[H];
        double tau = (r[V] + sqrt(disc > 0 ? disc : 0)) / r[G];
        if (r[H] <= 0 && r[V] <= 1e-12) { r[H] = 0; r[V] = 0; break; }
        if (tau > rem) {
            r[H] += r[V] * rem - 0.5 * r[G] * rem * rem;
            r[V] -= r[G] * rem;
            break;
        }
        r[V] = -r[E] * (r[V] - r[G] * tau);
        r[H] = 0;
        m->n[BOUNCES]++;
        rem -= tau;
    }
    derived(m);
}

static Model *create(fmi3String name, fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                     fmi3LogMessageCallback log) {
    Model *m = calloc(1, sizeof(Model));
    snprintf(m->name, sizeof m->name, "%s", name);
    m->env = env;
    m->log = log;
    m->logging = loggingOn;
    m->f[K] = 1.0; m->f[H] = 1.0; m->f[G] = 9.81; m->f[E] = 0.7; m->f[T_TERM] = 1e10;
    m->n[MODE_IN] = 1;
    m->s[S_IN] = dup("hello");
    m->bin[BIN_IN] = malloc(1);
    m->binlen[BIN_IN] = 0;
    derived(m);
    return m;
}

const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String cat[]) {
    ((Model *)c)->logging = on;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String res,
                                          fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment env, fmi3LogMessageCallback log) {
    return create(name, loggingOn, env, log);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res,
                                         fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference req[], size_t nreq,
                                         fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback upd) {
    return create(name, loggingOn, env, log);
}

void fmi3FreeInstance(fmi3Instance c) {
    Model *m = c;
    int j;
    if (!m) return;
    for (j = 0; j < NV; j++) { free(m->s[j]); free(m->bin[j]); }
    free(m);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDef, fmi3Float64 tol,
                                       fmi3Float64 start, fmi3Boolean stopDef, fmi3Float64 stop) {
    ((Model *)c)->f[TIME] = start;
    return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { derived(c); return fmi3OK; }
fmi3Status fmi3EnterEventMode(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { return fmi3Error; }

static size_t size_of(fmi3ValueReference vr) { return vr == ARR ? 3 : 1; }

/* check the value references and nValues of a get/set call */
static int check(Model *m, const char *fn, int type, const fmi3ValueReference vr[], size_t nvr,
                 size_t nValues) {
    size_t j, expected = 0;
    for (j = 0; j < nvr; j++) {
        int t = type_of(vr[j]);
        if (!(t == type || (type == F64 && t == T_) || (type == I64 && t == ENUM))) {
            logf_(m, fmi3Error, "%s: value reference %u is not of this type", fn, vr[j]);
            return 0;
        }
        expected += size_of(vr[j]);
    }
    if (expected != nValues) {
        logf_(m, fmi3Error, "%s: Expected nValues = %zu but was %zu", fn, expected, nValues);
        return 0;
    }
    return 1;
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 v[], size_t nValues) {
    Model *m = c;
    size_t j, k = 0;
    if (!check(m, "fmi3GetFloat64", F64, vr, nvr, nValues)) return fmi3Error;
    for (j = 0; j < nvr; j++) {
        if (vr[j] == ARR) { memcpy(v + k, m->arr, 3 * sizeof(double)); k += 3; }
        else v[k++] = m->f[vr[j]];
    }
    return fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 v[], size_t nValues) {
    Model *m = c;
    size_t j;
    if (!check(m, "fmi3SetFloat64", F64, vr, nvr, nValues)) return fmi3Error;
    for (j = 0; j < nvr; j++) {
        if (vr[j] == ARR || vr[j] == TIME || vr[j] == DER_X || vr[j] == DER_H || vr[j] == DER_V
            || vr[j] == Z) {
            logf_(m, fmi3Error, "Float64 %u cannot be set", vr[j]);
            return fmi3Error;
        }
        if (vr[j] == K && v[j] < 0) {
            logf_(m, fmi3Error, "k = %g is invalid; expected k >= 0", v[j]);
            return fmi3Error;
        }
        m->f[vr[j]] = v[j];
    }
    derived(m);
    return fmi3OK;
}
fmi3Status fmi3GetFloat32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float32 v[], size_t nValues) {
    Model *m = c;
    size_t j;
    if (!check(m, "fmi3GetFloat32", F32, vr, nvr, nValues)) return fmi3Error;
    for (j = 0; j < nvr; j++) v[j] = (float)m->f[vr[j]];
    return fmi3OK;
}
fmi3Status fmi3SetFloat32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float32 v[], size_t nValues) {
    Model *m = c;
    size_t j;
    if (!check(m, "fmi3SetFloat32", F32, vr, nvr, nValues)) return fmi3Error;
    for (j = 0; j < nvr; j++) m->f[vr[j]] = v[j];
    derived(m);
    return fmi3OK;
}

#define INT_ACCESS(NAME, CTYPE, TYPE)                                                          \
    fmi3Status fmi3Get##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,         \
                             CTYPE v[], size_t nValues) {                                      \
        Model *m = c;                                                                          \
        size_t j;                                                                              \
        if (!check(m, "fmi3Get" #NAME, TYPE, vr, nvr, nValues)) return fmi3Error;              \
        for (j = 0; j < nvr; j++) v[j] = (CTYPE)m->n[vr[j]];                                   \
        return fmi3OK;                                                                         \
    }                                                                                          \
    fmi3Status fmi3Set##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,         \
                             const CTYPE v[], size_t nValues) {                                \
        Model *m = c;                                                                          \
        size_t j;                                                                              \
        if (!check(m, "fmi3Set" #NAME, TYPE, vr, nvr, nValues)) return fmi3Error;              \
        for (j = 0; j < nvr; j++) m->n[vr[j]] = (uint64_t)v[j];                                \
        derived(m);                                                                            \
        return fmi3OK;                                                                         \
    }

INT_ACCESS(Int8, fmi3Int8, I8)
INT_ACCESS(UInt8, fmi3UInt8, U8)
INT_ACCESS(Int16, fmi3Int16, I16)
INT_ACCESS(UInt16, fmi3UInt16, U16)
INT_ACCESS(Int32, fmi3Int32, I32)
INT_ACCESS(UInt32, fmi3UInt32, U32)
INT_ACCESS(Int64, fmi3Int64, I64)
INT_ACCESS(UInt64, fmi3UInt64, U64)

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean v[], size_t nValues) {
    Model *m = c;
    size_t j;
    if (!check(m, "fmi3GetBoolean", BOOL, vr, nvr, nValues)) return fmi3Error;
    for (j = 0; j < nvr; j++) v[j] = m->b[vr[j]];
    return fmi3OK;
}
fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean v[], size_t nValues) {
    Model *m = c;
    size_t j;
    if (!check(m, "fmi3SetBoolean", BOOL, vr, nvr, nValues)) return fmi3Error;
    for (j = 0; j < nvr; j++) m->b[vr[j]] = v[j] != 0;
    derived(m);
    return fmi3OK;
}
fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String v[], size_t nValues) {
    Model *m = c;
    size_t j;
    if (!check(m, "fmi3GetString", STR, vr, nvr, nValues)) return fmi3Error;
    for (j = 0; j < nvr; j++) v[j] = m->s[vr[j]];
    return fmi3OK;
}
fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String v[], size_t nValues) {
    Model *m = c;
    size_t j;
    if (!check(m, "fmi3SetString", STR, vr, nvr, nValues)) return fmi3Error;
    for (j = 0; j < nvr; j++) { free(m->s[vr[j]]); m->s[vr[j]] = dup(v[j] ? v[j] : ""); }
    derived(m);
    return fmi3OK;
}
fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         size_t sizes[], fmi3Binary v[], size_t nValues) {
    Model *m = c;
    size_t j;
    if (!check(m, "fmi3GetBinary", BIN, vr, nvr, nValues)) return fmi3Error;
    for (j = 0; j < nvr; j++) { v[j] = m->bin[vr[j]]; sizes[j] = m->binlen[vr[j]]; }
    return fmi3OK;
}
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t sizes[], const fmi3Binary v[], size_t nValues) {
    Model *m = c;
    size_t j;
    if (!check(m, "fmi3SetBinary", BIN, vr, nvr, nValues)) return fmi3Error;
    for (j = 0; j < nvr; j++) {
        free(m->bin[vr[j]]);
        m->bin[vr[j]] = malloc(sizes[j] + 1);
        memcpy(m->bin[vr[j]], v[j], sizes[j]);
        m->binlen[vr[j]] = sizes[j];
    }
    derived(m);
    return fmi3OK;
}

/* ---- Co-Simulation ---- */
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminate,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Model *m = c;
    double tend = t + h;
    *eventHandlingNeeded = fmi3False;
    *earlyReturn = fmi3False;
    *terminate = fmi3False;
    if (m->terminated) { logf_(m, fmi3Error, "doStep after termination"); return fmi3Error; }
    if (tend > m->f[T_TERM] + 1e-12) {
        tend = m->f[T_TERM] > t ? m->f[T_TERM] : t;
        *terminate = fmi3True;
        m->terminated = 1;
        logf_(m, fmi3Warning, "t_term = %g reached: ending the simulation", tend);
    }
    advance(m, tend - t);
    m->f[TIME] = tend;
    *lastSuccessfulTime = tend;
    return fmi3OK;
}

/* ---- Model Exchange ---- */
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *needUpdate, fmi3Boolean *terminate,
                                    fmi3Boolean *nominalsChanged, fmi3Boolean *valuesChanged,
                                    fmi3Boolean *nextDefined, fmi3Float64 *next) {
    Model *m = c;
    *needUpdate = fmi3False;
    *terminate = fmi3False;
    *nominalsChanged = fmi3False;
    *valuesChanged = fmi3False;
    if (m->f[H] <= 0 && m->f[V] < 0) {
        m->f[H] = 0;
        m->f[V] = -m->f[E] * m->f[V];
        m->n[BOUNCES]++;
        *valuesChanged = fmi3True;
    }
    if (m->f[TIME] >= m->f[T_TERM] - 1e-12) {
        logf_(m, fmi3Warning, "t_term = %g reached: ending the simulation", m->f[TIME]);
        *terminate = fmi3True;
    }
    *nextDefined = m->f[TIME] < m->f[T_TERM] - 1e-12;
    *next = m->f[T_TERM];
    derived(m);
    return fmi3OK;
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetPrior,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminate) {
    *enterEventMode = fmi3False;
    *terminate = fmi3False;
    return fmi3OK;
}
fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 t) { ((Model *)c)->f[TIME] = t; return fmi3OK; }
fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx) {
    Model *m = c;
    if (nx != 3) return fmi3Error;
    m->f[X] = x[0]; m->f[H] = x[1]; m->f[V] = x[2];
    derived(m);
    return fmi3OK;
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t nx) {
    Model *m = c;
    if (nx != 3) return fmi3Error;
    derived(m);
    dx[0] = m->f[DER_X]; dx[1] = m->f[DER_H]; dx[2] = m->f[DER_V];
    return fmi3OK;
}
fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t nz) {
    if (nz != 1) return fmi3Error;
    z[0] = ((Model *)c)->f[H];
    return fmi3OK;
}
fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    Model *m = c;
    if (nx != 3) return fmi3Error;
    x[0] = m->f[X]; x[1] = m->f[H]; x[2] = m->f[V];
    return fmi3OK;
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    size_t j;
    for (j = 0; j < nx; j++) x[j] = 1.0;
    return fmi3OK;
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) { *n = 1; return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { *n = 3; return fmi3OK; }
