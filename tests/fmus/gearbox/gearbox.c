/* A gearbox sized by discrete choices, as an FMI 2.0 FMU (model exchange
   and co-simulation) for codesign's tests of Integer, Boolean and
   Enumeration design variables: the loss
       L = (gears - 5)^2 + (overdrive ? 0 : 2) + c(shift) + 4 (k - 0.25)^2,
       c(manual = 1) = 3, c(automatic = 2) = 0, c(sequential = 4) = 1,
   is reached by the output y through a first-order lag from 0,
   dy/dt = (L - y) / tau, so that the mean of y over [0, T] is
   L (1 - tau/T (1 - exp(-T/tau))).  Its minimum 0 lies at gears = 5,
   overdrive = true, shift = automatic, k = 0.25.  No inputs, no units.
   The fmi2 functions are tests/fmus/fmi2model. */
#include "fmi2model.h"

/* value references unique across the types, as codesign's claim of a variable still needs (FMI 2.0
   would let each type count from 1) */
enum { VR_gears = 1, VR_shift };                 /* Integer (shift is the Enumeration ShiftMode) */
enum { VR_overdrive = 3 };                       /* Boolean */
enum { VR_k = 4, VR_tau, VR_y = 10, VR_der_y };  /* Real */

static double shift_loss(int shift)
{
    return shift == 1 ? 3.0 : shift == 2 ? 0.0 : 1.0;
}

static fmi2Status initialize(Instance *o)
{
    int gears = o->i[VR_gears], shift = o->i[VR_shift];
    if (gears < 1 || gears > 8)
        return FAIL(o, "gears = %d must lie in [1, 8]", gears);
    if (shift != 1 && shift != 2 && shift != 4)
        return FAIL(o, "shift = %d is no item of ShiftMode (1, 2, 4)", shift);
    if (!(o->r[VR_tau] > 0))
        return FAIL(o, "time constant tau = %g must be positive", o->r[VR_tau]);
    o->r[VR_y] = 0.0;
    return fmi2OK;
}

static void evaluate(Instance *o)
{
    double *r = o->r;
    double g = o->i[VR_gears] - 5.0, k = r[VR_k] - 0.25;
    double loss = g * g + (o->b[VR_overdrive] ? 0.0 : 2.0) + shift_loss(o->i[VR_shift]) + 4.0 * k * k;
    r[VR_der_y] = (loss - r[VR_y]) / r[VR_tau];
}

const Model MODEL = {
    .guid = "{c0de5167-6ea2-4b0c-9d15-000000006ea2}",
    .model_name = "Gearbox",
    .nx = 1,
    .state = {VR_y},
    .derivative = {VR_der_y},
    .real = {[VR_k] = V_FIXED, [VR_tau] = V_FIXED, [VR_y] = V_OUTPUT, [VR_der_y] = V_LOCAL},
    .real_start = {[VR_k] = 0.5, [VR_tau] = 0.2},
    .integer = {[VR_gears] = V_FIXED, [VR_shift] = V_FIXED},
    .integer_start = {[VR_gears] = 3, [VR_shift] = 1},
    .boolean = {[VR_overdrive] = V_FIXED},
    .boolean_start = {[VR_overdrive] = 0},
    .max_substep = 1e-3,
    .initialize = initialize,
    .evaluate = evaluate,
};
