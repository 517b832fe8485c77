/* A minimal FMI 2.0 co-simulation host in C, for the tests: it loads an FMU's extracted library
 * with dlopen(RTLD_NOW | RTLD_LOCAL), instantiates, initialises, sets one input, steps and prints
 * one output, then the load time (dlopen + fmi2Instantiate, s). It leaves through a normal return
 * from main, so the process's exit handlers and library destructors all run.
 *
 *   c_host LIBRARY GUID RESOURCE_URI INPUT_VR INPUT_VALUE OUTPUT_VR STEPS STEP_S
 *
 * Environment: C_HOST_FREE=0 skips fmi2Terminate/fmi2FreeInstance before exit; C_HOST_LOGGING=1
 * instantiates with loggingOn (default off: errors must reach the logger anyway). */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include <unistd.h>

#include "host_util.h"

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef int fmi2Status;
typedef struct {
    void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

static void logger(void *env, const char *name, fmi2Status status, const char *category, const char *message, ...)
{
    (void)env;
    (void)category;
    fprintf(stderr, "[%s status %d] %s\n", name, status, message);
}

int main(int argc, char **argv)
{
    if (argc != 9) {
        fprintf(stderr, "usage: c_host LIBRARY GUID RESOURCE_URI INPUT_VR INPUT_VALUE OUTPUT_VR STEPS STEP_S\n"
                        "prints the output after the steps, before them, and the load time (s)\n");
        return 2;
    }
    double started = now();
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen failed: %s\n", dlerror());
        return 4;
    }
    fmi2Component (*instantiate)(const char *, int, const char *, const char *, const fmi2CallbackFunctions *,
                                 fmi2Boolean, fmi2Boolean) = load(lib, "fmi2Instantiate");
    fmi2Status (*setup)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real) =
        load(lib, "fmi2SetupExperiment");
    fmi2Status (*enter)(fmi2Component) = load(lib, "fmi2EnterInitializationMode");
    fmi2Status (*leave)(fmi2Component) = load(lib, "fmi2ExitInitializationMode");
    fmi2Status (*set_real)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *) =
        load(lib, "fmi2SetReal");
    fmi2Status (*get_real)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *) =
        load(lib, "fmi2GetReal");
    fmi2Status (*do_step)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean) = load(lib, "fmi2DoStep");
    fmi2Status (*terminate)(fmi2Component) = load(lib, "fmi2Terminate");
    void (*free_instance)(fmi2Component) = load(lib, "fmi2FreeInstance");

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    const char *logging = getenv("C_HOST_LOGGING"), *do_free = getenv("C_HOST_FREE");
    fmi2Component c = instantiate("c_host", 1, argv[2], argv[3], &callbacks, 0, logging && *logging == '1');
    if (!c) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 5;
    }
    double load_s = now() - started;
    fmi2ValueReference in_vr = (fmi2ValueReference)atoi(argv[4]), out_vr = (fmi2ValueReference)atoi(argv[6]);
    fmi2Real in_value = atof(argv[5]), out_value = 0.0, h = atof(argv[8]);
    int steps = atoi(argv[7]);
    /* C_HOST_INPUT_AT_INIT: the input's value during initialisation; the command line's value is
     * then set in step mode, before the first step (a step in the input at t = 0) */
    const char *at_init = getenv("C_HOST_INPUT_AT_INIT");
    fmi2Real init_value = at_init ? atof(at_init) : in_value;
    if (setup(c, 0, 0.0, 0.0, 0, 0.0) > 1 || enter(c) > 1 || set_real(c, &in_vr, 1, &init_value) > 1 || leave(c) > 1)
        return 6;
    if (at_init && set_real(c, &in_vr, 1, &in_value) > 1)
        return 6;
    fmi2Real before = 0.0;
    if (get_real(c, &out_vr, 1, &before) > 1)
        return 8;
    for (int k = 0; k < steps; k++)
        if (do_step(c, k * h, h, 1) > 1)
            return 7;
    if (get_real(c, &out_vr, 1, &out_value) > 1)
        return 8;
    if (!do_free || *do_free != '0') {
        terminate(c);
        free_instance(c);
    }
    printf("%.17g %.17g %.6f\n", out_value, before, load_s);
    return 0;
}
