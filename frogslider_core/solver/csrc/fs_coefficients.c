/* phi-functions and the step-coefficient cache: what a step of length h needs of the exponential
 * Radau IIA method (exp(-lam_m c_j h) and the phi_k(-lam_m c_j h) weights at the K nodes, O(KM)
 * work), computed once per length and kept in fs_cache. */
#include <stdlib.h>

#include "fs_internal.h"

/* phi_1..phi_K of one z <= 0 into out[0..K-1], as thermal_modes.phi_functions */
void fs_phis(double z, int K, double *out)
{
    if (fabs(z) < 1.0) {
        /* phi_K by its Taylor series, cut where the terms fall below round-off (a few terms for
         * the tiny z of short steps, at most 20 as before), then phi_k = z phi_{k+1} + 1/k!
         * downwards: stable for |z| < 1, where the upward recursion cancels */
        double kf = 1.0;
        for (int j = 2; j <= K; j++)
            kf *= j;
        double term = 1.0 / kf, s = 0.0;
        for (int j = 0; j < 20; j++) {
            s += term;
            term = term * z / (j + K + 1);
            if (fabs(term) <= 1e-17 * fabs(s))
                break;
        }
        out[K - 1] = s;
        for (int k = K - 1; k >= 1; k--) {
            kf /= (k + 1);  /* k! */
            out[k - 1] = z * out[k] + 1.0 / kf;
        }
        return;
    }
    out[0] = expm1(z) / z;
    double fact = 1.0;
    for (int k = 2; k <= K; k++) {
        out[k - 1] = (out[k - 2] - 1.0 / fact) / z;
        fact *= k;
    }
}

/* slot of the step coefficients for h, computed into the least recently used slot if h is not
 * cached (the step-size control keeps h on a grid, so slips that look alike reuse them) */
int fs_coefficients(double h, const fs_model *md, fs_cache *c)
{
    const int C = c->C, K = md->K, M = md->M;
    int s = 0;
    c->clock += 1;
    for (int q = 0; q < C; q++) {
        if (c->ck[q] == h) {
            c->used[q] = c->clock;
            return q;
        }
        if (c->used[q] < c->used[s])
            s = q;
    }
    c->used[s] = c->clock;
    const double *cR = md->cR, *L = md->L, *fact = md->fact;
    double ph[FS_KMAX], scale[FS_KMAX], LS[FS_KMAX * FS_KMAX];
    double *cE = c->cE + (size_t)s * K * M;
    double *cWpE = c->cWpE + (size_t)s * K * M;
    double *cB = c->cB + (size_t)s * K * K;
    double *cCW = c->cCW + (size_t)s * M * K;
    for (int j = 0; j < K; j++) {
        double pw = cR[j];
        for (int k = 0; k < K; k++) {
            scale[k] = fact[k] * pw;  /* k! c_j^(k+1) */
            pw *= cR[j];
        }
        /* L[i, k] k! c_j^(k+1), hoisted out of the mode loop (the same products, in the same
         * order: the coefficients do not change) */
        for (int i = 0; i < K; i++)
            for (int k = 0; k < K; k++)
                LS[i * K + k] = L[i * K + k] * scale[k];
        const double ch = -cR[j] * h;
        for (int i = 0; i < K; i++)
            cB[j * K + i] = 0.0;
        for (int m = 0; m < M; m++) {
            double lam = md->lam[m], cm = md->c[m], w_p = md->w_p[m];
            double z = ch * lam;
            fs_phis(z, K, ph);
            double e = fabs(z) < 1.0 ? 1.0 + z * ph[0] : fs_exp(z);  /* e^z = 1 + z phi_1(z) */
            cE[(size_t)j * M + m] = e;
            cWpE[(size_t)j * M + m] = w_p * e;
            double wpc = w_p * cm;
            for (int i = 0; i < K; i++) {
                double w = 0.0;
                for (int k = 0; k < K; k++)
                    w += LS[i * K + k] * ph[k];
                w *= h;
                cB[j * K + i] += wpc * w;
                if (j == K - 1)
                    cCW[(size_t)m * K + i] = cm * w;
            }
        }
        cB[j * K + j] += md->tail_p;
    }
    c->ck[s] = h;
    return s;
}

void fs_cache_clear(fs_cache *c)
{
    if (!c)
        return;
    for (int s = 0; s < c->C; s++) {
        c->ck[s] = NAN;
        c->used[s] = 0;
    }
    c->clock = 0;
    c->gw_ok = 0;
}

fs_cache *fs_cache_new(int K, int M, int C)
{
    if (K < 1 || K > FS_KMAX || M < 1 || C < 1)
        return NULL;
    fs_cache *c = (fs_cache *)calloc(1, sizeof(fs_cache));
    if (!c)
        return NULL;
    c->K = K;
    c->M = M;
    c->C = C;
    size_t km = (size_t)K * M;
    c->ck = (double *)malloc(sizeof(double) * C);
    c->used = (int64_t *)malloc(sizeof(int64_t) * C);
    c->cE = (double *)malloc(sizeof(double) * C * km);
    c->cWpE = (double *)malloc(sizeof(double) * C * km);
    c->cB = (double *)malloc(sizeof(double) * C * K * K);
    c->cCW = (double *)malloc(sizeof(double) * C * km);
    c->wa = (double *)malloc(sizeof(double) * M);
    c->work = (double *)malloc(sizeof(double) * M);
    c->bufa = (double *)malloc(sizeof(double) * 4 * M);
    c->wd = (double *)malloc(sizeof(double) * 2 * M);
    if (!(c->ck && c->used && c->cE && c->cWpE && c->cB && c->cCW && c->wa && c->work && c->bufa
          && c->wd)) {
        fs_cache_free(c);
        return NULL;
    }
    fs_cache_clear(c);
    return c;
}

void fs_cache_free(fs_cache *c)
{
    if (!c)
        return;
    free(c->ck);
    free(c->used);
    free(c->cE);
    free(c->cWpE);
    free(c->cB);
    free(c->cCW);
    free(c->wa);
    free(c->work);
    free(c->bufa);
    free(c->wd);
    free(c);
}
