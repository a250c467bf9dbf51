/* BAT plant physics (docs/bat_model.md).  Hand-written glue around the
   generated Lagrangian (bat_generated.c): winch dynamics, prescribed
   coordinates of eqs 2-5, partitioned hydrodynamics of eqs 12-13 and the
   tether tension. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "bat_model.h"

static const double PI = 3.14159265358979323846;

static double sq(double a) { return a * a; }
static double clamp(double a, double lo, double hi) { return a < lo ? lo : (a > hi ? hi : a); }
static void cross(const double a[3], const double b[3], double c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}
static double dot(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static double norm(const double a[3]) { return sqrt(dot(a, a)); }

/* Individual tether lengths from L_t, theta', phi' (inverse of eqs 2-4). */
static void tether_lengths(double L, double tp, double pp, double a_long, double a_lat, double l[3])
{
    const double d1 = a_long * tan(tp), d2 = a_lat * tan(pp);
    l[0] = L + 2.0 * d1 / 3.0;
    l[1] = L - d1 / 3.0 - d2 / 2.0;
    l[2] = L - d1 / 3.0 + d2 / 2.0;
}

static double trifilar_radius_squared(const BatVariables *v)
{
    /* Mean squared distance of the attachments from their centroid: the
       centre tether 2/3 l_sep_long ahead, the pair 1/3 behind, +-l_sep_lat/2. */
    const double a = v->l_sep_long, b = v->l_sep_lat;
    return (sq(2.0 * a / 3.0) + 2.0 * (sq(a / 3.0) + sq(b / 2.0))) / 3.0;
}

int bat_check_parameters(const BatVariables *v, char *msg, size_t msglen)
{
    const double *values = (const double *)v;
    for (int i = 0; i < BAT_N_VARIABLES; i++) {
        const BatVariableInfo *info = &BAT_VARIABLE_INFO[i];
        const double x = values[i];
        if (info->causality == BAT_OUTPUT)
            continue;
        if (!isfinite(x)) {
            snprintf(msg, msglen, "%s = %g is not a finite number", info->name, x);
            return 1;
        }
        if (info->causality == BAT_PARAMETER && (x < info->min || x > info->max)) {
            snprintf(msg, msglen, "%s = %g is outside its declared range [%g, %g]",
                     info->name, x, info->min, info->max);
            return 1;
        }
    }
    if (v->net_buoyancy <= 0.0) {
        snprintf(msg, msglen, "net_buoyancy = %g must be positive (the body must float)", v->net_buoyancy);
        return 1;
    }
    if (v->x_cm <= 0.0 || v->x_cm >= 1.0) {
        snprintf(msg, msglen, "x_cm = %g must lie inside (0, 1) of the body length", v->x_cm);
        return 1;
    }
    if (2.0 * trifilar_radius_squared(v) >= 0.25 * sq(v->L_t0)) {
        snprintf(msg, msglen, "L_t0 = %g m is too short for tether separations l_sep_long = %g m, l_sep_lat = %g m",
                 v->L_t0, v->l_sep_long, v->l_sep_lat);
        return 1;
    }
    return 0;
}

