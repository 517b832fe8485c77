/* A minimal FMI 3.0 co-simulation host in C, for the tests, compiled against the FMI 3.0 headers
 * (fmpy's c-code): it loads an FMU's extracted library with dlopen(RTLD_NOW | RTLD_LOCAL),
 * instantiates, initialises, sets one Float64 input, steps and prints one output, then the load
 * time (dlopen + fmi3InstantiateCoSimulation, s), the time fmi3DoStep last reported and the
 * independent variable read through fmi3GetFloat64. It leaves through a normal return from main.
 *
 *   c_host3 LIBRARY TOKEN RESOURCE_PATH INPUT_VR INPUT_VALUE OUTPUT_VR STEPS STEP_S TIME_VR
 *
 * Environment: C_HOST_FREE=0 skips fmi3Terminate/fmi3FreeInstance before exit; C_HOST_LOGGING=1
 * instantiates with loggingOn; C_HOST_INPUT_AT_INIT as for the FMI 2.0 host. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include <unistd.h>

#include "host_util.h"

#include "fmi3FunctionTypes.h"

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env;
    fprintf(stderr, "[status %d %s] %s\n", (int)status, category, message);
}

int main(int argc, char **argv)
{
    if (argc != 10) {
        fprintf(stderr, "usage: c_host3 LIBRARY TOKEN RESOURCE_PATH INPUT_VR INPUT_VALUE OUTPUT_VR STEPS STEP_S "
                        "TIME_VR\n");
        return 2;
    }
    double started = now();
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen failed: %s\n", dlerror());
        return 4;
    }
    fmi3InstantiateCoSimulationTYPE *instantiate = load(lib, "fmi3InstantiateCoSimulation");
    fmi3EnterInitializationModeTYPE *enter = load(lib, "fmi3EnterInitializationMode");
    fmi3ExitInitializationModeTYPE *leave = load(lib, "fmi3ExitInitializationMode");
    fmi3SetFloat64TYPE *set_float = load(lib, "fmi3SetFloat64");
    fmi3GetFloat64TYPE *get_float = load(lib, "fmi3GetFloat64");
    fmi3DoStepTYPE *do_step = load(lib, "fmi3DoStep");
    fmi3TerminateTYPE *terminate = load(lib, "fmi3Terminate");
    fmi3FreeInstanceTYPE *free_instance = load(lib, "fmi3FreeInstance");

    const char *logging = getenv("C_HOST_LOGGING"), *do_free = getenv("C_HOST_FREE");
    fmi3Instance c = instantiate("c_host3", argv[2], argv[3], fmi3False, logging && *logging == '1', fmi3False,
                                 fmi3False, NULL, 0, NULL, logger, NULL);
    if (!c) {
        fprintf(stderr, "fmi3InstantiateCoSimulation failed\n");
        return 5;
    }
    double load_s = now() - started;
    fmi3ValueReference in_vr = (fmi3ValueReference)atoi(argv[4]), out_vr = (fmi3ValueReference)atoi(argv[6]),
                       time_vr = (fmi3ValueReference)atoi(argv[9]);
    fmi3Float64 in_value = atof(argv[5]), out_value = 0.0, h = atof(argv[8]);
    int steps = atoi(argv[7]);
    const char *at_init = getenv("C_HOST_INPUT_AT_INIT");
    fmi3Float64 init_value = at_init ? atof(at_init) : in_value;
    if (enter(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) > fmi3Warning ||
        set_float(c, &in_vr, 1, &init_value, 1) > fmi3Warning || leave(c) > fmi3Warning)
        return 6;
    if (at_init && set_float(c, &in_vr, 1, &in_value, 1) > fmi3Warning)
        return 6;
    fmi3Float64 before = 0.0, last = -1.0, time_s = -1.0;
    if (get_float(c, &out_vr, 1, &before, 1) > fmi3Warning)
        return 8;
    for (int k = 0; k < steps; k++) {
        fmi3Boolean event = fmi3True, stop = fmi3True, early = fmi3True;
        if (do_step(c, k * h, h, fmi3True, &event, &stop, &early, &last) > fmi3Warning)
            return 7;
        if (event || stop || early)
            return 9;
    }
    if (get_float(c, &out_vr, 1, &out_value, 1) > fmi3Warning || get_float(c, &time_vr, 1, &time_s, 1) > fmi3Warning)
        return 8;
    if (!do_free || *do_free != '0') {
        terminate(c);
        free_instance(c);
    }
    printf("%.17g %.17g %.6f %.17g %.17g\n", out_value, before, load_s, last, time_s);
    return 0;
}
