/* A linear state-space model x' = A x + B u, y = C x + D u with two states
   as an FMI 3.0 FMU (model exchange and co-simulation), for codesign's test
   suite.  A (2 x 2), B, C and x0 (2) are array parameters, x an array
   output: it exercises FMI 3 array variables.  Hand-written, compiled with
   gcc by tests/fmus/build.py.  Co-simulation integrates with classic RK4
   sub-steps of at most 1 ms. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define TOKEN "{c0de5167-55a3-4b1c-8e2f-0000000a3003}"

enum { VR_time = 0, VR_A, VR_B, VR_C, VR_D, VR_x0, VR_u, VR_y, VR_x, VR_der_x, VR_N };

typedef enum { M_INSTANTIATED, M_INIT, M_EVENT, M_CONT, M_STEP, M_TERMINATED } Mode;

typedef struct {
    double A[4], B[2], C[2], D, x0[2], u, y, x[2], dx[2];
    double time;
    Mode mode;
    int cosim;
    int logging;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} SS;

static void say(SS *s, fmi3Status status, const char *fmt, ...)
{
    if (!s->log)
        return;
    char text[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    s->log(s->env, status, status == fmi3OK ? "logEvents" : "logStatusError", text);
}

#define FAIL(s, ...) (say((s), fmi3Error, __VA_ARGS__), fmi3Error)

static double *slot(SS *s, fmi3ValueReference vr, size_t *n)
{
    switch (vr) {
    case VR_time: *n = 1; return &s->time;
    case VR_A: *n = 4; return s->A;
    case VR_B: *n = 2; return s->B;
    case VR_C: *n = 2; return s->C;
    case VR_D: *n = 1; return &s->D;
    case VR_x0: *n = 2; return s->x0;
    case VR_u: *n = 1; return &s->u;
    case VR_y: *n = 1; return &s->y;
    case VR_x: *n = 2; return s->x;
    case VR_der_x: *n = 2; return s->dx;
    default: *n = 0; return NULL;
    }
}

static void evaluate(SS *s)
{
    s->dx[0] = s->A[0] * s->x[0] + s->A[1] * s->x[1] + s->B[0] * s->u;   /* A is row-major */
    s->dx[1] = s->A[2] * s->x[0] + s->A[3] * s->x[1] + s->B[1] * s->u;
    s->y = s->C[0] * s->x[0] + s->C[1] * s->x[1] + s->D * s->u;
}

static void defaults(SS *s)
{
    const double A[4] = {0.0, 1.0, -4.0, -0.4};
    memcpy(s->A, A, sizeof A);
    s->B[0] = 0.0; s->B[1] = 1.0;
    s->C[0] = 1.0; s->C[1] = 0.0;
    s->D = 0.0;
    s->x0[0] = s->x0[1] = 0.0;
    s->u = 0.0;
    s->x[0] = s->x[1] = 0.0;
    s->time = 0.0;
    s->mode = M_INSTANTIATED;
    evaluate(s);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String categories[])
{
    (void)n; (void)categories;
    ((SS *)c)->logging = on;
    return fmi3OK;
}

