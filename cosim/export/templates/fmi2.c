/* fmi2.c: FMI 2.0 API of a cosim block, co-simulation (FMU_KIND_CS) or model exchange
 * (FMU_KIND_ME); see cosim_core.h for the model core and the value references.
 * Every function of fmi2Functions.h is defined; the ones of the other FMU kind return fmi2Error. */
#include "config.h"
#include "fmi2Functions.h"
#include "cosim_core.h"

#define M ((cs_model*)c)

typedef struct {
  cs_model core;
  fmi2CallbackFunctions cb;
  char name[128];
} cs2;

static void say(fmi2Component c, const char* msg) {
  cs2* x = (cs2*)c;
  if (x && x->cb.logger) x->cb.logger(x->cb.componentEnvironment, x->name, fmi2Error, "error", "%s", msg);
}

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
  (void)c, (void)loggingOn, (void)nCategories, (void)categories;
  return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
  (void)fmuResourceLocation, (void)visible, (void)loggingOn;
#ifdef FMU_KIND_CS
  fmi2Type expected = fmi2CoSimulation;
#else
  fmi2Type expected = fmi2ModelExchange;
#endif
  const char* why = NULL;
  if (fmuType != expected) why = "wrong fmuType for this FMU";
  if (!fmuGUID || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) why = "wrong GUID";
  if (why) {
    if (functions && functions->logger)
      functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "error", "%s", why);
    return NULL;
  }
  cs2* x = (cs2*)calloc(1, sizeof(cs2));
  if (!x) return NULL;
  if (cs_alloc(&x->core)) {
    free(x);
    return NULL;
  }
  if (functions) x->cb = *functions;
  strncpy(x->name, instanceName ? instanceName : "", sizeof(x->name) - 1);
  cs_reset(&x->core);
  return x;
}

void fmi2FreeInstance(fmi2Component c) {
  if (!c) return;
  cs2* x = (cs2*)c;
  cs_free_work(&x->core);
  free(x);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
  (void)stopTimeDefined, (void)stopTime;
  if (!c || M->s.phase != 0) return fmi2Error;
  if (toleranceDefined && tolerance > 0.0) M->s.rtol = M->s.atol = tolerance; /* atol = rtol */
  M->s.v[VR_TIME] = startTime;
  return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
  if (!c || M->s.phase != 0) return fmi2Error;
  M->s.phase = 1;
  cs_start_states(M);
  return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
  if (!c || M->s.phase != 1) return fmi2Error;
  cs_start_states(M);
  M->s.phase = 2;
  if (cs_evaluate(M)) {
    say(c, "model evaluation failed");
    return fmi2Error;
  }
  return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
  if (!c) return fmi2Error;
  M->s.phase = 3;
  return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
  if (!c) return fmi2Error;
  cs_reset(M);
  return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
  if (!c) return fmi2Error;
  int flag = cs_get(M, vr, nvr, value);
  if (flag == 1) say(c, "fmi2GetReal: unknown value reference");
  if (flag == 2) say(c, "fmi2GetReal: model evaluation failed");
  return flag ? fmi2Error : fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
  if (!c) return fmi2Error;
  if (cs_set(M, vr, nvr, value, 0)) {
    say(c, "fmi2SetReal: unknown or read-only value reference");
    return fmi2Error;
  }
  return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
  (void)c, (void)vr, (void)value;
  return nvr == 0 ? fmi2OK : fmi2Error;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
  (void)c, (void)vr, (void)value;
  return nvr == 0 ? fmi2OK : fmi2Error;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
  (void)c, (void)vr, (void)value;
  return nvr == 0 ? fmi2OK : fmi2Error;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
  (void)c, (void)vr, (void)value;
  return nvr == 0 ? fmi2OK : fmi2Error;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
  (void)c, (void)vr, (void)value;
  return nvr == 0 ? fmi2OK : fmi2Error;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
  (void)c, (void)vr, (void)value;
  return nvr == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* FMUstate) {
  if (!c || !FMUstate) return fmi2Error;
  if (*FMUstate) {
    ((cs_state*)*FMUstate)[0] = M->s;
    return fmi2OK;
  }
  *FMUstate = cs_state_copy(M);
  return *FMUstate ? fmi2OK : fmi2Error;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
  if (!c || cs_state_restore(M, FMUstate)) return fmi2Error;
  return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* FMUstate) {
  (void)c;
  if (FMUstate) {
    free(*FMUstate);
    *FMUstate = NULL;
  }
  return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t* size) {
  (void)c, (void)FMUstate;
  *size = sizeof(cs_state);
  return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
  (void)c;
  if (!FMUstate || size != sizeof(cs_state)) return fmi2Error;
  memcpy(serializedState, FMUstate, sizeof(cs_state));
  return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate* FMUstate) {
  (void)c;
  cs_state tmp;
  if (size != sizeof(cs_state)) return fmi2Error;
  memcpy(&tmp, serializedState, sizeof(cs_state));
  if (tmp.magic != STATE_MAGIC) return fmi2Error;
  cs_state* s = *FMUstate ? (cs_state*)*FMUstate : (cs_state*)malloc(sizeof(cs_state)); /* reuse a given state */
  if (!s) return fmi2Error;
  *s = tmp;
  *FMUstate = s;
  return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
  if (!c) return fmi2Error;
  if (cs_directional(M, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown)) {
    say(c, "fmi2GetDirectionalDerivative: unknown or unsupported value reference");
    return fmi2Error;
  }
  return fmi2OK;
}

