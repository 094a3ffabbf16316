/* One collocation step: Newton's method on the stage values (U, G) (u and the friction flux g at
 * the K Radau points), then the step's end values from the converged stages. */
#include "fs_internal.h"

/* Returns 0 converged, 1 not converged, 2 non-finite, 3 singular, 4 the law failed.
 * ln_u: the unknowns U are w_j = ln u_j (a take-off step, fs_slip.c takeoff_rate), whose
 * equation w' = u' / u collocates instead of u' (the same collocation of g); converged, U holds
 * u = e^w again. */
int fs_newton(const double *P0, const double *B, const double *hA, double u0,
              const fs_model *md, double hT, double drive, double *U, double *G, int max_iter,
              int ln_u)
{
    const int K = md->K;
    const int n = 2 * K;
    const double eps1 = md->eps1, gamma = md->gamma, Bi = md->Bi;
    double J[2 * FS_KMAX][2 * FS_KMAX];
    double R[2 * FS_KMAX];
    double p[FS_KMAX], f[FS_KMAX], fp[FS_KMAX], F[FS_KMAX];
    double Bm[FS_KMAX][FS_KMAX];
    double uv[FS_KMAX];  /* u at the nodes (e^w with ln_u) */
    double ew[FS_KMAX];  /* with ln_u: e^w of the current iterate, once per update */
    double fu[FS_KMAX];  /* f, or f / u with ln_u: the flux's coefficient in d(w')/dg */
    const double w0 = ln_u ? log(u0) : u0;
    if (ln_u)
        for (int j = 0; j < K; j++)
            ew[j] = exp(U[j]);
    double previous = INFINITY;
    for (int it = 0; it < max_iter; it++) {
        for (int j = 0; j < K; j++) {
            double s = P0[j];
            for (int i = 0; i < K; i++)
                s += B[j * K + i] * G[i];
            if (s > 0.0) {
                p[j] = s;
                for (int i = 0; i < K; i++)
                    Bm[j][i] = B[j * K + i];
            } else {
                p[j] = 0.0;
                for (int i = 0; i < K; i++)
                    Bm[j][i] = 0.0;
            }
            uv[j] = ln_u ? ew[j] : U[j];
            if (!(uv[j] < INFINITY))  /* e^w overflowed: the law is never asked at u = inf */
                return 2;
            if (fs_law_eval(&md->law, uv[j], &f[j], &fp[j]))
                return 4;
            F[j] = eps1 * (drive - f[j] * p[j]);
            fu[j] = f[j];
            if (ln_u) {
                F[j] /= uv[j];  /* w' = u' / u */
                fu[j] /= uv[j];
            }
        }
        for (int j = 0; j < K; j++) {
            double s = U[j] - w0;
            for (int i = 0; i < K; i++)
                s -= hA[j * K + i] * F[i];
            R[j] = s;
            R[K + j] = G[j] - Bi * hT - gamma * f[j] * uv[j] * p[j];
        }
        for (int j = 0; j < n; j++)
            if (!isfinite(R[j]))
                return 2;
        /* with ln_u, d(u'/u)/dw = -eps1 F' p - u'/u, d(u'/u)/dg = -eps1 f B / u, du/dw = u */
        for (int j = 0; j < K; j++) {
            for (int i = 0; i < K; i++) {
                if (ln_u)
                    J[j][i] = hA[j * K + i] * (eps1 * fp[i] * p[i] + F[i]);
                else
                    J[j][i] = hA[j * K + i] * eps1 * fp[i] * p[i];
                double s = 0.0;
                for (int l = 0; l < K; l++)
                    s += hA[j * K + l] * fu[l] * Bm[l][i];
                J[j][K + i] = eps1 * s;
                J[K + j][i] = 0.0;
                J[K + j][K + i] = -gamma * f[j] * uv[j] * Bm[j][i];
            }
            J[j][j] += 1.0;
            J[K + j][j] = -gamma * (fp[j] * uv[j] + f[j]) * p[j] * (ln_u ? uv[j] : 1.0);
            J[K + j][K + j] += 1.0;
        }
        /* Gaussian elimination with partial pivoting, in place on J and R */
        for (int c = 0; c < n; c++) {
            int piv = c;
            double big = fabs(J[c][c]);
            for (int r = c + 1; r < n; r++) {
                if (fabs(J[r][c]) > big) {
                    big = fabs(J[r][c]);
                    piv = r;
                }
            }
            if (big == 0.0 || !isfinite(big))
                return 3;
            if (piv != c) {
                for (int k = 0; k < n; k++) {
                    double tmp = J[c][k];
                    J[c][k] = J[piv][k];
                    J[piv][k] = tmp;
                }
                double tmp = R[c];
                R[c] = R[piv];
                R[piv] = tmp;
            }
            for (int r = c + 1; r < n; r++) {
                double m = J[r][c] / J[c][c];
                if (m != 0.0) {
                    for (int k = c; k < n; k++)
                        J[r][k] -= m * J[c][k];
                    R[r] -= m * R[c];
                }
            }
        }
        for (int c = n - 1; c >= 0; c--) {
            double s = R[c];
            for (int k = c + 1; k < n; k++)
                s -= J[c][k] * R[k];
            R[c] = s / J[c][c];
        }
        double worst = 0.0;
        for (int j = 0; j < K; j++) {
            U[j] -= R[j];
            G[j] -= R[K + j];
            if (!(isfinite(U[j]) && isfinite(G[j])))
                return 2;
            double eu;
            if (ln_u) {  /* u's update in u's own scale, as without ln_u */
                ew[j] = exp(U[j]);
                eu = fabs(ew[j] - uv[j]) / (1.0 + ew[j]);
            } else {
                eu = fabs(R[j]) / (1.0 + fabs(U[j]));
            }
            double eg = fabs(R[K + j]) / (1.0 + fabs(G[j]));
            worst = MAX_KEEP_FIRST(worst, eu);
            worst = MAX_KEEP_FIRST(worst, eg);
        }
        /* converged: a scaled update below 1e-13, or stagnation at round-off (after 3
         * iterations, below 1e-10 and no longer falling by 4x). Not the error predicted from
         * the contraction rate (Hairer-Wanner): it saves an iteration in 3 but stops early
         * inside light plates' flashes, whose timing then drifts (eps1 = 1e11: 1.5e-4 at tol
         * 1e-7 instead of 2.2e-8) */
        if (worst <= 1e-13 || (it >= 3 && worst <= 1e-10 && worst > 0.25 * previous)) {
            if (ln_u)
                for (int j = 0; j < K; j++)
                    U[j] = ew[j];
            return 0;
        }
        /* diverging: from the third update on, one that grew while far above round-off (a
         * light plate's step past its stop ran all 10 iterations). The second may grow on the
         * way to convergence: full Newton from a far guess (43 such solves in the light
         * plates at tol 1e-3) */
        if (fs_newton_diverging(worst, previous, it))
            return 1;
        previous = worst;
    }
    return 1;
}

