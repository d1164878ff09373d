/* A minimal FMI 2.0 co-simulation master, the same source for Linux (dlopen) and Windows
 * (LoadLibrary), so that one closed loop can be run on both platforms' FMU binaries and the
 * results compared bit for bit (tests/python/test_platforms.py).
 *
 *   cosim_master run PLAN OUT      run the loop PLAN describes, write the recorded values to OUT
 *                                  (little-endian doubles, one row of `record` values per step)
 *   cosim_master uri DLL GUID URI  instantiate DLL with the resource location URI, then free it;
 *                                  exit 0 only when fmi2Instantiate returned an instance
 *
 * PLAN (text, one item per line; the test writes it from the model descriptions):
 *   fmus N, then per FMU four lines: library path, instance name, GUID, resource URI
 *   step H / steps K / stop T
 *   connections M, then M lines "from_fmu from_vr to_fmu to_vr" (Real value references)
 *   record R, then R lines "fmu vr"
 * Every step: all connected outputs are read, then all inputs set (Jacobi), then every FMU steps
 * from t_k = k*H to t_k + H; the recorded outputs are read after the step.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
typedef HMODULE library_t;
static library_t open_library(const char *path) { return LoadLibraryA(path); }
static void *symbol(library_t lib, const char *name) { return (void *)GetProcAddress(lib, name); }
#else
#include <dlfcn.h>
typedef void *library_t;
static library_t open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *symbol(library_t lib, const char *name) { return dlsym(lib, name); }
#endif

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef int fmi2Status;
typedef void (*fmi2CallbackLogger)(void *, const char *, fmi2Status, const char *, const char *, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*instantiate_t)(const char *, int, const char *, const char *,
                                       const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef void (*free_t)(fmi2Component);
typedef fmi2Status (*setup_t)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*mode_t_)(fmi2Component);
typedef fmi2Status (*real_t)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*set_real_t)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef fmi2Status (*step_t)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);

typedef struct {
    instantiate_t instantiate;
    free_t free_instance;
    setup_t setup;
    mode_t_ enter_init, exit_init, terminate;
    real_t get_real;
    set_real_t set_real;
    step_t do_step;
    fmi2Component c;
} fmu_t;

static void logger(void *env, const char *name, fmi2Status status, const char *category,
                   const char *message, ...) {
    va_list args;
    (void)env;
    fprintf(stderr, "[%s %d %s] ", name ? name : "?", status, category ? category : "?");
    va_start(args, message);
    vfprintf(stderr, message, args);
    va_end(args);
    fputc('\n', stderr);
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static int fail(const char *what, const char *detail) {
    fprintf(stderr, "cosim_master: %s%s%s\n", what, detail ? ": " : "", detail ? detail : "");
    return 2;
}

static int load(fmu_t *fmu, const char *path) {
    library_t lib = open_library(path);
    if (!lib) return fail("cannot load", path);
#define SYM(field, type, name)                                   \
    fmu->field = (type)symbol(lib, name);                        \
    if (!fmu->field) return fail("missing symbol " name, path);
    SYM(instantiate, instantiate_t, "fmi2Instantiate")
    SYM(free_instance, free_t, "fmi2FreeInstance")
    SYM(setup, setup_t, "fmi2SetupExperiment")
    SYM(enter_init, mode_t_, "fmi2EnterInitializationMode")
    SYM(exit_init, mode_t_, "fmi2ExitInitializationMode")
    SYM(terminate, mode_t_, "fmi2Terminate")
    SYM(get_real, real_t, "fmi2GetReal")
    SYM(set_real, set_real_t, "fmi2SetReal")
    SYM(do_step, step_t, "fmi2DoStep")
#undef SYM
    return 0;
}

/* One line of `in` without its line end; NULL at the end of the file. */
static char *line(FILE *in, char *buffer, int size) {
    if (!fgets(buffer, size, in)) return NULL;
    buffer[strcspn(buffer, "\r\n")] = 0;
    return buffer;
}

static int uri_check(const char *dll, const char *guid, const char *uri) {
    fmu_t fmu;
    int rc = load(&fmu, dll);
    if (rc) return rc;
    fmu.c = fmu.instantiate("uri", 1, guid, uri, &callbacks, 0, 0);
    if (!fmu.c) return fail("fmi2Instantiate returned NULL for", uri);
    fmu.free_instance(fmu.c);
    printf("instantiated with %s\n", uri);
    return 0;
}

#define MAX_FMUS 8
#define MAX_LINKS 4096

