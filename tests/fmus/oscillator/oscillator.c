/* A damped mass-spring oscillator as an FMI 2.0 FMU, for codesign's test
   suite: hand-written C and modelDescription.xml, compiled with gcc by
   tests/fmus/build.py (no CMake, no SUNDIALS, no generator: the point is an
   FMU made differently from the bundled BAT).

   One binary, both interfaces:
     model exchange  the master integrates x' = v, v' = (F + F_dist + F_step
                     step_on - c v - k x) / m; one event indicator (a bump
                     stop at x_stop that reverses v with a restitution), a
                     time event at t_step (switches on the step force);
     co-simulation   fmi2DoStep integrates the same equations with classic
                     RK4 sub-steps of at most 1 ms, the time event split
                     exactly, the bump stop applied at the sub-step that
                     crosses it.

   Units chosen to exercise codesign's unit conversion: the initial position
   x0 is in mm, the ambient temperature in degC (T_out passes it through). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

#define GUID "{c0de5167-05c1-4a7e-9d2b-05c111a70201}"

enum {
    VR_m = 1, VR_k, VR_c, VR_x0, VR_v0, VR_x_stop, VR_restitution, VR_t_step, VR_F_step, VR_T_ambient,
    VR_F = 11, VR_F_dist = 12,
    VR_x = 20, VR_v, VR_der_x, VR_der_v, VR_T_out, VR_impacts, VR_step_on, VR_energy,
    VR_MAX
};

typedef enum { M_INSTANTIATED, M_INIT, M_EVENT, M_CONT, M_STEP, M_TERMINATED, M_ERROR } Mode;

typedef struct {
    double r[VR_MAX];         /* every Real by value reference */
    double time;
    Mode mode;
    int cosim;
    int logging;
    fmi2CallbackFunctions cb;
    char name[64];
} Osc;

static const double START[VR_MAX] = {
    [VR_m] = 1.0, [VR_k] = 4.0, [VR_c] = 0.4, [VR_x0] = 0.0, [VR_v0] = 0.0, [VR_x_stop] = 1000.0,
    [VR_restitution] = 0.5, [VR_t_step] = 1e9, [VR_F_step] = 0.0, [VR_T_ambient] = 20.0,
};

static int is_parameter(fmi2ValueReference vr) { return vr >= VR_m && vr <= VR_T_ambient; }
static int is_tunable(fmi2ValueReference vr) { return vr == VR_c || vr == VR_F_step; }
static int is_input(fmi2ValueReference vr) { return vr == VR_F || vr == VR_F_dist; }
static int is_known(fmi2ValueReference vr)
{
    return is_parameter(vr) || is_input(vr) || (vr >= VR_x && vr < VR_MAX);
}

