/* CastorNative.fmu: the FMI 2.0 co-simulation and Model Exchange APIs over the castor component
 * (castor_component.h; Model Exchange's half in castor_continuous.c).
 *
 * Glue only: this file maps FMI 2.0 calls onto the component, which knows no FMI version, and
 * keeps what FMI 2.0 asks of the binary itself: the instance and its callbacks, the GUID check,
 * the FMU states as handles owned by their instance (a freed or foreign handle is refused, never
 * dereferenced), the status queries, and log messages prefixed with the FMI call they come from
 * and escaped for the host's printf-style logger. The FMU needs no resources, so the resource
 * location is not read. Both interfaces declare the continuous states' variables (one model
 * description). Another standard (FMI 3.0) would be another such file.
 */
#define CASTOR_COMPONENT_INTERNAL   /* castor_log */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
#include "castor_component.h"
#include "castor_guid.h"
#ifndef CASTOR_MODEL_IDENTIFIER
#error "castor_guid.h must define CASTOR_MODEL_IDENTIFIER (castor.build.builder writes it)"
#endif


typedef struct fmu_state {
    size_t size;
    unsigned char *bytes;
    struct fmu_state *next;
} fmu_state;

typedef struct {
    castor_component *component;
    fmi2CallbackLogger logger;      /* the host's, or NULL */
    fmi2ComponentEnvironment environment;
    char *name;
    fmu_state *states;              /* the live FMU states of this instance */
    const char *call;               /* the FMI call being served: its messages start with its name */
} instance;

/* The message as the host's logger takes it: the call's name first, then the component's text;
 * FMI 2.0 loggers treat it as a printf format (they receive varargs), so every '%' is doubled,
 * and text the FMU did not write can never become a directive. */
static void log_to_host(void *env, int status, const char *category, const char *message)
{
    instance *inst = (instance *)env;
    char local[2 * CASTOR_MESSAGE_SIZE + 64];
    size_t j = 0;
    if (inst == NULL || inst->logger == NULL) return;
    if (inst->call != NULL) j = (size_t)snprintf(local, 48, "%s: ", inst->call);   /* our own names, no '%' */
    if (j >= 48) j = 47;
    for (size_t i = 0; message[i] != '\0' && j + 2 < sizeof(local); ++i) {
        if (message[i] == '%') local[j++] = '%';
        local[j++] = message[i];
    }
    local[j] = '\0';
    inst->logger(inst->environment, inst->name, (fmi2Status)status, category, local);
}

static void early_log(const fmi2CallbackFunctions *functions, fmi2String name, const char *message)
{
    if (functions != NULL && functions->logger != NULL)
        functions->logger(functions->componentEnvironment, name != NULL ? name : "", fmi2Error, "logStatusError",
                          message);   /* our own text, without '%' */
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation;   /* the FMU carries no resources */
    (void)visible;
    if (functions == NULL) return NULL;
    if (instanceName == NULL) {
        early_log(functions, "", "fmi2Instantiate: instanceName is NULL");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        early_log(functions, instanceName, "fmi2Instantiate: fmuType is neither fmi2ModelExchange nor "
                  "fmi2CoSimulation");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, CASTOR_GUID) != 0) {
        early_log(functions, instanceName, "fmi2Instantiate: the fmuGUID is not this FMU's " CASTOR_GUID
                  ": the model description and the binary come from different builds");
        return NULL;
    }
    instance *inst = (instance *)calloc(1, sizeof(instance));
    const size_t length = strlen(instanceName);
    if (inst == NULL || (inst->name = (char *)malloc(length + 1)) == NULL) {
        free(inst);
        early_log(functions, instanceName, "fmi2Instantiate: out of memory");
        return NULL;
    }
    memcpy(inst->name, instanceName, length + 1);
    inst->logger = functions->logger;
    inst->environment = functions->componentEnvironment;
    inst->call = "fmi2Instantiate";
    inst->component = castor_component_new(CASTOR_MODEL_IDENTIFIER, log_to_host, inst);
    if (inst->component == NULL) {
        free(inst->name);
        free(inst);
        early_log(functions, instanceName, "fmi2Instantiate: out of memory");
        return NULL;
    }
    castor_component_set_debug_logging(inst->component, loggingOn);
    castor_component_set_interface(inst->component, fmuType == fmi2ModelExchange ? CASTOR_INTERFACE_MODEL_EXCHANGE
                                   : CASTOR_INTERFACE_CO_SIMULATION, 1);
    /* the host's own texts, escaped by log_to_host like every message */
    castor_log(inst->component, CASTOR_STATUS_OK, "instance '%s' of " CASTOR_MODEL_IDENTIFIER " %s, resources at "
               "%s (not read)", instanceName, CASTOR_GUID, fmuResourceLocation != NULL ? fmuResourceLocation : "NULL");
    return inst;
}

