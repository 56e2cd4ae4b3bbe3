<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="decay" guid="{6b1e3c2a-0d2e-4a8e-9f51-1c1d2a3b4c5d}"
  generationTool="mocosim tests" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="decay" canHandleVariableCommunicationStepSize="true"
    canNotUseMemoryManagementFunctions="true"/>
  <TypeDefinitions>
    <SimpleType name="Phase"><Enumeration><Item name="a" value="1"/><Item name="b" value="2"/><Item name="c" value="3"/></Enumeration></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="tunable" initial="exact"><Real start="1.0"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input" variability="continuous"><Real start="1.0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="2" causality="output" variability="continuous" initial="exact"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="x0" valueReference="3" causality="parameter" variability="fixed" initial="exact"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="4" causality="output" variability="discrete" initial="exact"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="hold" valueReference="5" causality="parameter" variability="fixed" initial="exact"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="label" valueReference="6" causality="parameter" variability="fixed" initial="exact"><String start="none"/></ScalarVariable>
    <ScalarVariable name="t_stop" valueReference="7" causality="parameter" variability="fixed" initial="exact"><Real start="1e300"/></ScalarVariable>
    <ScalarVariable name="phase" valueReference="8" causality="parameter" variability="tunable" initial="exact"><Enumeration declaredType="Phase" start="1"/></ScalarVariable>
    <ScalarVariable name="level" valueReference="9" causality="output" variability="discrete" initial="exact"><Enumeration declaredType="Phase" start="2"/></ScalarVariable>
    <ScalarVariable name="yu" valueReference="10" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="stop_after" valueReference="11" causality="parameter" variability="fixed" initial="exact"><Boolean start="false"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies="2"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="11" dependencies="2"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
