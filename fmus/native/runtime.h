/* The FMU runtime's shared layers, used by each FMI binding (fmi2_runtime.c, fmi3_runtime.c).
 *
 *  - python_binding.c: the Python C-API looked up at run time (no libpython at link time, no Python
 *    header), binding to an interpreter at the first instantiation, and the embedded Python helper.
 *  - instance.c: one FMU instance over its pythonfmu slave, whatever the FMI version: the state
 *    machine, logging, the Real values held in C in step mode, values of each type, stepping and
 *    FMU states. Statuses are the FMI status numbers, which FMI 2.0 and 3.0 share (OK 0, Warning 1,
 *    Discard 2, Error 3, Fatal 4).
 *
 * A binding turns its standard's calls into these, with its own function names in every message. */
#ifndef FCHEV_RUNTIME_H
#define FCHEV_RUNTIME_H

#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>
#include <wchar.h>

#define EXPORT __attribute__((visibility("default")))

/* ---- the Python C-API (python_binding.c) ------------------------------------------------------- */
typedef struct _object PyObject;
typedef int PyGILState_STATE;

typedef struct {
    int bound;
    int owned; /* this library started the interpreter */
    char version[32];
    char executable[4096];
    char skipped[4096]; /* why $FCHEV_FMU_PYTHON was passed over for a later interpreter ("" if it was not) */
    int (*Py_IsInitialized)(void);
    const char *(*Py_GetVersion)(void);
    void (*Py_InitializeEx)(int);
    void (*Py_SetProgramName)(const wchar_t *);
    void (*Py_SetPythonHome)(const wchar_t *);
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
    PyObject *helper; /* the runtime's Python helper module */
} PythonApi;

extern PythonApi py;

/* Bind this library to an interpreter once (the first instantiation); `why` explains a failure. */
int bind_python(const char *resources, char *why, size_t n);
PyObject *call(PyObject *f, PyObject *const *args, size_t nargs);
/* The pending exception as text and an FMI status (helper.describe); clears it. GIL held. */
int exception_message(char *out, size_t n);
void drop(PyObject **p);

/* ---- instances (instance.c) --------------------------------------------------------------------- */
enum { RT_OK, RT_WARNING, RT_DISCARD, RT_ERROR, RT_FATAL };
enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR, ST_FATAL };
enum { T_REAL, T_INTEGER, T_BOOLEAN, T_STRING };

/* The log categories of the model description, as bits of a mask: messages of status OK are
 * "logAll" only; "logAll" switches every category. */
enum { LOG_OK = 1, LOG_WARNING = 2, LOG_DISCARD = 4, LOG_ERROR = 8, LOG_FATAL = 16, LOG_EVERY = 31 };

/* Where an instance's messages go: the host's logger, called the way its standard says. */
typedef struct Sink {
    void (*emit)(const struct Sink *sink, const char *instance, int status, const char *category, const char *text);
    void (*logger)(void);
    void *environment;
    /* the categories the host asked for (FMI 3.0: none while loggingOn is false, as the standard
     * says: "the logMessage callback function must not be called"); NULL: every message (2.0) */
    const unsigned *mask;
} Sink;

/* The names of a binding's calls, for messages. */
typedef struct {
    const char *get[4], *set[4]; /* by type: Real, Integer, Boolean, String */
    const char *exit_initialization;
} CallNames;

#define VR_CACHE_SLOTS 4
#define VR_CACHE_MAX 64

typedef struct {
    size_t n;
    uint32_t vr[VR_CACHE_MAX];
    PyObject *tuple;
} VrCache;

/* The Real inputs and outputs the runtime holds in C while the instance is in step mode, so that a
 * host's set and get calls do not each enter Python. Inputs set are kept until the slave next runs
 * (a step, a read of an output that follows them, any other call into the slave) and are then
 * handed over in one call; outputs are read from the slave in one call and served until a step or a
 * set input makes them stale. Which output follows the inputs within a step is what the model
 * description's ModelStructure declares (helper.real_io), so a read after a set sees the new input
 * exactly where the FMU says it does. */