void fmi2FreeInstance(fmi2Component c)
{
    instance *inst = (instance *)c;
    if (inst == NULL) return;
    while (inst->states != NULL) {
        fmu_state *next = inst->states->next;
        free(inst->states->bytes);
        free(inst->states);
        inst->states = next;
    }
    castor_component_free(inst->component);
    free(inst->name);
    free(inst);
}

#define COMPONENT(c) (((instance *)(c))->component)
/* every call on an instance: a NULL one refused, the call's name noted for its messages */
#define REQUIRE(c, name) do { if ((c) == NULL) return fmi2Error; ((instance *)(c))->call = (name); } while (0)

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    (void)nCategories; (void)categories;   /* every category follows loggingOn */
    REQUIRE(c, "fmi2SetDebugLogging");
    castor_component_set_debug_logging(COMPONENT(c), loggingOn);
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    REQUIRE(c, "fmi2SetupExperiment");
    const castor_experiment experiment = {startTime, stopTimeDefined != fmi2False, stopTime,
                                          toleranceDefined != fmi2False, tolerance};
    return (fmi2Status)castor_setup_experiment(COMPONENT(c), &experiment);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    REQUIRE(c, "fmi2EnterInitializationMode");
    return (fmi2Status)castor_enter_initialization_mode(COMPONENT(c));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    REQUIRE(c, "fmi2ExitInitializationMode");
    return (fmi2Status)castor_exit_initialization_mode(COMPONENT(c));
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    REQUIRE(c, "fmi2Terminate");
    return (fmi2Status)castor_terminate(COMPONENT(c));
}

