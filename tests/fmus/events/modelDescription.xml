<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Events" guid="{c0de5167-e7e7-4b2a-8c3d-0000000e7e17}"
  description="Bouncing ball under a force input: a state, a time and a step event (codesign test FMU, hand-written C)"
  generationTool="hand-written (codesign tests/fmus/events)" variableNamingConvention="flat"
  numberOfEventIndicators="1">
  <ModelExchange modelIdentifier="Events" completedIntegratorStepNotNeeded="false"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false"/>
  <CoSimulation modelIdentifier="Events" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="1"><BaseUnit/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stopTime="5.0" tolerance="1e-06" stepSize="0.01"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="g" valueReference="1" description="Gravity" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s2" start="9.81" min="0.0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="m" valueReference="2" description="Mass" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" start="1.0" min="0.01" max="100.0"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="e" valueReference="3" description="Coefficient of restitution" causality="parameter" variability="tunable" initial="exact">
      <Real unit="1" start="0.7" min="0.0" max="1.0"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="h0" valueReference="4" description="Initial height" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="1.0" min="0.0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="t_release" valueReference="5" description="Release time (time event)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" start="0.25" min="0.0"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="v_min" valueReference="6" description="Slowest bounce; below it the ball rests" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s" start="0.1" min="0.0"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="F" valueReference="7" description="Upward force on the ball" causality="input" variability="continuous">
      <Real unit="N" start="0.0"/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="h" valueReference="10" description="Height" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/></ScalarVariable>
    <!-- 9 --><ScalarVariable name="v" valueReference="11" description="Velocity, upward" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/></ScalarVariable>
    <!-- 10 --><ScalarVariable name="der_h" valueReference="12" description="der(h)" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s" derivative="8"/></ScalarVariable>
    <!-- 11 --><ScalarVariable name="der_v" valueReference="13" description="der(v)" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s2" derivative="9"/></ScalarVariable>
    <!-- 12 --><ScalarVariable name="bounces" valueReference="1" description="Number of bounces (state events)" causality="output" variability="discrete" initial="calculated">
      <Integer/></ScalarVariable>
    <!-- 13 --><ScalarVariable name="released" valueReference="1" description="True after t_release (time event)" causality="output" variability="discrete" initial="calculated">
      <Boolean/></ScalarVariable>
    <!-- 14 --><ScalarVariable name="resting" valueReference="2" description="On the ground" causality="local" variability="discrete" initial="calculated">
      <Boolean/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
    </Outputs>
    <Derivatives>
      <Unknown index="10"/>
      <Unknown index="11"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
