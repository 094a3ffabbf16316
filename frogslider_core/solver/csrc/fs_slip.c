/* The slip phase: step doubling / step-size control, trusted single solves, the stop (u = 0)
 * located by Newton on the step length. */
#include "fs_internal.h"

/* The step-size grid: a step length rounded down to a quarter octave, 2^(j/4) 2^e (exact
 * constants: the same grid on every platform). The slips of a run then take steps of repeating
 * lengths, whose coefficients (O(modes) work each) come from the cache: a light plate's flashes
 * otherwise take thousands of steps of ever-new lengths. */
static double quantize(double h)
{
    static const double q[4] = {0.5, 0.5946035575013605, 0.7071067811865476,
                                0.8408964152537145};  /* 2^(j/4) / 2 */
    if (!(h > 0.0) || !isfinite(h))
        return h;
    int e;
    double m = frexp(h, &e);  /* h = m 2^e, m in [0.5, 1) */
    int j = 3;
    while (j > 0 && m < q[j])
        j--;
    return ldexp(q[j], e);
}

/* The step that a decelerating slip (u' = sf < 0 at u0 > 0) may take once a step past its stop
 * has failed (ctx->approach; numpy_stepper.approach_cap): to u = max(8 v_s, u0 / 10) on the
 * linear fall u0 + sf t from higher up (at most 1e6 v_s), else twice the linear time to the
 * stop. Past the stop u < 0, where the Stribeck law's e^(-u/v_s) explodes and Newton fails; a
 * light plate's flash decelerates at |u'| ~ 1e9 with errors far below tol, so without the cap
 * the step after each failure grew 4x back past the stop and failed again (every other step,
 * ~8 per flash). INFINITY (no cap) within 100x of the step-size collapse limit at t: the cap
 * must not stall the slip (nor creep toward the limit) */
static double approach_cap(double u0, double sf, double v_s, double t)
{
    double hc;
    if (u0 > 1e6 * v_s)  /* ~5 steps of u0 / 10 at most: a v_s ~ 0 would creep up on the stop */
        return INFINITY;
    if (u0 > 16.0 * v_s)
        hc = (u0 - MAX_KEEP_FIRST(8.0 * v_s, 0.1 * u0)) / -sf;
    else
        hc = 2.0 * u0 / -sf;
    return hc > 1e-12 * MAX_KEEP_FIRST(1.0, t) ? hc : INFINITY;
}

/* The take-off rate lam = -eps1 F'(u0) p0 of a speeding-up slip (u' = sf > 0 at u0 >= 0), or 0:
 * where the friction law falls with speed (the Stribeck drop) u grows like e^(lam t) until it
 * nears v_s, at lam ~ 4e7 on a light plate. u's collocation polynomial follows ~1.5 e-folds of
 * that per step at tol; w = ln u is a straight line there, so a step over one e-fold or more
 * (lam h >= 1) collocates w instead (ctx->ln_u, fs_newton), where u' ~ lam u (sf <= 2 lam u0:
 * not where the drive's excess still dominates, as just after a reversal). A flash from rest
 * (a break-away: sf h0 <= ltol, u' ~ 0) starts with a step h0 of TAKEOFF_EFOLDS / lam (on the
 * step grid, at most h_max) where the last slip's h_next (the ns of a flash's end) is shorter:
 * u stays far below tol for those e-folds, where 4x growth from h_next took ~5 steps. Only
 * where the take-off is a flash, lam >= TAKEOFF_FLASH (1/tau: 1e3x faster than the heat
 * diffuses across the plate; the paper's lam ~ 5): there a long first step's error estimate is
 * less reliable (a dense run at tol 1e-5 broke err <= tol). numpy_stepper.takeoff_rate.
 * Returns -1 where the law fails (a bail, as in a solve). */
#define TAKEOFF_EFOLDS 4.0
#define TAKEOFF_FLASH 1e3
static double takeoff_rate(const fs_model *md, double u0, double p0, double sf)
{
    double f, df;
    if (!(u0 >= 0.0 && sf > 0.0))
        return 0.0;
    if (fs_law_eval(&md->law, u0, &f, &df))
        return -1.0;
    double lam = -md->eps1 * df * p0;
    return lam > 0.0 ? lam : 0.0;
}

