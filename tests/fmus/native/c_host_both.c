/* A C host that instantiates an FMI 2.0 FMU and an FMI 3.0 FMU at the same moment from two threads,
 * each through its own library (two runtime binaries in one process, neither with a Python yet),
 * then steps each and prints its output: one interpreter must serve both.
 *
 *   c_host_both LIB2 GUID RESOURCE_URI LIB3 TOKEN RESOURCE_PATH OUTPUT_VR2 OUTPUT_VR3 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "host_util.h"

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

static char **args;
static pthread_barrier_t start;
static double result[2];
static int failed[2];

static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                 fmi2String message, ...)
{
    (void)env, (void)category;
    fprintf(stderr, "[fmi2 %s status %d] %s\n", name, (int)status, message);
}

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env, (void)category;
    fprintf(stderr, "[fmi3 status %d] %s\n", (int)status, message);
}

static void *run2(void *unused)
{
    (void)unused;
    void *lib = dlopen(args[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        failed[0] = 1;
        return NULL;
    }
    fmi2InstantiateTYPE *instantiate = load(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = load(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = load(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave = load(lib, "fmi2ExitInitializationMode");
    fmi2DoStepTYPE *step = load(lib, "fmi2DoStep");
    fmi2GetRealTYPE *get = load(lib, "fmi2GetReal");
    fmi2CallbackFunctions callbacks = {logger2, calloc, free, NULL, NULL};
    pthread_barrier_wait(&start);
    fmi2Component c = instantiate("two", fmi2CoSimulation, args[2], args[3], &callbacks, fmi2False, fmi2False);
    fmi2ValueReference vr = (fmi2ValueReference)atoi(args[7]);
    failed[0] = !c || setup(c, fmi2False, 0, 0, fmi2False, 0) > fmi2Warning || enter(c) > fmi2Warning ||
                leave(c) > fmi2Warning || step(c, 0.0, 0.1, fmi2True) > fmi2Warning || get(c, &vr, 1, &result[0]) > fmi2Warning;
    return NULL;
}

static void *run3(void *unused)
{
    (void)unused;
    void *lib = dlopen(args[4], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        failed[1] = 1;
        return NULL;
    }
    fmi3InstantiateCoSimulationTYPE *instantiate = load(lib, "fmi3InstantiateCoSimulation");
    fmi3EnterInitializationModeTYPE *enter = load(lib, "fmi3EnterInitializationMode");
    fmi3ExitInitializationModeTYPE *leave = load(lib, "fmi3ExitInitializationMode");
    fmi3DoStepTYPE *step = load(lib, "fmi3DoStep");
    fmi3GetFloat64TYPE *get = load(lib, "fmi3GetFloat64");
    pthread_barrier_wait(&start);
    fmi3Instance c = instantiate("three", args[5], args[6], fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0, NULL,
                                 logger3, NULL);
    fmi3ValueReference vr = (fmi3ValueReference)atoi(args[8]);
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    failed[1] = !c || enter(c, fmi3False, 0, 0, fmi3False, 0) > fmi3Warning || leave(c) > fmi3Warning ||
                step(c, 0.0, 0.1, fmi3True, &event, &terminate, &early, &last) > fmi3Warning ||
                get(c, &vr, 1, &result[1], 1) > fmi3Warning;
    return NULL;
}

int main(int argc, char **argv)
{
    if (argc != 9) {
        fprintf(stderr, "usage: c_host_both LIB2 GUID RESOURCE_URI LIB3 TOKEN RESOURCE_PATH OUTPUT_VR2 OUTPUT_VR3\n");
        return 2;
    }
    args = argv;
    pthread_barrier_init(&start, NULL, 2);
    pthread_t a, b;
    pthread_create(&a, NULL, run2, NULL);
    pthread_create(&b, NULL, run3, NULL);
    pthread_join(a, NULL);
    pthread_join(b, NULL);
    FILE *maps = fopen("/proc/self/maps", "r");
    char line[4096], last_lib[4096] = "";
    int libpythons = 0;
    while (maps && fgets(line, sizeof line, maps)) {
        char *lib = strstr(line, "libpython3");
        if (lib && strcmp(lib, last_lib) != 0) {
            snprintf(last_lib, sizeof last_lib, "%s", lib);
            libpythons++;
        }
    }
    if (maps)
        fclose(maps);
    printf("%d %d %.17g %.17g %d\n", failed[0], failed[1], result[0], result[1], libpythons);
    return failed[0] || failed[1];
}
