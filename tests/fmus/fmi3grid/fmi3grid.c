/* A lookup table followed by a cascade of first-order lags, as an FMI 3.0
   FMU (model exchange and co-simulation) for codesign's conformance tests:
   a 2-D array parameter and an Int32 parameter.

     f(u)      linear interpolation in table (2 x 3, row-major): row 1 the
               breakpoints of u (strictly increasing), row 2 the values;
               held constant beyond the ends;
     x1' = (f(u) - x1) / tau,  xi' = (x(i-1) - xi) / tau  for i <= stages,
               the other states held (stages: Int32 in 1..4);
     y = x[stages], the array output x (4).

   Co-simulation integrates with classic RK4 sub-steps of at most 1 ms; a
   step with |u| > 1000 (outside any table this model is meant for) is made,
   logged and answered with terminateSimulation = true.
   Hand-written, compiled with gcc by tests/fmus/build.py. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define TOKEN "{c0de5167-9e1d-4c0a-b3f3-000000009e1d}"
#define NX 4

enum { VR_time = 0, VR_table, VR_tau, VR_stages, VR_x0, VR_u, VR_y, VR_x, VR_der_x };

typedef enum { M_INSTANTIATED, M_INIT, M_EVENT, M_CONT, M_STEP, M_TERMINATED } Mode;

typedef struct {
    double table[6], tau, x0, u, y, x[NX], dx[NX];
    int stages;
    double time;
    Mode mode;
    int cosim;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} Grid;

static void say(Grid *g, fmi3Status status, const char *fmt, ...)
{
    if (!g->log)
        return;
    char text[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    g->log(g->env, status, status == fmi3OK ? "logEvents" : "logStatusError", text);
}

#define FAIL(g, ...) (say((g), fmi3Error, __VA_ARGS__), fmi3Error)

/* the Float64 variables: their storage and size */
static double *slot(Grid *g, fmi3ValueReference vr, size_t *n)
{
    switch (vr) {
    case VR_time: *n = 1; return &g->time;
    case VR_table: *n = 6; return g->table;
    case VR_tau: *n = 1; return &g->tau;
    case VR_x0: *n = 1; return &g->x0;
    case VR_u: *n = 1; return &g->u;
    case VR_y: *n = 1; return &g->y;
    case VR_x: *n = NX; return g->x;
    case VR_der_x: *n = NX; return g->dx;
    default: *n = 0; return NULL;
    }
}

static double lookup(const Grid *g, double u)
{
    const double *at = g->table, *value = g->table + 3;   /* row 1, row 2 */
    if (u <= at[0])
        return value[0];
    for (int i = 1; i < 3; i++)
        if (u <= at[i])
            return value[i - 1] + (value[i] - value[i - 1]) * (u - at[i - 1]) / (at[i] - at[i - 1]);
    return value[2];
}

static void evaluate(Grid *g)
{
    double in = lookup(g, g->u);
    for (int i = 0; i < NX; i++) {
        g->dx[i] = i < g->stages ? (in - g->x[i]) / g->tau : 0.0;
        in = g->x[i];
    }
    g->y = g->x[g->stages - 1];
}

static void defaults(Grid *g)
{
    const double table[6] = {-1.0, 0.0, 1.0, -1.0, 0.0, 1.0};
    memcpy(g->table, table, sizeof table);
    g->tau = 0.5;
    g->stages = 2;
    g->x0 = 0.0;
    g->u = 0.0;
    for (int i = 0; i < NX; i++)
        g->x[i] = 0.0;
    g->time = 0.0;
    g->mode = M_INSTANTIATED;
    evaluate(g);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String categories[])
{
    (void)c; (void)on; (void)n; (void)categories;
    return fmi3OK;
}