void bat_derive(const BatVariables *v, BatDerived *d)
{
    BatInertial *p = &d->inertial;
    const double Lb = v->body_length, rhoV = v->rho * v->body_volume;
    const double m = rhoV / (1.0 + v->net_buoyancy); /* (B - W) / W = net_buoyancy */
    const double kyz2 = sq(v->gyration_yz);
    p->m = m;
    p->Ixx = m * sq(v->gyration_x);
    p->Iyy = m * kyz2;
    p->Izz = m * kyz2;
    p->max = v->ca_axial * rhoV;
    p->may = v->ca_transverse * rhoV;
    p->maz = v->ca_transverse * rhoV;
    p->Jax = 0.0; /* body of revolution: no added inertia about its axis */
    p->Jay = v->ca_rotation * rhoV * kyz2;
    p->Jaz = v->ca_rotation * rhoV * kyz2;
    /* Body frame: origin at the bridle, x forward, y starboard, z down. */
    p->xC = (v->x_bridle - v->x_cm) * Lb;
    p->zC = -v->z_bridle + v->z_cm;
    p->xB = (v->x_bridle - v->x_cb) * Lb;
    p->zB = -v->z_bridle;
    p->g = v->g;
    p->Bf = rhoV * v->g;
    p->rt2 = trifilar_radius_squared(v);

    const double zc = -v->z_bridle; /* hull centreline */
    d->r_cm[0] = p->xC; d->r_cm[1] = 0.0; d->r_cm[2] = p->zC;
    d->r_ac[0] = (v->x_bridle - v->x_ac_body) * Lb; d->r_ac[1] = 0.0; d->r_ac[2] = zc;
    d->r_turbine[0] = p->xB; d->r_turbine[1] = 0.0; d->r_turbine[2] = zc;
    d->r_H[0] = (v->x_bridle - v->x_H) * Lb; d->r_H[1] = 0.0; d->r_H[2] = zc;
    d->r_V[0] = (v->x_bridle - v->x_V) * Lb; d->r_V[1] = 0.0; d->r_V[2] = zc - v->h_V;
    d->A_body = 0.25 * PI * sq(v->body_diameter);
    d->A_H = v->K_A * v->K_A_H * v->A_H0;
    d->A_V = v->K_A * v->K_A_V * v->A_V0;
    /* ring wing: effective aspect ratio 2 d / l, Oswald efficiency as stabilisers */
    d->k_induced_body = 1.0 / (PI * v->oswald * 2.0 * v->body_diameter / Lb);
}

int bat_initial_state(const BatVariables *v, double x[BAT_NX], char *msg, size_t msglen)
{
    (void)msg; (void)msglen;
    x[0] = v->Theta0; x[1] = v->Phi0; x[2] = v->Psi0;
    x[3] = v->dTheta0; x[4] = v->dPhi0; x[5] = v->dPsi0;
    tether_lengths(v->L_t0, v->theta_p0, v->phi_p0, v->l_sep_long, v->l_sep_lat, x + 6);
    x[9] = x[10] = x[11] = 0.0;
    return 0;
}

/* Smooth stall blend: 0 attached, 1 separated (Beard and McLain 2012). */
static double stall_blend(double angle, double angle_stall, double M)
{
    const double a = exp(-M * (angle - angle_stall)), b = exp(M * (angle + angle_stall));
    return (1.0 + a + b) / ((1.0 + a) * (1.0 + b));
}

/* Lift and drag coefficients of a finite wing through the full incidence range. */
static void wing_coefficients(double alpha, double aspect, double alpha_stall, double M,
                              double cd0, double oswald, double *cl, double *cd)
{
    const double slope = 2.0 * PI * aspect / (aspect + 2.0);
    const double sigma = stall_blend(alpha, alpha_stall, M);
    const double s = sin(alpha), c = cos(alpha);
    const double cl_attached = slope * alpha;
    *cl = (1.0 - sigma) * cl_attached + sigma * 2.0 * s * fabs(s) * c;
    *cd = cd0 + (1.0 - sigma) * sq(cl_attached) / (PI * oswald * aspect) + sigma * 2.0 * s * s;
}

/* Velocity of body point r relative to the flow, in body axes: v_P - U. */
static void air_relative_velocity(const BatEval *ev, const double U_body[3], const double r[3], double va[3])
{
    const double *vB = ev->vB;
    double wxr[3];
    cross(ev->omega, r, wxr);
    for (int i = 0; i < 3; i++) {
        const double vB_body = ev->R[i] * vB[0] + ev->R[3 + i] * vB[1] + ev->R[6 + i] * vB[2];
        va[i] = vB_body + wxr[i] - U_body[i];
    }
}

