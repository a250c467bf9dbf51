/* The BAT FMU's engine, shared by the FMI 2.0 and FMI 3.0 co-simulation
   wrappers (see bat_solver.h).  SUNDIALS CVODE integrates the model inside
   the communication step.  Every changed input is a jump in the right-hand
   side, so CVODE restarts at order 1 in most steps (docs/bat_model.md,
   Integration): the winches are solved exactly over the held step, CVODE
   integrates the six mechanical states with Adams-Moulton and Newton
   iteration on a difference-quotient Jacobian kept across restarts, and the
   restart begins with the step that passed at order 1 in the previous one.
   The flow, which eqs 26-28 make a smooth function of time, interpolates
   from the derivatives a master gives, so that it no longer jumps at every
   step.  The failure conditions are watched in every right-hand side; only a
   step that may cross one is integrated again with CVODE's root functions. */
#include <float.h>
#include <stddef.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bat_solver.h"

void bat_log(BatSolver *b, BatStatus status, const char *category, const char *fmt, ...)
{
    if (!b->log)
        return;
    /* errors, discards and the warnings a call returns are always reported; the rest
       (CVODE's own messages among them) only with debug logging */
    if (!b->logging && status != BAT_ERROR && status != BAT_DISCARD && status != BAT_FATAL
        && strcmp(category, "logStatusWarning") != 0)
        return;
    char buffer[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buffer, sizeof buffer, fmt, ap);
    va_end(ap);
    b->log(b->log_env, status, category, buffer);
}

BatStatus bat_fail(BatSolver *b, const char *fmt, const char *detail)
{
    char buffer[1024];
    snprintf(buffer, sizeof buffer, fmt, detail);
    bat_log(b, BAT_ERROR, "logStatusError", "%s", buffer);
    return BAT_ERROR;
}

void bat_set_start_values(BatSolver *b)
{
    double *values = (double *)&b->s.v;
    for (int i = 0; i < BAT_N_VARIABLES; i++)
        values[i] = BAT_VARIABLE_INFO[i].start;
    b->s.time = 0.0;
    b->s.phase = PHASE_INSTANTIATED;
    b->s.terminated = 0;
    b->s.last_successful_time = 0.0;
    b->s.h_start = 0.0;
    b->s.jacobian_age = BAT_JACOBIAN_MAX_AGE;
    b->s.jacobian_calls = 0;
    memset(b->s.input_derivative, 0, sizeof b->s.input_derivative);
    memset(b->s.input_anchor, 0, sizeof b->s.input_anchor);
    b->s.interpolating = 0;
    b->outputs_stale = 1;
    b->needs_reinit = 1;
}

/* ---- inputs interpolated over the step ------------------------------------ */

#define VARIABLE_INDEX(field) ((int)(offsetof(BatVariables, field) / sizeof(double)))
static const int SMOOTH_INPUTS[BAT_N_SMOOTH] = {VARIABLE_INDEX(rudder), VARIABLE_INDEX(v_wind_x),
                                                VARIABLE_INDEX(v_wind_y), VARIABLE_INDEX(v_wind_z)};

/* Slot of variable index k among SMOOTH_INPUTS, -1 if it is held. */
static int smooth_slot(int k)
{
    for (int i = 0; i < BAT_N_SMOOTH; i++)
        if (SMOOTH_INPUTS[i] == k)
            return i;
    return -1;
}

static double smooth_value(const BatSnapshot *s, int slot, double t)
{
    const double tau = t - s->input_anchor[slot];
    const double *d = s->input_derivative[slot];
    return ((const double *)&s->v)[SMOOTH_INPUTS[slot]] + tau * (d[0] + 0.5 * tau * d[1]);
}

/* The rudder and the flow at time t (their held values unless they interpolate). */
static void inputs_at(const BatSolver *b, double t, BatInputs *in)
{
    bat_inputs_of(&b->s.v, in);
    if (!b->s.interpolating)
        return;
    double *value[BAT_N_SMOOTH] = {&in->rudder, &in->wind[0], &in->wind[1], &in->wind[2]};
    for (int i = 0; i < BAT_N_SMOOTH; i++)
        *value[i] = smooth_value(&b->s, i, t);
}

/* Moves an interpolating input's anchor to the current time (its value to
   where the polynomial has taken it). */
static void reanchor(BatSnapshot *s, int slot)
{
    ((double *)&s->v)[SMOOTH_INPUTS[slot]] = smooth_value(s, slot, s->time);
    s->input_anchor[slot] = s->time;
}

