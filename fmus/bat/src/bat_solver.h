/* The BAT FMU's engine, shared by the FMI 2.0 (fmi2_bat.c) and FMI 3.0
   (fmi3_bat.c) co-simulation wrappers: instance phases, variable access,
   parameter checks at the end of initialization, SUNDIALS CVODE inside the
   communication step (Adams-Moulton with Newton iteration on the six
   mechanical states, the winches integrated exactly over the held step, the
   flow and rudder interpolated from their time derivatives when the master
   gives them, root functions for the failure conditions) and FMU state
   snapshots.

   The wrappers own memory allocation and translate the BatStatus values,
   which equal the fmi2Status and fmi3Status codes, to their API.  Messages
   name the calling FMI function through the `api` prefix ("fmi2", "fmi3")
   and the function names the wrappers pass in. */
#ifndef BAT_SOLVER_H
#define BAT_SOLVER_H

#include <stddef.h>

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "bat_model.h"

/* CVODE integrates Theta, Phi, Psi and their rates; the winch states
   (tether lengths and speeds, x[6..11]) have a closed form over a step with
   held commands (eq 5 with the first-order lag). */
#define BAT_NM 6
/* Inputs that interpolate over a step from their first and second time
   derivatives (fmi2SetRealInputDerivatives): rudder, v_wind_x, v_wind_y,
   v_wind_z.  The winch commands stay held: eq 5 is solved exactly for them. */
#define BAT_N_SMOOTH 4
#define BAT_MAX_INPUT_ORDER 2
/* A Jacobian older than this many doSteps is recomputed at the next restart. */
#define BAT_JACOBIAN_MAX_AGE 20

/* Same numbers as fmi2Status and fmi3Status. */
typedef enum { BAT_OK = 0, BAT_WARNING = 1, BAT_DISCARD = 2, BAT_ERROR = 3, BAT_FATAL = 4 } BatStatus;

typedef enum { PHASE_INSTANTIATED, PHASE_INIT, PHASE_STEP, PHASE_TERMINATED, PHASE_ERROR } BatPhase;

/* Everything an FMU state snapshot holds. */
typedef struct {
    BatVariables v;
    double x[BAT_NX];
    double time;
    int phase;
    int terminated;
    double last_successful_time;
    double h_start;  /* first internal step of the last doStep: the next restart's guess (0: CVODE's estimate) */
    /* Newton iteration matrix's Jacobian, kept across restarts (see jacobian() in bat_solver.c);
       in the snapshot so that a restored state integrates bit for bit alike */
    double jacobian[BAT_NM * BAT_NM];
    int jacobian_age;     /* doSteps since it was computed; >= BAT_JACOBIAN_MAX_AGE: none */
    int jacobian_calls;   /* CVODE's requests in the current doStep */
    /* u(t) = u + d1 (t - t0) + d2 (t - t0)^2 / 2 for the BAT_N_SMOOTH inputs,
       u their value in v and t0 the time it was set */
    double input_derivative[BAT_N_SMOOTH][BAT_MAX_INPUT_ORDER];
    double input_anchor[BAT_N_SMOOTH];
    int interpolating;    /* some input derivative is nonzero */
} BatSnapshot;

/* Receives one formatted log message. */
typedef void BatLogFunction(void *env, BatStatus status, const char *category, const char *message);

typedef struct {
    BatSnapshot s;
    BatDerived d;
    const char *api;      /* "fmi2" or "fmi3": prefix of the function names in messages */
    BatLogFunction *log;  /* may be NULL */
    void *log_env;
    int logging;          /* debug logging on: also OK and warning messages */
    int outputs_stale;
    int needs_reinit;
    SUNContext ctx;
    void *cvode;
    N_Vector y;
    SUNMatrix J;
    SUNLinearSolver LS;
    N_Vector abstol;
    int roots_on;         /* CVODE's root functions are active (see bat_do_step) */
    int margin_crossed;   /* a right-hand side in this attempt saw a failure condition */
    long jacobian_rhs_evals; /* right-hand sides spent on Jacobians, all told */
} BatSolver;

/* Serialized snapshot: a magic number, then the BatSnapshot. */
#define BAT_SNAPSHOT_MAGIC 0x42415433u /* "BAT3" */
#define BAT_SERIALIZED_SIZE (sizeof(unsigned) + sizeof(BatSnapshot))

/* Errors, discards and logStatusWarning are always passed on; the rest only with debug logging. */
void bat_log(BatSolver *b, BatStatus status, const char *category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* Logs fmt (with one %s for detail) as an error and returns BAT_ERROR. */
BatStatus bat_fail(BatSolver *b, const char *fmt, const char *detail);

/* Start values, time 0, phase instantiated (also what reset does). */
void bat_set_start_values(BatSolver *b);

/* CVODE for this instance; 0 on success.  bat_solver_free is safe on a
   partly created solver. */
int bat_solver_create(BatSolver *b);
/* Start values and a fresh CVODE solver for a new instance; 0 on success (logs why not). */
int bat_instance_start(BatSolver *b);
void bat_solver_free(BatSolver *b);

/* Phase changes; `function` names the FMI call in messages. */
BatStatus bat_setup_experiment(BatSolver *b, const char *function, int tolerance_defined, double tolerance,
                               double start_time);
BatStatus bat_enter_initialization(BatSolver *b, const char *function);
BatStatus bat_exit_initialization(BatSolver *b, const char *function);
void bat_terminate(BatSolver *b);

/* Index into BatVariables of a value reference, -1 if unknown. */
int bat_vr_index(unsigned vr);

BatStatus bat_get_values(BatSolver *b, const char *function, const unsigned vr[], size_t nvr, double value[]);
BatStatus bat_set_values(BatSolver *b, const char *function, const unsigned vr[], size_t nvr, const double value[]);
/* First or second time derivatives of inputs (FMI 2.0 fmi2SetRealInputDerivatives);
   BAT_WARNING when a winch command's derivative is ignored. */
BatStatus bat_set_input_derivatives(BatSolver *b, const char *function, const unsigned vr[], size_t nvr,
                                    const int order[], const double value[]);

/* One communication step from t to t + h.  BAT_DISCARD on a failure
   condition, with s.last_successful_time where the step stopped and
   s.terminated set. */
BatStatus bat_do_step(BatSolver *b, double t, double h);

/* FMU state. */
void bat_get_state(BatSolver *b, BatSnapshot *snapshot);
BatStatus bat_set_state(BatSolver *b, const char *function, const BatSnapshot *snapshot);
BatStatus bat_serialize(BatSolver *b, const char *function, const BatSnapshot *snapshot, unsigned char bytes[],
                        size_t size);
/* Checks a serialized state and copies it into *snapshot. */
BatStatus bat_deserialize(BatSolver *b, const char *function, const unsigned char bytes[], size_t size,
                          BatSnapshot *snapshot);

#endif
