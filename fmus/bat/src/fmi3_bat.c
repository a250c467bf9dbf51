/* FMI 3.0 co-simulation interface of the BAT model.  The engine (phases,
   variable access, CVODE inside the communication step, FMU state) is
   bat_solver.c, shared with the FMI 2.0 interface in fmi2_bat.c; this file
   maps the FMI 3.0 calls onto it.  All BAT variables are Float64 with the
   value references of the FMI 2.0 build; value reference 0 is the
   independent variable time, which FMI 3.0 requires. */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "bat_solver.h"

#define VR_TIME 0u

typedef struct {
    BatSolver core;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logMessage;
    char *name;
} BatInstance;

#define CORE(c) (&((BatInstance *)(c))->core)

static void logger(void *env, BatStatus status, const char *category, const char *message)
{
    BatInstance *b = (BatInstance *)env;
    if (b->logMessage)
        b->logMessage(b->env, (fmi3Status)status, category, message);
}

static fmi3Status fail(fmi3Instance c, const char *fmt, const char *detail)
{
    if (!c)
        return fmi3Error;
    return (fmi3Status)bat_fail(CORE(c), fmt, detail);
}

/* ---- common functions --------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories, const fmi3String categories[])
{
    (void)nCategories; (void)categories;
    CORE(c)->logging = loggingOn;
    return fmi3OK;
}

/* Logs through a callback that has no instance yet. */
static void log_without_instance(fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage, const char *message)
{
    if (logMessage)
        logMessage(env, fmi3Error, "logStatusError", message);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                          fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    log_without_instance(instanceEnvironment, logMessage, "BAT supports co-simulation only (model exchange requested)");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    log_without_instance(instanceEnvironment, logMessage, "BAT supports co-simulation only (scheduled execution requested)");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    BatInstance *b = (BatInstance *)calloc(1, sizeof(BatInstance));
    if (!b) {
        log_without_instance(instanceEnvironment, logMessage, "fmi3InstantiateCoSimulation: out of memory");
        return NULL;
    }
    b->env = instanceEnvironment;
    b->logMessage = logMessage;
    b->core.api = "fmi3";
    b->core.log = logger;
    b->core.log_env = b;
    b->core.logging = loggingOn;
    const char *n = instanceName ? instanceName : "BAT";
    b->name = (char *)malloc(strlen(n) + 1);
    if (!b->name) {
        log_without_instance(instanceEnvironment, logMessage, "fmi3InstantiateCoSimulation: out of memory");
        free(b);
        return NULL;
    }
    strcpy(b->name, n);
    if (eventModeUsed) {
        bat_log(&b->core, BAT_ERROR, "logStatusError", "BAT has no event mode (hasEventMode=false): instantiate with eventModeUsed = false");
        goto error;
    }
    if (nRequiredIntermediateVariables > 0) {
        bat_log(&b->core, BAT_ERROR, "logStatusError", "BAT provides no intermediate updates (providesIntermediateUpdate=false)");
        goto error;
    }
    if (!instantiationToken || strcmp(instantiationToken, BAT_GUID) != 0) {
        bat_log(&b->core, BAT_ERROR, "logStatusError", "instantiation token %s does not match this binary's %s",
                instantiationToken ? instantiationToken : "(null)", BAT_GUID);
        goto error;
    }
    if (bat_instance_start(&b->core))
        goto error;
    return b;
error:
    bat_solver_free(&b->core);
    free(b->name);
    free(b);
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c)
{
    BatInstance *b = (BatInstance *)c;
    if (!b)
        return;
    bat_solver_free(&b->core);
    free(b->name);
    free(b);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)stopTimeDefined; (void)stopTime;
    const char *function = "fmi3EnterInitializationMode";
    BatStatus status = bat_setup_experiment(CORE(c), function, toleranceDefined, tolerance, startTime);
    if (status == BAT_OK)
        status = bat_enter_initialization(CORE(c), function);
    return (fmi3Status)status;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    return (fmi3Status)bat_exit_initialization(CORE(c), "fmi3ExitInitializationMode");
}

fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    return fail(c, "fmi3EnterEventMode: BAT has no event mode (hasEventMode=false)%s", "");
}

fmi3Status fmi3Terminate(fmi3Instance c)
{
    bat_terminate(CORE(c));
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c)
{
    bat_set_start_values(CORE(c));
    return fmi3OK;
}

/* ---- variable access ---------------------------------------------------- */

static int scalar_count_ok(BatSolver *b, const char *function, size_t nvr, size_t nValues)
{
    if (nValues == nvr)
        return 1;
    bat_log(b, BAT_ERROR, "logStatusError", "%s: %zu values for %zu value references (BAT variables are scalars)",
            function, nValues, nvr);
    return 0;
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[], size_t nValues)
{
    BatSolver *b = CORE(c);
    const char *function = "fmi3GetFloat64";
    if (!scalar_count_ok(b, function, nvr, nValues))
        return fmi3Error;
    size_t i = 0;
    while (i < nvr && vr[i] != VR_TIME)
        i++;
    if (i == nvr) /* the usual case: no time among them */
        return (fmi3Status)bat_get_values(b, function, vr, nvr, values);
    for (i = 0; i < nvr; i++) {
        if (vr[i] == VR_TIME)
            values[i] = b->s.time;
        else if (bat_get_values(b, function, &vr[i], 1, &values[i]) != BAT_OK)
            return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[], size_t nValues)
{
    BatSolver *b = CORE(c);
    const char *function = "fmi3SetFloat64";
    if (!scalar_count_ok(b, function, nvr, nValues))
        return fmi3Error;
    for (size_t i = 0; i < nvr; i++)
        if (vr[i] == VR_TIME)
            return fail(c, "%s: time is the independent variable and cannot be set", function);
    return (fmi3Status)bat_set_values(b, function, vr, nvr, values);
}

/* Every other variable type: BAT has none of them. */
#define NO_VARIABLES_OF_TYPE(fn, type, ctype, constness)                                                        \
    fmi3Status fn(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, constness ctype values[], size_t n) \
    {                                                                                                           \
        (void)vr; (void)values; (void)n;                                                                        \
        return nvr ? fail(c, #fn ": BAT has no " type " variables (all are Float64)%s", "") : fmi3OK;          \
    }

NO_VARIABLES_OF_TYPE(fmi3GetFloat32, "Float32", fmi3Float32, )
NO_VARIABLES_OF_TYPE(fmi3GetInt8, "Int8", fmi3Int8, )
NO_VARIABLES_OF_TYPE(fmi3GetUInt8, "UInt8", fmi3UInt8, )
NO_VARIABLES_OF_TYPE(fmi3GetInt16, "Int16", fmi3Int16, )
NO_VARIABLES_OF_TYPE(fmi3GetUInt16, "UInt16", fmi3UInt16, )
NO_VARIABLES_OF_TYPE(fmi3GetInt32, "Int32", fmi3Int32, )
NO_VARIABLES_OF_TYPE(fmi3GetUInt32, "UInt32", fmi3UInt32, )
NO_VARIABLES_OF_TYPE(fmi3GetInt64, "Int64", fmi3Int64, )
NO_VARIABLES_OF_TYPE(fmi3GetUInt64, "UInt64", fmi3UInt64, )
NO_VARIABLES_OF_TYPE(fmi3GetBoolean, "Boolean", fmi3Boolean, )
NO_VARIABLES_OF_TYPE(fmi3GetString, "String", fmi3String, )
NO_VARIABLES_OF_TYPE(fmi3SetFloat32, "Float32", fmi3Float32, const)
NO_VARIABLES_OF_TYPE(fmi3SetInt8, "Int8", fmi3Int8, const)
NO_VARIABLES_OF_TYPE(fmi3SetUInt8, "UInt8", fmi3UInt8, const)
NO_VARIABLES_OF_TYPE(fmi3SetInt16, "Int16", fmi3Int16, const)
NO_VARIABLES_OF_TYPE(fmi3SetUInt16, "UInt16", fmi3UInt16, const)
NO_VARIABLES_OF_TYPE(fmi3SetInt32, "Int32", fmi3Int32, const)
NO_VARIABLES_OF_TYPE(fmi3SetUInt32, "UInt32", fmi3UInt32, const)
NO_VARIABLES_OF_TYPE(fmi3SetInt64, "Int64", fmi3Int64, const)
NO_VARIABLES_OF_TYPE(fmi3SetUInt64, "UInt64", fmi3UInt64, const)
NO_VARIABLES_OF_TYPE(fmi3SetBoolean, "Boolean", fmi3Boolean, const)
NO_VARIABLES_OF_TYPE(fmi3SetString, "String", fmi3String, const)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues)
{
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return nvr ? fail(c, "fmi3GetBinary: BAT has no Binary variables (all are Float64)%s", "") : fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues)
{
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return nvr ? fail(c, "fmi3SetBinary: BAT has no Binary variables (all are Float64)%s", "") : fmi3OK;
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
{
    (void)vr; (void)values;
    return nvr ? fail(c, "fmi3GetClock: BAT has no clocks%s", "") : fmi3OK;
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[])
{
    (void)vr; (void)values;
    return nvr ? fail(c, "fmi3SetClock: BAT has no clocks%s", "") : fmi3OK;
}

/* ---- dependencies and derivatives ----------------------------------------- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t *nDependencies)
{
    (void)vr; (void)nDependencies;
    return fail(c, "fmi3GetNumberOfVariableDependencies is not provided (providesPerElementDependencies=false)%s", "");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return fail(c, "fmi3GetVariableDependencies is not provided (providesPerElementDependencies=false)%s", "");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return fail(c, "fmi3GetDirectionalDerivative is not provided (providesDirectionalDerivatives=false)%s", "");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return fail(c, "fmi3GetAdjointDerivative is not provided (providesAdjointDerivatives=false)%s", "");
}

/* ---- FMU state ------------------------------------------------------------ */

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state)
{
    BatSnapshot *snap = (BatSnapshot *)*state;
    if (!snap && !(snap = (BatSnapshot *)malloc(sizeof *snap)))
        return fail(c, "fmi3GetFMUState: out of memory%s", "");
    bat_get_state(CORE(c), snap);
    *state = snap;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state)
{
    if (!state)
        return fail(c, "fmi3SetFMUState: null state%s", "");
    return (fmi3Status)bat_set_state(CORE(c), "fmi3SetFMUState", (const BatSnapshot *)state);
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state)
{
    (void)c;
    if (state && *state) {
        free(*state);
        *state = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size)
{
    (void)c; (void)state;
    *size = BAT_SERIALIZED_SIZE;
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte bytes[], size_t size)
{
    if (!state)
        return fail(c, "fmi3SerializeFMUState: null state%s", "");
    return (fmi3Status)bat_serialize(CORE(c), "fmi3SerializeFMUState", (const BatSnapshot *)state, bytes, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte bytes[], size_t size, fmi3FMUState *state)
{
    BatSnapshot snap;
    if (bat_deserialize(CORE(c), "fmi3DeserializeFMUState", bytes, size, &snap) != BAT_OK)
        return fmi3Error;
    if (!*state && !(*state = malloc(sizeof(BatSnapshot))))
        return fail(c, "fmi3DeserializeFMUState: out of memory%s", "");
    memcpy(*state, &snap, sizeof snap);
    return fmi3OK;
}

/* ---- configuration mode, clocks, discrete states: not in BAT ------------- */

#define NOT_PROVIDED(fn, why, ...)                          \
    fmi3Status fn(fmi3Instance c, __VA_ARGS__)              \
    {                                                       \
        return fail(c, #fn ": " why "%s", "");              \
    }
#define NOT_PROVIDED0(fn, why)                              \
    fmi3Status fn(fmi3Instance c)                           \
    {                                                       \
        return fail(c, #fn ": " why "%s", "");              \
    }

#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif

NOT_PROVIDED0(fmi3EnterConfigurationMode, "BAT has no structural parameters")
NOT_PROVIDED0(fmi3ExitConfigurationMode, "BAT has no structural parameters")
NOT_PROVIDED(fmi3GetIntervalDecimal, "BAT has no clocks", const fmi3ValueReference vr[], size_t nvr,
             fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
NOT_PROVIDED(fmi3GetIntervalFraction, "BAT has no clocks", const fmi3ValueReference vr[], size_t nvr,
             fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
NOT_PROVIDED(fmi3GetShiftDecimal, "BAT has no clocks", const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[])
NOT_PROVIDED(fmi3GetShiftFraction, "BAT has no clocks", const fmi3ValueReference vr[], size_t nvr,
             fmi3UInt64 counters[], fmi3UInt64 resolutions[])
NOT_PROVIDED(fmi3SetIntervalDecimal, "BAT has no clocks", const fmi3ValueReference vr[], size_t nvr,
             const fmi3Float64 intervals[])
NOT_PROVIDED(fmi3SetIntervalFraction, "BAT has no clocks", const fmi3ValueReference vr[], size_t nvr,
             const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
NOT_PROVIDED(fmi3SetShiftDecimal, "BAT has no clocks", const fmi3ValueReference vr[], size_t nvr,
             const fmi3Float64 shifts[])
NOT_PROVIDED(fmi3SetShiftFraction, "BAT has no clocks", const fmi3ValueReference vr[], size_t nvr,
             const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
NOT_PROVIDED0(fmi3EvaluateDiscreteStates, "BAT has no discrete states (providesEvaluateDiscreteStates=false)")
NOT_PROVIDED(fmi3UpdateDiscreteStates, "BAT has no event mode (hasEventMode=false)",
             fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
             fmi3Boolean *nominalsOfContinuousStatesChanged, fmi3Boolean *valuesOfContinuousStatesChanged,
             fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)

/* ---- model exchange: not in BAT -------------------------------------------- */

NOT_PROVIDED0(fmi3EnterContinuousTimeMode, "BAT supports co-simulation only")
NOT_PROVIDED(fmi3CompletedIntegratorStep, "BAT supports co-simulation only",
             fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
NOT_PROVIDED(fmi3SetTime, "BAT supports co-simulation only", fmi3Float64 time)
NOT_PROVIDED(fmi3SetContinuousStates, "BAT supports co-simulation only", const fmi3Float64 x[], size_t nx)
NOT_PROVIDED(fmi3GetContinuousStateDerivatives, "BAT supports co-simulation only", fmi3Float64 derivatives[], size_t nx)
NOT_PROVIDED(fmi3GetEventIndicators, "BAT supports co-simulation only", fmi3Float64 eventIndicators[], size_t ni)
NOT_PROVIDED(fmi3GetContinuousStates, "BAT supports co-simulation only", fmi3Float64 x[], size_t nx)
NOT_PROVIDED(fmi3GetNominalsOfContinuousStates, "BAT supports co-simulation only", fmi3Float64 nominals[], size_t nx)
NOT_PROVIDED(fmi3GetNumberOfEventIndicators, "BAT supports co-simulation only", size_t *ni)
NOT_PROVIDED(fmi3GetNumberOfContinuousStates, "BAT supports co-simulation only", size_t *nx)

/* ---- co-simulation ------------------------------------------------------- */

NOT_PROVIDED0(fmi3EnterStepMode, "BAT has no event mode (hasEventMode=false): it is in step mode after initialization")
NOT_PROVIDED(fmi3GetOutputDerivatives, "BAT does not provide output derivatives (maxOutputDerivativeOrder=0)",
             const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)

/* ---- scheduled execution: not in BAT ------------------------------------------ */

NOT_PROVIDED(fmi3ActivateModelPartition, "BAT supports co-simulation only", fmi3ValueReference clockReference,
             fmi3Float64 activationTime)

#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    BatSolver *b = CORE(c);
    const BatStatus status = bat_do_step(b, currentCommunicationPoint, communicationStepSize);
    /* a failure condition ends the simulation: the model is outside its validity */
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (terminateSimulation) *terminateSimulation = b->s.terminated ? fmi3True : fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = b->s.last_successful_time;
    return (fmi3Status)status;
}
