/* The FMI 2.0 co-simulation runtime of this project's Python FMUs.
 *
 * Every FMU's binaries/linux64/<model>.so is this library. It implements the FMI 2.0 co-simulation
 * functions over pythonfmu's Python slave API (an Fmi2Slave subclass in resources/, named by
 * resources/slavemodule.txt), which stays the way the FMUs are written. What it owns:
 *
 *  - Binding to Python at instantiation, not at build. The library has no link-time dependency on
 *    any libpython and includes no Python header: every C-API function is looked up with dlsym, and
 *    only functions (never macros or struct layouts) are used, so one binary serves Python 3.11, 3.12
 *    and 3.13. If an interpreter already runs in the process (any Python host) it is used: never a
 *    second libpython. Otherwise one is chosen in this order: $FCHEV_FMU_PYTHON (a Python executable
 *    or a venv folder), the interpreter recorded at build (resources/fmu_runtime.txt), python3 on
 *    PATH. Each candidate is asked (in a child process) for its version, its shared libpython and
 *    whether numpy and scipy are importable; the first that passes is loaded RTLD_GLOBAL and started
 *    with its own executable as program name, so that it finds its own prefix, standard library and
 *    site-packages (a venv's included) without PYTHONHOME or PYTHONPATH.
 *  - Lifetime. An interpreter this library started is never finalised, and nothing runs at process
 *    exit: no static object with a destructor, no atexit handler. An instance's memory is kept after
 *    fmi2FreeInstance as a marked tombstone, so a second free or a call on a freed or failed instance
 *    is answered with fmi2Error instead of touching freed memory.
 *  - Errors. Every failure goes to the host's logger whatever loggingOn says (loggingOn only gates
 *    messages of status OK). A Python exception in the model is fmi2Error (the instance is intact
 *    and can be restored from a saved state, reset or freed); fmi2Fatal is kept for a broken
 *    interpreter (MemoryError, SystemError) and failures of this runtime itself.
 *  - The FMI contract. Calls out of order, a step that is not finite and positive, a communication
 *    point that is not the FMU's time, and an FMU state of another FMU are refused with fmi2Error.
 *
 * The Python half (fmi2_helper.py, embedded at build as a string) loads the slave class, keeps
 * sys.path bounded and turns exceptions into messages. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <fcntl.h>
#include <link.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <wchar.h>

#include "fmi2Functions.h"
/* FCHEV_HELPER_SOURCE: fmi2_helper.py as a C string, and FCHEV_HELPER_MODULE, the module's name with
 * a hash of that source, written by the build: runtimes of different builds loaded into one process
 * (FMUs of two releases side by side) each run their own helper */
#include "fmi2_helper.h"

#define EXPORT __attribute__((visibility("default")))
#define MIN_PY_MINOR 11
#define INSTANCE_LIVE 0x46434845u  /* "FCHE" */
#define INSTANCE_FREED 0x44454144u /* "DEAD" */
#define STATE_MAGIC 0x53544154u    /* "STAT" */
#define SERIAL_MAGIC "FCHEVST1"
#define VR_CACHE_SLOTS 4
#define VR_CACHE_MAX 64

/* ---- the C API, looked up at run time ------------------------------------------------------ */
typedef struct _object PyObject;
typedef int PyGILState_STATE;

static struct {
    int bound;
    int owned; /* this library started the interpreter */
    char version[32];
    char executable[4096];
    int (*Py_IsInitialized)(void);
    const char *(*Py_GetVersion)(void);
    void (*Py_InitializeEx)(int);
    void (*Py_SetProgramName)(const wchar_t *);
    wchar_t *(*Py_DecodeLocale)(const char *, size_t *);
    void *(*PyEval_SaveThread)(void);
    PyGILState_STATE (*PyGILState_Ensure)(void);
    void (*PyGILState_Release)(PyGILState_STATE);
    void (*Py_IncRef)(PyObject *);
    void (*Py_DecRef)(PyObject *);
    PyObject *(*PyImport_AddModule)(const char *);
    PyObject *(*PyImport_ExecCodeModule)(const char *, PyObject *);
    PyObject *(*Py_CompileString)(const char *, const char *, int);
    PyObject *(*PyObject_GetAttrString)(PyObject *, const char *);
    int (*PyObject_HasAttrString)(PyObject *, const char *);
    PyObject *(*PyObject_Vectorcall)(PyObject *, PyObject *const *, size_t, PyObject *);
    int (*PyObject_IsTrue)(PyObject *);
    PyObject *(*PyUnicode_FromString)(const char *);
    const char *(*PyUnicode_AsUTF8)(PyObject *);
    PyObject *(*PyFloat_FromDouble)(double);
    double (*PyFloat_AsDouble)(PyObject *);
    PyObject *(*PyLong_FromLong)(long);
    PyObject *(*PyLong_FromUnsignedLong)(unsigned long);
    long (*PyLong_AsLong)(PyObject *);
    PyObject *(*PyBool_FromLong)(long);
    PyObject *(*PyTuple_New)(ssize_t);
    int (*PyTuple_SetItem)(PyObject *, ssize_t, PyObject *);
    PyObject *(*PyList_New)(ssize_t);
    int (*PyList_SetItem)(PyObject *, ssize_t, PyObject *);
    PyObject *(*PySequence_GetItem)(PyObject *, ssize_t);
    ssize_t (*PySequence_Size)(PyObject *);
    ssize_t (*PyList_Size)(PyObject *);
    PyObject *(*PyErr_Occurred)(void);
    void (*PyErr_Fetch)(PyObject **, PyObject **, PyObject **);
    void (*PyErr_NormalizeException)(PyObject **, PyObject **, PyObject **);
    void (*PyErr_Clear)(void);
    PyObject *(*PyBytes_FromStringAndSize)(const char *, ssize_t);
    int (*PyBytes_AsStringAndSize)(PyObject *, char **, ssize_t *);
    PyObject *None;
    PyObject *helper; /* the fmi2_helper module */
} py;

static pthread_mutex_t bind_lock = PTHREAD_MUTEX_INITIALIZER;

/* ---- instances ------------------------------------------------------------------------------ */
enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR, ST_FATAL };
static const char *STATE_NAMES[] = {"instantiated", "initialization mode", "step mode", "terminated",
                                    "error", "fatal"};

typedef struct {
    size_t n;
    fmi2ValueReference vr[VR_CACHE_MAX];
    PyObject *tuple;
} VrCache;

/* The Real inputs and outputs this runtime holds in C while the instance is in step mode, so that a
 * host's fmi2SetReal and fmi2GetReal do not each enter Python. Inputs set are kept until the slave
 * next runs (fmi2DoStep, a read of an output that follows them, any other call into the slave) and
 * are then handed over in one call; outputs are read from the slave in one call and served until a
 * step or a set input makes them stale. Which output follows the inputs within a step is what the
 * model description's ModelStructure declares (fmi2_helper.real_io), so a read after a set sees the
 * new input exactly where the FMU says it does. */
typedef struct {
    int ready; /* the layout was read (at fmi2ExitInitializationMode) */
    size_t n_in, n_out;
    fmi2ValueReference *in_vr, *out_vr, *flush_vr;
    double *in_val, *out_val;
    unsigned char *in_set;  /* input k was set since the slave last saw it */
    unsigned char *follows; /* output k follows the inputs within a step */
    int32_t *role;          /* by value reference: k + 1 for input k, -(k + 1) for output k, 0 neither */
    size_t n_role;
    int pending;       /* some input was set since the slave last saw it */
    int outputs_valid; /* out_val holds the slave's outputs that do not follow the inputs */
    int follows_valid; /* ... and the ones that do */
    PyObject *out_refs;
} Held;

