/* Binding the FMU runtime to a Python interpreter (see runtime.h).
 *
 * The library has no link-time dependency on any libpython and includes no Python header: every
 * C-API function is looked up with dlsym, and only functions and the embedding API's global flags
 * (never macros or struct layouts) are used, so one binary serves Python 3.11, 3.12 and 3.13. If an
 * interpreter already runs in the process (any Python host) it is used: never a second libpython.
 * Otherwise one is chosen in this order:
 *   1. $FCHEV_FMU_PYTHON (a Python executable or a venv folder): the user's choice;
 *   2. the interpreter the FMU carries (the building CPython's libpython beside this library in
 *      binaries/<platform>/, its standard library in resources/python: see
 *      orchestrator/exchange/interpreter.py), started isolated with resources/python as its home;
 *   3. python3 on PATH (a machine whose C library is older than the carried interpreter needs).
 * A Python on the machine (1, 3) is asked in a child process for its version and its shared
 * libpython; one that passes is loaded RTLD_GLOBAL and started with its own executable as program
 * name, so that it finds its own prefix, standard library and site-packages (a venv's included)
 * without PYTHONHOME or PYTHONPATH. The FMUs' Python needs nothing beyond the standard library.
 * An interpreter this library started is never finalised, and nothing runs at process exit.
 *
 * The Python half (runtime_helper.py, embedded at build as a string) loads the slave class, keeps
 * sys.path bounded and turns exceptions into messages. */
#define _GNU_SOURCE
#include <dirent.h>
#include <dlfcn.h>
#include <fcntl.h>
#include <link.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <wchar.h>

#include "runtime.h"
/* FCHEV_HELPER_SOURCE: runtime_helper.py as a C string, and FCHEV_HELPER_MODULE, the module's name with
 * a hash of that source, written by the build: runtimes of different builds loaded into one process
 * (FMUs of two releases side by side) each run their own helper */
#include "runtime_helper.h"

#define MIN_PY_MINOR 11

PythonApi py;
static pthread_mutex_t bind_lock = PTHREAD_MUTEX_INITIALIZER;