static int run(const char *plan_path, const char *out_path) {
    static char text[4096];
    static unsigned link[MAX_LINKS][4], rec[MAX_LINKS][2];
    static double values[MAX_LINKS];
    fmu_t fmus[MAX_FMUS];
    int n = 0, m = 0, r = 0, i;
    long k, steps = 0;
    double h = 0, stop = 0;
    FILE *plan = fopen(plan_path, "r"), *out;
    if (!plan) return fail("cannot open", plan_path);
    if (!line(plan, text, sizeof text) || sscanf(text, "fmus %d", &n) != 1 || n < 1 || n > MAX_FMUS)
        return fail("bad plan", "fmus");
    for (i = 0; i < n; i++) {
        char path[4096], name[256], guid[256], uri[4096];
        if (!line(plan, path, sizeof path) || !line(plan, name, sizeof name) ||
            !line(plan, guid, sizeof guid) || !line(plan, uri, sizeof uri))
            return fail("bad plan", "fmu lines");
        if (load(&fmus[i], path)) return 2;
        fmus[i].c = fmus[i].instantiate(name, 1, guid, uri, &callbacks, 0, 0);
        if (!fmus[i].c) return fail("fmi2Instantiate returned NULL", name);
    }
    if (!line(plan, text, sizeof text) || sscanf(text, "step %lf", &h) != 1 || !(h > 0))
        return fail("bad plan", "step");
    if (!line(plan, text, sizeof text) || sscanf(text, "steps %ld", &steps) != 1 || steps < 1)
        return fail("bad plan", "steps");
    if (!line(plan, text, sizeof text) || sscanf(text, "stop %lf", &stop) != 1)
        return fail("bad plan", "stop");
    if (!line(plan, text, sizeof text) || sscanf(text, "connections %d", &m) != 1 || m < 0 || m > MAX_LINKS)
        return fail("bad plan", "connections");
    for (i = 0; i < m; i++)
        if (!line(plan, text, sizeof text) ||
            sscanf(text, "%u %u %u %u", &link[i][0], &link[i][1], &link[i][2], &link[i][3]) != 4 ||
            link[i][0] >= (unsigned)n || link[i][2] >= (unsigned)n)
            return fail("bad plan", "connection");
    if (!line(plan, text, sizeof text) || sscanf(text, "record %d", &r) != 1 || r < 1 || r > MAX_LINKS)
        return fail("bad plan", "record");
    for (i = 0; i < r; i++)
        if (!line(plan, text, sizeof text) || sscanf(text, "%u %u", &rec[i][0], &rec[i][1]) != 2 ||
            rec[i][0] >= (unsigned)n)
            return fail("bad plan", "record line");
    fclose(plan);

    for (i = 0; i < n; i++)
        if (fmus[i].setup(fmus[i].c, 0, 0.0, 0.0, 1, stop) > 1 || fmus[i].enter_init(fmus[i].c) > 1 ||
            fmus[i].exit_init(fmus[i].c) > 1)
            return fail("initialization failed", NULL);
    out = fopen(out_path, "wb");
    if (!out) return fail("cannot write", out_path);
    for (k = 0; k < steps; k++) {
        double t = (double)k * h;
        for (i = 0; i < m; i++)
            if (fmus[link[i][0]].get_real(fmus[link[i][0]].c, &link[i][1], 1, &values[i]) > 1)
                return fail("fmi2GetReal failed", NULL);
        for (i = 0; i < m; i++)
            if (fmus[link[i][2]].set_real(fmus[link[i][2]].c, &link[i][3], 1, &values[i]) > 1)
                return fail("fmi2SetReal failed", NULL);
        for (i = 0; i < n; i++)
            if (fmus[i].do_step(fmus[i].c, t, h, 1) > 1) return fail("fmi2DoStep failed", NULL);
        for (i = 0; i < r; i++)
            if (fmus[rec[i][0]].get_real(fmus[rec[i][0]].c, &rec[i][1], 1, &values[i]) > 1)
                return fail("fmi2GetReal failed", NULL);
        if (fwrite(values, sizeof(double), (size_t)r, out) != (size_t)r) return fail("write failed", out_path);
    }
    fclose(out);
    for (i = 0; i < n; i++) {
        fmus[i].terminate(fmus[i].c);
        fmus[i].free_instance(fmus[i].c);
    }
    printf("%ld steps of %d FMUs, %d values recorded per step\n", steps, n, r);
    return 0;
}

int main(int argc, char **argv) {
    if (argc == 4 && strcmp(argv[1], "run") == 0) return run(argv[2], argv[3]);
    if (argc == 5 && strcmp(argv[1], "uri") == 0) return uri_check(argv[2], argv[3], argv[4]);
    fprintf(stderr, "usage: cosim_master run PLAN OUT | uri DLL GUID URI\n");
    return 2;
}
