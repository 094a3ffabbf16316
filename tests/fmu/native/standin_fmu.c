/*
 * A stand-in for pythonfmu's library behind the shim (tests/test_native_shim.py). It checks
 * nothing itself, like pythonfmu, so every check seen by tests/native/shim_host.c is the shim's.
 *
 * Like pythonfmu 0.7 it logs every instance's messages through the callbacks of the first
 * instance it saw, and reports errors the way the Python slave does: logged with fmi2Error, the
 * call returning fmi2OK. Value references (reals): 0 x (the state), 1 rate (doStep: x += rate*h),
 * 2 fail (doStep logs an error and changes nothing while fail != 0), 3 calls (how many calls the
 * instance got, reading vr 3/4 not counted), 4 live (FMU states alive in this library).
 * Setting any real to 666 logs an error and changes nothing. States are malloc'd copies kept in a
 * list: an unknown state, a double free or a status inquiry reaching this library aborts the
 * process (they must never get past the shim). DeSerialize of bytes starting with "BAD" (or of
 * the wrong size) gives a state that serializes to "\0rejected: ...", as the Python side does.
 */
#include "fmi2_types.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAGIC 666.0
#define NREAL 3
typedef struct {
    char name[64];
    double r[NREAL];
    double time;
    int calls;
} Inst;
typedef struct {
    double r[NREAL];
    double time;
    int rejected;
    char msg[64];
} State;

static fmi2CallbackFunctions first_cb;
static int have_cb = 0;
#define MAX_LIVE 4096
static State* live[MAX_LIVE];
static int nlive = 0;

static void say(Inst* in, fmi2Status st, const char* msg) {
    if (have_cb && first_cb.logger)
        first_cb.logger(first_cb.componentEnvironment, in->name, st,
                        st >= fmi2Error ? "logStatusError" : "logAll", msg);
}
static void die(const char* why) {
    fprintf(stderr, "STANDIN: %s\n", why);
    fflush(stderr);
    abort();
}
static void track(State* s) {
    if (nlive == MAX_LIVE) die("too many states");
    live[nlive++] = s;
}
static void check_live(State* s, const char* fn) {
    for (int i = 0; i < nlive; i++)
        if (live[i] == s) return;
    char buf[128];
    snprintf(buf, sizeof buf, "%s got an unknown or freed state", fn);
    die(buf);
}
static void untrack(State* s) {
    check_live(s, "fmi2FreeFMUstate");
    for (int i = 0; i < nlive; i++)
        if (live[i] == s) { live[i] = live[--nlive]; return; }
}

EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char* fmi2GetVersion(void) { return "2.0"; }

static void defaults(Inst* in) {
    in->r[0] = 0.0; in->r[1] = 1.0; in->r[2] = 0.0;
    in->time = 0.0;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                                     const fmi2CallbackFunctions* f, fmi2Boolean vis, fmi2Boolean log) {
    (void)type; (void)guid; (void)res; (void)vis; (void)log;
    if (!have_cb && f) { first_cb = *f; have_cb = 1; }
    Inst* in = (Inst*)calloc(1, sizeof(Inst));
    snprintf(in->name, sizeof in->name, "%s", name ? name : "");
    defaults(in);
    say(in, fmi2OK, "standin: instantiated");
    return in;
}
EXPORT void fmi2FreeInstance(fmi2Component c) { free(c); }
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String k[]) {
    (void)on; (void)n; (void)k; ((Inst*)c)->calls++; return fmi2OK;
}
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean a, fmi2Real b, fmi2Real t0,
                                      fmi2Boolean d, fmi2Real e) {
    (void)a; (void)b; (void)d; (void)e;
    Inst* in = (Inst*)c; in->calls++; in->time = t0; return fmi2OK;
}
#define SIMPLE(name) EXPORT fmi2Status name(fmi2Component c) { ((Inst*)c)->calls++; return fmi2OK; }
SIMPLE(fmi2EnterInitializationMode)
SIMPLE(fmi2ExitInitializationMode)
SIMPLE(fmi2Terminate)
SIMPLE(fmi2CancelStep)
EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    Inst* in = (Inst*)c; in->calls++; defaults(in); return fmi2OK;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Inst* in = (Inst*)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] < NREAL) v[i] = in->r[vr[i]];
        else if (vr[i] == 3) v[i] = in->calls;
        else if (vr[i] == 4) v[i] = nlive;
        else { say(in, fmi2Error, "standin: unknown value reference"); v[i] = 0.0; }
        if (vr[i] < 3) in->calls++;
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Inst* in = (Inst*)c;
    in->calls++;
    for (size_t i = 0; i < n; i++) {
        if (v[i] == MAGIC || vr[i] >= NREAL) {
            char buf[96];
            snprintf(buf, sizeof buf, "standin: magic value %g for vr %u (100%% rejected)", v[i], vr[i]);
            say(in, fmi2Error, buf);
            for (volatile int k = 0; k < 2000; k++) {}  /* widen any race on the status */
            continue;
        }
        in->r[vr[i]] = v[i];
    }
    return fmi2OK;
}
#define UNUSED_ARRAY(name, T) \
    EXPORT fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t n, T v[]) { \
        (void)vr; (void)v; ((Inst*)c)->calls++; \
        if (n) say((Inst*)c, fmi2Error, "standin: no variables of this type"); \
        return fmi2OK; }