/* ---- binding to an interpreter --------------------------------------------------------------- */
/* The C-API functions every call into a running interpreter uses; `why` names a missing one. */
static int resolve(void *handle, char *why, size_t n)
{
#define SYM(name)                                                                                             \
    do {                                                                                                      \
        *(void **)&py.name = dlsym(handle, #name);                                                            \
        if (!py.name) {                                                                                       \
            snprintf(why, n, "the Python C-API function " #name " is missing from the interpreter");          \
            return 0;                                                                                         \
        }                                                                                                     \
    } while (0)
    SYM(Py_IsInitialized);
    SYM(Py_GetVersion);
    SYM(PyGILState_Ensure);
    SYM(PyGILState_Release);
    SYM(Py_IncRef);
    SYM(Py_DecRef);
    SYM(PyImport_AddModule);
    SYM(PyImport_ExecCodeModule);
    SYM(Py_CompileString);
    SYM(PyObject_GetAttrString);
    SYM(PyObject_HasAttrString);
    SYM(PyObject_Vectorcall);
    SYM(PyObject_IsTrue);
    SYM(PyUnicode_FromString);
    SYM(PyUnicode_AsUTF8);
    SYM(PyFloat_FromDouble);
    SYM(PyFloat_AsDouble);
    SYM(PyLong_FromLong);
    SYM(PyLong_FromUnsignedLong);
    SYM(PyLong_AsLong);
    SYM(PyBool_FromLong);
    SYM(PyTuple_New);
    SYM(PyTuple_SetItem);
    SYM(PyList_New);
    SYM(PyList_SetItem);
    SYM(PySequence_GetItem);
    SYM(PySequence_Size);
    SYM(PyList_Size);
    SYM(PyErr_Occurred);
    SYM(PyErr_Fetch);
    SYM(PyErr_NormalizeException);
    SYM(PyErr_Clear);
    SYM(PyBytes_FromStringAndSize);
    SYM(PyBytes_AsStringAndSize);
    py.None = dlsym(handle, "_Py_NoneStruct");
    if (!py.None) {
        snprintf(why, n, "the interpreter has no _Py_NoneStruct");
        return 0;
    }
    return 1;
}

/* The functions only starting an interpreter needs (an interpreter already in the process, the
 * host's own, is used without them: a Python that has dropped one of them still serves). */
static int resolve_start(void *handle, char *why, size_t n)
{
    SYM(Py_InitializeEx);
    SYM(Py_SetProgramName);
    SYM(Py_SetPythonHome);
    SYM(Py_DecodeLocale);
    SYM(PyEval_SaveThread);
    return 1;
#undef SYM
}

static int find_loaded_libpython(struct dl_phdr_info *info, size_t size, void *data)
{
    (void)size;
    const char *base = strrchr(info->dlpi_name, '/');
    base = base ? base + 1 : info->dlpi_name;
    if (strncmp(base, "libpython3.", 11) == 0) {
        snprintf(data, 4096, "%s", info->dlpi_name);
        return 1;
    }
    return 0;
}

/* The interpreter already in the process: the host's own (a Python host), or one that another FMU
 * of this project started. Sets *handle for dlsym (RTLD_DEFAULT is a null pointer). */
static int interpreter_in_process(void **handle)
{
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        *handle = RTLD_DEFAULT;
        return 1;
    }
    char path[4096] = "";
    dl_iterate_phdr(find_loaded_libpython, path); /* a libpython loaded RTLD_LOCAL */
    if (path[0])
        *handle = dlopen(path, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL);
    return path[0] && *handle;
}

typedef struct {
    int major, minor;
    char version[32];
    char executable[4096];
    char libpython[4096];
} Probe;

static const char PROBE[] =
    "import sys, os, sysconfig\n"
    "v = sys.version_info\n"
    "print(v[0], v[1], '%d.%d.%d' % v[:3])\n"
    "print(sys.executable)\n"
    "shared = sysconfig.get_config_var('Py_ENABLE_SHARED')\n"
    "lib = sysconfig.get_config_var('INSTSONAME') or sysconfig.get_config_var('LDLIBRARY') or ''\n"
    "print(os.path.join(sysconfig.get_config_var('LIBDIR') or '', lib) if shared and lib else '')\n";

static int read_line(FILE *f, char *buf, size_t n)
{
    if (!fgets(buf, (int)n, f))
        return 0;
    buf[strcspn(buf, "\n")] = 0;
    return 1;
}

static int probe_python(const char *exe, Probe *p, char *why, size_t n)
{
    memset(p, 0, sizeof *p);
    if (access(exe, X_OK) != 0) {
        snprintf(why, n, "%s: not an executable file", exe);
        return 0;
    }
    char script[sizeof PROBE + 64];
    snprintf(script, sizeof script, "%s", PROBE);
    /* run the candidate without a shell: argv, stdout through a pipe */
    int fd[2];
    if (pipe(fd) != 0) {
        snprintf(why, n, "%s: cannot create a pipe", exe);
        return 0;
    }
    pid_t pid = fork();
    if (pid == 0) {
        dup2(fd[1], 1);
        close(fd[0]);
        close(fd[1]);
        int null = open("/dev/null", 1);
        if (null >= 0)
            dup2(null, 2);
        execl(exe, exe, "-c", script, (char *)NULL);
        _exit(127);
    }
    close(fd[1]);
    if (pid < 0) {
        close(fd[0]);
        snprintf(why, n, "%s: cannot start it", exe);
        return 0;
    }
    FILE *f = fdopen(fd[0], "r");
    char first[256] = "";
    int ok = f && read_line(f, first, sizeof first) && read_line(f, p->executable, sizeof p->executable) &&
             read_line(f, p->libpython, sizeof p->libpython);
    if (f)
        fclose(f);
    else
        close(fd[0]);
    int status = 0;
    waitpid(pid, &status, 0);
    if (!ok || sscanf(first, "%d %d %31s", &p->major, &p->minor, p->version) != 3) {
        snprintf(why, n, "%s: did not answer as a Python interpreter", exe);
        return 0;
    }
    if (p->major != 3 || p->minor < MIN_PY_MINOR) {
        snprintf(why, n, "%s is Python %s; the FMU needs Python 3.%d or newer", exe, p->version, MIN_PY_MINOR);
        return 0;
    }
    if (!p->libpython[0] || access(p->libpython, R_OK) != 0) {
        snprintf(why, n, "%s (Python %s) has no shared libpython (%s) to load into this process: use an "
                 "interpreter built with --enable-shared (pyenv: PYTHON_CONFIGURE_OPTS=--enable-shared)",
                 exe, p->version, p->libpython[0] ? p->libpython : "Py_ENABLE_SHARED is off");
        return 0;
    }
    return 1;
}

static void python3_on_path(char *out, size_t n)
{
    out[0] = 0;
    const char *path = getenv("PATH");
    if (!path)
        return;
    char *copy = strdup(path), *save = NULL;
    for (char *dir = strtok_r(copy, ":", &save); dir; dir = strtok_r(NULL, ":", &save)) {
        char exe[4096];
        snprintf(exe, sizeof exe, "%s/python3", *dir ? dir : ".");
        if (access(exe, X_OK) == 0) {
            snprintf(out, n, "%s", exe);
            break;
        }
    }
    free(copy);
}

static int start_interpreter(const Probe *p, char *why, size_t n)
{
    void *lib = dlopen(p->libpython, RTLD_NOW | RTLD_GLOBAL);
    if (!lib) {
        snprintf(why, n, "cannot load %s: %s", p->libpython, dlerror());
        return 0;
    }
    if (!resolve(lib, why, n))
        return 0;
    if (!py.Py_IsInitialized()) {
        if (!resolve_start(lib, why, n))
            return 0;
        /* UTF-8 mode whatever the host's locale (a C host often runs under C/POSIX, where Python
         * embedded with Py_InitializeEx decodes file names as ASCII): the resources path and every
         * file name the FMU reads are UTF-8 on Linux. Py_UTF8Mode is the embedding API's switch
         * (read at the interpreter's start; still exported by 3.12 and 3.13). */
        int *utf8_mode = (int *)dlsym(lib, "Py_UTF8Mode");
        if (utf8_mode && *utf8_mode == 0)
            *utf8_mode = 1;
        /* the program name is the interpreter's own executable: Python derives its prefix, and a
         * venv's pyvenv.cfg, from it. The string must live as long as the interpreter. */
        wchar_t *program = py.Py_DecodeLocale(p->executable, NULL);
        if (program)
            py.Py_SetProgramName(program);
        py.Py_InitializeEx(0); /* no signal handlers: the host owns them */
        if (!py.Py_IsInitialized()) {
            snprintf(why, n, "%s did not initialise", p->libpython);
            return 0;
        }
        py.PyEval_SaveThread(); /* release the GIL; every call takes it with PyGILState_Ensure */
        py.owned = 1;
    }
    snprintf(py.executable, sizeof py.executable, "%s", p->executable);
    snprintf(py.version, sizeof py.version, "%s", p->version);
    return 1;
}

static int load_helper(char *why, size_t n);

/* The interpreter the FMU carries: a libpython3.* beside this library (binaries/<platform>/). */
static void carried_library(char *out, size_t n)
{
    out[0] = 0;
    Dl_info info;
    if (!dladdr((void *)bind_python, &info) || !info.dli_fname)
        return;
    char dir[4096];
    snprintf(dir, sizeof dir, "%s", info.dli_fname);
    char *slash = strrchr(dir, '/');
    if (!slash)
        return;
    *slash = 0;
    DIR *d = opendir(dir);
    if (!d)
        return;
    for (struct dirent *e; (e = readdir(d));)
        if (strncmp(e->d_name, "libpython3.", 11) == 0 && strstr(e->d_name, ".so")) {
            snprintf(out, n, "%s/%s", dir, e->d_name);
            break;
        }
    closedir(d);
}

static void set_flag(void *lib, const char *name)
{
    int *flag = (int *)dlsym(lib, name);
    if (flag)
        *flag = 1;
}

/* Start the carried interpreter: its home is resources/python (lib/python3X.zip, lib-dynload), and
 * it runs isolated: no site, no user site, no PYTHON* variables of the host's environment, UTF-8
 * mode, no bytecode written into the FMU's folder. */
static int start_carried(const char *library, const char *resources, char *why, size_t n)
{
    char home[4096];
    struct stat st;
    snprintf(home, sizeof home, "%s/python", resources);
    if (stat(home, &st) != 0 || !S_ISDIR(st.st_mode)) {
        snprintf(why, n, "the FMU carries %s but not its standard library (%s is missing)", library, home);
        return 0;
    }
    void *lib = dlopen(library, RTLD_NOW | RTLD_GLOBAL);
    if (!lib) {
        snprintf(why, n, "the interpreter this FMU carries cannot be loaded on this machine (%s; it needs x86-64 "
                 "Linux with the glibc that resources/fmu_runtime.txt names): %s", library, dlerror());
        return 0;
    }
    if (!resolve(lib, why, n) || !resolve_start(lib, why, n))
        return 0;
    if (py.Py_IsInitialized()) {
        snprintf(why, n, "the interpreter this FMU carries is already initialised by another library");
        return 0;
    }
    set_flag(lib, "Py_IsolatedFlag");
    set_flag(lib, "Py_NoSiteFlag");
    set_flag(lib, "Py_IgnoreEnvironmentFlag");
    set_flag(lib, "Py_NoUserSiteDirectory");
    set_flag(lib, "Py_DontWriteBytecodeFlag");
    set_flag(lib, "Py_UTF8Mode");
    /* both strings must live as long as the interpreter */
    wchar_t *whome = py.Py_DecodeLocale(home, NULL);
    char program[4200];
    snprintf(program, sizeof program, "%s/bin/python3", home);
    wchar_t *wprogram = py.Py_DecodeLocale(program, NULL);
    if (!whome || !wprogram) {
        snprintf(why, n, "the FMU's path %s cannot be decoded", home);
        return 0;
    }
    py.Py_SetPythonHome(whome);
    py.Py_SetProgramName(wprogram);
    py.Py_InitializeEx(0); /* no signal handlers: the host owns them */
    if (!py.Py_IsInitialized()) {
        snprintf(why, n, "the interpreter this FMU carries (%s) did not initialise", library);
        return 0;
    }
    py.PyEval_SaveThread();
    py.owned = 1;
    snprintf(py.executable, sizeof py.executable, "%s (carried by the FMU)", library);
    const char *version = py.Py_GetVersion();
    snprintf(py.version, sizeof py.version, "%.*s", (int)strcspn(version, " "), version);
    return 1;
}

/* A Python on the machine: asked for its version and library, then started. */
static int start_machine_python(const char *exe, char *why, size_t n)
{
    Probe p;
    return probe_python(exe, &p, why, n) && start_interpreter(&p, why, n);
}

static void append(char *tried, size_t size, const char *reason)
{
    size_t used = strlen(tried);
    snprintf(tried + used, size - used, "%s%s", used ? "; " : "", reason);
}


/* Bind this library to an interpreter once; `why` explains a failure. */
/* A lock every copy of this runtime in the process takes while it binds, whichever FMU binary it is
 * (an FMI 2.0 and an FMI 3.0 FMU, two FMUs, two releases: each is its own library with its own
 * bind_lock), so that two of them instantiated at once never both start an interpreter. It is an
 * flock on one file per user: $XDG_RUNTIME_DIR/fchev-fmu-python.lock, else
 * /tmp/fchev-fmu-python-<uid>.lock, opened without following a link and used only when it is a
 * regular file of this user's (else -1: only this library's own lock is held). flock excludes each
 * open of the file, in this process as in others, and is released if the process dies. */
static int process_lock(void)
{
    char path[4096];
    const char *runtime_dir = getenv("XDG_RUNTIME_DIR");
    struct stat st;
    if (runtime_dir && *runtime_dir && stat(runtime_dir, &st) == 0 && S_ISDIR(st.st_mode) && st.st_uid == geteuid())
        snprintf(path, sizeof path, "%s/fchev-fmu-python.lock", runtime_dir);
    else
        snprintf(path, sizeof path, "/tmp/fchev-fmu-python-%u.lock", (unsigned)geteuid());
    int fd = open(path, O_RDWR | O_CREAT | O_NOFOLLOW | O_CLOEXEC, 0600);
    if (fd < 0)
        return -1;
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode) || st.st_uid != geteuid() || flock(fd, LOCK_EX) != 0) {
        close(fd);
        return -1;
    }
    return fd;
}

