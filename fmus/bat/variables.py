"""The BAT FMU's variables: one table that generates modelDescription.xml
(FMI 2.0), modelDescription3.xml (FMI 3.0), the C variable table
(src/bat_variables.h) and docs/bat_parameters.md.

Run from the repository root after editing:

    python fmus/bat/variables.py

Each parameter row cites where its value comes from (see docs/bat_model.md).
"""
from __future__ import annotations

import math
import pathlib
import sys
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent.parent
MODEL_NAME = "BAT"
GUID = "{5b1f0c2e-8a7d-4c1e-9f3b-b4a7c0de51a1}"
DEG = math.pi / 180.0


@dataclass(frozen=True)
class Var:
    name: str
    causality: str          # parameter | input | output | local
    unit: str
    description: str
    start: float | None = None
    min: float | None = None
    max: float | None = None
    group: str = ""         # documentation grouping
    source: str = ""        # where the value comes from (docs)
    variability: str = ""   # default: fixed for parameters, continuous otherwise


def P(name, start, lo, hi, unit, group, description, source):
    return Var(name, "parameter", unit, description, start, lo, hi, group, source)


def I(name, start, unit, description):
    return Var(name, "input", unit, description, start, group="input")


def O(name, unit, description):
    return Var(name, "output", unit, description, group="output")


D = 0.0713  # body diameter, m
L = 0.107   # body length, m