/* The bridle's velocity and the body's angular velocity, once per state. */
static void body_velocities(BatEval *ev)
{
    for (int i = 0; i < 3; i++) {
        double vB = 0.0, omega = 0.0;
        for (int j = 0; j < 6; j++) {
            vB += ev->JB[6 * i + j] * ev->qd[j];
            omega += ev->W[6 * i + j] * ev->qd[j];
        }
        ev->vB[i] = vB;
        ev->omega[i] = omega;
    }
}

/* Adds the generalized forces of body-frame force F (at body point r) and
   moment M: Q_j += (R F).JB_j + W_j.(r x F + M). */
static void add_generalized_force(const BatEval *ev, const double r[3], const double F[3],
                                  const double M[3], double Q[6])
{
    double FG[3], rxF[3];
    for (int i = 0; i < 3; i++)
        FG[i] = ev->R[3 * i] * F[0] + ev->R[3 * i + 1] * F[1] + ev->R[3 * i + 2] * F[2];
    cross(r, F, rxF);
    for (int j = 0; j < 6; j++) {
        double qj = 0.0;
        for (int i = 0; i < 3; i++)
            qj += FG[i] * ev->JB[6 * i + j] + ev->W[6 * i + j] * (rxF[i] + M[i]);
        Q[j] += qj;
    }
}

/* Hull (shroud + turbine): axisymmetric normal force with stall, drag,
   turbine thrust along the axis (eq 12, body part). */
static void hull_forces(const BatVariables *v, const BatDerived *d, const BatEval *ev,
                        const double U_body[3], double Q[6])
{
    double va[3], F[3] = {0, 0, 0};
    const double zero[3] = {0, 0, 0};
    air_relative_velocity(ev, U_body, d->r_ac, va);
    const double V = norm(va);
    if (V < 1e-12)
        return;
    const double qA = 0.5 * v->rho * V * V * d->A_body * v->aero_scale;
    const double cos_eta = clamp(va[0] / V, -1.0, 1.0);
    const double eta = acos(cos_eta), sin_eta = sin(eta);
    const double sigma = stall_blend(eta, v->alpha_stall_body, v->stall_sharpness);
    const double cl_attached = v->CL_alpha_body * eta;
    /* cl / sin(eta), finite as eta -> 0 */
    const double eta_over_sin = eta < 1e-6 ? 1.0 + eta * eta / 6.0 : eta / sin_eta;
    const double cl_per_sin = (1.0 - sigma) * v->CL_alpha_body * eta_over_sin + sigma * 2.0 * sin_eta * cos_eta;
    const double cd = v->CD0_body + (1.0 - sigma) * d->k_induced_body * sq(cl_attached)
                      + sigma * 1.2 * sin_eta * sin_eta;
    /* e_D = -va/V; lift along x_b - (x_b.e_D) e_D, whose length is sin(eta) */
    const double e_D[3] = {-va[0] / V, -va[1] / V, -va[2] / V};
    const double xb_dot_eD = e_D[0];
    const double lift_dir[3] = {1.0 - xb_dot_eD * e_D[0], -xb_dot_eD * e_D[1], -xb_dot_eD * e_D[2]};
    for (int i = 0; i < 3; i++)
        F[i] = qA * (cd * e_D[i] + cl_per_sin * lift_dir[i]);
    add_generalized_force(ev, d->r_ac, F, zero, Q);

    /* turbine thrust along -x_b, momentum theory on the axial flow */
    double vt[3];
    air_relative_velocity(ev, U_body, d->r_turbine, vt);
    const double thrust[3] = {-0.5 * v->rho * d->A_body * v->CT_turbine * v->aero_scale * vt[0] * fabs(vt[0]), 0, 0};
    add_generalized_force(ev, d->r_turbine, thrust, zero, Q);
}

/* One stabiliser: lift and drag in the plane spanned by body x and axis
   n_axis (2 = z for the horizontal, 1 = y for the vertical stabiliser);
   incidence_offset adds to the local incidence (rudder, hull downwash). */
