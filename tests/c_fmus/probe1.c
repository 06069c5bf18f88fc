/* Probe1: a small FMI 1.0 FMU written for the tests; one binary with the Model Exchange and
 * the Co-Simulation functions (FMI 1.0 prefixes each with the model identifier, Probe1_).
 *
 * Continuous part (closed form known):
 *   x' = u - k x                       (decay towards u/k); y = x, y_neg = -x (negated alias)
 *   h' = v, v' = -g, bounce at h = 0:  v := -e v   (a state event; bounces counts them)
 * Discrete part: n_out = 2 n_in, b_out = !b_in, s_out = s_in.
 * The FMU ends the simulation itself at t_term (CS: fmiDoStep returns fmiDiscard, its last
 * successful time t_term; ME: a time event with terminateSimulation).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi1Functions.h"

#define F(name) Probe1_##name

/* the guid, compiled in; the model compares it with the one it is instantiated with */
__attribute__((used)) const char PROBE1_TOKEN[] = "{5d1c0b6e-2f11-4c4e-9d1a-0b0e20000001}";

enum { X, DER_X, U, K, H, V, DER_V, G, E, T_TERM, NR };
enum { N_IN, N_OUT, BOUNCES, NI };
enum { B_IN, B_OUT, NB };
enum { S_IN, S_OUT, NS };

typedef struct {
    fmi1CallbackFunctions cb;
    char name[64];
    int logging, terminated;
    double time, last_ok;
    double r[NR];
    int i[NI];
    int b[NB];
    char *s[NS];
} Model;

