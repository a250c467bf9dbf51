<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Rigid" guid="{c0de5167-0001-4f1d-9e5a-00000000f1ed}"
  description="First-order lag T y' = K u - y, one fixed communication step of 0.01 s, no state get/set (codesign test FMU, hand-written C)"
  generationTool="hand-written (codesign tests/fmus/rigid)" variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Rigid" canHandleVariableCommunicationStepSize="false"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false" canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"/>
  <DefaultExperiment startTime="0.0" stopTime="5.0" stepSize="0.01"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="K" valueReference="1" description="Static gain" causality="parameter" variability="fixed" initial="exact">
      <Real start="2.0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="T" valueReference="2" description="Time constant" causality="parameter" variability="tunable" initial="exact">
      <Real start="0.5" min="0.05" max="10.0"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="y0" valueReference="3" description="Initial output" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="u" valueReference="5" description="Input" causality="input" variability="continuous">
      <Real start="0.0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="y" valueReference="10" description="Output" causality="output" variability="continuous" initial="calculated">
      <Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="5"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="5"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
