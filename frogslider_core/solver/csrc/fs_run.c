/* The interval loop (each held-input interval advanced by stick, open and slip phases until its
 * end, the outputs recorded per interval) and the outputs of SPEC §9 from a state. */
#include <string.h>

#include "fs_internal.h"

enum { O_Z, O_ZDOT, O_P, O_THETA, O_CENTER, O_FRICTION, O_STUCK };

static int model_ok(const fs_model *md)
{
    if (!md || md->K < 1 || md->K > FS_KMAX || md->M < 1 || md->S < 1)
        return 0;
    if (!(md->lam && md->c && md->w_p && md->w_face && md->w_center && md->cR && md->A && md->L
          && md->fact && md->dense && md->samples))
        return 0;
    const fs_law *law = &md->law;
    switch (law->kind) {
    case FS_LAW_STRIBECK:
        return 1;
    case FS_LAW_TABLE:
        return law->n >= 2 && law->u && law->f;
    case FS_LAW_CALLBACK:
        return law->fn != NULL;
    default:
        return 0;
    }
}

static int outputs(const fs_model *md, const fs_state *st, const double *a, double h_F,
                   double *out, fs_report *dg)
{
    const int M = md->M;
    double u = st->u, d = st->direction, hT = st->h_T;
    int stuck = st->stuck != 0;
    double f;
    if (fs_law_eval(&md->law, u, &f, NULL)) {
        dg->u = u;
        return FS_BAIL_LAW;
    }
    double heat_gain = stuck ? 0.0 : md->gamma * f * u;
    double p = fs_pressure(a, heat_gain, hT, md);
    if (p < 0.0) {
        dg->heat_gain = heat_gain;
        dg->u = u;
        return FS_BAIL_PRESSURE;
    }
    /* an open contact (p = 0) makes no friction heat and no friction, whatever F(u) u: 0, not
     * inf * 0 = nan when u overflows F(u) u (a free flight under a huge eps1) */
    double g = md->Bi * hT + (p > 0.0 ? heat_gain * p : 0.0);
    double face = 0.0, center = 0.0;
    for (int m = 0; m < M; m++) {
        face += md->w_face[m] * a[m];
        center += md->w_center[m] * a[m];
    }
    out[O_Z] = st->z;
    out[O_ZDOT] = d * u;
    out[O_P] = p;
    out[O_THETA] = face + md->tail_face * g;
    out[O_CENTER] = center + md->tail_center * g;
    double m0_hF = md->m0 * h_F;
    double Fs = md->F_static;
    if (stuck && fabs(m0_hF) <= Fs * p) {
        out[O_STUCK] = 1.0;
        out[O_FRICTION] = m0_hF;
    } else if (stuck) {
        out[O_STUCK] = 0.0;
        out[O_FRICTION] = fs_slip_direction(m0_hF, d) * Fs * p;
    } else {
        out[O_STUCK] = 0.0;
        out[O_FRICTION] = p > 0.0 ? d * f * p : copysign(0.0, d * f);  /* d f 0, signed */
    }
    return 0;
}

int fs_outputs(const fs_model *md, const fs_state *st, const double *a, double h_F,
               double *out7, fs_report *rep)
{
    fs_report local;
    fs_report *dg = rep ? rep : &local;
    memset(dg, 0, sizeof(*dg));
    if (!model_ok(md) || !st || !a || !out7) {
        dg->code = FS_BAIL_ARGS;
        return FS_BAIL_ARGS;
    }
    dg->t = st->t;
    dg->u = st->u;
    dg->direction = st->direction;
    int r = outputs(md, st, a, h_F, out7, dg);
    dg->code = r;
    return r;
}

/* every number of the state finite (a run never commits an overflowed state) */
static int state_finite(const fs_state *s, const double *a, int M)
{
    double acc = s->t + s->z + s->u + s->h_next + s->h_F + s->h_T;
    for (int m = 0; m < M; m++)
        acc += 0.0 * a[m];  /* 0 * inf and 0 * nan are nan: one test for all */
    return isfinite(acc);
}

/* the outputs at (st, a) at time t as after an interval with inputs h_F, hT (fs_run_dense's
 * outputs inside a run of equal inputs): the state finite, then the outputs of SPEC §9 */
static int record_at(const fs_model *md, const fs_state *st, const double *a, double t,
                     double h_F, double hT, double rec_hF, double *row, fs_report *dg)
{
    fs_state o = *st;
    o.t = t;
    o.h_F = h_F;
    o.h_T = hT;
    dg->t = t;
    if (!state_finite(&o, a, md->M))
        return FS_BAIL_NONFINITE;
    return outputs(md, &o, a, rec_hF, row, dg);
}