static void stabiliser_forces(const BatVariables *v, const BatEval *ev, const double U_body[3],
                              const double r[3], double area, double aspect, int n_axis,
                              double incidence_offset, double Q[6])
{
    double va[3], F[3] = {0, 0, 0};
    const double zero[3] = {0, 0, 0};
    if (area <= 0.0)
        return;
    air_relative_velocity(ev, U_body, r, va);
    const double ux = va[0], un = va[n_axis];
    const double V = sqrt(ux * ux + un * un);
    if (V < 1e-12)
        return;
    const double incidence = atan2(un, ux) + incidence_offset;
    double cl, cd;
    wing_coefficients(incidence, aspect, v->alpha_stall_stab, v->stall_sharpness, v->CD0_stab, v->oswald, &cl, &cd);
    const double qA = 0.5 * v->rho * V * V * area * v->aero_scale;
    /* drag along the local flow -va, lift perpendicular: (un, -ux) / V */
    F[0] = qA * (-cd * ux + cl * un) / V;
    F[n_axis] = qA * (-cd * un - cl * ux) / V;
    add_generalized_force(ev, r, F, zero, Q);
}

/* Lagrange's equations of eq 6 for all six coordinates, assembled from the
   kinematics (derive_bat.py): T = sum_b 1/2 e_b^T K_b e_b over the centre of
   mass (K = m), the centre of buoyancy relative to the flow (K = M_a) and the
   rotation (K = I_C + J_a), e_b = A_b Qdot - u_b.  Row k is
       sum_b [A_b^T K_b (A_b Qdd + G_b Qdot) + (dA_b/dt - G_b)^T K_b e_b]_k + dV/dq_k,
   G_b = de_b/dQ.  For a body point r: A = R^T JB - [r]x W, u = R^T U (centre
   of buoyancy) or 0, and with dR/dq_j = R [W_j]x,
       G_b Qdot = -omega x s + R^T (H Qdot) + (Wq Qdot) x r,   s = R^T (JB Qdot - U),
       (dA/dt - G)_j = W_j x s - omega x (R^T JB)_j + r x (Wq - Wdot)_j;
   for the rotation A = W, G = Wq, dA/dt = Wdot.  With the free accelerations
   left out this gives coefficient rows a[k] (of qdd_free) and rests c[k]:
   row k = a[k] . qdd_free + c[k]. */
static void add_body_term(const double A[3][6], const double F[3][6], const double e[3], const double w[3],
                          const double K[3], double a[6][3], double c[6])
{
    double KA[3][6], Ke[3];
    for (int i = 0; i < 3; i++) {
        Ke[i] = K[i] * e[i];
        for (int k = 0; k < 6; k++)
            KA[i][k] = K[i] * A[i][k];
    }
    for (int k = 0; k < 6; k++) {
        c[k] += KA[0][k] * w[0] + KA[1][k] * w[1] + KA[2][k] * w[2]
                + F[0][k] * Ke[0] + F[1][k] * Ke[1] + F[2][k] * Ke[2];
        for (int j = 0; j < 3; j++)
            a[k][j] += KA[0][k] * A[0][j] + KA[1][k] * A[1][j] + KA[2][k] * A[2][j];
    }
}

/* The term of body point r with K, s = R^T (JB Qdot - U) (U = 0 for the centre of mass). */
static void add_point_term(const BatEval *ev, const double RtJ[3][6], const double wxRtJ[3][6],
                           const double dW[3][6], const double RtHqd[3], const double Wqqd[3],
                           const double s[3], const double r[3], const double K[3], const double qdd[6],
                           double a[6][3], double c[6])
{
    double A[3][6], F[3][6];
    for (int j = 0; j < 6; j++) {
        const double Wj[3] = {ev->W[j], ev->W[6 + j], ev->W[12 + j]};
        const double dWj[3] = {dW[0][j], dW[1][j], dW[2][j]};
        double rxW[3], Wxs[3], rxdW[3];
        cross(r, Wj, rxW);
        cross(Wj, s, Wxs);
        cross(r, dWj, rxdW);
        for (int i = 0; i < 3; i++) {
            A[i][j] = RtJ[i][j] - rxW[i];
            F[i][j] = Wxs[i] - wxRtJ[i][j] + rxdW[i];
        }
    }
    double wxr[3], wxs[3], Wqxr[3], e[3], w[3];
    cross(ev->omega, r, wxr);
    cross(ev->omega, s, wxs);
    cross(Wqqd, r, Wqxr);
    for (int i = 0; i < 3; i++) {
        e[i] = s[i] + wxr[i];
        w[i] = A[i][3] * qdd[3] + A[i][4] * qdd[4] + A[i][5] * qdd[5] - wxs[i] + RtHqd[i] + Wqxr[i];
    }
    add_body_term(A, F, e, w, K, a, c);
}

