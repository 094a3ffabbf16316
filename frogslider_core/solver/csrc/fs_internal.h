/* Private declarations of the FrogSlider C stepper (not exported). */
#ifndef FS_INTERNAL_H
#define FS_INTERNAL_H

#include <math.h>
#include <stddef.h>

#ifndef FS_BUILD
#define FS_BUILD  /* compiling the library: export the FS_API functions */
#endif
#include "fs_stepper.h"

#if defined(__GNUC__) && !defined(_WIN32)
#  define FS_HIDDEN __attribute__((visibility("hidden")))
#else
#  define FS_HIDDEN
#endif

/* max(a, b) / min(a, b) where the second argument wins only if strictly greater / smaller: a
 * is kept on ties (the sign of zero) and when b is NaN, as numpy's reference (Python's max,
 * min) does; fmax / fmin would differ there */
#define MAX_KEEP_FIRST(a, b) ((b) > (a) ? (b) : (a))
#define MIN_KEEP_FIRST(a, b) ((b) < (a) ? (b) : (a))

/* Newton iterations before a solve fails (the step is then retried shorter): one that has not
 * converged by then cycles or diverges (Hairer-Wanner's Radau5 stops at 7) */
#define FS_NEWTON_MAX_ITER 10

/* Newton's divergence test (numpy_stepper.newton_diverging): from the third update on, one
 * that did not shrink while above 1e-3 (scaled) */
static inline int fs_newton_diverging(double worst, double previous, int it)
{
    return it >= 2 && worst >= previous && worst > 1e-3;
}

/* solve results */
enum { SOLVE_OK = 0, SOLVE_FAILED = 1, SOLVE_HEAT = 2, SOLVE_LAW = 3 };

/* result of one collocation step: z_end, U[K], G[K], P[K], F[K] */
#define RES_LEN (1 + 4 * FS_KMAX)

struct fs_cache {
    int K, M, C;
    int64_t clock;  /* counts look-ups: the least recently used slot is replaced */
    int64_t *used;  /* C: the clock at each slot's last use */
    double *ck;     /* C: the step lengths (NaN: empty) */
    double *cE;     /* C x K x M: exp(-lam c_j h) */
    double *cWpE;   /* C x K x M: w_p * cE */
    double *cB;     /* C x K x K */
    double *cCW;    /* C x M x K */
    /* work buffers of fs_run_intervals */
    double *wa;     /* M: the work copy of a */
    double *work;   /* M */
    double *bufa;   /* 4 x M: full, mid, half, scratch */
    double *wd;     /* 2 x M: fs_run_dense's phase start and its output state */
    double bufr[4][RES_LEN];
    /* Newton's guess weights of the two half steps (fs_slip.c half_weights); gw_ok: computed */
    double gw[2][FS_KMAX * (FS_KMAX + 1)];
    int gw_ok;
};

/* what every step needs */
typedef struct {
    const fs_model *m;
    fs_cache *c;
    fs_report *diag;   /* diagnostics of a bail (t, h, p, heat_gain, u, direction) */
    int jump;          /* h_T jumped at the interval start and no phase has run since */
    /* the last accepted slip step of this slip (not cut by the interval's end) and its scaled
     * error, for the predictive step-size control (fs_slip.c); h_acc = 0: none. Kept only
     * within one interval, so a state saved between intervals restarts the same way */
    double h_acc, err_acc;
    /* a Newton failure in a decelerating slip step (past the stop u = 0, where the Stribeck
     * law's e^(-u/v_s) explodes) seen in this slip: its later steps are capped short of the
     * stop (fs_slip.c approach_cap). Reset with h_acc */
    int approach;
    /* this slip's step failed a sub-step and is retried shorter: a slip from rest does not take
     * its start step again (fs_slip.c takeoff_rate). Reset with h_acc */
    int retry;
    /* the last slip step, for the dense output (fs_slip_at): the length of its full solve
     * (bufr[FULL]; 0: none), and halved = 1 when it was accepted as two halves (bufa/bufr[MID]
     * the first one's end, bufr[HALF] the second) */
    double h_full;
    int halved;
    int second;        /* the buffer of the second half (HALF, or SCR for a located stop) */
    int dense;         /* in a run of fs_run_dense's: a stop's step is solved as two halves */
    /* the solves collocate w = ln u instead of u (a take-off step, fs_slip.c takeoff_rate), and
     * whether the last slip step did (its dense output is solved the same way) */
    int ln_u, ln_u_step;
} fs_ctx;