static void update_interpolating(BatSnapshot *s)
{
    s->interpolating = 0;
    for (int i = 0; i < BAT_N_SMOOTH; i++)
        for (int j = 0; j < BAT_MAX_INPUT_ORDER; j++)
            if (s->input_derivative[i][j] != 0.0)
                s->interpolating = 1;
}

/* ---- failure conditions ------------------------------------------------- */

/* Smallest zenith the coordinates of eq 9 represent: at Phi = 0 azimuth and
   twist turn about the same axis and the mass matrix is singular. */
#define MIN_ZENITH 0.01
/* Beyond a quarter turn of twist the three tethers would cross each other. */
#define MAX_TWIST 1.5707963267948966
#define N_ROOTS 4

/* Tether tension, altitude of the centre of mass, zenith and twist margins:
   the model is valid while all four are positive. */
static void margins(double tension, double altitude, const double x[BAT_NX], double g[N_ROOTS])
{
    g[0] = tension;
    g[1] = altitude;
    g[2] = x[1] - MIN_ZENITH;
    g[3] = MAX_TWIST - fabs(x[0] + x[2]);
}

/* The margins from one right-hand side's intermediate quantities. */
static void failure_margins(const BatSolver *b, const double x[BAT_NX], const BatEval *ev, double g[N_ROOTS])
{
    const double *r = b->d.r_cm;
    margins(ev->tension, ev->pB[2] + ev->R[6] * r[0] + ev->R[7] * r[1] + ev->R[8] * r[2], x, g);
}

static int any_crossed(const double g[N_ROOTS])
{
    return !(g[0] > 0.0 && g[1] > 0.0 && g[2] > 0.0 && g[3] > 0.0);
}

/* ---- CVODE callbacks --------------------------------------------------- */

/* The full state at time t of the current step: the mechanical states from
   CVODE's y, the winch states in closed form from the step's start. */
static void full_state(const BatSolver *b, double t, const double *y, double x[BAT_NX])
{
    memcpy(x, y, BAT_NM * sizeof(double));
    bat_winch(&b->s.v, b->s.x, t - b->s.time, x);
}

static int cvode_rhs(realtype t, N_Vector y, N_Vector ydot, void *user)
{
    BatSolver *b = (BatSolver *)user;
    double x[BAT_NX], xdot[BAT_NX];
    BatInputs in;
    BatEval ev;
    full_state(b, t, N_VGetArrayPointer(y), x);
    inputs_at(b, t, &in);
    bat_rhs(&b->s.v, &in, &b->d, x, xdot, &ev);
    if (!b->roots_on && !b->margin_crossed) {
        /* every evaluation is a sample of the failure conditions, at least one per internal step */
        double g[N_ROOTS];
        failure_margins(b, x, &ev, g);
        b->margin_crossed = any_crossed(g);
    }
    double *f = N_VGetArrayPointer(ydot);
    for (int i = 0; i < BAT_NM; i++) {
        f[i] = xdot[i];
        if (!isfinite(f[i]))
            return 1; /* recoverable: CVODE retries with a smaller step */
    }
    return 0;
}

/* Jacobian for the Newton iteration, by forward differences.  It only steers
   the iteration (the error test decides the accuracy), and CVODE itself
   reuses one for up to 51 steps; its restart would recompute it every
   doStep, so the last one serves again unless it is BAT_JACOBIAN_MAX_AGE
   doSteps old or CVODE asks twice within a doStep (the iteration failed). */
static void update_jacobian(BatSolver *b, realtype t, N_Vector y, N_Vector fy)
{
    BatSnapshot *s = &b->s;
    if (s->jacobian_age >= BAT_JACOBIAN_MAX_AGE || s->jacobian_calls > 0) {
        const double *yv = N_VGetArrayPointer(y), *f0 = N_VGetArrayPointer(fy);
        const double sqrt_eps = sqrt(DBL_EPSILON);
        BatInputs in;
        inputs_at(b, t, &in);
        for (int j = 0; j < BAT_NM; j++) {
            double x[BAT_NX], xdot[BAT_NX];
            full_state(b, t, yv, x);
            /* angles and rates are of order 1 (rad, rad/s) */
            const double increment = sqrt_eps * fmax(fabs(yv[j]), 0.1);
            x[j] += increment;
            bat_rhs(&s->v, &in, &b->d, x, xdot, NULL);
            b->jacobian_rhs_evals++;
            for (int i = 0; i < BAT_NM; i++)
                s->jacobian[j * BAT_NM + i] = (xdot[i] - f0[i]) / increment;
        }
        s->jacobian_age = 0;
    }
    s->jacobian_calls++;
}

