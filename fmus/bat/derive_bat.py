"""Derive the BAT equations of motion (dissertation eq 6) with sympy and
generate their C right-hand side.

Run from the repository root:

    python fmus/bat/derive_bat.py

It rewrites fmus/bat/src/bat_generated.c and bat_generated.h.  The model:

* generalized coordinates Q = [Theta, Phi, Psi, L_t, theta', phi'] (eq 9);
  the first three are free, the last three are prescribed by the winches;
* body attitude R_GB = Rz(Theta) Ry(Phi) Rz(Psi) R_GN Ry(theta') Rx(phi'),
  R_GN = diag(-1, 1, -1) turns the aerospace body frame (x forward/upstream,
  y starboard, z down) into the ground frame (x downstream, z up);
* bridle point p_B = L_eff e_t, e_t = Rz(Theta) Ry(Phi) e_z, with the
  trifilar shortening L_eff = sqrt(L_t^2 - 2 r_t^2 (1 - cos(Theta + Psi)))
  that makes the twist restoring moment come out of the Lagrangian
  (conservative); Theta + Psi is the twist of the body's tether attachments
  against the ground's (the turn left after a minimal tilt onto the tether);
* kinetic energy of the rigid body about its centre of mass plus the fluid
  kinetic energy of the added mass, taken on the velocity relative to a
  uniform current U (Kirchhoff; exact for a uniform current held constant,
  and it yields the Munk moment); gravity at the centre of mass, buoyancy at
  the centre of buoyancy.

The generated code is the kinematics: R, p_B, its Jacobian J_B = dp_B/dQ,
the angular-velocity map W (omega_b = W Qdot) and their rates
H = d(J_B Qdot)/dQ (= dJ_B/dt, J_B being a gradient), dW/dt and
d(W Qdot)/dQ, plus the energy T + V.  bat_model.c assembles Lagrange's
equations from them (eq 6): with T = sum_b 1/2 e_b^T K_b e_b over the
centre of mass, the centre of buoyancy relative to U and the rotation,
e_b = A_b Qdot - u_b,

    d/dt dT/dQdot - dT/dQ = sum_b A_b^T K_b (A_b Qdd + G_b Qdot)
                            + (dA_b/dt - G_b)^T K_b e_b,   G_b = de_b/dQ,

for each free coordinate i: sum_j D_ij qdd_j + h_i = Q_i, and for L_t, whose
multiplier is the tether tension: tension = Q_L - (a_L . qdd_free + c_L),
and likewise for theta' and phi', whose multipliers are the pitch and roll
moments the tethers carry: M = Q - (a_M qdd_free + c_M).  With eqs 2-4 they
split the tension among the three tethers (bat_model.c).  Until issue 16
this script expanded those rows symbolically (sp.diff of T and V); the
generated rows cost about three times the instructions of the assembly
(docs/bat_model.md, "The cost of one control step").
"""
from __future__ import annotations

import pathlib
import sys

import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.precedence import PRECEDENCE

HERE = pathlib.Path(__file__).resolve().parent
OUT_C = HERE / "src" / "bat_generated.c"
OUT_H = HERE / "src" / "bat_generated.h"

NQ = 6
FREE = (0, 1, 2)
PRESCRIBED = (3, 4, 5)