static void lagrange_rows(const BatEval *ev, const BatDerived *d, const double U[3], double a[6][3], double c[6])
{
    const BatInertial *p = &d->inertial;
    const double *R = ev->R, *qd = ev->qd, *qdd = ev->qdd;
    double RtJ[3][6], wxRtJ[3][6], dW[3][6], Hqd[3] = {0, 0, 0}, Wqqd[3] = {0, 0, 0};
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 6; j++) {
            RtJ[i][j] = R[i] * ev->JB[j] + R[3 + i] * ev->JB[6 + j] + R[6 + i] * ev->JB[12 + j];
            dW[i][j] = ev->Wq[6 * i + j] - ev->Wdot[6 * i + j];
            Hqd[i] += ev->H[6 * i + j] * qd[j];
            Wqqd[i] += ev->Wq[6 * i + j] * qd[j];
        }
    for (int j = 0; j < 6; j++) {
        const double RtJj[3] = {RtJ[0][j], RtJ[1][j], RtJ[2][j]};
        double wx[3];
        cross(ev->omega, RtJj, wx);
        wxRtJ[0][j] = wx[0]; wxRtJ[1][j] = wx[1]; wxRtJ[2][j] = wx[2];
    }
    double RtHqd[3], s_C[3], s_B[3];
    for (int i = 0; i < 3; i++) {
        RtHqd[i] = R[i] * Hqd[0] + R[3 + i] * Hqd[1] + R[6 + i] * Hqd[2];
        s_C[i] = R[i] * ev->vB[0] + R[3 + i] * ev->vB[1] + R[6 + i] * ev->vB[2];
        s_B[i] = R[i] * (ev->vB[0] - U[0]) + R[3 + i] * (ev->vB[1] - U[1]) + R[6 + i] * (ev->vB[2] - U[2]);
    }
    for (int k = 0; k < 6; k++) {
        c[k] = 0.0;
        a[k][0] = a[k][1] = a[k][2] = 0.0;
    }
    const double K_C[3] = {p->m, p->m, p->m}, K_B[3] = {p->max, p->may, p->maz};
    const double r_C[3] = {p->xC, 0.0, p->zC}, r_B[3] = {p->xB, 0.0, p->zB};
    add_point_term(ev, RtJ, wxRtJ, dW, RtHqd, Wqqd, s_C, r_C, K_C, qdd, a, c);
    add_point_term(ev, RtJ, wxRtJ, dW, RtHqd, Wqqd, s_B, r_B, K_B, qdd, a, c);
    /* the rotation: A = W, dA/dt - G = Wdot - Wq, e = omega, G Qdot = Wq Qdot */
    double A[3][6], F[3][6], w[3];
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 6; j++) {
            A[i][j] = ev->W[6 * i + j];
            F[i][j] = -dW[i][j];
        }
        w[i] = A[i][3] * qdd[3] + A[i][4] * qdd[4] + A[i][5] * qdd[5] + Wqqd[i];
    }
    const double K_rot[3] = {p->Ixx + p->Jax, p->Iyy + p->Jay, p->Izz + p->Jaz};
    add_body_term(A, F, ev->omega, w, K_rot, a, c);
    /* V = m g z_C - B z_B: dz_P/dq_k = JB_zk + (R (W_k x r_P))_z */
    for (int k = 0; k < 6; k++) {
        const double Wk[3] = {ev->W[k], ev->W[6 + k], ev->W[12 + k]};
        double WxrC[3], WxrB[3];
        cross(Wk, r_C, WxrC);
        cross(Wk, r_B, WxrB);
        const double dzC = ev->JB[12 + k] + R[6] * WxrC[0] + R[7] * WxrC[1] + R[8] * WxrC[2];
        const double dzB = ev->JB[12 + k] + R[6] * WxrB[0] + R[7] * WxrB[1] + R[8] * WxrB[2];
        c[k] += p->m * p->g * dzC - p->Bf * dzB;
    }
}

