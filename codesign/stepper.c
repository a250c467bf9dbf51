/* One FMI 2.0 co-simulation step in one call: the inputs set, fmi2DoStep,
 * the outputs read and checked finite.  Called by codesign.stepper through
 * ctypes, so that a control step pays for one crossing from Python into C
 * instead of three (issue 16: Python's share of a closed-loop step).  The
 * FMU's functions come in as pointers: this library links against nothing
 * but libm. */
#include <math.h>
#include <stddef.h>

typedef int (*set_real_fn)(void *, const unsigned int *, size_t, const double *);
typedef int (*do_step_fn)(void *, double, double, int);

/* Mirrored field by field by codesign.stepper.Fmi2Step. */
typedef struct {
    void *component;
    set_real_fn set_real;
    set_real_fn get_real;
    do_step_fn do_step;
    const unsigned int *input_refs;
    size_t n_inputs;
    const double *inputs;
    const unsigned int *output_refs;
    size_t n_outputs;
    double *outputs;
} codesign_fmi2_step_t;

/* The calls, as numbered in the return code. */
enum { CALL_SET_REAL = 1, CALL_DO_STEP = 2, CALL_GET_REAL = 3, NOT_FINITE = 4 };

/* 0 when every call returned ok or warning and every output is finite;
 * else 8 * call + the FMI status of that call (NOT_FINITE: status 0).  The
 * calls after a failed one are not made. */
int codesign_fmi2_step(codesign_fmi2_step_t *s, double time, double dt, int set_inputs)
{
    int status;
    if (set_inputs) {
        status = s->set_real(s->component, s->input_refs, s->n_inputs, s->inputs);
        if (status > 1)
            return 8 * CALL_SET_REAL + status;
    }
    status = s->do_step(s->component, time, dt, 1);
    if (status > 1)
        return 8 * CALL_DO_STEP + status;
    if (s->n_outputs) {
        status = s->get_real(s->component, s->output_refs, s->n_outputs, s->outputs);
        if (status > 1)
            return 8 * CALL_GET_REAL + status;
    }
    for (size_t i = 0; i < s->n_outputs; ++i)
        if (!isfinite(s->outputs[i]))
            return 8 * NOT_FINITE;
    return 0;
}
