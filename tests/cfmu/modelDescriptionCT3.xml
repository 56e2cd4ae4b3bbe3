<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="ct_planar2_3" instantiationToken="{5e2c8a1d-3b7f-4d9e-a1c6-8f0b2d4e6a7c}"
  generationTool="mocosim tests (a C FMU written without mocosim)" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="ct_planar2_3" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <Float64 name="time" valueReference="100" causality="independent" variability="continuous"/>
    <Float64 name="omega" valueReference="0" causality="parameter" variability="fixed" start="20" description="closed-loop bandwidth"/>
    <Float64 name="xi" valueReference="1" causality="parameter" variability="fixed" start="1" description="damping ratio"/>
    <Int32 name="variant" valueReference="2" causality="parameter" variability="fixed" start="0" description="0 right, 1 Coriolis sign, 2 Kd halved"/>
    <Float64 name="q" valueReference="3" causality="input" variability="continuous" start="0 0"><Dimension start="2"/></Float64>
    <Float64 name="dq" valueReference="4" causality="input" variability="continuous" start="0 0"><Dimension start="2"/></Float64>
    <Float64 name="q_d" valueReference="5" causality="input" variability="continuous" start="0 0"><Dimension start="2"/></Float64>
    <Float64 name="dq_d" valueReference="6" causality="input" variability="continuous" start="0 0"><Dimension start="2"/></Float64>
    <Float64 name="ddq_d" valueReference="7" causality="input" variability="continuous" start="0 0"><Dimension start="2"/></Float64>
    <Float64 name="tau" valueReference="8" causality="output" variability="continuous" initial="calculated" description="commanded joint torque"><Dimension start="2"/></Float64>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="8" dependencies="3 4 5 6 7"/>
    <InitialUnknown valueReference="8" dependencies="3 4 5 6 7"/>
  </ModelStructure>
</fmiModelDescription>
