/* FMI 2.0 co-simulation interface of the BAT model; SUNDIALS CVODE
   integrates the model inside fmi2DoStep (Adams with fixed-point iteration:
   the model is not stiff at its nominal winch lag, and a restart after every
   changed input then needs no Jacobian). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>

#include "fmi2Functions.h"
#include "bat_model.h"

typedef enum { PHASE_INSTANTIATED, PHASE_INIT, PHASE_STEP, PHASE_TERMINATED, PHASE_ERROR } Phase;

/* Everything an FMU state snapshot holds. */
typedef struct {
    BatVariables v;
    double x[BAT_NX];
    double time;
    int phase;
    int terminated;
    double last_successful_time;
    double h_last; /* CVODE's last internal step size (0: let CVODE choose) */
} BatSnapshot;

typedef struct {
    BatSnapshot s;
    BatDerived d;
    fmi2CallbackFunctions cb;
    char *name;
    int logging;
    int outputs_stale;
    int needs_reinit;
    SUNContext ctx;
    void *cvode;
    N_Vector y;
    SUNNonlinearSolver NLS;
} BatInstance;

#define SNAPSHOT_MAGIC 0x42415431u /* "BAT1" */

static void logf_(BatInstance *b, fmi2Status status, const char *category, const char *fmt, ...)
{
    if (!b->cb.logger)
        return;
    /* errors and discards are always reported; the rest only with debug logging */
    if (!b->logging && status != fmi2Error && status != fmi2Discard && status != fmi2Fatal)
        return;
    char buffer[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buffer, sizeof buffer, fmt, ap);
    va_end(ap);
    b->cb.logger(b->cb.componentEnvironment, b->name, status, category, "%s", buffer);
}

static fmi2Status fail(BatInstance *b, const char *fmt, const char *detail)
{
    logf_(b, fmi2Error, "logStatusError", fmt, detail);
    return fmi2Error;
}

static void set_start_values(BatInstance *b)
{
    double *values = (double *)&b->s.v;
    for (int i = 0; i < BAT_N_VARIABLES; i++)
        values[i] = BAT_VARIABLE_INFO[i].start;
    b->s.time = 0.0;
    b->s.phase = PHASE_INSTANTIATED;
    b->s.terminated = 0;
    b->s.last_successful_time = 0.0;
    b->s.h_last = 0.0;
    b->outputs_stale = 1;
    b->needs_reinit = 1;
}

/* ---- CVODE callbacks --------------------------------------------------- */

static int cvode_rhs(realtype t, N_Vector y, N_Vector ydot, void *user)
{
    (void)t;
    BatInstance *b = (BatInstance *)user;
    bat_rhs(&b->s.v, &b->d, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot), NULL);
    const double *f = N_VGetArrayPointer(ydot);
    for (int i = 0; i < BAT_NX; i++)
        if (!isfinite(f[i]))
            return 1; /* recoverable: CVODE retries with a smaller step */
    return 0;
}

/* Smallest zenith the coordinates of eq 9 represent: at Phi = 0 azimuth and
   twist turn about the same axis and the mass matrix is singular. */
#define MIN_ZENITH 0.01
/* Beyond a quarter turn of twist the three tethers would cross each other. */
#define MAX_TWIST 1.5707963267948966
#define N_ROOTS 4

/* Root functions: tether tension, altitude of the centre of mass, zenith, twist. */
static int cvode_roots(realtype t, N_Vector y, realtype *g, void *user)
{
    (void)t;
    BatInstance *b = (BatInstance *)user;
    double xdot[BAT_NX];
    BatEval ev;
    bat_rhs(&b->s.v, &b->d, N_VGetArrayPointer(y), xdot, &ev);
    const double *r = b->d.r_cm;
    g[0] = ev.tension;
    g[1] = ev.pB[2] + ev.R[6] * r[0] + ev.R[7] * r[1] + ev.R[8] * r[2];
    g[2] = N_VGetArrayPointer(y)[1] - MIN_ZENITH;
    g[3] = MAX_TWIST - fabs(N_VGetArrayPointer(y)[0] + N_VGetArrayPointer(y)[2]);
    return 0;
}