static void say(Osc *o, fmi2Status status, const char *category, const char *fmt, ...)
{
    if (!o->cb.logger || (!o->logging && status == fmi2OK))
        return;
    char text[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    o->cb.logger(o->cb.componentEnvironment, o->name, status, category, "%s", text);
}

#define FAIL(o, ...) (say((o), fmi2Error, "logStatusError", __VA_ARGS__), fmi2Error)

static void derivatives(const Osc *o, double *dx, double *dv)
{
    const double *r = o->r;
    const double force = r[VR_F] + r[VR_F_dist] + r[VR_F_step] * r[VR_step_on];
    *dx = r[VR_v];
    *dv = (force - r[VR_c] * r[VR_v] - r[VR_k] * r[VR_x]) / r[VR_m];
}

static void outputs(Osc *o)
{
    double *r = o->r;
    derivatives(o, &r[VR_der_x], &r[VR_der_v]);
    r[VR_T_out] = r[VR_T_ambient];
    r[VR_energy] = 0.5 * r[VR_m] * r[VR_v] * r[VR_v] + 0.5 * r[VR_k] * r[VR_x] * r[VR_x];
}

/* the discrete part: the bump stop and the time event */
static int handle_events(Osc *o)
{
    double *r = o->r;
    int changed = 0;
    /* at a state event the integrator stops within its tolerance of the
       crossing, on either side: the relation has a small hysteresis */
    if (r[VR_x] >= r[VR_x_stop] - 1e-9 * (1.0 + fabs(r[VR_x_stop])) && r[VR_v] > 0) {
        r[VR_x] = r[VR_x_stop];
        r[VR_v] = -r[VR_restitution] * r[VR_v];
        r[VR_impacts] += 1.0;
        changed = 1;
    }
    if (r[VR_step_on] == 0.0 && o->time >= r[VR_t_step] - 1e-12) {
        r[VR_step_on] = 1.0;
    }
    outputs(o);
    return changed;
}

static fmi2Status check_parameters(Osc *o)
{
    const double *r = o->r;
    if (!(r[VR_m] > 0))
        return FAIL(o, "mass m = %g kg must be positive", r[VR_m]);
    if (!(r[VR_k] >= 0) || !(r[VR_c] >= 0))
        return FAIL(o, "stiffness k = %g and damping c = %g must not be negative", r[VR_k], r[VR_c]);
    if (!(r[VR_restitution] >= 0 && r[VR_restitution] <= 1))
        return FAIL(o, "restitution = %g must lie in [0, 1]", r[VR_restitution]);
    return fmi2OK;
}

/* ---- common functions --------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[])
{
    (void)n; (void)categories;
    ((Osc *)c)->logging = on;
    return fmi2OK;
}

static void set_defaults(Osc *o)
{
    memcpy(o->r, START, sizeof START);
    o->r[VR_x] = 0.0;
    o->r[VR_v] = 0.0;
    o->r[VR_impacts] = 0.0;
    o->r[VR_step_on] = 0.0;
    o->time = 0.0;
    o->mode = M_INSTANTIATED;
    outputs(o);
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging)
{
    (void)location; (void)visible;
    if (!cb || !cb->allocateMemory || !cb->freeMemory)
        return NULL;
    Osc *o = (Osc *)cb->allocateMemory(1, sizeof(Osc));
    if (!o)
        return NULL;
    memset(o, 0, sizeof *o);
    o->cb = *cb;
    o->logging = logging;
    o->cosim = type == fmi2CoSimulation;
    snprintf(o->name, sizeof o->name, "%s", name ? name : "Oscillator");
    if (!guid || strcmp(guid, GUID) != 0) {
        say(o, fmi2Error, "logStatusError", "GUID %s does not match this binary's %s", guid ? guid : "(null)", GUID);
        cb->freeMemory(o);
        return NULL;
    }
    set_defaults(o);
    return o;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (c)
        ((Osc *)c)->cb.freeMemory(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    Osc *o = (Osc *)c;
    if (o->mode != M_INSTANTIATED)
        return FAIL(o, "fmi2SetupExperiment: only allowed after instantiation or reset");
    o->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Osc *o = (Osc *)c;
    if (o->mode != M_INSTANTIATED)
        return FAIL(o, "fmi2EnterInitializationMode: not after instantiation or reset");
    o->mode = M_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Osc *o = (Osc *)c;
    if (o->mode != M_INIT)
        return FAIL(o, "fmi2ExitInitializationMode: not in initialization mode");
    if (check_parameters(o) != fmi2OK) {
        o->mode = M_ERROR;
        return fmi2Error;
    }
    o->r[VR_x] = o->r[VR_x0] * 1e-3;   /* x0 is declared in mm */
    o->r[VR_v] = o->r[VR_v0];
    o->r[VR_impacts] = 0.0;
    o->r[VR_step_on] = o->time >= o->r[VR_t_step] ? 1.0 : 0.0;
    outputs(o);
    o->mode = o->cosim ? M_STEP : M_EVENT;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    ((Osc *)c)->mode = M_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    set_defaults((Osc *)c);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Osc *o = (Osc *)c;
    for (size_t i = 0; i < nvr; i++) {
        if (!is_known(vr[i]))
            return FAIL(o, "fmi2GetReal: unknown value reference %u", vr[i]);
        value[i] = o->r[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Osc *o = (Osc *)c;
    for (size_t i = 0; i < nvr; i++) {
        const fmi2ValueReference r = vr[i];
        if (is_input(r)) {
            if (!isfinite(value[i]))
                return FAIL(o, "fmi2SetReal: input %u = %g is not finite", r, value[i]);
        } else if (is_parameter(r)) {
            int init = o->mode == M_INSTANTIATED || o->mode == M_INIT;
            if (!init && !is_tunable(r))
                return FAIL(o, "fmi2SetReal: fixed parameter %u can only be set before initialization", r);
        } else {
            return FAIL(o, "fmi2SetReal: value reference %u is not an input or parameter", r);
        }
        o->r[r] = value[i];
    }
    outputs(o);
    return fmi2OK;
}

#define NO_TYPE(fn, ctype, constness)                                                                      \
    fmi2Status fn(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, constness ctype value[])     \
    {                                                                                                      \
        (void)vr; (void)value;                                                                             \
        return nvr ? FAIL((Osc *)c, #fn ": the oscillator has only Real variables") : fmi2OK;             \
    }
NO_TYPE(fmi2GetInteger, fmi2Integer, )
NO_TYPE(fmi2GetBoolean, fmi2Boolean, )
NO_TYPE(fmi2GetString, fmi2String, )
NO_TYPE(fmi2SetInteger, fmi2Integer, const)
NO_TYPE(fmi2SetBoolean, fmi2Boolean, const)
NO_TYPE(fmi2SetString, fmi2String, const)

#if defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif
#define NOT_PROVIDED(fn, ...) \
    fmi2Status fn(fmi2Component c, __VA_ARGS__) { return FAIL((Osc *)c, #fn ": not provided"); }

NOT_PROVIDED(fmi2GetFMUstate, fmi2FMUstate *s)
NOT_PROVIDED(fmi2SetFMUstate, fmi2FMUstate s)
NOT_PROVIDED(fmi2FreeFMUstate, fmi2FMUstate *s)
NOT_PROVIDED(fmi2SerializedFMUstateSize, fmi2FMUstate s, size_t *n)
NOT_PROVIDED(fmi2SerializeFMUstate, fmi2FMUstate s, fmi2Byte b[], size_t n)
NOT_PROVIDED(fmi2DeSerializeFMUstate, const fmi2Byte b[], size_t n, fmi2FMUstate *s)
NOT_PROVIDED(fmi2GetDirectionalDerivative, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[],
             size_t nz, const fmi2Real dv[], fmi2Real dz[])
NOT_PROVIDED(fmi2SetRealInputDerivatives, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[],
             const fmi2Real value[])
NOT_PROVIDED(fmi2GetRealOutputDerivatives, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[],
             fmi2Real value[])
NOT_PROVIDED(fmi2GetStatus, const fmi2StatusKind s, fmi2Status *value)
NOT_PROVIDED(fmi2GetIntegerStatus, const fmi2StatusKind s, fmi2Integer *value)
NOT_PROVIDED(fmi2GetBooleanStatus, const fmi2StatusKind s, fmi2Boolean *value)
NOT_PROVIDED(fmi2GetStringStatus, const fmi2StatusKind s, fmi2String *value)

fmi2Status fmi2CancelStep(fmi2Component c) { return FAIL((Osc *)c, "fmi2CancelStep: not provided"); }

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Osc *o = (Osc *)c;
    if (s != fmi2LastSuccessfulTime)
        return FAIL(o, "fmi2GetRealStatus: only fmi2LastSuccessfulTime");
    *value = o->time;
    return fmi2OK;
}

/* ---- model exchange ------------------------------------------------------ */

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    ((Osc *)c)->mode = M_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info)
{
    Osc *o = (Osc *)c;
    if (o->mode != M_EVENT)
        return FAIL(o, "fmi2NewDiscreteStates: not in event mode");
    const int changed = handle_events(o);
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = changed ? fmi2True : fmi2False;
    info->nextEventTimeDefined = o->r[VR_step_on] == 0.0 ? fmi2True : fmi2False;
    info->nextEventTime = o->r[VR_t_step];
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    ((Osc *)c)->mode = M_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetPrior, fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation)
{
    (void)c; (void)noSetPrior;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    ((Osc *)c)->time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    Osc *o = (Osc *)c;
    if (nx != 2)
        return FAIL(o, "fmi2SetContinuousStates: %zu states, the oscillator has 2", nx);
    o->r[VR_x] = x[0];
    o->r[VR_v] = x[1];
    outputs(o);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx)
{
    Osc *o = (Osc *)c;
    if (nx != 2)
        return FAIL(o, "fmi2GetDerivatives: %zu states, the oscillator has 2", nx);
    derivatives(o, &dx[0], &dx[1]);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz)
{
    Osc *o = (Osc *)c;
    if (nz != 1)
        return FAIL(o, "fmi2GetEventIndicators: %zu indicators, the oscillator has 1", nz);
    z[0] = o->r[VR_x_stop] - o->r[VR_x];
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    Osc *o = (Osc *)c;
    if (nx != 2)
        return FAIL(o, "fmi2GetContinuousStates: %zu states, the oscillator has 2", nx);
    x[0] = o->r[VR_x];
    x[1] = o->r[VR_v];
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    (void)c;
    for (size_t i = 0; i < nx; i++)
        x_nominal[i] = 1.0;
    return fmi2OK;
}

/* ---- co-simulation ------------------------------------------------------- */

static void rk4(Osc *o, double h)
{
    double *r = o->r;
    const double x = r[VR_x], v = r[VR_v];
    double k1x, k1v, k2x, k2v, k3x, k3v, k4x, k4v;
    derivatives(o, &k1x, &k1v);
    r[VR_x] = x + 0.5 * h * k1x; r[VR_v] = v + 0.5 * h * k1v;
    derivatives(o, &k2x, &k2v);
    r[VR_x] = x + 0.5 * h * k2x; r[VR_v] = v + 0.5 * h * k2v;
    derivatives(o, &k3x, &k3v);
    r[VR_x] = x + h * k3x; r[VR_v] = v + h * k3v;
    derivatives(o, &k4x, &k4v);
    r[VR_x] = x + h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x);
    r[VR_v] = v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{
    (void)noSetPrior;
    Osc *o = (Osc *)c;
    if (o->mode != M_STEP)
        return FAIL(o, "fmi2DoStep: not in step mode (initialize first)");
    if (!(h > 0))
        return FAIL(o, "fmi2DoStep: step size %g must be positive", h);
    const double end = t + h;
    o->time = t;
    while (o->time < end - 1e-12) {
        double target = end;
        if (o->r[VR_step_on] == 0.0 && o->r[VR_t_step] > o->time && o->r[VR_t_step] < end)
            target = o->r[VR_t_step];   /* split at the time event */
        const double span = target - o->time;
        const int n = (int)ceil(span / 1e-3 - 1e-9);
        const double sub = span / (n > 0 ? n : 1);
        for (int i = 0; i < (n > 0 ? n : 1); i++) {
            rk4(o, sub);
            o->time += sub;
            handle_events(o);
        }
        o->time = target;
        handle_events(o);
        if (!isfinite(o->r[VR_x]) || !isfinite(o->r[VR_v])) {
            say(o, fmi2Discard, "logStatusDiscard", "states stopped being finite at t = %g s", o->time);
            return fmi2Discard;
        }
    }
    o->time = end;
    outputs(o);
    return fmi2OK;
}
