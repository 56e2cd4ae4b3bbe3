<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="ct_planar2" guid="{9c4d2b7e-1a3f-4c5e-8d6b-2e7f1a0b3c9d}"
  generationTool="mocosim tests (a C FMU written without mocosim)" variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="ct_planar2" canHandleVariableCommunicationStepSize="true"
    canNotUseMemoryManagementFunctions="true"/>
  <UnitDefinitions><Unit name="rad/s"/><Unit name="N.m"/></UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="omega" valueReference="0" causality="parameter" variability="fixed" initial="exact" description="closed-loop bandwidth"><Real start="20.0" unit="rad/s"/></ScalarVariable>
    <ScalarVariable name="xi" valueReference="1" causality="parameter" variability="fixed" initial="exact" description="damping ratio"><Real start="1.0"/></ScalarVariable>
    <ScalarVariable name="variant" valueReference="2" causality="parameter" variability="fixed" initial="exact" description="0 right, 1 Coriolis sign, 2 Kd halved"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="q[1]" valueReference="3" causality="input" variability="continuous"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="q[2]" valueReference="4" causality="input" variability="continuous"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="dq[1]" valueReference="5" causality="input" variability="continuous"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="dq[2]" valueReference="6" causality="input" variability="continuous"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="q_d[1]" valueReference="7" causality="input" variability="continuous"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="q_d[2]" valueReference="8" causality="input" variability="continuous"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="dq_d[1]" valueReference="9" causality="input" variability="continuous"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="dq_d[2]" valueReference="10" causality="input" variability="continuous"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="ddq_d[1]" valueReference="11" causality="input" variability="continuous"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="ddq_d[2]" valueReference="12" causality="input" variability="continuous"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="tau[1]" valueReference="13" causality="output" variability="continuous" initial="calculated" description="commanded joint torque"><Real unit="N.m"/></ScalarVariable>
    <ScalarVariable name="tau[2]" valueReference="14" causality="output" variability="continuous" initial="calculated" description="commanded joint torque"><Real unit="N.m"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="14" dependencies="4 5 6 7 8 9 10 11 12 13"/>
      <Unknown index="15" dependencies="4 5 6 7 8 9 10 11 12 13"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="14" dependencies="4 5 6 7 8 9 10 11 12 13"/>
      <Unknown index="15" dependencies="4 5 6 7 8 9 10 11 12 13"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