static void cvode_error_handler(int code, const char *module, const char *function, char *msg, void *user)
{
    BatInstance *b = (BatInstance *)user;
    logf_(b, fmi2Warning, "logSolver", "%s/%s (%d): %s", module, function, code, msg);
}

static const char *failure_reason(const double g[N_ROOTS], char *buffer, size_t n, const BatVariables *v)
{
    if (g[0] <= 0.0)
        snprintf(buffer, n, "the tether went slack (tension %.3g N); the model is outside its validity", g[0]);
    else if (g[1] <= 0.0)
        snprintf(buffer, n, "the body reached the ground (z = %.3g m)", g[1]);
    else if (g[2] <= 0.0)
        snprintf(buffer, n, "the zenith Phi = %.3g rad reached %g rad: the tether angles of eq 9 are singular at the vertical",
                 v->Phi, MIN_ZENITH);
    else
        snprintf(buffer, n, "the twist Theta + Psi = %.3g rad passed a quarter turn: the three tethers would cross (yaw divergence)",
                 v->twist);
    return buffer;
}

static int solver_create(BatInstance *b)
{
    if (SUNContext_Create(NULL, &b->ctx) != 0)
        return 1;
    b->y = N_VNew_Serial(BAT_NX, b->ctx);
    b->cvode = CVodeCreate(CV_ADAMS, b->ctx);
    if (!b->y || !b->cvode)
        return 1;
    memcpy(N_VGetArrayPointer(b->y), b->s.x, sizeof b->s.x);
    if (CVodeInit(b->cvode, cvode_rhs, b->s.time, b->y) != CV_SUCCESS)
        return 1;
    b->NLS = SUNNonlinSol_FixedPoint(b->y, 0, b->ctx);
    if (!b->NLS || CVodeSetNonlinearSolver(b->cvode, b->NLS) != CV_SUCCESS)
        return 1;
    CVodeSetUserData(b->cvode, b);
    CVodeSetErrHandlerFn(b->cvode, cvode_error_handler, b);
    CVodeRootInit(b->cvode, N_ROOTS, cvode_roots);
    return 0;
}

static void solver_free(BatInstance *b)
{
    if (b->cvode) CVodeFree(&b->cvode);
    if (b->NLS) SUNNonlinSolFree(b->NLS);
    if (b->y) N_VDestroy(b->y);
    if (b->ctx) SUNContext_Free(&b->ctx);
    b->cvode = NULL; b->NLS = NULL; b->y = NULL; b->ctx = NULL;
}

static int solver_reinit(BatInstance *b)
{
    memcpy(N_VGetArrayPointer(b->y), b->s.x, sizeof b->s.x);
    if (CVodeReInit(b->cvode, b->s.time, b->y) != CV_SUCCESS)
        return 1;
    /* start from the last step size instead of CVODE's estimate: the restart
       after a changed input then costs no extra right-hand-side evaluations */
    CVodeSetInitStep(b->cvode, b->s.h_last);
    CVodeSStolerances(b->cvode, b->s.v.rtol, b->s.v.atol);
    CVodeSetMaxNumSteps(b->cvode, (long)b->s.v.max_steps);
    /* the roots are failure conditions; report them only when crossed downward */
    int direction[N_ROOTS] = {-1, -1, -1, -1};
    CVodeSetRootDirection(b->cvode, direction);
    b->needs_reinit = 0;
    return 0;
}

static void refresh_outputs(BatInstance *b)
{
    if (b->outputs_stale) {
        bat_outputs(&b->s.v, &b->d, b->s.x);
        b->outputs_stale = 0;
    }
}

/* Parameters -> derived constants and initial state; 0 on success. */
static int prepare_initial_state(BatInstance *b)
{
    char msg[512];
    if (bat_check_parameters(&b->s.v, msg, sizeof msg)) {
        logf_(b, fmi2Error, "logStatusError", "invalid parameter: %s", msg);
        return 1;
    }
    bat_derive(&b->s.v, &b->d);
    bat_initial_state(&b->s.v, b->s.x, msg, sizeof msg);
    b->outputs_stale = 1;
    refresh_outputs(b);
    return 0;
}