static void process_unlock(int fd)
{
    if (fd >= 0) {
        flock(fd, LOCK_UN);
        close(fd);
    }
}

int bind_python(const char *resources, char *why, size_t n)
{
    pthread_mutex_lock(&bind_lock);
    if (py.bound) {
        pthread_mutex_unlock(&bind_lock);
        return 1;
    }
    int process = process_lock();
    int ok = 0;
    void *handle = NULL;
    int in_process = interpreter_in_process(&handle);
    if (in_process) {
        /* a Python is in this process: use it or fail, never load a second one beside it */
        const char *(*get_version)(void) = (const char *(*)(void))dlsym(handle, "Py_GetVersion");
        const char *version = get_version ? get_version() : "unknown";
        int major = 0, minor = 0;
        sscanf(version, "%d.%d", &major, &minor);
        snprintf(py.version, sizeof py.version, "%.*s", (int)strcspn(version, " "), version);
        if (major != 3 || minor < MIN_PY_MINOR)
            snprintf(why, n, "this process runs Python %s; the FMU needs Python 3.%d or newer (run it in a "
                     "newer Python host)", py.version, MIN_PY_MINOR);
        else if (!resolve(handle, why, n))
            ; /* `why` names the missing function */
        else if (!py.Py_IsInitialized())
            snprintf(why, n, "a libpython %s is loaded in this process but not initialised; the FMU uses the "
                     "interpreter of its host and will not start a second one", py.version);
        else
            ok = 1;
    } else {
        char tried[8192] = "", chosen[4096] = "", carried[4096] = "", on_path[4096] = "", reason[2048];
        const char *env = getenv("FCHEV_FMU_PYTHON");
        if (env && *env) {
            struct stat st;
            if (stat(env, &st) == 0 && S_ISDIR(st.st_mode))
                snprintf(chosen, sizeof chosen, "%s/bin/python3", env);
            else
                snprintf(chosen, sizeof chosen, "%s", env);
        }
        carried_library(carried, sizeof carried);
        python3_on_path(on_path, sizeof on_path);
        if (chosen[0] && !(ok = start_machine_python(chosen, reason, sizeof reason))) {
            append(tried, sizeof tried, reason);
            /* the user's own choice, passed over: said when the FMU starts */
            snprintf(py.skipped, sizeof py.skipped, "FCHEV_FMU_PYTHON=%s: %s", env, reason);
        }
        if (!ok && carried[0] && !(ok = start_carried(carried, resources, reason, sizeof reason)))
            append(tried, sizeof tried, reason);
        if (!ok && on_path[0] && !(ok = start_machine_python(on_path, reason, sizeof reason)))
            append(tried, sizeof tried, reason);
        if (!ok)
            py.skipped[0] = '\0';
        if (!ok)
            snprintf(why, n, "no usable Python found (tried in order: $FCHEV_FMU_PYTHON, the interpreter this FMU "
                     "carries, python3 on PATH): %s", tried[0] ? tried : "none of them is set or exists");
    }
    if (ok)
        ok = load_helper(why, n);
    py.bound = ok;
    process_unlock(process);
    pthread_mutex_unlock(&bind_lock);
    return ok;
}

