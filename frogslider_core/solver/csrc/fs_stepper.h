/* FrogSlider stepper in C99. Its numpy reference, frogslider_core/baselines/numpy_stepper.py,
 * is the same method statement for statement (the tests hold the two together to round-off).
 *
 * Stick: closed form of the thermal modes + break-away located by Newton/bisection.
 * Slip: exponential Radau IIA collocation (K stages, M modes) with step doubling, trusted single
 * solves, the stop u = 0 located by Newton on the step length.
 *
 * No globals: every function works on the structs it is given (re-entrant, thread-safe as long
 * as a fs_cache is not shared between threads). The caller owns every array of fs_model
 * (C-contiguous float64); C only reads them.
 */
#ifndef FS_STEPPER_H
#define FS_STEPPER_H

#include <stdint.h>

#if defined(_WIN32) || defined(__CYGWIN__)
#  if defined(FS_BUILD)
#    define FS_API __declspec(dllexport)
#  else
#    define FS_API
#  endif
#elif defined(__GNUC__)
#  define FS_API __attribute__((visibility("default")))
#else
#  define FS_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

#define FS_API_VERSION 3
#define FS_KMAX 8          /* most Radau stages supported */

/* result / bail codes (fs_report.code) */
enum {
    FS_DONE = 0,
    FS_BAIL_HEAT = 1,      /* REFINE: heat gain beyond the modes (tail closure in a solve) */
    FS_BAIL_COLLAPSE = 2,  /* REFINE: step-size underflow in the step-size control */
    FS_BAIL_PRESSURE = 3,  /* tail closure of the pressure failed (den <= 0.5) */
    FS_BAIL_PMAX = 4,      /* p > p_max after a slip step (runaway) */
    FS_BAIL_STEPS = 5,     /* more than max_steps in one interval */
    FS_BAIL_EVENTS = 6,    /* more than max_events in one interval */
    FS_BAIL_CONTROL = 7,   /* step-size control failed (> 200 solves in one step) */
    FS_BAIL_STOP = 8,      /* step size underflow locating a stop */
    FS_BAIL_LAW = 9,       /* the friction law callback returned a negative/non-finite value */
    FS_BAIL_ARGS = 10,     /* invalid arguments (K, M, cache dimensions, law) */
    FS_BAIL_NONFINITE = 11 /* the interval's end state is not finite (an input overflowed it) */
};

enum { FS_LAW_STRIBECK = 0, FS_LAW_TABLE = 1, FS_LAW_CALLBACK = 2 };

/* f(u) of a CALLBACK law (the law's own `smooth` semantics, any real u) */
typedef double (*fs_law_fn)(double u, void *user);

typedef struct {
    int32_t kind;          /* FS_LAW_* */
    int32_t n;             /* TABLE: number of points (>= 2) */
    double f_c, f_s, v_s, f_v;  /* STRIBECK (Coulomb: f_s = f_v = 0, v_s = 1) */
    const double *u;       /* TABLE: u[0] = 0 < u[1] < ... */
    const double *f;       /* TABLE: f values */
    fs_law_fn fn;          /* CALLBACK */
    void *user;            /* CALLBACK: passed to fn */
} fs_law;

typedef struct {
    double eps1, gamma, Bi, m0, F_static;
    double ltol;           /* tol * ltol_factor */
    double h_max, p_max;
    int64_t max_steps, max_events;
    int32_t want_z, want_theta, want_center;
    double tail_p, tail_face, tail_center;
    int32_t K;             /* Radau stages (1..FS_KMAX) */
    int32_t M;             /* thermal modes */
    int32_t S;             /* dense-output samples */
    const double *lam, *c, *w_p, *w_face, *w_center;   /* M each */
    const double *cR;      /* K: Radau nodes */
    const double *A;       /* K x K */
    const double *L;       /* K x K: Lagrange coefficients */
    const double *fact;    /* K: k! */
    const double *dense;   /* S x (K+1): dense output through 0, c_1..c_K */
    const double *samples; /* S */
    fs_law law;
} fs_model;

/* the scalar state (cstepper.FsState mirrors it; solver/state.py is its JSON form) */
typedef struct {
    double t, z, u, direction;
    int32_t stuck;
    double h_next;
    int32_t trusted;
    double trusted_hF, trusted_hT;
    int64_t n_steps, n_events;
    double h_F, h_T;
} fs_state;

/* continue an interval interrupted by a REFINE bail */
typedef struct {
    double t_end;
    int64_t steps, events;
} fs_resume;

typedef struct {
    int32_t code;          /* FS_DONE or FS_BAIL_* */
    int64_t interval;      /* index of the interval that bailed (= n when done) */
    int64_t rows;          /* output rows written */
    /* diagnostics at the failure point */
    double t, h, p, heat_gain, u, direction;
    /* for resuming the interval in progress (REFINE bails) */
    double t_end;
    int64_t steps, events;
} fs_report;

/* step-coefficient cache (C slots keyed by h) + the work buffers of a run */
typedef struct fs_cache fs_cache;

FS_API int fs_api_version(void);
FS_API fs_cache *fs_cache_new(int K, int M, int C);
FS_API void fs_cache_free(fs_cache *cache);
FS_API void fs_cache_clear(fs_cache *cache);