/* Solves the 3x3 system D x = b (D symmetric positive definite). */
static void solve3(const double D[9], const double b[3], double x[3])
{
    const double a = D[0], bb = D[1], c = D[2], e = D[4], f = D[5], i = D[8];
    const double A0 = e * i - f * f, A1 = c * f - bb * i, A2 = bb * f - c * e;
    const double det = a * A0 + bb * A1 + c * A2;
    const double B1 = a * i - c * c, B2 = bb * c - a * f, C2 = a * e - bb * bb;
    x[0] = (A0 * b[0] + A1 * b[1] + A2 * b[2]) / det;
    x[1] = (A1 * b[0] + B1 * b[1] + B2 * b[2]) / det;
    x[2] = (A2 * b[0] + B2 * b[1] + C2 * b[2]) / det;
}

/* theta' or phi' = atan(dl / a) and its first two derivatives (eqs 2-3). */
static void induced_angle(double dl, double dl_d, double dl_dd, double a, double out[3])
{
    const double s = a * a + dl * dl;
    out[0] = atan(dl / a);
    out[1] = a * dl_d / s;
    out[2] = a * dl_dd / s - 2.0 * a * dl * dl_d * dl_d / (s * s);
}

void bat_winch(const BatVariables *v, const double x0[BAT_NX], double dt, double x[BAT_NX])
{
    const double commands[3] = {v->u_center, v->u_stbd, v->u_port};
    const double decay = exp(-dt / v->tau_winch), settled = -expm1(-dt / v->tau_winch); /* 1 - decay */
    for (int i = 0; i < 3; i++) {
        /* s' = (c - s) / tau with c held (the same saturated command as bat_rhs), l' = s */
        const double c = clamp(commands[i], -v->u_max, v->u_max), lag = x0[9 + i] - c;
        x[9 + i] = c + lag * decay;
        x[6 + i] = x0[6 + i] + c * dt + lag * v->tau_winch * settled;
    }
}

void bat_inputs_of(const BatVariables *v, BatInputs *in)
{
    in->rudder = v->rudder;
    in->wind[0] = v->v_wind_x;
    in->wind[1] = v->v_wind_y;
    in->wind[2] = v->v_wind_z;
}

