/*
 * A C host for the FMI 2.0 shim in front of tests/native/standin_fmu.c (tests/test_native_shim.py).
 *
 * Usage: shim_host LIBRARY   (the shim; its inner library <name>_pythonfmu.<ext> beside it)
 * Runs one fixed script over the shim's contract and prints one line per check, "name value"
 * (a status as a number, a flag 0/1, or a time); exits 1 when a check failed (the failures are
 * also on stderr). The same script, the same lines, on Linux and under wine.
 */
#include "fmi2_types.h"
#include <math.h>
#include <stdint.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------ platform section */
#ifdef _WIN32
#include <windows.h>
static void* open_lib(const char* path) { return (void*)LoadLibraryA(path); }
static void* lib_sym(void* lib, const char* name) { return (void*)GetProcAddress((HMODULE)lib, name); }
typedef HANDLE Thread;
typedef struct { void (*fn)(void*); void* arg; } ThreadArg;
static DWORD WINAPI thread_main(LPVOID p) { ThreadArg* a = (ThreadArg*)p; a->fn(a->arg); return 0; }
static Thread thread_start(ThreadArg* a) { return CreateThread(NULL, 0, thread_main, a, 0, NULL); }
static void thread_join(Thread t) { WaitForSingleObject(t, INFINITE); CloseHandle(t); }
#else
#include <dlfcn.h>
#include <pthread.h>
static void* open_lib(const char* path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void* lib_sym(void* lib, const char* name) { return dlsym(lib, name); }
typedef pthread_t Thread;
typedef struct { void (*fn)(void*); void* arg; } ThreadArg;
static void* thread_main(void* p) { ThreadArg* a = (ThreadArg*)p; a->fn(a->arg); return NULL; }
static Thread thread_start(ThreadArg* a) { pthread_t t; pthread_create(&t, NULL, thread_main, a); return t; }
static void thread_join(Thread t) { pthread_join(t, NULL); }
#endif
/* ------------------------------------------------------------ end of platform */

typedef fmi2Component (*Instantiate_t)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                       const fmi2CallbackFunctions*, fmi2Boolean, fmi2Boolean);
typedef void (*FreeInstance_t)(fmi2Component);
typedef fmi2Status (*SetupExperiment_t)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*Void_t)(fmi2Component);
typedef fmi2Status (*GetReal_t)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
typedef fmi2Status (*SetReal_t)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
typedef fmi2Status (*DoStep_t)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*GetState_t)(fmi2Component, fmi2FMUstate*);
typedef fmi2Status (*SetState_t)(fmi2Component, fmi2FMUstate);
typedef fmi2Status (*Size_t)(fmi2Component, fmi2FMUstate, size_t*);
typedef fmi2Status (*Serialize_t)(fmi2Component, fmi2FMUstate, fmi2Byte[], size_t);
typedef fmi2Status (*DeSerialize_t)(fmi2Component, const fmi2Byte[], size_t, fmi2FMUstate*);
typedef fmi2Status (*GetStatus_t)(fmi2Component, const fmi2StatusKind, fmi2Status*);
typedef fmi2Status (*GetRealStatus_t)(fmi2Component, const fmi2StatusKind, fmi2Real*);
typedef fmi2Status (*GetIntegerStatus_t)(fmi2Component, const fmi2StatusKind, fmi2Integer*);
typedef fmi2Status (*GetBooleanStatus_t)(fmi2Component, const fmi2StatusKind, fmi2Boolean*);
typedef fmi2Status (*GetStringStatus_t)(fmi2Component, const fmi2StatusKind, fmi2String*);

static Instantiate_t Instantiate;
static FreeInstance_t FreeInstance;
static SetupExperiment_t SetupExperiment;
static Void_t EnterInit, ExitInit, Terminate, Reset, CancelStep;
static GetReal_t GetReal;
static SetReal_t SetReal;
static DoStep_t DoStep;
static GetState_t GetState, FreeState;
static SetState_t SetState;
static Size_t StateSize;
static Serialize_t Serialize;
static DeSerialize_t DeSerialize;

/* the shim header's checksum (fmi2_status_shim.c, state_checksum): 32-bit FNV-1a over bytes
 * 0..27 and 32..n-1, stored at 28 */