/* CVODE's linear system A = I - gamma J (CVodeSetLinSysFn), written straight
   from the kept Jacobian: the same decisions and the same numbers as CVODE's
   own (copy the saved J, or call the Jacobian when it is not ok, then scale
   and add I), without its matrix copies. */
static int linear_system(realtype t, N_Vector y, N_Vector fy, SUNMatrix A, booleantype jok, booleantype *jcur,
                         realtype gamma, void *user, N_Vector tmp1, N_Vector tmp2, N_Vector tmp3)
{
    (void)tmp1; (void)tmp2; (void)tmp3;
    BatSolver *b = (BatSolver *)user;
    if (!jok)
        update_jacobian(b, t, y, fy);
    *jcur = !jok;
    const double c = -gamma, *jac = b->s.jacobian;
    double *a = SM_DATA_D(A); /* column-major, as s.jacobian */
    for (int k = 0; k < BAT_NM * BAT_NM; k++)
        a[k] = c * jac[k];
    for (int i = 0; i < BAT_NM; i++)
        a[i * BAT_NM + i] += 1.0;
    return 0;
}

/* ---- a 6x6 dense LU solver for CVODE ------------------------------------ */

/* The elimination of SUNDIALS' dense solver (partial pivoting, column by
   column, multipliers scaled by the pivot's reciprocal), in the same order of
   operations, at the fixed size BAT_NM: the same factors and solutions, bit
   for bit, for a fraction of the generic code's instructions. */
typedef struct {
    int pivot[BAT_NM];
    sunindextype last_flag;
} SmallDense;

static SUNLinearSolver_Type small_dense_type(SUNLinearSolver S) { (void)S; return SUNLINEARSOLVER_DIRECT; }
static SUNLinearSolver_ID small_dense_id(SUNLinearSolver S) { (void)S; return SUNLINEARSOLVER_CUSTOM; }
static int small_dense_initialize(SUNLinearSolver S) { ((SmallDense *)S->content)->last_flag = 0; return SUNLS_SUCCESS; }
static sunindextype small_dense_last_flag(SUNLinearSolver S) { return ((SmallDense *)S->content)->last_flag; }

static int small_dense_setup(SUNLinearSolver S, SUNMatrix A)
{
    SmallDense *lu = (SmallDense *)S->content;
    double *a = SM_DATA_D(A); /* a[j * BAT_NM + i] = A(i, j) */
    for (int k = 0; k < BAT_NM; k++) {
        double *col_k = a + k * BAT_NM;
        int l = k;
        for (int i = k + 1; i < BAT_NM; i++)
            if (fabs(col_k[i]) > fabs(col_k[l]))
                l = i;
        lu->pivot[k] = l;
        if (col_k[l] == 0.0) {
            lu->last_flag = k + 1;
            return SUNLS_LUFACT_FAIL; /* recoverable: CVODE retries with a smaller step */
        }
        if (l != k)
            for (int j = 0; j < BAT_NM; j++) {
                const double temp = a[j * BAT_NM + l];
                a[j * BAT_NM + l] = a[j * BAT_NM + k];
                a[j * BAT_NM + k] = temp;
            }
        const double mult = 1.0 / col_k[k];
        for (int i = k + 1; i < BAT_NM; i++)
            col_k[i] *= mult;
        for (int j = k + 1; j < BAT_NM; j++) {
            double *col_j = a + j * BAT_NM;
            const double a_kj = col_j[k];
            if (a_kj != 0.0)
                for (int i = k + 1; i < BAT_NM; i++)
                    col_j[i] -= a_kj * col_k[i];
        }
    }
    lu->last_flag = 0;
    return SUNLS_SUCCESS;
}

static int small_dense_solve(SUNLinearSolver S, SUNMatrix A, N_Vector x, N_Vector rhs, realtype tol)
{
    (void)tol;
    const SmallDense *lu = (const SmallDense *)S->content;
    const double *a = SM_DATA_D(A);
    double *v = N_VGetArrayPointer(x);
    memcpy(v, N_VGetArrayPointer(rhs), BAT_NM * sizeof(double));
    for (int k = 0; k < BAT_NM; k++) {
        const int pk = lu->pivot[k];
        if (pk != k) {
            const double tmp = v[k];
            v[k] = v[pk];
            v[pk] = tmp;
        }
    }
    for (int k = 0; k < BAT_NM - 1; k++)
        for (int i = k + 1; i < BAT_NM; i++)
            v[i] -= a[k * BAT_NM + i] * v[k];
    for (int k = BAT_NM - 1; k > 0; k--) {
        v[k] /= a[k * BAT_NM + k];
        for (int i = 0; i < k; i++)
            v[i] -= a[k * BAT_NM + i] * v[k];
    }
    v[0] /= a[0];
    return SUNLS_SUCCESS;
}

