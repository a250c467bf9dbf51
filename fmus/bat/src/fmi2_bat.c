/* FMI 2.0 co-simulation interface of the BAT model.  The engine (phases,
   variable access, CVODE inside the communication step, FMU state) is
   bat_solver.c, shared with the FMI 3.0 interface in fmi3_bat.c; this file
   maps the FMI 2.0 calls onto it and owns the memory callbacks. */
#include <string.h>

#include "fmi2Functions.h"
#include "bat_solver.h"

typedef struct {
    BatSolver core;
    fmi2CallbackFunctions cb;
    char *name;
} BatInstance;

#define CORE(c) (&((BatInstance *)(c))->core)

static void logger(void *env, BatStatus status, const char *category, const char *message)
{
    BatInstance *b = (BatInstance *)env;
    if (b->cb.logger)
        b->cb.logger(b->cb.componentEnvironment, b->name, (fmi2Status)status, category, "%s", message);
}

static fmi2Status fail(BatInstance *b, const char *fmt, const char *detail)
{
    return (fmi2Status)bat_fail(&b->core, fmt, detail);
}

/* ---- FMI 2.0 common functions ------------------------------------------ */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[])
{
    (void)n; (void)categories;
    CORE(c)->logging = on;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging)
{
    (void)location; (void)visible;
    if (!cb || !cb->allocateMemory || !cb->freeMemory)
        return NULL;
    BatInstance *b = (BatInstance *)cb->allocateMemory(1, sizeof(BatInstance));
    if (!b)
        return NULL;
    memset(b, 0, sizeof *b);
    b->cb = *cb;
    b->core.api = "fmi2";
    b->core.log = logger;
    b->core.log_env = b;
    b->core.logging = logging;
    const char *n = name ? name : "BAT";
    b->name = (char *)cb->allocateMemory(strlen(n) + 1, 1);
    strcpy(b->name, n);
    if (type != fmi2CoSimulation) {
        bat_log(&b->core, BAT_ERROR, "logStatusError", "BAT supports co-simulation only (model exchange requested)");
        goto error;
    }
    if (!guid || strcmp(guid, BAT_GUID) != 0) {
        bat_log(&b->core, BAT_ERROR, "logStatusError", "GUID %s does not match this binary's %s", guid ? guid : "(null)", BAT_GUID);
        goto error;
    }
    if (bat_instance_start(&b->core))
        goto error;
    return b;
error:
    bat_solver_free(&b->core);
    cb->freeMemory(b->name);
    cb->freeMemory(b);
    return NULL;
}

void fmi2FreeInstance(fmi2Component c)
{
    BatInstance *b = (BatInstance *)c;
    if (!b)
        return;
    bat_solver_free(&b->core);
    b->cb.freeMemory(b->name);
    b->cb.freeMemory(b);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)stopTimeDefined; (void)stopTime;
    return (fmi2Status)bat_setup_experiment(CORE(c), "fmi2SetupExperiment", toleranceDefined, tolerance, startTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return (fmi2Status)bat_enter_initialization(CORE(c), "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return (fmi2Status)bat_exit_initialization(CORE(c), "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    bat_terminate(CORE(c));
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    bat_set_start_values(CORE(c));
    return fmi2OK;
}

/* ---- variable access ---------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return (fmi2Status)bat_get_values(CORE(c), "fmi2GetReal", vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return (fmi2Status)bat_set_values(CORE(c), "fmi2SetReal", vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    (void)vr; (void)value;
    return nvr ? fail((BatInstance *)c, "BAT has no Integer variables%s", "") : fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    (void)vr; (void)value;
    return nvr ? fail((BatInstance *)c, "BAT has no Boolean variables%s", "") : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)vr; (void)value;
    return nvr ? fail((BatInstance *)c, "BAT has no String variables%s", "") : fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    (void)vr; (void)value;
    return nvr ? fail((BatInstance *)c, "BAT has no Integer variables%s", "") : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    (void)vr; (void)value;
    return nvr ? fail((BatInstance *)c, "BAT has no Boolean variables%s", "") : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)vr; (void)value;
    return nvr ? fail((BatInstance *)c, "BAT has no String variables%s", "") : fmi2OK;
}

/* ---- FMU state ------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    BatInstance *b = (BatInstance *)c;
    BatSnapshot *snap = (BatSnapshot *)*state;
    if (!snap) {
        snap = (BatSnapshot *)b->cb.allocateMemory(1, sizeof *snap);
        if (!snap)
            return fail(b, "fmi2GetFMUstate: out of memory%s", "");
    }
    bat_get_state(&b->core, snap);
    *state = snap;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    BatInstance *b = (BatInstance *)c;
    if (!state)
        return fail(b, "fmi2SetFMUstate: null state%s", "");
    return (fmi2Status)bat_set_state(&b->core, "fmi2SetFMUstate", (const BatSnapshot *)state);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    BatInstance *b = (BatInstance *)c;
    if (state && *state) {
        b->cb.freeMemory(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    (void)c; (void)state;
    *size = BAT_SERIALIZED_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    return (fmi2Status)bat_serialize(CORE(c), "fmi2SerializeFMUstate", (const BatSnapshot *)state,
                                     (unsigned char *)bytes, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    BatInstance *b = (BatInstance *)c;
    BatSnapshot snap;
    if (bat_deserialize(&b->core, "fmi2DeSerializeFMUstate", (const unsigned char *)bytes, size, &snap) != BAT_OK)
        return fmi2Error;
    if (!*state && !(*state = b->cb.allocateMemory(1, sizeof(BatSnapshot))))
        return fail(b, "fmi2DeSerializeFMUstate: out of memory%s", "");
    memcpy(*state, &snap, sizeof snap);
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real du[], fmi2Real dz[])
{
    (void)u; (void)nu; (void)z; (void)nz; (void)du; (void)dz;
    return fail((BatInstance *)c, "fmi2GetDirectionalDerivative is not provided (providesDirectionalDerivative=false)%s", "");
}

/* ---- co-simulation ------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    return (fmi2Status)bat_set_input_derivatives(CORE(c), "fmi2SetRealInputDerivatives", vr, nvr, order, value);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail((BatInstance *)c, "BAT does not provide output derivatives (maxOutputDerivativeOrder=0)%s", "");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)bat_do_step(CORE(c), t, h);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return fail((BatInstance *)c, "fmi2CancelStep: doStep never runs asynchronously%s", "");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    return fail((BatInstance *)c, "fmi2GetStatus: no asynchronous status%s", "");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    BatInstance *b = (BatInstance *)c;
    if (s != fmi2LastSuccessfulTime)
        return fail(b, "fmi2GetRealStatus supports fmi2LastSuccessfulTime only%s", "");
    *value = b->core.s.last_successful_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    return fail((BatInstance *)c, "fmi2GetIntegerStatus: no integer status%s", "");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    BatInstance *b = (BatInstance *)c;
    if (s != fmi2Terminated)
        return fail(b, "fmi2GetBooleanStatus supports fmi2Terminated only%s", "");
    *value = b->core.s.terminated ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    return fail((BatInstance *)c, "fmi2GetStringStatus: no string status%s", "");
}
