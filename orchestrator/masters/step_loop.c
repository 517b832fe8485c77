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
#include <stddef.h>
#include <stdint.h>
#include <string.h>

typedef int (*set_real_t)(void *, const unsigned *, size_t, const double *);
typedef int (*get_real_t)(void *, const unsigned *, size_t, double *);
typedef int (*get_int_t)(void *, const unsigned *, size_t, int *);
typedef int (*do_step_t)(void *, double, double, int);

typedef struct {
    void *component;
    set_real_t set_real;
    get_real_t get_real;
    do_step_t do_step;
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
    get_int_t discrete_get[2];
    const unsigned *discrete_vr[2];
    size_t discrete_n[2];
    int *discrete_buf[2];
} Slot;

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
    return s->set_real(s->component, s->in_vr, s->n_in, s->in_buf);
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
            CHECK(s->do_step(s->component, t, h * s->multiple, 1), i, 1, t);
            if (s->n_out)
                CHECK(s->get_real(s->component, s->out_vr, s->n_out, s->dest), i, 2, t);
        }
        for (int i = 0; i < n_slots; i++)
            if (slots[i].multiple > 1 && (k + 1) % slots[i].multiple == 0)
                memcpy(slots[i].public_, slots[i].dest, slots[i].n_out * sizeof(double));
        for (int it = 0; it < iterations; it++)
            for (int j = 0; j < n_loop; j++) {
                Slot *s = &slots[loop[j]];
                CHECK(pull(s, values), loop[j], 0, t + h);
                if (s->n_out)
                    CHECK(s->get_real(s->component, s->out_vr, s->n_out, s->public_), loop[j], 2, t + h);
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
                    CHECK(s->discrete_get[c](s->component, s->discrete_vr[c], s->discrete_n[c], s->discrete_buf[c]),
                          i, 3, t + h);
                    for (size_t j = 0; j < s->discrete_n[c]; j++)
                        out[col++] = s->discrete_buf[c][j];
                }
            }
        }
    }
    return 0;
}
