<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Gearbox" guid="{c0de5167-6ea2-4b0c-9d15-000000006ea2}"
  description="Loss of a gearbox sized by an Integer, a Boolean and an Enumeration parameter, reached through a first-order lag (codesign test FMU, hand-written C)"
  generationTool="hand-written (codesign tests/fmus/gearbox)" variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="Gearbox" completedIntegratorStepNotNeeded="true"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false"/>
  <CoSimulation modelIdentifier="Gearbox" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false"/>
  <TypeDefinitions>
    <SimpleType name="ShiftMode" description="How the gears are shifted">
      <Enumeration>
        <Item name="manual" value="1" description="By the driver"/>
        <Item name="automatic" value="2" description="By a torque converter"/>
        <Item name="sequential" value="4" description="By paddles, one gear at a time"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0.0" stopTime="2.0" stepSize="0.01"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="gears" valueReference="1" description="Number of gears" causality="parameter" variability="fixed" initial="exact">
      <Integer start="3" min="1" max="8"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="overdrive" valueReference="3" description="An overdrive gear" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="false"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="shift" valueReference="2" description="How the gears are shifted" causality="parameter" variability="fixed" initial="exact">
      <Enumeration declaredType="ShiftMode" start="1"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="k" valueReference="4" description="Spring stiffness ratio" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.5" min="0.0" max="1.0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="tau" valueReference="5" description="Time constant of the lag" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.2" min="0.01" max="100.0"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="y" valueReference="10" description="The loss, lagged" causality="output" variability="continuous" initial="calculated">
      <Real/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="der_y" valueReference="11" description="der(y)" causality="local" variability="continuous" initial="calculated">
      <Real derivative="6"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="6"/>
    </Outputs>
    <Derivatives>
      <Unknown index="7"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="6"/>
      <Unknown index="7"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