typedef struct {
    uint32_t magic;
    int state;
    int logging_on;
    int visible;
    char *name;
    char *guid;
    char *resources;
    fmi2CallbackFunctions cb;
    PyObject *slave;
    PyObject *m_do_step, *m_get[4], *m_set[4]; /* Real, Integer, Boolean, String */
    PyObject *log_queue;
    VrCache cache[2][VR_CACHE_SLOTS]; /* [get, set] */
    int cache_next[2];
    Held held;
    double time;
    double stop_time;
    int stop_defined;
    double start_time;
    double tolerance;
    int tolerance_defined;
    char **strings; /* fmi2GetString results, valid until the next call */
    size_t n_strings;
} Instance;

typedef struct {
    uint32_t magic;
    char *guid;
    PyObject *state;
} SavedState;

/* ---- logging ------------------------------------------------------------------------------- */
static void send_log(const fmi2CallbackFunctions *cb, const char *name, fmi2Status status,
                     const char *category, const char *text)
{
    if (!cb || !cb->logger) {
        fprintf(stderr, "%s [%s]: %s\n", name ? name : "FMU", category, text);
        return;
    }
    /* the logger's message is a printf format: escape '%' */
    size_t n = strlen(text), extra = 0;
    for (size_t k = 0; k < n; k++)
        extra += text[k] == '%';
    if (!extra) {
        cb->logger(cb->componentEnvironment, name ? name : "", status, category, text);
        return;
    }
    char *escaped = malloc(n + extra + 1);
    if (!escaped)
        return;
    char *p = escaped;
    for (size_t k = 0; k < n; k++) {
        *p++ = text[k];
        if (text[k] == '%')
            *p++ = '%';
    }
    *p = 0;
    cb->logger(cb->componentEnvironment, name ? name : "", status, category, escaped);
    free(escaped);
}

static const char *category_of(fmi2Status status)
{
    switch (status) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

__attribute__((format(printf, 3, 4))) static void logf_cb(const fmi2CallbackFunctions *cb, const char *name,
                                                          const char *fmt, ...)
{
    char text[8192];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    send_log(cb, name, fmi2Error, "logStatusError", text);
}

#define FAIL(inst, status, ...)                                                                               \
    do {                                                                                                      \
        logf_cb(&(inst)->cb, (inst)->name, __VA_ARGS__);                                                      \
        return (status);                                                                                      \
    } while (0)

/* ---- binding to an interpreter --------------------------------------------------------------- */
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
    SYM(Py_InitializeEx);
    SYM(Py_SetProgramName);
    SYM(Py_DecodeLocale);
    SYM(PyEval_SaveThread);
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
#undef SYM
    py.None = dlsym(handle, "_Py_NoneStruct");
    if (!py.None) {
        snprintf(why, n, "the interpreter has no _Py_NoneStruct");
        return 0;
    }
    return 1;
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
    char missing[256];
} Probe;

