/* The stuck phase: closed-form thermal modes (Q = 0) and the break-away location
 * (slider._advance_stuck, _locate_breakaway; stepper_kernel._advance_stuck). */
#include "fs_internal.h"

/* closed-form modal amplitudes after time s while stuck (slider._stuck_modes) */
static void stuck_a(const double *a0, double s, double hT, const fs_model *md, double *out)
{
    const int M = md->M;
    double gain = md->Bi * hT;
    for (int m = 0; m < M; m++) {
        double z = -s * md->lam[m];
        double phi1 = z == 0.0 ? 1.0 : expm1(z) / z;
        out[m] = exp(z) * a0[m] + (s * phi1) * (gain * md->c[m]);
    }
}

static double stuck_p(const double *a0, double s, double hT, const fs_model *md)
{
    const int M = md->M;
    double gain = md->Bi * hT;
    double acc = 0.0;
    for (int m = 0; m < M; m++) {
        double z = -s * md->lam[m];
        double phi1 = z == 0.0 ? 1.0 : expm1(z) / z;
        acc += (exp(z) * a0[m] + (s * phi1) * (gain * md->c[m])) * md->w_p[m];
    }
    double v = acc + md->tail_p * md->Bi * hT;
    return PYMAX(0.0, v);
}

/* First grid index i in 1..Kg with drive > Fs p(remaining i / Kg), or -1: the closed form on a
 * uniform grid by recurrences, e^{-lam s_i} = r^i and s_i phi_1(-lam s_i) = r S_{i-1} + S_1 (two
 * transcendentals per mode for the whole grid instead of two per mode and point; no
 * cancellation); a point whose margin is within 1e-10 of the threshold is decided by the
 * closed form itself (stuck_p), so the decisions are those of the plain scan. scan: 4 M doubles. */
static int scan_breakaway(const double *a0, double remaining, int Kg, double hT, double drive,
                          double Fs, const fs_model *md, double *scan)
{
    const int M = md->M;
    const double ds = remaining / Kg, gain = md->Bi * hT, tail = md->tail_p * md->Bi * hT;
    double *r = scan, *S1 = scan + M, *E = scan + 2 * M, *S = scan + 3 * M;
    for (int m = 0; m < M; m++) {
        double z = -ds * md->lam[m];
        r[m] = exp(z);
        S1[m] = ds * (z == 0.0 ? 1.0 : expm1(z) / z);
        E[m] = 1.0;
        S[m] = 0.0;
    }
    for (int i = 1; i <= Kg; i++) {
        double acc = 0.0;
        for (int m = 0; m < M; m++) {
            E[m] *= r[m];
            S[m] = r[m] * S[m] + S1[m];
            acc += (E[m] * a0[m] + S[m] * (gain * md->c[m])) * md->w_p[m];
        }
        double p = PYMAX(0.0, acc + tail);
        if (fabs(drive - Fs * p) <= 1e-10 * PYMAX(drive, Fs * p))
            p = stuck_p(a0, remaining * i / Kg, hT, md);  /* too close to call: exactly */
        if (drive > Fs * p)
            return i;
    }
    return -1;
}

