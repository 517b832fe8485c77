/* The master's stepping loop in C: the same steps as CoSimulation.run's Python loop, one call for
 * many communication steps instead of some thirty ctypes calls and their Python around them per
 * step. It only moves numbers between the FMUs' FMI functions and the master's buffers: which
 * instance steps when, what is copied where and every status check are decided by the Python side
 * and laid out in the structures below (orchestrator/masters/native_loop.py builds them).
 *
 * A step k (time t = k*h): Jacobi first sets every due instance's inputs; then each due instance
 * (k % multiple == 0) in order: inputs (Gauss-Seidel), fmi2DoStep(t, h*multiple), all its Real
 * outputs into `dest` (the shared buffer, or its held copy when multi-rate); multi-rate outputs
 * published at the end of their step; the algebraic-loop instances exchanged `iterations` times;
 * the per-step record (step row k+1 at buffer row k+1-row0: the buffer holds the rows from row0 on);
 * at the output interval the interval record with the discrete outputs. Indices and counts are
 * int64_t, as the numpy arrays that hold them, on every platform. */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

/* FMI 2.0's calls, and FMI 3.0's, which take the number of values after the values and report a
 * step's outcome through pointers */
typedef int (*set_real_t)(void *, const unsigned *, size_t, const double *);
typedef int (*get_real_t)(void *, const unsigned *, size_t, double *);
typedef int (*get_int_t)(void *, const unsigned *, size_t, int *);
typedef int (*do_step_t)(void *, double, double, int);
typedef int (*set_float64_t)(void *, const unsigned *, size_t, const double *, size_t);
typedef int (*get_float64_t)(void *, const unsigned *, size_t, double *, size_t);
typedef int (*get_values_t)(void *, const unsigned *, size_t, void *, size_t);
typedef int (*do_step3_t)(void *, double, double, bool, bool *, bool *, bool *, double *);

typedef struct {
    void *component;
    void *set_real; /* fmi2SetReal or fmi3SetFloat64 */
    void *get_real; /* fmi2GetReal or fmi3GetFloat64 */
    void *do_step;  /* fmi2DoStep or fmi3DoStep */
    int64_t multiple;
    size_t n_in;
    const unsigned *in_vr;
    double *in_buf;
    const int64_t *src; /* each input's place in `values` */
    size_t n_out;
    const unsigned *out_vr;
    double *dest;   /* where a step's outputs go */
    double *public_; /* its place in `values` */
    size_t n_discrete_calls;
    void *discrete_get[2];
    const unsigned *discrete_vr[2];
    size_t discrete_n[2];
    int *discrete_buf[2];
    int fmi3;              /* the FMU is FMI 3.0 */
    int discrete_widen[2]; /* FMI 3.0 Booleans: one byte each in the buffer, widened to int */
} Slot;

static int set_real(Slot *s, const unsigned *vr, size_t n, const double *v)
{
    return s->fmi3 ? ((set_float64_t)s->set_real)(s->component, vr, n, v, n)
                   : ((set_real_t)s->set_real)(s->component, vr, n, v);
}

static int get_real(Slot *s, const unsigned *vr, size_t n, double *v)
{
    return s->fmi3 ? ((get_float64_t)s->get_real)(s->component, vr, n, v, n)
                   : ((get_real_t)s->get_real)(s->component, vr, n, v);
}

static int do_step(Slot *s, double t, double h)
{
    if (!s->fmi3)
        return ((do_step_t)s->do_step)(s->component, t, h, 1);
    bool event, terminate, early;
    double last;
    return ((do_step3_t)s->do_step)(s->component, t, h, true, &event, &terminate, &early, &last);
}

static int get_discrete(Slot *s, size_t c)
{
    size_t n = s->discrete_n[c];
    int *buf = s->discrete_buf[c];
    if (!s->fmi3)
        return ((get_int_t)s->discrete_get[c])(s->component, s->discrete_vr[c], n, buf);
    int status = ((get_values_t)s->discrete_get[c])(s->component, s->discrete_vr[c], n, buf, n);
    if (s->discrete_widen[c]) /* from the last: int j (bytes 4j..4j+3) never covers an unread bool */
        for (size_t j = n; j-- > 0;)
            buf[j] = ((const bool *)buf)[j];
    return status;
}