UNUSED_ARRAY(fmi2GetInteger, fmi2Integer)
UNUSED_ARRAY(fmi2GetBoolean, fmi2Boolean)
UNUSED_ARRAY(fmi2GetString, fmi2String)
UNUSED_ARRAY(fmi2SetInteger, const fmi2Integer)
UNUSED_ARRAY(fmi2SetBoolean, const fmi2Boolean)
UNUSED_ARRAY(fmi2SetString, const fmi2String)

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean p) {
    Inst* in = (Inst*)c;
    (void)p;
    in->calls++;
    if (in->r[2] != 0.0) {
        say(in, fmi2Error, "standin: doStep fails as asked (fail != 0)");
        return fmi2OK;
    }
    in->r[0] += in->r[1] * h;
    in->time = t + h;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) {
    Inst* in = (Inst*)c;
    in->calls++;
    State* st = (State*)calloc(1, sizeof(State));
    memcpy(st->r, in->r, sizeof st->r);
    st->time = in->time;
    track(st);
    *s = st;  /* like pythonfmu: whatever *s held is overwritten */
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    Inst* in = (Inst*)c;
    in->calls++;
    State* st = (State*)s;
    check_live(st, "fmi2SetFMUstate");
    if (st->rejected) die("fmi2SetFMUstate got a rejected state");
    memcpy(in->r, st->r, sizeof st->r);
    in->time = st->time;
    return fmi2OK;
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s) {
    ((Inst*)c)->calls++;
    if (!*s) return fmi2OK;
    untrack((State*)*s);
    free(*s);
    *s = NULL;
    return fmi2OK;
}
#define PAYLOAD (2 + (NREAL + 1) * sizeof(double))
static size_t state_size(State* st) { return st->rejected ? 1 + strlen(st->msg) : PAYLOAD; }
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t* n) {
    ((Inst*)c)->calls++;
    check_live((State*)s, "fmi2SerializedFMUstateSize");
    *n = state_size((State*)s);
    return fmi2OK;
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    State* st = (State*)s;
    ((Inst*)c)->calls++;
    check_live(st, "fmi2SerializeFMUstate");
    if (n != state_size(st)) die("fmi2SerializeFMUstate: size is not the state's size");
    if (st->rejected) {
        b[0] = '\0';
        memcpy(b + 1, st->msg, strlen(st->msg));
    } else {
        b[0] = 'S'; b[1] = 'T';
        memcpy(b + 2, st->r, sizeof st->r);
        memcpy(b + 2 + sizeof st->r, &st->time, sizeof(double));
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* s) {
    ((Inst*)c)->calls++;
    State* st = (State*)calloc(1, sizeof(State));
    if (n >= 3 && memcmp(b, "BAD", 3) == 0) {
        st->rejected = 1;
        snprintf(st->msg, sizeof st->msg, "rejected: bad bytes");
    } else if (n != PAYLOAD || b[0] != 'S' || b[1] != 'T') {
        st->rejected = 1;
        snprintf(st->msg, sizeof st->msg, "rejected: %zu bytes, not a stand-in state", n);
    } else {
        memcpy(st->r, b + 2, sizeof st->r);
        memcpy(&st->time, b + 2 + sizeof st->r, sizeof(double));
    }
    track(st);
    *s = st;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                               const fmi2ValueReference z[], size_t nz,
                                               const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    say((Inst*)c, fmi2Error, "standin: no directional derivatives");
    return fmi2Error;
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                              const fmi2Integer o[], const fmi2Real v[]) {
    (void)vr; (void)n; (void)o; (void)v;
    say((Inst*)c, fmi2Error, "standin: no input derivatives");
    return fmi2Error;
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                               const fmi2Integer o[], fmi2Real v[]) {
    (void)vr; (void)n; (void)o; (void)v;
    say((Inst*)c, fmi2Error, "standin: no output derivatives");
    return fmi2Error;
}
#define INQUIRY(name, T) EXPORT fmi2Status name(fmi2Component c, const fmi2StatusKind k, T* v) { \
    (void)c; (void)k; (void)v; die(#name " reached the inner library"); return fmi2Fatal; }
INQUIRY(fmi2GetStatus, fmi2Status)
INQUIRY(fmi2GetRealStatus, fmi2Real)
INQUIRY(fmi2GetIntegerStatus, fmi2Integer)
INQUIRY(fmi2GetBooleanStatus, fmi2Boolean)
INQUIRY(fmi2GetStringStatus, fmi2String)