/* ---- Python helpers ------------------------------------------------------------------------ */
PyObject *call(PyObject *f, PyObject *const *args, size_t nargs)
{
    return py.PyObject_Vectorcall(f, args, nargs, NULL);
}

int exception_message(char *out, size_t n)
{
    PyObject *type = NULL, *value = NULL, *tb = NULL;
    py.PyErr_Fetch(&type, &value, &tb);
    py.PyErr_NormalizeException(&type, &value, &tb);
    int status = RT_FATAL;
    snprintf(out, n, "unknown Python error");
    PyObject *describe = py.helper ? py.PyObject_GetAttrString(py.helper, "describe") : NULL;
    if (describe && value) {
        PyObject *args[2] = {value, tb ? tb : py.None};
        PyObject *r = call(describe, args, 2);
        if (r) {
            PyObject *code = py.PySequence_GetItem(r, 0), *text = py.PySequence_GetItem(r, 1);
            if (code && text) {
                status = (int)py.PyLong_AsLong(code);
                const char *s = py.PyUnicode_AsUTF8(text);
                if (s)
                    snprintf(out, n, "%s", s);
            }
            if (code)
                py.Py_DecRef(code);
            if (text)
                py.Py_DecRef(text);
            py.Py_DecRef(r);
        }
    }
    if (py.PyErr_Occurred())
        py.PyErr_Clear();
    if (describe)
        py.Py_DecRef(describe);
    if (type)
        py.Py_DecRef(type);
    if (value)
        py.Py_DecRef(value);
    if (tb)
        py.Py_DecRef(tb);
    return status;
}

static int load_helper(char *why, size_t n)
{
    PyGILState_STATE g = py.PyGILState_Ensure();
    PyObject *module = py.PyImport_AddModule(FCHEV_HELPER_MODULE); /* borrowed */
    int ok = 0;
    if (module && py.PyObject_HasAttrString(module, "create_slave")) {
        py.helper = module;
        py.Py_IncRef(module);
        ok = 1;
    } else {
        PyObject *code = py.Py_CompileString(FCHEV_HELPER_SOURCE, "runtime_helper.py", 257 /* Py_file_input */);
        PyObject *m = code ? py.PyImport_ExecCodeModule(FCHEV_HELPER_MODULE, code) : NULL;
        if (code)
            py.Py_DecRef(code);
        if (m) {
            py.helper = m;
            ok = 1;
        } else {
            char text[2048];
            exception_message(text, sizeof text);
            snprintf(why, n, "the runtime's Python helper failed to load: %s", text);
        }
    }
    py.PyGILState_Release(g);
    return ok;
}

void drop(PyObject **p)
{
    if (*p) {
        py.Py_DecRef(*p);
        *p = NULL;
    }
}