static const char PROBE[] =
    "import sys, os, sysconfig, importlib.util as u\n"
    "v = sys.version_info\n"
    "print(v[0], v[1], '%d.%d.%d' % v[:3])\n"
    "print(sys.executable)\n"
    "shared = sysconfig.get_config_var('Py_ENABLE_SHARED')\n"
    "lib = sysconfig.get_config_var('INSTSONAME') or sysconfig.get_config_var('LDLIBRARY') or ''\n"
    "print(os.path.join(sysconfig.get_config_var('LIBDIR') or '', lib) if shared and lib else '')\n"
    "print(' '.join(m for m in ('numpy', 'scipy') if u.find_spec(m) is None) or '-')\n";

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
    char first[256] = "", missing[256] = "";
    int ok = f && read_line(f, first, sizeof first) && read_line(f, p->executable, sizeof p->executable) &&
             read_line(f, p->libpython, sizeof p->libpython) && read_line(f, missing, sizeof missing);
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
    if (strcmp(missing, "-") != 0)
        snprintf(p->missing, sizeof p->missing, "%s", missing);
    if (p->major != 3 || p->minor < MIN_PY_MINOR) {
        snprintf(why, n, "%s is Python %s; the FMU needs Python 3.%d or newer", exe, p->version, MIN_PY_MINOR);
        return 0;
    }
    if (p->missing[0]) {
        snprintf(why, n, "%s is not importable by %s (Python %s): pip install numpy scipy for that interpreter, "
                 "or set FCHEV_FMU_PYTHON to a Python or venv that has them", p->missing, exe, p->version);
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

static void recorded_interpreter(const char *resources, char *out, size_t n)
{
    out[0] = 0;
    char path[4096];
    snprintf(path, sizeof path, "%s/fmu_runtime.txt", resources);
    FILE *f = fopen(path, "r");
    if (!f)
        return;
    char line[4096];
    while (read_line(f, line, sizeof line))
        if (strncmp(line, "built_with=", 11) == 0)
            snprintf(out, n, "%s", line + 11);
    fclose(f);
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

/* Bind this library to an interpreter once; `why` explains a failure. */
static int bind_python(const char *resources, char *why, size_t n)
{
    pthread_mutex_lock(&bind_lock);
    if (py.bound) {
        pthread_mutex_unlock(&bind_lock);
        return 1;
    }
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
        char tried[8192] = "";
        const char *env = getenv("FCHEV_FMU_PYTHON");
        char candidates[3][4096] = {"", "", ""};
        if (env && *env) {
            struct stat st;
            if (stat(env, &st) == 0 && S_ISDIR(st.st_mode))
                snprintf(candidates[0], 4096, "%s/bin/python3", env);
            else
                snprintf(candidates[0], 4096, "%s", env);
        }
        recorded_interpreter(resources, candidates[1], 4096);
        python3_on_path(candidates[2], 4096);
        for (int k = 0; k < 3 && !ok; k++) {
            if (!candidates[k][0])
                continue;
            Probe p;
            char reason[2048];
            if (probe_python(candidates[k], &p, reason, sizeof reason) &&
                start_interpreter(&p, reason, sizeof reason)) {
                ok = 1;
                break;
            }
            size_t used = strlen(tried);
            snprintf(tried + used, sizeof tried - used, "%s%s", used ? "; " : "", reason);
        }
        if (!ok)
            snprintf(why, n, "no usable Python found (tried in order: $FCHEV_FMU_PYTHON, the interpreter recorded "
                     "at build, python3 on PATH): %s", tried[0] ? tried : "none of them is set or exists");
    }
    if (ok)
        ok = load_helper(why, n);
    py.bound = ok;
    pthread_mutex_unlock(&bind_lock);
    return ok;
}

/* ---- Python helpers ------------------------------------------------------------------------ */
static PyObject *call(PyObject *f, PyObject *const *args, size_t nargs)
{
    return py.PyObject_Vectorcall(f, args, nargs, NULL);
}

/* The pending exception as text and an FMI status (helper.describe); clears it. */
static fmi2Status exception_message(char *out, size_t n)
{
    PyObject *type = NULL, *value = NULL, *tb = NULL;
    py.PyErr_Fetch(&type, &value, &tb);
    py.PyErr_NormalizeException(&type, &value, &tb);
    fmi2Status status = fmi2Fatal;
    snprintf(out, n, "unknown Python error");
    PyObject *describe = py.helper ? py.PyObject_GetAttrString(py.helper, "describe") : NULL;
    if (describe && value) {
        PyObject *args[2] = {value, tb ? tb : py.None};
        PyObject *r = call(describe, args, 2);
        if (r) {
            PyObject *code = py.PySequence_GetItem(r, 0), *text = py.PySequence_GetItem(r, 1);
            if (code && text) {
                status = (fmi2Status)py.PyLong_AsLong(code);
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
        PyObject *code = py.Py_CompileString(FCHEV_HELPER_SOURCE, "fmi2_helper.py", 257 /* Py_file_input */);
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

/* Forward the slave's queued log messages; status >= warning always, OK only with logging on. */
static void drain_log(Instance *c)
{
    if (!c->log_queue || py.PyList_Size(c->log_queue) <= 0)
        return;
    PyObject *drain = py.PyObject_GetAttrString(py.helper, "drain_log");
    PyObject *args[1] = {c->log_queue};
    PyObject *items = drain ? call(drain, args, 1) : NULL;
    if (drain)
        py.Py_DecRef(drain);
    if (!items) {
        py.PyErr_Clear();
        return;
    }
    ssize_t count = py.PySequence_Size(items);
    for (ssize_t k = 0; k < count; k++) {
        PyObject *item = py.PySequence_GetItem(items, k);
        if (!item)
            continue;
        PyObject *st = py.PySequence_GetItem(item, 0), *cat = py.PySequence_GetItem(item, 1),
                 *msg = py.PySequence_GetItem(item, 2);
        if (st && cat && msg) {
            fmi2Status status = (fmi2Status)py.PyLong_AsLong(st);
            const char *category = py.PyUnicode_AsUTF8(cat), *text = py.PyUnicode_AsUTF8(msg);
            if (category && text && (status != fmi2OK || c->logging_on))
                send_log(&c->cb, c->name, status, category, text);
        }
        if (st)
            py.Py_DecRef(st);
        if (cat)
            py.Py_DecRef(cat);
        if (msg)
            py.Py_DecRef(msg);
        py.Py_DecRef(item);
    }
    py.Py_DecRef(items);
    if (py.PyErr_Occurred())
        py.PyErr_Clear();
}

/* After a failed Python call: log the exception and move the instance to error or fatal. */
static fmi2Status python_failed(Instance *c, const char *function)
{
    char text[8192];
    fmi2Status status = exception_message(text, sizeof text);
    drain_log(c);
    char line[8400];
    snprintf(line, sizeof line, "%s failed: %s", function, text);
    send_log(&c->cb, c->name, status, category_of(status), line);
    c->state = status == fmi2Fatal ? ST_FATAL : ST_ERROR;
    return status;
}

/* Call a method of the slave with the GIL held; the result (new reference) or NULL after logging. */
static PyObject *call_slave(Instance *c, PyObject *method, PyObject *const *args, size_t n, const char *function)
{
    PyObject *r = call(method, args, n);
    if (!r) {
        python_failed(c, function);
        return NULL;
    }
    drain_log(c);
    return r;
}

static void drop(PyObject **p)
{
    if (*p) {
        py.Py_DecRef(*p);
        *p = NULL;
    }
}

/* Forget the held values and their layout; GIL held. */
static void held_clear(Held *h)
{
    drop(&h->out_refs);
    free(h->in_vr);
    free(h->out_vr);
    free(h->flush_vr);
    free(h->in_val);
    free(h->out_val);
    free(h->in_set);
    free(h->follows);
    free(h->role);
    memset(h, 0, sizeof *h);
}

static void release_slave(Instance *c)
{
    held_clear(&c->held);
    drop(&c->slave);
    drop(&c->m_do_step);
    drop(&c->log_queue);
    for (int k = 0; k < 4; k++) {
        drop(&c->m_get[k]);
        drop(&c->m_set[k]);
    }
    for (int d = 0; d < 2; d++)
        for (int s = 0; s < VR_CACHE_SLOTS; s++) {
            drop(&c->cache[d][s].tuple);
            c->cache[d][s].n = 0;
        }
}

static const char *GETTERS[4] = {"get_real", "get_integer", "get_boolean", "get_string"};
static const char *SETTERS[4] = {"set_real", "set_integer", "set_boolean", "set_string"};

/* Construct the slave (helper.create_slave) and cache its bound methods; GIL held. */
static int create_slave(Instance *c)
{
    PyObject *create = py.PyObject_GetAttrString(py.helper, "create_slave");
    PyObject *args[3] = {py.PyUnicode_FromString(c->resources), py.PyUnicode_FromString(c->name),
                         py.PyBool_FromLong(c->visible)};
    PyObject *slave = (create && args[0] && args[1] && args[2]) ? call(create, args, 3) : NULL;
    for (int k = 0; k < 3; k++)
        if (args[k])
            py.Py_DecRef(args[k]);
    if (create)
        py.Py_DecRef(create);
    if (!slave)
        return 0;
    c->slave = slave;
    c->m_do_step = py.PyObject_GetAttrString(slave, "do_step");
    c->log_queue = py.PyObject_GetAttrString(slave, "log_queue");
    int ok = c->m_do_step && c->log_queue;
    for (int k = 0; k < 4 && ok; k++) {
        c->m_get[k] = py.PyObject_GetAttrString(slave, GETTERS[k]);
        c->m_set[k] = py.PyObject_GetAttrString(slave, SETTERS[k]);
        ok = c->m_get[k] && c->m_set[k];
    }
    return ok;
}

/* ---- argument checks ------------------------------------------------------------------------ */
static Instance *instance_of(fmi2Component component)
{
    Instance *c = component;
    if (!c || (c->magic != INSTANCE_LIVE && c->magic != INSTANCE_FREED))
        return NULL;
    return c;
}

/* Checks common to every call: a live instance in one of the allowed states. */
static fmi2Status check(Instance *c, const char *function, unsigned allowed)
{
    if (!c)
        return fmi2Error;
    if (c->magic == INSTANCE_FREED) {
        fprintf(stderr, "%s: %s called on a freed instance\n", c->name, function);
        return fmi2Error;
    }
    if (!(allowed & (1u << c->state))) {
        logf_cb(&c->cb, c->name, "%s is not allowed in state '%s'%s", function, STATE_NAMES[c->state],
                c->state >= ST_ERROR ? " (an earlier call failed)" : "");
        return fmi2Error;
    }
    return fmi2OK;
}

#define S(x) (1u << (x))
#define ANY_LIVE (S(ST_INSTANTIATED) | S(ST_INIT) | S(ST_STEP) | S(ST_TERMINATED) | S(ST_ERROR))
#define ENTER(function, allowed)                                                                              \
    Instance *c = instance_of(component);                                                                    \
    fmi2Status _st = check(c, function, allowed);                                                             \
    if (_st != fmi2OK)                                                                                        \
        return _st;

static PyObject *vr_tuple(Instance *c, int direction, const fmi2ValueReference vr[], size_t n)
{
    VrCache *slots = c->cache[direction];
    if (n <= VR_CACHE_MAX)
        for (int s = 0; s < VR_CACHE_SLOTS; s++)
            if (slots[s].tuple && slots[s].n == n && memcmp(slots[s].vr, vr, n * sizeof *vr) == 0) {
                py.Py_IncRef(slots[s].tuple);
                return slots[s].tuple;
            }
    PyObject *t = py.PyTuple_New((ssize_t)n);
    if (!t)
        return NULL;
    for (size_t k = 0; k < n; k++)
        py.PyTuple_SetItem(t, (ssize_t)k, py.PyLong_FromUnsignedLong(vr[k]));
    if (n <= VR_CACHE_MAX) {
        VrCache *slot = &slots[c->cache_next[direction]];
        c->cache_next[direction] = (c->cache_next[direction] + 1) % VR_CACHE_SLOTS;
        drop(&slot->tuple);
        slot->n = n;
        memcpy(slot->vr, vr, n * sizeof *vr);
        slot->tuple = t;
        py.Py_IncRef(t);
    }
    return t;
}

/* ---- Real values held in C in step mode (see Held) ------------------------------------------ */
#define HELD_MAX_VR (1u << 20) /* value references beyond this leave every value to Python */

static int held_role(const Held *h, fmi2ValueReference vr) { return vr < h->n_role ? h->role[vr] : 0; }

/* Copy the items of a Python sequence of n value references into vr; 0 on a bad item. */
static int read_refs(PyObject *seq, size_t n, fmi2ValueReference *vr)
{
    for (size_t k = 0; k < n; k++) {
        PyObject *item = py.PySequence_GetItem(seq, (ssize_t)k);
        long v = item ? py.PyLong_AsLong(item) : -1;
        if (item)
            py.Py_DecRef(item);
        if (v < 0 || (unsigned long)v >= HELD_MAX_VR)
            return 0;
        vr[k] = (fmi2ValueReference)v;
    }
    return 1;
}

/* Read the layout (helper.real_io); GIL held. On failure nothing is held, every value goes through
 * Python as before, and the host hears why. */
static void held_read(Instance *c)
{
    Held *h = &c->held;
    held_clear(h);
    PyObject *f = py.PyObject_GetAttrString(py.helper, "real_io");
    PyObject *res = py.PyUnicode_FromString(c->resources);
    PyObject *args[2] = {c->slave, res};
    PyObject *r = f && res ? call(f, args, 2) : NULL;
    if (f)
        py.Py_DecRef(f);
    if (res)
        py.Py_DecRef(res);
    PyObject *ins = r ? py.PySequence_GetItem(r, 0) : NULL, *outs = r ? py.PySequence_GetItem(r, 1) : NULL,
             *fol = r ? py.PySequence_GetItem(r, 2) : NULL;
    int ok = ins && outs && fol;
    if (ok) {
        h->n_in = (size_t)py.PySequence_Size(ins);
        h->n_out = (size_t)py.PySequence_Size(outs);
        size_t ni = h->n_in ? h->n_in : 1, no = h->n_out ? h->n_out : 1;
        h->in_vr = calloc(ni, sizeof *h->in_vr);
        h->flush_vr = calloc(ni, sizeof *h->flush_vr);
        h->in_val = calloc(ni, sizeof *h->in_val);
        h->in_set = calloc(ni, 1);
        h->out_vr = calloc(no, sizeof *h->out_vr);
        h->out_val = calloc(no, sizeof *h->out_val);
        h->follows = calloc(no, 1);
        ok = h->in_vr && h->flush_vr && h->in_val && h->in_set && h->out_vr && h->out_val && h->follows &&
             (size_t)py.PySequence_Size(fol) == h->n_out && read_refs(ins, h->n_in, h->in_vr) &&
             read_refs(outs, h->n_out, h->out_vr);
    }
    for (size_t k = 0; ok && k < h->n_out; k++) {
        PyObject *item = py.PySequence_GetItem(fol, (ssize_t)k);
        h->follows[k] = item && py.PyObject_IsTrue(item) > 0;
        if (item)
            py.Py_DecRef(item);
    }
    if (ok) {
        fmi2ValueReference top = 0;
        for (size_t k = 0; k < h->n_in; k++)
            top = h->in_vr[k] > top ? h->in_vr[k] : top;
        for (size_t k = 0; k < h->n_out; k++)
            top = h->out_vr[k] > top ? h->out_vr[k] : top;
        h->n_role = (size_t)top + 1;
        h->role = calloc(h->n_role, sizeof *h->role);
        ok = h->role != NULL;
        for (size_t k = 0; ok && k < h->n_in; k++)
            h->role[h->in_vr[k]] = (int32_t)k + 1;
        for (size_t k = 0; ok && k < h->n_out; k++)
            h->role[h->out_vr[k]] = -((int32_t)k + 1);
    }
    if (ok) {
        h->out_refs = vr_tuple(c, 0, h->out_vr, h->n_out);
        ok = h->out_refs != NULL;
    }
    for (PyObject **o = (PyObject *[]){ins, outs, fol, r}, **end = o + 4; o < end; o++)
        if (*o)
            py.Py_DecRef(*o);
    if (ok) {
        h->ready = 1;
        return;
    }
    char text[4096] = "the model description's Real inputs and outputs are not as expected";
    if (py.PyErr_Occurred())
        exception_message(text, sizeof text);
    held_clear(h);
    char line[4400];
    snprintf(line, sizeof line, "fmi2ExitInitializationMode: %s; every value goes through Python", text);
    send_log(&c->cb, c->name, fmi2Warning, "logStatusWarning", line);
}

/* Hand the inputs set since the slave last ran to it, in one call; GIL held. `function` names the
 * call that needed them, for the message if the slave refuses them. */
static fmi2Status held_flush(Instance *c, const char *function)
{
    Held *h = &c->held;
    if (!h->pending)
        return fmi2OK;
    h->pending = 0;
    char label[96];
    snprintf(label, sizeof label, "fmi2SetReal (its inputs, handed to the model at %s)", function);
    function = label;
    size_t m = 0;
    for (size_t k = 0; k < h->n_in; k++)
        if (h->in_set[k])
            h->flush_vr[m++] = h->in_vr[k];
    PyObject *list = py.PyList_New((ssize_t)m);
    for (size_t k = 0, j = 0; list && k < h->n_in; k++) {
        if (!h->in_set[k])
            continue;
        h->in_set[k] = 0;
        PyObject *item = py.PyFloat_FromDouble(h->in_val[k]);
        if (!item) {
            py.Py_DecRef(list);
            list = NULL;
            break;
        }
        py.PyList_SetItem(list, (ssize_t)j++, item); /* steals item */
    }
    memset(h->in_set, 0, h->n_in);
    PyObject *refs = list ? vr_tuple(c, 1, h->flush_vr, m) : NULL;
    if (!refs) {
        if (list)
            py.Py_DecRef(list);
        return python_failed(c, function);
    }
    PyObject *args[2] = {refs, list};
    PyObject *r = call_slave(c, c->m_set[0], args, 2, function);
    fmi2Status status = r ? fmi2OK : (c->state == ST_FATAL ? fmi2Fatal : fmi2Error);
    if (r)
        py.Py_DecRef(r);
    py.Py_DecRef(refs);
    py.Py_DecRef(list);
    return status;
}

/* The slave's Real outputs, read in one call after the pending inputs; GIL held. */
static fmi2Status held_refresh(Instance *c)
{
    Held *h = &c->held;
    fmi2Status status = held_flush(c, "fmi2GetReal");
    if (status != fmi2OK)
        return status;
    PyObject *args[1] = {h->out_refs};
    PyObject *r = call_slave(c, c->m_get[0], args, 1, "fmi2GetReal");
    if (!r)
        return c->state == ST_FATAL ? fmi2Fatal : fmi2Error;
    if (py.PySequence_Size(r) != (ssize_t)h->n_out) {
        py.PyErr_Clear();
        py.Py_DecRef(r);
        logf_cb(&c->cb, c->name, "fmi2GetReal: the model returned the wrong number of values");
        return fmi2Error;
    }
    for (size_t k = 0; k < h->n_out; k++) {
        PyObject *item = py.PySequence_GetItem(r, (ssize_t)k);
        h->out_val[k] = item ? py.PyFloat_AsDouble(item) : 0.0;
        if (item)
            py.Py_DecRef(item);
    }
    py.Py_DecRef(r);
    if (py.PyErr_Occurred())
        return python_failed(c, "fmi2GetReal");
    h->outputs_valid = h->follows_valid = 1;
    return fmi2OK;
}

/* The held outputs are no longer the slave's (a step, a restored state, a value set through Python). */
static void held_stale(Instance *c) { c->held.outputs_valid = c->held.follows_valid = 0; }

/* fmi2GetReal of outputs only, in step mode: served from the held values. Returns 0 when the call is
 * not of that kind (then it goes through Python). */
static int held_get(Instance *c, const fmi2ValueReference vr[], size_t n, fmi2Real value[], fmi2Status *status)
{
    Held *h = &c->held;
    if (!h->ready || c->state != ST_STEP)
        return 0;
    int follows = 0;
    for (size_t k = 0; k < n; k++) {
        int role = held_role(h, vr[k]);
        if (role >= 0)
            return 0;
        follows |= h->follows[-role - 1];
    }
    *status = fmi2OK;
    if (!h->outputs_valid || (follows && !h->follows_valid)) {
        PyGILState_STATE g = py.PyGILState_Ensure();
        *status = held_refresh(c);
        py.PyGILState_Release(g);
        if (*status != fmi2OK)
            return 1;
    }
    for (size_t k = 0; k < n; k++)
        value[k] = h->out_val[-held_role(h, vr[k]) - 1];
    return 1;
}

/* fmi2SetReal of inputs only, in step mode: held until the slave next runs. Returns 0 when the call
 * is not of that kind. */
static int held_set(Instance *c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[])
{
    Held *h = &c->held;
    if (!h->ready || c->state != ST_STEP)
        return 0;
    for (size_t k = 0; k < n; k++)
        if (held_role(h, vr[k]) <= 0)
            return 0;
    for (size_t k = 0; k < n; k++) {
        size_t i = (size_t)held_role(h, vr[k]) - 1;
        h->in_val[i] = value[k];
        h->in_set[i] = 1;
    }
    h->pending = 1;
    h->follows_valid = 0;
    return 1;
}

/* ---- FMI functions -------------------------------------------------------------------------- */
EXPORT const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
EXPORT const char *fmi2GetVersion(void) { return fmi2Version; }

static char *decode_uri(const char *uri)
{
    /* file:///path, file:/path or a plain path; every %XX decoded */
    const char *p = uri;
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (strncmp(p, "localhost/", 10) == 0)
            p += 9;
    } else if (strncmp(p, "file:", 5) == 0) {
        p += 5;
    }
    char *out = malloc(strlen(p) + 1), *q = out;
    if (!out)
        return NULL;
    for (; *p; p++) {
        if (p[0] == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            char *end;
            long v = strtol(hex, &end, 16);
            if (*end == 0) {
                *q++ = (char)v;
                p += 2;
                continue;
            }
        }
        *q++ = *p;
    }
    *q = 0;
    size_t len = strlen(out);
    while (len > 1 && out[len - 1] == '/')
        out[--len] = 0;
    return out;
}

/* The GUID of the FMU's modelDescription.xml beside its resources folder, compared with the one
   the host passes: an instance of another build (or another FMU) is refused. 1: it matches, or the
   model description cannot be read (a host that unpacked only the binary and resources); 0: it
   differs, with the reason in why. */
static int guid_matches(const char *resources, const char *guid, char *why, size_t n)
{
    char path[4096];
    size_t len = strlen(resources);
    while (len > 1 && resources[len - 1] == '/')
        len--;
    if (len + 32 >= sizeof path)
        return 1;
    memcpy(path, resources, len);
    strcpy(path + len, "/../modelDescription.xml");
    FILE *f = fopen(path, "rb");
    if (!f)
        return 1;
    char head[8192];
    size_t got = fread(head, 1, sizeof head - 1, f);
    fclose(f);
    head[got] = 0;
    const char *at = strstr(head, " guid=\"");
    if (!at)
        return 1;
    at += 7;
    const char *end = strchr(at, '"');
    if (!end)
        return 1;
    size_t glen = (size_t)(end - at);
    if (strlen(guid) == glen && strncmp(at, guid, glen) == 0)
        return 1;
    snprintf(why, n, "the GUID %s does not match this FMU's model description (%.*s): the host's model "
             "description belongs to another build", guid, (int)(glen < 200 ? glen : 200), at);
    return 0;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    const char *name = instanceName ? instanceName : "";
    if (!functions || !functions->logger) {
        fprintf(stderr, "%s: fmi2Instantiate needs callback functions with a logger\n", name);
        return NULL;
    }
    if (!instanceName || !*instanceName) {
        logf_cb(functions, "", "fmi2Instantiate: the instance name is missing");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        logf_cb(functions, name, "fmi2Instantiate: this FMU supports co-simulation only");
        return NULL;
    }
    if (!fmuResourceLocation || !*fmuResourceLocation) {
        logf_cb(functions, name, "fmi2Instantiate: the resource location is missing");
        return NULL;
    }
    Instance *c = calloc(1, sizeof *c);
    if (!c) {
        logf_cb(functions, name, "fmi2Instantiate: out of memory");
        return NULL;
    }
    c->cb = *functions;
    c->name = strdup(name);
    c->guid = strdup(fmuGUID ? fmuGUID : "");
    c->resources = decode_uri(fmuResourceLocation);
    c->visible = visible;
    c->logging_on = loggingOn;
    char why[12288];
    if (!c->name || !c->guid || !c->resources) {
        logf_cb(functions, name, "fmi2Instantiate: out of memory");
        return NULL;
    }
    if (!guid_matches(c->resources, c->guid, why, sizeof why)) {
        logf_cb(functions, name, "fmi2Instantiate: %s", why);
        free(c->name);
        free(c->guid);
        free(c->resources);
        free(c);
        return NULL;
    }
    if (!bind_python(c->resources, why, sizeof why)) {
        logf_cb(functions, name, "fmi2Instantiate: %s", why);
        return NULL; /* c is left allocated: it never reached the host */
    }
    if (loggingOn) {
        char text[4400];
        if (py.owned)
            snprintf(text, sizeof text, "Python %s started by this FMU's runtime from %s", py.version, py.executable);
        else
            snprintf(text, sizeof text, "Python %s, already running in this process", py.version);
        send_log(functions, name, fmi2OK, "logAll", text);
    }
    PyGILState_STATE g = py.PyGILState_Ensure();
    int ok = create_slave(c);
    if (!ok) {
        char text[8192];
        exception_message(text, sizeof text);
        release_slave(c);
        logf_cb(functions, name, "fmi2Instantiate: %s", text);
    } else {
        PyObject *guid = py.PyObject_GetAttrString(c->slave, "guid");
        if (!guid)
            py.PyErr_Clear();
        drain_log(c);
        if (guid)
            py.Py_DecRef(guid);
    }
    py.PyGILState_Release(g);
    if (!ok)
        return NULL;
    c->magic = INSTANCE_LIVE;
    c->state = ST_INSTANTIATED;
    return c;
}

static void free_strings(Instance *c)
{
    for (size_t k = 0; k < c->n_strings; k++)
        free(c->strings[k]);
    free(c->strings);
    c->strings = NULL;
    c->n_strings = 0;
}

EXPORT void fmi2FreeInstance(fmi2Component component)
{
    Instance *c = instance_of(component);
    if (!c || c->magic == INSTANCE_FREED) {
        if (c)
            fprintf(stderr, "%s: fmi2FreeInstance called again on a freed instance (ignored)\n", c->name);
        return;
    }
    PyGILState_STATE g = py.PyGILState_Ensure();
    release_slave(c);
    py.PyGILState_Release(g);
    free_strings(c);
    free(c->resources);
    c->resources = NULL;
    c->magic = INSTANCE_FREED; /* the struct stays: a later call on it is refused, not a crash */
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[])
{
    ENTER("fmi2SetDebugLogging", ANY_LIVE | S(ST_FATAL));
    (void)nCategories;
    (void)categories;
    c->logging_on = loggingOn;
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                      fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    ENTER("fmi2SetupExperiment", S(ST_INSTANTIATED));
    if (!isfinite(startTime))
        FAIL(c, fmi2Error, "fmi2SetupExperiment: start time %g is not finite", startTime);
    if (stopTimeDefined && !(stopTime >= startTime))
        FAIL(c, fmi2Error, "fmi2SetupExperiment: stop time %g is before the start time %g", stopTime, startTime);
    c->start_time = c->time = startTime;
    c->stop_defined = stopTimeDefined;
    c->stop_time = stopTime;
    c->tolerance_defined = toleranceDefined;
    c->tolerance = tolerance;
    PyGILState_STATE g = py.PyGILState_Ensure();
    PyObject *m = py.PyObject_GetAttrString(c->slave, "setup_experiment");
    PyObject *args[3] = {py.PyFloat_FromDouble(startTime), stopTimeDefined ? py.PyFloat_FromDouble(stopTime) : py.None,
                         toleranceDefined ? py.PyFloat_FromDouble(tolerance) : py.None};
    if (!stopTimeDefined)
        py.Py_IncRef(py.None);
    if (!toleranceDefined)
        py.Py_IncRef(py.None);
    PyObject *r = m ? call_slave(c, m, args, 3, "fmi2SetupExperiment") : NULL;
    fmi2Status status = r ? fmi2OK : (m ? (c->state == ST_FATAL ? fmi2Fatal : fmi2Error) : python_failed(c, "fmi2SetupExperiment"));
    for (int k = 0; k < 3; k++)
        py.Py_DecRef(args[k]);
    if (r)
        py.Py_DecRef(r);
    if (m)
        py.Py_DecRef(m);
    py.PyGILState_Release(g);
    return status;
}

/* A method of the slave with no arguments; `next` is the state after success. */
static fmi2Status simple_call(Instance *c, const char *method, const char *function, int next)
{
    PyGILState_STATE g = py.PyGILState_Ensure();
    fmi2Status status = held_flush(c, function);
    if (status != fmi2OK) {
        py.PyGILState_Release(g);
        return status;
    }
    PyObject *m = py.PyObject_GetAttrString(c->slave, method);
    if (!m) {
        status = python_failed(c, function);
    } else {
        PyObject *r = call_slave(c, m, NULL, 0, function);
        status = r ? fmi2OK : (c->state == ST_FATAL ? fmi2Fatal : fmi2Error);
        if (r) {
            py.Py_DecRef(r);
            c->state = next;
        }
        py.Py_DecRef(m);
    }
    py.PyGILState_Release(g);
    return status;
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component component)
{
    ENTER("fmi2EnterInitializationMode", S(ST_INSTANTIATED));
    return simple_call(c, "enter_initialization_mode", "fmi2EnterInitializationMode", ST_INIT);
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component component)
{
    ENTER("fmi2ExitInitializationMode", S(ST_INIT));
    fmi2Status status = simple_call(c, "exit_initialization_mode", "fmi2ExitInitializationMode", ST_STEP);
    if (status == fmi2OK) {
        PyGILState_STATE g = py.PyGILState_Ensure();
        held_read(c);
        py.PyGILState_Release(g);
    }
    return status;
}

EXPORT fmi2Status fmi2Terminate(fmi2Component component)
{
    ENTER("fmi2Terminate", S(ST_STEP) | S(ST_ERROR));
    if (c->state == ST_ERROR) {
        c->state = ST_TERMINATED;
        return fmi2OK;
    }
    return simple_call(c, "terminate", "fmi2Terminate", ST_TERMINATED);
}

EXPORT fmi2Status fmi2Reset(fmi2Component component)
{
    ENTER("fmi2Reset", ANY_LIVE);
    PyGILState_STATE g = py.PyGILState_Ensure();
    release_slave(c);
    int ok = create_slave(c);
    fmi2Status status = fmi2OK;
    if (!ok) {
        status = python_failed(c, "fmi2Reset");
        c->state = ST_FATAL;
        status = fmi2Fatal;
    } else {
        c->state = ST_INSTANTIATED;
        c->time = c->start_time = 0.0;
    }
    py.PyGILState_Release(g);
    return status;
}

/* ---- values --------------------------------------------------------------------------------- */
enum { T_REAL, T_INTEGER, T_BOOLEAN, T_STRING };
static const char *GET_NAMES[4] = {"fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString"};
static const char *SET_NAMES[4] = {"fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString"};

static fmi2Status get_values(fmi2Component component, int type, const fmi2ValueReference vr[], size_t n, void *out)
{
    ENTER(GET_NAMES[type], S(ST_INIT) | S(ST_STEP) | S(ST_TERMINATED) | S(ST_ERROR));
    if (n == 0)
        return fmi2OK;
    if (!vr || !out)
        FAIL(c, fmi2Error, "%s: NULL value-reference or value array", GET_NAMES[type]);
    fmi2Status status = fmi2OK;
    if (type == T_REAL && held_get(c, vr, n, out, &status))
        return status;
    PyGILState_STATE g = py.PyGILState_Ensure();
    PyObject *r = NULL;
    if ((status = held_flush(c, GET_NAMES[type])) != fmi2OK)
        goto done;
    PyObject *refs = vr_tuple(c, 0, vr, n);
    PyObject *args[1] = {refs};
    r = refs ? call_slave(c, c->m_get[type], args, 1, GET_NAMES[type]) : NULL;
    if (refs)
        py.Py_DecRef(refs);
    if (!r) {
        status = c->state == ST_FATAL ? fmi2Fatal : fmi2Error;
        goto done;
    }
    if (py.PySequence_Size(r) != (ssize_t)n) {
        py.PyErr_Clear();
        logf_cb(&c->cb, c->name, "%s: the model returned the wrong number of values", GET_NAMES[type]);
        status = fmi2Error;
        goto done;
    }
    if (type == T_STRING)
        free_strings(c);
    if (type == T_STRING && !(c->strings = calloc(n, sizeof(char *)))) {
        status = fmi2Error;
        goto done;
    }
    for (size_t k = 0; k < n; k++) {
        PyObject *item = py.PySequence_GetItem(r, (ssize_t)k);
        if (!item) {
            status = python_failed(c, GET_NAMES[type]);
            goto done;
        }
        switch (type) {
        case T_REAL: ((fmi2Real *)out)[k] = py.PyFloat_AsDouble(item); break;
        case T_INTEGER: ((fmi2Integer *)out)[k] = (fmi2Integer)py.PyLong_AsLong(item); break;
        case T_BOOLEAN: ((fmi2Boolean *)out)[k] = py.PyObject_IsTrue(item) > 0; break;
        default: {
            const char *s = py.PyUnicode_AsUTF8(item);
            c->strings[k] = strdup(s ? s : "");
            c->n_strings = k + 1;
            ((fmi2String *)out)[k] = c->strings[k];
        }
        }
        py.Py_DecRef(item);
    }
    if (py.PyErr_Occurred())
        status = python_failed(c, GET_NAMES[type]);
done:
    if (r)
        py.Py_DecRef(r);
    py.PyGILState_Release(g);
    return status;
}

static fmi2Status set_values(fmi2Component component, int type, const fmi2ValueReference vr[], size_t n,
                             const void *values)
{
    ENTER(SET_NAMES[type], S(ST_INSTANTIATED) | S(ST_INIT) | S(ST_STEP));
    if (n == 0)
        return fmi2OK;
    if (!vr || !values)
        FAIL(c, fmi2Error, "%s: NULL value-reference or value array", SET_NAMES[type]);
    if (type == T_REAL && held_set(c, vr, n, values))
        return fmi2OK;
    PyGILState_STATE g = py.PyGILState_Ensure();
    fmi2Status status = held_flush(c, SET_NAMES[type]);
    held_stale(c);
    if (status != fmi2OK) {
        py.PyGILState_Release(g);
        return status;
    }
    PyObject *list = py.PyList_New((ssize_t)n);
    for (size_t k = 0; list && k < n; k++) {
        PyObject *item;
        switch (type) {
        case T_REAL: item = py.PyFloat_FromDouble(((const fmi2Real *)values)[k]); break;
        case T_INTEGER: item = py.PyLong_FromLong(((const fmi2Integer *)values)[k]); break;
        case T_BOOLEAN: item = py.PyBool_FromLong(((const fmi2Boolean *)values)[k] != 0); break;
        default: {
            const char *s = ((const fmi2String *)values)[k];
            item = py.PyUnicode_FromString(s ? s : "");
        }
        }
        if (!item) {
            py.Py_DecRef(list);
            list = NULL;
            break;
        }
        py.PyList_SetItem(list, (ssize_t)k, item);
    }
    PyObject *refs = list ? vr_tuple(c, 1, vr, n) : NULL;
    PyObject *args[2] = {refs, list};
    PyObject *r = refs ? call_slave(c, c->m_set[type], args, 2, SET_NAMES[type]) : NULL;
    if (!r)
        status = (!list || !refs) ? python_failed(c, SET_NAMES[type]) : (c->state == ST_FATAL ? fmi2Fatal : fmi2Error);
    else
        py.Py_DecRef(r);
    if (refs)
        py.Py_DecRef(refs);
    if (list)
        py.Py_DecRef(list);
    py.PyGILState_Release(g);
    return status;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[])
{
    return get_values(c, T_REAL, vr, n, value);
}
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[])
{
    return get_values(c, T_INTEGER, vr, n, value);
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[])
{
    return get_values(c, T_BOOLEAN, vr, n, value);
}
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[])
{
    return get_values(c, T_STRING, vr, n, value);
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[])
{
    return set_values(c, T_REAL, vr, n, value);
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Integer value[])
{
    return set_values(c, T_INTEGER, vr, n, value);
}
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Boolean value[])
{
    return set_values(c, T_BOOLEAN, vr, n, value);
}
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[])
{
    return set_values(c, T_STRING, vr, n, value);
}

