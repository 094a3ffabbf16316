/* The closed-form phases: stuck (Q = 0, the break-away located on the closed form) and the open
 * contact while slipping (p = 0, the reclosing located alike); the numpy reference is
 * baselines/numpy_stepper.py (_advance_stuck, _advance_open, _locate_crossing). */
#include "fs_internal.h"

/* closed-form modal amplitudes after time s while stuck (no friction heat): the exact solution
 * of a_m' = -lam_m a_m + c_m Bi h_T */
static void stuck_a(const double *a0, double s, double hT, const fs_model *md, double *out)
{
    const int M = md->M;
    double gain = md->Bi * hT;
    for (int m = 0; m < M; m++) {
        double z = -s * md->lam[m];
        double phi1 = z == 0.0 ? 1.0 : expm1(z) / z;
        out[m] = fs_exp(z) * a0[m] + (s * phi1) * (gain * md->c[m]);
    }
}

/* p_raw = w_p . a + tail_p Bi h_T: the mean temperature before the walls' unilateral cut */
static double raw_pressure(const double *a, double hT, const fs_model *md)
{
    double acc = 0.0;
    for (int m = 0; m < md->M; m++)
        acc += md->w_p[m] * a[m];
    return acc + md->tail_p * md->Bi * hT;
}

int fs_contact_open(const double *a, double hT, const fs_model *md)
{
    return raw_pressure(a, hT, md) <= 0.0;
}

/* What a closed-form phase watches for: the break-away (reclose = 0: drive = |m0 h_F| exceeds
 * F_static p, p = max(0, p_raw)) or the reclosing of an open contact (reclose = 1: p_raw > 0).
 * Both are crossings of p_raw, which the closed form gives at any s. */
typedef struct {
    int reclose;
    double drive, Fs;
} crossing;

static int crossed(const crossing *x, double v)
{
    return x->reclose ? v > 0.0 : x->drive > x->Fs * MAX_KEEP_FIRST(0.0, v);
}

/* First grid index i in 1..Kg at which the crossing holds at s = S i / Kg, or -1: the closed
 * form on a uniform grid by recurrences, e^{-lam s_i} = r^i and s_i phi_1(-lam s_i) =
 * r S_{i-1} + S_1 (two transcendentals per mode for the whole grid instead of two per mode and
 * point; no cancellation); a point within 1e-10 (of the terms' size) of the threshold is decided
 * by the closed form itself, so the decisions are those of the plain scan. scan: 4 M doubles. */
static int scan_first(const crossing *x, const double *a0, double S, int Kg, double hT,
                      const fs_model *md, double *scan, double *work)
{
    const int M = md->M;
    const double ds = S / Kg, gain = md->Bi * hT, tail = md->tail_p * md->Bi * hT;
    const double target = x->reclose ? 0.0 : (x->Fs > 0.0 ? x->drive / x->Fs : INFINITY);
    double *r = scan, *S1 = scan + M, *E = scan + 2 * M, *Sm = scan + 3 * M;
    for (int m = 0; m < M; m++) {
        double z = -ds * md->lam[m];
        r[m] = fs_exp(z);
        S1[m] = ds * (z == 0.0 ? 1.0 : expm1(z) / z);
        E[m] = 1.0;
        Sm[m] = 0.0;
    }
    for (int i = 1; i <= Kg; i++) {
        double acc = 0.0, size = fabs(tail);
        for (int m = 0; m < M; m++) {
            E[m] *= r[m];
            Sm[m] = r[m] * Sm[m] + S1[m];
            double term = (E[m] * a0[m] + Sm[m] * (gain * md->c[m])) * md->w_p[m];
            acc += term;
            size += fabs(term);
        }
        double v = acc + tail;
        if (fabs(v - target) <= 1e-10 * size || (!x->reclose && fabs(v) <= 1e-10 * size)) {
            stuck_a(a0, S * i / Kg, hT, md, work);  /* too close to call: the closed form */
            v = raw_pressure(work, hT, md);
        }
        if (crossed(x, v))
            return i;
    }
    return -1;
}

/* The first s in (lo, hi] where the crossing holds (it does at hi, not at lo): Newton on the
 * closed form's p_raw(s) = target with p_raw' = w_p . (c Bi h_T - lam a), kept in the bracket;
 * the bracket's right end is returned: the next phase starts just past the crossing. */
static double locate_first(const crossing *x, const double *a, double lo, double hi, double hT,
                           double xtol, const fs_model *md, double *work)
{
    const int M = md->M;
    const double target = x->reclose ? 0.0 : (x->Fs > 0 ? x->drive / x->Fs : 0.0);
    double guess = 0.5 * (lo + hi);
    for (int it = 0; it < 100; it++) {
        stuck_a(a, guess, hT, md, work);
        double v = raw_pressure(work, hT, md);
        if (crossed(x, v))
            hi = guess;
        else
            lo = guess;
        if (hi - lo <= xtol)
            break;
        double val = x->reclose ? v : MAX_KEEP_FIRST(0.0, v);
        double dv = 0.0;
        for (int m = 0; m < M; m++)
            dv += md->w_p[m] * (md->c[m] * (md->Bi * hT) - md->lam[m] * work[m]);
        double nxt = dv != 0.0 ? guess - (val - target) / dv : 0.5 * (lo + hi);
        if (fabs(nxt - guess) <= xtol) {
            if (hi == guess || guess == lo)
                nxt = guess + xtol;
        }
        guess = (lo < nxt && nxt < hi) ? nxt : 0.5 * (lo + hi);
    }
    return hi;
}

