/* Friction laws: f(u) and df/du for TABLE and CALLBACK (STRIBECK is inline in fs_internal.h). */
#include "fs_internal.h"

/* number of u[i] <= x (np.searchsorted(u, x, side="right")) */
static int count_le(const double *u, int n, double x)
{
    int lo = 0, hi = n;  /* answer in [lo, hi] */
    while (lo < hi) {
        int mid = lo + (hi - lo) / 2;
        if (u[mid] <= x)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo;
}

/* friction.Tabulated.smooth: np.interp inside [0, u[-1]], linear extrapolation outside */
static double table_f(const fs_law *law, double x)
{
    int n = law->n;
    const double *u = law->u, *f = law->f;
    if (x < 0) {
        double slope0 = (f[1] - f[0]) / (u[1] - u[0]);
        return f[0] + slope0 * x;
    }
    if (x > u[n - 1]) {
        double slope1 = (f[n - 1] - f[n - 2]) / (u[n - 1] - u[n - 2]);
        return f[n - 1] + slope1 * (x - u[n - 1]);
    }
    if (isnan(x))
        return x;
    if (x == u[n - 1])
        return f[n - 1];
    int j = count_le(u, n, x) - 1;  /* 0 <= j <= n - 2 here */
    if (u[j] == x)
        return f[j];
    double slope = (f[j + 1] - f[j]) / (u[j + 1] - u[j]);
    double r = slope * (x - u[j]) + f[j];
    if (isnan(r)) {  /* as numpy: try from the other end */
        r = slope * (x - u[j + 1]) + f[j + 1];
        if (isnan(r) && f[j] == f[j + 1])
            r = f[j];
    }
    return r;
}

/* friction.Tabulated.derivative: the slope of segment clip(searchsorted_right - 1, 0, n - 2) */
static double table_df(const fs_law *law, double x)
{
    int n = law->n;
    const double *u = law->u, *f = law->f;
    int k = isnan(x) ? n : count_le(u, n, x);
    k -= 1;
    if (k < 0)
        k = 0;
    if (k > n - 2)
        k = n - 2;
    return (f[k + 1] - f[k]) / (u[k + 1] - u[k]);
}

static int callback_f(const fs_law *law, double x, double *f)
{
    double v = law->fn(x, law->user);
    if (!(isfinite(v) && v >= 0.0))
        return FS_BAIL_LAW;
    *f = v;
    return 0;
}

int fs_law_eval_other(const fs_law *law, double u, double *f, double *df)
{
    if (law->kind == FS_LAW_TABLE) {
        if (law->n < 2 || !law->u || !law->f)
            return FS_BAIL_ARGS;
        *f = table_f(law, u);
        if (df)
            *df = table_df(law, u);
        return 0;
    }
    if (law->kind == FS_LAW_CALLBACK) {
        if (!law->fn)
            return FS_BAIL_ARGS;
        if (callback_f(law, u, f))
            return FS_BAIL_LAW;
        if (df) {  /* FrictionLaw.derivative: central difference */
            double h = 1e-6 * (1.0 + fabs(u));
            double fp, fm;
            if (callback_f(law, u + h, &fp) || callback_f(law, u - h, &fm))
                return FS_BAIL_LAW;
            *df = (fp - fm) / (2.0 * h);
        }
        return 0;
    }
    return FS_BAIL_ARGS;
}

int fs_law_value(const fs_law *law, double u, double *f, double *df)
{
    if (!law || !f)
        return FS_BAIL_ARGS;
    return fs_law_eval(law, u, f, df);
}