/* ---- stepping ------------------------------------------------------------------------------- */
EXPORT fmi2Status fmi2DoStep(fmi2Component component, fmi2Real currentCommunicationPoint,
                             fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    ENTER("fmi2DoStep", S(ST_STEP));
    (void)noSetFMUStatePriorToCurrentPoint;
    double t = currentCommunicationPoint, h = communicationStepSize;
    if (!isfinite(h) || h <= 0.0)
        FAIL(c, fmi2Error, "fmi2DoStep: the step size %g s must be finite and positive", h);
    if (!isfinite(t) || fabs(t - c->time) > 1e-9 * fmax(1.0, fabs(c->time)) + 1e-6 * h)
        FAIL(c, fmi2Error, "fmi2DoStep: the communication point t = %.17g s is not the FMU's time %.17g s", t,
             c->time);
    if (c->stop_defined && t + h > c->stop_time + 1e-9 * fmax(1.0, fabs(c->stop_time)) + 1e-6 * h)
        FAIL(c, fmi2Error, "fmi2DoStep: the step from %.17g s by %g s ends after the stop time %.17g s set in "
             "fmi2SetupExperiment", t, h, c->stop_time);
    PyGILState_STATE g = py.PyGILState_Ensure();
    fmi2Status status = held_flush(c, "fmi2DoStep");
    held_stale(c);
    if (status != fmi2OK) {
        py.PyGILState_Release(g);
        return status;
    }
    PyObject *args[2] = {py.PyFloat_FromDouble(t), py.PyFloat_FromDouble(h)};
    if (!args[0] || !args[1]) {
        status = python_failed(c, "fmi2DoStep");
    } else {
        PyObject *r = call_slave(c, c->m_do_step, args, 2, "fmi2DoStep");
        if (!r) {
            status = c->state == ST_FATAL ? fmi2Fatal : fmi2Error;
        } else {
            int done = py.PyObject_IsTrue(r);
            py.Py_DecRef(r);
            if (done == 0) {
                status = fmi2Discard;
            } else {
                status = fmi2OK;
                c->time = t + h;
            }
        }
    }
    for (int k = 0; k < 2; k++)
        if (args[k])
            py.Py_DecRef(args[k]);
    py.PyGILState_Release(g);
    return status;
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component component)
{
    ENTER("fmi2CancelStep", S(ST_STEP));
    FAIL(c, fmi2Error, "fmi2CancelStep: steps are never asynchronous here (canRunAsynchronuously=false)");
}

