/* One FMU instance over its pythonfmu slave, for any FMI binding (see runtime.h).
 *
 *  - Lifetime. An instance's memory is kept after it is freed as a marked tombstone, so a second
 *    free or a call on a freed or failed instance is answered with an error instead of touching
 *    freed memory.
 *  - Errors. Every failure goes to the host's logger whatever loggingOn says (loggingOn only gates
 *    messages of status OK). A Python exception in the model is Error (the instance is intact and
 *    can be restored from a saved state, reset or freed); Fatal is kept for a broken interpreter
 *    (MemoryError, SystemError) and failures of this runtime itself.
 *  - The FMI contract. Calls out of order, a step that is not finite and positive, a communication
 *    point that is not the FMU's time, a step past the stop time, and an FMU state of another FMU are
 *    refused with Error. */
#define _GNU_SOURCE
#include <fcntl.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "runtime.h"

#define INSTANCE_LIVE 0x46434845u  /* "FCHE" */
#define INSTANCE_FREED 0x44454144u /* "DEAD" */
#define STATE_MAGIC 0x53544154u    /* "STAT" */
#define SERIAL_MAGIC "FCHEVST1"

static const char *STATE_NAMES[] = {"instantiated", "initialization mode", "step mode", "terminated",
                                    "error", "fatal"};

typedef struct {
    uint32_t magic;
    char *token;
    PyObject *state;
} SavedState;

/* ---- logging ------------------------------------------------------------------------------- */
static unsigned category_bit(int status)
{
    switch (status) {
    case RT_OK: return LOG_OK;
    case RT_WARNING: return LOG_WARNING;
    case RT_DISCARD: return LOG_DISCARD;
    case RT_ERROR: return LOG_ERROR;
    default: return LOG_FATAL;
    }
}

/* Every error an FMU logs also goes, when $FCHEV_FMU_FAILURE_LOG names a file, to that file (one
 * line each, appended; a link is not followed): for hosts that do not act on an FMU's status or show
 * its log (ecos runs on past a failed step without a word), and whatever the logging settings. */
static void failure_file(const char *instance, const char *text)
{
    const char *path = getenv("FCHEV_FMU_FAILURE_LOG");
    if (!path || !*path)
        return;
    int fd = open(path, O_WRONLY | O_APPEND | O_CREAT | O_NOFOLLOW | O_CLOEXEC, 0600);
    if (fd < 0)
        return;
    char line[8600];
    int n = snprintf(line, sizeof line, "%s: %s\n", instance && *instance ? instance : "FMU", text);
    if (n > 0)
        (void)!write(fd, line, (size_t)n < sizeof line ? (size_t)n : sizeof line - 1);
    close(fd);
}

void rt_log(const Sink *sink, const char *instance, int status, const char *category, const char *text)
{
    if (status >= RT_ERROR)
        failure_file(instance, text);
    if (sink && sink->mask && !(*sink->mask & category_bit(status)))
        return; /* a category the host did not ask for */
    if (!sink || !sink->emit || !sink->logger)
        fprintf(stderr, "%s [%s]: %s\n", instance && *instance ? instance : "FMU", category, text);
    else
        sink->emit(sink, instance ? instance : "", status, category, text);
}

static const char *category_of(int status)
{
    switch (status) {
    case RT_WARNING: return "logStatusWarning";
    case RT_DISCARD: return "logStatusDiscard";
    case RT_ERROR: return "logStatusError";
    case RT_FATAL: return "logStatusFatal";
    default: return "logAll";
    }
}