VARIABLES = [
    # plant design parameters (dissertation section 2.2)
    P("K_A", 1.0, 0.25, 3.0, "1", "design", "Stabiliser reference-area scale factor, both stabilisers",
      "design variable (dissertation section 2.2); nominal 1"),
    P("K_A_H", 1.0, 0.25, 3.0, "1", "design", "Horizontal-stabiliser scale factor, multiplies K_A",
      "design variable (dissertation Table 12); nominal 1"),
    P("K_A_V", 1.0, 0.25, 3.0, "1", "design", "Vertical-stabiliser scale factor, multiplies K_A",
      "design variable (dissertation Table 12); nominal 1"),
    P("x_cm", 0.48, 0.01, 0.99, "1", "design", "Centre of mass behind the nose, fraction of body length",
      "design variable; dissertation studies 45-55 % chord"),
    P("net_buoyancy", 0.25, 0.01, 3.0, "1", "design", "Net buoyancy (B - W) / W",
      "design variable (dissertation Table 14); calibrated for target 1 (docs/bat_model.md)"),
    # geometry and mass
    P("body_length", L, 0.01, 10.0, "m", "geometry", "Hull (shroud) length, nose to tail",
      "1:100 of a 10.7 m BAT"),
    P("body_diameter", D, 0.005, 10.0, "m", "geometry", "Hull outer diameter",
      "fineness ratio 1.5 (length / diameter)"),
    P("body_volume", 1.7e-4, 1e-7, 100.0, "m3", "geometry", "Displaced volume of the hull",
      "60 % of the enclosing spheroid (annular shroud with a duct)"),
    P("x_cb", 0.5, 0.01, 0.99, "1", "geometry", "Centre of buoyancy behind the nose, fraction of body length",
      "hull centroid of a fore-aft symmetric shroud"),
    P("z_cm", 0.005, -1.0, 1.0, "m", "geometry", "Centre of mass below the hull centreline",
      "ballast in the lower hull"),
    P("x_bridle", 0.35, 0.01, 0.99, "1", "geometry", "Bridle (tether joint) behind the nose, fraction of body length",
      "centroid of the three attachment points"),
    P("z_bridle", D / 2, 0.0, 1.0, "m", "geometry", "Bridle joint below the hull centreline",
      "attachments on the hull bottom (half a diameter)"),
    P("l_sep_long", 0.06, 0.001, 10.0, "m", "geometry", "Longitudinal tether attachment separation (eq 3)",
      "rig model: forward centre tether to the aft pair"),
    P("l_sep_lat", 0.06, 0.001, 10.0, "m", "geometry", "Lateral tether attachment separation (eq 2)",
      "rig model: starboard to port tether"),
    P("gyration_x", 0.028, 0.0, 10.0, "m", "geometry", "Radius of gyration about the body x axis",
      "thin shroud shell of mean radius 0.4 d"),
    P("gyration_yz", 0.030, 0.0, 10.0, "m", "geometry", "Radius of gyration about the body y and z axes",
      "shroud shell, l^2/12 + d^2/8 estimate"),
    # added mass
    P("ca_axial", 0.3, 0.0, 2.0, "1", "added mass", "Axial added-mass coefficient (of rho V)",
      "prolate spheroid, fineness 1.5-2 (Newman, Marine Hydrodynamics)"),
    P("ca_transverse", 0.65, 0.0, 2.0, "1", "added mass", "Transverse added-mass coefficient (of rho V)",
      "prolate spheroid, fineness 1.5-2"),
    P("ca_rotation", 0.1, 0.0, 2.0, "1", "added mass", "Transverse rotational added-inertia coefficient (of rho V k_yz^2)",
      "prolate spheroid of fineness 1.5: 0.05-0.2"),
    # hydrodynamics of the body
    P("aero_scale", 1.0, 0.0, 2.0, "1", "hydrodynamics", "Scale on all viscous hydrodynamic forces (0 switches them off)",
      "model switch; 1 = nominal"),
    P("CL_alpha_body", 2.5, 0.0, 10.0, "1/rad", "hydrodynamics", "Hull normal-force slope on the frontal area",
      "slender-body theory gives 2/rad; the duct adds ring-wing lift"),
    P("alpha_stall_body", 20 * DEG, 1 * DEG, 45 * DEG, "rad", "hydrodynamics", "Hull stall incidence",
      "low aspect ratio (ring wing, 2 d / l = 1.33) delays stall past the 15 deg of the stabilisers"),
    P("CD0_body", 0.1, 0.0, 5.0, "1", "hydrodynamics", "Hull zero-incidence drag coefficient on the frontal area",
      "laminar skin friction 1.33/sqrt(Re) at Re 6e4 on a wetted area 12 times the frontal, plus form drag"),
    P("CT_turbine", 0.0, 0.0, 2.0, "1", "hydrodynamics", "Turbine thrust coefficient on the frontal area",
      "the lab model carries no rotor (eq 23 measures the flow a turbine would see); full scale about 0.44"),
    P("x_ac_body", 0.25, 0.0, 1.0, "1", "hydrodynamics", "Hull aerodynamic centre behind the nose, fraction of body length",
      "quarter chord of the ring wing"),
    P("stall_sharpness", 30.0, 1.0, 500.0, "1/rad", "hydrodynamics", "Sharpness of the smooth stall blend",
      "sigmoid blend of attached and flat-plate flow (Beard and McLain 2012)"),
    # stabilisers
    P("A_H0", 0.002, 0.0, 10.0, "m2", "stabilisers", "Nominal horizontal-stabiliser area (both sides)",
      "half the hull frontal area"),
    P("A_V0", 0.006, 0.0, 10.0, "m2", "stabilisers", "Nominal vertical-stabiliser area",
      "smallest round size that damps the open-loop yaw mode (0.0045 does not); 1.5 hull frontal areas"),
    P("AR_H", 3.0, 0.1, 20.0, "1", "stabilisers", "Horizontal-stabiliser aspect ratio",
      "BAT planform"),
    P("AR_V", 1.5, 0.1, 20.0, "1", "stabilisers", "Vertical-stabiliser aspect ratio",
      "BAT planform"),
    P("x_H", 0.95, 0.0, 1.5, "1", "stabilisers", "Horizontal-stabiliser aerodynamic centre behind the nose, fraction of body length",
      "tail-mounted"),
    P("x_V", 0.95, 0.0, 1.5, "1", "stabilisers", "Vertical-stabiliser aerodynamic centre behind the nose, fraction of body length",
      "tail-mounted"),
    P("h_V", 0.03, -1.0, 1.0, "m", "stabilisers", "Vertical-stabiliser aerodynamic centre above the hull centreline",
      "fin on top of the shroud"),
    P("alpha_stall_stab", 15 * DEG, 1 * DEG, 45 * DEG, "rad", "stabilisers", "Stabiliser stall incidence",
      "low-Re flat-plate-like sections stall near 15 deg"),
    P("CD0_stab", 0.02, 0.0, 2.0, "1", "stabilisers", "Stabiliser parasitic drag coefficient",
      "thin section, low Reynolds number"),
    P("oswald", 0.8, 0.1, 1.0, "1", "stabilisers", "Oswald efficiency of the stabilisers",
      "textbook range 0.7-0.9"),
    P("downwash_H", 0.7, 0.0, 1.5, "1", "stabilisers", "Downwash gradient d(epsilon)/d(alpha) of the hull at the horizontal stabilisers",
      "far field 2 C_La / (pi AR) = 1.2 for the ring (AR 1.33); less close behind it"),
    P("incidence_H", -3 * DEG, -20 * DEG, 20 * DEG, "rad", "stabilisers", "Rigging incidence of the horizontal stabilisers",
      "unloaded at the nominal 10 deg pitch: the stabilisers are for stability, not lift"),
    P("rudder_effectiveness", 0.5, 0.0, 1.0, "1", "stabilisers", "Rudder flap effectiveness d(alpha)/d(delta)",
      "flap of 30 % chord (thin-aerofoil theory)"),
    # winches and tethers
    P("tau_winch", 0.05, 0.001, 10.0, "s", "winches", "Winch speed time constant",
      "rig DC motors"),
    P("u_max", 0.05, 1e-4, 10.0, "m/s", "winches", "Winch speed limit",
      "rig: +-1.65 V = full winch speed"),
    P("twist_damping", 1e-4, 0.0, 10.0, "N.m.s/rad", "winches", "Viscous damping of the twist about the tether axis",
      "tethers in water, about 10 % of critical for the nominal twist mode"),
    # environment
    P("rho", 1000.0, 0.1, 2000.0, "kg/m3", "environment", "Fluid density", "water"),
    P("g", 9.81, 0.0, 20.0, "m/s2", "environment", "Gravitational acceleration", "standard"),
    # initial conditions
    P("L_t0", 0.5, 0.01, 100.0, "m", "initial", "Initial lumped tether length (eq 4)", "altitude set-point 0.45-0.5 m"),
    P("theta_p0", 0.0, -60 * DEG, 60 * DEG, "rad", "initial", "Initial induced pitch (eq 3)", "level bridle"),
    P("phi_p0", 0.0, -60 * DEG, 60 * DEG, "rad", "initial", "Initial induced roll (eq 2)", "level bridle"),
    P("Theta0", 0.0, -math.pi, math.pi, "rad", "initial", "Initial azimuth", "downstream"),
    P("Phi0", 12 * DEG, 0.01, 85 * DEG, "rad", "initial", "Initial zenith", "near the open-loop equilibrium"),
    P("Psi0", 0.0, -math.pi / 2, math.pi / 2, "rad", "initial", "Initial twist", "aligned"),
    P("dTheta0", 0.0, -10.0, 10.0, "rad/s", "initial", "Initial azimuth rate", "at rest"),
    P("dPhi0", 0.0, -10.0, 10.0, "rad/s", "initial", "Initial zenith rate", "at rest"),
    P("dPsi0", 0.0, -10.0, 10.0, "rad/s", "initial", "Initial twist rate", "at rest"),
    # solver
    P("rtol", 1e-4, 1e-12, 1e-2, "1", "solver", "CVODE relative tolerance",
      "closed-loop accuracy against rtol 1e-10 (docs/bat_model.md, Integration)"),
    P("atol", 3e-5, 1e-14, 1e-2, "1", "solver",
      "CVODE absolute tolerance of the angles (rad); the angular rates get atol / 10 ms (rad/s)",
      "closed-loop accuracy against rtol 1e-10; a rate error held 10 ms moves an angle by atol"),
    P("max_steps", 5000, 10, 1e7, "1", "solver", "CVODE internal-step limit per doStep", "bound on internal steps"),
    # inputs
    I("u_center", 0.0, "m/s", "Commanded release speed of the centre (forward) tether"),
    I("u_stbd", 0.0, "m/s", "Commanded release speed of the starboard tether"),
    I("u_port", 0.0, "m/s", "Commanded release speed of the port tether"),
    I("rudder", 0.0, "rad", "Rudder deflection; positive moves the trailing edge to port"),
    I("v_wind_x", 0.606, "m/s", "Flow velocity at the body, ground x (downstream)"),
    I("v_wind_y", 0.0, "m/s", "Flow velocity at the body, ground y"),
    I("v_wind_z", 0.0, "m/s", "Flow velocity at the body, ground z (up)"),
    # outputs
    O("x", "m", "Centre of mass, ground x (downstream)"),
    O("y", "m", "Centre of mass, ground y"),
    O("z", "m", "Centre of mass, ground z (altitude)"),
    O("u", "m/s", "Centre-of-mass velocity, ground x"),
    O("v", "m/s", "Centre-of-mass velocity, ground y"),
    O("w", "m/s", "Centre-of-mass velocity, ground z"),
    O("phi", "rad", "Body roll (positive starboard down)"),
    O("theta", "rad", "Body pitch (positive nose up)"),
    O("psi", "rad", "Body yaw from the upstream direction"),
    O("p", "rad/s", "Body roll rate"),
    O("q", "rad/s", "Body pitch rate"),
    O("r", "rad/s", "Body yaw rate"),
    O("Theta", "rad", "Tether azimuth"),
    O("Phi", "rad", "Tether zenith"),
    O("Psi", "rad", "Twist about the tether axis"),
    O("twist", "rad", "Twist of the body's tether attachments against the ground's, Theta + Psi"),
    O("dTheta", "rad/s", "Tether azimuth rate"),
    O("dPhi", "rad/s", "Tether zenith rate"),
    O("dPsi", "rad/s", "Twist rate"),
    O("L_t", "m", "Lumped tether length (eq 4)"),
    O("theta_p", "rad", "Induced pitch (eq 3)"),
    O("phi_p", "rad", "Induced roll (eq 2)"),
    O("l1", "m", "Centre (forward) tether length"),
    O("l2", "m", "Starboard tether length"),
    O("l3", "m", "Port tether length"),
    O("speed_center", "m/s", "Actual centre tether speed"),
    O("speed_stbd", "m/s", "Actual starboard tether speed"),
    O("speed_port", "m/s", "Actual port tether speed"),
    O("alpha", "rad", "Angle of attack at the turbine"),
    O("beta", "rad", "Sideslip at the turbine"),
    O("v_app", "m/s", "Apparent flow speed at the turbine"),
    O("power_factor", "1", "Power factor (|v_app| / |v_w|)^3 (eq 23)"),
    O("tension", "N", "Tether tension (total of the three tethers)"),
    O("energy", "J", "Kinetic (rigid body and added mass) plus potential energy"),
    O("cvode_steps", "1", "CVODE internal steps in the last doStep"),
    O("cvode_rhs_evals", "1", "Right-hand-side evaluations in the last doStep"),
    O("tension_center", "N", "Centre tether's tension (eqs 2-4 split the pull and the tethers' moments)"),
    O("tension_stbd", "N", "Starboard tether's tension"),
    O("tension_port", "N", "Port tether's tension"),
    O("tension_min", "N", "Least of the three tethers' tensions (at or below 0: a line would be slack)"),
]

