/* Every fmi2 function of the conformance test FMUs, once, over the Model
   each FMU defines (see fmi2model.h).  Hand-written for codesign's test
   suite. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2model.h"

static void send(Instance *o, fmi2Status status, const char *category, const char *fmt, va_list ap)
{
    char text[512];
    vsnprintf(text, sizeof text, fmt, ap);
    o->cb.logger(o->cb.componentEnvironment, o->name, status, category, "%s", text);
}

void say(Instance *o, fmi2Status status, const char *category, const char *fmt, ...)
{
    if (!o->cb.logger || (!o->logging && status == fmi2OK))
        return;
    va_list ap;
    va_start(ap, fmt);
    send(o, status, category, fmt, ap);
    va_end(ap);
}

void tell(Instance *o, fmi2Status status, const char *category, const char *fmt, ...)
{
    if (!o->cb.logger)
        return;
    va_list ap;
    va_start(ap, fmt);
    send(o, status, category, fmt, ap);
    va_end(ap);
}

static int valid(fmi2ValueReference vr, const Role *roles) { return vr < MAX_VR && roles[vr] != V_NONE; }

/* may vr be set now?  NULL if so, else why not */
static const char *refusal(const Instance *o, fmi2ValueReference vr, const Role *roles)
{
    if (!valid(vr, roles))
        return "is not a variable of this type";
    switch (roles[vr]) {
    case V_INPUT:
    case V_TUNABLE:
        return NULL;
    case V_FIXED:
        return o->mode == M_INSTANTIATED || o->mode == M_INIT ? NULL
                                                              : "is a fixed parameter: set it before initialization";
    default:
        return "is not an input or parameter";
    }
}

static void set_defaults(Instance *o)
{
    memcpy(o->r, MODEL.real_start, sizeof o->r);
    memcpy(o->i, MODEL.integer_start, sizeof o->i);
    memcpy(o->b, MODEL.boolean_start, sizeof o->b);
    o->time = 0.0;
    o->next_event = INFINITY;
    o->last_successful = 0.0;
    o->steps = 0;
    o->stopped = 0;
    o->mode = M_INSTANTIATED;
    MODEL.evaluate(o);
}

static int update(Instance *o)
{
    return MODEL.update ? MODEL.update(o) : 0;
}

