<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Probe3" instantiationToken="{5d1c0b6e-2f11-4c4e-9d1a-0b0e30000003}"
  description="Test FMU: aliases, every FMI 3 type, arrays, a state event, early termination"
  generationTool="orftpc-cosim tests" variableNamingConvention="structured">
  @INTERFACES@
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <EnumerationType name="Mode">
      <Item name="off" value="1"/>
      <Item name="slow" value="2"/>
      <Item name="fast" value="3"/>
    </EnumerationType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" description="simulation time" unit="s"/>
    <Float64 name="x" valueReference="1" causality="output" variability="continuous" initial="exact" start="0" description="decaying state"><Alias name="x_alias" description="alias of x"/></Float64>
    <Float64 name="der(x)" valueReference="2" causality="local" variability="continuous" derivative="1"/>
    <Float64 name="u" valueReference="3" causality="input" variability="continuous" start="0"/>
    <Float64 name="k" valueReference="4" causality="parameter" variability="fixed" start="1" unit="1/s"><Alias name="k_alias"/></Float64>
    <Float64 name="h" valueReference="5" causality="output" variability="continuous" initial="exact" start="1" unit="m"/>
    <Float64 name="v" valueReference="6" causality="output" variability="continuous" initial="exact" start="0" unit="m/s"/>
    <Float64 name="der(h)" valueReference="7" causality="local" variability="continuous" derivative="5" unit="m/s"/>
    <Float64 name="der(v)" valueReference="8" causality="local" variability="continuous" derivative="6" unit="m/s2"/>
    <Float64 name="g" valueReference="9" causality="parameter" variability="fixed" start="9.81" unit="m/s2"/>
    <Float64 name="e" valueReference="10" causality="parameter" variability="fixed" start="0.7"/>
    <Float64 name="t_term" valueReference="11" causality="parameter" variability="fixed" start="1e10" unit="s"/>
    <Float32 name="f32_in" valueReference="12" causality="input" variability="discrete" start="0"/>
    <Float32 name="f32_out" valueReference="13" causality="output" variability="discrete" description="2 f32_in"/>
    <Int8 name="int8_in" valueReference="20" causality="input" variability="discrete" start="0"/>
    <UInt8 name="uint8_in" valueReference="21" causality="input" variability="discrete" start="0"/>
    <Int16 name="int16_in" valueReference="22" causality="input" variability="discrete" start="0"/>
    <UInt16 name="uint16_in" valueReference="23" causality="input" variability="discrete" start="0"/>
    <Int32 name="int32_in" valueReference="24" causality="input" variability="discrete" start="0"/>
    <UInt32 name="uint32_in" valueReference="25" causality="input" variability="discrete" start="0"/>
    <Int64 name="int64_in" valueReference="26" causality="input" variability="discrete" start="0"/>
    <UInt64 name="uint64_in" valueReference="27" causality="input" variability="discrete" start="0"/>
    <Int8 name="int8_out" valueReference="30" causality="output" variability="discrete"/>
    <UInt8 name="uint8_out" valueReference="31" causality="output" variability="discrete"/>
    <Int16 name="int16_out" valueReference="32" causality="output" variability="discrete"/>
    <UInt16 name="uint16_out" valueReference="33" causality="output" variability="discrete"/>
    <Int32 name="int32_out" valueReference="34" causality="output" variability="discrete"/>
    <UInt32 name="uint32_out" valueReference="35" causality="output" variability="discrete"/>
    <Int64 name="int64_out" valueReference="36" causality="output" variability="discrete"/>
    <UInt64 name="uint64_out" valueReference="37" causality="output" variability="discrete"/>
    <Boolean name="b_in" valueReference="40" causality="input" variability="discrete" start="false"/>
    <Boolean name="b_out" valueReference="41" causality="output" variability="discrete"/>
    <String name="s_in" valueReference="42" causality="input" variability="discrete"><Start value="hello"/></String>
    <String name="s_out" valueReference="43" causality="output" variability="discrete"/>
    <Binary name="bin_in" valueReference="44" causality="input" variability="discrete"><Start value=""/></Binary>
    <Binary name="bin_out" valueReference="45" causality="output" variability="discrete"/>
    <Enumeration name="mode_in" valueReference="46" declaredType="Mode" causality="input" variability="discrete" start="1"/>
    <Enumeration name="mode_out" valueReference="47" declaredType="Mode" causality="output" variability="discrete"/>
    <Float64 name="arr" valueReference="48" causality="output" variability="continuous" description="(x, 2x, 3x)"><Dimension start="3"/></Float64>
    <Int32 name="bounces" valueReference="49" causality="output" variability="discrete"/>
    <Float64 name="z" valueReference="50" causality="local" variability="continuous" description="event indicator h"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1"/>
    <Output valueReference="5"/>
    <Output valueReference="6"/>
    <Output valueReference="13"/>
    <Output valueReference="30"/>
    <Output valueReference="31"/>
    <Output valueReference="32"/>
    <Output valueReference="33"/>
    <Output valueReference="34"/>
    <Output valueReference="35"/>
    <Output valueReference="36"/>
    <Output valueReference="37"/>
    <Output valueReference="41"/>
    <Output valueReference="43"/>
    <Output valueReference="45"/>
    <Output valueReference="47"/>
    <Output valueReference="48"/>
    <Output valueReference="49"/>
    <ContinuousStateDerivative valueReference="2"/>
    <ContinuousStateDerivative valueReference="7"/>
    <ContinuousStateDerivative valueReference="8"/>
    <InitialUnknown valueReference="2"/>
    <InitialUnknown valueReference="7"/>
    <InitialUnknown valueReference="8"/>
    <InitialUnknown valueReference="13"/>
    <InitialUnknown valueReference="30"/>
    <InitialUnknown valueReference="31"/>
    <InitialUnknown valueReference="32"/>
    <InitialUnknown valueReference="33"/>
    <InitialUnknown valueReference="34"/>
    <InitialUnknown valueReference="35"/>
    <InitialUnknown valueReference="36"/>
    <InitialUnknown valueReference="37"/>
    <InitialUnknown valueReference="41"/>
    <InitialUnknown valueReference="43"/>
    <InitialUnknown valueReference="45"/>
    <InitialUnknown valueReference="47"/>
    <InitialUnknown valueReference="48"/>
    <InitialUnknown valueReference="49"/>
    <EventIndicator valueReference="50"/>
  </ModelStructure>
</fmiModelDescription>
