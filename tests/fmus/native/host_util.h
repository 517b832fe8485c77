/* What the tests' C hosts (c_host.c for FMI 2.0, c_host3.c for FMI 3.0) share: a symbol of the
 * FMU's library or exit 3, and a monotonic clock in seconds. */
#ifndef HOST_UTIL_H
#define HOST_UTIL_H
#include <dlfcn.h>
#include <stdio.h>
#include <time.h>
#include <unistd.h>

static void *load(void *lib, const char *name)
{
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "missing %s\n", name);
        _exit(3);
    }
    return f;
}

__attribute__((unused)) static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}
#endif
