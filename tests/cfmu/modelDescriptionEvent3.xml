<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="event3" instantiationToken="{5d1c9e7a-3b2f-4a86-9c0d-7e6f5a4b3c2d}"
  generationTool="mocosim tests" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="event3" canHandleVariableCommunicationStepSize="true" hasEventMode="true"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="u" valueReference="1" causality="input" variability="continuous" start="1"/>
    <Float64 name="x" valueReference="2" causality="output" variability="continuous"/>
    <Int32 name="count" valueReference="3" causality="output" variability="discrete"/>
    <Float64 name="T" valueReference="4" causality="parameter" variability="fixed" start="0.0033"/>
    <Float64 name="x0" valueReference="5" causality="parameter" variability="fixed" start="0"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies=""/>
    <Output valueReference="3" dependencies=""/>
    <InitialUnknown valueReference="2"/>
    <InitialUnknown valueReference="3"/>
  </ModelStructure>
</fmiModelDescription>
