/* Probe2: a small FMI 2.0 FMU (Co-Simulation and Model Exchange) written for the tests.
 *
 * Continuous part (closed form known):
 *   x' = u - k x                       (decay towards u/k)
 *   h' = v, v' = -g, bounce at h = 0:  v := -e v   (a state event; bounces counts them)
 * Discrete part: n_out = 2 n_in, mode_out = mode_in, b_out = !b_in, s_out = s_in.
 * The FMU ends the simulation itself at t_term (CS: fmi2Discard + fmi2Terminated; ME: a time
 * event with terminateSimulation). Setting k < 0 is refused with a log message.
 *
 * Co-Simulation integrates exactly (closed form, bounces found analytically). Functions the
 * tests do not need are stubs (stubs2.c) that return fmi2Error.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

/* The model description's guid, compiled in as exporters do; like a careless
   exporter, the model never compares it with the one it is instantiated with. */
__attribute__((used)) const char PROBE2_TOKEN[] = "{5d1c0b6e-2f11-4c4e-9d1a-0b0e20000002}";

enum { X, DER_X, U, K, H, V, DER_V, G, E, T_TERM, NR };
enum { N_IN, N_OUT, BOUNCES, MODE_IN, MODE_OUT, NI };
enum { B_IN, B_OUT, NB };
enum { S_IN, S_OUT, LABEL, NS };

typedef struct {
    fmi2CallbackFunctions cb;
    char name[64];
    int logging, me, terminated;
    double time, last_ok;
    double r[NR];
    int i[NI];
    int b[NB];
    char *s[NS];
} Model;

static void logf_(Model *m, fmi2Status status, const char *fmt, ...) {
    char buf[256];
    va_list ap;
    if (status == fmi2OK && !m->logging) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (m->cb.logger) m->cb.logger(m->cb.componentEnvironment, m->name, status, "probe", "%s", buf);
}

static char *dup(const char *s) {
    char *d = malloc(strlen(s) + 1);
    strcpy(d, s);
    return d;
}

static void derived(Model *m) {
    m->r[DER_X] = m->r[U] - m->r[K] * m->r[X];
    m->r[DER_V] = -m->r[G];
    m->i[N_OUT] = 2 * m->i[N_IN];
    m->i[MODE_OUT] = m->i[MODE_IN];
    m->b[B_OUT] = !m->b[B_IN];
    free(m->s[S_OUT]);
    m->s[S_OUT] = dup(m->s[S_IN]);
}