typedef struct {
    int ready; /* the layout was read (when initialisation ended) */
    size_t n_in, n_out;
    uint32_t *in_vr, *out_vr, *flush_vr;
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
    char *token; /* the GUID (2.0) or instantiation token (3.0) */
    char *resources;
    Sink sink;
    const CallNames *calls;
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
    char **strings; /* string values returned, valid until the next call */
    size_t n_strings;
    int logged;         /* the worst status of the messages forwarded during the present call */
    unsigned log_mask;  /* the categories logged, when the binding's sink has a mask (FMI 3.0) */
    void **states;      /* the FMU states this instance handed out and has not freed */
    size_t n_states, cap_states;
} Instance;

void rt_log(const Sink *sink, const char *instance, int status, const char *category, const char *text);
__attribute__((format(printf, 3, 4))) void rt_error(const Sink *sink, const char *instance, const char *fmt, ...);
/* fmi3SetDebugLogging: every category on or off (no categories named), or the named ones; an
 * unknown name is an error naming the known ones. */
int rt_set_logging(Instance *c, const char *function, int on, size_t n, const char *const categories[]);
#define FAIL(inst, status, ...)                                                                               \
    do {                                                                                                      \
        rt_error(&(inst)->sink, (inst)->name, __VA_ARGS__);                                                   \
        return (status);                                                                                      \
    } while (0)

#define S(x) (1u << (x))
#define ANY_LIVE (S(ST_INSTANTIATED) | S(ST_INIT) | S(ST_STEP) | S(ST_TERMINATED) | S(ST_ERROR))
#define STATE_CALLS (S(ST_INSTANTIATED) | S(ST_INIT) | S(ST_STEP) | S(ST_TERMINATED) | S(ST_ERROR))
/* A live instance in one of the allowed states, or the call returns the refusal. */
#define ENTER(function, allowed)                                                                              \
    Instance *c = rt_instance_of(instance_pointer);                                                          \
    int _st = rt_check(c, function, allowed);                                                                 \
    if (_st != RT_OK)                                                                                         \
        return _st;

Instance *rt_instance_of(void *pointer);
int rt_check(Instance *c, const char *function, unsigned allowed);

/* A resource location as a path: file:///path, file:/path or a plain path, %XX decoded, trailing
 * slashes dropped (malloc'd). */
char *rt_resource_path(const char *location);
/* A new instance of the FMU whose resources folder is `resources`, with Python bound and the slave
 * made; NULL after logging why. `token_attribute` names the model description's attribute the
 * host's `token` must equal ("guid", "instantiationToken"). */
Instance *rt_instantiate(const char *function, const char *name, const char *token, const char *token_attribute,
                         const char *resources, int visible, int logging_on, Sink sink, const CallNames *calls);
void rt_free(Instance *c);
int rt_setup_experiment(Instance *c, const char *function, int tolerance_defined, double tolerance,
                        double start_time, int stop_defined, double stop_time);
int rt_enter_initialization(Instance *c, const char *function);
int rt_exit_initialization(Instance *c, const char *function);
int rt_terminate(Instance *c, const char *function);
int rt_reset(Instance *c, const char *function);
/* Values of one type: Real double, Integer int32_t, Boolean int (0 or 1), String const char *. */
int rt_get(Instance *c, int type, const uint32_t vr[], size_t n, void *out);
int rt_set(Instance *c, int type, const uint32_t vr[], size_t n, const void *values);
/* One step from the FMU's time t by h; RT_DISCARD when the model refuses the step. */
int rt_do_step(Instance *c, const char *function, double t, double h);
int rt_get_state(Instance *c, const char *function, void **state);
int rt_set_state(Instance *c, const char *function, void *state);
int rt_free_state(Instance *c, const char *function, void **state);
int rt_serialized_size(Instance *c, const char *function, void *state, size_t *size);
int rt_serialize(Instance *c, const char *function, void *state, uint8_t *out, size_t size);
int rt_deserialize(Instance *c, const char *function, const uint8_t *data, size_t size, void **state);

#endif
