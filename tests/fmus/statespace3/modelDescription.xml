<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="StateSpace3" instantiationToken="{c0de5167-55a3-4b1c-8e2f-0000000a3003}"
  description="Linear state-space model x' = A x + B u, y = C x + D u, two states (codesign test FMU, hand-written C)"
  generationTool="hand-written (codesign tests/fmus/statespace3)" variableNamingConvention="structured">
  <ModelExchange modelIdentifier="StateSpace3" canGetAndSetFMUState="false" canSerializeFMUState="false"/>
  <CoSimulation modelIdentifier="StateSpace3" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="false" canSerializeFMUState="false" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/><DisplayUnit name="mm" factor="1000"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="A" valueReference="1" description="State matrix, row-major" causality="parameter" variability="tunable" start="0 1 -4 -0.4" min="-100" max="100">
      <Dimension start="2"/><Dimension start="2"/>
    </Float64>
    <Float64 name="B" valueReference="2" description="Input vector" causality="parameter" variability="fixed" start="0 1" min="-100" max="100">
      <Dimension start="2"/>
    </Float64>
    <Float64 name="C" valueReference="3" description="Output vector" causality="parameter" variability="fixed" start="1 0">
      <Dimension start="2"/>
    </Float64>
    <Float64 name="D" valueReference="4" description="Feedthrough" causality="parameter" variability="fixed" start="0"/>
    <Float64 name="x0" valueReference="5" description="Initial state" causality="parameter" variability="fixed" start="0 0" unit="m">
      <Dimension start="2"/>
    </Float64>
    <Float64 name="u" valueReference="6" description="Input" causality="input" start="0" unit="N"/>
    <Float64 name="y" valueReference="7" description="Output" causality="output" unit="m" displayUnit="mm"/>
    <Float64 name="x" valueReference="8" description="State" causality="output" unit="m">
      <Dimension start="2"/>
    </Float64>
    <Float64 name="der(x)" valueReference="9" description="State derivative" causality="local" derivative="8">
      <Dimension start="2"/>
    </Float64>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="7"/>
    <Output valueReference="8"/>
    <ContinuousStateDerivative valueReference="9"/>
    <InitialUnknown valueReference="7"/>
    <InitialUnknown valueReference="8"/>
    <InitialUnknown valueReference="9"/>
  </ModelStructure>
</fmiModelDescription>