/* one quantity's share of the step-doubling estimate: |d| / (2^order - 1) / (ltol (1 + |v|)) */
static double scaled(double v, double d, double den, double ltol)
{
    return fabs(d) / den / (ltol * (1.0 + fabs(v)));
}

/* The step-doubling error estimate (one step of h against two of h/2, order 2K-1): the worst
 * scaled difference of u and p at the step end, and of z, theta(1), theta(0) where wanted.
 * jump: the step starts at a jump of h_T. The flux into the modes then jumps and p, theta
 * move like a power of (tau - tau_jump) below the method's order, so the order-(2K-1)
 * Richardson factor 1/(2^(2K-1) - 1) would underestimate the error (~130x); the raw
 * difference bounds it for any local order >= 1. */
static double step_error(const double *full_a, const double *full_r, const double *half_a,
                         const double *half_r, const fs_model *md, int jump)
{
    const int K = md->K, M = md->M;
    double ltol = md->ltol;
    double den = jump ? 1.0 : pow(2.0, 2 * K - 1) - 1.0;
    double worst = scaled(half_r[K], half_r[K] - full_r[K], den, ltol);
    double e = scaled(half_r[3 * K], half_r[3 * K] - full_r[3 * K], den, ltol);
    worst = MAX_KEEP_FIRST(worst, e);
    if (md->want_z) {
        e = scaled(half_r[0], half_r[0] - full_r[0], den, ltol);
        worst = MAX_KEEP_FIRST(worst, e);
    }
    for (int row = 0; row < 2; row++) {
        if (!(row == 0 ? md->want_theta : md->want_center))
            continue;
        const double *w = row == 0 ? md->w_face : md->w_center;
        double v = 0.0, d = 0.0;
        for (int m = 0; m < M; m++) {
            v += w[m] * half_a[m];
            d += w[m] * (half_a[m] - full_a[m]);
        }
        e = scaled(v, d, den, ltol);
        worst = MAX_KEEP_FIRST(worst, e);
    }
    return worst;
}

/* the collocation polynomial of u on the dense samples: argmin, min, first sample below 0 */
static void dense_scan(double u0, const double *U, const fs_model *md, int *kb_out,
                       double *best_out, int *kneg_out)
{
    const int S = md->S, K = md->K;
    double best = INFINITY;
    int kb = 0, kneg = -1;
    for (int q = 0; q < S; q++) {
        const double *row = md->dense + (size_t)q * (K + 1);
        double v = row[0] * u0;
        for (int j = 0; j < K; j++)
            v += row[1 + j] * U[j];
        if (v < best) {
            best = v;
            kb = q;
        }
        if (v < 0.0 && kneg < 0)
            kneg = q;
    }
    *kb_out = kb;
    *best_out = best;
    *kneg_out = kneg;
}

enum { FULL = 0, MID = 1, HALF = 2, SCR = 3 };

/* a solve's HEAT / LAW result as a bail (with the diagnostics), or 0 */
static int solve_bail(int r, fs_ctx *ctx, double h, double gain)
{
    if (r == SOLVE_HEAT) {
        ctx->diag->h = h;
        ctx->diag->heat_gain = gain;
        return FS_BAIL_HEAT;
    }
    if (r == SOLVE_LAW)
        return FS_BAIL_LAW;
    return 0;
}

/* The Lagrange weights W[j (K+1) + i] that carry values at 0 and the nodes (x_0 = 0, x_i = c_i)
 * to the fractions y_j = scale * c_j + offset: Newton's first guess at those fractions of a
 * solved step (guess_from) */
static void guess_weights(double scale, double offset, const fs_model *md, double *W)
{
    const int K = md->K;
    double x[FS_KMAX + 1];
    x[0] = 0.0;
    for (int j = 0; j < K; j++)
        x[j + 1] = md->cR[j];
    for (int j = 0; j < K; j++) {
        double y = offset + scale * md->cR[j];
        for (int i = 0; i <= K; i++) {
            double w = 1.0;
            for (int m = 0; m <= K; m++)
                if (m != i)
                    w *= (y - x[m]) / (x[i] - x[m]);
            W[j * (K + 1) + i] = w;
        }
    }
}

