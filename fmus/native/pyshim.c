/* Makes a pythonfmu FMU loadable by hosts that are not Python.
 *
 * pythonfmu's export library uses the Python C API but does not link libpython: in a Python host
 * the interpreter's symbols are already there, in a C host dlopen fails ("undefined symbol:
 * _Py_NoneStruct"). This shim is linked against libpython (with an rpath to the interpreter's
 * library folder) and the FMU's library is given a dependency on it, so loading the FMU loads
 * libpython. Its constructor then re-opens libpython with RTLD_GLOBAL (RTLD_NOLOAD: only promote
 * the copy already mapped), because C extensions such as numpy's resolve the API through the
 * global scope even when the host opened the FMU with RTLD_LOCAL. */
#define _GNU_SOURCE
#include <dlfcn.h>

#ifndef FCHEV_LIBPYTHON
#error "FCHEV_LIBPYTHON must name the libpython soname"
#endif

__attribute__((constructor)) static void fchev_promote_libpython(void)
{
    dlopen(FCHEV_LIBPYTHON, RTLD_NOW | RTLD_GLOBAL | RTLD_NOLOAD);
}
