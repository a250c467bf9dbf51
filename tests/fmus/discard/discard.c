/* An unstable first-order plant x' = a x + u as an FMI 2.0 co-simulation
   FMU whose fmi2DoStep returns fmi2Discard, with a message through the
   logger, once |x| exceeds the parameter limit: the shape where some
   designs fail mid-run.  The slave cannot go on after a discard (the next
   fmi2DoStep is an error; fmi2GetBooleanStatus(fmi2Terminated) is true,
   fmi2GetRealStatus(fmi2LastSuccessfulTime) the end of the last good
   sub-step).  No units.  The fmi2 functions are tests/fmus/fmi2model. */
#include <math.h>

#include "fmi2model.h"

enum { VR_a = 1, VR_limit, VR_x0, VR_u = 5, VR_x = 10, VR_der_x };

static fmi2Status initialize(Instance *o)
{
    if (!(o->r[VR_limit] > 0))
        return FAIL(o, "limit = %g must be positive", o->r[VR_limit]);
    o->r[VR_x] = o->r[VR_x0];
    return fmi2OK;
}

static void evaluate(Instance *o)
{
    double *r = o->r;
    r[VR_der_x] = r[VR_a] * r[VR_x] + r[VR_u];
}

static fmi2Status substep(Instance *o)
{
    const double *r = o->r;
    if (fabs(r[VR_x]) <= r[VR_limit])
        return fmi2OK;
    say(o, fmi2Discard, "logStatusDiscard", "x = %g exceeds limit = %g at t = %g s: step discarded", r[VR_x],
        r[VR_limit], o->time);
    return fmi2Discard;
}

const Model MODEL = {
    .guid = "{c0de5167-d15c-4a2d-8b00-0000000d15ca}",
    .model_name = "Discard",
    .nx = 1,
    .state = {VR_x},
    .derivative = {VR_der_x},
    .real = {[VR_a] = V_FIXED, [VR_limit] = V_FIXED, [VR_x0] = V_FIXED, [VR_u] = V_INPUT, [VR_x] = V_OUTPUT,
             [VR_der_x] = V_LOCAL},
    .real_start = {[VR_a] = 0.5, [VR_limit] = 3.0, [VR_x0] = 1.0, [VR_x] = 1.0},
    .max_substep = 1e-3,
    .initialize = initialize,
    .evaluate = evaluate,
    .substep = substep,
};