def rot_x(a):
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a):
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def model():
    q = sp.Matrix(sp.symbols("q0:6", real=True))
    qd = sp.Matrix(sp.symbols("qd0:6", real=True))
    qdd = sp.Matrix(sp.symbols("qdd0:6", real=True))
    Th, Ph, Ps, L, tp, pp = q
    names = ("m Ixx Iyy Izz max may maz Jax Jay Jaz "
             "xC zC xB zB g Bf rt2").split()
    P = sp.symbols(names, real=True)
    m, Ixx, Iyy, Izz, max_, may, maz, Jax, Jay, Jaz, xC, zC, xB, zB, g, Bf, rt2 = P
    U = sp.Matrix(sp.symbols("U0:3", real=True))

    R_GN = sp.diag(-1, 1, -1)
    R_tp_pp = rot_y(tp) * rot_x(pp)
    R = rot_z(Th) * rot_y(Ph) * rot_z(Ps) * R_GN * R_tp_pp

    # body angular velocity: omega_b = sum_k (R_k+1 ... R_n)^T a_k qd_k
    ex, ey, ez = sp.eye(3)[:, 0], sp.eye(3)[:, 1], sp.eye(3)[:, 2]
    W = sp.zeros(3, NQ)
    W[:, 5] = ex
    W[:, 4] = rot_x(pp).T * ey
    W[:, 2] = (R_GN * R_tp_pp).T * ez
    W[:, 1] = (rot_z(Ps) * R_GN * R_tp_pp).T * ey
    W[:, 0] = (rot_y(Ph) * rot_z(Ps) * R_GN * R_tp_pp).T * ez
    W = sp.simplify(W)
    omega = W * qd

    e_t = rot_z(Th) * rot_y(Ph) * ez
    # Rz(Th) Ry(Ph) Rz(Ps) = [Rz(Th) Ry(Ph) Rz(-Th)] Rz(Th + Ps): a minimal
    # tilt of the vertical onto the tether, then a turn Th + Ps about it,
    # which is the twist of the body's attachments against the ground's
    twist = Th + Ps
    L_eff = sp.sqrt(L**2 - 2 * rt2 * (1 - sp.cos(twist)))
    p_B = L_eff * e_t
    J_B = p_B.jacobian(q)

    def point_velocity_body(r):
        """Body-frame velocity of body point r (relative to the bridle)."""
        return R.T * (J_B * qd) + omega.cross(r)

    r_C = sp.Matrix([xC, 0, zC])
    r_B = sp.Matrix([xB, 0, zB])
    v_C = point_velocity_body(r_C)
    v_rel_B = point_velocity_body(r_B) - R.T * U

    T_rigid = (m * v_C.dot(v_C) + Ixx * omega[0]**2 + Iyy * omega[1]**2
               + Izz * omega[2]**2) / 2
    T_fluid = (max_ * v_rel_B[0]**2 + may * v_rel_B[1]**2 + maz * v_rel_B[2]**2
               + Jax * omega[0]**2 + Jay * omega[1]**2 + Jaz * omega[2]**2) / 2
    T = T_rigid + T_fluid
    z_C = (p_B + R * r_C)[2]
    z_B = (p_B + R * r_B)[2]
    V = m * g * z_C - Bf * z_B

    # rates of the kinematics, for the Lagrange rows assembled in bat_model.c
    H = (J_B * qd).jacobian(q)
    W_dot = sp.Matrix(3, NQ, lambda i, j: sum(sp.diff(W[i, j], q[k]) * qd[k] for k in range(NQ)))
    W_q = (W * qd).jacobian(q)
    energy = T + V
    return dict(q=q, qd=qd, qdd=qdd, P=P, names=names, U=U, R=R, W=W,
                L_eff=L_eff, p_B=p_B, J_B=J_B, H=H, W_dot=W_dot, W_q=W_q, T=T, V=V, energy=energy)


class CPrinter(C99CodePrinter):
    """C99, with small integer powers as products (pow(x, 3) is a libm call)."""

    def _print_Pow(self, expr):
        base, exp = expr.as_base_exp()
        if exp.is_Integer and 2 <= abs(exp) <= 4:
            product = "*".join([self.parenthesize(base, PRECEDENCE["Mul"] + 1)] * abs(int(exp)))
            return product if exp > 0 else f"1.0/({product})"
        return super()._print_Pow(expr)


def ccode(expr):
    return CPrinter().doprint(expr)


def c_function(name, args, outputs, symbol_map, prelude=()):
    """C source of one function computing the named output expressions;
    prelude: (symbol, expression) pairs computed first, which the outputs use."""
    exprs = [e for _, mat in outputs for e in mat]
    subexprs, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("x"),
                               optimizations="basic")
    lines = [f"void {name}({args})", "{"]
    for sym, e in prelude:
        lines.append(f"    const double {sym} = {ccode(e.xreplace(symbol_map))};")
    for sym, e in subexprs:
        lines.append(f"    const double {sym} = {ccode(e.xreplace(symbol_map))};")
    k = 0
    for out, mat in outputs:
        for idx in range(len(mat)):
            lines.append(f"    {out}[{idx}] = {ccode(reduced[k].xreplace(symbol_map))};")
            k += 1
    lines.append("}")
    return "\n".join(lines)