/* Newton's first guess (U[K], G[K]) at the fractions of W (guess_weights) of a solved step
 * (res = bufr of that step, start u0, g0): its collocation polynomials through 0 and the
 * nodes. The half steps, the dip's confirmation and the stop's solves start there instead of
 * from the start values: fewer iterations (numpy_stepper.guess_from) */
static void guess_with(const double *res, double u0, double g0, const double *W, int K,
                       int ln_u, double *out)
{
    for (int j = 0; j < K; j++) {
        double su = 0.0, sg = 0.0;
        for (int i = 0; i <= K; i++) {
            double w = W[j * (K + 1) + i];
            double u = i == 0 ? u0 : res[i];
            su += w * (ln_u ? log(u) : u);  /* a take-off step's polynomial is w = ln u's */
            sg += w * (i == 0 ? g0 : res[K + i]);
        }
        out[j] = su;
        out[K + j] = sg;
    }
}

/* the same at the fractions scale * c_j + offset (weights computed here: the dip and the stop,
 * whose fractions vary; the half steps' two sets are the cache's, computed once) */
static void guess_from(const double *res, double u0, double g0, double scale, double offset,
                       const fs_model *md, int ln_u, double *out)
{
    double W[FS_KMAX * (FS_KMAX + 1)];
    guess_weights(scale, offset, md, W);
    guess_with(res, u0, g0, W, md->K, ln_u, out);
}

/* the half steps' weights (fractions c_j / 2 and 1/2 + c_j / 2), once per cache: they depend
 * only on the nodes, fixed by K */
static const double *half_weights(const fs_model *md, fs_cache *c, int second)
{
    if (!c->gw_ok) {
        guess_weights(0.5, 0.0, md, c->gw[0]);
        guess_weights(0.5, 0.5, md, c->gw[1]);
        c->gw_ok = 1;
    }
    return c->gw[second];
}

#define SOLVE(hh, a0_, z0_, u0_, g0_, f0_, guess_, ba, br) \
    fs_solve((hh), (a0_), (z0_), (u0_), (g0_), (f0_), (guess_), drive, hT, d, ctx, (ba), (br), \
             &gain)

/* The stop's solves over hh (guesses from the full solve of length h): one solve into SCR, or
 * with dense output (ctx->dense) two halves, into MID and SCR. A dense run's slip steps are
 * not cut at the output times, so the step a stop ends can be as long as tol allows, and a
 * single solve of it carries the full solve's error (~2^(2K-1) x the accepted halves', and it
 * sets the state the stuck phase after the stop starts from); the halves are as accurate as
 * every other step's. Returns the solve's result (SOLVE_*). */
static int locate_solve(double hh, double h, const double *a, double z0, double u0, double sg,
                        double sf, double drive, double hT, double d, fs_ctx *ctx,
                        double *gain_out)
{
    const fs_model *md = ctx->m;
    fs_cache *c = ctx->c;
    const int K = md->K, M = md->M;
    double gs[2 * FS_KMAX], gain = 0.0;
    double *bm = c->bufa + (size_t)MID * M, *bs = c->bufa + (size_t)SCR * M;
    int r;
    if (!ctx->dense) {
        guess_from(c->bufr[FULL], u0, sg, hh / h, 0.0, md, 0, gs);
        r = SOLVE(hh, a, z0, u0, sg, sf, gs, bs, c->bufr[SCR]);
    } else {
        guess_from(c->bufr[FULL], u0, sg, 0.5 * hh / h, 0.0, md, 0, gs);
        r = SOLVE(0.5 * hh, a, z0, u0, sg, sf, gs, bm, c->bufr[MID]);
        if (r == SOLVE_OK) {
            const double *rm = c->bufr[MID];
            guess_from(c->bufr[FULL], u0, sg, 0.5 * hh / h, 0.5 * hh / h, md, 0, gs);
            r = SOLVE(0.5 * hh, bm, rm[0], rm[K], rm[2 * K], rm[4 * K], gs, bs, c->bufr[SCR]);
        }
    }
    *gain_out = gain;
    return r;
}