/* the grid of a closed-form scan over S: one point per 0.005, 4 to 512 */
static int grid_points(double S)
{
    double kg = ceil(S / 0.005);
    return (int)MIN_KEEP_FIRST(512.0, MAX_KEEP_FIRST(4.0, kg));
}

/* The stuck phase (Q = 0): the closed form until the break-away, located on it. Returns 1 if
 * the plate broke away (an event), else 0. */
int fs_advance_stuck(fs_state *st, double *a, double remaining, double h_F, double hT,
                     double xtol, const fs_model *md, double *work, double *scan)
{
    const int M = md->M;
    double m0_hF = md->m0 * h_F;
    double Fs = md->F_static;
    double p0 = fs_pressure(a, 0.0, hT, md);
    if (!(fabs(m0_hF) <= Fs * p0)) {
        fs_start_slip(st, m0_hF);
        return 1;
    }
    const crossing x = {0, fabs(m0_hF), Fs};
    int Kg = grid_points(remaining);
    int first = scan_first(&x, a, remaining, Kg, hT, md, scan, work);
    if (first < 0) {
        stuck_a(a, remaining * Kg / Kg, hT, md, work);  /* the grid's last point, as numpy */
        for (int m = 0; m < M; m++)
            a[m] = work[m];
        st->t += remaining;
        return 0;
    }
    double lo = first == 1 ? 0.0 : remaining * (first - 1) / Kg;
    double hi = locate_first(&x, a, lo, remaining * first / Kg, hT, xtol, md, work);
    stuck_a(a, hi, hT, md, work);
    for (int m = 0; m < M; m++)
        a[m] = work[m];
    st->t += hi;
    fs_start_slip(st, m0_hF);
    return 1;
}

/* The open contact while slipping (p_raw <= 0: no pressure, no friction, no heat). The modes
 * evolve in the closed form of the stuck phase (g = Bi h_T) and the plate under the drive alone,
 * u = u0 + eps1 drive s, z = z0 + d (u0 s + eps1 drive s^2 / 2), exactly: no collocation step
 * straddles the kink of p where the contact closes. The phase ends just past the reclosing
 * (located on the closed form like the break-away), at a stop (u = 0 under a drive against the
 * motion: an event, then stick or reversal as in SPEC §3) or at the end of the interval.
 * Returns 1 on an event. */
int fs_advance_open(fs_state *st, double *a, double remaining, double h_F, double hT,
                    double xtol, const fs_model *md, double *work, double *scan)
{
    const int M = md->M;
    const double d = st->direction, u0 = st->u;
    const double acc = md->eps1 * (d * md->m0 * h_F);  /* u' along the slip direction */
    const double s_stop = acc < 0.0 ? u0 / -acc : INFINITY;
    const int stop = s_stop <= remaining;
    const double S = stop ? s_stop : remaining;
    double s_end = S;
    int closed = 0;
    if (S > 0.0) {
        const crossing x = {1, 0.0, 0.0};
        int Kg = grid_points(S);
        int first = scan_first(&x, a, S, Kg, hT, md, scan, work);
        if (first > 0) {
            double lo = first == 1 ? 0.0 : S * (first - 1) / Kg;
            s_end = locate_first(&x, a, lo, S * first / Kg, hT, xtol, md, work);
            closed = 1;  /* just past the reclosing */
        }
    }
    stuck_a(a, s_end, hT, md, work);
    for (int m = 0; m < M; m++)
        a[m] = work[m];
    st->z += d * (u0 * s_end + 0.5 * acc * s_end * s_end);
    st->t += s_end;
    st->trusted = 0;  /* a new phase: the step size is estimated again */
    if (closed || !stop) {
        st->u = MAX_KEEP_FIRST(0.0, u0 + acc * s_end);
        return 0;
    }
    st->u = 0.0;  /* the stop */
    double m0_hF = md->m0 * h_F;
    if (fabs(m0_hF) <= md->F_static * fs_pressure(a, 0.0, hT, md))
        st->stuck = 1;
    else
        st->direction = fs_slip_direction(m0_hF, -d);
    return 1;
}

/* Dense output inside a closed-form phase step just taken from (s0, a0) (fs_run_dense): the
 * closed form at s (stuck: the modes; open: the modes and the drive alone's z, u), with no scan,
 * since the step found no crossing before its end. */
void fs_closed_at(const fs_state *s0, const double *a0, double s, double h_F, double hT,
                  const fs_model *md, fs_state *st, double *a_out)
{
    *st = *s0;
    stuck_a(a0, s, hT, md, a_out);
    st->t += s;
    if (s0->stuck)
        return;
    const double d = s0->direction, u0 = s0->u, acc = md->eps1 * (d * md->m0 * h_F);
    st->z += d * (u0 * s + 0.5 * acc * s * s);
    st->u = MAX_KEEP_FIRST(0.0, u0 + acc * s);
}