/* returns 1 if the plate broke away (an event), else 0 */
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
    double kg = ceil(remaining / 0.005);
    kg = PYMAX(4.0, kg);
    kg = PYMIN(512.0, kg);
    int Kg = (int)kg;
    int first = scan_breakaway(a, remaining, Kg, hT, fabs(m0_hF), Fs, md, scan);
    int k = first < 0 ? -1 : first - 1;
    if (k < 0) {
        stuck_a(a, remaining * Kg / Kg, hT, md, work);  /* the grid's last point, as numpy */
        for (int m = 0; m < M; m++)
            a[m] = work[m];
        st->t += remaining;
        return 0;
    }
    double lo = k == 0 ? 0.0 : remaining * k / Kg;
    double hi = remaining * (k + 1) / Kg;
    /* _locate_breakaway */
    double drive = fabs(m0_hF);
    double target = Fs > 0 ? drive / Fs : 0.0;
    double tail = md->tail_p * md->Bi * hT;
    double guess = 0.5 * (lo + hi);
    for (int it = 0; it < 100; it++) {
        stuck_a(a, guess, hT, md, work);
        double acc = 0.0;
        for (int m = 0; m < M; m++)
            acc += md->w_p[m] * work[m];
        double v = acc + tail;
        double p = PYMAX(0.0, v);
        if (Fs * p < drive)
            hi = guess;
        else
            lo = guess;
        if (hi - lo <= xtol)
            break;
        double dp = 0.0;
        for (int m = 0; m < M; m++)
            dp += md->w_p[m] * (md->c[m] * (md->Bi * hT) - md->lam[m] * work[m]);
        double nxt = dp != 0.0 ? guess - (p - target) / dp : 0.5 * (lo + hi);
        if (fabs(nxt - guess) <= xtol) {
            if (hi == guess || guess == lo)
                nxt = guess + xtol;
        }
        guess = (lo < nxt && nxt < hi) ? nxt : 0.5 * (lo + hi);
    }
    stuck_a(a, hi, hT, md, work);
    for (int m = 0; m < M; m++)
        a[m] = work[m];
    st->t += hi;
    fs_start_slip(st, m0_hF);
    return 1;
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

/* First grid index i in 1..Kg with p_raw(S i / Kg) > 0 (the contact recloses), or -1; the
 * recurrences of scan_breakaway, a point too close to 0 decided by the closed form. */
static int scan_reclose(const double *a0, double S, int Kg, double hT, const fs_model *md,
                        double *scan, double *work)
{
    const int M = md->M;
    const double ds = S / Kg, gain = md->Bi * hT, tail = md->tail_p * md->Bi * hT;
    double *r = scan, *S1 = scan + M, *E = scan + 2 * M, *Sm = scan + 3 * M;
    for (int m = 0; m < M; m++) {
        double z = -ds * md->lam[m];
        r[m] = exp(z);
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
        if (fabs(v) <= 1e-10 * size) {  /* too close to call: the closed form itself */
            stuck_a(a0, S * i / Kg, hT, md, work);
            v = raw_pressure(work, hT, md);
        }
        if (v > 0.0)
            return i;
    }
    return -1;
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
        double kg = ceil(S / 0.005);
        kg = PYMIN(512.0, PYMAX(4.0, kg));
        int Kg = (int)kg;
        int first = scan_reclose(a, S, Kg, hT, md, scan, work);
        if (first > 0) {
            double lo = first == 1 ? 0.0 : S * (first - 1) / Kg;
            double hi = S * first / Kg;
            double guess = 0.5 * (lo + hi);
            for (int it = 0; it < 100; it++) {
                stuck_a(a, guess, hT, md, work);
                double v = raw_pressure(work, hT, md);
                if (v > 0.0)
                    hi = guess;
                else
                    lo = guess;
                if (hi - lo <= xtol)
                    break;
                double dv = 0.0;
                for (int m = 0; m < M; m++)
                    dv += md->w_p[m] * (md->c[m] * (md->Bi * hT) - md->lam[m] * work[m]);
                double nxt = dv != 0.0 ? guess - v / dv : 0.5 * (lo + hi);
                if (fabs(nxt - guess) <= xtol) {
                    if (hi == guess || guess == lo)
                        nxt = guess + xtol;
                }
                guess = (lo < nxt && nxt < hi) ? nxt : 0.5 * (lo + hi);
            }
            s_end = hi;  /* just past the reclosing */
            closed = 1;
        }
    }
    stuck_a(a, s_end, hT, md, work);
    for (int m = 0; m < M; m++)
        a[m] = work[m];
    st->z += d * (u0 * s_end + 0.5 * acc * s_end * s_end);
    st->t += s_end;
    st->trusted = 0;  /* a new phase: the step size is estimated again */
    if (closed || !stop) {
        st->u = PYMAX(0.0, u0 + acc * s_end);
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