#define LOCATE_SOLVE(hh) locate_solve((hh), h, a, z0, u0, sg, sf, drive, hT, d, ctx, &gain)

/* The slip's start at (st, a) with the drive d m0 h_F: p0 (eq. 7, with the tail's heat closure),
 * the flux g0 and u'0 there (the Newton's first guess of every solve from it). 0, FS_BAIL_LAW
 * (dg->u) or FS_BAIL_HEAT (the start's heat gain is already beyond the modes: dg->heat_gain;
 * *p0 set) */
static int slip_start(const fs_state *st, const double *a, double drive, double hT,
                      const fs_model *md, fs_report *dg, double *p0, double *g0, double *du0)
{
    double u0 = st->u, f0;
    if (fs_law_eval(&md->law, u0, &f0, NULL)) {
        dg->u = u0;
        return FS_BAIL_LAW;
    }
    double gain = md->gamma * f0 * u0;
    *p0 = fs_pressure(a, gain, hT, md);
    if (*p0 < 0.0) {
        dg->heat_gain = gain;
        return FS_BAIL_HEAT;
    }
    *g0 = md->Bi * hT + gain * *p0;
    *du0 = md->eps1 * (drive - f0 * *p0);
    return 0;
}

int fs_advance_slip(fs_state *st, double *a, double remaining, double h_F, double hT,
                    double xtol, fs_ctx *ctx, int *event_out, int64_t *nsolves)
{
    const fs_model *md = ctx->m;
    fs_cache *c = ctx->c;
    fs_report *dg = ctx->diag;
    const int K = md->K, M = md->M;
    const double gamma = md->gamma;
    double *bufa[4];
    double *bufr[4];
    for (int b = 0; b < 4; b++) {
        bufa[b] = c->bufa + (size_t)b * M;
        bufr[b] = c->bufr[b];
    }
    double gain = 0.0, gs[2 * FS_KMAX];
    int r, bail;
    double d = st->direction;
    double drive = d * md->m0 * h_F;
    double z0 = st->z, u0 = st->u;
    ctx->h_full = 0.0;
    ctx->halved = 0;
    ctx->ln_u = ctx->ln_u_step = 0;
    dg->u = u0;
    dg->direction = d;
    double p0 = 0.0, sg = 0.0, sf = 0.0;  /* the start's p, flux g and u' */
    bail = slip_start(st, a, drive, hT, md, dg, &p0, &sg, &sf);
    if (bail == FS_BAIL_LAW)
        return bail;
    dg->p = p0;
    if (bail)
        return bail;
    double h = MIN_KEEP_FIRST(st->h_next, remaining);
    double lam = takeoff_rate(md, u0, p0, sf);
    if (lam < 0.0) {
        dg->u = u0;
        return FS_BAIL_LAW;
    }
    if (u0 == 0.0 && lam >= TAKEOFF_FLASH && !ctx->retry) {  /* a flash from rest */
        double h0 = quantize(MIN_KEEP_FIRST(TAKEOFF_EFOLDS / lam, md->h_max));
        if (h0 > st->h_next && sf * h0 <= md->ltol)
            h = MIN_KEEP_FIRST(h0, remaining);
    }
    if (!(u0 > 0.0 && sf <= 2.0 * lam * u0))
        lam = 0.0;  /* ln u needs u0 > 0, and u' ~ lam u */
    /* a slowing slip, whose step past the stop may fail (approach_cap) */
    int decelerating = sf < 0.0 && u0 > 0.0 && md->law.kind == FS_LAW_STRIBECK;
    if (ctx->approach && decelerating) {
        double hc = approach_cap(u0, sf, md->law.v_s, st->t);
        if (hc < h) {
            h = quantize(hc);
            ctx->h_acc = 0.0;
        }
    }
    double expo = 1.0 / (2 * K);
    int trusted = (h == remaining && 8.0 * h <= st->h_next && st->trusted != 0
                   && st->trusted_hF == h_F && st->trusted_hT == hT);
    int sol = HALF;
    int64_t n = 0;
    double err = 0.0;
    while (trusted) {
        n += 1;
        ctx->ln_u = lam * h >= 1.0;
        r = SOLVE(h, a, z0, u0, sg, sf, NULL, bufa[FULL], bufr[FULL]);
        if ((bail = solve_bail(r, ctx, h, gain)))
            return bail;
        if (r == SOLVE_OK) {
            sol = FULL;
            break;
        }
        trusted = 0;
    }
    while (!trusted) {
        n += 1;
        if (n > 200) {
            dg->h = h;
            return FS_BAIL_CONTROL;
        }
        double hs = h;
        int ln_u = ctx->ln_u = lam * h >= 1.0;  /* the full step and its halves alike */
        r = SOLVE(h, a, z0, u0, sg, sf, NULL, bufa[FULL], bufr[FULL]);
        if (r == SOLVE_OK) {
            hs = 0.5 * h;
            guess_with(bufr[FULL], u0, sg, half_weights(md, c, 0), K, ln_u, gs);
            r = SOLVE(0.5 * h, a, z0, u0, sg, sf, gs, bufa[MID], bufr[MID]);
        }
        if (r == SOLVE_OK) {
            guess_with(bufr[FULL], u0, sg, half_weights(md, c, 1), K, ln_u, gs);
            r = SOLVE(0.5 * h, bufa[MID], bufr[MID][0], bufr[MID][K], bufr[MID][2 * K],
                      bufr[MID][4 * K], gs, bufa[HALF], bufr[HALF]);
        }
        if ((bail = solve_bail(r, ctx, hs, gain)))
            return bail;
        if (r == SOLVE_OK)
            err = step_error(bufa[FULL], bufr[FULL], bufa[HALF], bufr[HALF], md, ctx->jump);
        else
            err = INFINITY;
        if (err <= 1.0) {
            sol = HALF;
            break;
        }
        if (isfinite(err)) {
            double fac = 0.9 * pow(err, -expo);
            h = quantize(h * MAX_KEEP_FIRST(0.1, fac));
        } else {
            h *= 0.25;
            if (decelerating) {
                ctx->approach = 1;
                double hc = quantize(approach_cap(u0, sf, md->law.v_s, st->t));
                if (hc < h) {
                    h = hc;
                    ctx->h_acc = 0.0;
                }
            }
        }
        if (h < 1e-14 * MAX_KEEP_FIRST(1.0, st->t)) {
            dg->h = h;
            return FS_BAIL_COLLAPSE;
        }
    }
    if (!trusted) {
        double fac;
        if (err == 0.0) {
            fac = 4.0;
        } else {
            double g = 0.9 * pow(err, -expo);
            g = MAX_KEEP_FIRST(0.2, g);
            fac = MIN_KEEP_FIRST(4.0, g);
        }
        if (h < remaining) {
            /* Gustafsson's predictive control (as in Hairer-Wanner's Radau5): where the error
             * grows from step to step (a flash decelerating to its stop) the plain formula
             * overshoots and every step is rejected once; the smaller of the two */
            if (ctx->h_acc > 0.0 && err > 0.0) {
                double q = ctx->h_acc / h * pow(err * err / ctx->err_acc, expo) / 0.9;
                q = MAX_KEEP_FIRST(0.25, q);
                q = MIN_KEEP_FIRST(5.0, q);
                fac = MIN_KEEP_FIRST(fac, 1.0 / q);
            }
            ctx->h_acc = h;
            ctx->err_acc = MAX_KEEP_FIRST(1e-2, err);
            double hn = h * fac;
            st->h_next = quantize(MIN_KEEP_FIRST(hn, md->h_max));
        } else {
            ctx->h_acc = 0.0;
            double allowed = err == 0.0 ? INFINITY : 0.9 * h * pow(err, -expo);
            double cap = 4.0 * st->h_next;
            double lim = MIN_KEEP_FIRST(allowed, cap);
            lim = quantize(MIN_KEEP_FIRST(lim, md->h_max));
            st->h_next = MAX_KEEP_FIRST(st->h_next, lim);
        }
        st->trusted = 1;
        st->trusted_hF = h_F;
        st->trusted_hT = hT;
    }
    ctx->h_full = h;  /* bufr[FULL]: the full solve of this length (fs_slip_at) */
    ctx->halved = sol == HALF;
    ctx->second = HALF;
    ctx->ln_u_step = ctx->ln_u;
    ctx->ln_u = 0;  /* the dip's and the stop's solves collocate u */
    double u1 = bufr[sol][K];
    int event = u1 < 0.0;
    double h_neg = h;
    int kmin = 0, kneg = -1;
    double vmin = 0.0;
    if (!ctx->ln_u_step)  /* u = e^w > 0 across a take-off step: no stop in it */
        dense_scan(u0, bufr[FULL] + 1, md, &kmin, &vmin, &kneg);
    int failed = 0;
    if (!event && vmin < 0.0) {
        h_neg = h * md->samples[kmin];
        guess_from(bufr[FULL], u0, sg, md->samples[kmin], 0.0, md, 0, gs);
        r = SOLVE(h_neg, a, z0, u0, sg, sf, gs, bufa[SCR], bufr[SCR]);
        if ((bail = solve_bail(r, ctx, h_neg, gain)))
            return bail;
        if (r == SOLVE_FAILED)
            failed = 1;
        else
            event = bufr[SCR][K] < 0.0;
    }
    int res = sol;
    if (event && !failed) {
        /* _locate_stop: first h* in (0, h_neg] with u = 0, Newton on the step length */
        double lo = 0.0;
        double hi = h_neg;
        double guess = kneg >= 0 ? hi * md->samples[kneg] : 0.5 * hi;
        if (!(lo < guess && guess < hi))
            guess = 0.5 * (lo + hi);
        for (int it = 0; it < 200; it++) {
            r = LOCATE_SOLVE(guess);
            if ((bail = solve_bail(r, ctx, guess, gain)))
                return bail;
            if (r == SOLVE_FAILED) {
                failed = 1;
                break;
            }
            double u = bufr[SCR][K];
            if (u < 0.0)
                hi = guess;
            else
                lo = guess;
            if (hi - lo <= xtol || u == 0.0)
                break;
            double du = bufr[SCR][4 * K];
            double nxt = du != 0.0 ? guess - u / du : 0.5 * (lo + hi);
            if (!(lo < nxt && nxt < hi))
                nxt = 0.5 * (lo + hi);
            if (fabs(nxt - guess) <= xtol) {
                if (u > 0.0) {
                    double gx = guess + xtol;
                    nxt = MIN_KEEP_FIRST(hi, gx);
                } else {
                    nxt = guess;
                }
                r = LOCATE_SOLVE(nxt);
                if ((bail = solve_bail(r, ctx, nxt, gain)))
                    return bail;
                if (r == SOLVE_FAILED)
                    failed = 1;
                guess = nxt;
                break;
            }
            guess = nxt;
        }
        if (!failed) {
            if (ctx->dense) {  /* the step is now the located one's two halves */
                ctx->h_full = guess;
                ctx->halved = 1;
                ctx->second = SCR;
            }
            h = guess;
            res = SCR;
        }
    }
    if (failed) {  /* a sub-step failed: retry this step shorter (no progress yet) */
        ctx->h_acc = 0.0;
        ctx->retry = 1;  /* and not with the start step again */
        st->h_next = 0.25 * h;
        st->trusted = 0;
        if (st->h_next < 1e-14 * MAX_KEEP_FIRST(1.0, st->t)) {
            dg->h = st->h_next;
            return FS_BAIL_STOP;
        }
        *event_out = 0;
        *nsolves = n;
        return 0;
    }
    for (int m = 0; m < M; m++)
        a[m] = bufa[res][m];
    st->z = bufr[res][0];
    u1 = event ? 0.0 : bufr[res][K];
    st->u = u1;
    st->t += h;
    double f1;
    if (fs_law_eval(&md->law, u1, &f1, NULL)) {
        dg->u = u1;
        return FS_BAIL_LAW;
    }
    double hg = gamma * f1 * u1;
    double p = fs_pressure(a, hg, hT, md);
    dg->p = p;
    dg->h = h;
    dg->t = st->t;  /* after the step, as the reference's message */
    if (p < 0.0) {
        dg->heat_gain = hg;
        return FS_BAIL_PRESSURE;
    }
    if (!(p <= md->p_max))
        return FS_BAIL_PMAX;
    if (event) {
        st->u = 0.0;
        st->trusted = 0;
        if (fabs(md->m0 * h_F) <= md->F_static * p)
            st->stuck = 1;
        else
            st->direction = fs_slip_direction(md->m0 * h_F, -st->direction);
    }
    *event_out = event;
    *nsolves = n;
    return 0;
}