def c_scalar_function(name, args, expr, symbol_map):
    subexprs, reduced = sp.cse([expr], symbols=sp.numbered_symbols("x"),
                               optimizations="basic")
    lines = [f"double {name}({args})", "{"]
    for sym, e in subexprs:
        lines.append(f"    const double {sym} = {ccode(e.xreplace(symbol_map))};")
    lines.append(f"    return {ccode(reduced[0].xreplace(symbol_map))};")
    lines.append("}")
    return "\n".join(lines)


def generate():
    M = model()
    symbol_map = {}
    for i in range(NQ):
        symbol_map[M["q"][i]] = sp.Symbol(f"q[{i}]")
        symbol_map[M["qd"][i]] = sp.Symbol(f"qd[{i}]")
        symbol_map[M["qdd"][i]] = sp.Symbol(f"qdd[{i}]")
    for i in range(3):
        symbol_map[M["U"][i]] = sp.Symbol(f"U[{i}]")
    for n, s in zip(M["names"], M["P"]):
        symbol_map[s] = sp.Symbol(f"p->{n}")

    struct = ["/* Inertial parameters of the Lagrangian (SI units). */",
              "typedef struct {"]
    struct += [f"    double {n};" for n in M["names"]]
    struct += ["} BatInertial;"]
    kin_args = ("const double q[6], const double qd[6], double R[9], double pB[3], double JB[18], double W[18], "
                "double H[18], double Wdot[18], double Wq[18], const BatInertial *p")
    en_args = "const double q[6], const double qd[6], const double U[3], const BatInertial *p"

    # the trifilar length once: its powers (1/L_eff, L_eff^-3) are products of it
    L_eff = sp.Symbol("L_eff", positive=True)
    kinematics = [(name, M[key].subs(M["L_eff"], L_eff)) for name, key in
                  (("R", "R"), ("pB", "p_B"), ("JB", "J_B"), ("W", "W"), ("H", "H"), ("Wdot", "W_dot"),
                   ("Wq", "W_q"))]
    kin = c_function("bat_kinematics", kin_args, kinematics, symbol_map, prelude=[(L_eff, M["L_eff"])])
    en = c_scalar_function("bat_energy", en_args, M["energy"], symbol_map)

    banner = "/* Generated by fmus/bat/derive_bat.py; do not edit. */\n"
    header = banner + "\n".join([
        "#ifndef BAT_GENERATED_H", "#define BAT_GENERATED_H", "",
        *struct, "",
        "/* Rotation body->ground R (row-major), bridle position pB, its Jacobian",
        "   JB = d pB / dQ (3x6 row-major), the body angular-velocity map",
        "   omega_b = W Qdot (3x6 row-major) and their rates: H = d(JB Qdot)/dQ",
        "   (= dJB/dt), Wdot = dW/dt and Wq = d(W Qdot)/dQ (3x6 row-major). */",
        f"void bat_kinematics({kin_args});",
        "/* Kinetic (rigid + added mass, relative to U) plus potential energy. */",
        f"double bat_energy({en_args});",
        "", "#endif", ""])
    source = banner + "\n".join([
        "#include <math.h>", '#include "bat_generated.h"', "", kin, "", en, ""])
    return header, source


def main(argv):
    header, source = generate()
    if "--check" in argv:
        stale = [p for p, text in ((OUT_H, header), (OUT_C, source))
                 if not p.exists() or p.read_text() != text]
        if stale:
            print("stale generated files: " + ", ".join(map(str, stale)))
            return 1
        print("generated files are up to date")
        return 0
    OUT_H.write_text(header)
    OUT_C.write_text(source)
    print(f"wrote {OUT_H} and {OUT_C}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
