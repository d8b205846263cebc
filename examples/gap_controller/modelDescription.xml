<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="gap_controller" guid="{6c0f6a2e-5d3b-4f1e-9a57-3d1c0b6e2a14}"
    description="Coil voltage from the magnetic gap: clamp(voltage_hold + gain * gap, 0, voltage_max)"
    generationTool="cosim examples/gap_controller/build.py" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="gap_controller" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="V"><BaseUnit kg="1" m="2" s="-3" A="-1"/></Unit>
    <Unit name="V/m"><BaseUnit kg="1" m="1" s="-3" A="-1"/></Unit>
  </UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="gap" valueReference="0" causality="input" variability="continuous" description="magnetic gap">
      <Real unit="m" start="0.02"/>
    </ScalarVariable>
    <ScalarVariable name="voltage" valueReference="1" causality="output" variability="continuous" initial="calculated" description="coil voltage command">
      <Real unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="voltage_hold" valueReference="2" causality="parameter" variability="tunable" initial="exact" description="voltage at contact (gap 0)">
      <Real unit="V" start="4.0"/>
    </ScalarVariable>
    <ScalarVariable name="gain" valueReference="3" causality="parameter" variability="tunable" initial="exact" description="voltage per metre of gap">
      <Real unit="V/m" start="400.0"/>
    </ScalarVariable>
    <ScalarVariable name="voltage_max" valueReference="4" causality="parameter" variability="tunable" initial="exact" description="voltage ceiling">
      <Real unit="V" start="12.0"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="1" dependenciesKind="dependent"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2" dependencies="1 3 4 5"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