/* ---- FMI 2.0 common functions ------------------------------------------ */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[])
{
    (void)n; (void)categories;
    ((BatInstance *)c)->logging = on;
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
    b->logging = logging;
    const char *n = name ? name : "BAT";
    b->name = (char *)cb->allocateMemory(strlen(n) + 1, 1);
    strcpy(b->name, n);
    if (type != fmi2CoSimulation) {
        logf_(b, fmi2Error, "logStatusError", "BAT supports co-simulation only (model exchange requested)");
        goto error;
    }
    if (!guid || strcmp(guid, BAT_GUID) != 0) {
        logf_(b, fmi2Error, "logStatusError", "GUID %s does not match this binary's %s", guid ? guid : "(null)", BAT_GUID);
        goto error;
    }
    set_start_values(b);
    if (solver_create(b)) {
        logf_(b, fmi2Error, "logStatusError", "could not create the CVODE solver");
        goto error;
    }
    return b;
error:
    solver_free(b);
    cb->freeMemory(b->name);
    cb->freeMemory(b);
    return NULL;
}

void fmi2FreeInstance(fmi2Component c)
{
    BatInstance *b = (BatInstance *)c;
    if (!b)
        return;
    solver_free(b);
    b->cb.freeMemory(b->name);
    b->cb.freeMemory(b);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)stopTimeDefined; (void)stopTime;
    BatInstance *b = (BatInstance *)c;
    if (b->s.phase != PHASE_INSTANTIATED)
        return fail(b, "fmi2SetupExperiment is allowed only after instantiation or reset%s", "");
    if (toleranceDefined)
        b->s.v.rtol = tolerance;
    b->s.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    BatInstance *b = (BatInstance *)c;
    if (b->s.phase != PHASE_INSTANTIATED)
        return fail(b, "fmi2EnterInitializationMode called twice%s", "");
    b->s.phase = PHASE_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    BatInstance *b = (BatInstance *)c;
    if (b->s.phase != PHASE_INIT)
        return fail(b, "fmi2ExitInitializationMode called outside initialization mode%s", "");
    if (prepare_initial_state(b)) {
        b->s.phase = PHASE_ERROR;
        return fmi2Error;
    }
    if (!(b->s.v.tension > 0.0)) {
        logf_(b, fmi2Error, "logStatusError", "initial state has a slack tether (tension %g N): check Phi0, dPhi0 and the flow", b->s.v.tension);
        b->s.phase = PHASE_ERROR;
        return fmi2Error;
    }
    if (!(b->s.v.Phi > MIN_ZENITH)) {
        logf_(b, fmi2Error, "logStatusError", "Phi0 = %g rad: the zenith must exceed %g rad (the tether angles of eq 9 are singular at the vertical)", b->s.v.Phi, MIN_ZENITH);
        b->s.phase = PHASE_ERROR;
        return fmi2Error;
    }
    if (!(fabs(b->s.v.twist) < MAX_TWIST)) {
        logf_(b, fmi2Error, "logStatusError", "Theta0 + Psi0 = %g rad: the twist must stay within a quarter turn", b->s.v.twist);
        b->s.phase = PHASE_ERROR;
        return fmi2Error;
    }
    if (!(b->s.v.z > 0.0)) {
        logf_(b, fmi2Error, "logStatusError", "initial state has the body below the ground (z = %g m)", b->s.v.z);
        b->s.phase = PHASE_ERROR;
        return fmi2Error;
    }
    b->s.last_successful_time = b->s.time;
    b->needs_reinit = 1;
    b->s.phase = PHASE_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    BatInstance *b = (BatInstance *)c;
    b->s.phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    set_start_values((BatInstance *)c);
    return fmi2OK;
}

/* ---- variable access ---------------------------------------------------- */

