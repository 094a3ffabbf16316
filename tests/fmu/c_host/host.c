/*
 * A minimal non-Python FMI 2.0 co-simulation host for FrogSlider (tests/test_c_host.py).
 *
 * Usage: host UNZIPDIR [options]
 *   UNZIPDIR      an extracted FrogSlider.fmu (modelDescription.xml, binaries/, resources/)
 *   --lib PATH    the FMU library to dlopen (default UNZIPDIR/binaries/linux64/FrogSlider.so,
 *                 the status shim; pass .../FrogSlider_pythonfmu.so for pythonfmu's raw wrapper)
 *   --steps N     number of doSteps (default 400: the paper's scene, tau 0..20)
 *   --dt H        communication step (default 0.05)
 *   --runs K      instantiate/step/terminate/free K times in a row in this process (default 1)
 *   --no-terminate, --no-free   skip fmi2Terminate / fmi2FreeInstance
 *   --dlclose     dlclose the library before leaving main
 *   --reload      dlopen the library anew for each run and dlclose it after each run
 *   --exit MODE   how the process ends: return (from main, default), exit (exit(0)),
 *                 _exit (_exit(0): no atexit handlers, no ELF destructors)
 *   --quiet       print only the last zdot
 *   --model NAME  the model identifier (default FrogSlider; FrogSliderSI for the SI FMU)
 *   --output NAME the output printed (default zdot; v for FrogSliderSI)
 *   --instances K K live instances at once, stepped side by side (default 1); each prints
 *   --log         loggingOn = fmi2True, and every message the FMU logs goes to stderr
 *
 * Prints "t value" after each doStep (%.17g; with K instances, K values per line), reads the
 * output's value reference and the GUID from modelDescription.xml, and exits 0 when every FMI
 * call returned fmi2OK (or fmi2Warning); 4 when one failed (fmi2Instantiate returning NULL too).
 * The host does nothing about Python: the FMU's status shim finds and loads one itself.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef const char* fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void* (*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void*);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*Instantiate_t)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                       const fmi2CallbackFunctions*, fmi2Boolean, fmi2Boolean);
typedef void (*FreeInstance_t)(fmi2Component);
typedef fmi2Status (*SetupExperiment_t)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real,
                                        fmi2Boolean, fmi2Real);
typedef fmi2Status (*Void_t)(fmi2Component);
typedef fmi2Status (*GetReal_t)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
typedef fmi2Status (*DoStep_t)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);

static int log_all = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    va_list ap;
    va_start(ap, message);
    fprintf(stderr, "[%s] status %d %s: ", instance ? instance : "?", (int)status,
            category ? category : "");
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

static char* slurp(const char* path) {
    FILE* f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char* buf = malloc((size_t)n + 1);
    if (!buf || fread(buf, 1, (size_t)n, f) != (size_t)n) { fclose(f); free(buf); return NULL; }
    buf[n] = '\0';
    fclose(f);
    return buf;
}

/* the value of attribute `attr` at or after `from` (copied into out) */
static int attribute(const char* from, const char* attr, char* out, size_t size) {
    char key[64];
    snprintf(key, sizeof key, " %s=\"", attr);
    const char* p = strstr(from, key);
    if (!p) return 0;
    p += strlen(key);
    const char* q = strchr(p, '"');
    if (!q || (size_t)(q - p) >= size) return 0;
    memcpy(out, p, (size_t)(q - p));
    out[q - p] = '\0';
    return 1;
}

static void* need(void* lib, const char* name) {
    void* f = dlsym(lib, name);
    if (!f) { fprintf(stderr, "host: missing %s: %s\n", name, dlerror()); exit(3); }
    return f;
}

typedef struct {
    void* lib;
    Instantiate_t instantiate;
    FreeInstance_t free_instance;
    SetupExperiment_t setup;
    Void_t enter_init, exit_init, terminate;
    GetReal_t get_real;
    DoStep_t do_step;
} Api;

static void load(const char* libpath, Api* api) {
    api->lib = dlopen(libpath, RTLD_NOW | RTLD_LOCAL);
    if (!api->lib) { fprintf(stderr, "host: dlopen: %s\n", dlerror()); exit(3); }
    api->instantiate = (Instantiate_t)need(api->lib, "fmi2Instantiate");
    api->free_instance = (FreeInstance_t)need(api->lib, "fmi2FreeInstance");
    api->setup = (SetupExperiment_t)need(api->lib, "fmi2SetupExperiment");
    api->enter_init = (Void_t)need(api->lib, "fmi2EnterInitializationMode");
    api->exit_init = (Void_t)need(api->lib, "fmi2ExitInitializationMode");
    api->terminate = (Void_t)need(api->lib, "fmi2Terminate");
    api->get_real = (GetReal_t)need(api->lib, "fmi2GetReal");
    api->do_step = (DoStep_t)need(api->lib, "fmi2DoStep");
}

static void unload(Api* api) {
    if (dlclose(api->lib) != 0) { fprintf(stderr, "host: dlclose: %s\n", dlerror()); exit(5); }
    api->lib = NULL;
}

#define CHECK(call, what)                                                     \
    do {                                                                      \
        fmi2Status st_ = (call);                                              \
        if (st_ > fmi2Warning) {                                              \
            fprintf(stderr, "host: %s returned status %d\n", what, (int)st_); \
            return 4;                                                         \
        }                                                                     \
    } while (0)