/* The phase that ran from (s0, a0) (0 stuck, 1 open, 2 slip) over hp instead: *st, a_out */
static int phase_at(int phase, const fs_state *s0, const double *a0, double hp, double h_F,
                    double hT, fs_ctx *ctx, fs_state *st, double *a_out)
{
    if (phase < 2) {
        fs_closed_at(s0, a0, hp, h_F, hT, ctx->m, st, a_out);
        return 0;
    }
    *st = *s0;
    return fs_slip_at(s0, a0, hp, h_F, hT, ctx, a_out, &st->z, &st->u);
}

/* a slip's memory (fs_ctx: the predictive control's last step, the approach to a stop, a
 * retry), forgotten where a run starts and where a slip ends (numpy_stepper._forget_slip) */
static void forget_slip(fs_ctx *ctx)
{
    ctx->h_acc = 0.0;
    ctx->approach = ctx->retry = 0;
}

/* Held-input intervals i..j (dts > 0, equal inputs; j = i: one interval ending at T_first, no
 * other array read) as one run: the phases in turn (stuck, open, slip) from ws/wa until the end
 * of j, with the steps and events already counted, so the intervals' ends do not cut the steps
 * (fs_run_dense). A recorded interval k < j gets the outputs at its end T_k: at a phase step's end
 * when T_k is there (within the events' xtol), else those of the same phase from the step's
 * start over T_k - t0 (phase_at: the closed form while stuck or open, one collocation solve
 * while slipping). The end of j is the run's end; its outputs are the caller's, as after any
 * interval. The caps count per interval begun. *k_io: in the interval running (on a bail: the
 * first whose outputs are not written, T_k its end); *row_io: the rows written. */
static int run_group(fs_state *ws, double *wa, int64_t i, int64_t j, double T_first,
                     const double *dts, double h_F, double hT, const unsigned char *record,
                     const double *rec_hF, double *out, int64_t *row_io, fs_ctx *ctx,
                     int64_t *steps_io, int64_t *events_io, int64_t *k_io, double *T_io)
{
    const fs_model *md = ctx->m;
    const size_t abytes = sizeof(double) * (size_t)md->M;
    double *a0 = ctx->c->wd, *ad = ctx->c->wd + md->M;
    double t_end = T_first;
    for (int64_t q = i + 1; q <= j; q++)
        t_end += dts[q];  /* the sum the interval loop makes (its t is each end exactly) */
    double xtol = 8.0 * 2.220446049250313e-16 * MAX_KEEP_FIRST(1.0, fabs(t_end));
    int64_t steps = *steps_io, events = *events_io, k = i, row = *row_io;
    double T = T_first;
    int r = 0;
    forget_slip(ctx);
    int done = 0;
    while (!done) {
        fs_state s0 = *ws;
        int phase = -1, ev = 0;
        double remaining = t_end - ws->t;
        if (!(ws->t < t_end) || remaining <= xtol) {
            ws->t = t_end;  /* the outputs left before the end are there (below) */
            done = 1;
        } else {
            if (k < j)  /* outputs inside the run: the step's start, for phase_at */
                memcpy(a0, wa, abytes);
            ctx->diag->t = ws->t;
            ctx->jump = steps == 0 && ws->h_T != hT;
            int64_t ns = 1;  /* a closed-form phase step is one step */
            if (ws->stuck != 0) {
                phase = 0;
                ev = fs_advance_stuck(ws, wa, remaining, h_F, hT, xtol, md, ctx->c->work,
                                      ctx->c->bufa);
            } else if (fs_contact_open(wa, hT, md)) {
                phase = 1;
                ev = fs_advance_open(ws, wa, remaining, h_F, hT, xtol, md, ctx->c->work,
                                     ctx->c->bufa);
            } else {
                phase = 2;
                r = fs_advance_slip(ws, wa, remaining, h_F, hT, xtol, ctx, &ev, &ns);
                if (r != 0)
                    break;
            }
            steps += ns;
            if (phase < 2 || ev)  /* not in a slip, or it stopped: its memory goes */
                forget_slip(ctx);
        }
        /* the outputs this step passed */
        int64_t k_step = k, row_step = row;
        double T_step = T;
        while (k < j && (done || T <= ws->t)) {
            if (record[k]) {
                const fs_state *src = ws;
                const double *sa = wa;
                fs_state tmp;
                if (phase >= 0 && T < ws->t - xtol) {
                    if (T - s0.t <= xtol) {
                        src = &s0;
                        sa = a0;
                    } else {
                        r = phase_at(phase, &s0, a0, T - s0.t, h_F, hT, ctx, &tmp, ad);
                        src = &tmp;
                        sa = ad;
                    }
                }
                if (r == 0)
                    r = record_at(md, src, sa, T, h_F, hT, rec_hF[k], out + 7 * row, ctx->diag);
                if (r != 0) {  /* the failure point is the step's start: its outputs again */
                    *ws = s0;
                    memcpy(wa, a0, abytes);
                    k = k_step;
                    row = row_step;
                    T = T_step;
                    break;
                }
                row += 1;
            }
            k += 1;
            T += dts[k];
        }
        if (r != 0)
            break;
        if (ev) {
            events += 1;
            ws->n_events += 1;
        }
        if (steps > md->max_steps * (k - i + 1)) {
            r = FS_BAIL_STEPS;
            break;
        }
        if (events > md->max_events * (k - i + 1)) {
            r = FS_BAIL_EVENTS;
            break;
        }
    }
    *steps_io = steps;
    *events_io = events;
    *k_io = k;
    *T_io = T;
    *row_io = row;
    if (r != 0)
        return r;
    ws->t = t_end;
    ws->n_steps += steps;
    return 0;
}