static void logf_(Model *m, fmi1Status status, const char *fmt, ...) {
    char buf[256];
    va_list ap;
    if (status == fmi1OK && !m->logging) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (m->cb.logger) m->cb.logger(m, m->name, status, "probe", "%s", buf);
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

static Model *create(fmi1String name, fmi1String guid, fmi1CallbackFunctions cb,
                     fmi1Boolean loggingOn) {
    Model *m;
    if (strcmp(guid, PROBE1_TOKEN) != 0) {
        if (cb.logger) cb.logger(NULL, name, fmi1Error, "probe", "guid %s is not %s", guid,
                                 PROBE1_TOKEN);
        return NULL;
    }
    m = calloc(1, sizeof(Model));
    m->cb = cb;
    snprintf(m->name, sizeof m->name, "%s", name);
    m->logging = loggingOn;
    m->r[K] = 1.0; m->r[H] = 1.0; m->r[G] = 9.81; m->r[E] = 0.7; m->r[T_TERM] = 1e10;
    m->s[S_IN] = dup("hello");
    m->s[S_OUT] = dup("hello");
    derived(m);
    return m;
}

static void destroy(fmi1Component c) {
    Model *m = c;
    int j;
    if (!m) return;
    for (j = 0; j < NS; j++) free(m->s[j]);
    free(m);
}

const char *F(fmiGetVersion)(void) { return "1.0"; }
const char *F(fmiGetTypesPlatform)(void) { return "standard32"; }
const char *F(fmiGetModelTypesPlatform)(void) { return "standard32"; }

fmi1Status F(fmiSetDebugLogging)(fmi1Component c, fmi1Boolean on) {
    ((Model *)c)->logging = on;
    return fmi1OK;
}

fmi1Status F(fmiGetReal)(fmi1Component c, const fmi1ValueReference vr[], size_t n, fmi1Real v[]) {
    Model *m = c;
    size_t j;
    for (j = 0; j < n; j++) {
        if (vr[j] >= NR) { logf_(m, fmi1Error, "no Real with value reference %u", vr[j]); return fmi1Error; }
        v[j] = m->r[vr[j]];
    }
    return fmi1OK;
}
fmi1Status F(fmiGetInteger)(fmi1Component c, const fmi1ValueReference vr[], size_t n, fmi1Integer v[]) {
    Model *m = c;
    size_t j;
    for (j = 0; j < n; j++) {
        if (vr[j] >= NI) return fmi1Error;
        v[j] = m->i[vr[j]];
    }
    return fmi1OK;
}
fmi1Status F(fmiGetBoolean)(fmi1Component c, const fmi1ValueReference vr[], size_t n, fmi1Boolean v[]) {
    Model *m = c;
    size_t j;
    for (j = 0; j < n; j++) {
        if (vr[j] >= NB) return fmi1Error;
        v[j] = (fmi1Boolean)m->b[vr[j]];
    }
    return fmi1OK;
}
fmi1Status F(fmiGetString)(fmi1Component c, const fmi1ValueReference vr[], size_t n, fmi1String v[]) {
    Model *m = c;
    size_t j;
    for (j = 0; j < n; j++) {
        if (vr[j] >= NS) return fmi1Error;
        v[j] = m->s[vr[j]];
    }
    return fmi1OK;
}
fmi1Status F(fmiSetReal)(fmi1Component c, const fmi1ValueReference vr[], size_t n, const fmi1Real v[]) {
    Model *m = c;
    size_t j;
    for (j = 0; j < n; j++) {
        if (vr[j] == DER_X || vr[j] == DER_V || vr[j] >= NR) {
            logf_(m, fmi1Error, "Real %u cannot be set", vr[j]);
            return fmi1Error;
        }
        m->r[vr[j]] = v[j];
    }
    derived(m);
    return fmi1OK;
}
fmi1Status F(fmiSetInteger)(fmi1Component c, const fmi1ValueReference vr[], size_t n, const fmi1Integer v[]) {
    Model *m = c;
    size_t j;
    for (j = 0; j < n; j++) {
        if (vr[j] != N_IN) return fmi1Error;
        m->i[vr[j]] = v[j];
    }
    derived(m);
    return fmi1OK;
}
fmi1Status F(fmiSetBoolean)(fmi1Component c, const fmi1ValueReference vr[], size_t n, const fmi1Boolean v[]) {
    Model *m = c;
    size_t j;
    for (j = 0; j < n; j++) {
        if (vr[j] != B_IN) return fmi1Error;
        m->b[vr[j]] = v[j] != 0;
    }
    derived(m);
    return fmi1OK;
}
fmi1Status F(fmiSetString)(fmi1Component c, const fmi1ValueReference vr[], size_t n, const fmi1String v[]) {
    Model *m = c;
    size_t j;
    for (j = 0; j < n; j++) {
        if (vr[j] != S_IN) return fmi1Error;
        free(m->s[S_IN]);
        m->s[S_IN] = dup(v[j] ? v[j] : "");
    }
    derived(m);
    return fmi1OK;
}

/* ---- Co-Simulation ---- */
fmi1Component F(fmiInstantiateSlave)(fmi1String name, fmi1String guid, fmi1String location,
                                     fmi1String mime, fmi1Real timeout, fmi1Boolean visible,
                                     fmi1Boolean interactive, fmi1CallbackFunctions cb,
                                     fmi1Boolean loggingOn) {
    return create(name, guid, cb, loggingOn);
}
fmi1Status F(fmiInitializeSlave)(fmi1Component c, fmi1Real start, fmi1Boolean stopDefined,
                                 fmi1Real stop) {
    Model *m = c;
    m->time = start;
    derived(m);
    return fmi1OK;
}
fmi1Status F(fmiTerminateSlave)(fmi1Component c) { return fmi1OK; }
fmi1Status F(fmiResetSlave)(fmi1Component c) { return fmi1Error; }
void F(fmiFreeSlaveInstance)(fmi1Component c) { destroy(c); }
fmi1Status F(fmiDoStep)(fmi1Component c, fmi1Real t, fmi1Real h, fmi1Boolean newStep) {
    Model *m = c;
    double tend = t + h;
    int term = 0;
    if (m->terminated) { logf_(m, fmi1Error, "doStep after termination"); return fmi1Error; }
    if (tend > m->r[T_TERM] + 1e-12) { tend = m->r[T_TERM] > t ? m->r[T_TERM] : t; term = 1; }
    advance(m, tend - t);
    m->time = tend;
    if (term) {
        m->terminated = 1;
        m->last_ok = tend;
        logf_(m, fmi1Warning, "t_term = %g reached: ending the simulation", tend);
        return fmi1Discard;
    }
    return fmi1OK;
}
fmi1Status F(fmiGetRealStatus)(fmi1Component c, const fmi1StatusKind s, fmi1Real *v) {
    if (s != fmi1LastSuccessfulTime) return fmi1Discard;
    *v = ((Model *)c)->last_ok;
    return fmi1OK;
}

/* ---- Model Exchange ---- */
fmi1Component F(fmiInstantiateModel)(fmi1String name, fmi1String guid,
                                     fmi1CallbackFunctions cb, fmi1Boolean loggingOn) {
    return create(name, guid, cb, loggingOn);
}
void F(fmiFreeModelInstance)(fmi1Component c) { destroy(c); }
fmi1Status F(fmiSetTime)(fmi1Component c, fmi1Real t) { ((Model *)c)->time = t; return fmi1OK; }

static void events(Model *m, fmi1EventInfo *ev) {
    ev->iterationConverged = fmi1True;
    ev->stateValueReferencesChanged = fmi1False;
    ev->stateValuesChanged = fmi1False;
    ev->terminateSimulation = fmi1False;
    if (m->r[H] <= 0 && m->r[V] < 0) {
        m->r[H] = 0;
        m->r[V] = -m->r[E] * m->r[V];
        m->i[BOUNCES]++;
        ev->stateValuesChanged = fmi1True;
    }
    if (m->time >= m->r[T_TERM] - 1e-12) {
        logf_(m, fmi1Warning, "t_term = %g reached: ending the simulation", m->time);
        ev->terminateSimulation = fmi1True;
    }
    ev->upcomingTimeEvent = m->time < m->r[T_TERM] - 1e-12;
    ev->nextEventTime = m->r[T_TERM];
    derived(m);
}
fmi1Status F(fmiInitialize)(fmi1Component c, fmi1Boolean tolControlled, fmi1Real tol,
                            fmi1EventInfo *ev) {
    events(c, ev);
    return fmi1OK;
}
fmi1Status F(fmiEventUpdate)(fmi1Component c, fmi1Boolean intermediate, fmi1EventInfo *ev) {
    events(c, ev);
    return fmi1OK;
}
fmi1Status F(fmiCompletedIntegratorStep)(fmi1Component c, fmi1Boolean *callEventUpdate) {
    *callEventUpdate = fmi1False;
    return fmi1OK;
}
fmi1Status F(fmiSetContinuousStates)(fmi1Component c, const fmi1Real x[], size_t nx) {
    Model *m = c;
    if (nx != 3) return fmi1Error;
    m->r[X] = x[0]; m->r[H] = x[1]; m->r[V] = x[2];
    derived(m);
    return fmi1OK;
}
fmi1Status F(fmiGetDerivatives)(fmi1Component c, fmi1Real dx[], size_t nx) {
    Model *m = c;
    if (nx != 3) return fmi1Error;
    derived(m);
    dx[0] = m->r[DER_X]; dx[1] = m->r[V]; dx[2] = m->r[DER_V];
    return fmi1OK;
}
fmi1Status F(fmiGetEventIndicators)(fmi1Component c, fmi1Real z[], size_t nz) {
    if (nz != 1) return fmi1Error;
    z[0] = ((Model *)c)->r[H];
    return fmi1OK;
}
fmi1Status F(fmiGetContinuousStates)(fmi1Component c, fmi1Real x[], size_t nx) {
    Model *m = c;
    if (nx != 3) return fmi1Error;
    x[0] = m->r[X]; x[1] = m->r[H]; x[2] = m->r[V];
    return fmi1OK;
}
fmi1Status F(fmiGetNominalContinuousStates)(fmi1Component c, fmi1Real x[], size_t nx) {
    size_t j;
    for (j = 0; j < nx; j++) x[j] = 1.0;
    return fmi1OK;
}
fmi1Status F(fmiGetStateValueReferences)(fmi1Component c, fmi1ValueReference vrx[], size_t nx) {
    if (nx != 3) return fmi1Error;
    vrx[0] = X; vrx[1] = H; vrx[2] = V;
    return fmi1OK;
}
fmi1Status F(fmiTerminate)(fmi1Component c) { return fmi1OK; }
