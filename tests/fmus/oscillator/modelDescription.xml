<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Oscillator" guid="{c0de5167-05c1-4a7e-9d2b-05c111a70201}"
  description="Damped mass-spring oscillator with a bump stop and a step force (codesign test FMU, hand-written C)"
  generationTool="hand-written (codesign tests/fmus/oscillator)" variableNamingConvention="flat"
  numberOfEventIndicators="1">
  <ModelExchange modelIdentifier="Oscillator" completedIntegratorStepNotNeeded="true"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false"/>
  <CoSimulation modelIdentifier="Oscillator" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false" canInterpolateInputs="false"/>
  <UnitDefinitions>
    <Unit name="1"><BaseUnit/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/>
      <DisplayUnit name="mm" factor="1000"/>
      <DisplayUnit name="cm" factor="100"/>
    </Unit>
    <Unit name="mm"><BaseUnit m="1" factor="0.001"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/>
      <DisplayUnit name="mm/s" factor="1000"/>
    </Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N/m"><BaseUnit kg="1" s="-2"/>
      <DisplayUnit name="N/mm" factor="0.001"/>
    </Unit>
    <Unit name="N.s/m"><BaseUnit kg="1" s="-1"/></Unit>
    <Unit name="J"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="degC"><BaseUnit K="1" offset="273.15"/></Unit>
    <Unit name="K"><BaseUnit K="1"/>
      <DisplayUnit name="degC" offset="-273.15"/>
    </Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stopTime="10.0" tolerance="1e-06" stepSize="0.01"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="m" valueReference="1" description="Mass" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" start="1.0" min="0.01" max="100.0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="k" valueReference="2" description="Spring stiffness" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N/m" displayUnit="N/mm" start="4.0" min="0.0" max="1000.0"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="c" valueReference="3" description="Viscous damping" causality="parameter" variability="tunable" initial="exact">
      <Real unit="N.s/m" start="0.4" min="0.0" max="100.0"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="x0" valueReference="4" description="Initial position" causality="parameter" variability="fixed" initial="exact">
      <Real unit="mm" start="0.0" min="-1000.0" max="1000.0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="v0" valueReference="5" description="Initial velocity" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s" start="0.0" min="-100.0" max="100.0"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="x_stop" valueReference="6" description="Bump stop position (state event)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" displayUnit="mm" start="1000.0" min="-1000000.0" max="1000000.0"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="restitution" valueReference="7" description="Velocity restitution at the bump stop" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.5" min="0.0" max="1.0"/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="t_step" valueReference="8" description="Time the step force switches on (time event)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" start="1000000000.0" min="0.0"/></ScalarVariable>
    <!-- 9 --><ScalarVariable name="F_step" valueReference="9" description="Step force after t_step" causality="parameter" variability="tunable" initial="exact">
      <Real unit="N" start="0.0" min="-1000.0" max="1000.0"/></ScalarVariable>
    <!-- 10 --><ScalarVariable name="T_ambient" valueReference="10" description="Ambient temperature (passed through to T_out)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="degC" start="20.0" min="-273.15" max="1000.0"/></ScalarVariable>
    <!-- 11 --><ScalarVariable name="F" valueReference="11" description="Actuator force" causality="input" variability="continuous">
      <Real unit="N" start="0.0"/></ScalarVariable>
    <!-- 12 --><ScalarVariable name="F_dist" valueReference="12" description="Disturbance force" causality="input" variability="continuous">
      <Real unit="N" start="0.0"/></ScalarVariable>
    <!-- 13 --><ScalarVariable name="x" valueReference="20" description="Position" causality="output" variability="continuous" initial="calculated">
      <Real unit="m" displayUnit="mm"/></ScalarVariable>
    <!-- 14 --><ScalarVariable name="v" valueReference="21" description="Velocity" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/></ScalarVariable>
    <!-- 15 --><ScalarVariable name="der_x" valueReference="22" description="der(x)" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s" derivative="13"/></ScalarVariable>
    <!-- 16 --><ScalarVariable name="der_v" valueReference="23" description="der(v)" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s2" derivative="14"/></ScalarVariable>
    <!-- 17 --><ScalarVariable name="T_out" valueReference="24" description="Ambient temperature" causality="output" variability="continuous" initial="calculated">
      <Real unit="degC"/></ScalarVariable>
    <!-- 18 --><ScalarVariable name="impacts" valueReference="25" description="Number of bump-stop impacts" causality="output" variability="discrete" initial="calculated">
      <Real unit="1"/></ScalarVariable>
    <!-- 19 --><ScalarVariable name="step_on" valueReference="26" description="1 after t_step" causality="local" variability="discrete" initial="calculated">
      <Real unit="1"/></ScalarVariable>
    <!-- 20 --><ScalarVariable name="energy" valueReference="27" description="Kinetic plus spring energy" causality="output" variability="continuous" initial="calculated">
      <Real unit="J"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="17"/>
      <Unknown index="18"/>
      <Unknown index="20"/>
    </Outputs>
    <Derivatives>
      <Unknown index="15"/>
      <Unknown index="16"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="15"/>
      <Unknown index="16"/>
      <Unknown index="17"/>
      <Unknown index="18"/>
      <Unknown index="20"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