/* exp(z), with 0 straight away where it underflows to 0 anyway (z < -745.13): libm's
 * underflow path (errno, the FP flags) costs a call each time, and a light plate's flash runs
 * the Stribeck law at u / v_s >> 745 in every Newton iteration. The same bits as exp. */
static inline double fs_exp(double z)
{
    return z < -745.5 ? 0.0 : exp(z);
}

/* f and df/du of a law (df may be NULL): 0, or FS_BAIL_LAW. The Stribeck law inline (hot). */
FS_HIDDEN int fs_law_eval_other(const fs_law *law, double u, double *f, double *df);

static inline int fs_law_eval(const fs_law *law, double u, double *f, double *df)
{
    if (law->kind == FS_LAW_STRIBECK) {
        double e = fs_exp(-u / law->v_s);
        *f = law->f_c + law->f_s * e + law->f_v * u;
        if (df)
            *df = -law->f_s / law->v_s * e + law->f_v;
        return 0;
    }
    return fs_law_eval_other(law, u, f, df);
}

/* p = max(0, w_p . a + tail) (eq. 7, unilateral) with the quasi-static tail of the truncated
 * modes, which depends on the friction heat Q = heat_gain p: solved exactly (linear in p).
 * Returns -1.0 where that closure fails (1 - tail_p heat_gain <= 0.5: a bail) */
static inline double fs_pressure(const double *a, double heat_gain, double hT, const fs_model *md)
{
    int M = md->M;
    double num = 0.0;
    for (int m = 0; m < M; m++)
        num += md->w_p[m] * a[m];
    num += md->tail_p * md->Bi * hT;
    if (num <= 0.0)
        return 0.0;
    double den = 1.0 - md->tail_p * heat_gain;
    if (den <= 0.5)
        return -1.0;
    return num / den;
}

static inline double fs_slip_direction(double drive, double fallback)
{
    if (drive != 0.0)
        return copysign(1.0, drive);
    return fallback;
}

static inline void fs_start_slip(fs_state *st, double m0_hF)
{
    st->trusted = 0;
    st->stuck = 0;
    st->direction = fs_slip_direction(m0_hF, st->direction);
    st->u = 0.0;
}

/* fs_coefficients.c */
FS_HIDDEN void fs_phis(double z, int K, double *out);
FS_HIDDEN int fs_coefficients(double h, const fs_model *md, fs_cache *c);

/* fs_newton.c */
FS_HIDDEN int fs_newton(const double *P0, const double *B, const double *hA, double u0,
                        const fs_model *md, double hT, double drive, double *U, double *G,
                        int max_iter, int ln_u);
FS_HIDDEN int fs_solve(double h, const double *a0, double z0, double u0, double g0, double f0,
                       const double *guess, double drive, double hT, double direction,
                       fs_ctx *ctx, double *a_end, double *res, double *gain_out);

/* fs_stick.c */
FS_HIDDEN int fs_contact_open(const double *a, double hT, const fs_model *md);
FS_HIDDEN int fs_advance_open(fs_state *st, double *a, double remaining, double h_F, double hT,
                              double xtol, const fs_model *md, double *work, double *scan);
FS_HIDDEN int fs_advance_stuck(fs_state *st, double *a, double remaining, double h_F, double hT,
                               double xtol, const fs_model *md, double *work, double *scan);
FS_HIDDEN void fs_closed_at(const fs_state *s0, const double *a0, double s, double h_F,
                            double hT, const fs_model *md, fs_state *st, double *a_out);

/* fs_slip.c: returns a bail code; *event, *nsolves */
FS_HIDDEN int fs_advance_slip(fs_state *st, double *a, double remaining, double h_F, double hT,
                              double xtol, fs_ctx *ctx, int *event, int64_t *nsolves);
/* the slip from (st, a) over hp (inside the slip step just taken from there): a_out, *z, *u */
FS_HIDDEN int fs_slip_at(const fs_state *st, const double *a, double hp, double h_F, double hT,
                         fs_ctx *ctx, double *a_out, double *z_out, double *u_out);

#endif
