/* The life cycle of one FMI 2.0 co-simulation FMU, for valgrind (tests/python/test_fmi_valgrind.py).
 *
 *   lifecycle LIBRARY.so GUID RESOURCE_URI CYCLES
 *
 * Each cycle: instantiate, set up, initialize, step, get two FMU states (one new, one into an
 * existing state), serialize, deserialize, set a state, step again, free one state and leave the
 * others to fmi2FreeInstance (which must free them), terminate, free the instance. Every other
 * cycle ends in fmi2Error instead (a step with a bad communication point) and frees from there.
 * Exits non-zero, with a message, when a call that must succeed does not. */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *C;
typedef int (*fn_c)(C);
typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocate)(size_t, size_t);
    void (*free)(void *);
    void *step_finished;
    void *env;
} Callbacks;

static void logger(void *env, const char *name, int status, const char *category, const char *fmt, ...) {
    (void)env; (void)name; (void)status; (void)category; (void)fmt;
}

static void *sym(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) { fprintf(stderr, "missing %s\n", name); exit(2); }
    return f;
}

#define MUST(call) do { int s_ = (call); if (s_ != 0) { fprintf(stderr, "%s returned %d (line %d)\n", #call, s_, __LINE__); exit(3); } } while (0)

int main(int argc, char **argv) {
    if (argc != 5) { fprintf(stderr, "usage: lifecycle LIB GUID RESOURCE_URI CYCLES\n"); return 2; }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 2; }
    C (*instantiate)(const char *, int, const char *, const char *, const Callbacks *, int, int) = sym(lib, "fmi2Instantiate");
    void (*free_instance)(C) = sym(lib, "fmi2FreeInstance");
    int (*setup)(C, int, double, double, int, double) = sym(lib, "fmi2SetupExperiment");
    fn_c enter = sym(lib, "fmi2EnterInitializationMode");
    fn_c exit_init = sym(lib, "fmi2ExitInitializationMode");
    fn_c terminate = sym(lib, "fmi2Terminate");
    int (*do_step)(C, double, double, int) = sym(lib, "fmi2DoStep");
    int (*get_state)(C, void **) = sym(lib, "fmi2GetFMUstate");
    int (*set_state)(C, void *) = sym(lib, "fmi2SetFMUstate");
    int (*free_state)(C, void **) = sym(lib, "fmi2FreeFMUstate");
    int (*state_size)(C, void *, size_t *) = sym(lib, "fmi2SerializedFMUstateSize");
    int (*serialize)(C, void *, char *, size_t) = sym(lib, "fmi2SerializeFMUstate");
    int (*deserialize)(C, const char *, size_t, void **) = sym(lib, "fmi2DeSerializeFMUstate");
    int (*get_real)(C, const unsigned *, size_t, double *) = sym(lib, "fmi2GetReal");
    Callbacks cb = {logger, calloc, free, NULL, NULL};
    int cycles = atoi(argv[4]);
    for (int k = 0; k < cycles; k++) {
        C c = instantiate("valgrind", 1, argv[2], argv[3], &cb, 0, 0);
        if (!c) { fprintf(stderr, "fmi2Instantiate returned NULL\n"); return 3; }
        MUST(setup(c, 0, 0.0, 0.0, 0, 0.0));
        MUST(enter(c));
        MUST(exit_init(c));
        double t = 0.0, h = 1e-3;
        for (int i = 0; i < 5; i++, t += h) MUST(do_step(c, t, h, 1));
        void *a = NULL, *b = NULL, *copy = NULL;
        MUST(get_state(c, &a));
        MUST(do_step(c, t, h, 1)); t += h;
        MUST(get_state(c, &b));
        MUST(get_state(c, &b)); /* into the existing state */
        size_t size = 0;
        MUST(state_size(c, b, &size));
        char *bytes = malloc(size);
        MUST(serialize(c, b, bytes, size));
        MUST(deserialize(c, bytes, size, &copy));
        free(bytes);
        MUST(set_state(c, a));
        MUST(free_state(c, &a));
        unsigned vr = 0; double y;
        MUST(get_real(c, &vr, 1, &y));
        if (k % 2) {
            /* a wrong communication point: fmi2Error, then free from the Error state */
            if (do_step(c, t + 1.0, h, 1) != 3) { fprintf(stderr, "expected fmi2Error\n"); return 3; }
        } else {
            MUST(terminate(c));
        }
        free_instance(c); /* frees b and copy */
    }
    return 0;
}
