<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="decay3" instantiationToken="{2f8a6c1e-7b3d-4e59-a0c2-9d8e7f6a5b4c}"
  generationTool="mocosim tests" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="decay3" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <Float64 name="time" valueReference="7" causality="independent" variability="continuous"/>
    <Float64 name="k" valueReference="0" causality="parameter" variability="tunable" start="1"/>
    <Float64 name="u" valueReference="1" causality="input" variability="continuous" start="1 1"><Dimension start="2"/></Float64>
    <Float64 name="y" valueReference="2" causality="output" variability="continuous" initial="exact" start="0 0"><Dimension start="2"/></Float64>
    <Float64 name="x0" valueReference="3" causality="parameter" variability="fixed" start="0 0"><Dimension start="2"/></Float64>
    <Int32 name="n" valueReference="4" causality="output" variability="discrete" initial="exact" start="0"/>
    <Boolean name="hold" valueReference="5" causality="parameter" variability="fixed" start="false"/>
    <String name="label" valueReference="6" causality="parameter" variability="fixed"><Start value="none"/></String>
    <Float64 name="t_stop" valueReference="8" causality="parameter" variability="fixed" start="1e300"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies=""/>
    <Output valueReference="4" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