typedef struct {
    int64_t step;   /* the step that failed */
    int slot;    /* which instance */
    int call;    /* 0 fmi2SetReal, 1 fmi2DoStep, 2 fmi2GetReal, 3 discrete get */
    int status;
    double time;
} Failure;

static int pull(Slot *s, const double *values)
{
    if (!s->n_in)
        return 0;
    for (size_t j = 0; j < s->n_in; j++)
        s->in_buf[j] = values[s->src[j]];
    return set_real(s, s->in_vr, s->n_in, s->in_buf);
}

#define CHECK(expr, slot_index, call_code, t)                                                                 \
    do {                                                                                                      \
        int _status = (expr);                                                                                 \
        if (_status > 1) {                                                                                    \
            failure->step = k;                                                                                \
            failure->slot = (slot_index);                                                                     \
            failure->call = (call_code);                                                                      \
            failure->status = _status;                                                                        \
            failure->time = (t);                                                                              \
            return 1;                                                                                         \
        }                                                                                                     \
    } while (0)

/* Steps k0 .. k1-1. Returns 0, or 1 with `failure` filled. */
int fchev_step_loop(Slot *slots, int n_slots, const int *loop, int n_loop, int iterations, int jacobi,
                    double *values, size_t n_values, const int64_t *hot, size_t n_hot, double *step_time,
                    double *step_rows, int64_t every, double *interval_time, double *interval_rows,
                    size_t interval_width, int64_t *interval_count, int64_t row0, int64_t k0, int64_t k1, double h,
                    Failure *failure)
{
    for (int64_t k = k0; k < k1; k++) {
        double t = k * h;
        if (jacobi)
            for (int i = 0; i < n_slots; i++)
                if (k % slots[i].multiple == 0)
                    CHECK(pull(&slots[i], values), i, 0, t);
        for (int i = 0; i < n_slots; i++) {
            Slot *s = &slots[i];
            if (k % s->multiple)
                continue;
            if (!jacobi)
                CHECK(pull(s, values), i, 0, t);
            CHECK(do_step(s, t, h * s->multiple), i, 1, t);
            if (s->n_out)
                CHECK(get_real(s, s->out_vr, s->n_out, s->dest), i, 2, t);
        }
        for (int i = 0; i < n_slots; i++)
            if (slots[i].multiple > 1 && (k + 1) % slots[i].multiple == 0)
                memcpy(slots[i].public_, slots[i].dest, slots[i].n_out * sizeof(double));
        for (int it = 0; it < iterations; it++)
            for (int j = 0; j < n_loop; j++) {
                Slot *s = &slots[loop[j]];
                CHECK(pull(s, values), loop[j], 0, t + h);
                if (s->n_out)
                    CHECK(get_real(s, s->out_vr, s->n_out, s->public_), loop[j], 2, t + h);
            }
        step_time[k + 1 - row0] = t + h;
        double *row = step_rows + (size_t)(k + 1 - row0) * n_hot;
        for (size_t j = 0; j < n_hot; j++)
            row[j] = values[hot[j]];
        if ((k + 1) % every == 0) {
            int64_t r = (*interval_count)++;
            interval_time[r] = t + h;
            double *out = interval_rows + (size_t)r * interval_width;
            memcpy(out, values, n_values * sizeof(double));
            size_t col = n_values;
            for (int i = 0; i < n_slots; i++) {
                Slot *s = &slots[i];
                for (size_t c = 0; c < s->n_discrete_calls; c++) {
                    CHECK(get_discrete(s, c), i, 3, t + h);
                    for (size_t j = 0; j < s->discrete_n[c]; j++)
                        out[col++] = s->discrete_buf[c][j];
                }
            }
        }
    }
    return 0;
}