UNITS = {  # name -> SI base exponents (kg, m, s, rad)
    "1": {}, "m": {"m": 1}, "m2": {"m": 2}, "m3": {"m": 3}, "s": {"s": 1},
    "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1}, "1/rad": {"rad": -1}, "kg/m3": {"kg": 1, "m": -3},
    "N": {"kg": 1, "m": 1, "s": -2}, "J": {"kg": 1, "m": 2, "s": -2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
}
LOG_CATEGORIES = [
    ("logStatusWarning", "Warnings"),
    ("logStatusDiscard", "Discarded steps: slack tether, body below the ground, solver failure"),
    ("logStatusError", "Errors: bad parameters, invalid calls"),
    ("logSolver", "CVODE statistics per doStep"),
]
DISPLAY = {"rad": ("deg", 180 / math.pi), "rad/s": ("deg/s", 180 / math.pi)}
# outputs with direct feedthrough: the flow and tether-speed commands act on them within the step
FEEDTHROUGH = {"alpha", "beta", "v_app", "power_factor", "tension", "energy", "tension_center", "tension_stbd",
               "tension_port", "tension_min"}


def value_references():
    return {v.name: i + 1 for i, v in enumerate(VARIABLES)}


def fmt(x):
    return repr(float(x))


def _shared_blocks():
    """Unit definitions (closing tag included), log categories and the default
    experiment: the same in both FMI versions."""
    out = []
    for name, exps in UNITS.items():
        attrs = " ".join(f'{k}="{v}"' for k, v in exps.items())
        out.append(f'    <Unit name="{name}"><BaseUnit {attrs}/>' if attrs else f'    <Unit name="{name}"><BaseUnit/>')
        if name in DISPLAY:
            dn, factor = DISPLAY[name]
            out.append(f'      <DisplayUnit name="{dn}" factor="{fmt(factor)}"/>')
        out.append('    </Unit>')
    out.append('  </UnitDefinitions>')
    out.append('  <LogCategories>')
    for cat, text in LOG_CATEGORIES:
        out.append(f'    <Category name="{cat}" description={quoteattr(text)}/>')
    out.append('  </LogCategories>')
    out.append('  <DefaultExperiment startTime="0.0" stopTime="60.0" tolerance="0.0001" stepSize="0.025"/>')
    return out


def _value_attrs(v):
    """unit, displayUnit, start, min and max attributes of a variable."""
    attrs = [f'unit="{v.unit}"']
    if v.unit in DISPLAY:
        attrs.append(f'displayUnit="{DISPLAY[v.unit][0]}"')
    for key in ("start", "min", "max"):
        value = getattr(v, key)
        if value is not None:
            attrs.append(f'{key}="{fmt(value)}"')
    return attrs


def _dependencies(v):
    """Outputs that depend on the inputs directly declare no dependency list
    (all knowns); the others depend on the state only."""
    return "" if v.name in FEEDTHROUGH else ' dependencies=""'


def model_description_xml():
    vrs = value_references()
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           '<fmiModelDescription fmiVersion="2.0" modelName="BAT" guid=%s' % quoteattr(GUID),
           '  description="Buoyant Airborne Turbine, lab scale (codesign), CVODE inside doStep"',
           '  generationTool="codesign fmus/bat/variables.py" variableNamingConvention="flat"',
           '  numberOfEventIndicators="0">',
           '  <CoSimulation modelIdentifier="BAT" canHandleVariableCommunicationStepSize="true"',
           '    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canInterpolateInputs="true"',
           '    canBeInstantiatedOnlyOncePerProcess="false" needsExecutionTool="false"/>',
           '  <UnitDefinitions>']
    out += _shared_blocks()
    out.append('  <ModelVariables>')
    for v in VARIABLES:
        vr = vrs[v.name]
        attrs = [f'name="{v.name}"', f'valueReference="{vr}"', f'description={quoteattr(v.description)}',
                 f'causality="{v.causality}"']
        if v.causality == "parameter":
            attrs += ['variability="fixed"', 'initial="exact"']
        else:
            attrs += ['variability="continuous"']
        out.append(f'    <!-- {vr} --><ScalarVariable {" ".join(attrs)}>')
        out.append(f'      <Real {" ".join(_value_attrs(v))}/>')
        out.append('    </ScalarVariable>')
    out.append('  </ModelVariables>')
    out.append('  <ModelStructure>')
    out.append('    <Outputs>')
    index = {v.name: i + 1 for i, v in enumerate(VARIABLES)}
    for v in VARIABLES:
        if v.causality == "output":
            out.append(f'      <Unknown index="{index[v.name]}"{_dependencies(v)}/>')
    out.append('    </Outputs>')
    out.append('    <InitialUnknowns>')
    for v in VARIABLES:
        if v.causality == "output":
            out.append(f'      <Unknown index="{index[v.name]}"/>')
    out.append('    </InitialUnknowns>')
    out.append('  </ModelStructure>')
    out.append('</fmiModelDescription>')
    return "\n".join(out) + "\n"


