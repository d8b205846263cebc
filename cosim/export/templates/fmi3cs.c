/* fmi3cs.c: FMI 3.0 co-simulation API of a cosim block (see cosim_core.h for the model core).
 * Every function of fmi3Functions.h is defined; those an FMU without clocks, events or
 * non-Float64 variables cannot support return fmi3Error. */
#include "config.h"
#include "fmi3Functions.h"
#include "cosim_core.h"

#define M ((cs_model*)instance)
#define UNSUPPORTED return fmi3Error


typedef struct {
  cs_model core;
  fmi3LogMessageCallback log;
  fmi3InstanceEnvironment env;
  char name[128];
} cs3;

static void say(fmi3Instance instance, const char* msg) {
  cs3* c = (cs3*)instance;
  if (c && c->log) c->log(c->env, fmi3Error, "error", msg);
}

const char* fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
  (void)instance, (void)loggingOn, (void)nCategories, (void)categories;
  return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
  (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
  if (logMessage) logMessage(instanceEnvironment, fmi3Error, "error", "this FMU supports co-simulation only");
  return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
  (void)resourcePath, (void)visible, (void)loggingOn, (void)earlyReturnAllowed;
  (void)requiredIntermediateVariables, (void)nRequiredIntermediateVariables, (void)intermediateUpdate;
  if (!instantiationToken || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "error", "wrong instantiationToken");
    return NULL;
  }
  if (eventModeUsed) {
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "error", "event mode is not supported");
    return NULL;
  }
  cs3* c = (cs3*)calloc(1, sizeof(cs3));
  if (!c) return NULL;
  if (cs_alloc(&c->core)) {
    free(c);
    return NULL;
  }
  c->log = logMessage;
  c->env = instanceEnvironment;
  strncpy(c->name, instanceName ? instanceName : "", sizeof(c->name) - 1);
  cs_reset(&c->core);
  return c;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
  (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
  (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
  if (logMessage) logMessage(instanceEnvironment, fmi3Error, "error", "scheduled execution is not supported");
  return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
  if (!instance) return;
  cs3* c = (cs3*)instance;
  cs_free_work(&c->core);
  free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
  (void)stopTimeDefined, (void)stopTime;
  if (!instance || M->s.phase != 0) return fmi3Error;
  if (toleranceDefined && tolerance > 0.0) M->s.rtol = M->s.atol = tolerance; /* atol = rtol */
  M->s.v[VR_TIME] = startTime;
  M->s.phase = 1;
  cs_start_states(M);
  return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
  if (!instance || M->s.phase != 1) return fmi3Error;
  cs_start_states(M);
  M->s.phase = 2;
  if (cs_evaluate(M)) {
    say(instance, "model evaluation failed");
    return fmi3Error;
  }
  return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) { (void)instance; UNSUPPORTED; }

fmi3Status fmi3Terminate(fmi3Instance instance) {
  if (!instance) return fmi3Error;
  M->s.phase = 3;
  return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
  if (!instance) return fmi3Error;
  cs_reset(M);
  return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
  if (!instance || nValues != nValueReferences) return fmi3Error;
  int flag = cs_get(M, valueReferences, nValueReferences, values);
  if (flag == 1) say(instance, "fmi3GetFloat64: unknown value reference");
  if (flag == 2) say(instance, "fmi3GetFloat64: model evaluation failed");
  return flag ? fmi3Error : fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
  if (!instance || nValues != nValueReferences) return fmi3Error;
  if (cs_set(M, valueReferences, nValueReferences, values, 0)) {
    say(instance, "fmi3SetFloat64: unknown or read-only value reference");
    return fmi3Error;
  }
  return fmi3OK;
}

#define GETTER(NAME, T)                                                                      \
  fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[],          \
                  size_t nValueReferences, T values[], size_t nValues) {                       \
    (void)instance, (void)valueReferences, (void)values, (void)nValues;                        \
    return nValueReferences == 0 ? fmi3OK : fmi3Error;                                         \
  }
#define SETTER(NAME, T)                                                                      \
  fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[],          \
                  size_t nValueReferences, const T values[], size_t nValues) {                 \
    (void)instance, (void)valueReferences, (void)values, (void)nValues;                        \
    return nValueReferences == 0 ? fmi3OK : fmi3Error;                                         \
  }
