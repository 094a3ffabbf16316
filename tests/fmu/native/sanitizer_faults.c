/* Deliberately faulty C for tests/fmu/test_sanitizers.py: each function commits one error the
 * sanitizer tier must report (built with the tier's flags, called from a Python child). */
#include <stdlib.h>
#include <string.h>

__attribute__((visibility("default"))) int heap_overflow(int n)  /* ASan: writes p[n] */
{
    char *p = malloc((size_t)n);
    memset(p, 1, (size_t)n);
    p[n] = 2;
    int r = p[0] + p[n - 1];
    free(p);
    return r;
}

__attribute__((visibility("default"))) int signed_overflow(int x)  /* UBSan: INT_MAX + 1 */
{
    return x + 1;
}

__attribute__((visibility("default"))) int float_cast_overflow(double x)  /* UBSan: 1e300 */
{
    return (int)x;
}

__attribute__((visibility("default"))) int fine(int x)  /* the control: no error */
{
    return x / 2;
}
