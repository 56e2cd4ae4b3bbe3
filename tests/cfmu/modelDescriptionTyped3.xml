<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="typed3" instantiationToken="{8c3f1a2b-4d5e-4f60-9a7b-1c2d3e4f5a6b}"
  generationTool="mocosim tests" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="typed3" canHandleVariableCommunicationStepSize="true"/>
  <TypeDefinitions>
    <EnumerationType name="Mode"><Item name="a" value="1"/><Item name="b" value="2"/><Item name="c" value="3"/></EnumerationType>
  </TypeDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float32 name="f32_in" valueReference="1" causality="input" variability="discrete" start="0.5"/>
    <Int8 name="i8_in" valueReference="2" causality="input" variability="discrete" start="-3"/>
    <UInt16 name="u16_in" valueReference="3" causality="input" variability="discrete" start="7"/>
    <Int64 name="i64_in" valueReference="4" causality="input" variability="discrete" start="1000"/>
    <Boolean name="b_in" valueReference="5" causality="input" variability="discrete" start="false"/>
    <Enumeration name="e_in" valueReference="6" declaredType="Mode" causality="input" variability="discrete" start="1"/>
    <String name="s_in" valueReference="7" causality="input" variability="discrete"><Start value="a"/></String>
    <Binary name="bin_in" valueReference="8" causality="input" variability="discrete"><Start value="00"/></Binary>
    <Float32 name="f32" valueReference="11" causality="output" variability="discrete"/>
    <Int8 name="i8" valueReference="12" causality="output" variability="discrete"/>
    <UInt16 name="u16" valueReference="13" causality="output" variability="discrete"/>
    <Int64 name="i64" valueReference="14" causality="output" variability="discrete"/>
    <Boolean name="b" valueReference="15" causality="output" variability="discrete"/>
    <Enumeration name="e" valueReference="16" declaredType="Mode" causality="output" variability="discrete"/>
    <String name="s" valueReference="17" causality="output" variability="discrete"/>
    <Binary name="bin" valueReference="18" causality="output" variability="discrete"/>
    <UInt32 name="n" valueReference="19" causality="output" variability="discrete"/>
    <Int32 name="gain" valueReference="20" causality="parameter" variability="tunable" start="1"/>
    <String name="tag" valueReference="21" causality="parameter" variability="fixed"><Start value="none"/></String>
    <UInt64 name="m" valueReference="22" causality="structuralParameter" variability="fixed" start="3"/>
    <Float64 name="arr" valueReference="23" causality="output" variability="discrete"><Dimension valueReference="22"/></Float64>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="11" dependencies=""/>
    <Output valueReference="12" dependencies=""/>
    <Output valueReference="13" dependencies=""/>
    <Output valueReference="14" dependencies=""/>
    <Output valueReference="15" dependencies=""/>
    <Output valueReference="16" dependencies=""/>
    <Output valueReference="17" dependencies=""/>
    <Output valueReference="18" dependencies=""/>
    <Output valueReference="19" dependencies=""/>
    <Output valueReference="23" dependencies=""/>
    <InitialUnknown valueReference="11"/>
    <InitialUnknown valueReference="12"/>
    <InitialUnknown valueReference="13"/>
    <InitialUnknown valueReference="14"/>
    <InitialUnknown valueReference="15"/>
    <InitialUnknown valueReference="16"/>
    <InitialUnknown valueReference="17"/>
    <InitialUnknown valueReference="18"/>
    <InitialUnknown valueReference="19"/>
    <InitialUnknown valueReference="23"/>
  </ModelStructure>
</fmiModelDescription>
