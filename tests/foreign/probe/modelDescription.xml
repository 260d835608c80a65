<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="CallbackProbe" guid="{7d0cbd8e-6f1a-4c55-9a3e-probe0000001}"
  description="A foreign C FMU that allocates through the importer's callbacks and reads its resources"
  generationTool="tests/foreign/probe" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="CallbackProbe" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="0.05" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="resource_value" valueReference="0" causality="output" variability="discrete" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="exact">
      <Real start="0"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1"/>
      <Unknown index="2"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="1" dependencies=""/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