static int small_dense_free(SUNLinearSolver S)
{
    if (!S)
        return SUNLS_SUCCESS;
    free(S->content);
    S->content = NULL;
    SUNLinSolFreeEmpty(S);
    return SUNLS_SUCCESS;
}

static SUNLinearSolver small_dense_create(SUNContext ctx)
{
    SUNLinearSolver S = SUNLinSolNewEmpty(ctx);
    if (!S)
        return NULL;
    S->content = calloc(1, sizeof(SmallDense));
    if (!S->content) {
        SUNLinSolFreeEmpty(S);
        return NULL;
    }
    S->ops->gettype = small_dense_type;
    S->ops->getid = small_dense_id;
    S->ops->initialize = small_dense_initialize;
    S->ops->setup = small_dense_setup;
    S->ops->solve = small_dense_solve;
    S->ops->lastflag = small_dense_last_flag;
    S->ops->free = small_dense_free;
    return S;
}

/* Root functions: the failure margins. */
static int cvode_roots(realtype t, N_Vector y, realtype *g, void *user)
{
    BatSolver *b = (BatSolver *)user;
    double x[BAT_NX], xdot[BAT_NX];
    BatInputs in;
    BatEval ev;
    full_state(b, t, N_VGetArrayPointer(y), x);
    inputs_at(b, t, &in);
    bat_rhs(&b->s.v, &in, &b->d, x, xdot, &ev);
    failure_margins(b, x, &ev, g);
    return 0;
}

