/* Tiny C host for the C stepper (cross-check of the win64 DLL under wine): reads a model dump
 * (dump_model.py), runs n intervals of dt with h_F = h_T = 1 from the rest state, all recorded,
 * and writes the rows (n x 7 doubles) + the final n_steps, n_events, h_next. */
#include <stdio.h>
#include <stdlib.h>
#include "fs_stepper.h"

static double *rd(FILE *f, size_t n)
{
    double *x = malloc(sizeof(double) * (n ? n : 1));
    if (fread(x, sizeof(double), n, f) != n) { fprintf(stderr, "short read\n"); exit(2); }
    return x;
}

int main(int argc, char **argv)
{
    if (argc != 5) { fprintf(stderr, "usage: fs_host model.bin n dt out.bin\n"); return 2; }
    FILE *f = fopen(argv[1], "rb");
    if (!f) return 2;
    double *h = rd(f, 23);
    fs_model m = {0};
    m.eps1 = h[0]; m.gamma = h[1]; m.Bi = h[2]; m.m0 = h[3]; m.F_static = h[4]; m.ltol = h[5];
    m.h_max = h[6]; m.p_max = h[7]; m.max_steps = (int64_t)h[8]; m.max_events = (int64_t)h[9];
    m.want_z = (int)h[10]; m.want_theta = (int)h[11]; m.want_center = (int)h[12];
    m.tail_p = h[13]; m.tail_face = h[14]; m.tail_center = h[15];
    int K = m.K = (int)h[16], M = m.M = (int)h[17], S = m.S = (int)h[18];
    m.law.kind = FS_LAW_STRIBECK;
    m.law.f_c = h[19]; m.law.f_s = h[20]; m.law.v_s = h[21]; m.law.f_v = h[22];
    m.lam = rd(f, M); m.c = rd(f, M); m.w_p = rd(f, M); m.w_face = rd(f, M);
    m.w_center = rd(f, M); m.cR = rd(f, K); m.A = rd(f, K * K); m.L = rd(f, K * K);
    m.fact = rd(f, K); m.dense = rd(f, S * (K + 1)); m.samples = rd(f, S);
    fclose(f);
    long n = atol(argv[2]);
    double dt = atof(argv[3]);
    double *dts = malloc(sizeof(double) * n), *one = malloc(sizeof(double) * n);
    unsigned char *rec = malloc(n);
    for (long i = 0; i < n; i++) { dts[i] = dt; one[i] = 1.0; rec[i] = 1; }
    double *out = malloc(sizeof(double) * 7 * n), *a = calloc(M, sizeof(double));
    fs_state st = {0};
    st.direction = 1.0; st.stuck = 1; st.h_next = 1e-3;
    fs_cache *c = fs_cache_new(K, M, 16);
    fs_report rep;
    int64_t done = fs_run_intervals(&m, c, &st, a, n, dts, one, one, rec, one, out, NULL, NULL,
                                    NULL, &rep);
    printf("done %lld code %d rows %lld n_steps %lld n_events %lld h_next %.17g p %.17g\n",
           (long long)done, rep.code, (long long)rep.rows, (long long)st.n_steps,
           (long long)st.n_events, st.h_next, out[7 * (n - 1) + 2]);
    FILE *o = fopen(argv[4], "wb");
    fwrite(out, sizeof(double), 7 * (size_t)rep.rows, o);
    fclose(o);
    fs_cache_free(c);
    return rep.code;
}