# FMI 3.0 requires exactly one independent variable; BAT's is time, at the
# value reference 0 that the FMI 2.0 table leaves free.
TIME_VR = 0


def model_description3_xml():
    """The FMI 3.0 co-simulation model description: the same variables (all
    Float64) and value references as the FMI 2.0 one, plus time."""
    vrs = value_references()
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           '<fmiModelDescription fmiVersion="3.0" modelName="BAT" instantiationToken=%s' % quoteattr(GUID),
           '  description="Buoyant Airborne Turbine, lab scale (codesign), CVODE inside doStep"',
           '  generationTool="codesign fmus/bat/variables.py" variableNamingConvention="flat">',
           '  <CoSimulation modelIdentifier="BAT" canHandleVariableCommunicationStepSize="true"',
           '    canGetAndSetFMUState="true" canSerializeFMUState="true" canBeInstantiatedOnlyOncePerProcess="false"',
           '    needsExecutionTool="false" providesDirectionalDerivatives="false" providesAdjointDerivatives="false"',
           '    maxOutputDerivativeOrder="0" providesIntermediateUpdate="false" mightReturnEarlyFromDoStep="false"',
           '    hasEventMode="false"/>',
           '  <UnitDefinitions>']
    out += _shared_blocks()
    out.append('  <ModelVariables>')
    out.append(f'    <Float64 name="time" valueReference="{TIME_VR}" causality="independent" variability="continuous"'
               ' unit="s" description="Simulation time"/>')
    for v in VARIABLES:
        attrs = [f'name="{v.name}"', f'valueReference="{vrs[v.name]}"', f'description={quoteattr(v.description)}',
                 f'causality="{v.causality}"']
        if v.causality == "parameter":
            attrs += ['variability="fixed"', 'initial="exact"']
        else:
            attrs += ['variability="continuous"']
        attrs += _value_attrs(v)
        out.append(f'    <Float64 {" ".join(attrs)}/>')
    out.append('  </ModelVariables>')
    out.append('  <ModelStructure>')
    for v in VARIABLES:
        if v.causality == "output":
            out.append(f'    <Output valueReference="{vrs[v.name]}"{_dependencies(v)}/>')
    for v in VARIABLES:
        if v.causality == "output":
            out.append(f'    <InitialUnknown valueReference="{vrs[v.name]}"/>')
    out.append('  </ModelStructure>')
    out.append('</fmiModelDescription>')
    return "\n".join(out) + "\n"


