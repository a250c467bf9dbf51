/* A bouncing ball with a vertical force input as an FMI 2.0 model-exchange
   FMU, for codesign's conformance tests: state events, a time event and a
   step event.  h' = v, v' = F/m - g once released.

     state event  the event indicator h (the height): at h = 0 falling, the
                  ball bounces, v = -e v, and the Integer output bounces
                  counts it; a bounce slower than v_min leaves it resting on
                  the ground (no Zeno cascade);
     time event   the ball is held at h0 until t_release, when the Boolean
                  output released switches on;
     step event   resting, it lifts off when F exceeds m g: a held input
                  does not cross a zero during integration, so
                  fmi2CompletedIntegratorStep asks for the event.

   The fmi2 functions are tests/fmus/fmi2model. */
#include <math.h>

#include "fmi2model.h"

enum { VR_g = 1, VR_m, VR_e, VR_h0, VR_t_release, VR_v_min, VR_F = 7, VR_h = 10, VR_v, VR_der_h, VR_der_v };
enum { VR_bounces = 1 };                  /* Integer */
enum { VR_released = 1, VR_resting };     /* Boolean */

static fmi2Status initialize(Instance *o)
{
    const double *r = o->r;
    if (!(r[VR_m] > 0) || !(r[VR_g] > 0))
        return FAIL(o, "mass m = %g kg and gravity g = %g m/s2 must be positive", r[VR_m], r[VR_g]);
    if (!(r[VR_e] >= 0 && r[VR_e] <= 1))
        return FAIL(o, "restitution e = %g must lie in [0, 1]", r[VR_e]);
    if (!(r[VR_h0] >= 0))
        return FAIL(o, "initial height h0 = %g m must not be negative", r[VR_h0]);
    o->r[VR_h] = r[VR_h0];
    o->r[VR_v] = 0.0;
    o->i[VR_bounces] = 0;
    o->b[VR_released] = fmi2False;
    o->b[VR_resting] = r[VR_h0] == 0 ? fmi2True : fmi2False;
    return fmi2OK;
}

static int lifts(const Instance *o) { return o->r[VR_F] > o->r[VR_m] * o->r[VR_g]; }

static void evaluate(Instance *o)
{
    double *r = o->r;
    const int moving = o->b[VR_released] && !o->b[VR_resting];
    r[VR_der_h] = moving ? r[VR_v] : 0.0;
    r[VR_der_v] = moving ? r[VR_F] / r[VR_m] - r[VR_g] : 0.0;
}

static void indicators(Instance *o, double z[])
{
    z[0] = o->b[VR_resting] ? 1.0 : o->r[VR_h];
}

static int update(Instance *o)
{
    double *r = o->r;
    int changed = 0;
    if (!o->b[VR_released] && o->time >= r[VR_t_release] - 1e-12)
        o->b[VR_released] = fmi2True;
    /* the integrator stops within its tolerance of h = 0, on either side */
    if (o->b[VR_released] && !o->b[VR_resting] && r[VR_h] <= 1e-6 && r[VR_v] < 0) {
        r[VR_h] = 0.0;
        r[VR_v] = -r[VR_e] * r[VR_v];
        o->i[VR_bounces] += 1;
        if (r[VR_v] < r[VR_v_min]) {
            r[VR_v] = 0.0;
            o->b[VR_resting] = fmi2True;
        }
        changed = 1;
    }
    if (o->b[VR_resting] && o->b[VR_released] && lifts(o)) {
        o->b[VR_resting] = fmi2False;
        changed = 1;
    }
    o->next_event = o->b[VR_released] ? INFINITY : r[VR_t_release];
    return changed;
}

static int step_event(Instance *o) { return o->b[VR_resting] && o->b[VR_released] && lifts(o); }

const Model MODEL = {
    .guid = "{c0de5167-e7e7-4b2a-8c3d-0000000e7e17}",
    .model_name = "Events",
    .nx = 2,
    .nz = 1,
    .state = {VR_h, VR_v},
    .derivative = {VR_der_h, VR_der_v},
    .real = {[VR_g] = V_FIXED, [VR_m] = V_FIXED, [VR_e] = V_TUNABLE, [VR_h0] = V_FIXED, [VR_t_release] = V_FIXED,
             [VR_v_min] = V_FIXED, [VR_F] = V_INPUT, [VR_h] = V_OUTPUT, [VR_v] = V_OUTPUT, [VR_der_h] = V_LOCAL,
             [VR_der_v] = V_LOCAL},
    .integer = {[VR_bounces] = V_OUTPUT},
    .boolean = {[VR_released] = V_OUTPUT, [VR_resting] = V_LOCAL},
    .real_start = {[VR_g] = 9.81, [VR_m] = 1.0, [VR_e] = 0.7, [VR_h0] = 1.0, [VR_t_release] = 0.25,
                   [VR_v_min] = 0.1, [VR_h] = 1.0},
    .max_substep = 1e-3,
    .initialize = initialize,
    .evaluate = evaluate,
    .indicators = indicators,
    .update = update,
    .step_event = step_event,
};
