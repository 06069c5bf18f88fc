<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="1.0" modelName="Probe1" modelIdentifier="Probe1"
  guid="{5d1c0b6e-2f11-4c4e-9d1a-0b0e20000001}"
  description="Test FMU: FMI 1.0, aliases (one negated), every FMI 1.0 type, a state event, early termination"
  generationTool="orftpc-cosim tests" variableNamingConvention="structured"
  numberOfContinuousStates="3" numberOfEventIndicators="1">
  <UnitDefinitions>
    <BaseUnit unit="m"/>
    <BaseUnit unit="m/s"/>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1"/>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="0" causality="output" description="decaying state"><Real start="0" fixed="true"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="0" alias="alias" causality="output" description="alias of x"><Real/></ScalarVariable>
    <ScalarVariable name="y_neg" valueReference="0" alias="negatedAlias" causality="output" description="-x"><Real/></ScalarVariable>
    <ScalarVariable name="der(x)" valueReference="1" causality="internal"><Real/></ScalarVariable>
    <ScalarVariable name="u" valueReference="2" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="u_neg" valueReference="2" alias="negatedAlias" causality="input" description="-u"><Real/></ScalarVariable>
    <ScalarVariable name="k" valueReference="3" variability="parameter" causality="internal"><Real start="1" unit="1/s"/></ScalarVariable>
    <ScalarVariable name="h" valueReference="4" causality="output"><Real start="1" fixed="true" unit="m"/></ScalarVariable>
    <ScalarVariable name="v" valueReference="5" causality="output"><Real start="0" fixed="true" unit="m/s"/></ScalarVariable>
    <ScalarVariable name="der(v)" valueReference="6" causality="internal"><Real/></ScalarVariable>
    <ScalarVariable name="g" valueReference="7" variability="parameter" causality="internal"><Real start="9.81"/></ScalarVariable>
    <ScalarVariable name="e" valueReference="8" variability="parameter" causality="internal"><Real start="0.7"/></ScalarVariable>
    <ScalarVariable name="t_term" valueReference="9" variability="parameter" causality="internal"><Real start="1e10"/></ScalarVariable>
    <ScalarVariable name="n_in" valueReference="0" variability="discrete" causality="input"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="n_out" valueReference="1" variability="discrete" causality="output"><Integer/></ScalarVariable>
    <ScalarVariable name="bounces" valueReference="2" variability="discrete" causality="output"><Integer/></ScalarVariable>
    <ScalarVariable name="b_in" valueReference="0" variability="discrete" causality="input"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="b_out" valueReference="1" variability="discrete" causality="output"><Boolean/></ScalarVariable>
    <ScalarVariable name="s_in" valueReference="0" variability="discrete" causality="input"><String start="hello"/></ScalarVariable>
    <ScalarVariable name="s_out" valueReference="1" variability="discrete" causality="output"><String/></ScalarVariable>
  </ModelVariables>
  @INTERFACES@
</fmiModelDescription>
