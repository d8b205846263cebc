<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="step_reset" guid="{3f8d2c71-9b4e-4a06-8e52-7c1d5a9b0e37}"
    description="der(x) = -k x, reset to x0 by a step event when x &lt; a (no event indicators, no time events)"
    generationTool="cosim tests/unit/test_fmu_step_events.py" variableNamingConvention="flat" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="step_reset" canGetAndSetFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
  </UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="0" causality="output" variability="continuous" initial="exact" description="the state">
      <Real unit="m" start="1.0"/>
    </ScalarVariable>
    <ScalarVariable name="der(x)" valueReference="1" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s" derivative="1"/>
    </ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="fixed" initial="exact" description="decay rate">
      <Real unit="1/s" start="1.0"/>
    </ScalarVariable>
    <ScalarVariable name="x0" valueReference="3" causality="parameter" variability="fixed" initial="exact" description="value after a reset">
      <Real unit="m" start="1.0"/>
    </ScalarVariable>
    <ScalarVariable name="a" valueReference="4" causality="parameter" variability="fixed" initial="exact" description="reset threshold">
      <Real unit="m" start="0.5"/>
    </ScalarVariable>
    <ScalarVariable name="resets" valueReference="5" causality="output" variability="discrete" initial="exact" description="resets performed">
      <Integer start="0"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
      <Unknown index="6" dependencies=""/>
    </Outputs>
    <Derivatives>
      <Unknown index="2" dependencies="1 3" dependenciesKind="fixed fixed"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="2" dependencies="1 3" dependenciesKind="dependent dependent"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