EXPORT fmi2Status fmi2GetStatus(fmi2Component component, const fmi2StatusKind s, fmi2Status *value)
{
    ENTER("fmi2GetStatus", ANY_LIVE);
    (void)s;
    if (value)
        *value = fmi2OK;
    FAIL(c, fmi2Discard, "fmi2GetStatus: no asynchronous step is ever pending");
}

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component component, const fmi2StatusKind s, fmi2Real *value)
{
    ENTER("fmi2GetRealStatus", ANY_LIVE);
    if (s == fmi2LastSuccessfulTime && value) {
        *value = c->time;
        return fmi2OK;
    }
    FAIL(c, fmi2Discard, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is available");
}

EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component component, const fmi2StatusKind s, fmi2Integer *value)
{
    ENTER("fmi2GetIntegerStatus", ANY_LIVE);
    (void)s;
    (void)value;
    FAIL(c, fmi2Discard, "fmi2GetIntegerStatus: no integer status is defined");
}

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component component, const fmi2StatusKind s, fmi2Boolean *value)
{
    ENTER("fmi2GetBooleanStatus", ANY_LIVE);
    if (s == fmi2Terminated && value) {
        *value = fmi2False;
        return fmi2OK;
    }
    FAIL(c, fmi2Discard, "fmi2GetBooleanStatus: only fmi2Terminated is available");
}