int main(int argc, char** argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: %s UNZIPDIR [--lib PATH] [--steps N] [--dt H] [--runs K] "
                        "[--no-terminate] [--no-free] [--dlclose] [--reload] "
                        "[--exit return|exit|_exit] "
                        "[--quiet] [--model NAME] [--output NAME] [--instances K] [--log]\n", argv[0]);
        return 2;
    }
    char dir[PATH_MAX];
    if (!realpath(argv[1], dir)) { perror(argv[1]); return 2; }
    char libpath[PATH_MAX + 64] = "";
    int steps = 400, runs = 1, terminate = 1, freeinst = 1, close_lib = 0, reload = 0, quiet = 0;
    int instances = 1;
    const char* model = "FrogSlider";
    const char* output = "zdot";
    double dt = 0.05;
    const char* exit_mode = "return";
    for (int i = 2; i < argc; i++) {
        const char* a = argv[i];
        const char* v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--lib") && v) { snprintf(libpath, sizeof libpath, "%s", v); i++; }
        else if (!strcmp(a, "--steps") && v) { steps = atoi(v); i++; }
        else if (!strcmp(a, "--dt") && v) { dt = atof(v); i++; }
        else if (!strcmp(a, "--runs") && v) { runs = atoi(v); i++; }
        else if (!strcmp(a, "--exit") && v) { exit_mode = v; i++; }
        else if (!strcmp(a, "--no-terminate")) terminate = 0;
        else if (!strcmp(a, "--no-free")) freeinst = 0;
        else if (!strcmp(a, "--dlclose")) close_lib = 1;
        else if (!strcmp(a, "--reload")) reload = 1;
        else if (!strcmp(a, "--quiet")) quiet = 1;
        else if (!strcmp(a, "--log")) log_all = 1;
        else if (!strcmp(a, "--model") && v) { model = v; i++; }
        else if (!strcmp(a, "--output") && v) { output = v; i++; }
        else if (!strcmp(a, "--instances") && v) { instances = atoi(v); i++; }
        else { fprintf(stderr, "host: unknown option %s\n", a); return 2; }
    }
    if (instances < 1 || instances > 16) { fprintf(stderr, "host: --instances 1..16\n"); return 2; }
    if (!libpath[0]) snprintf(libpath, sizeof libpath, "%s/binaries/linux64/%s.so", dir, model);

    char mdpath[PATH_MAX + 32];
    snprintf(mdpath, sizeof mdpath, "%s/modelDescription.xml", dir);
    char* md = slurp(mdpath);
    if (!md) { perror(mdpath); return 2; }
    char guid[256], vrtext[32], key[160];
    snprintf(key, sizeof key, "name=\"%s\"", output);
    const char* var = strstr(md, key);
    if (!attribute(md, "guid", guid, sizeof guid) || !var ||
        !attribute(var, "valueReference", vrtext, sizeof vrtext)) {
        fprintf(stderr, "host: no guid or %s in %s\n", output, mdpath);
        return 2;
    }
    fmi2ValueReference vr_out = (fmi2ValueReference)strtoul(vrtext, NULL, 10);
    free(md);

    Api api;
    if (!reload) load(libpath, &api);

    char uri[PATH_MAX + 32];
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};

    for (int r = 0; r < runs; r++) {
        if (reload) load(libpath, &api);
        fmi2Component c[16];
        for (int j = 0; j < instances; j++) {
            c[j] = api.instantiate("host", fmi2CoSimulation, guid, uri, &cb, 0, log_all);
            if (!c[j]) { fprintf(stderr, "host: fmi2Instantiate returned NULL\n"); return 4; }
            CHECK(api.setup(c[j], 0, 0.0, 0.0, 1, steps * dt), "fmi2SetupExperiment");
            CHECK(api.enter_init(c[j]), "fmi2EnterInitializationMode");
            CHECK(api.exit_init(c[j]), "fmi2ExitInitializationMode");
        }
        double z[16] = {0.0};
        for (int k = 0; k < steps; k++) {
            double t = k * dt;  /* fmpy's communication points: k * dt, step (k + 1) * dt - t */
            for (int j = 0; j < instances; j++) {
                CHECK(api.do_step(c[j], t, (k + 1) * dt - t, 1), "fmi2DoStep");
                CHECK(api.get_real(c[j], &vr_out, 1, &z[j]), "fmi2GetReal");
            }
            if (!quiet) {
                printf("%.17g", (k + 1) * dt);
                for (int j = 0; j < instances; j++) printf(" %.17g", z[j]);
                printf("\n");
            }
        }
        if (quiet) {
            for (int j = 0; j < instances; j++) printf("%s%.17g", j ? " " : "", z[j]);
            printf("\n");
        }
        fflush(stdout);
        for (int j = 0; j < instances; j++) {
            if (terminate) CHECK(api.terminate(c[j]), "fmi2Terminate");
            if (freeinst) api.free_instance(c[j]);
        }
        if (reload) unload(&api);
    }
    fflush(stdout);
    if (close_lib && !reload) unload(&api);
    if (!strcmp(exit_mode, "_exit")) _exit(0);
    if (!strcmp(exit_mode, "exit")) exit(0);
    return 0;
}