/* ---- common functions --------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[])
{
    (void)n; (void)categories;
    ((Instance *)c)->logging = on;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging)
{
    (void)location; (void)visible;
    if (!cb || !cb->allocateMemory || !cb->freeMemory)
        return NULL;
    Instance *o = (Instance *)cb->allocateMemory(1, sizeof(Instance));
    if (!o)
        return NULL;
    memset(o, 0, sizeof *o);
    o->cb = *cb;
    o->logging = logging;
    o->cosim = type == fmi2CoSimulation;
    snprintf(o->name, sizeof o->name, "%s", name ? name : MODEL.model_name);
    if (!guid || strcmp(guid, MODEL.guid) != 0) {
        say(o, fmi2Error, "logStatusError", "GUID %s does not match this binary's %s", guid ? guid : "(null)",
            MODEL.guid);
        cb->freeMemory(o);
        return NULL;
    }
    set_defaults(o);
    if (MODEL.instantiated)
        MODEL.instantiated(o);
    return o;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (c)
        ((Instance *)c)->cb.freeMemory(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    Instance *o = (Instance *)c;
    if (o->mode != M_INSTANTIATED)
        return FAIL(o, "fmi2SetupExperiment: only allowed after instantiation or reset");
    o->time = o->last_successful = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Instance *o = (Instance *)c;
    if (o->mode != M_INSTANTIATED)
        return FAIL(o, "fmi2EnterInitializationMode: not after instantiation or reset");
    o->mode = M_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *o = (Instance *)c;
    if (o->mode != M_INIT)
        return FAIL(o, "fmi2ExitInitializationMode: not in initialization mode");
    if (MODEL.initialize(o) != fmi2OK) {
        o->mode = M_ERROR;
        return fmi2Error;
    }
    update(o);
    MODEL.evaluate(o);
    o->mode = o->cosim ? M_STEP : M_EVENT;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    Instance *o = (Instance *)c;
    if (MODEL.terminated)
        MODEL.terminated(o);
    o->mode = M_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    set_defaults((Instance *)c);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Instance *o = (Instance *)c;
    MODEL.evaluate(o);
    for (size_t k = 0; k < nvr; k++) {
        if (!valid(vr[k], MODEL.real))
            return FAIL(o, "fmi2GetReal: unknown value reference %u", vr[k]);
        value[k] = o->r[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    Instance *o = (Instance *)c;
    for (size_t k = 0; k < nvr; k++) {
        if (!valid(vr[k], MODEL.integer))
            return FAIL(o, "fmi2GetInteger: unknown value reference %u", vr[k]);
        value[k] = o->i[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    Instance *o = (Instance *)c;
    for (size_t k = 0; k < nvr; k++) {
        if (!valid(vr[k], MODEL.boolean))
            return FAIL(o, "fmi2GetBoolean: unknown value reference %u", vr[k]);
        value[k] = o->b[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *o = (Instance *)c;
    for (size_t k = 0; k < nvr; k++) {
        const char *why = refusal(o, vr[k], MODEL.real);
        if (why)
            return FAIL(o, "fmi2SetReal: value reference %u %s", vr[k], why);
        if (!isfinite(value[k]))
            return FAIL(o, "fmi2SetReal: value reference %u = %g is not finite", vr[k], value[k]);
        o->r[vr[k]] = value[k];
    }
    MODEL.evaluate(o);
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    Instance *o = (Instance *)c;
    for (size_t k = 0; k < nvr; k++) {
        const char *why = refusal(o, vr[k], MODEL.integer);
        if (why)
            return FAIL(o, "fmi2SetInteger: value reference %u %s", vr[k], why);
        o->i[vr[k]] = value[k];
    }
    MODEL.evaluate(o);
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    Instance *o = (Instance *)c;
    for (size_t k = 0; k < nvr; k++) {
        const char *why = refusal(o, vr[k], MODEL.boolean);
        if (why)
            return FAIL(o, "fmi2SetBoolean: value reference %u %s", vr[k], why);
        o->b[vr[k]] = value[k] ? fmi2True : fmi2False;
    }
    MODEL.evaluate(o);
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)vr; (void)value;
    return nvr ? FAIL((Instance *)c, "fmi2GetString: this FMU has no String variables") : fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)vr; (void)value;
    return nvr ? FAIL((Instance *)c, "fmi2SetString: this FMU has no String variables") : fmi2OK;
}

#if defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif
#define NOT_PROVIDED(fn, ...) \
    fmi2Status fn(fmi2Component c, __VA_ARGS__) { return FAIL((Instance *)c, #fn ": not provided"); }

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
NOT_PROVIDED(fmi2GetStringStatus, const fmi2StatusKind s, fmi2String *value)

fmi2Status fmi2CancelStep(fmi2Component c) { return FAIL((Instance *)c, "fmi2CancelStep: not provided"); }

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *o = (Instance *)c;
    if (s != fmi2LastSuccessfulTime)
        return FAIL(o, "fmi2GetRealStatus: only fmi2LastSuccessfulTime");
    *value = o->last_successful;
    return fmi2OK;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *o = (Instance *)c;
    if (s != fmi2Terminated)
        return FAIL(o, "fmi2GetBooleanStatus: only fmi2Terminated");
    *value = o->stopped ? fmi2True : fmi2False;   /* after a discard the slave asks to be terminated */
    return fmi2OK;
}

/* ---- model exchange ------------------------------------------------------ */

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    ((Instance *)c)->mode = M_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info)
{
    Instance *o = (Instance *)c;
    if (o->mode != M_EVENT)
        return FAIL(o, "fmi2NewDiscreteStates: not in event mode");
    const int changed = update(o);
    MODEL.evaluate(o);
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = changed ? fmi2True : fmi2False;
    info->nextEventTimeDefined = isfinite(o->next_event) ? fmi2True : fmi2False;
    info->nextEventTime = isfinite(o->next_event) ? o->next_event : 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    ((Instance *)c)->mode = M_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetPrior, fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation)
{
    Instance *o = (Instance *)c;
    *enterEventMode = MODEL.step_event && MODEL.step_event(o) ? fmi2True : fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    ((Instance *)c)->time = time;
    return fmi2OK;
}