static int vr_index(unsigned vr) { return (vr >= 1 && vr <= BAT_N_VARIABLES) ? (int)vr - 1 : -1; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    BatInstance *b = (BatInstance *)c;
    if (b->s.phase == PHASE_INIT && b->outputs_stale && prepare_initial_state(b))
        return fmi2Error;
    if (b->s.phase == PHASE_STEP || b->s.phase == PHASE_TERMINATED)
        refresh_outputs(b);
    const double *values = (const double *)&b->s.v;
    for (size_t i = 0; i < nvr; i++) {
        const int k = vr_index(vr[i]);
        if (k < 0)
            return fail(b, "fmi2GetReal: unknown value reference%s", "");
        value[i] = values[k];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    BatInstance *b = (BatInstance *)c;
    double *values = (double *)&b->s.v;
    for (size_t i = 0; i < nvr; i++) {
        const int k = vr_index(vr[i]);
        if (k < 0)
            return fail(b, "fmi2SetReal: unknown value reference%s", "");
        const BatVariableInfo *info = &BAT_VARIABLE_INFO[k];
        if (info->causality == BAT_OUTPUT)
            return fail(b, "fmi2SetReal: %s is an output and cannot be set", info->name);
        if (info->causality == BAT_PARAMETER && b->s.phase != PHASE_INSTANTIATED && b->s.phase != PHASE_INIT)
            return fail(b, "fmi2SetReal: %s is a fixed parameter; set it before fmi2ExitInitializationMode", info->name);
        if (!isfinite(value[i])) {
            logf_(b, fmi2Error, "logStatusError", "fmi2SetReal: %s = %g is not finite", info->name, value[i]);
            return fmi2Error;
        }
        if (values[k] != value[i]) {
            /* an unchanged value is no discontinuity: keep CVODE's history */
            values[k] = value[i];
            b->outputs_stale = 1;
            b->needs_reinit = 1;
        }
    }
    return fmi2OK;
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
    *snap = b->s;
    *state = snap;
    /* integrate onward from a fresh CVODE start, exactly as after a restore */
    b->needs_reinit = 1;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    BatInstance *b = (BatInstance *)c;
    if (!state)
        return fail(b, "fmi2SetFMUstate: null state%s", "");
    b->s = *(const BatSnapshot *)state;
    if (b->s.phase == PHASE_STEP || b->s.phase == PHASE_TERMINATED) {
        char msg[512];
        if (bat_check_parameters(&b->s.v, msg, sizeof msg))
            return fail(b, "fmi2SetFMUstate: the state holds invalid parameters: %s", msg);
        bat_derive(&b->s.v, &b->d);
    }
    b->outputs_stale = 1;
    b->needs_reinit = 1;
    return fmi2OK;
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
    *size = sizeof(unsigned) + sizeof(BatSnapshot);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    BatInstance *b = (BatInstance *)c;
    const unsigned magic = SNAPSHOT_MAGIC;
    if (size < sizeof magic + sizeof(BatSnapshot))
        return fail(b, "fmi2SerializeFMUstate: buffer too small%s", "");
    memcpy(bytes, &magic, sizeof magic);
    memcpy(bytes + sizeof magic, state, sizeof(BatSnapshot));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    BatInstance *b = (BatInstance *)c;
    unsigned magic;
    if (size != sizeof magic + sizeof(BatSnapshot))
        return fail(b, "fmi2DeSerializeFMUstate: %s", "the byte count does not match this BAT binary");
    memcpy(&magic, bytes, sizeof magic);
    if (magic != SNAPSHOT_MAGIC)
        return fail(b, "fmi2DeSerializeFMUstate: %s", "not a serialized BAT state");
    if (!*state && !(*state = b->cb.allocateMemory(1, sizeof(BatSnapshot))))
        return fail(b, "fmi2DeSerializeFMUstate: out of memory%s", "");
    memcpy(*state, bytes + sizeof magic, sizeof(BatSnapshot));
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
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail((BatInstance *)c, "BAT cannot interpolate inputs (canInterpolateInputs=false)%s", "");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail((BatInstance *)c, "BAT does not provide output derivatives (maxOutputDerivativeOrder=0)%s", "");
}

static fmi2Status discard(BatInstance *b, const char *reason, double t)
{
    b->s.last_successful_time = t;
    b->s.terminated = 1;
    b->outputs_stale = 1;
    logf_(b, fmi2Discard, "logStatusDiscard", "doStep discarded at t = %.6g s: %s", t, reason);
    return fmi2Discard;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    BatInstance *b = (BatInstance *)c;
    char reason[256];
    if (b->s.phase != PHASE_STEP)
        return fail(b, "fmi2DoStep is allowed only after fmi2ExitInitializationMode%s", "");
    if (b->s.terminated)
        return fail(b, "fmi2DoStep after a discarded step: %s", "reset or restore a state first");
    if (!(h > 0.0))
        return fail(b, "fmi2DoStep: the communication step size must be positive%s", "");
    if (fabs(t - b->s.time) > 1e-9 * (1.0 + fabs(t))) {
        logf_(b, fmi2Error, "logStatusError", "fmi2DoStep at t = %.9g s but the FMU is at t = %.9g s", t, b->s.time);
        return fmi2Error;
    }
    if (b->needs_reinit) {
        if (solver_reinit(b))
            return fail(b, "CVodeReInit failed%s", "");
        /* CVODE detects sign changes only; new inputs can start the step invalid */
        double g[N_ROOTS];
        cvode_roots(t, b->y, g, b);
        if (g[0] <= 0.0 || g[1] <= 0.0 || g[2] <= 0.0 || g[3] <= 0.0) {
            refresh_outputs(b);
            return discard(b, failure_reason(g, reason, sizeof reason, &b->s.v), t);
        }
    }
    long steps0 = 0, rhs0 = 0, steps1 = 0, rhs1 = 0;
    CVodeGetNumSteps(b->cvode, &steps0);
    CVodeGetNumRhsEvals(b->cvode, &rhs0);
    const double t_end = t + h;
    realtype t_reached = t;
    CVodeSetStopTime(b->cvode, t_end);
    const int flag = CVode(b->cvode, t_end, b->y, &t_reached, CV_NORMAL);
    CVodeGetNumSteps(b->cvode, &steps1);
    CVodeGetNumRhsEvals(b->cvode, &rhs1);
    b->s.v.cvode_steps = (double)(steps1 - steps0);
    if (steps1 > 0) {
        realtype h_last;
        CVodeGetLastStep(b->cvode, &h_last);
        b->s.h_last = h_last;
    }
    b->s.v.cvode_rhs_evals = (double)(rhs1 - rhs0);
    logf_(b, fmi2OK, "logSolver", "t = %g: %ld steps, %ld rhs evaluations", t_end, steps1 - steps0, rhs1 - rhs0);

    const double *y = N_VGetArrayPointer(b->y);
    for (int i = 0; i < BAT_NX; i++)
        if (!isfinite(y[i])) {
            b->needs_reinit = 1;
            return discard(b, "the state is no longer finite (the simulation diverged)", b->s.time);
        }
    memcpy(b->s.x, y, sizeof b->s.x);
    b->s.time = t_reached;
    b->outputs_stale = 1;
    if (flag == CV_ROOT_RETURN) {
        int found[N_ROOTS] = {0, 0, 0, 0};
        CVodeGetRootInfo(b->cvode, found);
        b->needs_reinit = 1;
        refresh_outputs(b);
        double g[N_ROOTS];
        for (int i = 0; i < N_ROOTS; i++)
            g[i] = found[i] ? 0.0 : 1.0;
        return discard(b, failure_reason(g, reason, sizeof reason, &b->s.v), t_reached);
    }
    if (flag < 0) {
        b->needs_reinit = 1;
        snprintf(reason, sizeof reason, "CVODE failed with %s", CVodeGetReturnFlagName(flag));
        return discard(b, reason, t_reached);
    }
    b->s.time = t_end;
    b->s.last_successful_time = t_end;
    return fmi2OK;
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
    *value = b->s.last_successful_time;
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
    *value = b->s.terminated ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    return fail((BatInstance *)c, "fmi2GetStringStatus: no string status%s", "");
}
