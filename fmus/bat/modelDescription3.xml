<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="BAT" instantiationToken="{5b1f0c2e-8a7d-4c1e-9f3b-b4a7c0de51a1}"
  description="Buoyant Airborne Turbine, lab scale (codesign), CVODE inside doStep"
  generationTool="codesign fmus/bat/variables.py" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="BAT" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="true" canSerializeFMUState="true" canBeInstantiatedOnlyOncePerProcess="false"
    needsExecutionTool="false" providesDirectionalDerivatives="false" providesAdjointDerivatives="false"
    maxOutputDerivativeOrder="0" providesIntermediateUpdate="false" mightReturnEarlyFromDoStep="false"
    hasEventMode="false"/>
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
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s" description="Simulation time"/>
    <Float64 name="K_A" valueReference="1" description="Stabiliser reference-area scale factor, both stabilisers" causality="parameter" variability="fixed" initial="exact" unit="1" start="1.0" min="0.25" max="3.0"/>
    <Float64 name="K_A_H" valueReference="2" description="Horizontal-stabiliser scale factor, multiplies K_A" causality="parameter" variability="fixed" initial="exact" unit="1" start="1.0" min="0.25" max="3.0"/>
    <Float64 name="K_A_V" valueReference="3" description="Vertical-stabiliser scale factor, multiplies K_A" causality="parameter" variability="fixed" initial="exact" unit="1" start="1.0" min="0.25" max="3.0"/>
    <Float64 name="x_cm" valueReference="4" description="Centre of mass behind the nose, fraction of body length" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.48" min="0.01" max="0.99"/>
    <Float64 name="net_buoyancy" valueReference="5" description="Net buoyancy (B - W) / W" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.25" min="0.01" max="3.0"/>
    <Float64 name="body_length" valueReference="6" description="Hull (shroud) length, nose to tail" causality="parameter" variability="fixed" initial="exact" unit="m" start="0.107" min="0.01" max="10.0"/>
    <Float64 name="body_diameter" valueReference="7" description="Hull outer diameter" causality="parameter" variability="fixed" initial="exact" unit="m" start="0.0713" min="0.005" max="10.0"/>
    <Float64 name="body_volume" valueReference="8" description="Displaced volume of the hull" causality="parameter" variability="fixed" initial="exact" unit="m3" start="0.00017" min="1e-07" max="100.0"/>
    <Float64 name="x_cb" valueReference="9" description="Centre of buoyancy behind the nose, fraction of body length" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.5" min="0.01" max="0.99"/>
    <Float64 name="z_cm" valueReference="10" description="Centre of mass below the hull centreline" causality="parameter" variability="fixed" initial="exact" unit="m" start="0.005" min="-1.0" max="1.0"/>
    <Float64 name="x_bridle" valueReference="11" description="Bridle (tether joint) behind the nose, fraction of body length" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.35" min="0.01" max="0.99"/>
    <Float64 name="z_bridle" valueReference="12" description="Bridle joint below the hull centreline" causality="parameter" variability="fixed" initial="exact" unit="m" start="0.03565" min="0.0" max="1.0"/>
    <Float64 name="l_sep_long" valueReference="13" description="Longitudinal tether attachment separation (eq 3)" causality="parameter" variability="fixed" initial="exact" unit="m" start="0.06" min="0.001" max="10.0"/>
    <Float64 name="l_sep_lat" valueReference="14" description="Lateral tether attachment separation (eq 2)" causality="parameter" variability="fixed" initial="exact" unit="m" start="0.06" min="0.001" max="10.0"/>
    <Float64 name="gyration_x" valueReference="15" description="Radius of gyration about the body x axis" causality="parameter" variability="fixed" initial="exact" unit="m" start="0.028" min="0.0" max="10.0"/>
    <Float64 name="gyration_yz" valueReference="16" description="Radius of gyration about the body y and z axes" causality="parameter" variability="fixed" initial="exact" unit="m" start="0.03" min="0.0" max="10.0"/>
    <Float64 name="ca_axial" valueReference="17" description="Axial added-mass coefficient (of rho V)" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.3" min="0.0" max="2.0"/>
    <Float64 name="ca_transverse" valueReference="18" description="Transverse added-mass coefficient (of rho V)" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.65" min="0.0" max="2.0"/>
    <Float64 name="ca_rotation" valueReference="19" description="Transverse rotational added-inertia coefficient (of rho V k_yz^2)" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.1" min="0.0" max="2.0"/>
    <Float64 name="aero_scale" valueReference="20" description="Scale on all viscous hydrodynamic forces (0 switches them off)" causality="parameter" variability="fixed" initial="exact" unit="1" start="1.0" min="0.0" max="2.0"/>
    <Float64 name="CL_alpha_body" valueReference="21" description="Hull normal-force slope on the frontal area" causality="parameter" variability="fixed" initial="exact" unit="1/rad" start="2.5" min="0.0" max="10.0"/>
    <Float64 name="alpha_stall_body" valueReference="22" description="Hull stall incidence" causality="parameter" variability="fixed" initial="exact" unit="rad" displayUnit="deg" start="0.3490658503988659" min="0.017453292519943295" max="0.7853981633974483"/>
    <Float64 name="CD0_body" valueReference="23" description="Hull zero-incidence drag coefficient on the frontal area" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.1" min="0.0" max="5.0"/>
    <Float64 name="CT_turbine" valueReference="24" description="Turbine thrust coefficient on the frontal area" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.0" min="0.0" max="2.0"/>
    <Float64 name="x_ac_body" valueReference="25" description="Hull aerodynamic centre behind the nose, fraction of body length" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.25" min="0.0" max="1.0"/>
    <Float64 name="stall_sharpness" valueReference="26" description="Sharpness of the smooth stall blend" causality="parameter" variability="fixed" initial="exact" unit="1/rad" start="30.0" min="1.0" max="500.0"/>
    <Float64 name="A_H0" valueReference="27" description="Nominal horizontal-stabiliser area (both sides)" causality="parameter" variability="fixed" initial="exact" unit="m2" start="0.002" min="0.0" max="10.0"/>
    <Float64 name="A_V0" valueReference="28" description="Nominal vertical-stabiliser area" causality="parameter" variability="fixed" initial="exact" unit="m2" start="0.006" min="0.0" max="10.0"/>
    <Float64 name="AR_H" valueReference="29" description="Horizontal-stabiliser aspect ratio" causality="parameter" variability="fixed" initial="exact" unit="1" start="3.0" min="0.1" max="20.0"/>
    <Float64 name="AR_V" valueReference="30" description="Vertical-stabiliser aspect ratio" causality="parameter" variability="fixed" initial="exact" unit="1" start="1.5" min="0.1" max="20.0"/>
    <Float64 name="x_H" valueReference="31" description="Horizontal-stabiliser aerodynamic centre behind the nose, fraction of body length" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.95" min="0.0" max="1.5"/>
    <Float64 name="x_V" valueReference="32" description="Vertical-stabiliser aerodynamic centre behind the nose, fraction of body length" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.95" min="0.0" max="1.5"/>
    <Float64 name="h_V" valueReference="33" description="Vertical-stabiliser aerodynamic centre above the hull centreline" causality="parameter" variability="fixed" initial="exact" unit="m" start="0.03" min="-1.0" max="1.0"/>
    <Float64 name="alpha_stall_stab" valueReference="34" description="Stabiliser stall incidence" causality="parameter" variability="fixed" initial="exact" unit="rad" displayUnit="deg" start="0.2617993877991494" min="0.017453292519943295" max="0.7853981633974483"/>
    <Float64 name="CD0_stab" valueReference="35" description="Stabiliser parasitic drag coefficient" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.02" min="0.0" max="2.0"/>
    <Float64 name="oswald" valueReference="36" description="Oswald efficiency of the stabilisers" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.8" min="0.1" max="1.0"/>
    <Float64 name="downwash_H" valueReference="37" description="Downwash gradient d(epsilon)/d(alpha) of the hull at the horizontal stabilisers" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.7" min="0.0" max="1.5"/>
    <Float64 name="incidence_H" valueReference="38" description="Rigging incidence of the horizontal stabilisers" causality="parameter" variability="fixed" initial="exact" unit="rad" displayUnit="deg" start="-0.05235987755982989" min="-0.3490658503988659" max="0.3490658503988659"/>
    <Float64 name="rudder_effectiveness" valueReference="39" description="Rudder flap effectiveness d(alpha)/d(delta)" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.5" min="0.0" max="1.0"/>
    <Float64 name="tau_winch" valueReference="40" description="Winch speed time constant" causality="parameter" variability="fixed" initial="exact" unit="s" start="0.05" min="0.001" max="10.0"/>
    <Float64 name="u_max" valueReference="41" description="Winch speed limit" causality="parameter" variability="fixed" initial="exact" unit="m/s" start="0.05" min="0.0001" max="10.0"/>
    <Float64 name="twist_damping" valueReference="42" description="Viscous damping of the twist about the tether axis" causality="parameter" variability="fixed" initial="exact" unit="N.m.s/rad" start="0.0001" min="0.0" max="10.0"/>
    <Float64 name="rho" valueReference="43" description="Fluid density" causality="parameter" variability="fixed" initial="exact" unit="kg/m3" start="1000.0" min="0.1" max="2000.0"/>
    <Float64 name="g" valueReference="44" description="Gravitational acceleration" causality="parameter" variability="fixed" initial="exact" unit="m/s2" start="9.81" min="0.0" max="20.0"/>
    <Float64 name="L_t0" valueReference="45" description="Initial lumped tether length (eq 4)" causality="parameter" variability="fixed" initial="exact" unit="m" start="0.5" min="0.01" max="100.0"/>
    <Float64 name="theta_p0" valueReference="46" description="Initial induced pitch (eq 3)" causality="parameter" variability="fixed" initial="exact" unit="rad" displayUnit="deg" start="0.0" min="-1.0471975511965976" max="1.0471975511965976"/>
    <Float64 name="phi_p0" valueReference="47" description="Initial induced roll (eq 2)" causality="parameter" variability="fixed" initial="exact" unit="rad" displayUnit="deg" start="0.0" min="-1.0471975511965976" max="1.0471975511965976"/>
    <Float64 name="Theta0" valueReference="48" description="Initial azimuth" causality="parameter" variability="fixed" initial="exact" unit="rad" displayUnit="deg" start="0.0" min="-3.141592653589793" max="3.141592653589793"/>
    <Float64 name="Phi0" valueReference="49" description="Initial zenith" causality="parameter" variability="fixed" initial="exact" unit="rad" displayUnit="deg" start="0.20943951023931956" min="0.01" max="1.4835298641951802"/>
    <Float64 name="Psi0" valueReference="50" description="Initial twist" causality="parameter" variability="fixed" initial="exact" unit="rad" displayUnit="deg" start="0.0" min="-1.5707963267948966" max="1.5707963267948966"/>
    <Float64 name="dTheta0" valueReference="51" description="Initial azimuth rate" causality="parameter" variability="fixed" initial="exact" unit="rad/s" displayUnit="deg/s" start="0.0" min="-10.0" max="10.0"/>
    <Float64 name="dPhi0" valueReference="52" description="Initial zenith rate" causality="parameter" variability="fixed" initial="exact" unit="rad/s" displayUnit="deg/s" start="0.0" min="-10.0" max="10.0"/>
    <Float64 name="dPsi0" valueReference="53" description="Initial twist rate" causality="parameter" variability="fixed" initial="exact" unit="rad/s" displayUnit="deg/s" start="0.0" min="-10.0" max="10.0"/>
    <Float64 name="rtol" valueReference="54" description="CVODE relative tolerance" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.0001" min="1e-12" max="0.01"/>
    <Float64 name="atol" valueReference="55" description="CVODE absolute tolerance of the angles (rad); the angular rates get atol / 10 ms (rad/s)" causality="parameter" variability="fixed" initial="exact" unit="1" start="3e-05" min="1e-14" max="0.01"/>
    <Float64 name="max_steps" valueReference="56" description="CVODE internal-step limit per doStep" causality="parameter" variability="fixed" initial="exact" unit="1" start="5000.0" min="10.0" max="10000000.0"/>
    <Float64 name="u_center" valueReference="57" description="Commanded release speed of the centre (forward) tether" causality="input" variability="continuous" unit="m/s" start="0.0"/>
    <Float64 name="u_stbd" valueReference="58" description="Commanded release speed of the starboard tether" causality="input" variability="continuous" unit="m/s" start="0.0"/>
    <Float64 name="u_port" valueReference="59" description="Commanded release speed of the port tether" causality="input" variability="continuous" unit="m/s" start="0.0"/>
    <Float64 name="rudder" valueReference="60" description="Rudder deflection; positive moves the trailing edge to port" causality="input" variability="continuous" unit="rad" displayUnit="deg" start="0.0"/>
    <Float64 name="v_wind_x" valueReference="61" description="Flow velocity at the body, ground x (downstream)" causality="input" variability="continuous" unit="m/s" start="0.606"/>
    <Float64 name="v_wind_y" valueReference="62" description="Flow velocity at the body, ground y" causality="input" variability="continuous" unit="m/s" start="0.0"/>
    <Float64 name="v_wind_z" valueReference="63" description="Flow velocity at the body, ground z (up)" causality="input" variability="continuous" unit="m/s" start="0.0"/>
    <Float64 name="x" valueReference="64" description="Centre of mass, ground x (downstream)" causality="output" variability="continuous" unit="m"/>
    <Float64 name="y" valueReference="65" description="Centre of mass, ground y" causality="output" variability="continuous" unit="m"/>
    <Float64 name="z" valueReference="66" description="Centre of mass, ground z (altitude)" causality="output" variability="continuous" unit="m"/>
    <Float64 name="u" valueReference="67" description="Centre-of-mass velocity, ground x" causality="output" variability="continuous" unit="m/s"/>
    <Float64 name="v" valueReference="68" description="Centre-of-mass velocity, ground y" causality="output" variability="continuous" unit="m/s"/>
    <Float64 name="w" valueReference="69" description="Centre-of-mass velocity, ground z" causality="output" variability="continuous" unit="m/s"/>
    <Float64 name="phi" valueReference="70" description="Body roll (positive starboard down)" causality="output" variability="continuous" unit="rad" displayUnit="deg"/>
    <Float64 name="theta" valueReference="71" description="Body pitch (positive nose up)" causality="output" variability="continuous" unit="rad" displayUnit="deg"/>
    <Float64 name="psi" valueReference="72" description="Body yaw from the upstream direction" causality="output" variability="continuous" unit="rad" displayUnit="deg"/>
    <Float64 name="p" valueReference="73" description="Body roll rate" causality="output" variability="continuous" unit="rad/s" displayUnit="deg/s"/>
    <Float64 name="q" valueReference="74" description="Body pitch rate" causality="output" variability="continuous" unit="rad/s" displayUnit="deg/s"/>
    <Float64 name="r" valueReference="75" description="Body yaw rate" causality="output" variability="continuous" unit="rad/s" displayUnit="deg/s"/>
    <Float64 name="Theta" valueReference="76" description="Tether azimuth" causality="output" variability="continuous" unit="rad" displayUnit="deg"/>
    <Float64 name="Phi" valueReference="77" description="Tether zenith" causality="output" variability="continuous" unit="rad" displayUnit="deg"/>
    <Float64 name="Psi" valueReference="78" description="Twist about the tether axis" causality="output" variability="continuous" unit="rad" displayUnit="deg"/>
    <Float64 name="twist" valueReference="79" description="Twist of the body's tether attachments against the ground's, Theta + Psi" causality="output" variability="continuous" unit="rad" displayUnit="deg"/>
    <Float64 name="dTheta" valueReference="80" description="Tether azimuth rate" causality="output" variability="continuous" unit="rad/s" displayUnit="deg/s"/>
    <Float64 name="dPhi" valueReference="81" description="Tether zenith rate" causality="output" variability="continuous" unit="rad/s" displayUnit="deg/s"/>
    <Float64 name="dPsi" valueReference="82" description="Twist rate" causality="output" variability="continuous" unit="rad/s" displayUnit="deg/s"/>
    <Float64 name="L_t" valueReference="83" description="Lumped tether length (eq 4)" causality="output" variability="continuous" unit="m"/>
    <Float64 name="theta_p" valueReference="84" description="Induced pitch (eq 3)" causality="output" variability="continuous" unit="rad" displayUnit="deg"/>
    <Float64 name="phi_p" valueReference="85" description="Induced roll (eq 2)" causality="output" variability="continuous" unit="rad" displayUnit="deg"/>
    <Float64 name="l1" valueReference="86" description="Centre (forward) tether length" causality="output" variability="continuous" unit="m"/>
    <Float64 name="l2" valueReference="87" description="Starboard tether length" causality="output" variability="continuous" unit="m"/>
    <Float64 name="l3" valueReference="88" description="Port tether length" causality="output" variability="continuous" unit="m"/>
    <Float64 name="speed_center" valueReference="89" description="Actual centre tether speed" causality="output" variability="continuous" unit="m/s"/>
    <Float64 name="speed_stbd" valueReference="90" description="Actual starboard tether speed" causality="output" variability="continuous" unit="m/s"/>
    <Float64 name="speed_port" valueReference="91" description="Actual port tether speed" causality="output" variability="continuous" unit="m/s"/>
    <Float64 name="alpha" valueReference="92" description="Angle of attack at the turbine" causality="output" variability="continuous" unit="rad" displayUnit="deg"/>
    <Float64 name="beta" valueReference="93" description="Sideslip at the turbine" causality="output" variability="continuous" unit="rad" displayUnit="deg"/>
    <Float64 name="v_app" valueReference="94" description="Apparent flow speed at the turbine" causality="output" variability="continuous" unit="m/s"/>
    <Float64 name="power_factor" valueReference="95" description="Power factor (|v_app| / |v_w|)^3 (eq 23)" causality="output" variability="continuous" unit="1"/>
    <Float64 name="tension" valueReference="96" description="Tether tension (total of the three tethers)" causality="output" variability="continuous" unit="N"/>
    <Float64 name="energy" valueReference="97" description="Kinetic (rigid body and added mass) plus potential energy" causality="output" variability="continuous" unit="J"/>
    <Float64 name="cvode_steps" valueReference="98" description="CVODE internal steps in the last doStep" causality="output" variability="continuous" unit="1"/>
    <Float64 name="cvode_rhs_evals" valueReference="99" description="Right-hand-side evaluations in the last doStep" causality="output" variability="continuous" unit="1"/>
    <Float64 name="tension_center" valueReference="100" description="Centre tether's tension (eqs 2-4 split the pull and the tethers' moments)" causality="output" variability="continuous" unit="N"/>
    <Float64 name="tension_stbd" valueReference="101" description="Starboard tether's tension" causality="output" variability="continuous" unit="N"/>
    <Float64 name="tension_port" valueReference="102" description="Port tether's tension" causality="output" variability="continuous" unit="N"/>
    <Float64 name="tension_min" valueReference="103" description="Least of the three tethers' tensions (at or below 0: a line would be slack)" causality="output" variability="continuous" unit="N"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="64" dependencies=""/>
    <Output valueReference="65" dependencies=""/>
    <Output valueReference="66" dependencies=""/>
    <Output valueReference="67" dependencies=""/>
    <Output valueReference="68" dependencies=""/>
    <Output valueReference="69" dependencies=""/>
    <Output valueReference="70" dependencies=""/>
    <Output valueReference="71" dependencies=""/>
    <Output valueReference="72" dependencies=""/>
    <Output valueReference="73" dependencies=""/>
    <Output valueReference="74" dependencies=""/>
    <Output valueReference="75" dependencies=""/>
    <Output valueReference="76" dependencies=""/>
    <Output valueReference="77" dependencies=""/>
    <Output valueReference="78" dependencies=""/>
    <Output valueReference="79" dependencies=""/>
    <Output valueReference="80" dependencies=""/>
    <Output valueReference="81" dependencies=""/>
    <Output valueReference="82" dependencies=""/>
    <Output valueReference="83" dependencies=""/>
    <Output valueReference="84" dependencies=""/>
    <Output valueReference="85" dependencies=""/>
    <Output valueReference="86" dependencies=""/>
    <Output valueReference="87" dependencies=""/>
    <Output valueReference="88" dependencies=""/>
    <Output valueReference="89" dependencies=""/>
    <Output valueReference="90" dependencies=""/>
    <Output valueReference="91" dependencies=""/>
    <Output valueReference="92"/>
    <Output valueReference="93"/>
    <Output valueReference="94"/>
    <Output valueReference="95"/>
    <Output valueReference="96"/>
    <Output valueReference="97"/>
    <Output valueReference="98" dependencies=""/>
    <Output valueReference="99" dependencies=""/>
    <Output valueReference="100"/>
    <Output valueReference="101"/>
    <Output valueReference="102"/>
    <Output valueReference="103"/>
    <InitialUnknown valueReference="64"/>
    <InitialUnknown valueReference="65"/>
    <InitialUnknown valueReference="66"/>
    <InitialUnknown valueReference="67"/>
    <InitialUnknown valueReference="68"/>
    <InitialUnknown valueReference="69"/>
    <InitialUnknown valueReference="70"/>
    <InitialUnknown valueReference="71"/>
    <InitialUnknown valueReference="72"/>
    <InitialUnknown valueReference="73"/>
    <InitialUnknown valueReference="74"/>
    <InitialUnknown valueReference="75"/>
    <InitialUnknown valueReference="76"/>
    <InitialUnknown valueReference="77"/>
    <InitialUnknown valueReference="78"/>
    <InitialUnknown valueReference="79"/>
    <InitialUnknown valueReference="80"/>
    <InitialUnknown valueReference="81"/>
    <InitialUnknown valueReference="82"/>
    <InitialUnknown valueReference="83"/>
    <InitialUnknown valueReference="84"/>
    <InitialUnknown valueReference="85"/>
    <InitialUnknown valueReference="86"/>
    <InitialUnknown valueReference="87"/>
    <InitialUnknown valueReference="88"/>
    <InitialUnknown valueReference="89"/>
    <InitialUnknown valueReference="90"/>
    <InitialUnknown valueReference="91"/>
    <InitialUnknown valueReference="92"/>
    <InitialUnknown valueReference="93"/>
    <InitialUnknown valueReference="94"/>
    <InitialUnknown valueReference="95"/>
    <InitialUnknown valueReference="96"/>
    <InitialUnknown valueReference="97"/>
    <InitialUnknown valueReference="98"/>
    <InitialUnknown valueReference="99"/>
    <InitialUnknown valueReference="100"/>
    <InitialUnknown valueReference="101"/>
    <InitialUnknown valueReference="102"/>
    <InitialUnknown valueReference="103"/>
  </ModelStructure>
</fmiModelDescription>