void bat_rhs(const BatVariables *v, const BatInputs *in, const BatDerived *d, const double x[BAT_NX],
             double xdot[BAT_NX], BatEval *ev_out)
{
    BatEval local, *ev = ev_out ? ev_out : &local;
    const double commands[3] = {v->u_center, v->u_stbd, v->u_port};
    double sdot[3];
    for (int i = 0; i < 3; i++) {
        /* eq 5 with a first-order winch and its speed limit */
        sdot[i] = (clamp(commands[i], -v->u_max, v->u_max) - x[9 + i]) / v->tau_winch;
        xdot[6 + i] = x[9 + i];
        xdot[9 + i] = sdot[i];
    }
    const double *l = x + 6, *s = x + 9;
    double tp[3], pp[3];
    induced_angle(l[0] - 0.5 * (l[1] + l[2]), s[0] - 0.5 * (s[1] + s[2]),
                  sdot[0] - 0.5 * (sdot[1] + sdot[2]), v->l_sep_long, tp);          /* eq 3 */
    induced_angle(l[2] - l[1], s[2] - s[1], sdot[2] - sdot[1], v->l_sep_lat, pp); /* eq 2 */
    const double q[6] = {x[0], x[1], x[2], (l[0] + l[1] + l[2]) / 3.0, tp[0], pp[0]}; /* eq 4 */
    const double qd[6] = {x[3], x[4], x[5], (s[0] + s[1] + s[2]) / 3.0, tp[1], pp[1]};
    memcpy(ev->q, q, sizeof q);
    memcpy(ev->qd, qd, sizeof qd);
    ev->qdd[3] = (sdot[0] + sdot[1] + sdot[2]) / 3.0;
    ev->qdd[4] = tp[2];
    ev->qdd[5] = pp[2];
    bat_kinematics(q, qd, ev->R, ev->pB, ev->JB, ev->W, ev->H, ev->Wdot, ev->Wq, &d->inertial);
    body_velocities(ev);

    const double *U = in->wind;
    double U_body[3];
    for (int i = 0; i < 3; i++)
        U_body[i] = ev->R[i] * U[0] + ev->R[3 + i] * U[1] + ev->R[6 + i] * U[2];

    double Q[6] = {0, 0, 0, 0, 0, 0};
    if (v->aero_scale > 0.0) {
        hull_forces(v, d, ev, U_body, Q);
        /* the hull's lift turns the flow at the tail by -downwash times its incidence */
        double va[3];
        air_relative_velocity(ev, U_body, d->r_ac, va);
        const double alpha_hull = atan2(va[2], fabs(va[0]) + 1e-12);
        stabiliser_forces(v, ev, U_body, d->r_H, d->A_H, v->AR_H, 2, v->incidence_H - v->downwash_H * alpha_hull, Q);
        /* the fin stands above the hull's wake: no sidewash */
        stabiliser_forces(v, ev, U_body, d->r_V, d->A_V, v->AR_V, 1, -v->rudder_effectiveness * in->rudder, Q);
    }
    /* twist damping acts on the twist Theta + Psi (see derive_bat.py) */
    const double twist_moment = -v->twist_damping * (qd[0] + qd[2]);
    Q[0] += twist_moment;
    Q[2] += twist_moment;

    double rows_a[6][3], rows_c[6], D[9], rhs[3], qdd_free[3];
    lagrange_rows(ev, d, U, rows_a, rows_c);
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++)
            D[3 * i + j] = rows_a[i][j];
        rhs[i] = Q[i] - rows_c[i];
    }
    solve3(D, rhs, qdd_free);
    for (int i = 0; i < 3; i++) {
        xdot[i] = x[3 + i];
        xdot[3 + i] = qdd_free[i];
        ev->qdd[i] = qdd_free[i];
    }
    /* Lagrange multiplier of L_t; dp_B/dL = (L / L_eff) e_t gives the force. */
    const double *aL = rows_a[3];
    const double multiplier = Q[3] - (aL[0] * qdd_free[0] + aL[1] * qdd_free[1] + aL[2] * qdd_free[2] + rows_c[3]);
    for (int j = 0; j < 3; j++) {
        ev->aM[j] = rows_a[4][j];
        ev->aM[3 + j] = rows_a[5][j];
    }
    ev->cM[0] = rows_c[4];
    ev->cM[1] = rows_c[5];
    const double L_eff = sqrt(q[3] * q[3] - 2.0 * d->inertial.rt2 * (1.0 - cos(q[0] + q[2])));
    ev->tension = multiplier * L_eff / q[3];
    ev->multiplier_L = multiplier;
    memcpy(ev->Q, Q, sizeof Q);
    air_relative_velocity(ev, U_body, d->r_turbine, ev->v_app_body);
}

/* The three tethers' tensions.  The multipliers of theta' and phi' are the
   pitch and roll moments the tethers hold the body at; with eqs 2-4 the
   virtual work of the tether pulls T_i over dl_i is lambda_L dL_t +
   M_theta dtheta' + M_phi dphi', so T_i = lambda_L / 3 + M_theta dtheta'/dl_i
   + M_phi dphi'/dl_i.  They sum to lambda_L; one of them reaching zero is a
   slack line, which the lumped tether does not stop at. */