def c_header():
    vrs = value_references()
    lines = ["/* Generated by fmus/bat/variables.py; do not edit. */",
             "#ifndef BAT_VARIABLES_H", "#define BAT_VARIABLES_H", "",
             "#include <math.h> /* HUGE_VAL */", "",
             f'#define BAT_GUID "{GUID}"',
             f"#define BAT_N_VARIABLES {len(VARIABLES)}", "",
             "enum BatCausality { BAT_PARAMETER, BAT_INPUT, BAT_OUTPUT };", "",
             "/* All variables are Real; value reference = index + 1. */",
             "typedef struct {"]
    for v in VARIABLES:
        lines.append(f"    double {v.name}; /* [{v.unit}] {v.description} */")
    lines += ["} BatVariables;", "",
              "typedef struct { const char *name; unsigned vr; int causality; double start, min, max; } BatVariableInfo;",
              "", "static const BatVariableInfo BAT_VARIABLE_INFO[BAT_N_VARIABLES] = {"]
    caus = {"parameter": "BAT_PARAMETER", "input": "BAT_INPUT", "output": "BAT_OUTPUT"}
    for v in VARIABLES:
        start = fmt(v.start) if v.start is not None else "0.0"
        lo = fmt(v.min) if v.min is not None else "-HUGE_VAL"
        hi = fmt(v.max) if v.max is not None else "HUGE_VAL"
        lines.append(f'    {{"{v.name}", {vrs[v.name]}u, {caus[v.causality]}, {start}, {lo}, {hi}}},')
    lines += ["};", "", "#endif", ""]
    return "\n".join(lines)