static fmi3Instance make(fmi3String token, fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                         fmi3LogMessageCallback log, int cosim)
{
    SS *s = (SS *)calloc(1, sizeof(SS));
    if (!s)
        return NULL;
    s->env = env;
    s->log = log;
    s->logging = loggingOn;
    s->cosim = cosim;
    if (!token || strcmp(token, TOKEN) != 0) {
        say(s, fmi3Error, "instantiation token %s does not match this binary's %s", token ? token : "(null)", TOKEN);
        free(s);
        return NULL;
    }
    defaults(s);
    return s;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources,
                                          fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment env, fmi3LogMessageCallback log)
{
    (void)name; (void)resources; (void)visible;
    return make(token, loggingOn, env, log, 0);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference required[],
                                         size_t nRequired, fmi3InstanceEnvironment env,
                                         fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback update)
{
    (void)name; (void)resources; (void)visible; (void)eventModeUsed; (void)earlyReturnAllowed;
    (void)required; (void)nRequired; (void)update;
    return make(token, loggingOn, env, log, 1);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String resources,
                                               fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lock, fmi3UnlockPreemptionCallback unlock)
{
    (void)name; (void)token; (void)resources; (void)visible; (void)loggingOn; (void)env; (void)log;
    (void)clockUpdate; (void)lock; (void)unlock;
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) { free(c); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    SS *s = (SS *)c;
    if (s->mode != M_INSTANTIATED)
        return FAIL(s, "fmi3EnterInitializationMode: not after instantiation or reset");
    s->time = startTime;
    s->mode = M_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    SS *s = (SS *)c;
    if (s->mode != M_INIT)
        return FAIL(s, "fmi3ExitInitializationMode: not in initialization mode");
    for (int i = 0; i < 4; i++)
        if (!isfinite(s->A[i]))
            return FAIL(s, "A[%d] is not finite", i + 1);
    s->x[0] = s->x0[0];
    s->x[1] = s->x0[1];
    evaluate(s);
    s->mode = s->cosim ? M_STEP : M_EVENT;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) { ((SS *)c)->mode = M_EVENT; return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { ((SS *)c)->mode = M_TERMINATED; return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { defaults((SS *)c); return fmi3OK; }

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues)
{
    SS *s = (SS *)c;
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        size_t n;
        double *p = slot(s, vr[i], &n);
        if (!p)
            return FAIL(s, "fmi3GetFloat64: unknown value reference %u", vr[i]);
        if (k + n > nValues)
            return FAIL(s, "fmi3GetFloat64: nValues = %zu is too small", nValues);
        memcpy(values + k, p, n * sizeof(double));
        k += n;
    }
    return k == nValues ? fmi3OK : FAIL(s, "fmi3GetFloat64: nValues = %zu, expected %zu", nValues, k);
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues)
{
    SS *s = (SS *)c;
    size_t k = 0;
    const int init = s->mode == M_INSTANTIATED || s->mode == M_INIT;
    for (size_t i = 0; i < nvr; i++) {
        size_t n;
        double *p = slot(s, vr[i], &n);
        if (!p || vr[i] == VR_time || vr[i] == VR_y || vr[i] == VR_x || vr[i] == VR_der_x)
            return FAIL(s, "fmi3SetFloat64: value reference %u cannot be set", vr[i]);
        if (!init && vr[i] != VR_u && vr[i] != VR_A)
            return FAIL(s, "fmi3SetFloat64: fixed parameter %u can only be set before initialization", vr[i]);
        if (k + n > nValues)
            return FAIL(s, "fmi3SetFloat64: nValues = %zu is too small", nValues);
        memcpy(p, values + k, n * sizeof(double));
        k += n;
    }
    evaluate(s);
    return k == nValues ? fmi3OK : FAIL(s, "fmi3SetFloat64: nValues = %zu, expected %zu", nValues, k);
}

#if defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif

#define NO_TYPE(fn, ctype, constness)                                                                          \
    fmi3Status fn(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, constness ctype values[], size_t n) \
    {                                                                                                          \
        return nvr ? FAIL((SS *)c, #fn ": only Float64 variables") : fmi3OK;                                   \
    }
NO_TYPE(fmi3GetFloat32, fmi3Float32, )
NO_TYPE(fmi3GetInt8, fmi3Int8, )
NO_TYPE(fmi3GetUInt8, fmi3UInt8, )
NO_TYPE(fmi3GetInt16, fmi3Int16, )
NO_TYPE(fmi3GetUInt16, fmi3UInt16, )
NO_TYPE(fmi3GetInt32, fmi3Int32, )
NO_TYPE(fmi3GetUInt32, fmi3UInt32, )
NO_TYPE(fmi3GetInt64, fmi3Int64, )
NO_TYPE(fmi3GetUInt64, fmi3UInt64, )
NO_TYPE(fmi3GetBoolean, fmi3Boolean, )
NO_TYPE(fmi3GetString, fmi3String, )
NO_TYPE(fmi3SetFloat32, fmi3Float32, const)
NO_TYPE(fmi3SetInt8, fmi3Int8, const)
NO_TYPE(fmi3SetUInt8, fmi3UInt8, const)
NO_TYPE(fmi3SetInt16, fmi3Int16, const)
NO_TYPE(fmi3SetUInt16, fmi3UInt16, const)
NO_TYPE(fmi3SetInt32, fmi3Int32, const)
NO_TYPE(fmi3SetUInt32, fmi3UInt32, const)
NO_TYPE(fmi3SetInt64, fmi3Int64, const)
NO_TYPE(fmi3SetUInt64, fmi3UInt64, const)
NO_TYPE(fmi3SetBoolean, fmi3Boolean, const)
NO_TYPE(fmi3SetString, fmi3String, const)

#define NOT_PROVIDED(fn, ...) \
    fmi3Status fn(fmi3Instance c, __VA_ARGS__) { return FAIL((SS *)c, #fn ": not provided"); }
#define NOT_PROVIDED0(fn) \
    fmi3Status fn(fmi3Instance c) { return FAIL((SS *)c, #fn ": not provided"); }

NOT_PROVIDED(fmi3GetBinary, const fmi3ValueReference vr[], size_t nvr, size_t sizes[], fmi3Binary v[], size_t n)
NOT_PROVIDED(fmi3SetBinary, const fmi3ValueReference vr[], size_t nvr, const size_t sizes[], const fmi3Binary v[],
             size_t n)
NOT_PROVIDED(fmi3GetClock, const fmi3ValueReference vr[], size_t nvr, fmi3Clock v[])
NOT_PROVIDED(fmi3SetClock, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock v[])
NOT_PROVIDED(fmi3GetNumberOfVariableDependencies, fmi3ValueReference vr, size_t *n)
NOT_PROVIDED(fmi3GetVariableDependencies, fmi3ValueReference dependent, size_t ei[], fmi3ValueReference ind[],
             size_t eii[], fmi3DependencyKind kinds[], size_t n)
NOT_PROVIDED(fmi3GetFMUState, fmi3FMUState *state)
NOT_PROVIDED(fmi3SetFMUState, fmi3FMUState state)
NOT_PROVIDED(fmi3FreeFMUState, fmi3FMUState *state)
NOT_PROVIDED(fmi3SerializedFMUStateSize, fmi3FMUState state, size_t *size)
NOT_PROVIDED(fmi3SerializeFMUState, fmi3FMUState state, fmi3Byte b[], size_t size)
NOT_PROVIDED(fmi3DeserializeFMUState, const fmi3Byte b[], size_t size, fmi3FMUState *state)
NOT_PROVIDED(fmi3GetDirectionalDerivative, const fmi3ValueReference u[], size_t nu, const fmi3ValueReference k[],
             size_t nk, const fmi3Float64 seed[], size_t ns, fmi3Float64 sens[], size_t nsens)
NOT_PROVIDED(fmi3GetAdjointDerivative, const fmi3ValueReference u[], size_t nu, const fmi3ValueReference k[],
             size_t nk, const fmi3Float64 seed[], size_t ns, fmi3Float64 sens[], size_t nsens)
NOT_PROVIDED0(fmi3EnterConfigurationMode)
NOT_PROVIDED0(fmi3ExitConfigurationMode)
NOT_PROVIDED(fmi3GetIntervalDecimal, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 iv[],
             fmi3IntervalQualifier q[])
NOT_PROVIDED(fmi3GetIntervalFraction, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 c_[], fmi3UInt64 r[],
             fmi3IntervalQualifier q[])
NOT_PROVIDED(fmi3GetShiftDecimal, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 s[])
NOT_PROVIDED(fmi3GetShiftFraction, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 c_[], fmi3UInt64 r[])
NOT_PROVIDED(fmi3SetIntervalDecimal, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 iv[])
NOT_PROVIDED(fmi3SetIntervalFraction, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 c_[],
             const fmi3UInt64 r[])
NOT_PROVIDED(fmi3SetShiftDecimal, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 s[])
NOT_PROVIDED(fmi3SetShiftFraction, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 c_[],
             const fmi3UInt64 r[])
NOT_PROVIDED0(fmi3EvaluateDiscreteStates)
NOT_PROVIDED(fmi3GetOutputDerivatives, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 orders[],
             fmi3Float64 v[], size_t n)
NOT_PROVIDED(fmi3ActivateModelPartition, fmi3ValueReference clock, fmi3Float64 t)
NOT_PROVIDED0(fmi3EnterStepMode)

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *needUpdate, fmi3Boolean *terminate,
                                    fmi3Boolean *nominalsChanged, fmi3Boolean *valuesChanged,
                                    fmi3Boolean *nextTimeDefined, fmi3Float64 *nextTime)
{
    evaluate((SS *)c);
    *needUpdate = *terminate = *nominalsChanged = *valuesChanged = *nextTimeDefined = fmi3False;
    *nextTime = 0.0;
    return fmi3OK;
}

/* ---- model exchange ------------------------------------------------------ */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { ((SS *)c)->mode = M_CONT; return fmi3OK; }

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetPrior, fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) { ((SS *)c)->time = time; return fmi3OK; }

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx)
{
    SS *s = (SS *)c;
    if (nx != 2)
        return FAIL(s, "fmi3SetContinuousStates: %zu states, the model has 2", nx);
    s->x[0] = x[0];
    s->x[1] = x[1];
    evaluate(s);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t nx)
{
    SS *s = (SS *)c;
    if (nx != 2)
        return FAIL(s, "fmi3GetContinuousStateDerivatives: %zu states, the model has 2", nx);
    evaluate(s);
    dx[0] = s->dx[0];
    dx[1] = s->dx[1];
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t nz)
{
    return nz ? FAIL((SS *)c, "fmi3GetEventIndicators: the model has none") : fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx)
{
    SS *s = (SS *)c;
    if (nx != 2)
        return FAIL(s, "fmi3GetContinuousStates: %zu states, the model has 2", nx);
    x[0] = s->x[0];
    x[1] = s->x[1];
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nx)
{
    for (size_t i = 0; i < nx; i++)
        nominals[i] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) { *n = 0; return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { *n = 2; return fmi3OK; }

/* ---- co-simulation ------------------------------------------------------- */

static void rk4(SS *s, double h)
{
    const double x0 = s->x[0], x1 = s->x[1];
    double k[4][2];
    const double a[4] = {0.0, 0.5, 0.5, 1.0};
    for (int i = 0; i < 4; i++) {
        if (i) {
            s->x[0] = x0 + a[i] * h * k[i - 1][0];
            s->x[1] = x1 + a[i] * h * k[i - 1][1];
        }
        evaluate(s);
        k[i][0] = s->dx[0];
        k[i][1] = s->dx[1];
    }
    s->x[0] = x0 + h / 6.0 * (k[0][0] + 2 * k[1][0] + 2 * k[2][0] + k[3][0]);
    s->x[1] = x1 + h / 6.0 * (k[0][1] + 2 * k[1][1] + 2 * k[2][1] + k[3][1]);
    evaluate(s);
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    SS *s = (SS *)c;
    if (s->mode != M_STEP)
        return FAIL(s, "fmi3DoStep: not in step mode (initialize first)");
    const int n = (int)ceil(h / 1e-3 - 1e-9);
    const double sub = h / (n > 0 ? n : 1);
    for (int i = 0; i < (n > 0 ? n : 1); i++)
        rk4(s, sub);
    s->time = t + h;
    *eventHandlingNeeded = *terminateSimulation = *earlyReturn = fmi3False;
    *lastSuccessfulTime = s->time;
    return fmi3OK;
}
