/* The FMI 2.0 skeleton under the conformance test FMUs (tests/fmus/decay,
   events, rigid, discard, chatty): fmi2model.c implements every fmi2
   function once, over the Model that each FMU's own C file defines (its
   variables by value reference, its equations and its hooks).  Compiled
   with each of them by tests/fmus/build.py.

   Every variable lives in the instance's arrays, indexed by value
   reference: r (Real), i (Integer) and b (Boolean).  Model exchange hands
   the continuous states to the master; co-simulation integrates them with
   classic RK4 sub-steps, splitting at time events and running the model's
   event update after each sub-step. */
#ifndef FMI2MODEL_H
#define FMI2MODEL_H

#include "fmi2Functions.h"

#define MAX_VR 32          /* value references 0 .. MAX_VR - 1 of each type */
#define MAX_STATES 4

/* what a value reference is: settable when, readable always (V_NONE: not a variable) */
typedef enum { V_NONE, V_FIXED, V_TUNABLE, V_INPUT, V_OUTPUT, V_LOCAL } Role;

typedef enum { M_INSTANTIATED, M_INIT, M_EVENT, M_CONT, M_STEP, M_TERMINATED, M_ERROR } Mode;

typedef struct {
    double r[MAX_VR];
    int i[MAX_VR];
    int b[MAX_VR];
    double time;
    double next_event;       /* the next time event (INFINITY: none) */
    double last_successful;  /* co-simulation: the end of the last sub-step that succeeded */
    long steps;              /* co-simulation steps done since initialization */
    int stopped;             /* co-simulation: a step was discarded; the slave cannot go on */
    Mode mode;
    int cosim;
    int logging;
    fmi2CallbackFunctions cb;
    char name[64];
} Instance;

typedef struct {
    const char *guid;
    const char *model_name;
    int nx;                      /* continuous states (Reals) */
    int nz;                      /* event indicators */
    int state[MAX_STATES];       /* value references of the states */
    int derivative[MAX_STATES];  /* and of their derivatives */
    Role real[MAX_VR], integer[MAX_VR], boolean[MAX_VR];
    double real_start[MAX_VR];
    int integer_start[MAX_VR], boolean_start[MAX_VR];
    double fixed_step;           /* > 0: the only communication step size fmi2DoStep accepts */
    double max_substep;          /* longest RK4 sub-step of co-simulation, s */

    /* the equations (initialize and evaluate are required, the rest may be NULL) */
    fmi2Status (*initialize)(Instance *);   /* exitInitializationMode: check parameters, set the states */
    void (*evaluate)(Instance *);           /* outputs and derivatives from time, states, inputs, parameters */
    void (*indicators)(Instance *, double z[]);
    int (*update)(Instance *);              /* event mode: the discrete update; 1 if the states changed;
                                               sets next_event */
    int (*step_event)(Instance *);          /* fmi2CompletedIntegratorStep: 1 to enter event mode */
    fmi2Status (*substep)(Instance *);      /* co-simulation: after each sub-step (fmi2Discard stops the step) */
    fmi2Status (*stepped)(Instance *);      /* co-simulation: after each communication step */
    void (*instantiated)(Instance *);
    void (*terminated)(Instance *);
} Model;

extern const Model MODEL;   /* defined by each FMU */

/* the logger callback: messages of status fmi2OK only when logging is on, others always */
void say(Instance *o, fmi2Status status, const char *category, const char *fmt, ...);
/* the logger callback whatever fmi2SetDebugLogging said */
void tell(Instance *o, fmi2Status status, const char *category, const char *fmt, ...);

#define FAIL(o, ...) (say((o), fmi2Error, "logStatusError", __VA_ARGS__), fmi2Error)

#endif
