/* A heated body C T' = P - k (T - T_amb) as an FMI 2.0 co-simulation FMU
   that talks through the logger callback whether or not logging was
   switched on, as many exported FMUs do: a message on instantiation
   (category logEvents), one every log_every communication steps (an
   Integer parameter; category logStep) and one on termination
   (logEvents), all of status fmi2OK.  The categories are declared in the
   model description's LogCategories.  The fmi2 functions are
   tests/fmus/fmi2model. */
#include "fmi2model.h"

enum { VR_C = 1, VR_k, VR_T_amb, VR_T0, VR_P = 5, VR_T = 10, VR_Q_loss, VR_der_T };
enum { VR_log_every = 1 };   /* Integer */

static fmi2Status initialize(Instance *o)
{
    if (!(o->r[VR_C] > 0))
        return FAIL(o, "heat capacity C = %g J/K must be positive", o->r[VR_C]);
    if (o->i[VR_log_every] < 1)
        return FAIL(o, "log_every = %d must be at least 1", o->i[VR_log_every]);
    o->r[VR_T] = o->r[VR_T0];
    return fmi2OK;
}

static void evaluate(Instance *o)
{
    double *r = o->r;
    r[VR_Q_loss] = r[VR_k] * (r[VR_T] - r[VR_T_amb]);
    r[VR_der_T] = (r[VR_P] - r[VR_Q_loss]) / r[VR_C];
}

static void instantiated(Instance *o)
{
    tell(o, fmi2OK, "logEvents", "instantiated %s (%s)", o->name, o->cosim ? "co-simulation" : "model exchange");
}

static fmi2Status stepped(Instance *o)
{
    if (o->steps % o->i[VR_log_every] == 0)
        tell(o, fmi2OK, "logStep", "step %ld: t = %g s, T = %g K, P = %g W", o->steps, o->time, o->r[VR_T],
             o->r[VR_P]);
    return fmi2OK;
}

static void terminated(Instance *o)
{
    tell(o, fmi2OK, "logEvents", "terminated at t = %g s after %ld steps", o->time, o->steps);
}

const Model MODEL = {
    .guid = "{c0de5167-c4a7-4c3e-9a11-00000000c4a7}",
    .model_name = "Chatty",
    .nx = 1,
    .state = {VR_T},
    .derivative = {VR_der_T},
    .real = {[VR_C] = V_FIXED, [VR_k] = V_TUNABLE, [VR_T_amb] = V_FIXED, [VR_T0] = V_FIXED, [VR_P] = V_INPUT,
             [VR_T] = V_OUTPUT, [VR_Q_loss] = V_OUTPUT, [VR_der_T] = V_LOCAL},
    .integer = {[VR_log_every] = V_FIXED},
    .real_start = {[VR_C] = 100.0, [VR_k] = 5.0, [VR_T_amb] = 293.15, [VR_T0] = 293.15, [VR_T] = 293.15},
    .integer_start = {[VR_log_every] = 10},
    .max_substep = 1e-2,
    .initialize = initialize,
    .evaluate = evaluate,
    .stepped = stepped,
    .instantiated = instantiated,
    .terminated = terminated,
};
