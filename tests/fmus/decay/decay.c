/* A first-order decay dx/dt = -x/tau + b, x(0) = x0, with the outputs x and
   y = x^2, as an FMI 2.0 FMU (model exchange and co-simulation) for
   codesign's conformance tests: the shape of sizing a component.  No
   inputs and no units anywhere (the model description declares neither
   UnitDefinitions nor a unit attribute).  The fmi2 functions are
   tests/fmus/fmi2model. */
#include "fmi2model.h"

enum { VR_tau = 1, VR_b, VR_x0, VR_x = 10, VR_y, VR_der_x };

static fmi2Status initialize(Instance *o)
{
    if (!(o->r[VR_tau] > 0))
        return FAIL(o, "time constant tau = %g must be positive", o->r[VR_tau]);
    o->r[VR_x] = o->r[VR_x0];
    return fmi2OK;
}

static void evaluate(Instance *o)
{
    double *r = o->r;
    r[VR_der_x] = -r[VR_x] / r[VR_tau] + r[VR_b];
    r[VR_y] = r[VR_x] * r[VR_x];
}

const Model MODEL = {
    .guid = "{c0de5167-decc-4a01-9d2b-00000000dec1}",
    .model_name = "Decay",
    .nx = 1,
    .state = {VR_x},
    .derivative = {VR_der_x},
    .real = {[VR_tau] = V_FIXED, [VR_b] = V_TUNABLE, [VR_x0] = V_FIXED,
             [VR_x] = V_OUTPUT, [VR_y] = V_OUTPUT, [VR_der_x] = V_LOCAL},
    .real_start = {[VR_tau] = 1.0, [VR_b] = 0.25, [VR_x0] = 0.0},
    .max_substep = 1e-3,
    .initialize = initialize,
    .evaluate = evaluate,
};