/* Dense output inside the slip step just taken from (st, a) (fs_run_dense): one collocation
 * solve over hp < that step. It is a step of the method (order 2K-1 at its end), not the
 * collocation polynomial between the nodes (stage order K, ~tol there), and as accurate as the
 * step's own halves: a step accepted as two halves goes from its start when hp <= h/2, else from
 * the first half's end over hp - h/2, each <= a half (a single solve of the whole h would carry
 * the 2^(2K-1) x larger error of the full solve). Newton starts from the polynomials of the solve
 * it lies in. The slip runs on to the step's end (a stop located at or past it), so u >= 0 here:
 * a rounding below 0 is 0. Returns 0 or a bail code (a failed solve: FS_BAIL_CONTROL). */
int fs_slip_at(const fs_state *st, const double *a, double hp, double h_F, double hT,
               fs_ctx *ctx, double *a_out, double *z_out, double *u_out)
{
    const fs_model *md = ctx->m;
    fs_cache *c = ctx->c;
    const int K = md->K, M = md->M;
    double d = st->direction, drive = d * md->m0 * h_F, z0 = st->z, u0 = st->u;
    double gain = 0.0, gs[2 * FS_KMAX], p0 = 0.0, sg = 0.0, sf = 0.0;
    int bail = slip_start(st, a, drive, hT, md, ctx->diag, &p0, &sg, &sf);
    if (bail)
        return bail;
    double half = 0.5 * ctx->h_full;
    const double *guess = gs;
    if (ctx->halved && hp > half) {  /* from the first half's end */
        const double *rm = c->bufr[MID];
        a = c->bufa + (size_t)MID * M;
        z0 = rm[0];
        u0 = rm[K];
        sg = rm[2 * K];
        sf = rm[4 * K];
        hp -= half;
        guess_from(c->bufr[ctx->second], u0, sg, hp / half, 0.0, md, ctx->ln_u_step, gs);
    } else if (ctx->halved) {
        guess_from(c->bufr[MID], u0, sg, hp / half, 0.0, md, ctx->ln_u_step, gs);
    } else if (ctx->h_full > 0.0) {
        guess_from(c->bufr[FULL], u0, sg, hp / ctx->h_full, 0.0, md, ctx->ln_u_step, gs);
    } else {
        guess = NULL;
    }
    ctx->ln_u = ctx->ln_u_step;  /* solved as the step was */
    int into = ctx->second == SCR ? HALF : SCR;  /* not the solve it starts from */
    double *ba = c->bufa + (size_t)into * M, *br = c->bufr[into];
    int r = SOLVE(hp, a, z0, u0, sg, sf, guess, ba, br);
    bail = solve_bail(r, ctx, hp, gain);
    if (!bail && r == SOLVE_FAILED && guess) {  /* from the start values, as a trusted step */
        r = SOLVE(hp, a, z0, u0, sg, sf, NULL, ba, br);
        bail = solve_bail(r, ctx, hp, gain);
    }
    ctx->ln_u = 0;
    if (bail)
        return bail;
    if (r != SOLVE_OK) {
        ctx->diag->h = hp;
        return FS_BAIL_CONTROL;
    }
    for (int m = 0; m < M; m++)
        a_out[m] = ba[m];
    *z_out = br[0];
    *u_out = br[K] > 0.0 ? br[K] : 0.0;
    return 0;
}