static void sign(fmi2Byte* b, size_t n) {
    uint32_t x = 2166136261u;
    for (size_t i = 0; i < n; i++) {
        if (i == 28) i = 32;
        if (i >= n) break;
        x = (x ^ (unsigned char)b[i]) * 16777619u;
    }
    memcpy(b + 28, &x, 4);
}
static GetStatus_t GetStatus;
static GetRealStatus_t GetRealStatus;
static GetIntegerStatus_t GetIntegerStatus;
static GetBooleanStatus_t GetBooleanStatus;
static GetStringStatus_t GetStringStatus;

/* the last message logged on this thread */
static __thread char last_msg[16384];
static __thread fmi2Status last_status;
static int failures = 0;
static int echo_log = 0; /* --instantiate-only: every message as "log STATUS TEXT" */

static void logger(fmi2ComponentEnvironment env, fmi2String inst, fmi2Status st, fmi2String cat,
                   fmi2String fmt, ...) {
    (void)env; (void)inst; (void)cat;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(last_msg, sizeof last_msg, fmt, ap);
    va_end(ap);
    last_status = st;
    if (echo_log) printf("log %d %s\n", (int)st, last_msg);
}
static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void check(const char* name, long got, long want) {
    printf("%s %ld\n", name, got);
    if (got != want) {
        fprintf(stderr, "FAIL %s: got %ld, expected %ld (last message: %s)\n", name, got, want, last_msg);
        failures++;
    }
}
static void check_time(const char* name, double got, double want) {
    printf("%s %.9g\n", name, got);
    if (fabs(got - want) > 1e-12) {
        fprintf(stderr, "FAIL %s: got %.17g, expected %.17g\n", name, got, want);
        failures++;
    }
}
/* the last message names all of a, b (and c) */
static void check_msg(const char* name, const char* a, const char* b, const char* c) {
    int ok = strstr(last_msg, a) && (!b || strstr(last_msg, b)) && (!c || strstr(last_msg, c));
    check(name, ok, 1);
    if (!ok) fprintf(stderr, "  message was: %s\n", last_msg);
}

enum { X = 0, RATE = 1, FAILFLAG = 2, CALLS = 3, LIVE = 4 };
static double get1(fmi2Component c, fmi2ValueReference vr) {
    double v = -1.0;
    GetReal(c, &vr, 1, &v);
    return v;
}
static fmi2Status set1(fmi2Component c, fmi2ValueReference vr, double v) { return SetReal(c, &vr, 1, &v); }

static fmi2Component new_instance(const char* name, int init) {
    fmi2Component c = Instantiate(name, fmi2CoSimulation, "{guid}", "", &callbacks, 0, 0);
    if (c && init) {
        SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0);
        EnterInit(c);
        ExitInit(c);
    }
    return c;
}

/* two threads on one instance, each must see only its own status */
#define ROUNDS 3000
typedef struct { fmi2Component c; fmi2ValueReference vr; double value; fmi2Status want; int wrong; } Worker;
static void work(void* p) {
    Worker* w = (Worker*)p;
    for (int i = 0; i < ROUNDS; i++)
        if (SetReal(w->c, &w->vr, 1, &w->value) != w->want) w->wrong++;
}