/* One collocation step of length h from (a0, z0, u0); g0, f0: the flux and u' at the start (the
 * Newton's first guess), or guess: U[K], G[K] (fs_slip.c: from a solved step covering this
 * one). Writes a_end and res = (z_end, U[K], G[K], P[K], F[K]).
 * Returns SOLVE_OK, SOLVE_FAILED (Newton), SOLVE_HEAT (heat beyond the modes: *gain_out),
 * SOLVE_LAW (the friction law failed). */
int fs_solve(double h, const double *a0, double z0, double u0, double g0, double f0,
             const double *guess, double drive, double hT, double direction, fs_ctx *ctx,
             double *a_end, double *res, double *gain_out)
{
    const fs_model *md = ctx->m;
    fs_cache *c = ctx->c;
    const int K = md->K, M = md->M;
    const double *cR = md->cR;
    int s = fs_coefficients(h, md, c);
    const double *cE = c->cE + (size_t)s * K * M;
    const double *cWpE = c->cWpE + (size_t)s * K * M;
    const double *cB = c->cB + (size_t)s * K * K;
    const double *cCW = c->cCW + (size_t)s * M * K;
    double P0[FS_KMAX], U[FS_KMAX], G[FS_KMAX], hA[FS_KMAX * FS_KMAX];
    for (int j = 0; j < K; j++) {
        double acc = 0.0;
        const double *row = cWpE + (size_t)j * M;
        for (int m = 0; m < M; m++)
            acc += row[m] * a0[m];
        P0[j] = acc;
    }
    for (int j = 0; j < K * K; j++)
        hA[j] = h * md->A[j];
    const int ln_u = ctx->ln_u;
    for (int j = 0; j < K; j++) {  /* with ln_u, guess is in w = ln u too (guess_with) */
        if (guess)
            U[j] = guess[j];
        else
            U[j] = ln_u ? log(u0) + cR[j] * h * f0 / u0 : u0 + cR[j] * h * f0;
        G[j] = guess ? guess[K + j] : g0;
    }
    const double eps1 = md->eps1, gamma = md->gamma;
    int status = fs_newton(P0, cB, hA, u0, md, hT, drive, U, G, FS_NEWTON_MAX_ITER, ln_u);
    if (status == 4)
        goto law_failed;
    if (status != 0)
        return SOLVE_FAILED;
    int closed = 0;
    double gain = -INFINITY;
    for (int j = 0; j < K; j++) {
        double acc = P0[j];
        for (int i = 0; i < K; i++)
            acc += cB[j * K + i] * G[i];
        double f;
        if (fs_law_eval(&md->law, U[j], &f, NULL))
            goto law_failed;
        if (acc > 0.0) {  /* no heat where the contact is open, and no closure to fail */
            closed = 1;
            double gj = gamma * f * U[j];
            gain = MAX_KEEP_FIRST(gain, gj);
        }
        double P = MAX_KEEP_FIRST(acc, 0.0);
        res[1 + j] = U[j];
        res[1 + K + j] = G[j];
        res[1 + 2 * K + j] = P;
        res[1 + 3 * K + j] = eps1 * (drive - f * P);
    }
    if (closed && md->tail_p * gain >= 0.5) {
        if (gain_out)
            *gain_out = gain;
        return SOLVE_HEAT;
    }
    for (int m = 0; m < M; m++) {
        double acc = cE[(size_t)(K - 1) * M + m] * a0[m];
        for (int i = 0; i < K; i++)
            acc += cCW[(size_t)m * K + i] * G[i];
        a_end[m] = acc;
    }
    double acc = 0.0;
    for (int i = 0; i < K; i++)
        acc += hA[(K - 1) * K + i] * U[i];
    res[0] = z0 + direction * acc;
    return SOLVE_OK;
law_failed:
    ctx->diag->h = h;
    return SOLVE_LAW;
}