static void tether_tensions(BatVariables *v, const BatEval *ev)
{
    const double *aM = ev->aM, *cM = ev->cM, *a = ev->qdd;
    const double M_theta = ev->Q[4] - (aM[0] * a[0] + aM[1] * a[1] + aM[2] * a[2] + cM[0]);
    const double M_phi = ev->Q[5] - (aM[3] * a[0] + aM[4] * a[1] + aM[5] * a[2] + cM[1]);
    const double dl_theta = v->l1 - 0.5 * (v->l2 + v->l3), dl_phi = v->l3 - v->l2;
    const double g_theta = v->l_sep_long / (sq(v->l_sep_long) + sq(dl_theta));  /* dtheta'/dl1 (eq 3) */
    const double g_phi = v->l_sep_lat / (sq(v->l_sep_lat) + sq(dl_phi));        /* dphi'/dl3 (eq 2) */
    const double share = ev->multiplier_L / 3.0;                                  /* dL_t/dl_i (eq 4) */
    v->tension_center = share + M_theta * g_theta;
    v->tension_stbd = share - 0.5 * M_theta * g_theta - M_phi * g_phi;
    v->tension_port = share - 0.5 * M_theta * g_theta + M_phi * g_phi;
    v->tension_min = fmin(v->tension_center, fmin(v->tension_stbd, v->tension_port));
}

void bat_outputs(BatVariables *v, const BatDerived *d, const double x[BAT_NX])
{
    double xdot[BAT_NX];
    BatEval ev;
    BatInputs in;
    bat_inputs_of(v, &in);
    bat_rhs(v, &in, d, x, xdot, &ev);
    const double *R = ev.R, *omega = ev.omega, *vB = ev.vB;
    double wxr[3], pos[3], vel[3];
    cross(omega, d->r_cm, wxr);
    for (int i = 0; i < 3; i++) {
        pos[i] = ev.pB[i] + R[3 * i] * d->r_cm[0] + R[3 * i + 1] * d->r_cm[1] + R[3 * i + 2] * d->r_cm[2];
        vel[i] = vB[i] + R[3 * i] * wxr[0] + R[3 * i + 1] * wxr[1] + R[3 * i + 2] * wxr[2];
    }
    v->x = pos[0]; v->y = pos[1]; v->z = pos[2];
    v->u = vel[0]; v->v = vel[1]; v->w = vel[2];
    /* Euler angles (ZYX) of the body relative to N = diag(-1, 1, -1) ground:
       x upstream, y starboard, z down. */
    v->theta = asin(clamp(R[6], -1.0, 1.0));
    v->phi = atan2(-R[7], -R[8]);
    v->psi = atan2(R[3], -R[0]);
    v->p = omega[0]; v->q = omega[1]; v->r = omega[2];
    v->Theta = x[0]; v->Phi = x[1]; v->Psi = x[2];
    v->twist = x[0] + x[2];
    v->dTheta = x[3]; v->dPhi = x[4]; v->dPsi = x[5];
    v->L_t = ev.q[3]; v->theta_p = ev.q[4]; v->phi_p = ev.q[5];
    v->l1 = x[6]; v->l2 = x[7]; v->l3 = x[8];
    v->speed_center = x[9]; v->speed_stbd = x[10]; v->speed_port = x[11];
    /* va is the body's velocity relative to the flow: alpha = atan2(w, u) */
    const double *va = ev.v_app_body;
    const double V = norm(va);
    v->v_app = V;
    v->alpha = atan2(va[2], va[0]);
    v->beta = V > 0.0 ? asin(clamp(va[1] / V, -1.0, 1.0)) : 0.0;
    const double U[3] = {v->v_wind_x, v->v_wind_y, v->v_wind_z};
    const double Uabs = norm(U);
    v->power_factor = Uabs > 0.0 ? pow(V / Uabs, 3.0) : 0.0; /* eq 23 */
    v->tension = ev.tension;
    v->energy = bat_energy(ev.q, ev.qd, U, &d->inertial);
    tether_tensions(v, &ev);
}
