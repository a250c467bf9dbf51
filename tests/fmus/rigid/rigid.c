/* A first-order lag T y' = K u - y as an FMI 2.0 co-simulation FMU that
   takes one fixed communication step only, for codesign's conformance
   tests: canHandleVariableCommunicationStepSize = false,
   canGetAndSetFMUstate = false, no units.  fmi2DoStep refuses (fmi2Error,
   with a message through the logger) any step other than the
   DefaultExperiment stepSize of 0.01 s, and integrates each with one RK4
   step.  The fmi2 functions are tests/fmus/fmi2model. */
#include "fmi2model.h"

enum { VR_K = 1, VR_T, VR_y0, VR_u = 5, VR_y = 10, VR_der_y };

static fmi2Status initialize(Instance *o)
{
    if (!(o->r[VR_T] > 0))
        return FAIL(o, "time constant T = %g must be positive", o->r[VR_T]);
    o->r[VR_y] = o->r[VR_y0];
    return fmi2OK;
}

static void evaluate(Instance *o)
{
    double *r = o->r;
    r[VR_der_y] = (r[VR_K] * r[VR_u] - r[VR_y]) / r[VR_T];
}

const Model MODEL = {
    .guid = "{c0de5167-0001-4f1d-9e5a-00000000f1ed}",
    .model_name = "Rigid",
    .nx = 1,
    .state = {VR_y},
    .derivative = {VR_der_y},
    .real = {[VR_K] = V_FIXED, [VR_T] = V_TUNABLE, [VR_y0] = V_FIXED, [VR_u] = V_INPUT, [VR_y] = V_OUTPUT,
             [VR_der_y] = V_LOCAL},
    .real_start = {[VR_K] = 2.0, [VR_T] = 0.5, [VR_y0] = 0.0},
    .fixed_step = 0.01,
    .max_substep = 0.01,
    .initialize = initialize,
    .evaluate = evaluate,
};
