<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Fmi3Grid" instantiationToken="{c0de5167-9e1d-4c0a-b3f3-000000009e1d}"
  description="Lookup table (a 2 x 3 array parameter) then a cascade of stages (an Int32 parameter) first-order lags (codesign test FMU, hand-written C)"
  generationTool="hand-written (codesign tests/fmus/fmi3grid)" variableNamingConvention="structured">
  <ModelExchange modelIdentifier="Fmi3Grid" canGetAndSetFMUState="false" canSerializeFMUState="false"/>
  <CoSimulation modelIdentifier="Fmi3Grid" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="false" canSerializeFMUState="false" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stopTime="5.0" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="table" valueReference="1" description="Lookup table, row-major: row 1 the breakpoints of u, row 2 the values" causality="parameter" variability="fixed" start="-1 0 1 -1 0 1" min="-100" max="100">
      <Dimension start="2"/><Dimension start="3"/>
    </Float64>
    <Float64 name="tau" valueReference="2" description="Time constant of each stage" causality="parameter" variability="tunable" start="0.5" min="0.01" max="100" unit="s"/>
    <Int32 name="stages" valueReference="3" description="Number of lag stages in the cascade" causality="parameter" variability="fixed" start="2" min="1" max="4"/>
    <Float64 name="x0" valueReference="4" description="Initial value of every stage" causality="parameter" variability="fixed" start="0"/>
    <Float64 name="u" valueReference="5" description="Input" causality="input" start="0"/>
    <Float64 name="y" valueReference="6" description="Output of the last stage" causality="output"/>
    <Float64 name="x" valueReference="7" description="Stage outputs" causality="output">
      <Dimension start="4"/>
    </Float64>
    <Float64 name="der(x)" valueReference="8" description="Stage derivatives" causality="local" derivative="7">
      <Dimension start="4"/>
    </Float64>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="6"/>
    <Output valueReference="7"/>
    <ContinuousStateDerivative valueReference="8"/>
    <InitialUnknown valueReference="6"/>
    <InitialUnknown valueReference="7"/>
    <InitialUnknown valueReference="8"/>
  </ModelStructure>
</fmiModelDescription>