static fmi3Instance make(fmi3String token, fmi3InstanceEnvironment env, fmi3LogMessageCallback log, int cosim)
{
    Grid *g = (Grid *)calloc(1, sizeof(Grid));
    if (!g)
        return NULL;
    g->env = env;
    g->log = log;
    g->cosim = cosim;
    if (!token || strcmp(token, TOKEN) != 0) {
        say(g, fmi3Error, "instantiation token %s does not match this binary's %s", token ? token : "(null)", TOKEN);
        free(g);
        return NULL;
    }
    defaults(g);
    return g;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources,
                                          fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment env, fmi3LogMessageCallback log)
{
    (void)name; (void)resources; (void)visible; (void)loggingOn;
    return make(token, env, log, 0);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference required[],
                                         size_t nRequired, fmi3InstanceEnvironment env,
                                         fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback update)
{
    (void)name; (void)resources; (void)visible; (void)loggingOn; (void)eventModeUsed; (void)earlyReturnAllowed;
    (void)required; (void)nRequired; (void)update;
    return make(token, env, log, 1);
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
    Grid *g = (Grid *)c;
    if (g->mode != M_INSTANTIATED)
        return FAIL(g, "fmi3EnterInitializationMode: not after instantiation or reset");
    g->time = startTime;
    g->mode = M_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    Grid *g = (Grid *)c;
    if (g->mode != M_INIT)
        return FAIL(g, "fmi3ExitInitializationMode: not in initialization mode");
    if (!(g->table[0] < g->table[1] && g->table[1] < g->table[2]))
        return FAIL(g, "table: the breakpoints (row 1) %g, %g, %g must increase strictly", g->table[0], g->table[1],
                    g->table[2]);
    if (!(g->tau > 0))
        return FAIL(g, "tau = %g must be positive", g->tau);
    for (int i = 0; i < NX; i++)
        g->x[i] = g->x0;
    evaluate(g);
    g->mode = g->cosim ? M_STEP : M_EVENT;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) { ((Grid *)c)->mode = M_EVENT; return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { ((Grid *)c)->mode = M_TERMINATED; return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { defaults((Grid *)c); return fmi3OK; }

static int initializing(const Grid *g) { return g->mode == M_INSTANTIATED || g->mode == M_INIT; }

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues)
{
    Grid *g = (Grid *)c;
    size_t k = 0;
    evaluate(g);
    for (size_t i = 0; i < nvr; i++) {
        size_t n;
        double *p = slot(g, vr[i], &n);
        if (!p)
            return FAIL(g, "fmi3GetFloat64: value reference %u is not a Float64 variable", vr[i]);
        if (k + n > nValues)
            return FAIL(g, "fmi3GetFloat64: nValues = %zu is too small", nValues);
        memcpy(values + k, p, n * sizeof(double));
        k += n;
    }
    return k == nValues ? fmi3OK : FAIL(g, "fmi3GetFloat64: nValues = %zu, expected %zu", nValues, k);
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues)
{
    Grid *g = (Grid *)c;
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        size_t n;
        double *p = slot(g, vr[i], &n);
        if (!p || vr[i] == VR_time || vr[i] == VR_y || vr[i] == VR_x || vr[i] == VR_der_x)
            return FAIL(g, "fmi3SetFloat64: value reference %u cannot be set", vr[i]);
        if (!initializing(g) && vr[i] != VR_u && vr[i] != VR_tau)
            return FAIL(g, "fmi3SetFloat64: fixed parameter %u can only be set before initialization", vr[i]);
        if (k + n > nValues)
            return FAIL(g, "fmi3SetFloat64: nValues = %zu is too small", nValues);
        memcpy(p, values + k, n * sizeof(double));
        k += n;
    }
    evaluate(g);
    return k == nValues ? fmi3OK : FAIL(g, "fmi3SetFloat64: nValues = %zu, expected %zu", nValues, k);
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues)
{
    Grid *g = (Grid *)c;
    if (nvr != nValues)
        return FAIL(g, "fmi3GetInt32: nValues = %zu, expected %zu", nValues, nvr);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] != VR_stages)
            return FAIL(g, "fmi3GetInt32: value reference %u is not an Int32 variable", vr[i]);
        values[i] = g->stages;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues)
{
    Grid *g = (Grid *)c;
    if (nvr != nValues)
        return FAIL(g, "fmi3SetInt32: nValues = %zu, expected %zu", nValues, nvr);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] != VR_stages)
            return FAIL(g, "fmi3SetInt32: value reference %u is not an Int32 variable", vr[i]);
        if (!initializing(g))
            return FAIL(g, "fmi3SetInt32: stages is a fixed parameter: set it before initialization");
        if (values[i] < 1 || values[i] > NX)
            return FAIL(g, "fmi3SetInt32: stages = %d must lie in [1, %d]", values[i], NX);
        g->stages = values[i];
    }
    evaluate(g);
    return fmi3OK;
}

#if defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif

#define NO_TYPE(fn, ctype, constness)                                                                          \
    fmi3Status fn(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, constness ctype values[], size_t n) \
    {                                                                                                          \
        return nvr ? FAIL((Grid *)c, #fn ": only Float64 and Int32 variables") : fmi3OK;                       \
    }
NO_TYPE(fmi3GetFloat32, fmi3Float32, )
NO_TYPE(fmi3GetInt8, fmi3Int8, )
NO_TYPE(fmi3GetUInt8, fmi3UInt8, )
NO_TYPE(fmi3GetInt16, fmi3Int16, )
NO_TYPE(fmi3GetUInt16, fmi3UInt16, )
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
NO_TYPE(fmi3SetUInt32, fmi3UInt32, const)
NO_TYPE(fmi3SetInt64, fmi3Int64, const)
NO_TYPE(fmi3SetUInt64, fmi3UInt64, const)
NO_TYPE(fmi3SetBoolean, fmi3Boolean, const)
NO_TYPE(fmi3SetString, fmi3String, const)

#define NOT_PROVIDED(fn, ...) \
    fmi3Status fn(fmi3Instance c, __VA_ARGS__) { return FAIL((Grid *)c, #fn ": not provided"); }
#define NOT_PROVIDED0(fn) \
    fmi3Status fn(fmi3Instance c) { return FAIL((Grid *)c, #fn ": not provided"); }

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
    evaluate((Grid *)c);
    *needUpdate = *terminate = *nominalsChanged = *valuesChanged = *nextTimeDefined = fmi3False;
    *nextTime = 0.0;
    return fmi3OK;
}

/* ---- model exchange ------------------------------------------------------ */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { ((Grid *)c)->mode = M_CONT; return fmi3OK; }

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetPrior, fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    *enterEventMode = *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) { ((Grid *)c)->time = time; return fmi3OK; }

static fmi3Status check_nx(Grid *g, const char *fn, size_t nx)
{
    return nx == NX ? fmi3OK : FAIL(g, "%s: %zu states, the model has %d", fn, nx, NX);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx)
{
    Grid *g = (Grid *)c;
    if (check_nx(g, "fmi3SetContinuousStates", nx) != fmi3OK)
        return fmi3Error;
    memcpy(g->x, x, sizeof g->x);
    evaluate(g);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t nx)
{
    Grid *g = (Grid *)c;
    if (check_nx(g, "fmi3GetContinuousStateDerivatives", nx) != fmi3OK)
        return fmi3Error;
    evaluate(g);
    memcpy(dx, g->dx, sizeof g->dx);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx)
{
    Grid *g = (Grid *)c;
    if (check_nx(g, "fmi3GetContinuousStates", nx) != fmi3OK)
        return fmi3Error;
    memcpy(x, g->x, sizeof g->x);
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t nz)
{
    return nz ? FAIL((Grid *)c, "fmi3GetEventIndicators: the model has none") : fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nx)
{
    for (size_t i = 0; i < nx; i++)
        nominals[i] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) { *n = 0; return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { *n = NX; return fmi3OK; }

/* ---- co-simulation ------------------------------------------------------- */

static void rk4(Grid *g, double h)
{
    static const double at[4] = {0.0, 0.5, 0.5, 1.0};
    double x0[NX], k[4][NX];
    memcpy(x0, g->x, sizeof x0);
    for (int s = 0; s < 4; s++) {
        for (int i = 0; s && i < NX; i++)
            g->x[i] = x0[i] + at[s] * h * k[s - 1][i];
        evaluate(g);
        memcpy(k[s], g->dx, sizeof k[s]);
    }
    for (int i = 0; i < NX; i++)
        g->x[i] = x0[i] + h / 6.0 * (k[0][i] + 2 * k[1][i] + 2 * k[2][i] + k[3][i]);
    evaluate(g);
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    Grid *g = (Grid *)c;
    if (g->mode != M_STEP)
        return FAIL(g, "fmi3DoStep: not in step mode (initialize first)");
    if (!(h > 0))
        return FAIL(g, "fmi3DoStep: step size %g s must be positive", h);
    int n = (int)ceil(h / 1e-3 - 1e-9);
    n = n > 0 ? n : 1;
    for (int i = 0; i < n; i++)
        rk4(g, h / n);
    g->time = t + h;
    *eventHandlingNeeded = *terminateSimulation = *earlyReturn = fmi3False;
    *lastSuccessfulTime = g->time;
    if (fabs(g->u) > 1000.0) {
        say(g, fmi3OK, "u = %g is outside the range of the model: the simulation should end at t = %g s", g->u,
            g->time);
        *terminateSimulation = fmi3True;
    }
    return fmi3OK;
}