static int64_t run_intervals(const fs_model *md, fs_cache *cache, fs_state *st, double *a,
                             int64_t n, const double *dts, const double *hFs, const double *hTs,
                             const unsigned char *record, const double *rec_hF, double *out,
                             const fs_resume *resume, fs_state *st_start, double *a_start,
                             fs_report *rep, int dense)
{
    fs_report local;
    fs_report *dg = rep ? rep : &local;
    memset(dg, 0, sizeof(*dg));
    if (!model_ok(md) || !cache || cache->K != md->K || cache->M != md->M || !st || !a || n < 0
        || (n > 0 && !(dts && hFs && hTs && record && rec_hF))) {
        dg->code = FS_BAIL_ARGS;
        return 0;
    }
    const int M = md->M;
    const size_t abytes = sizeof(double) * (size_t)M;
    fs_ctx ctx = {.m = md, .c = cache, .diag = dg};  /* the rest 0 */
    double *wa = cache->wa;
    int64_t row = 0;
    for (int64_t i = 0; i < n; i++) {
        fs_state ws = *st;
        memcpy(wa, a, abytes);
        int r = 0;
        int resumed = i == 0 && resume != NULL;
        double t_end = resumed ? resume->t_end : ws.t + dts[i];
        int64_t steps = resumed ? resume->steps : 0;
        int64_t events = resumed ? resume->events : 0;
        int64_t j = i;  /* the last interval of this run of held inputs */
        if (dense && (dts[i] > 0.0 || resumed))
            while (j + 1 < n && dts[j + 1] > 0.0 && hFs[j + 1] == hFs[i] && hTs[j + 1] == hTs[i])
                j++;
        int64_t failed = i;
        if (dts[i] > 0.0 || resumed) {
            double T;
            ctx.dense = j > i;
            r = run_group(&ws, wa, i, j, t_end, dts, hFs[i], hTs[i], record, rec_hF, out, &row,
                          &ctx, &steps, &events, &failed, &T);
            ctx.dense = 0;
            if (r != 0)
                t_end = T;  /* the end of the failed interval (t_end itself when j = i) */
        }
        if ((dts[i] > 0.0 || resumed) && r == 0) {
            ws.h_F = hFs[j];
            ws.h_T = hTs[j];
            if (!state_finite(&ws, wa, M)) {  /* e.g. h_T = 1e308: Bi h_T overflows */
                dg->t = ws.t;
                r = FS_BAIL_NONFINITE;
            }
        }
        if (r == 0 && record[j]) {
            dg->t = ws.t;
            r = outputs(md, &ws, wa, rec_hF[j], out + 7 * row, dg);
        }
        if (r != 0) {
            dg->code = r;
            dg->interval = failed;
            dg->rows = row;
            dg->t_end = t_end;
            dg->steps = steps;
            dg->events = events;
            if (st_start)
                *st_start = *st;
            if (a_start && a_start != a)
                memcpy(a_start, a, abytes);
            if (r == FS_BAIL_HEAT || r == FS_BAIL_COLLAPSE) {  /* REFINE: the failure point */
                *st = ws;
                memcpy(a, wa, abytes);
            }
            return failed;
        }
        *st = ws;
        memcpy(a, wa, abytes);
        if (record[j])
            row += 1;
        i = j;
    }
    dg->code = FS_DONE;
    dg->interval = n;
    dg->rows = row;
    return n;
}

