/* BAT plant physics: parameters -> Lagrangian constants, state derivative,
   outputs.  Independent of FMI and of the integrator. */
#ifndef BAT_MODEL_H
#define BAT_MODEL_H

#include <stddef.h>
#include "bat_generated.h"
#include "bat_variables.h"

/* State: Theta, Phi, Psi, their rates, tether lengths l1..l3, actual speeds s1..s3. */
#define BAT_NX 12

typedef struct {
    BatInertial inertial;
    double r_cm[3], r_ac[3], r_turbine[3], r_H[3], r_V[3]; /* body points rel. bridle */
    double A_body, A_H, A_V, k_induced_body;
} BatDerived;

/* The inputs that may change within a step (interpolated from their
   derivatives): the rudder and the flow.  The winch commands are held. */
typedef struct {
    double rudder;
    double wind[3];
} BatInputs;

/* The inputs of v held over the step. */
void bat_inputs_of(const BatVariables *v, BatInputs *in);

/* Everything the right-hand side produces for one state. */
typedef struct {
    double q[6], qd[6], qdd[6];
    double R[9], pB[3], JB[18], W[18];
    double H[18], Wdot[18], Wq[18]; /* d(JB qd)/dQ = dJB/dt, dW/dt, d(W qd)/dQ (3x6 row-major) */
    double vB[3];         /* bridle velocity JB qd, ground frame */
    double omega[3];      /* body angular velocity W qd, body frame */
    double tension;
    double multiplier_L;  /* Lagrange multiplier of L_t: the tethers' total pull, N */
    double Q[6];          /* generalized forces of the flow and the twist damping */
    double aM[6], cM[2];  /* Lagrange rows of theta' and phi': their moments are Q_4,5 - aM.qdd_free - cM */
    double v_app_body[3]; /* apparent flow at the turbine, body frame */
} BatEval;

/* Checks every parameter against its declared range and the model's
   consistency rules.  Returns 0 when valid, otherwise writes a message naming
   the parameter into msg. */
int bat_check_parameters(const BatVariables *v, char *msg, size_t msglen);

void bat_derive(const BatVariables *v, BatDerived *d);

/* Initial state from the initial-condition parameters; 0 on success. */
int bat_initial_state(const BatVariables *v, double x[BAT_NX], char *msg, size_t msglen);

/* State derivative with the parameters and winch commands of v and the
   rudder and flow of in; ev (optional) receives the intermediate quantities. */
void bat_rhs(const BatVariables *v, const BatInputs *in, const BatDerived *d, const double x[BAT_NX],
             double xdot[BAT_NX], BatEval *ev);

/* Tether lengths and speeds (x[6..11]) dt after x0 with the commands of v
   held: eq 5 with the first-order winch lag, solved exactly; the other
   entries of x are left alone. */
void bat_winch(const BatVariables *v, const double x0[BAT_NX], double dt, double x[BAT_NX]);

/* Writes all outputs of v for state x. */
void bat_outputs(BatVariables *v, const BatDerived *d, const double x[BAT_NX]);

#endif
