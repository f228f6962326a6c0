/* A minimal FMI 2.0 Co-Simulation importer, compiled from this one source with gcc for
 * linux64 and with MinGW-w64 for win64 (run under Wine), so that the two runs of an FMU
 * can be compared bit for bit (`cargo xtask test`).
 *
 * usage: importer BINARY MODEL_IDENTIFIER GUID RESOURCE_URI START STOP STEP
 *                 [int:VR=VALUE ...] VR...
 * Runs the experiment START..STOP with communication step STEP (t_i = START + i*STEP),
 * after setting the given Integer/Enumeration start values, and prints at every
 * communication point one line: t and the Real outputs VR... as the hexadecimal bits of
 * each double. Exits non-zero on any status other than fmi2OK. */
#include <inttypes.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifdef _WIN32
#include <windows.h>
typedef HMODULE Library;
static Library open_library(const char *path) { return LoadLibraryA(path); }
static void *symbol(Library l, const char *name) { return (void *)GetProcAddress(l, name); }
#else
#include <dlfcn.h>
typedef void *Library;
static Library open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *symbol(Library l, const char *name) { return dlsym(l, name); }
#endif

#define MAX_OUTPUTS 64
#define MAX_INTS 8

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list ap;
    (void)env;
    va_start(ap, message);
    fprintf(stderr, "[%s %d %s] ", instance, (int)status, category);
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

static void *get(Library l, const char *name) {
    void *f = symbol(l, name);
    if (!f) {
        fprintf(stderr, "importer: %s not exported\n", name);
        exit(2);
    }
    return f;
}

static void check(fmi2Status s, const char *what) {
    if (s != fmi2OK) {
        fprintf(stderr, "importer: %s returned %d\n", what, (int)s);
        exit(3);
    }
}

static uint64_t bits(double x) {
    uint64_t u;
    memcpy(&u, &x, sizeof u);
    return u;
}

int main(int argc, char **argv) {
    if (argc < 9) {
        fprintf(stderr, "usage: importer BINARY ID GUID URI START STOP STEP [int:VR=V ...] VR...\n");
        return 1;
    }
    Library lib = open_library(argv[1]);
    if (!lib) {
        fprintf(stderr, "importer: cannot load %s\n", argv[1]);
        return 2;
    }
    double start = strtod(argv[5], NULL), stop = strtod(argv[6], NULL), step = strtod(argv[7], NULL);
    fmi2ValueReference int_vr[MAX_INTS], out_vr[MAX_OUTPUTS];
    fmi2Integer int_value[MAX_INTS];
    size_t n_int = 0, n_out = 0;
    for (int i = 8; i < argc; i++) {
        unsigned vr;
        int value;
        if (sscanf(argv[i], "int:%u=%d", &vr, &value) == 2 && n_int < MAX_INTS) {
            int_vr[n_int] = vr;
            int_value[n_int++] = value;
        } else if (n_out < MAX_OUTPUTS) {
            out_vr[n_out++] = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
        }
    }

    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)get(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)get(lib, "fmi2SetupExperiment");
    fmi2SetIntegerTYPE *set_integer = (fmi2SetIntegerTYPE *)get(lib, "fmi2SetInteger");
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)get(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_init = (fmi2ExitInitializationModeTYPE *)get(lib, "fmi2ExitInitializationMode");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)get(lib, "fmi2GetReal");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)get(lib, "fmi2DoStep");
    fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)get(lib, "fmi2Terminate");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)get(lib, "fmi2FreeInstance");

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate(argv[2], fmi2CoSimulation, argv[3], argv[4], &cb, fmi2False, fmi2False);
    if (!c) {
        fprintf(stderr, "importer: fmi2Instantiate failed\n");
        return 3;
    }
    check(setup(c, fmi2False, 0.0, start, fmi2True, stop), "fmi2SetupExperiment");
    if (n_int > 0)
        check(set_integer(c, int_vr, n_int, int_value), "fmi2SetInteger");
    check(enter(c), "fmi2EnterInitializationMode");
    check(exit_init(c), "fmi2ExitInitializationMode");

    long n = (long)((stop - start) / step + 0.5);
    fmi2Real y[MAX_OUTPUTS];
    for (long i = 0;; i++) {
        double t = start + (double)i * step;
        check(get_real(c, out_vr, n_out, y), "fmi2GetReal");
        printf("%016" PRIx64, bits(t));
        for (size_t k = 0; k < n_out; k++)
            printf(" %016" PRIx64, bits(y[k]));
        putchar('\n');
        if (i == n)
            break;
        double t_next = start + (double)(i + 1) * step;
        check(do_step(c, t, t_next - t, fmi2True), "fmi2DoStep");
    }
    check(terminate(c), "fmi2Terminate");
    free_instance(c);
    return 0;
}