fmi2Status fmi2Reset(fmi2Component c)
{
    REQUIRE(c, "fmi2Reset");
    return (fmi2Status)castor_component_reset(COMPONENT(c));
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    REQUIRE(c, "fmi2GetReal");
    return (fmi2Status)castor_get_real(COMPONENT(c), vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    REQUIRE(c, "fmi2GetInteger");
    return (fmi2Status)castor_get_integer(COMPONENT(c), vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    REQUIRE(c, "fmi2GetBoolean");
    return (fmi2Status)castor_get_boolean(COMPONENT(c), vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)value;
    REQUIRE(c, "fmi2GetString");
    return (fmi2Status)castor_no_strings(COMPONENT(c), vr, nvr);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    REQUIRE(c, "fmi2SetReal");
    return (fmi2Status)castor_set_real(COMPONENT(c), vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    REQUIRE(c, "fmi2SetInteger");
    return (fmi2Status)castor_set_integer(COMPONENT(c), vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    REQUIRE(c, "fmi2SetBoolean");
    return (fmi2Status)castor_set_boolean(COMPONENT(c), vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)value;
    REQUIRE(c, "fmi2SetString");
    return (fmi2Status)castor_no_strings(COMPONENT(c), vr, nvr);
}

/* ------------------------------------------------------------------ FMU states */

static fmu_state *owned(instance *inst, fmi2FMUstate state)
{
    for (fmu_state *s = inst->states; s != NULL; s = s->next)
        if ((void *)s == state) return s;
    return NULL;
}

static fmi2Status not_owned(fmi2Component c)
{
    castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "the FMU state is not one of this instance's (NULL, freed, "
               "or from another instance)");
    return fmi2Error;
}

/* A handle that takes over bytes[size]: *reuse when it is this instance's (its old bytes freed),
 * else a new one; NULL when out of memory (bytes freed). The bytes are complete before they are
 * handed over, so a failure never leaves a handle holding a partial state. */
static fmu_state *hold(instance *inst, fmu_state *reuse, unsigned char *bytes, size_t size)
{
    if (reuse != NULL) {
        free(reuse->bytes);
        reuse->bytes = bytes;
        reuse->size = size;
        return reuse;
    }
    fmu_state *s = (fmu_state *)calloc(1, sizeof(fmu_state));
    if (s == NULL) {
        free(bytes);
        return NULL;
    }
    s->bytes = bytes;
    s->size = size;
    s->next = inst->states;
    inst->states = s;
    return s;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    REQUIRE(c, "fmi2GetFMUstate");
    instance *inst = (instance *)c;
    if (FMUstate == NULL) return not_owned(c);
    fmu_state *reuse = *FMUstate != NULL ? owned(inst, *FMUstate) : NULL;
    if (*FMUstate != NULL && reuse == NULL) return not_owned(c);
    const size_t size = castor_state_size(inst->component);
    unsigned char *bytes = (unsigned char *)malloc(size > 0 ? size : 1);
    if (bytes == NULL) {
        castor_log(inst->component, CASTOR_STATUS_ERROR, "out of memory");
        return fmi2Error;
    }
    const int status = castor_state_save(inst->component, bytes, size);
    if (status != CASTOR_STATUS_OK) {
        free(bytes);
        return (fmi2Status)status;
    }
    fmu_state *s = hold(inst, reuse, bytes, size);
    if (s == NULL) {
        castor_log(inst->component, CASTOR_STATUS_ERROR, "out of memory");
        return fmi2Error;
    }
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    REQUIRE(c, "fmi2SetFMUstate");
    fmu_state *s = owned((instance *)c, FMUstate);
    if (s == NULL) return not_owned(c);
    return (fmi2Status)castor_state_restore(COMPONENT(c), s->bytes, s->size);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    REQUIRE(c, "fmi2FreeFMUstate");
    instance *inst = (instance *)c;
    if (FMUstate == NULL) return not_owned(c);
    if (*FMUstate == NULL) return fmi2OK;
    for (fmu_state **link = &inst->states; *link != NULL; link = &(*link)->next)
        if ((void *)*link == *FMUstate) {
            fmu_state *s = *link;
            *link = s->next;
            free(s->bytes);
            free(s);
            *FMUstate = NULL;
            return fmi2OK;
        }
    return not_owned(c);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    REQUIRE(c, "fmi2SerializedFMUstateSize");
    fmu_state *s = owned((instance *)c, FMUstate);
    if (s == NULL) return not_owned(c);
    if (size == NULL) {
        castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "size is NULL");
        return fmi2Error;
    }
    *size = s->size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    REQUIRE(c, "fmi2SerializeFMUstate");
    fmu_state *s = owned((instance *)c, FMUstate);
    if (s == NULL) return not_owned(c);
    if (serializedState == NULL || size < s->size) {
        castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "the buffer holds %lu bytes, the state needs %lu", (unsigned long)(serializedState == NULL ? 0 : size), (unsigned long)s->size);
        return fmi2Error;
    }
    memcpy(serializedState, s->bytes, s->size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    REQUIRE(c, "fmi2DeSerializeFMUstate");
    instance *inst = (instance *)c;
    if (FMUstate == NULL) return not_owned(c);
    fmu_state *reuse = *FMUstate != NULL ? owned(inst, *FMUstate) : NULL;
    const unsigned char *bytes = (const unsigned char *)serializedState;
    const int status = castor_state_check(inst->component, bytes, size);
    if (status != CASTOR_STATUS_OK) return (fmi2Status)status;
    unsigned char *copy = (unsigned char *)malloc(size > 0 ? size : 1);
    fmu_state *s = NULL;
    if (copy != NULL) {
        memcpy(copy, bytes, size);
        s = hold(inst, reuse, copy, size);
    }
    if (s == NULL) {
        castor_log(inst->component, CASTOR_STATUS_ERROR, "out of memory");
        return fmi2Error;
    }
    *FMUstate = s;
    return fmi2OK;
}

/* ------------------------------------------------------------------ derivatives */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    REQUIRE(c, "fmi2GetDirectionalDerivative");
    return (fmi2Status)castor_directional_derivative(COMPONENT(c), vUnknown_ref, nUnknown, vKnown_ref, nKnown,
                                                     dvKnown, dvUnknown);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    REQUIRE(c, "fmi2GetRealOutputDerivatives");
    return (fmi2Status)castor_get_output_derivatives(COMPONENT(c), vr, nvr, order, value);
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    REQUIRE(c, "fmi2SetRealInputDerivatives");
    return (fmi2Status)castor_set_input_derivatives(COMPONENT(c), vr, nvr, order, value);
}

/* ------------------------------------------------------------------ not provided */

static fmi2Status unsupported(fmi2Component c, const char *call)
{
    REQUIRE(c, call);
    castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "not supported by " CASTOR_MODEL_IDENTIFIER);
    return fmi2Error;
}




fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

/* ------------------------------------------------------------------ the step and its status */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    REQUIRE(c, "fmi2DoStep");
    return (fmi2Status)castor_do_step(COMPONENT(c), currentCommunicationPoint, communicationStepSize);
}

static fmi2Status null_value(fmi2Component c)
{
    castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "value is NULL");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    REQUIRE(c, "fmi2GetStatus");
    if (s != fmi2DoStepStatus) return fmi2Discard;
    if (value == NULL) return null_value(c);
    *value = fmi2OK;                                 /* steps are synchronous: never pending */
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    REQUIRE(c, "fmi2GetRealStatus");
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    if (value == NULL) return null_value(c);
    *value = castor_last_successful_time(COMPONENT(c));
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    REQUIRE(c, "fmi2GetIntegerStatus");
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    REQUIRE(c, "fmi2GetBooleanStatus");
    if (s != fmi2Terminated) return fmi2Discard;
    if (value == NULL) return null_value(c);
    /* after a discarded step the model cannot go on without a restored state or a reset */
    *value = castor_phase(COMPONENT(c)) == CASTOR_PHASE_STEP_FAILED ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    REQUIRE(c, "fmi2GetStringStatus");
    return fmi2Discard;
}

/* ------------------------------------------------------------------ Model Exchange (castor_continuous.c) */

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    REQUIRE(c, "fmi2SetTime");
    return (fmi2Status)castor_set_time(COMPONENT(c), time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    REQUIRE(c, "fmi2SetContinuousStates");
    return (fmi2Status)castor_set_continuous_states(COMPONENT(c), x, nx);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    REQUIRE(c, "fmi2GetContinuousStates");
    return (fmi2Status)castor_get_continuous_states(COMPONENT(c), x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    REQUIRE(c, "fmi2GetDerivatives");
    return (fmi2Status)castor_get_derivatives(COMPONENT(c), derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    REQUIRE(c, "fmi2GetEventIndicators");
    return (fmi2Status)castor_get_event_indicators(COMPONENT(c), eventIndicators, ni);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    REQUIRE(c, "fmi2GetNominalsOfContinuousStates");
    return (fmi2Status)castor_get_nominal_states(COMPONENT(c), x_nominal, nx);
}

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    REQUIRE(c, "fmi2EnterEventMode");
    return (fmi2Status)castor_enter_event_mode(COMPONENT(c));
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo)
{
    castor_event_info info;
    REQUIRE(c, "fmi2NewDiscreteStates");
    if (eventInfo == NULL) return null_value(c);
    const int status = castor_new_discrete_states(COMPONENT(c), &info);
    if (status > CASTOR_STATUS_WARNING) return (fmi2Status)status;
    eventInfo->newDiscreteStatesNeeded = info.new_discrete_states_needed ? fmi2True : fmi2False;
    eventInfo->terminateSimulation = info.terminate_simulation ? fmi2True : fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = info.nominals_changed ? fmi2True : fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = info.values_changed ? fmi2True : fmi2False;
    eventInfo->nextEventTimeDefined = info.next_event_time_defined ? fmi2True : fmi2False;
    eventInfo->nextEventTime = info.next_event_time;
    return (fmi2Status)status;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    REQUIRE(c, "fmi2EnterContinuousTimeMode");
    return (fmi2Status)castor_enter_continuous_time_mode(COMPONENT(c));
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    int enter = 0, terminate = 0;
    (void)noSetFMUStatePriorToCurrentPoint;
    REQUIRE(c, "fmi2CompletedIntegratorStep");
    if (enterEventMode == NULL || terminateSimulation == NULL) return null_value(c);
    const int status = castor_completed_integrator_step(COMPONENT(c), &enter, &terminate);
    *enterEventMode = enter ? fmi2True : fmi2False;
    *terminateSimulation = terminate ? fmi2True : fmi2False;
    return (fmi2Status)status;
}