EXPORT fmi2Status fmi2GetStringStatus(fmi2Component component, const fmi2StatusKind s, fmi2String *value)
{
    ENTER("fmi2GetStringStatus", ANY_LIVE);
    (void)s;
    (void)value;
    FAIL(c, fmi2Discard, "fmi2GetStringStatus: no asynchronous step is ever pending");
}

EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t n,
                                              const fmi2Integer order[], const fmi2Real value[])
{
    ENTER("fmi2SetRealInputDerivatives", ANY_LIVE);
    (void)vr, (void)n, (void)order, (void)value;
    FAIL(c, fmi2Error, "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs=false)");
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t n,
                                               const fmi2Integer order[], fmi2Real value[])
{
    ENTER("fmi2GetRealOutputDerivatives", ANY_LIVE);
    (void)vr, (void)n, (void)order, (void)value;
    FAIL(c, fmi2Error, "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder=0)");
}

EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component component, const fmi2ValueReference vUnknown[],
                                               size_t nUnknown, const fmi2ValueReference vKnown[], size_t nKnown,
                                               const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    ENTER("fmi2GetDirectionalDerivative", ANY_LIVE);
    (void)vUnknown, (void)nUnknown, (void)vKnown, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    FAIL(c, fmi2Error, "fmi2GetDirectionalDerivative: not supported (providesDirectionalDerivative=false)");
}