void rt_error(const Sink *sink, const char *instance, const char *fmt, ...)
{
    char text[8192];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    rt_log(sink, instance, RT_ERROR, "logStatusError", text);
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
            int status = (int)py.PyLong_AsLong(st);
            const char *category = py.PyUnicode_AsUTF8(cat), *text = py.PyUnicode_AsUTF8(msg);
            if (category && text && (status != RT_OK || c->logging_on))
                rt_log(&c->sink, c->name, status, category, text);
            if (status == RT_WARNING && c->logged < RT_WARNING)
                c->logged = RT_WARNING; /* a warning logged is a warning returned */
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
static int python_failed(Instance *c, const char *function)
{
    char text[8192];
    int status = exception_message(text, sizeof text);
    drain_log(c);
    char line[8400];
    snprintf(line, sizeof line, "%s failed: %s", function, text);
    rt_log(&c->sink, c->name, status, category_of(status), line);
    c->state = status == RT_FATAL ? ST_FATAL : ST_ERROR;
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
Instance *rt_instance_of(void *pointer)
{
    Instance *c = pointer;
    if (!c || (c->magic != INSTANCE_LIVE && c->magic != INSTANCE_FREED))
        return NULL;
    return c;
}

int rt_check(Instance *c, const char *function, unsigned allowed)
{
    if (!c)
        return RT_ERROR;
    if (c->magic == INSTANCE_FREED) {
        fprintf(stderr, "%s: %s called on a freed instance\n", c->name, function);
        return RT_ERROR;
    }
    if (!(allowed & (1u << c->state))) {
        rt_error(&c->sink, c->name, "%s is not allowed in state '%s'%s", function, STATE_NAMES[c->state],
                 c->state >= ST_ERROR ? " (an earlier call failed)" : "");
        return RT_ERROR;
    }
    c->logged = RT_OK;
    return RT_OK;
}

/* A call's status: a call that succeeded but logged a warning returns the warning. */
static int with_logged(const Instance *c, int status)
{
    return status == RT_OK && c->logged == RT_WARNING ? RT_WARNING : status;
}

static PyObject *vr_tuple(Instance *c, int direction, const uint32_t vr[], size_t n)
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

static int held_role(const Held *h, uint32_t vr) { return vr < h->n_role ? h->role[vr] : 0; }

/* Copy the items of a Python sequence of n value references into vr; 0 on a bad item. */
static int read_refs(PyObject *seq, size_t n, uint32_t *vr)
{
    for (size_t k = 0; k < n; k++) {
        PyObject *item = py.PySequence_GetItem(seq, (ssize_t)k);
        long v = item ? py.PyLong_AsLong(item) : -1;
        if (item)
            py.Py_DecRef(item);
        if (v < 0 || (unsigned long)v >= HELD_MAX_VR)
            return 0;
        vr[k] = (uint32_t)v;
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
        uint32_t top = 0;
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
    snprintf(line, sizeof line, "%s: %s; every value goes through Python", c->calls->exit_initialization, text);
    rt_log(&c->sink, c->name, RT_WARNING, "logStatusWarning", line);
}

/* Hand the inputs set since the slave last ran to it, in one call; GIL held. `function` names the
 * call that needed them, for the message if the slave refuses them. */
static int held_flush(Instance *c, const char *function)
{
    Held *h = &c->held;
    if (!h->pending)
        return RT_OK;
    h->pending = 0;
    char label[96];
    snprintf(label, sizeof label, "%s (its inputs, handed to the model at %s)", c->calls->set[T_REAL], function);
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
    int status = r ? RT_OK : (c->state == ST_FATAL ? RT_FATAL : RT_ERROR);
    if (r)
        py.Py_DecRef(r);
    py.Py_DecRef(refs);
    py.Py_DecRef(list);
    return status;
}

/* The slave's Real outputs, read in one call after the pending inputs; GIL held. */
static int held_refresh(Instance *c)
{
    Held *h = &c->held;
    int status = held_flush(c, c->calls->get[T_REAL]);
    if (status != RT_OK)
        return status;
    PyObject *args[1] = {h->out_refs};
    PyObject *r = call_slave(c, c->m_get[0], args, 1, c->calls->get[T_REAL]);
    if (!r)
        return c->state == ST_FATAL ? RT_FATAL : RT_ERROR;
    if (py.PySequence_Size(r) != (ssize_t)h->n_out) {
        py.PyErr_Clear();
        py.Py_DecRef(r);
        rt_error(&c->sink, c->name, "%s: the model returned the wrong number of values", c->calls->get[T_REAL]);
        return RT_ERROR;
    }
    for (size_t k = 0; k < h->n_out; k++) {
        PyObject *item = py.PySequence_GetItem(r, (ssize_t)k);
        h->out_val[k] = item ? py.PyFloat_AsDouble(item) : 0.0;
        if (item)
            py.Py_DecRef(item);
    }
    py.Py_DecRef(r);
    if (py.PyErr_Occurred())
        return python_failed(c, c->calls->get[T_REAL]);
    h->outputs_valid = h->follows_valid = 1;
    return RT_OK;
}

/* The held outputs are no longer the slave's (a step, a restored state, a value set through Python). */
static void held_stale(Instance *c) { c->held.outputs_valid = c->held.follows_valid = 0; }

/* A get of Real outputs only, in step mode: served from the held values. Returns 0 when the call is
 * not of that kind (then it goes through Python). */
static int held_get(Instance *c, const uint32_t vr[], size_t n, double value[], int *status)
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
    *status = RT_OK;
    if (!h->outputs_valid || (follows && !h->follows_valid)) {
        PyGILState_STATE g = py.PyGILState_Ensure();
        *status = held_refresh(c);
        py.PyGILState_Release(g);
        if (*status != RT_OK)
            return 1;
    }
    for (size_t k = 0; k < n; k++)
        value[k] = h->out_val[-held_role(h, vr[k]) - 1];
    return 1;
}

/* A set of Real inputs only, in step mode: held until the slave next runs. Returns 0 when the call
 * is not of that kind. */
static int held_set(Instance *c, const uint32_t vr[], size_t n, const double value[])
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
/* ---- life cycle ----------------------------------------------------------------------------- */
char *rt_resource_path(const char *location)
{
    const char *p = location;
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

/* The token of the FMU's modelDescription.xml beside its resources folder (attribute `attribute`),
   compared with the one the host passes: an instance of another build (or another FMU) is refused.
   1: it matches, or the model description cannot be read (a host that unpacked only the binary and
   resources); 0: it differs, with the reason in why. */
static int token_matches(const char *resources, const char *attribute, const char *token, char *why, size_t n)
{
    char path[4096], key[64];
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
    snprintf(key, sizeof key, " %s=\"", attribute);
    const char *at = strstr(head, key);
    if (!at)
        return 1;
    at += strlen(key);
    const char *end = strchr(at, '"');
    if (!end)
        return 1;
    size_t glen = (size_t)(end - at);
    if (strlen(token) == glen && strncmp(at, token, glen) == 0)
        return 1;
    snprintf(why, n, "the %s %s does not match this FMU's model description (%.*s): the host's model "
             "description belongs to another build", attribute, token, (int)(glen < 200 ? glen : 200), at);
    return 0;
}

Instance *rt_instantiate(const char *function, const char *name, const char *token, const char *token_attribute,
                         const char *resources, int visible, int logging_on, Sink sink, const CallNames *calls)
{
    Instance *c = calloc(1, sizeof *c);
    if (!c) {
        rt_error(&sink, name, "%s: out of memory", function);
        return NULL;
    }
    c->sink = sink;
    if (sink.mask) { /* the instance's own categories from now on, starting as instantiation set them */
        c->log_mask = *sink.mask;
        c->sink.mask = &c->log_mask;
    }
    c->calls = calls;
    c->name = strdup(name);
    c->token = strdup(token ? token : "");
    c->resources = strdup(resources);
    c->visible = visible;
    c->logging_on = logging_on;
    char why[12288];
    if (!c->name || !c->token || !c->resources) {
        rt_error(&sink, name, "%s: out of memory", function);
        return NULL;
    }
    if (!token_matches(c->resources, token_attribute, c->token, why, sizeof why)) {
        rt_error(&sink, name, "%s: %s", function, why);
        free(c->name);
        free(c->token);
        free(c->resources);
        free(c);
        return NULL;
    }
    if (!bind_python(c->resources, why, sizeof why)) {
        rt_error(&sink, name, "%s: %s", function, why);
        return NULL; /* c is left allocated: it never reached the host */
    }
    if (py.skipped[0]) { /* a warning whether logging is on or not: the user asked for another Python */
        char text[8600];
        snprintf(text, sizeof text, "%s; this FMU runs Python %s from %s instead", py.skipped, py.version,
                 py.executable);
        rt_log(&sink, name, RT_WARNING, "logStatusWarning", text);
    }
    if (logging_on) {
        char text[4400];
        if (py.owned)
            snprintf(text, sizeof text, "Python %s started by this FMU's runtime from %s", py.version, py.executable);
        else
            snprintf(text, sizeof text, "Python %s, already running in this process", py.version);
        rt_log(&sink, name, RT_OK, "logAll", text);
    }
    PyGILState_STATE g = py.PyGILState_Ensure();
    int ok = create_slave(c);
    if (!ok) {
        char text[8192];
        exception_message(text, sizeof text);
        release_slave(c);
        rt_error(&sink, name, "%s: %s", function, text);
    } else {
        drain_log(c);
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

void rt_free(Instance *c)
{
    PyGILState_STATE g = py.PyGILState_Ensure();
    for (size_t k = 0; k < c->n_states; k++) { /* the states the host did not free go with it */
        SavedState *st = c->states[k];
        drop(&st->state);
        free(st->token);
        st->magic = 0;
        free(st);
    }
    free(c->states);
    c->states = NULL;
    c->n_states = c->cap_states = 0;
    release_slave(c);
    py.PyGILState_Release(g);
    free_strings(c);
    free(c->resources);
    c->resources = NULL;
    c->magic = INSTANCE_FREED; /* the struct stays: a later call on it is refused, not a crash */
}

int rt_setup_experiment(Instance *c, const char *function, int tolerance_defined, double tolerance,
                        double start_time, int stop_defined, double stop_time)
{
    if (!isfinite(start_time))
        FAIL(c, RT_ERROR, "%s: start time %g is not finite", function, start_time);
    if (stop_defined && !(stop_time >= start_time))
        FAIL(c, RT_ERROR, "%s: stop time %g is before the start time %g", function, stop_time, start_time);
    c->start_time = c->time = start_time;
    c->stop_defined = stop_defined;
    c->stop_time = stop_time;
    PyGILState_STATE g = py.PyGILState_Ensure();
    PyObject *m = py.PyObject_GetAttrString(c->slave, "setup_experiment");
    PyObject *args[3] = {py.PyFloat_FromDouble(start_time), stop_defined ? py.PyFloat_FromDouble(stop_time) : py.None,
                         tolerance_defined ? py.PyFloat_FromDouble(tolerance) : py.None};
    if (!stop_defined)
        py.Py_IncRef(py.None);
    if (!tolerance_defined)
        py.Py_IncRef(py.None);
    PyObject *r = m ? call_slave(c, m, args, 3, function) : NULL;
    int status = r ? RT_OK : (m ? (c->state == ST_FATAL ? RT_FATAL : RT_ERROR) : python_failed(c, function));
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
static int simple_call(Instance *c, const char *method, const char *function, int next)
{
    PyGILState_STATE g = py.PyGILState_Ensure();
    int status = held_flush(c, function);
    if (status != RT_OK) {
        py.PyGILState_Release(g);
        return status;
    }
    PyObject *m = py.PyObject_GetAttrString(c->slave, method);
    if (!m) {
        status = python_failed(c, function);
    } else {
        PyObject *r = call_slave(c, m, NULL, 0, function);
        status = r ? RT_OK : (c->state == ST_FATAL ? RT_FATAL : RT_ERROR);
        if (r) {
            py.Py_DecRef(r);
            c->state = next;
        }
        py.Py_DecRef(m);
    }
    py.PyGILState_Release(g);
    return status;
}

int rt_enter_initialization(Instance *c, const char *function)
{
    return simple_call(c, "enter_initialization_mode", function, ST_INIT);
}

int rt_exit_initialization(Instance *c, const char *function)
{
    int status = simple_call(c, "exit_initialization_mode", function, ST_STEP);
    if (status == RT_OK) {
        PyGILState_STATE g = py.PyGILState_Ensure();
        held_read(c);
        py.PyGILState_Release(g);
    }
    return with_logged(c, status);
}

int rt_terminate(Instance *c, const char *function)
{
    if (c->state == ST_ERROR) {
        c->state = ST_TERMINATED;
        return RT_OK;
    }
    return simple_call(c, "terminate", function, ST_TERMINATED);
}

int rt_reset(Instance *c, const char *function)
{
    PyGILState_STATE g = py.PyGILState_Ensure();
    release_slave(c);
    int status = RT_OK;
    if (!create_slave(c)) {
        python_failed(c, function);
        c->state = ST_FATAL;
        status = RT_FATAL;
    } else {
        c->state = ST_INSTANTIATED;
        c->time = c->start_time = 0.0;
        c->stop_defined = 0;
    }
    py.PyGILState_Release(g);
    return status;
}

/* ---- values --------------------------------------------------------------------------------- */
int rt_get(Instance *c, int type, const uint32_t vr[], size_t n, void *out)
{
    const char *function = c->calls->get[type];
    if (n == 0)
        return RT_OK;
    if (!vr || !out)
        FAIL(c, RT_ERROR, "%s: NULL value-reference or value array", function);
    int status = RT_OK;
    if (type == T_REAL && held_get(c, vr, n, out, &status))
        return status;
    PyGILState_STATE g = py.PyGILState_Ensure();
    PyObject *r = NULL;
    if ((status = held_flush(c, function)) != RT_OK)
        goto done;
    PyObject *refs = vr_tuple(c, 0, vr, n);
    PyObject *args[1] = {refs};
    r = refs ? call_slave(c, c->m_get[type], args, 1, function) : NULL;
    if (refs)
        py.Py_DecRef(refs);
    if (!r) {
        status = c->state == ST_FATAL ? RT_FATAL : RT_ERROR;
        goto done;
    }
    if (py.PySequence_Size(r) != (ssize_t)n) {
        py.PyErr_Clear();
        rt_error(&c->sink, c->name, "%s: the model returned the wrong number of values", function);
        status = RT_ERROR;
        goto done;
    }
    if (type == T_STRING)
        free_strings(c);
    if (type == T_STRING && !(c->strings = calloc(n, sizeof(char *)))) {
        status = RT_ERROR;
        goto done;
    }
    for (size_t k = 0; k < n; k++) {
        PyObject *item = py.PySequence_GetItem(r, (ssize_t)k);
        if (!item) {
            status = python_failed(c, function);
            goto done;
        }
        switch (type) {
        case T_REAL: ((double *)out)[k] = py.PyFloat_AsDouble(item); break;
        case T_INTEGER: ((int32_t *)out)[k] = (int32_t)py.PyLong_AsLong(item); break;
        case T_BOOLEAN: ((int *)out)[k] = py.PyObject_IsTrue(item) > 0; break;
        default: {
            const char *s = py.PyUnicode_AsUTF8(item);
            c->strings[k] = strdup(s ? s : "");
            c->n_strings = k + 1;
            ((const char **)out)[k] = c->strings[k];
        }
        }
        py.Py_DecRef(item);
    }
    if (py.PyErr_Occurred())
        status = python_failed(c, function);
done:
    if (r)
        py.Py_DecRef(r);
    py.PyGILState_Release(g);
    return status;
}

int rt_set(Instance *c, int type, const uint32_t vr[], size_t n, const void *values)
{
    const char *function = c->calls->set[type];
    if (n == 0)
        return RT_OK;
    if (!vr || !values)
        FAIL(c, RT_ERROR, "%s: NULL value-reference or value array", function);
    if (type == T_REAL && held_set(c, vr, n, values))
        return RT_OK;
    PyGILState_STATE g = py.PyGILState_Ensure();
    int status = held_flush(c, function);
    held_stale(c);
    if (status != RT_OK) {
        py.PyGILState_Release(g);
        return status;
    }
    PyObject *list = py.PyList_New((ssize_t)n);
    for (size_t k = 0; list && k < n; k++) {
        PyObject *item;
        switch (type) {
        case T_REAL: item = py.PyFloat_FromDouble(((const double *)values)[k]); break;
        case T_INTEGER: item = py.PyLong_FromLong(((const int32_t *)values)[k]); break;
        case T_BOOLEAN: item = py.PyBool_FromLong(((const int *)values)[k] != 0); break;
        default: {
            const char *s = ((const char *const *)values)[k];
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
    PyObject *r = refs ? call_slave(c, c->m_set[type], args, 2, function) : NULL;
    if (!r)
        status = (!list || !refs) ? python_failed(c, function) : (c->state == ST_FATAL ? RT_FATAL : RT_ERROR);
    else
        py.Py_DecRef(r);
    if (refs)
        py.Py_DecRef(refs);
    if (list)
        py.Py_DecRef(list);
    py.PyGILState_Release(g);
    return status;
}

/* ---- stepping ------------------------------------------------------------------------------- */
int rt_do_step(Instance *c, const char *function, double t, double h)
{
    if (!isfinite(h) || h <= 0.0)
        FAIL(c, RT_ERROR, "%s: the step size %g s must be finite and positive", function, h);
    if (!isfinite(t) || fabs(t - c->time) > 1e-9 * fmax(1.0, fabs(c->time)) + 1e-6 * h)
        FAIL(c, RT_ERROR, "%s: the communication point t = %.17g s is not the FMU's time %.17g s", function, t,
             c->time);
    if (c->stop_defined && t + h > c->stop_time + 1e-9 * fmax(1.0, fabs(c->stop_time)) + 1e-6 * h)
        FAIL(c, RT_ERROR, "%s: the step from %.17g s by %g s ends after the stop time %.17g s", function, t, h,
             c->stop_time);
    PyGILState_STATE g = py.PyGILState_Ensure();
    int status = held_flush(c, function);
    held_stale(c);
    if (status != RT_OK) {
        py.PyGILState_Release(g);
        return status;
    }
    PyObject *args[2] = {py.PyFloat_FromDouble(t), py.PyFloat_FromDouble(h)};
    if (!args[0] || !args[1]) {
        status = python_failed(c, function);
    } else {
        PyObject *r = call_slave(c, c->m_do_step, args, 2, function);
        if (!r) {
            status = c->state == ST_FATAL ? RT_FATAL : RT_ERROR;
        } else {
            int done = py.PyObject_IsTrue(r);
            py.Py_DecRef(r);
            if (done == 0) {
                status = RT_DISCARD;
            } else {
                status = RT_OK;
                c->time = t + h;
            }
        }
    }
    for (int k = 0; k < 2; k++)
        if (args[k])
            py.Py_DecRef(args[k]);
    py.PyGILState_Release(g);
    return with_logged(c, status);
}

/* ---- FMU state ------------------------------------------------------------------------------ */
/* The states an instance handed out are kept in its registry: a handle is looked up there before
 * anything it points to is read, so a bogus or freed one is refused, never dereferenced. */
static int state_index(const Instance *c, const void *s)
{
    for (size_t k = 0; s && k < c->n_states; k++)
        if (c->states[k] == s)
            return (int)k;
    return -1;
}

static int state_register(Instance *c, void *s)
{
    if (c->n_states == c->cap_states) {
        size_t cap = c->cap_states ? 2 * c->cap_states : 8;
        void **grown = realloc(c->states, cap * sizeof *grown);
        if (!grown)
            return 0;
        c->states = grown;
        c->cap_states = cap;
    }
    c->states[c->n_states++] = s;
    return 1;
}

static void state_unregister(Instance *c, const void *s)
{
    int k = state_index(c, s);
    if (k >= 0)
        c->states[k] = c->states[--c->n_states];
}

static SavedState *saved_state(Instance *c, void *s, const char *function)
{
    SavedState *st = s;
    if (state_index(c, s) < 0) { /* nothing it points to is read: it may point anywhere */
        rt_error(&c->sink, c->name,
                 "%s: not an FMU state of this instance (NULL, freed, made up, or another instance's or FMU's: "
                 "a state moves between instances serialised)",
                 function);
        return NULL;
    }
    if (st->magic != STATE_MAGIC) {
        rt_error(&c->sink, c->name, "%s: not an FMU state of this runtime (NULL, freed or foreign)", function);
        return NULL;
    }
    if (strcmp(st->token, c->token) != 0) {
        rt_error(&c->sink, c->name, "%s: the FMU state belongs to another FMU (token %s, this FMU %s)", function,
                 st->token, c->token);
        return NULL;
    }
    return st;
}

/* Keep a Python state object (reference taken over) as the host's FMU state in *out, in `reuse`
 * when given. */
static int keep_state(Instance *c, PyObject *state, SavedState *reuse, void **out)
{
    SavedState *st = reuse ? reuse : calloc(1, sizeof *st);
    if (!st) {
        py.Py_DecRef(state);
        return RT_ERROR;
    }
    if (!reuse && !state_register(c, st)) {
        free(st);
        py.Py_DecRef(state);
        return RT_ERROR;
    }
    st->magic = STATE_MAGIC;
    st->token = strdup(c->token);
    st->state = state;
    *out = st;
    return RT_OK;
}

int rt_get_state(Instance *c, const char *function, void **out)
{
    if (!out)
        FAIL(c, RT_ERROR, "%s: NULL state pointer", function);
    PyGILState_STATE g = py.PyGILState_Ensure();
    int status = held_flush(c, function);
    if (status != RT_OK) {
        py.PyGILState_Release(g);
        return status;
    }
    PyObject *f = py.PyObject_GetAttrString(py.helper, "get_state");
    PyObject *args[2] = {c->slave, py.PyFloat_FromDouble(c->time)};
    PyObject *r = f && args[1] ? call(f, args, 2) : NULL;
    if (f)
        py.Py_DecRef(f);
    if (args[1])
        py.Py_DecRef(args[1]);
    if (!r) {
        status = python_failed(c, function);
    } else {
        SavedState *old = state_index(c, *out) >= 0 ? *out : NULL; /* known before it is read */
        if (old) { /* update a state handed back in, as the standard allows */
            drop(&old->state);
            free(old->token);
        }
        status = keep_state(c, r, old, out);
    }
    py.PyGILState_Release(g);
    return status;
}

/* Apply a Python state object (helper.set_state, which restores and checks the time). */
static int apply_state(Instance *c, PyObject *state, const char *function)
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
    PyObject *time = py.PySequence_GetItem(r, 0), *initialised = py.PySequence_GetItem(r, 1);
    py.Py_DecRef(r);
    if (!time || !initialised) {
        drop(&time);
        drop(&initialised);
        return python_failed(c, function);
    }
    c->time = py.PyFloat_AsDouble(time);
    int warm = c->state == ST_INSTANTIATED && py.PyObject_IsTrue(initialised) == 1;
    drop(&time);
    drop(&initialised);
    if (c->state == ST_ERROR)
        c->state = ST_STEP;
    if (warm) { /* a state of an initialised FMU set right after instantiation: step mode at its time */
        c->state = ST_STEP;
        held_read(c);
    }
    return RT_OK;
}

int rt_set_state(Instance *c, const char *function, void *state)
{
    SavedState *st = saved_state(c, state, function);
    if (!st)
        return RT_ERROR;
    PyGILState_STATE g = py.PyGILState_Ensure();
    int status = apply_state(c, st->state, function);
    py.PyGILState_Release(g);
    return status;
}

int rt_free_state(Instance *c, const char *function, void **state)
{
    if (!state || !*state)
        return RT_OK;
    SavedState *st = saved_state(c, *state, function);
    if (!st)
        return RT_ERROR;
    PyGILState_STATE g = py.PyGILState_Ensure();
    drop(&st->state);
    py.PyGILState_Release(g);
    free(st->token);
    st->magic = 0;
    state_unregister(c, st);
    free(st);
    *state = NULL;
    return RT_OK;
}

/* Serialised: SERIAL_MAGIC, token, NUL, then the helper's bytes. */
static size_t serial_head(const Instance *c) { return sizeof SERIAL_MAGIC - 1 + strlen(c->token) + 1; }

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

int rt_serialized_size(Instance *c, const char *function, void *state, size_t *size)
{
    SavedState *st = saved_state(c, state, function);
    if (!st)
        return RT_ERROR;
    if (!size)
        FAIL(c, RT_ERROR, "%s: NULL size pointer", function);
    PyGILState_STATE g = py.PyGILState_Ensure();
    PyObject *b = state_bytes(c, st, function);
    char *data;
    ssize_t n = 0;
    int status = b && py.PyBytes_AsStringAndSize(b, &data, &n) == 0 ? RT_OK : RT_ERROR;
    *size = serial_head(c) + (size_t)n;
    if (b)
        py.Py_DecRef(b);
    py.PyGILState_Release(g);
    return status;
}

int rt_serialize(Instance *c, const char *function, void *state, uint8_t *out, size_t size)
{
    SavedState *st = saved_state(c, state, function);
    if (!st)
        return RT_ERROR;
    if (!out)
        FAIL(c, RT_ERROR, "%s: NULL buffer", function);
    PyGILState_STATE g = py.PyGILState_Ensure();
    PyObject *b = state_bytes(c, st, function);
    char *data;
    ssize_t n = 0;
    int status = RT_ERROR;
    size_t head = serial_head(c);
    if (b && py.PyBytes_AsStringAndSize(b, &data, &n) == 0) {
        if (size < head + (size_t)n) {
            rt_error(&c->sink, c->name, "%s: buffer of %zu bytes is too small (%zu needed)", function, size,
                     head + (size_t)n);
        } else {
            memcpy(out, SERIAL_MAGIC, sizeof SERIAL_MAGIC - 1);
            memcpy(out + sizeof SERIAL_MAGIC - 1, c->token, strlen(c->token) + 1);
            memcpy(out + head, data, (size_t)n);
            status = RT_OK;
        }
    }
    if (b)
        py.Py_DecRef(b);
    py.PyGILState_Release(g);
    return status;
}

int rt_deserialize(Instance *c, const char *function, const uint8_t *data, size_t size, void **out)
{
    size_t magic = sizeof SERIAL_MAGIC - 1, token = strlen(c->token);
    if (!data || !out || size < magic + token + 1 || memcmp(data, SERIAL_MAGIC, magic) != 0)
        FAIL(c, RT_ERROR, "%s: not a serialised state of this runtime", function);
    if (memcmp(data + magic, c->token, token + 1) != 0)
        FAIL(c, RT_ERROR, "%s: the serialised state belongs to another FMU (this FMU's token is %s)", function,
             c->token);
    PyGILState_STATE g = py.PyGILState_Ensure();
    size_t head = serial_head(c);
    PyObject *b = py.PyBytes_FromStringAndSize((const char *)data + head, (ssize_t)(size - head));
    PyObject *f = py.PyObject_GetAttrString(py.helper, "state_from_bytes");
    PyObject *args[2] = {c->slave, b};
    PyObject *r = b && f ? call(f, args, 2) : NULL;
    if (f)
        py.Py_DecRef(f);
    if (b)
        py.Py_DecRef(b);
    int status = r ? keep_state(c, r, NULL, out) : python_failed(c, function);
    py.PyGILState_Release(g);
    return status;
}

static const struct {
    const char *name;
    unsigned bits;
} CATEGORIES[] = {{"logStatusWarning", LOG_WARNING}, {"logStatusDiscard", LOG_DISCARD},
                  {"logStatusError", LOG_ERROR},     {"logStatusFatal", LOG_FATAL},
                  {"logAll", LOG_EVERY}};

int rt_set_logging(Instance *c, const char *function, int on, size_t n, const char *const categories[])
{
    c->logging_on = on;
    if (!c->sink.mask)
        return RT_OK; /* a binding without categories: loggingOn gates the messages of status OK */
    if (n == 0) {
        c->log_mask = on ? LOG_EVERY : 0;
        return RT_OK;
    }
    if (!categories)
        FAIL(c, RT_ERROR, "%s: %zu categories named but the array is NULL", function, n);
    unsigned bits = 0;
    for (size_t k = 0; k < n; k++) {
        size_t j = 0, known = sizeof CATEGORIES / sizeof CATEGORIES[0];
        while (j < known && !(categories[k] && strcmp(categories[k], CATEGORIES[j].name) == 0))
            j++;
        if (j == known)
            FAIL(c, RT_ERROR, "%s: unknown log category '%s'; this FMU's are logStatusWarning, logStatusDiscard, "
                 "logStatusError, logStatusFatal and logAll", function, categories[k] ? categories[k] : "(NULL)");
        bits |= CATEGORIES[j].bits;
    }
    c->log_mask = on ? c->log_mask | bits : c->log_mask & ~bits;
    return RT_OK;
}