/* Advance through the held-input intervals dts[i] (inputs hFs[i], hTs[i]); after each interval
 * with record[i] != 0 the outputs (with h_F = rec_hF[i]) go to the next row of out (7 per row:
 * z, zdot, p, theta, theta_center, friction, stuck). Returns the intervals done (= rep->interval).
 * On a bail: intervals before it are committed to st/a; for FS_BAIL_HEAT / FS_BAIL_COLLAPSE st/a
 * are the state at the failure point inside the interval and st_start/a_start (if not NULL) the
 * state at its start; for every other bail st/a (and st_start/a_start) are the state at the start
 * of the failed interval. resume (or NULL): the first interval continues with its t_end and the
 * steps/events already counted in it (from the fs_report of a REFINE bail). */
FS_API int64_t fs_run_intervals(const fs_model *model, fs_cache *cache, fs_state *st, double *a,
                                int64_t n, const double *dts, const double *hFs,
                                const double *hTs, const unsigned char *record,
                                const double *rec_hF, double *out, const fs_resume *resume,
                                fs_state *st_start, double *a_start, fs_report *rep);

/* fs_run_intervals with dense output: consecutive intervals with dts > 0 and equal inputs run
 * as one held-input interval, and the outputs of those inside it are the phase's own solution
 * at their end times (a step of the method from the start of the step that passes them), so
 * the output grid does not cut the steps. An interval alone (inputs that change every interval,
 * a single advance) takes the same steps as fs_run_intervals. On a bail: rep->interval is the
 * interval in which it happened (the rows before it written); st/a are the state at the start
 * of its run of equal inputs, or for FS_BAIL_HEAT / FS_BAIL_COLLAPSE the failure point (a step's
 * start), resumed as fs_run_intervals' (rep->t_end: the end of that interval). */
FS_API int64_t fs_run_dense(const fs_model *model, fs_cache *cache, fs_state *st, double *a,
                            int64_t n, const double *dts, const double *hFs, const double *hTs,
                            const unsigned char *record, const double *rec_hF, double *out,
                            const fs_resume *resume, fs_state *st_start, double *a_start,
                            fs_report *rep);

/* the seven outputs at the state (st, a) with the direct-feedthrough input h_F; returns FS_DONE
 * or a bail code (FS_BAIL_PRESSURE, FS_BAIL_LAW); rep may be NULL */
FS_API int fs_outputs(const fs_model *model, const fs_state *st, const double *a, double h_F,
                      double *out7, fs_report *rep);

/* A held-input step with no Python around it (an FMU's doStep, called by its native layer):
 * the state (st, a) of a solver, the inputs to hold and the scratch to undo a failed step. The
 * caller (stepper.FrogSlider.fill_fast) fills it and keeps everything it points to alive;
 * ready = 0 refuses every step. */
typedef struct {
    int32_t ready;
    int32_t M;             /* the amplitudes in a (= model->M) */
    const fs_model *model;
    fs_cache *cache;
    fs_state *st;
    double *a;
    unsigned char *save;   /* sizeof(fs_state) + M doubles: the state before the step */
    double h_F, h_T;       /* the held inputs */
    double dt_unit;        /* the caller's time per unit of tau (a step of h is h / dt_unit) */
    int64_t steps;         /* steps done here: outputs computed before a change are old */
    int32_t check;         /* 1: refuse a step whose mapped outputs are not all finite */
    int32_t n_vr;          /* the value references 0 .. n_vr - 1 that real_of / bool_of map */
    double scale[7], offset[7];  /* the caller's outputs: offset + scale * y (fs_outputs' y;
                                  * scale * y where offset = 0) */
    const int8_t *real_of; /* per value reference: the fs_outputs index of a Real output, -1 */
    const int8_t *bool_of; /* the same for a Boolean output (stuck: y != 0), -1 */
    double out[7];         /* the mapped outputs at ... */
    int64_t out_steps;     /* ... this count of steps; -1: none (the caller resets it when
                            * the inputs or the state change under it) */
} fs_fast;

/* Advance the state of ``handle`` (an fs_fast) by h / dt_unit with its inputs held: the same
 * call as one interval of fs_run_intervals without outputs; with check, the outputs after it
 * (h_F held) mapped by offset + scale * y must be finite. All or nothing: 0 when done (steps
 * + 1), otherwise the state is as it was and the return is -1 (not ready, h / dt_unit not
 * finite and >= 0, outputs that fail or are not finite) or the bail code; the caller then takes
 * its full path (which repeats the step, refines the modes or reports). void *: the type of the
 * native layer's function pointer. */
FS_API int fs_fast_step(void *handle, double h);

/* The outputs of ``handle``'s state (h_F held) for the value references vr[0..n-1], into
 * reals[i] (the Real outputs; reals may be NULL when n = 0) or bools[i] (the Boolean ones, when
 * reals is NULL): computed once per step (out, out_steps), mapped by scale and offset. 0 when
 * done; -1 (nothing written) when not ready, a value reference is not an output of that type,
 * or the outputs fail or are not finite: the caller's full path then answers. */
FS_API int fs_fast_get(void *handle, const unsigned int *vr, size_t n, double *reals, int *bools);

/* f(u) and df/du of the model's law (df may be NULL); returns FS_DONE or FS_BAIL_LAW */
FS_API int fs_law_value(const fs_law *law, double u, double *f, double *df);

#ifdef __cplusplus
}
#endif
#endif