/* ---- FMU state ------------------------------------------------------------------------------ */
#define STATE_CALLS (S(ST_INIT) | S(ST_STEP) | S(ST_TERMINATED) | S(ST_ERROR))

static SavedState *saved_state(Instance *c, fmi2FMUstate s, const char *function)
{
    SavedState *st = s;
    if (!st || st->magic != STATE_MAGIC) {
        logf_cb(&c->cb, c->name, "%s: not an FMU state of this runtime (NULL, freed or foreign)", function);
        return NULL;
    }
    if (strcmp(st->guid, c->guid) != 0) {
        logf_cb(&c->cb, c->name, "%s: the FMU state belongs to another FMU (GUID %s, this FMU %s)", function,
                st->guid, c->guid);
        return NULL;
    }
    return st;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component component, fmi2FMUstate *FMUstate)
{
    ENTER("fmi2GetFMUstate", STATE_CALLS);
    if (!FMUstate)
        FAIL(c, fmi2Error, "fmi2GetFMUstate: NULL state pointer");
    PyGILState_STATE g = py.PyGILState_Ensure();
    fmi2Status flushed = held_flush(c, "fmi2GetFMUstate");
    if (flushed != fmi2OK) {
        py.PyGILState_Release(g);
        return flushed;
    }
    PyObject *f = py.PyObject_GetAttrString(py.helper, "get_state");
    PyObject *args[2] = {c->slave, py.PyFloat_FromDouble(c->time)};
    PyObject *r = f && args[1] ? call(f, args, 2) : NULL;
    if (f)
        py.Py_DecRef(f);
    if (args[1])
        py.Py_DecRef(args[1]);
    fmi2Status status = fmi2OK;
    if (!r) {
        status = python_failed(c, "fmi2GetFMUstate");
    } else {
        SavedState *st = *FMUstate && ((SavedState *)*FMUstate)->magic == STATE_MAGIC ? *FMUstate : NULL;
        if (st) { /* update a state handed back in, as the standard allows */
            drop(&st->state);
            free(st->guid);
        } else {
            st = calloc(1, sizeof *st);
        }
        if (!st) {
            py.Py_DecRef(r);
            status = fmi2Error;
        } else {
            st->magic = STATE_MAGIC;
            st->guid = strdup(c->guid);
            st->state = r;
            *FMUstate = st;
        }
    }
    py.PyGILState_Release(g);
    return status;
}

