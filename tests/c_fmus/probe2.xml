<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Probe2" guid="{5d1c0b6e-2f11-4c4e-9d1a-0b0e20000002}"
  description="Test FMU: aliases, every FMI 2 type, a state event, early termination"
  generationTool="orftpc-cosim tests" variableNamingConvention="structured" numberOfEventIndicators="1">
  @INTERFACES@
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Mode">
      <Enumeration>
        <Item name="off" value="1"/>
        <Item name="slow" value="2"/>
        <Item name="fast" value="3"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="0" causality="output" variability="continuous" initial="exact" description="decaying state"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="x_copy" valueReference="0" causality="output" variability="continuous" initial="exact" description="alias of x"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="x_local" valueReference="0" causality="local" variability="continuous" initial="exact" description="alias of x"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="der(x)" valueReference="1" causality="local" variability="continuous"><Real derivative="1"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="2" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="u_alias" valueReference="2" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="3" causality="parameter" variability="fixed"><Real start="1" unit="1/s"/></ScalarVariable>
    <ScalarVariable name="k_alias" valueReference="3" causality="parameter" variability="fixed"><Real start="1" unit="1/s"/></ScalarVariable>
    <ScalarVariable name="h" valueReference="4" causality="output" variability="continuous" initial="exact"><Real start="1" unit="m"/></ScalarVariable>
    <ScalarVariable name="v" valueReference="5" causality="output" variability="continuous" initial="exact"><Real start="0" unit="m/s"/></ScalarVariable>
    <ScalarVariable name="der(h)" valueReference="5" causality="local" variability="continuous"><Real derivative="9" unit="m/s"/></ScalarVariable>
    <ScalarVariable name="der(v)" valueReference="6" causality="local" variability="continuous"><Real derivative="10" unit="m/s2"/></ScalarVariable>
    <ScalarVariable name="g" valueReference="7" causality="parameter" variability="fixed"><Real start="9.81" unit="m/s2"/></ScalarVariable>
    <ScalarVariable name="e" valueReference="8" causality="parameter" variability="fixed"><Real start="0.7"/></ScalarVariable>
    <ScalarVariable name="t_term" valueReference="9" causality="parameter" variability="fixed"><Real start="1e10" unit="s"/></ScalarVariable>
    <ScalarVariable name="n_in" valueReference="0" causality="input" variability="discrete"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="n_out" valueReference="1" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="bounces" valueReference="2" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="bounce_count" valueReference="2" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="mode_in" valueReference="3" causality="input" variability="discrete"><Enumeration declaredType="Mode" start="1"/></ScalarVariable>
    <ScalarVariable name="mode_out" valueReference="4" causality="output" variability="discrete" initial="calculated"><Enumeration declaredType="Mode"/></ScalarVariable>
    <ScalarVariable name="b_in" valueReference="0" causality="input" variability="discrete"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="b_out" valueReference="1" causality="output" variability="discrete" initial="calculated"><Boolean/></ScalarVariable>
    <ScalarVariable name="s_in" valueReference="0" causality="input" variability="discrete"><String start="hello"/></ScalarVariable>
    <ScalarVariable name="s_out" valueReference="1" causality="output" variability="discrete" initial="calculated"><String/></ScalarVariable>
    <ScalarVariable name="label" valueReference="2" causality="output" variability="discrete" initial="calculated"><String/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1"/><Unknown index="2"/><Unknown index="9"/><Unknown index="10"/>
      <Unknown index="17"/><Unknown index="18"/><Unknown index="19"/><Unknown index="21"/>
      <Unknown index="23"/><Unknown index="25"/><Unknown index="26"/>
    </Outputs>
    <Derivatives>
      <Unknown index="4"/><Unknown index="11"/><Unknown index="12"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="4"/><Unknown index="11"/><Unknown index="12"/><Unknown index="17"/>
      <Unknown index="18"/><Unknown index="19"/><Unknown index="21"/><Unknown index="23"/>
      <Unknown index="25"/><Unknown index="26"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