int64_t fs_run_intervals(const fs_model *md, fs_cache *cache, fs_state *st, double *a, int64_t n,
                         const double *dts, const double *hFs, const double *hTs,
                         const unsigned char *record, const double *rec_hF, double *out,
                         const fs_resume *resume, fs_state *st_start, double *a_start,
                         fs_report *rep)
{
    return run_intervals(md, cache, st, a, n, dts, hFs, hTs, record, rec_hF, out, resume,
                         st_start, a_start, rep, 0);
}

int64_t fs_run_dense(const fs_model *md, fs_cache *cache, fs_state *st, double *a, int64_t n,
                     const double *dts, const double *hFs, const double *hTs,
                     const unsigned char *record, const double *rec_hF, double *out,
                     const fs_resume *resume, fs_state *st_start, double *a_start,
                     fs_report *rep)
{
    return run_intervals(md, cache, st, a, n, dts, hFs, hTs, record, rec_hF, out, resume,
                         st_start, a_start, rep, 1);
}

/* a handle that points at a model and a state of its size */
static int fast_ok(const fs_fast *f)
{
    return f && f->ready && f->model && f->st && f->a && f->M == f->model->M;
}

/* the handle's outputs of its state now, mapped (scale * y, or offset + scale * y where
 * offset != 0: the caller's own arithmetic), kept in f->out as those of step count ``steps``;
 * -1 (f->out unchanged) when they fail or one is not finite */
static int fast_outputs(fs_fast *f, int64_t steps)
{
    double y[7];
    if (fs_outputs(f->model, f->st, f->a, f->h_F, y, NULL))
        return -1;
    for (int k = 0; k < 7; k++) {
        y[k] = f->offset[k] != 0.0 ? f->offset[k] + f->scale[k] * y[k] : f->scale[k] * y[k];
        if (!isfinite(y[k]))
            return -1;
    }
    memcpy(f->out, y, sizeof y);
    f->out_steps = steps;
    return 0;
}

int fs_fast_step(void *handle, double h)
{
    fs_fast *f = (fs_fast *)handle;
    if (!fast_ok(f) || !f->save)
        return -1;
    double dt = h / f->dt_unit;
    if (!(dt >= 0.0) || !isfinite(dt))
        return -1;
    if (dt == 0.0 && !f->check)  /* as FrogSlider.advance: nothing moves */
        return 0;
    const size_t sbytes = sizeof(fs_state), abytes = sizeof(double) * (size_t)f->M;
    memcpy(f->save, f->st, sbytes);
    memcpy(f->save + sbytes, f->a, abytes);
    int r = FS_DONE;
    if (dt > 0.0) {  /* dt = 0 with check: the outputs' check alone, as the Python path */
        unsigned char record = 0;
        double rec_hF = 0.0, out[7];
        fs_report rep;
        fs_run_intervals(f->model, f->cache, f->st, f->a, 1, &dt, &f->h_F, &f->h_T, &record,
                         &rec_hF, out, NULL, NULL, NULL, &rep);
        r = rep.code;
    }
    int64_t steps = f->steps + (dt > 0.0);
    /* the outputs the caller would refuse the step for, kept for fs_fast_get */
    if (r == FS_DONE && f->check && fast_outputs(f, steps))
        r = -1;
    if (r != FS_DONE) {
        memcpy(f->st, f->save, sbytes);
        memcpy(f->a, f->save + sbytes, abytes);
        return r;
    }
    f->steps = steps;
    return 0;
}

int fs_fast_get(void *handle, const unsigned int *vr, size_t n, double *reals, int *bools)
{
    fs_fast *f = (fs_fast *)handle;
    if (!fast_ok(f) || !(reals || bools) || (n > 0 && !vr))
        return -1;
    const int8_t *of = reals ? f->real_of : f->bool_of;
    if (!of)
        return -1;
    for (size_t i = 0; i < n; i++)  /* all of them outputs, or the full path answers */
        if (vr[i] >= (unsigned int)f->n_vr || of[vr[i]] < 0 || of[vr[i]] >= 7)
            return -1;
    if (f->out_steps != f->steps && fast_outputs(f, f->steps))
        return -1;
    for (size_t i = 0; i < n; i++) {
        double v = f->out[of[vr[i]]];
        if (reals)
            reals[i] = v;
        else
            bools[i] = v != 0.0;
    }
    return 0;
}

int fs_api_version(void)
{
    return FS_API_VERSION;
}