/* Apply a Python state object (helper.set_state, which restores and checks the time). */
static fmi2Status apply_state(Instance *c, PyObject *state, const char *function)
{
    Held *h = &c->held; /* the state's inputs replace any set since */
    if (h->in_set)
        memset(h->in_set, 0, h->n_in);
    h->pending = 0;
    held_stale(c);
    PyObject *f = py.PyObject_GetAttrString(py.helper, "set_state");
    PyObject *args[2] = {c->slave, state};
    PyObject *r = f ? call(f, args, 2) : NULL;
    if (f)
        py.Py_DecRef(f);
    if (!r)
        return python_failed(c, function);
    c->time = py.PyFloat_AsDouble(r);
    py.Py_DecRef(r);
    if (c->state == ST_ERROR)
        c->state = ST_STEP;
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component component, fmi2FMUstate FMUstate)
{
    ENTER("fmi2SetFMUstate", STATE_CALLS);
    SavedState *st = saved_state(c, FMUstate, "fmi2SetFMUstate");
    if (!st)
        return fmi2Error;
    PyGILState_STATE g = py.PyGILState_Ensure();
    fmi2Status status = apply_state(c, st->state, "fmi2SetFMUstate");
    py.PyGILState_Release(g);
    return status;
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component component, fmi2FMUstate *FMUstate)
{
    ENTER("fmi2FreeFMUstate", ANY_LIVE);
    if (!FMUstate || !*FMUstate)
        return fmi2OK;
    SavedState *st = saved_state(c, *FMUstate, "fmi2FreeFMUstate");
    if (!st)
        return fmi2Error;
    PyGILState_STATE g = py.PyGILState_Ensure();
    drop(&st->state);
    py.PyGILState_Release(g);
    free(st->guid);
    st->magic = 0;
    free(st);
    *FMUstate = NULL;
    return fmi2OK;
}

/* Serialised: SERIAL_MAGIC, GUID, NUL, then the helper's bytes. */
static PyObject *state_bytes(Instance *c, SavedState *st, const char *function)
{
    PyObject *f = py.PyObject_GetAttrString(py.helper, "state_to_bytes");
    PyObject *args[2] = {c->slave, st->state};
    PyObject *r = f ? call(f, args, 2) : NULL;
    if (f)
        py.Py_DecRef(f);
    if (!r)
        python_failed(c, function);
    return r;
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component component, fmi2FMUstate FMUstate, size_t *size)
{
    ENTER("fmi2SerializedFMUstateSize", STATE_CALLS);
    SavedState *st = saved_state(c, FMUstate, "fmi2SerializedFMUstateSize");
    if (!st || !size)
        return fmi2Error;
    PyGILState_STATE g = py.PyGILState_Ensure();
    PyObject *b = state_bytes(c, st, "fmi2SerializedFMUstateSize");
    char *data;
    ssize_t n = 0;
    fmi2Status status = b && py.PyBytes_AsStringAndSize(b, &data, &n) == 0 ? fmi2OK : fmi2Error;
    *size = sizeof SERIAL_MAGIC - 1 + strlen(c->guid) + 1 + (size_t)n;
    if (b)
        py.Py_DecRef(b);
    py.PyGILState_Release(g);
    return status;
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component component, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                        size_t size)
{
    ENTER("fmi2SerializeFMUstate", STATE_CALLS);
    SavedState *st = saved_state(c, FMUstate, "fmi2SerializeFMUstate");
    if (!st || !serializedState)
        return fmi2Error;
    PyGILState_STATE g = py.PyGILState_Ensure();
    PyObject *b = state_bytes(c, st, "fmi2SerializeFMUstate");
    char *data;
    ssize_t n = 0;
    fmi2Status status = fmi2Error;
    size_t head = sizeof SERIAL_MAGIC - 1 + strlen(c->guid) + 1;
    if (b && py.PyBytes_AsStringAndSize(b, &data, &n) == 0) {
        if (size < head + (size_t)n) {
            logf_cb(&c->cb, c->name, "fmi2SerializeFMUstate: buffer of %zu bytes is too small (%zu needed)", size,
                    head + (size_t)n);
        } else {
            memcpy(serializedState, SERIAL_MAGIC, sizeof SERIAL_MAGIC - 1);
            memcpy(serializedState + sizeof SERIAL_MAGIC - 1, c->guid, strlen(c->guid) + 1);
            memcpy(serializedState + head, data, (size_t)n);
            status = fmi2OK;
        }
    }
    if (b)
        py.Py_DecRef(b);
    py.PyGILState_Release(g);
    return status;
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component component, const fmi2Byte serializedState[], size_t size,
                                          fmi2FMUstate *FMUstate)
{
    ENTER("fmi2DeSerializeFMUstate", STATE_CALLS);
    size_t magic = sizeof SERIAL_MAGIC - 1, guid = strlen(c->guid);
    if (!serializedState || !FMUstate || size < magic + guid + 1 || memcmp(serializedState, SERIAL_MAGIC, magic) != 0)
        FAIL(c, fmi2Error, "fmi2DeSerializeFMUstate: not a serialised state of this runtime");
    if (memcmp(serializedState + magic, c->guid, guid + 1) != 0)
        FAIL(c, fmi2Error, "fmi2DeSerializeFMUstate: the serialised state belongs to another FMU (this FMU's GUID is %s)",
             c->guid);
    PyGILState_STATE g = py.PyGILState_Ensure();
    size_t head = magic + guid + 1;
    PyObject *b = py.PyBytes_FromStringAndSize(serializedState + head, (ssize_t)(size - head));
    PyObject *f = py.PyObject_GetAttrString(py.helper, "state_from_bytes");
    PyObject *args[2] = {c->slave, b};
    PyObject *r = b && f ? call(f, args, 2) : NULL;
    if (f)
        py.Py_DecRef(f);
    if (b)
        py.Py_DecRef(b);
    fmi2Status status = fmi2OK;
    if (!r) {
        status = python_failed(c, "fmi2DeSerializeFMUstate");
    } else {
        SavedState *st = calloc(1, sizeof *st);
        if (!st) {
            py.Py_DecRef(r);
            status = fmi2Error;
        } else {
            st->magic = STATE_MAGIC;
            st->guid = strdup(c->guid);
            st->state = r;
            *FMUstate = st;
        }
    }
    py.PyGILState_Release(g);
    return status;
}