/* exact solution over dt */
static void advance(Model *m, double dt) {
    double *r = m->r, rem = dt;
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
        m->i[BOUNCES]++;
        rem -= tau;
    }
    derived(m);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    ((Model *)c)->logging = on;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Model *m = calloc(1, sizeof(Model));
    m->cb = *cb;
    snprintf(m->name, sizeof m->name, "%s", name);
    m->logging = loggingOn;
    m->me = type == fmi2ModelExchange;
    m->r[K] = 1.0; m->r[H] = 1.0; m->r[G] = 9.81; m->r[E] = 0.7; m->r[T_TERM] = 1e10;
    m->i[MODE_IN] = 1;
    m->s[S_IN] = dup("hello");
    m->s[S_OUT] = dup("hello");
    m->s[LABEL] = dup("a \"quoted\", comma");
    derived(m);
    logf_(m, fmi2OK, "instantiated (%s)", m->me ? "ModelExchange" : "CoSimulation");
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    Model *m = c;
    int j;
    if (!m) return;
    for (j = 0; j < NS; j++) free(m->s[j]);
    free(m);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stopDef, fmi2Real stop) {
    ((Model *)c)->time = start;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { derived(c); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2Error; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Model *m = c;
    size_t j;
    for (j = 0; j < n; j++) {
        if (vr[j] >= NR) { logf_(m, fmi2Error, "no Real with value reference %u", vr[j]); return fmi2Error; }
        v[j] = m->r[vr[j]];
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Model *m = c;
    size_t j;
    for (j = 0; j < n; j++) {
        if (vr[j] >= NI) { logf_(m, fmi2Error, "no Integer with value reference %u", vr[j]); return fmi2Error; }
        v[j] = m->i[vr[j]];
    }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Model *m = c;
    size_t j;
    for (j = 0; j < n; j++) {
        if (vr[j] >= NB) return fmi2Error;
        v[j] = m->b[vr[j]];
    }
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Model *m = c;
    size_t j;
    for (j = 0; j < n; j++) {
        if (vr[j] >= NS) return fmi2Error;
        v[j] = m->s[vr[j]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Model *m = c;
    size_t j;
    for (j = 0; j < n; j++) {
        if (vr[j] != U && vr[j] != K && vr[j] != H && vr[j] != V && vr[j] != X && vr[j] != G
            && vr[j] != E && vr[j] != T_TERM) {
            logf_(m, fmi2Error, "Real %u cannot be set", vr[j]);
            return fmi2Error;
        }
        if (vr[j] == K && v[j] < 0) {
            logf_(m, fmi2Error, "k = %g is invalid; expected k >= 0", v[j]);
            return fmi2Error;
        }
        m->r[vr[j]] = v[j];
    }
    derived(m);
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Model *m = c;
    size_t j;
    for (j = 0; j < n; j++) {
        if (vr[j] != N_IN && vr[j] != MODE_IN) return fmi2Error;
        if (vr[j] == MODE_IN && (v[j] < 1 || v[j] > 3)) {
            logf_(m, fmi2Error, "mode_in = %d is not a Mode (1..3)", v[j]);
            return fmi2Error;
        }
        m->i[vr[j]] = v[j];
    }
    derived(m);
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Model *m = c;
    size_t j;
    for (j = 0; j < n; j++) {
        if (vr[j] != B_IN) return fmi2Error;
        m->b[vr[j]] = v[j] != 0;
    }
    derived(m);
    return fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    Model *m = c;
    size_t j;
    for (j = 0; j < n; j++) {
        if (vr[j] != S_IN) return fmi2Error;
        free(m->s[S_IN]);
        m->s[S_IN] = dup(v[j] ? v[j] : "");
    }
    derived(m);
    return fmi2OK;
}

/* ---- Co-Simulation ---- */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Model *m = c;
    double tend = t + h;
    int term = 0;
    if (m->terminated) { logf_(m, fmi2Error, "doStep after termination"); return fmi2Error; }
    if (tend > m->r[T_TERM] + 1e-12) { tend = m->r[T_TERM] > t ? m->r[T_TERM] : t; term = 1; }
    advance(m, tend - t);
    m->time = tend;
    if (term) {
        m->terminated = 1;
        m->last_ok = tend;
        logf_(m, fmi2Warning, "t_term = %g reached: ending the simulation", tend);
        return fmi2Discard;
    }
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = ((Model *)c)->last_ok;
    return fmi2OK;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    if (s != fmi2Terminated) return fmi2Discard;
    *v = ((Model *)c)->terminated;
    return fmi2OK;
}

/* ---- Model Exchange ---- */
fmi2Status fmi2EnterEventMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *ev) {
    Model *m = c;
    ev->newDiscreteStatesNeeded = fmi2False;
    ev->terminateSimulation = fmi2False;
    ev->nominalsOfContinuousStatesChanged = fmi2False;
    ev->valuesOfContinuousStatesChanged = fmi2False;
    if (m->r[H] <= 0 && m->r[V] < 0) {
        m->r[H] = 0;
        m->r[V] = -m->r[E] * m->r[V];
        m->i[BOUNCES]++;
        ev->valuesOfContinuousStatesChanged = fmi2True;
    }
    if (m->time >= m->r[T_TERM] - 1e-12) {
        logf_(m, fmi2Warning, "t_term = %g reached: ending the simulation", m->time);
        ev->terminateSimulation = fmi2True;
    }
    ev->nextEventTimeDefined = m->time < m->r[T_TERM] - 1e-12;
    ev->nextEventTime = m->r[T_TERM];
    derived(m);
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetPrior,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminate) {
    *enterEventMode = fmi2False;
    *terminate = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { ((Model *)c)->time = t; return fmi2OK; }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Model *m = c;
    if (nx != 3) return fmi2Error;
    m->r[X] = x[0]; m->r[H] = x[1]; m->r[V] = x[2];
    derived(m);
    return fmi2OK;
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    Model *m = c;
    if (nx != 3) return fmi2Error;
    derived(m);
    dx[0] = m->r[DER_X]; dx[1] = m->r[V]; dx[2] = m->r[DER_V];
    return fmi2OK;
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    if (nz != 1) return fmi2Error;
    z[0] = ((Model *)c)->r[H];
    return fmi2OK;
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Model *m = c;
    if (nx != 3) return fmi2Error;
    x[0] = m->r[X]; x[1] = m->r[H]; x[2] = m->r[V];
    return fmi2OK;
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    size_t j;
    for (j = 0; j < nx; j++) x[j] = 1.0;
    return fmi2OK;
}