int main(int argc, char** argv) {
    if (argc < 2) { fprintf(stderr, "usage: shim_host LIBRARY\n"); return 2; }
    void* lib = open_lib(argv[1]);
    if (!lib) { fprintf(stderr, "cannot load %s\n", argv[1]); return 3; }
#define LOAD(var, T, name) var = (T)lib_sym(lib, name); if (!var) { fprintf(stderr, "no %s\n", name); return 4; }
    LOAD(Instantiate, Instantiate_t, "fmi2Instantiate")
    LOAD(FreeInstance, FreeInstance_t, "fmi2FreeInstance")
    LOAD(SetupExperiment, SetupExperiment_t, "fmi2SetupExperiment")
    LOAD(EnterInit, Void_t, "fmi2EnterInitializationMode")
    LOAD(ExitInit, Void_t, "fmi2ExitInitializationMode")
    LOAD(Terminate, Void_t, "fmi2Terminate")
    LOAD(Reset, Void_t, "fmi2Reset")
    LOAD(CancelStep, Void_t, "fmi2CancelStep")
    LOAD(GetReal, GetReal_t, "fmi2GetReal")
    LOAD(SetReal, SetReal_t, "fmi2SetReal")
    LOAD(DoStep, DoStep_t, "fmi2DoStep")
    LOAD(GetState, GetState_t, "fmi2GetFMUstate")
    LOAD(FreeState, GetState_t, "fmi2FreeFMUstate")
    LOAD(SetState, SetState_t, "fmi2SetFMUstate")
    LOAD(StateSize, Size_t, "fmi2SerializedFMUstateSize")
    LOAD(Serialize, Serialize_t, "fmi2SerializeFMUstate")
    LOAD(DeSerialize, DeSerialize_t, "fmi2DeSerializeFMUstate")
    LOAD(GetStatus, GetStatus_t, "fmi2GetStatus")
    LOAD(GetRealStatus, GetRealStatus_t, "fmi2GetRealStatus")
    LOAD(GetIntegerStatus, GetIntegerStatus_t, "fmi2GetIntegerStatus")
    LOAD(GetBooleanStatus, GetBooleanStatus_t, "fmi2GetBooleanStatus")
    LOAD(GetStringStatus, GetStringStatus_t, "fmi2GetStringStatus")
    if (argc > 2 && !strcmp(argv[2], "--instantiate-only")) {
        /* the Python finder's tests: one instantiation with logging on, its last message */
        echo_log = 1;
        fmi2Component c = Instantiate("py", fmi2CoSimulation, "{guid}", "", &callbacks, 0, 1);
        printf("instantiated %d\n", c != NULL);
        if (c) FreeInstance(c);
        return 0;
    }
    const double nan = NAN, inf = INFINITY;
    fmi2ValueReference vx = X;
    double buf[2];
    fmi2Status stv;
    double t;

    /* ---- instantiation, illegal calls before initialization */
    check("instantiate_me_refused", Instantiate("me", fmi2ModelExchange, "{g}", "", &callbacks, 0, 0) == NULL, 1);
    fmi2Component a = Instantiate("a", fmi2CoSimulation, "{guid}", "", &callbacks, 0, 0);
    check("instantiate", a != NULL, 1);
    if (!a) return 1;
    check("null_component_doStep", DoStep(NULL, 0.0, 0.1, 1), fmi2Error);
    check("null_component_getReal", GetReal(NULL, &vx, 1, buf), fmi2Error);
    check("doStep_before_init", DoStep(a, 0.0, 0.1, 1), fmi2Error);
    check_msg("doStep_before_init_msg", "fmi2DoStep", "instantiated", NULL);
    check("exitInit_before_enter", ExitInit(a), fmi2Error);
    check("terminate_before_init", Terminate(a), fmi2Error);
    check("getReal_instantiated", GetReal(a, &vx, 1, buf), fmi2Error);
    check("getStatus_instantiated", GetStatus(a, fmi2DoStepStatus, &stv), fmi2Error);
    check("setReal_instantiated", set1(a, RATE, 2.0), fmi2OK);

    /* ---- setupExperiment arguments */
    check("setup_nan_start", SetupExperiment(a, 0, 0.0, nan, 0, 0.0), fmi2Error);
    check_msg("setup_nan_start_msg", "startTime", "nan", NULL);
    check("setup_nan_tol", SetupExperiment(a, 1, nan, 0.0, 0, 0.0), fmi2Error);
    check("setup_inf_stop", SetupExperiment(a, 0, 0.0, 0.0, 1, inf), fmi2Error);
    check("setup_stop_before_start", SetupExperiment(a, 0, 0.0, 1.0, 1, 0.5), fmi2Error);
    check_msg("setup_stop_before_start_msg", "stopTime", "startTime", NULL);
    check("setup_nan_tol_undefined", SetupExperiment(a, 0, nan, 0.0, 1, 10.0), fmi2OK);
    check("enterInit", EnterInit(a), fmi2OK);
    check("enterInit_twice", EnterInit(a), fmi2Error);
    check_msg("enterInit_twice_msg", "fmi2EnterInitializationMode", "initializationMode", NULL);
    check("setup_after_enterInit", SetupExperiment(a, 0, 0.0, 0.0, 0, 0.0), fmi2Error);
    check("doStep_in_init", DoStep(a, 0.0, 0.1, 1), fmi2Error);

    /* ---- status routing: the worst status logged during the call, per call */
    check("setReal_magic_logged_error", set1(a, X, 666.0), fmi2Error);
    check_msg("setReal_magic_msg_literal", "magic value 666", "100% rejected", NULL);
    check("setReal_next_call_ok", set1(a, X, 1.0), fmi2OK);
    check("getReal_null_vr", GetReal(a, NULL, 1, buf), fmi2Error);
    check("getReal_null_values", GetReal(a, &vx, 1, NULL), fmi2Error);
    check("setReal_null_values", SetReal(a, &vx, 1, NULL), fmi2Error);
    check("getReal_n0_nulls", GetReal(a, NULL, 0, NULL), fmi2OK);
    check("exitInit", ExitInit(a), fmi2OK);

    /* ---- illegal calls in stepComplete: fmi2Error, nothing forwarded */
    double calls0 = get1(a, CALLS);
    check("exitInit_in_step", ExitInit(a), fmi2Error);
    check_msg("exitInit_in_step_msg", "fmi2ExitInitializationMode", "stepComplete", NULL);
    check("setup_in_step", SetupExperiment(a, 0, 0.0, 0.0, 0, 0.0), fmi2Error);
    check("enterInit_in_step", EnterInit(a), fmi2Error);
    check("cancelStep", CancelStep(a), fmi2Error);
    check("doStep_nan_t", DoStep(a, nan, 0.1, 1), fmi2Error);
    check("doStep_nan_h", DoStep(a, 0.0, nan, 1), fmi2Error);
    check("doStep_inf_h", DoStep(a, 0.0, inf, 1), fmi2Error);
    check("doStep_negative_h", DoStep(a, 0.0, -0.1, 1), fmi2Error);
    check_msg("doStep_negative_h_msg", "communicationStepSize", "-0.1", NULL);
    check("doStep_wrong_point", DoStep(a, 0.5, 0.1, 1), fmi2Error);
    check_msg("doStep_wrong_point_msg", "0.5", "last successful communication point is 0", NULL);
    check("illegal_calls_not_forwarded", get1(a, CALLS) == calls0, 1);

    /* ---- doStep, last successful time after a failed step, retry */
    check("doStep_ok", DoStep(a, 0.0, 0.1, 1), fmi2OK);
    check("lastSuccessfulTime_status", GetRealStatus(a, fmi2LastSuccessfulTime, &t), fmi2OK);
    check_time("lastSuccessfulTime_after_ok", t, 0.1);
    check_time("x_after_step", get1(a, X), 1.0 + 2.0 * 0.1);
    check("set_fail_flag", set1(a, FAILFLAG, 1.0), fmi2OK);
    check("doStep_failing", DoStep(a, 0.1, 0.1, 1), fmi2Error);
    check_msg("doStep_failing_msg", "fails as asked", NULL, NULL);
    GetRealStatus(a, fmi2LastSuccessfulTime, &t);
    check_time("lastSuccessfulTime_after_failed", t, 0.1);
    check("doStepStatus_query", GetStatus(a, fmi2DoStepStatus, &stv), fmi2OK);
    check("doStepStatus_value", stv, fmi2Error);
    check("doStep_from_failed_end", DoStep(a, 0.2, 0.1, 1), fmi2Error);
    set1(a, FAILFLAG, 0.0);
    check("doStep_retry_ok", DoStep(a, 0.1, 0.1, 1), fmi2OK);
    GetStatus(a, fmi2DoStepStatus, &stv);
    check("doStepStatus_after_retry", stv, fmi2OK);
    GetRealStatus(a, fmi2LastSuccessfulTime, &t);
    check_time("lastSuccessfulTime_after_retry", t, 0.2);

    /* ---- status inquiries: answered by the shim (the stand-in aborts if one reaches it) */
    fmi2Integer iv; fmi2Boolean bv = 7; fmi2String sv;
    check("getStatus_pending", GetStatus(a, fmi2PendingStatus, &stv), fmi2Discard);
    check("getRealStatus_other", GetRealStatus(a, fmi2DoStepStatus, &t), fmi2Discard);
    check("getIntegerStatus", GetIntegerStatus(a, fmi2DoStepStatus, &iv), fmi2Discard);
    check("getBooleanStatus_terminated", GetBooleanStatus(a, fmi2Terminated, &bv), fmi2OK);
    check("getBooleanStatus_value", bv, 0);
    check("getBooleanStatus_other", GetBooleanStatus(a, fmi2DoStepStatus, &bv), fmi2Discard);
    check("getStringStatus", GetStringStatus(a, fmi2DoStepStatus, &sv), fmi2Discard);
    check("getStatus_null_out", GetStatus(a, fmi2DoStepStatus, NULL), fmi2Error);
    check("getRealStatus_null_out", GetRealStatus(a, fmi2LastSuccessfulTime, NULL), fmi2Error);

    /* ---- FMU states: the registry */
    fmi2FMUstate s1 = NULL, none = NULL, dup, s2 = NULL, s3;
    int foreign = 42;
    size_t n = 0;
    double x1 = get1(a, X);
    check("getState_null_out", GetState(a, NULL), fmi2Error);
    check("getState", GetState(a, &s1), fmi2OK);
    check("setState_null", SetState(a, NULL), fmi2Error);
    check_msg("setState_null_msg", "fmi2SetFMUstate", "not a live state", NULL);
    check("setState_foreign", SetState(a, &foreign), fmi2Error);
    check("size_foreign", StateSize(a, &foreign, &n), fmi2Error);
    check("freeState_null_ignored", FreeState(a, &none), fmi2OK);
    check("freeState_null_pointer", FreeState(a, NULL), fmi2Error);
    check("doStep_after_getState", DoStep(a, 0.2, 0.1, 1), fmi2OK);
    check("setState", SetState(a, s1), fmi2OK);
    check_time("x_restored", get1(a, X), x1);
    GetRealStatus(a, fmi2LastSuccessfulTime, &t);
    check_time("time_restored", t, 0.2);
    check("doStep_from_restored_time", DoStep(a, 0.2, 0.1, 1), fmi2OK);
    dup = s1;
    check("getState_reuse", GetState(a, &s1), fmi2OK);
    check("getState_reuse_same_handle", s1 == dup, 1);
    check_time("live_inner_states_1", get1(a, LIVE), 1);
    check("size", StateSize(a, s1, &n), fmi2OK);
    check("size_has_header", n > 32, 1);
    fmi2Byte* bytes = (fmi2Byte*)malloc(n + 16);
    check("serialize_small_buffer", Serialize(a, s1, bytes, n - 1), fmi2Error);
    check_msg("serialize_small_buffer_msg", "buffer", "needs", NULL);
    check("serialize_null_buffer", Serialize(a, s1, NULL, n), fmi2Error);
    check("serialize", Serialize(a, s1, bytes, n + 16), fmi2OK);
    double x2 = get1(a, X);
    check("freeState", FreeState(a, &s1), fmi2OK);
    check("freeState_sets_null", s1 == NULL, 1);
    check("freeState_double", FreeState(a, &dup), fmi2Error);
    check_msg("freeState_double_msg", "fmi2FreeFMUstate", "already freed", NULL);
    check("setState_freed", SetState(a, dup), fmi2Error);
    check("size_freed", StateSize(a, dup, &n), fmi2Error);
    check("serialize_freed", Serialize(a, dup, bytes, n), fmi2Error);
    check_time("live_inner_states_0", get1(a, LIVE), 0);
    check("doStep_more", DoStep(a, 0.3, 0.1, 1), fmi2OK);
    check("deserialize", DeSerialize(a, bytes, n, &s2), fmi2OK);
    dup = s2;
    check("deserialize_reuse", DeSerialize(a, bytes, n, &s2), fmi2OK);
    check("deserialize_reuse_same_handle", s2 == dup, 1);
    check_time("live_inner_states_reuse", get1(a, LIVE), 1);
    check("setState_deserialized", SetState(a, s2), fmi2OK);
    check_time("x_deserialized", get1(a, X), x2);
    GetRealStatus(a, fmi2LastSuccessfulTime, &t);
    check_time("time_deserialized", t, 0.3);
    s3 = &foreign;
    check("deserialize_null_bytes", DeSerialize(a, NULL, n, &s3), fmi2Error);
    check("deserialize_size0", DeSerialize(a, bytes, 0, &s3), fmi2Error);
    check("deserialize_no_header", DeSerialize(a, "ST12345678", 10, &s3), fmi2Error);
    memcpy(bytes + 32, "BAD!", 4);
    check("deserialize_damaged", DeSerialize(a, bytes, 36, &s3), fmi2Error);  /* unsigned */
    check_msg("deserialize_damaged_msg", "fmi2DeSerializeFMUstate", "checksum mismatch", NULL);
    sign(bytes, 36);  /* re-signed: it reaches the inner library, which rejects it */
    check("deserialize_rejected", DeSerialize(a, bytes, 36, &s3), fmi2Error);
    check_msg("deserialize_rejected_msg", "fmi2DeSerializeFMUstate", "rejected: bad bytes", NULL);
    check("deserialize_rejected_untouched", s3 == &foreign, 1);
    memcpy(bytes + 32, "ST", 2);
    sign(bytes, 40);
    check("deserialize_short", DeSerialize(a, bytes, 40, &s3), fmi2Error);
    check_msg("deserialize_short_msg", "rejected", "not a stand-in state", NULL);
    check_time("live_inner_states_rejected_freed", get1(a, LIVE), 1);

    /* ---- a state set into another instance */
    fmi2Component b = new_instance("b", 1);
    check("instantiate_b", b != NULL, 1);
    check("setState_other_instance", SetState(b, s2), fmi2OK);
    check_time("x_other_instance", get1(b, X), x2);
    check("doStep_other_instance", DoStep(b, 0.3, 0.1, 1), fmi2OK);
    check("freeState_on_other_instance", FreeState(b, &s2), fmi2OK);
    check_time("live_inner_states_end", get1(a, LIVE), 0);

    /* ---- two threads on one instance: each gets its own status */
    Worker w1 = {b, X, 666.0, fmi2Error, 0}, w2 = {b, RATE, 1.0, fmi2OK, 0};
    ThreadArg ta1 = {work, &w1}, ta2 = {work, &w2};
    Thread t1 = thread_start(&ta1), t2 = thread_start(&ta2);
    thread_join(t1);
    thread_join(t2);
    check("thread_error_calls_wrong_status", w1.wrong, 0);
    check("thread_ok_calls_wrong_status", w2.wrong, 0);

    /* ---- terminate, reset */
    check("terminate", Terminate(a), fmi2OK);
    check("doStep_after_terminate", DoStep(a, 0.4, 0.1, 1), fmi2Error);
    check_msg("doStep_after_terminate_msg", "fmi2DoStep", "terminated", NULL);
    check("terminate_twice", Terminate(a), fmi2Error);
    check("getReal_terminated", GetReal(a, &vx, 1, buf), fmi2OK);
    check("setReal_terminated", set1(a, X, 1.0), fmi2Error);
    check("reset", Reset(a), fmi2OK);
    check("doStep_after_reset", DoStep(a, 0.0, 0.1, 1), fmi2Error);
    check("setup_after_reset", SetupExperiment(a, 0, 0.0, 5.0, 0, 0.0), fmi2OK);
    check("enterInit_after_reset", EnterInit(a), fmi2OK);
    check("exitInit_after_reset", ExitInit(a), fmi2OK);
    check("doStep_at_old_time", DoStep(a, 0.0, 0.1, 1), fmi2Error);
    check("doStep_at_start_time", DoStep(a, 5.0, 0.5, 1), fmi2OK);
    GetRealStatus(a, fmi2LastSuccessfulTime, &t);
    check_time("lastSuccessfulTime_from_start", t, 5.5);
    check("doStep_tiny_drift_ok", DoStep(a, 5.5 + 1e-12, 0.5, 1), fmi2OK);

    FreeInstance(a);
    FreeInstance(b);
    free(bytes);
    printf("failures %d\n", failures);
    return failures ? 1 : 0;
}