GETTER(fmi3GetFloat32, fmi3Float32)
GETTER(fmi3GetInt8, fmi3Int8)
GETTER(fmi3GetUInt8, fmi3UInt8)
GETTER(fmi3GetInt16, fmi3Int16)
GETTER(fmi3GetUInt16, fmi3UInt16)
GETTER(fmi3GetInt32, fmi3Int32)
GETTER(fmi3GetUInt32, fmi3UInt32)
GETTER(fmi3GetInt64, fmi3Int64)
GETTER(fmi3GetUInt64, fmi3UInt64)
GETTER(fmi3GetBoolean, fmi3Boolean)
GETTER(fmi3GetString, fmi3String)
SETTER(fmi3SetFloat32, fmi3Float32)
SETTER(fmi3SetInt8, fmi3Int8)
SETTER(fmi3SetUInt8, fmi3UInt8)
SETTER(fmi3SetInt16, fmi3Int16)
SETTER(fmi3SetUInt16, fmi3UInt16)
SETTER(fmi3SetInt32, fmi3Int32)
SETTER(fmi3SetUInt32, fmi3UInt32)
SETTER(fmi3SetInt64, fmi3Int64)
SETTER(fmi3SetUInt64, fmi3UInt64)
SETTER(fmi3SetBoolean, fmi3Boolean)
SETTER(fmi3SetString, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues) {
  (void)instance, (void)valueReferences, (void)valueSizes, (void)values, (void)nValues;
  return nValueReferences == 0 ? fmi3OK : fmi3Error;
}
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
                         size_t nValues) {
  (void)instance, (void)valueReferences, (void)valueSizes, (void)values, (void)nValues;
  return nValueReferences == 0 ? fmi3OK : fmi3Error;
}
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
  (void)instance, (void)valueReferences, (void)values;
  return nValueReferences == 0 ? fmi3OK : fmi3Error;
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
  (void)instance, (void)valueReferences, (void)values;
  return nValueReferences == 0 ? fmi3OK : fmi3Error;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t* nDependencies) {
  (void)instance, (void)valueReference, (void)nDependencies;
  UNSUPPORTED;
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
  (void)instance, (void)dependent, (void)elementIndicesOfDependent, (void)independents;
  (void)elementIndicesOfIndependents, (void)dependencyKinds, (void)nDependencies;
  UNSUPPORTED;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState* FMUState) {
  if (!instance || !FMUState) return fmi3Error;
  if (*FMUState) {
    ((cs_state*)*FMUState)[0] = M->s;
    return fmi3OK;
  }
  *FMUState = cs_state_copy(M);
  return *FMUState ? fmi3OK : fmi3Error;
}
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
  if (!instance || cs_state_restore(M, FMUState)) return fmi3Error;
  return fmi3OK;
}
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState* FMUState) {
  (void)instance;
  if (FMUState) {
    free(*FMUState);
    *FMUState = NULL;
  }
  return fmi3OK;
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t* size) {
  (void)instance, (void)FMUState;
  *size = sizeof(cs_state);
  return fmi3OK;
}
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
  (void)instance;
  if (!FMUState || size != sizeof(cs_state)) return fmi3Error;
  memcpy(serializedState, FMUState, sizeof(cs_state));
  return fmi3OK;
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState* FMUState) {
  (void)instance;
  cs_state tmp;
  if (size != sizeof(cs_state)) return fmi3Error;
  memcpy(&tmp, serializedState, sizeof(cs_state));
  if (tmp.magic != STATE_MAGIC) return fmi3Error;
  cs_state* s = *FMUState ? (cs_state*)*FMUState : (cs_state*)malloc(sizeof(cs_state)); /* reuse a given state */
  if (!s) return fmi3Error;
  *s = tmp;
  *FMUState = s;
  return fmi3OK;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity) {
  if (!instance || nSeed != nKnowns || nSensitivity != nUnknowns) return fmi3Error;
  if (cs_directional(M, unknowns, nUnknowns, knowns, nKnowns, seed, sensitivity)) {
    say(instance, "fmi3GetDirectionalDerivative: unknown or unsupported value reference");
    return fmi3Error;
  }
  return fmi3OK;
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                    const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                    size_t nSensitivity) {
  (void)instance, (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns;
  (void)seed, (void)nSeed, (void)sensitivity, (void)nSensitivity;
  UNSUPPORTED;
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { (void)instance; UNSUPPORTED; }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { (void)instance; UNSUPPORTED; }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
  (void)instance, (void)valueReferences, (void)nValueReferences, (void)intervals, (void)qualifiers;
  UNSUPPORTED;
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
  (void)instance, (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
  (void)qualifiers;
  UNSUPPORTED;
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
  (void)instance, (void)valueReferences, (void)nValueReferences, (void)shifts;
  UNSUPPORTED;
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
  (void)instance, (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
  UNSUPPORTED;
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
  (void)instance, (void)valueReferences, (void)nValueReferences, (void)intervals;
  UNSUPPORTED;
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
  (void)instance, (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
  UNSUPPORTED;
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
  (void)instance, (void)valueReferences, (void)nValueReferences, (void)shifts;
  UNSUPPORTED;
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
  (void)instance, (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
  UNSUPPORTED;
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { (void)instance; return fmi3OK; }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean* discreteStatesNeedUpdate,
                                    fmi3Boolean* terminateSimulation,
                                    fmi3Boolean* nominalsOfContinuousStatesChanged,
                                    fmi3Boolean* valuesOfContinuousStatesChanged,
                                    fmi3Boolean* nextEventTimeDefined, fmi3Float64* nextEventTime) {
  (void)instance, (void)nextEventTime;
  *discreteStatesNeedUpdate = fmi3False;
  *terminateSimulation = fmi3False;
  *nominalsOfContinuousStatesChanged = fmi3False;
  *valuesOfContinuousStatesChanged = fmi3False;
  *nextEventTimeDefined = fmi3False;
  return fmi3OK;
}

/* model-exchange functions: not offered by a co-simulation FMU */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { (void)instance; UNSUPPORTED; }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation) {
  (void)instance, (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
  UNSUPPORTED;
}
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { (void)instance, (void)time; UNSUPPORTED; }
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
  (void)instance, (void)continuousStates, (void)nContinuousStates;
  UNSUPPORTED;
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
  (void)instance, (void)derivatives, (void)nContinuousStates;
  UNSUPPORTED;
}
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
  (void)instance, (void)eventIndicators;
  return nEventIndicators == 0 ? fmi3OK : fmi3Error;
}
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
  (void)instance, (void)continuousStates, (void)nContinuousStates;
  UNSUPPORTED;
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
  (void)instance, (void)nominals, (void)nContinuousStates;
  UNSUPPORTED;
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t* nEventIndicators) {
  (void)instance;
  *nEventIndicators = 0;
  return fmi3OK;
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t* nContinuousStates) {
  (void)instance;
  *nContinuousStates = NX;
  return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) { (void)instance; return fmi3OK; }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
  (void)instance, (void)valueReferences, (void)nValueReferences, (void)orders, (void)values, (void)nValues;
  UNSUPPORTED;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean* eventHandlingNeeded, fmi3Boolean* terminateSimulation,
                      fmi3Boolean* earlyReturn, fmi3Float64* lastSuccessfulTime) {
  (void)noSetFMUStatePriorToCurrentPoint;
  if (!instance || M->s.phase != 2 || communicationStepSize <= 0.0) return fmi3Error;
  *eventHandlingNeeded = fmi3False;
  *terminateSimulation = fmi3False;
  *earlyReturn = fmi3False;
  if (cs_do_step(M, currentCommunicationPoint, communicationStepSize)) {
    *lastSuccessfulTime = currentCommunicationPoint;
    say(instance, "fmi3DoStep: the step failed (Newton iterations do not converge, or non-finite states or outputs)");
    return fmi3Error;
  }
  *lastSuccessfulTime = currentCommunicationPoint + communicationStepSize;
  return fmi3OK;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
  (void)instance, (void)clockReference, (void)activationTime;
  UNSUPPORTED;
}