def docs_table():
    lines = ["# BAT FMU variables", "",
             "Generated by `python fmus/bat/variables.py` from the table that also generates",
             "the FMU's modelDescription.xml; see [bat_model.md](bat_model.md) for the model.", ""]
    groups = []
    for v in VARIABLES:
        if v.group not in groups:
            groups.append(v.group)
    for gname in groups:
        rows = [v for v in VARIABLES if v.group == gname]
        lines += [f"## {gname.capitalize()}", ""]
        if rows[0].causality == "parameter":
            lines += ["| name | value | min | max | unit | description | source |", "|---|---|---|---|---|---|---|"]
            for v in rows:
                lines.append(f"| `{v.name}` | {v.start:.6g} | {v.min:.6g} | {v.max:.6g} | {v.unit} | {v.description} | {v.source} |")
        else:
            lines += ["| name | start | unit | description |", "|---|---|---|---|"]
            for v in rows:
                start = "" if v.start is None else f"{v.start:.6g}"
                lines.append(f"| `{v.name}` | {start} | {v.unit} | {v.description} |")
        lines.append("")
    return "\n".join(lines)


OUTPUTS = {
    HERE / "modelDescription.xml": model_description_xml,
    HERE / "modelDescription3.xml": model_description3_xml,
    HERE / "src" / "bat_variables.h": c_header,
    ROOT / "docs" / "bat_parameters.md": docs_table,
}


def main(argv):
    stale = []
    for path, make in OUTPUTS.items():
        text = make()
        if "--check" in argv:
            if not path.exists() or path.read_text() != text:
                stale.append(str(path))
        else:
            path.write_text(text)
    if "--check" in argv:
        print("stale: " + ", ".join(stale) if stale else "generated files are up to date")
        return 1 if stale else 0
    print("wrote " + ", ".join(str(p) for p in OUTPUTS))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