#ifdef FMU_KIND_ME
#define ME_ONLY(expr) expr
#else
#define ME_ONLY(expr) return fmi2Error
#endif

fmi2Status fmi2EnterEventMode(fmi2Component c) {
  (void)c;
  ME_ONLY(return fmi2OK);
}
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo* info) {
  (void)c;
#ifdef FMU_KIND_ME
  info->newDiscreteStatesNeeded = fmi2False;
  info->terminateSimulation = fmi2False;
  info->nominalsOfContinuousStatesChanged = fmi2False;
  info->valuesOfContinuousStatesChanged = fmi2False;
  info->nextEventTimeDefined = fmi2False;
  info->nextEventTime = 0.0;
  return fmi2OK;
#else
  (void)info;
  return fmi2Error;
#endif
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
  (void)c;
  ME_ONLY(return fmi2OK);
}
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean* enterEventMode, fmi2Boolean* terminateSimulation) {
  (void)c, (void)noSetFMUStatePriorToCurrentPoint;
#ifdef FMU_KIND_ME
  *enterEventMode = fmi2False;
  *terminateSimulation = fmi2False;
  return fmi2OK;
#else
  (void)enterEventMode, (void)terminateSimulation;
  return fmi2Error;
#endif
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
#ifdef FMU_KIND_ME
  if (!c) return fmi2Error;
  M->s.v[VR_TIME] = time;
  M->s.dirty = 1;
  return fmi2OK;
#else
  (void)c, (void)time;
  return fmi2Error;
#endif
}
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
#ifdef FMU_KIND_ME
  if (!c || nx != NX) return fmi2Error;
  for (size_t i = 0; i < nx; ++i) M->s.v[VR_X + i] = x[i];
  M->s.dirty = 1;
  return fmi2OK;
#else
  (void)c, (void)x, (void)nx;
  return fmi2Error;
#endif
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
#ifdef FMU_KIND_ME
  if (!c || nx != NX) return fmi2Error;
  if (cs_evaluate(M)) {
    say(c, "fmi2GetDerivatives: model evaluation failed");
    return fmi2Error;
  }
  for (size_t i = 0; i < nx; ++i) derivatives[i] = M->s.v[VR_DX + i];
  return fmi2OK;
#else
  (void)c, (void)derivatives, (void)nx;
  return fmi2Error;
#endif
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
  (void)c, (void)eventIndicators;
  return ni == 0 ? fmi2OK : fmi2Error;
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
#ifdef FMU_KIND_ME
  if (!c || nx != NX) return fmi2Error;
  for (size_t i = 0; i < nx; ++i) x[i] = M->s.v[VR_X + i];
  return fmi2OK;
#else
  (void)c, (void)x, (void)nx;
  return fmi2Error;
#endif
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
#ifdef FMU_KIND_ME
  if (!c || nx != NX) return fmi2Error;
  for (size_t i = 0; i < nx; ++i) x_nominal[i] = 1.0;
  return fmi2OK;
#else
  (void)c, (void)x_nominal, (void)nx;
  return fmi2Error;
#endif
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
  (void)c, (void)vr, (void)nvr, (void)order, (void)value;
  return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
  (void)c, (void)vr, (void)nvr, (void)order, (void)value;
  return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
  (void)noSetFMUStatePriorToCurrentCommunicationPoint;
#ifdef FMU_KIND_CS
  if (!c || M->s.phase != 2 || communicationStepSize <= 0.0) return fmi2Error;
  if (cs_do_step(M, currentCommunicationPoint, communicationStepSize)) {
    say(c, "fmi2DoStep: the step failed (Newton iterations do not converge, or non-finite states or outputs)");
    return fmi2Error;
  }
  return fmi2OK;
#else
  (void)c, (void)currentCommunicationPoint, (void)communicationStepSize;
  return fmi2Error;
#endif
}
fmi2Status fmi2CancelStep(fmi2Component c) {
  (void)c;
  return fmi2Error;
}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value) {
  (void)c, (void)s, (void)value;
  return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value) {
#ifdef FMU_KIND_CS
  if (c && s == fmi2LastSuccessfulTime) {
    *value = M->s.v[VR_TIME];
    return fmi2OK;
  }
#endif
  (void)c, (void)s, (void)value;
  return fmi2Discard;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* value) {
  (void)c, (void)s, (void)value;
  return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value) {
  (void)c, (void)s, (void)value;
  return fmi2Discard;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* value) {
  (void)c, (void)s, (void)value;
  return fmi2Discard;
}