static fmi2Status check_states(Instance *o, const char *fn, size_t n, size_t expected)
{
    return n == expected ? fmi2OK : FAIL(o, "%s: %zu values, the model has %zu", fn, n, expected);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    Instance *o = (Instance *)c;
    if (check_states(o, "fmi2SetContinuousStates", nx, (size_t)MODEL.nx) != fmi2OK)
        return fmi2Error;
    for (size_t k = 0; k < nx; k++)
        o->r[MODEL.state[k]] = x[k];
    MODEL.evaluate(o);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    Instance *o = (Instance *)c;
    if (check_states(o, "fmi2GetContinuousStates", nx, (size_t)MODEL.nx) != fmi2OK)
        return fmi2Error;
    for (size_t k = 0; k < nx; k++)
        x[k] = o->r[MODEL.state[k]];
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx)
{
    Instance *o = (Instance *)c;
    if (check_states(o, "fmi2GetDerivatives", nx, (size_t)MODEL.nx) != fmi2OK)
        return fmi2Error;
    MODEL.evaluate(o);
    for (size_t k = 0; k < nx; k++)
        dx[k] = o->r[MODEL.derivative[k]];
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz)
{
    Instance *o = (Instance *)c;
    if (check_states(o, "fmi2GetEventIndicators", nz, (size_t)MODEL.nz) != fmi2OK)
        return fmi2Error;
    if (nz)
        MODEL.indicators(o, z);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    (void)c;
    for (size_t k = 0; k < nx; k++)
        x_nominal[k] = 1.0;
    return fmi2OK;
}

/* ---- co-simulation ------------------------------------------------------- */

static void rk4(Instance *o, double h)
{
    const int n = MODEL.nx;
    const double t0 = o->time;
    static const double at[4] = {0.0, 0.5, 0.5, 1.0};
    double x0[MAX_STATES], k[4][MAX_STATES];
    for (int j = 0; j < n; j++)
        x0[j] = o->r[MODEL.state[j]];
    for (int s = 0; s < 4; s++) {
        o->time = t0 + at[s] * h;
        for (int j = 0; s && j < n; j++)
            o->r[MODEL.state[j]] = x0[j] + at[s] * h * k[s - 1][j];
        MODEL.evaluate(o);
        for (int j = 0; j < n; j++)
            k[s][j] = o->r[MODEL.derivative[j]];
    }
    for (int j = 0; j < n; j++)
        o->r[MODEL.state[j]] = x0[j] + h / 6.0 * (k[0][j] + 2 * k[1][j] + 2 * k[2][j] + k[3][j]);
    o->time = t0 + h;
    MODEL.evaluate(o);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{
    Instance *o = (Instance *)c;
    if (o->mode != M_STEP)
        return FAIL(o, "fmi2DoStep: not in step mode (initialize first)");
    if (o->stopped)
        return FAIL(o, "fmi2DoStep: a step was discarded at t = %g s; this slave cannot go on (terminate or reset it)",
                    o->last_successful);
    if (!(h > 0))
        return FAIL(o, "fmi2DoStep: step size %g s must be positive", h);
    if (MODEL.fixed_step > 0 && fabs(h - MODEL.fixed_step) > 1e-9 * MODEL.fixed_step)
        return FAIL(o, "fmi2DoStep: communication step size %g s differs from %g s, the only step this FMU takes "
                       "(canHandleVariableCommunicationStepSize = false, DefaultExperiment stepSize)",
                    h, MODEL.fixed_step);
    const double end = t + h;
    o->time = o->last_successful = t;
    while (o->time < end - 1e-12 * (1.0 + fabs(end))) {
        double target = end;
        if (o->next_event > o->time && o->next_event < end)
            target = o->next_event;   /* split at the time event */
        const double span = target - o->time;
        int n = MODEL.max_substep > 0 ? (int)ceil(span / MODEL.max_substep - 1e-9) : 1;
        n = n > 0 ? n : 1;
        for (int k = 0; k < n; k++) {
            rk4(o, span / n);
            if (k == n - 1)
                o->time = target;
            update(o);
            MODEL.evaluate(o);
            const fmi2Status status = MODEL.substep ? MODEL.substep(o) : fmi2OK;
            if (status > fmi2Warning) {   /* discard, error: the slave stops here */
                o->stopped = 1;
                return status;
            }
            o->last_successful = o->time;
        }
    }
    o->time = o->last_successful = end;
    o->steps++;
    return MODEL.stepped ? MODEL.stepped(o) : fmi2OK;
}
