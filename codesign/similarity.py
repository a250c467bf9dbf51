"""Dynamic similarity between the lab-scale BAT and other scales
(dissertation section 2.4), for `codesign export --scale L`.

A value at length scale factor L is ``value * L**exponent``: L = 100 turns
the 1:100 lab model into the 10.7 m full-scale BAT, L = 0.5 halves it.
Every parameter has an explicit :class:`Law` in :data:`LAWS`, by kind
("plant" for the FMU's parameters, "controller", "flow" for the flow
perturbation of eqs 25-28, "objective" for the weights of eq 21), and the
law names its source: one of the dissertation's scaling rules, or a Froude
derivation where the text is silent (docs/exports.md has the table).

Froude similarity (the dissertation's plant rule 3) with the same gravity
and the same fluid density gives the exponent of any SI quantity from its
base units: length ~ L, time ~ L^(1/2) (so velocity ~ L^(1/2)), mass ~ L^3
and angles unchanged; :func:`froude_exponent` computes it.  Every law here
agrees with it except the dissertation's controller rules 3 and 4, kept as
the dissertation states them: kp_z ~ 1/L (Froude: L^(-1/2)), and the
lead-filter time constants tau_z, tau_theta, tau_phi and the square-wave
period T_sq ~ L (Froude: L^(1/2)).  ``laws="froude"`` (`--laws froude`)
uses the Froude exponents for those five instead (:data:`FROUDE_LAWS`):
with them, and the controller sample time and the episode's times scaled
by L^(1/2) (:data:`TIME_LAW`), the scaled BAT flies the lab-scale
trajectories in L^(1/2) times the time (angles equal, lengths times L;
tests/test_export.py checks it), which the dissertation's five do not
reproduce in this model (docs/exports.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from .errors import CodesignError

__all__ = ["Law", "LAWS", "FROUDE_LAWS", "LAW_SETS", "TIME_LAW", "SOURCES", "SimilarityError", "law_for", "scale_value", "check_scalable",
           "froude_exponent", "format_exponent", "laws_table"]

SOURCES = {
    "plant rule 1": "dissertation 2.4, plant rule 1: tether lengths scale with the model length (geometric "
                    "similarity)",
    "plant rule 2": "dissertation 2.4, plant rule 2: net buoyancy is preserved",
    "plant rule 3": "dissertation 2.4, plant rule 3: flow velocity ~ sqrt(L) (Froude number)",
    "assumption 1": "dissertation 2.4, assumption 1: the mass distribution is identical",
    "assumption 2": "dissertation 2.4, assumption 2: fluid coefficients are preserved",
    "controller rule 1": "dissertation 2.4, controller rule 1: k_d,theta and k_d,phi ~ L",
    "controller rule 2": "dissertation 2.4, controller rule 2: k_p,theta, k_p,phi and v_l^sat ~ sqrt(L)",
    "controller rule 3": "dissertation 2.4, controller rule 3: k_p,z ~ 1/L",
    "controller rule 4": "dissertation 2.4, controller rule 4: tau_phi,theta,z and T_sq ~ L",
    "time constants": "dissertation 2.4: closed-loop time constants ~ sqrt(L)",
    "Froude derivation": "not stated in the dissertation: derived from Froude similarity (same g and fluid "
                         "density: length L, time L^(1/2), mass L^3, angles unchanged)",
    "numerical setting": "a solver setting, not physics: unchanged",
}


class SimilarityError(CodesignError, ValueError):
    """A parameter without a similarity law, or a bad scale factor."""


@dataclass(frozen=True)
class Law:
    """``value(L) = value * L**exponent``."""
    exponent: Fraction
    source: str   # a key of SOURCES
    note: str = ""

    def factor(self, L: float) -> float:
        return float(L) ** float(self.exponent)

    @property
    def text(self) -> str:
        return format_exponent(self.exponent)


def _laws(rows):
    return {name: Law(Fraction(exp), source, note) for name, exp, source, note in rows}


_ANGLE = "angle: dimensionless"
_FRACTION = "fraction of the body length"
LAWS = {
    "plant": _laws([
        ("K_A", 0, "Froude derivation", "dimensionless scale on the stabiliser areas (A_H0, A_V0 carry the L^2)"),
        ("K_A_H", 0, "Froude derivation", "dimensionless scale factor"),
        ("K_A_V", 0, "Froude derivation", "dimensionless scale factor"),
        ("x_cm", 0, "assumption 1", _FRACTION),
        ("net_buoyancy", 0, "plant rule 2", "(B - W) / W"),
        ("body_length", 1, "plant rule 1", "the model length"),
        ("body_diameter", 1, "plant rule 1", "length"),
        ("body_volume", 3, "Froude derivation", "volume: L^3 by geometric similarity"),
        ("x_cb", 0, "assumption 1", _FRACTION),
        ("z_cm", 1, "assumption 1", "length"),
        ("x_bridle", 0, "plant rule 1", _FRACTION),
        ("z_bridle", 1, "plant rule 1", "length"),
        ("l_sep_long", 1, "plant rule 1", "tether attachment separation"),
        ("l_sep_lat", 1, "plant rule 1", "tether attachment separation"),
        ("gyration_x", 1, "assumption 1", "radius of gyration: a length of the mass distribution"),
        ("gyration_yz", 1, "assumption 1", "radius of gyration: a length of the mass distribution"),
        ("ca_axial", 0, "assumption 2", "added-mass coefficient"),
        ("ca_transverse", 0, "assumption 2", "added-mass coefficient"),
        ("ca_rotation", 0, "assumption 2", "added-inertia coefficient"),
        ("aero_scale", 0, "assumption 2", "dimensionless scale on the fluid forces"),
        ("CL_alpha_body", 0, "assumption 2", "per radian"),
        ("alpha_stall_body", 0, "assumption 2", _ANGLE),
        ("CD0_body", 0, "assumption 2", "drag coefficient"),
        ("CT_turbine", 0, "assumption 2", "thrust coefficient"),
        ("x_ac_body", 0, "plant rule 1", _FRACTION),
        ("stall_sharpness", 0, "assumption 2", "per radian"),
        ("A_H0", 2, "Froude derivation", "area: L^2 by geometric similarity"),
        ("A_V0", 2, "Froude derivation", "area: L^2 by geometric similarity"),
        ("AR_H", 0, "plant rule 1", "aspect ratio: a ratio of lengths"),
        ("AR_V", 0, "plant rule 1", "aspect ratio: a ratio of lengths"),
        ("x_H", 0, "plant rule 1", _FRACTION),
        ("x_V", 0, "plant rule 1", _FRACTION),
        ("h_V", 1, "plant rule 1", "length"),
        ("alpha_stall_stab", 0, "assumption 2", _ANGLE),
        ("CD0_stab", 0, "assumption 2", "drag coefficient"),
        ("oswald", 0, "assumption 2", "efficiency factor"),
        ("downwash_H", 0, "assumption 2", "downwash gradient (rad/rad)"),
        ("incidence_H", 0, "Froude derivation", _ANGLE),
        ("rudder_effectiveness", 0, "assumption 2", "rad/rad"),
        ("tau_winch", Fraction(1, 2), "time constants", "a plant time constant: Froude time"),
        ("u_max", Fraction(1, 2), "controller rule 2", "the winch speed limit follows v_l^sat (a velocity)"),
        ("twist_damping", Fraction(9, 2), "Froude derivation",
         "torque per angular rate: (m g L) / (1/T) = L^4 / L^(-1/2)"),
        ("rho", 0, "Froude derivation", "same fluid; set rho for another one (net_buoyancy keeps the masses "
                                        "consistent)"),
        ("g", 0, "Froude derivation", "same gravity"),
        ("L_t0", 1, "plant rule 1", "tether length"),
        ("theta_p0", 0, "Froude derivation", _ANGLE),
        ("phi_p0", 0, "Froude derivation", _ANGLE),
        ("Theta0", 0, "Froude derivation", _ANGLE),
        ("Phi0", 0, "Froude derivation", _ANGLE),
        ("Psi0", 0, "Froude derivation", _ANGLE),
        ("dTheta0", Fraction(-1, 2), "Froude derivation", "angular rate: 1 / time"),
        ("dPhi0", Fraction(-1, 2), "Froude derivation", "angular rate: 1 / time"),
        ("dPsi0", Fraction(-1, 2), "Froude derivation", "angular rate: 1 / time"),
        ("rtol", 0, "numerical setting", "relative tolerance"),
        ("atol", 0, "numerical setting", "absolute tolerance (review it for states of another size)"),
        ("max_steps", 0, "numerical setting", "internal-step limit"),
    ]),
    "controller": _laws([
        ("theta_sp", 0, "Froude derivation", _ANGLE),
        ("phi_sp", 0, "Froude derivation", _ANGLE),
        ("z_sp", 1, "Froude derivation", "altitude set-point: a length (geometric similarity)"),
        ("kp_z", -1, "controller rule 3", "as the dissertation states ((m/s)/m = 1/s)"),
        ("kd_z", 0, "Froude derivation", "(m/s)/(m/s): dimensionless; the dissertation gives no rule"),
        ("tau_z", 1, "controller rule 4", "as the dissertation states (a time)"),
        ("kp_theta", Fraction(1, 2), "controller rule 2", "(m/s)/rad"),
        ("kd_theta", 1, "controller rule 1", "(m/s)/(rad/s) = m/rad"),
        ("tau_theta", 1, "controller rule 4", "as the dissertation states (a time)"),
        ("kp_phi", Fraction(1, 2), "controller rule 2", "(m/s)/rad"),
        ("kd_phi", 1, "controller rule 1", "(m/s)/(rad/s) = m/rad"),
        ("tau_phi", 1, "controller rule 4", "as the dissertation states (a time)"),
        ("u_sat", Fraction(1, 2), "controller rule 2", "v_l^sat"),
        ("a_sq", 0, "Froude derivation", _ANGLE),
        ("T_sq", 1, "controller rule 4", "as the dissertation states (a time)"),
        ("Theta_lim", 0, "Froude derivation", _ANGLE),
        ("beta_bar_sp", 0, "Froude derivation", _ANGLE),
        ("v_cw_sp", Fraction(1, 2), "Froude derivation", "a velocity"),
        ("k_cw", Fraction(-1, 2), "Froude derivation", "rad/(m/s)"),
        ("phi_cw_max", 0, "Froude derivation", _ANGLE),
        ("k_beta", 0, "Froude derivation", "rad/rad"),
        ("rudder_max", 0, "Froude derivation", _ANGLE),
    ]),
    "flow": _laws([
        ("v_x_base", Fraction(1, 2), "plant rule 3", "flow velocity"),
        ("v_x0", Fraction(1, 2), "plant rule 3", "flow velocity amplitude"),
        ("v_y0", Fraction(1, 2), "plant rule 3", "flow velocity amplitude"),
        ("v_z0", Fraction(1, 2), "plant rule 3", "flow velocity amplitude"),
        ("amplitude_scale", 0, "Froude derivation", "dimensionless"),
        ("omega_dist", Fraction(-1, 2), "Froude derivation",
         "frequency: 1 / time (the Strouhal relation agrees: v / D ~ L^(1/2) / L)"),
        ("strouhal_diameter", 1, "plant rule 1", "length"),
    ]),
    "objective": _laws([
        ("k1", 0, "Froude derivation", "per rad^2: angles unchanged"),
        ("k2", 0, "Froude derivation", "per rad^2: angles unchanged"),
        ("k3", 0, "Froude derivation", "per rad^2: angles unchanged"),
    ]),
}


# the dissertation's controller rules 3 and 4 replaced by their Froude derivation
FROUDE_LAWS = {kind: dict(laws) for kind, laws in LAWS.items()}
for _name, _rule in (("kp_z", 3), ("tau_z", 4), ("tau_theta", 4), ("tau_phi", 4), ("T_sq", 4)):
    FROUDE_LAWS["controller"][_name] = Law(Fraction(-1 if _name == "kp_z" else 1, 2), "Froude derivation",
                                           f"in place of controller rule {_rule} of the dissertation")
TIME_LAW = Law(Fraction(1, 2), "time constants", "controller sample time dt, episode length and evaluation window")
LAW_SETS = {"dissertation": LAWS, "froude": FROUDE_LAWS}


def law_for(kind: str, name: str, laws: str = "dissertation") -> Law | None:
    """The law of parameter ``name`` of ``kind`` in the law set ``laws``
    ("dissertation" or "froude"), or None."""
    if laws not in LAW_SETS:
        raise SimilarityError(f"laws {laws!r}: expected one of {', '.join(LAW_SETS)}")
    return LAW_SETS[laws].get(kind, {}).get(name)


def _check_L(L):
    if not (isinstance(L, (int, float)) and math.isfinite(L) and L > 0):
        raise SimilarityError(f"scale factor L = {L!r}: must be a positive number")


def check_scalable(pairs, L, laws: str = "dissertation") -> None:
    """Raises SimilarityError naming every (kind, name) without a law (all
    at once), or a bad L."""
    _check_L(L)
    missing = [(k, n) for k, n in pairs if law_for(k, n, laws) is None]
    if missing:
        by_kind = {}
        for k, n in missing:
            by_kind.setdefault(k, []).append(n)
        listing = "; ".join(f"{k} parameters {', '.join(ns)}" for k, ns in by_kind.items())
        raise SimilarityError(f"cannot scale to L = {L:g}: no similarity law for {listing} "
                              "(codesign/similarity.py LAWS; docs/exports.md)")


def scale_value(kind: str, name: str, value: float, L: float, laws: str = "dissertation") -> float:
    check_scalable([(kind, name)], L, laws)
    return float(value) * law_for(kind, name, laws).factor(L)


# -- dimensional analysis ------------------------------------------------------

_FROUDE = {"m": Fraction(1), "s": Fraction(1, 2), "kg": Fraction(3), "rad": Fraction(0)}


def froude_exponent(base: dict) -> Fraction | None:
    """Exponent of L of a quantity with SI base-unit exponents ``base``
    under Froude similarity at equal gravity and density; None for units
    (A, K, mol, cd) it says nothing about."""
    total = Fraction(0)
    for unit, power in base.items():
        if power == 0:
            continue
        if unit not in _FROUDE:
            return None
        total += _FROUDE[unit] * power
    return total


def format_exponent(exponent: Fraction) -> str:
    """``L``, ``L^2``, ``1/L``, ``L^(1/2)``, ``unchanged``."""
    e = Fraction(exponent)
    if e == 0:
        return "unchanged"
    if e == 1:
        return "L"
    if e == -1:
        return "1/L"
    if e.denominator == 1:
        return f"L^{e.numerator}"
    return f"L^({e.numerator}/{e.denominator})"


def laws_table() -> str:
    """The Markdown table of docs/exports.md: kind, parameter, law, source,
    the `--laws froude` law where it differs, note."""
    lines = ["| kind | parameter | law | source | `--laws froude` | note |", "|---|---|---|---|---|---|"]
    for kind, laws in LAWS.items():
        for name, law in laws.items():
            alt = FROUDE_LAWS[kind][name]
            other = alt.text if alt.exponent != law.exponent else ""
            lines.append(f"| {kind} | `{name}` | {law.text} | {law.source} | {other} | {law.note} |")
    return "\n".join(lines)
