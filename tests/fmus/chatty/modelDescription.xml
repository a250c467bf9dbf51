<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Chatty" guid="{c0de5167-c4a7-4c3e-9a11-00000000c4a7}"
  description="Heated body C T' = P - k (T - T_amb) that logs on instantiation, every log_every steps and on termination (codesign test FMU, hand-written C)"
  generationTool="hand-written (codesign tests/fmus/chatty)" variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Chatty" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false"/>
  <UnitDefinitions>
    <Unit name="K"><BaseUnit K="1"/><DisplayUnit name="degC" offset="-273.15"/></Unit>
    <Unit name="W"><BaseUnit kg="1" m="2" s="-3"/></Unit>
    <Unit name="J/K"><BaseUnit kg="1" m="2" s="-2" K="-1"/></Unit>
    <Unit name="W/K"><BaseUnit kg="1" m="2" s="-3" K="-1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Instantiation and termination"/>
    <Category name="logStep" description="Every log_every communication steps"/>
    <Category name="logStatusError" description="Errors"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.05"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="C" valueReference="1" description="Heat capacity" causality="parameter" variability="fixed" initial="exact">
      <Real unit="J/K" start="100.0" min="1.0" max="10000.0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="k" valueReference="2" description="Heat loss coefficient" causality="parameter" variability="tunable" initial="exact">
      <Real unit="W/K" start="5.0" min="0.0" max="1000.0"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="T_amb" valueReference="3" description="Ambient temperature" causality="parameter" variability="fixed" initial="exact">
      <Real unit="K" displayUnit="degC" start="293.15" min="0.0"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="T0" valueReference="4" description="Initial temperature" causality="parameter" variability="fixed" initial="exact">
      <Real unit="K" displayUnit="degC" start="293.15" min="0.0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="log_every" valueReference="1" description="Communication steps between two logStep messages" causality="parameter" variability="fixed" initial="exact">
      <Integer start="10" min="1"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="P" valueReference="5" description="Heating power" causality="input" variability="continuous">
      <Real unit="W" start="0.0"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="T" valueReference="10" description="Temperature" causality="output" variability="continuous" initial="calculated">
      <Real unit="K" displayUnit="degC"/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="Q_loss" valueReference="11" description="Heat lost to the ambient" causality="output" variability="continuous" initial="calculated">
      <Real unit="W"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="7"/>
      <Unknown index="8"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="7"/>
      <Unknown index="8"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