static void cvode_error_handler(int code, const char *module, const char *function, char *msg, void *user)
{
    BatSolver *b = (BatSolver *)user;
    bat_log(b, BAT_WARNING, "logSolver", "%s/%s (%d): %s", module, function, code, msg);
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

int bat_instance_start(BatSolver *b)
{
    bat_set_start_values(b);
    if (bat_solver_create(b)) {
        bat_log(b, BAT_ERROR, "logStatusError", "could not create the CVODE solver");
        return 1;
    }
    return 0;
}

int bat_solver_create(BatSolver *b)
{
    if (SUNContext_Create(NULL, &b->ctx) != 0)
        return 1;
    b->y = N_VNew_Serial(BAT_NM, b->ctx);
    b->abstol = N_VNew_Serial(BAT_NM, b->ctx);
    b->cvode = CVodeCreate(CV_ADAMS, b->ctx);
    if (!b->y || !b->abstol || !b->cvode)
        return 1;
    memcpy(N_VGetArrayPointer(b->y), b->s.x, BAT_NM * sizeof(double));
    if (CVodeInit(b->cvode, cvode_rhs, b->s.time, b->y) != CV_SUCCESS)
        return 1;
    /* Newton iteration (CVODE's default) with a dense 6x6 direct solver: the
       yaw-rate mode (about -160 /s) and the stiff coupling of the rates would
       keep a fixed-point iteration below about 1 ms steps */
    b->J = SUNDenseMatrix(BAT_NM, BAT_NM, b->ctx);
    b->LS = b->J ? small_dense_create(b->ctx) : NULL;
    if (!b->LS || CVodeSetLinearSolver(b->cvode, b->LS, b->J) != CV_SUCCESS
        || CVodeSetLinSysFn(b->cvode, linear_system) != CV_SUCCESS)
        return 1;
    CVodeSetUserData(b->cvode, b);
    CVodeSetErrHandlerFn(b->cvode, cvode_error_handler, b);
    b->roots_on = 0;
    return 0;
}

void bat_solver_free(BatSolver *b)
{
    if (b->cvode) CVodeFree(&b->cvode);
    if (b->LS) SUNLinSolFree(b->LS);
    if (b->J) SUNMatDestroy(b->J);
    if (b->y) N_VDestroy(b->y);
    if (b->abstol) N_VDestroy(b->abstol);
    if (b->ctx) SUNContext_Free(&b->ctx);
    b->cvode = NULL; b->LS = NULL; b->J = NULL; b->y = NULL; b->abstol = NULL; b->ctx = NULL;
}

/* A rate error held this long moves an angle by the angles' atol: the rates' atol is atol / this. */
#define ATOL_RATE_TIME 1e-2
static int solver_reinit(BatSolver *b)
{
    memcpy(N_VGetArrayPointer(b->y), b->s.x, BAT_NM * sizeof(double));
    if (CVodeReInit(b->cvode, b->s.time, b->y) != CV_SUCCESS)
        return 1;
    /* CVODE restarts at order 1: begin with the step that passed at order 1
       after the previous restart instead of CVODE's estimate (which costs
       right-hand sides) or the last step (taken at a higher order, it fails
       the order-1 error test) */
    CVodeSetInitStep(b->cvode, b->s.h_start);
    /* per component: the angles atol, the rates atol / 10 ms */
    double *abstol = N_VGetArrayPointer(b->abstol);
    for (int i = 0; i < 3; i++) {
        abstol[i] = b->s.v.atol;
        abstol[3 + i] = b->s.v.atol / ATOL_RATE_TIME;
    }
    CVodeSVtolerances(b->cvode, b->s.v.rtol, b->abstol);
    CVodeSetMaxNumSteps(b->cvode, (long)b->s.v.max_steps);
    b->needs_reinit = 0;
    return 0;
}

/* CVODE's root functions on or off (off: the right-hand side watches the margins). */
static int set_roots(BatSolver *b, int on)
{
    if (b->roots_on == on)
        return 0;
    if (CVodeRootInit(b->cvode, on ? N_ROOTS : 0, on ? cvode_roots : NULL) != CV_SUCCESS)
        return 1;
    if (on) {
        /* the roots are failure conditions; report them only when crossed downward */
        int direction[N_ROOTS] = {-1, -1, -1, -1};
        CVodeSetRootDirection(b->cvode, direction);
    }
    b->roots_on = on;
    return 0;
}

/* The outputs of state x at time t, written into *out (the inputs at t when they interpolate). */
static void outputs_at(const BatSolver *b, double t, const double x[BAT_NX], BatVariables *out)
{
    BatInputs in;
    inputs_at(b, t, &in);
    *out = b->s.v;
    out->rudder = in.rudder;
    out->v_wind_x = in.wind[0];
    out->v_wind_y = in.wind[1];
    out->v_wind_z = in.wind[2];
    bat_outputs(out, &b->d, x);
}

/* Copies the outputs of *from into the instance's variables (its inputs keep their anchored values). */
static void take_outputs(BatSolver *b, const BatVariables *from)
{
    const double *src = (const double *)from;
    double *dst = (double *)&b->s.v;
    for (int i = 0; i < BAT_N_VARIABLES; i++)
        if (BAT_VARIABLE_INFO[i].causality == BAT_OUTPUT)
            dst[i] = src[i];
    b->outputs_stale = 0;
}

static void refresh_outputs(BatSolver *b)
{
    if (b->outputs_stale) {
        BatVariables out;
        outputs_at(b, b->s.time, b->s.x, &out);
        take_outputs(b, &out);
    }
}

/* Parameters -> derived constants and initial state; 0 on success. */
static int prepare_initial_state(BatSolver *b)
{
    char msg[512];
    if (bat_check_parameters(&b->s.v, msg, sizeof msg)) {
        bat_log(b, BAT_ERROR, "logStatusError", "invalid parameter: %s", msg);
        return 1;
    }
    bat_derive(&b->s.v, &b->d);
    bat_initial_state(&b->s.v, b->s.x, msg, sizeof msg);
    b->outputs_stale = 1;
    refresh_outputs(b);
    return 0;
}

/* ---- phases ------------------------------------------------------------ */

BatStatus bat_setup_experiment(BatSolver *b, const char *function, int tolerance_defined, double tolerance,
                               double start_time)
{
    if (b->s.phase != PHASE_INSTANTIATED)
        return bat_fail(b, "%s is allowed only after instantiation or reset", function);
    if (tolerance_defined)
        b->s.v.rtol = tolerance;
    b->s.time = start_time;
    return BAT_OK;
}

BatStatus bat_enter_initialization(BatSolver *b, const char *function)
{
    if (b->s.phase != PHASE_INSTANTIATED)
        return bat_fail(b, "%s called twice", function);
    b->s.phase = PHASE_INIT;
    return BAT_OK;
}

BatStatus bat_exit_initialization(BatSolver *b, const char *function)
{
    if (b->s.phase != PHASE_INIT)
        return bat_fail(b, "%s called outside initialization mode", function);
    if (prepare_initial_state(b)) {
        b->s.phase = PHASE_ERROR;
        return BAT_ERROR;
    }
    if (!(b->s.v.tension > 0.0)) {
        bat_log(b, BAT_ERROR, "logStatusError", "initial state has a slack tether (tension %g N): check Phi0, dPhi0 and the flow", b->s.v.tension);
        b->s.phase = PHASE_ERROR;
        return BAT_ERROR;
    }
    if (!(b->s.v.Phi > MIN_ZENITH)) {
        bat_log(b, BAT_ERROR, "logStatusError", "Phi0 = %g rad: the zenith must exceed %g rad (the tether angles of eq 9 are singular at the vertical)", b->s.v.Phi, MIN_ZENITH);
        b->s.phase = PHASE_ERROR;
        return BAT_ERROR;
    }
    if (!(fabs(b->s.v.twist) < MAX_TWIST)) {
        bat_log(b, BAT_ERROR, "logStatusError", "Theta0 + Psi0 = %g rad: the twist must stay within a quarter turn", b->s.v.twist);
        b->s.phase = PHASE_ERROR;
        return BAT_ERROR;
    }
    if (!(b->s.v.z > 0.0)) {
        bat_log(b, BAT_ERROR, "logStatusError", "initial state has the body below the ground (z = %g m)", b->s.v.z);
        b->s.phase = PHASE_ERROR;
        return BAT_ERROR;
    }
    b->s.last_successful_time = b->s.time;
    b->needs_reinit = 1;
    b->s.phase = PHASE_STEP;
    return BAT_OK;
}

void bat_terminate(BatSolver *b)
{
    b->s.phase = PHASE_TERMINATED;
}

/* ---- variable access ---------------------------------------------------- */

int bat_vr_index(unsigned vr) { return (vr >= 1 && vr <= BAT_N_VARIABLES) ? (int)vr - 1 : -1; }

BatStatus bat_get_values(BatSolver *b, const char *function, const unsigned vr[], size_t nvr, double value[])
{
    if (b->s.phase == PHASE_INIT && b->outputs_stale && prepare_initial_state(b))
        return BAT_ERROR;
    if (b->s.phase == PHASE_STEP || b->s.phase == PHASE_TERMINATED)
        refresh_outputs(b);
    const double *values = (const double *)&b->s.v;
    for (size_t i = 0; i < nvr; i++) {
        const int k = bat_vr_index(vr[i]);
        if (k < 0)
            return bat_fail(b, "%s: unknown value reference", function);
        const int slot = b->s.interpolating ? smooth_slot(k) : -1;
        value[i] = slot >= 0 ? smooth_value(&b->s, slot, b->s.time) : values[k];
    }
    return BAT_OK;
}

BatStatus bat_set_values(BatSolver *b, const char *function, const unsigned vr[], size_t nvr, const double value[])
{
    double *values = (double *)&b->s.v;
    for (size_t i = 0; i < nvr; i++) {
        const int k = bat_vr_index(vr[i]);
        if (k < 0)
            return bat_fail(b, "%s: unknown value reference", function);
        const BatVariableInfo *info = &BAT_VARIABLE_INFO[k];
        if (info->causality == BAT_OUTPUT) {
            bat_log(b, BAT_ERROR, "logStatusError", "%s: %s is an output and cannot be set", function, info->name);
            return BAT_ERROR;
        }
        if (info->causality == BAT_PARAMETER && b->s.phase != PHASE_INSTANTIATED && b->s.phase != PHASE_INIT) {
            bat_log(b, BAT_ERROR, "logStatusError", "%s: %s is a fixed parameter; set it before %sExitInitializationMode",
                    function, info->name, b->api);
            return BAT_ERROR;
        }
        if (!isfinite(value[i])) {
            bat_log(b, BAT_ERROR, "logStatusError", "%s: %s = %g is not finite", function, info->name, value[i]);
            return BAT_ERROR;
        }
        const int slot = b->s.interpolating ? smooth_slot(k) : -1;
        if (slot >= 0) {
            /* the value holds from now on: the polynomial starts again here */
            const double extrapolated = smooth_value(&b->s, slot, b->s.time);
            values[k] = value[i];
            b->s.input_anchor[slot] = b->s.time;
            if (extrapolated != value[i]) {
                b->outputs_stale = 1;
                b->needs_reinit = 1;
            }
        } else if (values[k] != value[i]) {
            /* an unchanged value is no discontinuity: keep CVODE's history */
            values[k] = value[i];
            b->outputs_stale = 1;
            b->needs_reinit = 1;
        }
    }
    return BAT_OK;
}

BatStatus bat_set_input_derivatives(BatSolver *b, const char *function, const unsigned vr[], size_t nvr,
                                    const int order[], const double value[])
{
    BatStatus status = BAT_OK;
    for (size_t i = 0; i < nvr; i++) {
        const int k = bat_vr_index(vr[i]);
        if (k < 0)
            return bat_fail(b, "%s: unknown value reference", function);
        const BatVariableInfo *info = &BAT_VARIABLE_INFO[k];
        if (info->causality != BAT_INPUT) {
            bat_log(b, BAT_ERROR, "logStatusError", "%s: %s is not an input", function, info->name);
            return BAT_ERROR;
        }
        if (order[i] < 1 || order[i] > BAT_MAX_INPUT_ORDER) {
            bat_log(b, BAT_ERROR, "logStatusError", "%s: %s: derivative order %d; BAT interpolates inputs from "
                    "their first and second derivatives", function, info->name, (int)order[i]);
            return BAT_ERROR;
        }
        if (!isfinite(value[i])) {
            bat_log(b, BAT_ERROR, "logStatusError", "%s: the derivative of %s = %g is not finite", function,
                    info->name, value[i]);
            return BAT_ERROR;
        }
        const int slot = smooth_slot(k);
        if (slot < 0) {
            bat_log(b, BAT_WARNING, "logStatusWarning", "%s: %s is held over each step (eq 5 is solved exactly "
                    "for held winch commands); its derivative is ignored", function, info->name);
            status = BAT_WARNING;
            continue;
        }
        double *d = &b->s.input_derivative[slot][order[i] - 1];
        if (*d != value[i]) {
            reanchor(&b->s, slot);
            *d = value[i];
            update_interpolating(&b->s);
            b->outputs_stale = 1;
            b->needs_reinit = 1;
        }
    }
    return status;
}

/* ---- FMU state ------------------------------------------------------------ */

void bat_get_state(BatSolver *b, BatSnapshot *snapshot)
{
    *snapshot = b->s;
    /* integrate onward from a fresh CVODE start, exactly as after a restore */
    b->needs_reinit = 1;
}

BatStatus bat_set_state(BatSolver *b, const char *function, const BatSnapshot *snapshot)
{
    b->s = *snapshot;
    if (b->s.phase == PHASE_STEP || b->s.phase == PHASE_TERMINATED) {
        char msg[512];
        if (bat_check_parameters(&b->s.v, msg, sizeof msg)) {
            bat_log(b, BAT_ERROR, "logStatusError", "%s: the state holds invalid parameters: %s", function, msg);
            return BAT_ERROR;
        }
        bat_derive(&b->s.v, &b->d);
    }
    b->outputs_stale = 1;
    b->needs_reinit = 1;
    return BAT_OK;
}

BatStatus bat_serialize(BatSolver *b, const char *function, const BatSnapshot *snapshot, unsigned char bytes[],
                        size_t size)
{
    const unsigned magic = BAT_SNAPSHOT_MAGIC;
    if (size < BAT_SERIALIZED_SIZE)
        return bat_fail(b, "%s: buffer too small", function);
    memcpy(bytes, &magic, sizeof magic);
    memcpy(bytes + sizeof magic, snapshot, sizeof(BatSnapshot));
    return BAT_OK;
}

BatStatus bat_deserialize(BatSolver *b, const char *function, const unsigned char bytes[], size_t size,
                          BatSnapshot *snapshot)
{
    unsigned magic;
    if (size != BAT_SERIALIZED_SIZE) {
        bat_log(b, BAT_ERROR, "logStatusError", "%s: the byte count does not match this BAT binary", function);
        return BAT_ERROR;
    }
    memcpy(&magic, bytes, sizeof magic);
    if (magic != BAT_SNAPSHOT_MAGIC) {
        bat_log(b, BAT_ERROR, "logStatusError", "%s: not a serialized BAT state", function);
        return BAT_ERROR;
    }
    memcpy(snapshot, bytes + sizeof magic, sizeof(BatSnapshot));
    return BAT_OK;
}

/* ---- communication step ---------------------------------------------------- */

static BatStatus discard(BatSolver *b, const char *reason, double t)
{
    b->s.last_successful_time = t;
    b->s.terminated = 1;
    b->outputs_stale = 1;
    bat_log(b, BAT_DISCARD, "logStatusDiscard", "doStep discarded at t = %.6g s: %s", t, reason);
    return BAT_DISCARD;
}

/* Not a status: the step may cross a failure condition, integrate it again with the root functions. */
#define ATTEMPT_AGAIN_WITH_ROOTS 100

/* One integration of the step from the instance's state.  Without root
   functions the right-hand side and the end state watch the failure
   margins, and any doubt (a margin crossed, a CVODE failure, a state that is
   not finite) asks for the attempt with them, from the step's start, which
   locates the crossing and reports it.  A step that crosses nothing gives
   the same result either way. */
static int attempt(BatSolver *b, double t, double h, int with_roots, long *steps, long *rhs_evals)
{
    char reason[256];
    if (with_roots)
        b->needs_reinit = 1;
    const int restart = b->needs_reinit;
    if (restart && solver_reinit(b))
        return bat_fail(b, "CVodeReInit failed%s", "");
    if (set_roots(b, with_roots))
        return bat_fail(b, "CVodeRootInit failed%s", "");
    if (with_roots) {
        /* CVODE detects sign changes only; new inputs can start the step invalid */
        double g[N_ROOTS];
        cvode_roots(t, b->y, g, b);
        if (any_crossed(g)) {
            refresh_outputs(b);
            return discard(b, failure_reason(g, reason, sizeof reason, &b->s.v), t);
        }
    }
    if (b->s.jacobian_age < BAT_JACOBIAN_MAX_AGE)
        b->s.jacobian_age++;
    b->s.jacobian_calls = 0;
    b->margin_crossed = 0;
    long steps0 = 0, rhs0 = 0, steps1 = 0, rhs1 = 0;
    const long jacobian_rhs0 = b->jacobian_rhs_evals;
    CVodeGetNumSteps(b->cvode, &steps0);
    CVodeGetNumRhsEvals(b->cvode, &rhs0);
    const double t_end = t + h;
    realtype t_reached = t;
    CVodeSetStopTime(b->cvode, t_end);
    const int flag = CVode(b->cvode, t_end, b->y, &t_reached, CV_NORMAL);
    CVodeGetNumSteps(b->cvode, &steps1);
    CVodeGetNumRhsEvals(b->cvode, &rhs1);
    *steps += steps1 - steps0;
    /* the model's evaluations: CVODE's and those of the Jacobian */
    *rhs_evals += (rhs1 - rhs0) + (b->jacobian_rhs_evals - jacobian_rhs0);
    if (restart && steps1 > 0) {
        realtype h_first;
        CVodeGetActualInitStep(b->cvode, &h_first);
        b->s.h_start = h_first;
    }

    double x[BAT_NX];
    full_state(b, t_reached, N_VGetArrayPointer(b->y), x);
    int finite = 1;
    for (int i = 0; i < BAT_NX; i++)
        finite = finite && isfinite(x[i]);
    if (!with_roots) {
        if (flag < 0 || !finite || b->margin_crossed)
            return ATTEMPT_AGAIN_WITH_ROOTS;
        BatVariables out;
        outputs_at(b, t_end, x, &out);
        double g[N_ROOTS];
        margins(out.tension, out.z, x, g);  /* the outputs hold the end state's tension and altitude */
        if (any_crossed(g))
            return ATTEMPT_AGAIN_WITH_ROOTS;
        memcpy(b->s.x, x, sizeof b->s.x);
        b->s.time = t_end;
        b->s.last_successful_time = t_end;
        take_outputs(b, &out);
        return BAT_OK;
    }
    if (!finite) {
        b->needs_reinit = 1;
        return discard(b, "the state is no longer finite (the simulation diverged)", b->s.time);
    }
    memcpy(b->s.x, x, sizeof b->s.x);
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
    refresh_outputs(b);
    return BAT_OK;
}

BatStatus bat_do_step(BatSolver *b, double t, double h)
{
    const char *api = b->api;
    if (b->s.phase != PHASE_STEP) {
        bat_log(b, BAT_ERROR, "logStatusError", "%sDoStep is allowed only after %sExitInitializationMode", api, api);
        return BAT_ERROR;
    }
    if (b->s.terminated) {
        bat_log(b, BAT_ERROR, "logStatusError", "%sDoStep after a discarded step: reset or restore a state first", api);
        return BAT_ERROR;
    }
    if (!(h > 0.0)) {
        bat_log(b, BAT_ERROR, "logStatusError", "%sDoStep: the communication step size must be positive", api);
        return BAT_ERROR;
    }
    if (fabs(t - b->s.time) > 1e-9 * (1.0 + fabs(t))) {
        bat_log(b, BAT_ERROR, "logStatusError", "%sDoStep at t = %.9g s but the FMU is at t = %.9g s", api, t, b->s.time);
        return BAT_ERROR;
    }
    long steps = 0, rhs_evals = 0;
    int status = attempt(b, t, h, 0, &steps, &rhs_evals);
    if (status == ATTEMPT_AGAIN_WITH_ROOTS)
        status = attempt(b, t, h, 1, &steps, &rhs_evals);
    b->s.v.cvode_steps = (double)steps;
    b->s.v.cvode_rhs_evals = (double)rhs_evals;
    bat_log(b, BAT_OK, "logSolver", "t = %g: %ld steps, %ld rhs evaluations%s", t + h, steps, rhs_evals,
            b->roots_on ? " (integrated again with the root functions)" : "");
    return (BatStatus)status;
}
