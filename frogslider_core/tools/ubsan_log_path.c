/* Preloaded after libasan and libubsan (frogslider_core/tools/sanitizers.py): makes UBSan honour
 * UBSAN_OPTIONS=log_path=... when ASan is in the same process.
 *
 * Both gcc runtimes export __sanitizer_set_report_path; libasan comes first in the lookup scope,
 * so libubsan's own call at its start-up binds to libasan's copy: the log_path moves ASan's
 * reports and UBSan keeps writing its reports to stderr, where a test that captures a child's
 * stderr would swallow them. This constructor calls libubsan's own copy with the path. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdlib.h>
#include <string.h>

__attribute__((constructor)) static void ubsan_log_path(void)
{
    const char *opts = getenv("UBSAN_OPTIONS"), *p = opts, *found = NULL;
    while (p && (p = strstr(p, "log_path=")) != NULL) {  /* the last one wins, as in UBSan */
        if (p == opts || p[-1] == ':' || p[-1] == ' ' || p[-1] == ',')
            found = p + strlen("log_path=");
        p += strlen("log_path=");
    }
    if (!found)
        return;
    char path[4096];
    size_t n = strcspn(found, ": ,");
    if (n == 0 || n >= sizeof path)
        return;
    memcpy(path, found, n);
    path[n] = '\0';
    void *ubsan = dlopen("libubsan.so.1", RTLD_NOW | RTLD_NOLOAD);
    if (!ubsan)
        return;
    void (*set)(const char *) = (void (*)(const char *))dlsym(ubsan, "__sanitizer_set_report_path");
    if (set)
        set(path);
    dlclose(ubsan);
}
