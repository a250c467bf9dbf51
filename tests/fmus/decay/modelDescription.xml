<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Decay" guid="{c0de5167-decc-4a01-9d2b-00000000dec1}"
  description="First-order decay dx/dt = -x/tau + b: no inputs, no units (codesign test FMU, hand-written C)"
  generationTool="hand-written (codesign tests/fmus/decay)" variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="Decay" completedIntegratorStepNotNeeded="true"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false"/>
  <CoSimulation modelIdentifier="Decay" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false"/>
  <DefaultExperiment startTime="0.0" stopTime="5.0" stepSize="0.01"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="tau" valueReference="1" description="Time constant" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.0" min="0.01" max="100.0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="b" valueReference="2" description="Constant source" causality="parameter" variability="tunable" initial="exact">
      <Real start="0.25"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="x0" valueReference="3" description="Initial value of x" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="x" valueReference="10" description="The state" causality="output" variability="continuous" initial="calculated">
      <Real/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="y" valueReference="11" description="x squared" causality="output" variability="continuous" initial="calculated">
      <Real/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="der_x" valueReference="12" description="der(x)" causality="local" variability="continuous" initial="calculated">
      <Real derivative="4"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="4"/>
      <Unknown index="5"/>
    </Outputs>
    <Derivatives>
      <Unknown index="6"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
