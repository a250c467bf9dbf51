<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Discard" guid="{c0de5167-d15c-4a2d-8b00-0000000d15ca}"
  description="Unstable plant x' = a x + u whose doStep returns fmi2Discard once |x| exceeds limit (codesign test FMU, hand-written C)"
  generationTool="hand-written (codesign tests/fmus/discard)" variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Discard" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false"/>
  <LogCategories>
    <Category name="logStatusDiscard" description="A step discarded"/>
    <Category name="logStatusError" description="Errors"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="2.0" stepSize="0.01"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="a" valueReference="1" description="Growth rate" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.5" min="-10.0" max="10.0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="limit" valueReference="2" description="Largest |x| the model is valid for" causality="parameter" variability="fixed" initial="exact">
      <Real start="3.0"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="x0" valueReference="3" description="Initial state" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.0"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="u" valueReference="5" description="Input" causality="input" variability="continuous">
      <Real start="0.0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="x" valueReference="10" description="State" causality="output" variability="continuous" initial="calculated">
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
