/* An LD_PRELOAD shim for the tests: it hands out, for Py_InitializeEx, a wrapper that waits half a
 * second before starting the interpreter and counts how many callers were inside at once, so a
 * race between two runtimes starting an interpreter at the same time cannot go unseen. At exit it
 * prints "Py_InitializeEx calls=N most_at_once=M" to stderr.
 *
 *   gcc -shared -fPIC -o slow_python_start.so slow_python_start.c -ldl */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

static void (*real_initialize)(int);
static int inside, most, calls;

static void slow_initialize(int install_signal_handlers)
{
    int now = __atomic_add_fetch(&inside, 1, __ATOMIC_SEQ_CST);
    __atomic_add_fetch(&calls, 1, __ATOMIC_SEQ_CST);
    for (int seen = most; now > seen && !__atomic_compare_exchange_n(&most, &seen, now, 0, __ATOMIC_SEQ_CST,
                                                                      __ATOMIC_SEQ_CST);)
        ;
    usleep(500000);
    real_initialize(install_signal_handlers);
    __atomic_sub_fetch(&inside, 1, __ATOMIC_SEQ_CST);
}

void *dlsym(void *handle, const char *name)
{
    static void *(*real_dlsym)(void *, const char *);
    if (!real_dlsym)
        real_dlsym = (void *(*)(void *, const char *))dlvsym(RTLD_NEXT, "dlsym", "GLIBC_2.34");
    if (!real_dlsym)
        real_dlsym = (void *(*)(void *, const char *))dlvsym(RTLD_NEXT, "dlsym", "GLIBC_2.2.5");
    void *found = real_dlsym(handle, name);
    if (found && strcmp(name, "Py_InitializeEx") == 0) {
        real_initialize = (void (*)(int))found;
        return (void *)slow_initialize;
    }
    return found;
}

__attribute__((destructor)) static void report(void)
{
    fprintf(stderr, "Py_InitializeEx calls=%d most_at_once=%d\n", calls, most);
}
