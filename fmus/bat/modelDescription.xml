<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="BAT" guid="{5b1f0c2e-8a7d-4c1e-9f3b-b4a7c0de51a1}"
  description="Buoyant Airborne Turbine, lab scale (codesign), CVODE inside doStep"
  generationTool="codesign fmus/bat/variables.py" variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="BAT" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canInterpolateInputs="true"
    canBeInstantiatedOnlyOncePerProcess="false" needsExecutionTool="false"/>
  <UnitDefinitions>
    <Unit name="1"><BaseUnit/>
    </Unit>
    <Unit name="m"><BaseUnit m="1"/>
    </Unit>
    <Unit name="m2"><BaseUnit m="2"/>
    </Unit>
    <Unit name="m3"><BaseUnit m="3"/>
    </Unit>
    <Unit name="s"><BaseUnit s="1"/>
    </Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/>
    </Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/>
    </Unit>
    <Unit name="rad"><BaseUnit rad="1"/>
      <DisplayUnit name="deg" factor="57.29577951308232"/>
    </Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/>
      <DisplayUnit name="deg/s" factor="57.29577951308232"/>
    </Unit>
    <Unit name="1/rad"><BaseUnit rad="-1"/>
    </Unit>
    <Unit name="kg/m3"><BaseUnit kg="1" m="-3"/>
    </Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/>
    </Unit>
    <Unit name="J"><BaseUnit kg="1" m="2" s="-2"/>
    </Unit>
    <Unit name="N.m.s/rad"><BaseUnit kg="1" m="2" s="-1" rad="-1"/>
    </Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusWarning" description="Warnings"/>
    <Category name="logStatusDiscard" description="Discarded steps: slack tether, body below the ground, solver failure"/>
    <Category name="logStatusError" description="Errors: bad parameters, invalid calls"/>
    <Category name="logSolver" description="CVODE statistics per doStep"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="60.0" tolerance="0.0001" stepSize="0.025"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="K_A" valueReference="1" description="Stabiliser reference-area scale factor, both stabilisers" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="1.0" min="0.25" max="3.0"/>
    </ScalarVariable>
    <!-- 2 --><ScalarVariable name="K_A_H" valueReference="2" description="Horizontal-stabiliser scale factor, multiplies K_A" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="1.0" min="0.25" max="3.0"/>
    </ScalarVariable>
    <!-- 3 --><ScalarVariable name="K_A_V" valueReference="3" description="Vertical-stabiliser scale factor, multiplies K_A" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="1.0" min="0.25" max="3.0"/>
    </ScalarVariable>
    <!-- 4 --><ScalarVariable name="x_cm" valueReference="4" description="Centre of mass behind the nose, fraction of body length" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.48" min="0.01" max="0.99"/>
    </ScalarVariable>
    <!-- 5 --><ScalarVariable name="net_buoyancy" valueReference="5" description="Net buoyancy (B - W) / W" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.25" min="0.01" max="3.0"/>
    </ScalarVariable>
    <!-- 6 --><ScalarVariable name="body_length" valueReference="6" description="Hull (shroud) length, nose to tail" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.107" min="0.01" max="10.0"/>
    </ScalarVariable>
    <!-- 7 --><ScalarVariable name="body_diameter" valueReference="7" description="Hull outer diameter" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.0713" min="0.005" max="10.0"/>
    </ScalarVariable>
    <!-- 8 --><ScalarVariable name="body_volume" valueReference="8" description="Displaced volume of the hull" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m3" start="0.00017" min="1e-07" max="100.0"/>
    </ScalarVariable>
    <!-- 9 --><ScalarVariable name="x_cb" valueReference="9" description="Centre of buoyancy behind the nose, fraction of body length" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.5" min="0.01" max="0.99"/>
    </ScalarVariable>
    <!-- 10 --><ScalarVariable name="z_cm" valueReference="10" description="Centre of mass below the hull centreline" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.005" min="-1.0" max="1.0"/>
    </ScalarVariable>
    <!-- 11 --><ScalarVariable name="x_bridle" valueReference="11" description="Bridle (tether joint) behind the nose, fraction of body length" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.35" min="0.01" max="0.99"/>
    </ScalarVariable>
    <!-- 12 --><ScalarVariable name="z_bridle" valueReference="12" description="Bridle joint below the hull centreline" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.03565" min="0.0" max="1.0"/>
    </ScalarVariable>
    <!-- 13 --><ScalarVariable name="l_sep_long" valueReference="13" description="Longitudinal tether attachment separation (eq 3)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.06" min="0.001" max="10.0"/>
    </ScalarVariable>
    <!-- 14 --><ScalarVariable name="l_sep_lat" valueReference="14" description="Lateral tether attachment separation (eq 2)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.06" min="0.001" max="10.0"/>
    </ScalarVariable>
    <!-- 15 --><ScalarVariable name="gyration_x" valueReference="15" description="Radius of gyration about the body x axis" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.028" min="0.0" max="10.0"/>
    </ScalarVariable>
    <!-- 16 --><ScalarVariable name="gyration_yz" valueReference="16" description="Radius of gyration about the body y and z axes" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.03" min="0.0" max="10.0"/>
    </ScalarVariable>
    <!-- 17 --><ScalarVariable name="ca_axial" valueReference="17" description="Axial added-mass coefficient (of rho V)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.3" min="0.0" max="2.0"/>
    </ScalarVariable>
    <!-- 18 --><ScalarVariable name="ca_transverse" valueReference="18" description="Transverse added-mass coefficient (of rho V)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.65" min="0.0" max="2.0"/>
    </ScalarVariable>
    <!-- 19 --><ScalarVariable name="ca_rotation" valueReference="19" description="Transverse rotational added-inertia coefficient (of rho V k_yz^2)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.1" min="0.0" max="2.0"/>
    </ScalarVariable>
    <!-- 20 --><ScalarVariable name="aero_scale" valueReference="20" description="Scale on all viscous hydrodynamic forces (0 switches them off)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="1.0" min="0.0" max="2.0"/>
    </ScalarVariable>
    <!-- 21 --><ScalarVariable name="CL_alpha_body" valueReference="21" description="Hull normal-force slope on the frontal area" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1/rad" start="2.5" min="0.0" max="10.0"/>
    </ScalarVariable>
    <!-- 22 --><ScalarVariable name="alpha_stall_body" valueReference="22" description="Hull stall incidence" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" displayUnit="deg" start="0.3490658503988659" min="0.017453292519943295" max="0.7853981633974483"/>
    </ScalarVariable>
    <!-- 23 --><ScalarVariable name="CD0_body" valueReference="23" description="Hull zero-incidence drag coefficient on the frontal area" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.1" min="0.0" max="5.0"/>
    </ScalarVariable>
    <!-- 24 --><ScalarVariable name="CT_turbine" valueReference="24" description="Turbine thrust coefficient on the frontal area" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.0" min="0.0" max="2.0"/>
    </ScalarVariable>
    <!-- 25 --><ScalarVariable name="x_ac_body" valueReference="25" description="Hull aerodynamic centre behind the nose, fraction of body length" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.25" min="0.0" max="1.0"/>
    </ScalarVariable>
    <!-- 26 --><ScalarVariable name="stall_sharpness" valueReference="26" description="Sharpness of the smooth stall blend" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1/rad" start="30.0" min="1.0" max="500.0"/>
    </ScalarVariable>
    <!-- 27 --><ScalarVariable name="A_H0" valueReference="27" description="Nominal horizontal-stabiliser area (both sides)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m2" start="0.002" min="0.0" max="10.0"/>
    </ScalarVariable>
    <!-- 28 --><ScalarVariable name="A_V0" valueReference="28" description="Nominal vertical-stabiliser area" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m2" start="0.006" min="0.0" max="10.0"/>
    </ScalarVariable>
    <!-- 29 --><ScalarVariable name="AR_H" valueReference="29" description="Horizontal-stabiliser aspect ratio" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="3.0" min="0.1" max="20.0"/>
    </ScalarVariable>
    <!-- 30 --><ScalarVariable name="AR_V" valueReference="30" description="Vertical-stabiliser aspect ratio" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="1.5" min="0.1" max="20.0"/>
    </ScalarVariable>
    <!-- 31 --><ScalarVariable name="x_H" valueReference="31" description="Horizontal-stabiliser aerodynamic centre behind the nose, fraction of body length" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.95" min="0.0" max="1.5"/>
    </ScalarVariable>
    <!-- 32 --><ScalarVariable name="x_V" valueReference="32" description="Vertical-stabiliser aerodynamic centre behind the nose, fraction of body length" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.95" min="0.0" max="1.5"/>
    </ScalarVariable>
    <!-- 33 --><ScalarVariable name="h_V" valueReference="33" description="Vertical-stabiliser aerodynamic centre above the hull centreline" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.03" min="-1.0" max="1.0"/>
    </ScalarVariable>
    <!-- 34 --><ScalarVariable name="alpha_stall_stab" valueReference="34" description="Stabiliser stall incidence" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" displayUnit="deg" start="0.2617993877991494" min="0.017453292519943295" max="0.7853981633974483"/>
    </ScalarVariable>
    <!-- 35 --><ScalarVariable name="CD0_stab" valueReference="35" description="Stabiliser parasitic drag coefficient" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.02" min="0.0" max="2.0"/>
    </ScalarVariable>
    <!-- 36 --><ScalarVariable name="oswald" valueReference="36" description="Oswald efficiency of the stabilisers" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.8" min="0.1" max="1.0"/>
    </ScalarVariable>
    <!-- 37 --><ScalarVariable name="downwash_H" valueReference="37" description="Downwash gradient d(epsilon)/d(alpha) of the hull at the horizontal stabilisers" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.7" min="0.0" max="1.5"/>
    </ScalarVariable>
    <!-- 38 --><ScalarVariable name="incidence_H" valueReference="38" description="Rigging incidence of the horizontal stabilisers" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" displayUnit="deg" start="-0.05235987755982989" min="-0.3490658503988659" max="0.3490658503988659"/>
    </ScalarVariable>
    <!-- 39 --><ScalarVariable name="rudder_effectiveness" valueReference="39" description="Rudder flap effectiveness d(alpha)/d(delta)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.5" min="0.0" max="1.0"/>
    </ScalarVariable>
    <!-- 40 --><ScalarVariable name="tau_winch" valueReference="40" description="Winch speed time constant" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" start="0.05" min="0.001" max="10.0"/>
    </ScalarVariable>
    <!-- 41 --><ScalarVariable name="u_max" valueReference="41" description="Winch speed limit" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s" start="0.05" min="0.0001" max="10.0"/>
    </ScalarVariable>
    <!-- 42 --><ScalarVariable name="twist_damping" valueReference="42" description="Viscous damping of the twist about the tether axis" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.m.s/rad" start="0.0001" min="0.0" max="10.0"/>
    </ScalarVariable>
    <!-- 43 --><ScalarVariable name="rho" valueReference="43" description="Fluid density" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg/m3" start="1000.0" min="0.1" max="2000.0"/>
    </ScalarVariable>
    <!-- 44 --><ScalarVariable name="g" valueReference="44" description="Gravitational acceleration" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s2" start="9.81" min="0.0" max="20.0"/>
    </ScalarVariable>
    <!-- 45 --><ScalarVariable name="L_t0" valueReference="45" description="Initial lumped tether length (eq 4)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.5" min="0.01" max="100.0"/>
    </ScalarVariable>
    <!-- 46 --><ScalarVariable name="theta_p0" valueReference="46" description="Initial induced pitch (eq 3)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" displayUnit="deg" start="0.0" min="-1.0471975511965976" max="1.0471975511965976"/>
    </ScalarVariable>
    <!-- 47 --><ScalarVariable name="phi_p0" valueReference="47" description="Initial induced roll (eq 2)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" displayUnit="deg" start="0.0" min="-1.0471975511965976" max="1.0471975511965976"/>
    </ScalarVariable>
    <!-- 48 --><ScalarVariable name="Theta0" valueReference="48" description="Initial azimuth" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" displayUnit="deg" start="0.0" min="-3.141592653589793" max="3.141592653589793"/>
    </ScalarVariable>
    <!-- 49 --><ScalarVariable name="Phi0" valueReference="49" description="Initial zenith" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" displayUnit="deg" start="0.20943951023931956" min="0.01" max="1.4835298641951802"/>
    </ScalarVariable>
    <!-- 50 --><ScalarVariable name="Psi0" valueReference="50" description="Initial twist" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" displayUnit="deg" start="0.0" min="-1.5707963267948966" max="1.5707963267948966"/>
    </ScalarVariable>
    <!-- 51 --><ScalarVariable name="dTheta0" valueReference="51" description="Initial azimuth rate" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" displayUnit="deg/s" start="0.0" min="-10.0" max="10.0"/>
    </ScalarVariable>
    <!-- 52 --><ScalarVariable name="dPhi0" valueReference="52" description="Initial zenith rate" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" displayUnit="deg/s" start="0.0" min="-10.0" max="10.0"/>
    </ScalarVariable>
    <!-- 53 --><ScalarVariable name="dPsi0" valueReference="53" description="Initial twist rate" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" displayUnit="deg/s" start="0.0" min="-10.0" max="10.0"/>
    </ScalarVariable>
    <!-- 54 --><ScalarVariable name="rtol" valueReference="54" description="CVODE relative tolerance" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.0001" min="1e-12" max="0.01"/>
    </ScalarVariable>
    <!-- 55 --><ScalarVariable name="atol" valueReference="55" description="CVODE absolute tolerance of the angles (rad); the angular rates get atol / 10 ms (rad/s)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="3e-05" min="1e-14" max="0.01"/>
    </ScalarVariable>
    <!-- 56 --><ScalarVariable name="max_steps" valueReference="56" description="CVODE internal-step limit per doStep" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="5000.0" min="10.0" max="10000000.0"/>
    </ScalarVariable>
    <!-- 57 --><ScalarVariable name="u_center" valueReference="57" description="Commanded release speed of the centre (forward) tether" causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- 58 --><ScalarVariable name="u_stbd" valueReference="58" description="Commanded release speed of the starboard tether" causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- 59 --><ScalarVariable name="u_port" valueReference="59" description="Commanded release speed of the port tether" causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- 60 --><ScalarVariable name="rudder" valueReference="60" description="Rudder deflection; positive moves the trailing edge to port" causality="input" variability="continuous">
      <Real unit="rad" displayUnit="deg" start="0.0"/>
    </ScalarVariable>
    <!-- 61 --><ScalarVariable name="v_wind_x" valueReference="61" description="Flow velocity at the body, ground x (downstream)" causality="input" variability="continuous">
      <Real unit="m/s" start="0.606"/>
    </ScalarVariable>
    <!-- 62 --><ScalarVariable name="v_wind_y" valueReference="62" description="Flow velocity at the body, ground y" causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- 63 --><ScalarVariable name="v_wind_z" valueReference="63" description="Flow velocity at the body, ground z (up)" causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- 64 --><ScalarVariable name="x" valueReference="64" description="Centre of mass, ground x (downstream)" causality="output" variability="continuous">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 65 --><ScalarVariable name="y" valueReference="65" description="Centre of mass, ground y" causality="output" variability="continuous">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 66 --><ScalarVariable name="z" valueReference="66" description="Centre of mass, ground z (altitude)" causality="output" variability="continuous">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 67 --><ScalarVariable name="u" valueReference="67" description="Centre-of-mass velocity, ground x" causality="output" variability="continuous">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 68 --><ScalarVariable name="v" valueReference="68" description="Centre-of-mass velocity, ground y" causality="output" variability="continuous">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 69 --><ScalarVariable name="w" valueReference="69" description="Centre-of-mass velocity, ground z" causality="output" variability="continuous">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 70 --><ScalarVariable name="phi" valueReference="70" description="Body roll (positive starboard down)" causality="output" variability="continuous">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- 71 --><ScalarVariable name="theta" valueReference="71" description="Body pitch (positive nose up)" causality="output" variability="continuous">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- 72 --><ScalarVariable name="psi" valueReference="72" description="Body yaw from the upstream direction" causality="output" variability="continuous">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- 73 --><ScalarVariable name="p" valueReference="73" description="Body roll rate" causality="output" variability="continuous">
      <Real unit="rad/s" displayUnit="deg/s"/>
    </ScalarVariable>
    <!-- 74 --><ScalarVariable name="q" valueReference="74" description="Body pitch rate" causality="output" variability="continuous">
      <Real unit="rad/s" displayUnit="deg/s"/>
    </ScalarVariable>
    <!-- 75 --><ScalarVariable name="r" valueReference="75" description="Body yaw rate" causality="output" variability="continuous">
      <Real unit="rad/s" displayUnit="deg/s"/>
    </ScalarVariable>
    <!-- 76 --><ScalarVariable name="Theta" valueReference="76" description="Tether azimuth" causality="output" variability="continuous">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- 77 --><ScalarVariable name="Phi" valueReference="77" description="Tether zenith" causality="output" variability="continuous">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- 78 --><ScalarVariable name="Psi" valueReference="78" description="Twist about the tether axis" causality="output" variability="continuous">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- 79 --><ScalarVariable name="twist" valueReference="79" description="Twist of the body's tether attachments against the ground's, Theta + Psi" causality="output" variability="continuous">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- 80 --><ScalarVariable name="dTheta" valueReference="80" description="Tether azimuth rate" causality="output" variability="continuous">
      <Real unit="rad/s" displayUnit="deg/s"/>
    </ScalarVariable>
    <!-- 81 --><ScalarVariable name="dPhi" valueReference="81" description="Tether zenith rate" causality="output" variability="continuous">
      <Real unit="rad/s" displayUnit="deg/s"/>
    </ScalarVariable>
    <!-- 82 --><ScalarVariable name="dPsi" valueReference="82" description="Twist rate" causality="output" variability="continuous">
      <Real unit="rad/s" displayUnit="deg/s"/>
    </ScalarVariable>
    <!-- 83 --><ScalarVariable name="L_t" valueReference="83" description="Lumped tether length (eq 4)" causality="output" variability="continuous">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 84 --><ScalarVariable name="theta_p" valueReference="84" description="Induced pitch (eq 3)" causality="output" variability="continuous">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- 85 --><ScalarVariable name="phi_p" valueReference="85" description="Induced roll (eq 2)" causality="output" variability="continuous">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- 86 --><ScalarVariable name="l1" valueReference="86" description="Centre (forward) tether length" causality="output" variability="continuous">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 87 --><ScalarVariable name="l2" valueReference="87" description="Starboard tether length" causality="output" variability="continuous">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 88 --><ScalarVariable name="l3" valueReference="88" description="Port tether length" causality="output" variability="continuous">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 89 --><ScalarVariable name="speed_center" valueReference="89" description="Actual centre tether speed" causality="output" variability="continuous">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 90 --><ScalarVariable name="speed_stbd" valueReference="90" description="Actual starboard tether speed" causality="output" variability="continuous">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 91 --><ScalarVariable name="speed_port" valueReference="91" description="Actual port tether speed" causality="output" variability="continuous">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 92 --><ScalarVariable name="alpha" valueReference="92" description="Angle of attack at the turbine" causality="output" variability="continuous">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- 93 --><ScalarVariable name="beta" valueReference="93" description="Sideslip at the turbine" causality="output" variability="continuous">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- 94 --><ScalarVariable name="v_app" valueReference="94" description="Apparent flow speed at the turbine" causality="output" variability="continuous">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 95 --><ScalarVariable name="power_factor" valueReference="95" description="Power factor (|v_app| / |v_w|)^3 (eq 23)" causality="output" variability="continuous">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 96 --><ScalarVariable name="tension" valueReference="96" description="Tether tension (total of the three tethers)" causality="output" variability="continuous">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 97 --><ScalarVariable name="energy" valueReference="97" description="Kinetic (rigid body and added mass) plus potential energy" causality="output" variability="continuous">
      <Real unit="J"/>
    </ScalarVariable>
    <!-- 98 --><ScalarVariable name="cvode_steps" valueReference="98" description="CVODE internal steps in the last doStep" causality="output" variability="continuous">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 99 --><ScalarVariable name="cvode_rhs_evals" valueReference="99" description="Right-hand-side evaluations in the last doStep" causality="output" variability="continuous">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 100 --><ScalarVariable name="tension_center" valueReference="100" description="Centre tether's tension (eqs 2-4 split the pull and the tethers' moments)" causality="output" variability="continuous">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 101 --><ScalarVariable name="tension_stbd" valueReference="101" description="Starboard tether's tension" causality="output" variability="continuous">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 102 --><ScalarVariable name="tension_port" valueReference="102" description="Port tether's tension" causality="output" variability="continuous">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 103 --><ScalarVariable name="tension_min" valueReference="103" description="Least of the three tethers' tensions (at or below 0: a line would be slack)" causality="output" variability="continuous">
      <Real unit="N"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="64" dependencies=""/>
      <Unknown index="65" dependencies=""/>
      <Unknown index="66" dependencies=""/>
      <Unknown index="67" dependencies=""/>
      <Unknown index="68" dependencies=""/>
      <Unknown index="69" dependencies=""/>
      <Unknown index="70" dependencies=""/>
      <Unknown index="71" dependencies=""/>
      <Unknown index="72" dependencies=""/>
      <Unknown index="73" dependencies=""/>
      <Unknown index="74" dependencies=""/>
      <Unknown index="75" dependencies=""/>
      <Unknown index="76" dependencies=""/>
      <Unknown index="77" dependencies=""/>
      <Unknown index="78" dependencies=""/>
      <Unknown index="79" dependencies=""/>
      <Unknown index="80" dependencies=""/>
      <Unknown index="81" dependencies=""/>
      <Unknown index="82" dependencies=""/>
      <Unknown index="83" dependencies=""/>
      <Unknown index="84" dependencies=""/>
      <Unknown index="85" dependencies=""/>
      <Unknown index="86" dependencies=""/>
      <Unknown index="87" dependencies=""/>
      <Unknown index="88" dependencies=""/>
      <Unknown index="89" dependencies=""/>
      <Unknown index="90" dependencies=""/>
      <Unknown index="91" dependencies=""/>
      <Unknown index="92"/>
      <Unknown index="93"/>
      <Unknown index="94"/>
      <Unknown index="95"/>
      <Unknown index="96"/>
      <Unknown index="97"/>
      <Unknown index="98" dependencies=""/>
      <Unknown index="99" dependencies=""/>
      <Unknown index="100"/>
      <Unknown index="101"/>
      <Unknown index="102"/>
      <Unknown index="103"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="64"/>
      <Unknown index="65"/>
      <Unknown index="66"/>
      <Unknown index="67"/>
      <Unknown index="68"/>
      <Unknown index="69"/>
      <Unknown index="70"/>
      <Unknown index="71"/>
      <Unknown index="72"/>
      <Unknown index="73"/>
      <Unknown index="74"/>
      <Unknown index="75"/>
      <Unknown index="76"/>
      <Unknown index="77"/>
      <Unknown index="78"/>
      <Unknown index="79"/>
      <Unknown index="80"/>
      <Unknown index="81"/>
      <Unknown index="82"/>
      <Unknown index="83"/>
      <Unknown index="84"/>
      <Unknown index="85"/>
      <Unknown index="86"/>
      <Unknown index="87"/>
      <Unknown index="88"/>
      <Unknown index="89"/>
      <Unknown index="90"/>
      <Unknown index="91"/>
      <Unknown index="92"/>
      <Unknown index="93"/>
      <Unknown index="94"/>
      <Unknown index="95"/>
      <Unknown index="96"/>
      <Unknown index="97"/>
      <Unknown index="98"/>
      <Unknown index="99"/>
      <Unknown index="100"/>
      <Unknown index="101"/>
      <Unknown index="102"/>
      <Unknown index="103"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
