/* CastorNative3.fmu: the FMI 3.0 API over the castor component (castor_component.h).
 *
 * Glue only, as castor_fmi2.c is for FMI 2.0: this file maps FMI 3.0 calls onto the component,
 * which knows no FMI version, and keeps what FMI 3.0 asks of the binary itself: the instance and
 * its callback, the instantiation token, the interface it was instantiated for, the variables FMI 3.0
 * has and FMI 2.0 has not: the independent variable `time` and the event indicators (value references
 * outside the component's: CASTOR_VR_TIME and CASTOR_VR_FIRST_INDICATOR + k of castor_guid.h), the
 * FMU states as handles owned by their instance (a freed or foreign handle is refused, never
 * dereferenced), and log messages prefixed with the FMI call they come from. FMI 3.0's logger takes
 * the message as plain text (no format, no varargs), so no escaping is needed; the component never
 * lets outside text reach a format either. The FMU needs no resources: the resource path is not read.
 *
 * The variables keep the FMI 2.0 FMU's value references, units, ranges and start values; their
 * types map fmi2Real -> Float64, fmi2Integer -> Int32, fmi2Boolean -> Boolean (docs/fmu_interface.md,
 * "FMI 3.0"). Model Exchange maps onto the component's continuous-time API (castor_continuous.c): the
 * continuous states are castor.spec.continuous's slots, as in FMI 2.0. The directional derivatives and
 * the outputs' time derivatives are the component's (castor_derivatives.c); the adjoint derivatives are
 * columns of its directional ones. Input derivatives (FMI 3.0 declares them as variables of their own)
 * are not provided; the other FMI 3.0 types,
 * clocks, configuration mode, event mode in co-simulation, early return and scheduled execution are
 * refused with a message.
 */
#define CASTOR_COMPONENT_INTERNAL   /* castor_log, castor_call_allowed, CASTOR_VARIABLES */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi3Functions.h"
#include "castor_component.h"
#include "castor_guid.h"
#ifndef CASTOR_MODEL_IDENTIFIER
#error "castor_guid.h must define CASTOR_MODEL_IDENTIFIER (castor.build.builder writes it)"
#endif
#ifndef CASTOR_VR_TIME
#error "castor_guid.h must define CASTOR_VR_TIME, the value reference of 'time' (castor.build.builder writes it)"
#endif
#ifndef CASTOR_VR_FIRST_INDICATOR
#error "castor_guid.h must define CASTOR_VR_FIRST_INDICATOR, the event indicators' first value reference"
#endif
#if CASTOR_VR_TIME < CASTOR_VR_END_OF_STATES || CASTOR_VR_FIRST_INDICATOR <= CASTOR_VR_TIME
#error "CASTOR_VR_TIME and the event indicators must lie after the component's value references"
#endif
/* the glue's variables: 'time' and the event indicators */
#define IS_INDICATOR(vr) ((vr) >= CASTOR_VR_FIRST_INDICATOR && (vr) - CASTOR_VR_FIRST_INDICATOR < CASTOR_N_EVENT_INDICATORS)
#define IS_GLUE_REFERENCE(vr) ((vr) == CASTOR_VR_TIME || IS_INDICATOR(vr))

/* the component takes value references as unsigned and Integers as int: the same sizes as FMI 3.0's */
typedef char vr_is_unsigned[sizeof(fmi3ValueReference) == sizeof(unsigned) ? 1 : -1];
typedef char int32_is_int[sizeof(fmi3Int32) == sizeof(int) ? 1 : -1];

enum { CO_SIMULATION = 1, MODEL_EXCHANGE = 2 };
static const char *const TYPE_NAMES[] = {"Float64", "Int32", "Boolean"};   /* by CASTOR_REAL ... */

typedef struct fmu_state {
    size_t size;
    unsigned char *bytes;
    struct fmu_state *next;
} fmu_state;

typedef struct {
    castor_component *component;
    fmi3LogMessageCallback logger;      /* the host's, or NULL */
    fmi3InstanceEnvironment environment;
    int interface;                      /* CO_SIMULATION or MODEL_EXCHANGE */
    fmu_state *states;                  /* the live FMU states of this instance */
    const char *call;                   /* the FMI call being served: its messages start with its name */
} instance;

/* The message as the host's logger takes it: the call's name first, then the component's text. */
static void log_to_host(void *env, int status, const char *category, const char *message)
{
    instance *inst = (instance *)env;
    char local[CASTOR_MESSAGE_SIZE + 64];
    size_t j = 0;
    if (inst == NULL || inst->logger == NULL) return;
    if (inst->call != NULL) {
        const size_t n = strlen(inst->call);
        if (n + 2 < 64) {
            memcpy(local, inst->call, n);
            memcpy(local + n, ": ", 2);
            j = n + 2;
        }
    }
    const size_t length = strlen(message);
    const size_t room = sizeof(local) - 1 - j;
    memcpy(local + j, message, length < room ? length : room);
    local[j + (length < room ? length : room)] = '\0';
    inst->logger(inst->environment, (fmi3Status)status, category, local);
}

static void early_log(fmi3LogMessageCallback logger, fmi3InstanceEnvironment env, const char *message)
{
    if (logger != NULL) logger(env, fmi3Error, "logStatusError", message);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

static instance *instantiate(const char *call, int interface, fmi3String instanceName, fmi3String token,
                             fmi3String resourcePath, fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                             fmi3LogMessageCallback logger)
{
    char message[256];
    if (instanceName == NULL) {
        snprintf(message, sizeof(message), "%s: instanceName is NULL", call);
        early_log(logger, env, message);
        return NULL;
    }
    if (token == NULL || strcmp(token, CASTOR_GUID) != 0) {
        snprintf(message, sizeof(message), "%s: the instantiationToken is not this FMU's " CASTOR_GUID ": the "
                 "model description and the binary come from different builds", call);
        early_log(logger, env, message);
        return NULL;
    }
    instance *inst = (instance *)calloc(1, sizeof(instance));
    if (inst == NULL) {
        snprintf(message, sizeof(message), "%s: out of memory", call);
        early_log(logger, env, message);
        return NULL;
    }
    inst->logger = logger;
    inst->environment = env;
    inst->interface = interface;
    inst->call = call;
    inst->component = castor_component_new(CASTOR_MODEL_IDENTIFIER, log_to_host, inst);
    if (inst->component == NULL) {
        free(inst);
        snprintf(message, sizeof(message), "%s: out of memory", call);
        early_log(logger, env, message);
        return NULL;
    }
    castor_component_set_debug_logging(inst->component, loggingOn);
    /* the model description declares the state variables to both interfaces */
    castor_component_set_interface(inst->component, interface == MODEL_EXCHANGE ? CASTOR_INTERFACE_MODEL_EXCHANGE
                                   : CASTOR_INTERFACE_CO_SIMULATION, 1);
    /* the host's own texts go in as %s arguments, never as a format */
    castor_log(inst->component, CASTOR_STATUS_OK, "instance '%s' of " CASTOR_MODEL_IDENTIFIER " %s, resources at "
               "%s (not read)", instanceName, CASTOR_GUID, resourcePath != NULL ? resourcePath : "NULL");
    return inst;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)visible;
    (void)earlyReturnAllowed;             /* allowed or not, a step never returns early */
    (void)requiredIntermediateVariables;  /* no intermediate update (providesIntermediateUpdate="false") */
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    if (eventModeUsed) {
        early_log(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation: eventModeUsed = true, but "
                  CASTOR_MODEL_IDENTIFIER " has no event mode in co-simulation (hasEventMode=\"false\")");
        return NULL;
    }
    return instantiate("fmi3InstantiateCoSimulation", CO_SIMULATION, instanceName, instantiationToken,
                       resourcePath, loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)visible;
    return instantiate("fmi3InstantiateModelExchange", MODEL_EXCHANGE, instanceName, instantiationToken,
                       resourcePath, loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    early_log(logMessage, instanceEnvironment, "fmi3InstantiateScheduledExecution: " CASTOR_MODEL_IDENTIFIER
              " provides no scheduled execution (it has no clocks)");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c)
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
    free(inst);
}

#define INSTANCE(c) ((instance *)(c))
#define COMPONENT(c) (INSTANCE(c)->component)
/* every call on an instance: a NULL one refused, the call's name noted for its messages */
#define REQUIRE(c, name) do { if ((c) == NULL) return fmi3Error; INSTANCE(c)->call = (name); } while (0)

static fmi3Status refuse(fmi3Instance c, const char *why)
{
    castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "%s", why);
    return fmi3Error;
}

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    (void)nCategories; (void)categories;   /* every category follows loggingOn */
    REQUIRE(c, "fmi3SetDebugLogging");
    castor_component_set_debug_logging(COMPONENT(c), loggingOn);
    return fmi3OK;
}

/* ------------------------------------------------------------------ the life cycle */

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    REQUIRE(c, "fmi3EnterInitializationMode");
    /* FMI 3.0 sets the experiment up as initialization begins: both or neither */
    if (castor_call_allowed(COMPONENT(c), CASTOR_CALL_ENTER_INITIALIZATION)) return fmi3Error;
    const castor_experiment experiment = {startTime, stopTimeDefined, stopTime, toleranceDefined, tolerance};
    const int status = castor_setup_experiment(COMPONENT(c), &experiment);
    if (status != CASTOR_STATUS_OK) return (fmi3Status)status;
    return (fmi3Status)castor_enter_initialization_mode(COMPONENT(c));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    REQUIRE(c, "fmi3ExitInitializationMode");
    return (fmi3Status)castor_exit_initialization_mode(COMPONENT(c));
}

fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    REQUIRE(c, "fmi3EnterEventMode");
    return (fmi3Status)castor_enter_event_mode(COMPONENT(c));
}

fmi3Status fmi3Terminate(fmi3Instance c)
{
    REQUIRE(c, "fmi3Terminate");
    return (fmi3Status)castor_terminate(COMPONENT(c));
}

fmi3Status fmi3Reset(fmi3Instance c)
{
    REQUIRE(c, "fmi3Reset");
    return (fmi3Status)castor_component_reset(COMPONENT(c));
}

/* ------------------------------------------------------------------ getting and setting values */

/* every variable is a scalar: one value per reference */
static int counts_agree(fmi3Instance c, size_t nvr, size_t nvalues, const void *vr, const void *values)
{
    if (nvr != nvalues) {
        castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "nValues = %lu for %lu value references: allowed nValues = "
                   "nValueReferences (every variable of " CASTOR_MODEL_IDENTIFIER " is a scalar)",
                   (unsigned long)nvalues, (unsigned long)nvr);
        return 0;
    }
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "NULL valueReferences or values for %lu values",
                   (unsigned long)nvr);
        return 0;
    }
    return 1;
}

/* the model's time: the start time until it runs, then the time of its last good step */
static double model_time(fmi3Instance c) { return castor_last_successful_time(COMPONENT(c)); }

static size_t glue_references(const fmi3ValueReference vr[], size_t n, int *indicators)
{
    size_t k = 0;
    *indicators = 0;
    for (size_t i = 0; i < n; ++i) {
        k += IS_GLUE_REFERENCE(vr[i]);
        *indicators |= IS_INDICATOR(vr[i]);
    }
    return k;
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues)
{
    double z[CASTOR_N_EVENT_INDICATORS] = {0.0};
    int indicators;
    REQUIRE(c, "fmi3GetFloat64");
    if (!counts_agree(c, nvr, nValues, vr, values)) return fmi3Error;
    const size_t k = glue_references(vr, nvr, &indicators);
    if (k == 0) return (fmi3Status)castor_get_real(COMPONENT(c), vr, nvr, values);
    if (indicators) {
        const int status = castor_get_event_indicators(COMPONENT(c), z, CASTOR_N_EVENT_INDICATORS);
        if (status != CASTOR_STATUS_OK) return (fmi3Status)status;
    }
    /* the glue's variables are the glue's: the others are the component's, gathered in one call */
    const size_t m = nvr - k;
    unsigned *refs = (unsigned *)malloc((m > 0 ? m : 1) * sizeof(unsigned));
    double *x = (double *)malloc((m > 0 ? m : 1) * sizeof(double));
    int status = CASTOR_STATUS_ERROR;
    if (refs == NULL || x == NULL) {
        castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "out of memory for %lu values", (unsigned long)nvr);
    } else {
        for (size_t i = 0, j = 0; i < nvr; ++i)
            if (!IS_GLUE_REFERENCE(vr[i])) refs[j++] = vr[i];
        status = castor_get_real(COMPONENT(c), refs, m, x);
        if (status == CASTOR_STATUS_OK)
            for (size_t i = 0, j = 0; i < nvr; ++i)
                values[i] = vr[i] == CASTOR_VR_TIME ? model_time(c)
                            : IS_INDICATOR(vr[i]) ? z[vr[i] - CASTOR_VR_FIRST_INDICATOR] : x[j++];
    }
    free(refs);
    free(x);
    return (fmi3Status)status;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues)
{
    REQUIRE(c, "fmi3SetFloat64");
    if (!counts_agree(c, nvr, nValues, vr, values)) return fmi3Error;
    for (size_t i = 0; i < nvr; ++i) {
        if (vr[i] == CASTOR_VR_TIME) {
            castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "variable 'time' (valueReference %u) is the independent "
                       "variable: it cannot be set", (unsigned)vr[i]);
            return fmi3Error;
        }
        if (IS_INDICATOR(vr[i])) {
            castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "variable 'indicator.%s' (valueReference %u) is an event "
                       "indicator, calculated: it cannot be set",
                       CASTOR_EVENT_INDICATOR_NAMES[vr[i] - CASTOR_VR_FIRST_INDICATOR], (unsigned)vr[i]);
            return fmi3Error;
        }
    }
    return (fmi3Status)castor_set_real(COMPONENT(c), vr, nvr, values);
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues)
{
    REQUIRE(c, "fmi3GetInt32");
    if (!counts_agree(c, nvr, nValues, vr, values)) return fmi3Error;
    return (fmi3Status)castor_get_integer(COMPONENT(c), vr, nvr, (int *)values);
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues)
{
    REQUIRE(c, "fmi3SetInt32");
    if (!counts_agree(c, nvr, nValues, vr, values)) return fmi3Error;
    return (fmi3Status)castor_set_integer(COMPONENT(c), vr, nvr, (const int *)values);
}

/* Booleans: fmi3Boolean (bool) to the component's int and back; a host's byte other than 0 or 1 is
 * read as a byte (true when not 0), never as a bool it is not */
#define LOCAL_BOOLEANS 16
static int *boolean_buffer(fmi3Instance c, size_t n, int *local)
{
    if (n <= LOCAL_BOOLEANS) return local;
    int *buffer = n <= SIZE_MAX / sizeof(int) ? (int *)malloc(n * sizeof(int)) : NULL;
    if (buffer == NULL) castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "out of memory for %lu values", (unsigned long)n);
    return buffer;
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues)
{
    int local[LOCAL_BOOLEANS] = {0};
    REQUIRE(c, "fmi3GetBoolean");
    if (!counts_agree(c, nvr, nValues, vr, values)) return fmi3Error;
    int *x = boolean_buffer(c, nvr, local);
    if (x == NULL) return fmi3Error;
    const int status = castor_get_boolean(COMPONENT(c), vr, nvr, x);
    if (status == CASTOR_STATUS_OK)
        for (size_t i = 0; i < nvr; ++i) values[i] = x[i] != 0;
    if (x != local) free(x);
    return (fmi3Status)status;
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean values[],
                          size_t nValues)
{
    int local[LOCAL_BOOLEANS] = {0};
    REQUIRE(c, "fmi3SetBoolean");
    if (!counts_agree(c, nvr, nValues, vr, values)) return fmi3Error;
    int *x = boolean_buffer(c, nvr, local);
    if (x == NULL) return fmi3Error;
    const unsigned char *bytes = (const unsigned char *)values;
    for (size_t i = 0; i < nvr; ++i) x[i] = bytes[i * sizeof(fmi3Boolean)] != 0;
    const int status = castor_set_boolean(COMPONENT(c), vr, nvr, x);
    if (x != local) free(x);
    return (fmi3Status)status;
}

/* A type the model has no variable of: 0 references are OK, else the first one is named with its type. */
static fmi3Status no_such_type(fmi3Instance c, const char *call, const char *type, const fmi3ValueReference vr[],
                               size_t nvr)
{
    REQUIRE(c, call);
    if (nvr == 0) return fmi3OK;
    if (vr == NULL) return refuse(c, "valueReferences is NULL");
    if (IS_GLUE_REFERENCE(vr[0]))
        castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "variable '%s%s' (valueReference %u) is a Float64, not a %s "
                   "(" CASTOR_MODEL_IDENTIFIER " has no %s variable)", vr[0] == CASTOR_VR_TIME ? "time" : "indicator.",
                   vr[0] == CASTOR_VR_TIME ? "" : CASTOR_EVENT_INDICATOR_NAMES[vr[0] - CASTOR_VR_FIRST_INDICATOR],
                   (unsigned)vr[0], type, type);
    else if (vr[0] < CASTOR_N_VARIABLES)     /* the state variables are Float64s: the component names them */
        castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "variable '%s' (valueReference %u) is a %s, not a %s ("
                   CASTOR_MODEL_IDENTIFIER " has no %s variable)", CASTOR_VARIABLES[vr[0]].name, (unsigned)vr[0],
                   TYPE_NAMES[CASTOR_VARIABLES[vr[0]].kind], type, type);
    else
        castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "valueReference %u is not a variable of " CASTOR_MODEL_IDENTIFIER
                   " (which has no %s variable)", (unsigned)vr[0], type);
    return fmi3Error;
}

#define NO_SUCH_TYPE(T, ctype, qualifier)                                                                       \
    fmi3Status fmi3Get##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, ctype values[], size_t nv) \
    {                                                                                                           \
        (void)values; (void)nv;                                                                                 \
        return no_such_type(c, "fmi3Get" #T, #T, vr, nvr);                                                      \
    }                                                                                                           \
    fmi3Status fmi3Set##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, qualifier ctype values[],  \
                          size_t nv)                                                                            \
    {                                                                                                           \
        (void)values; (void)nv;                                                                                 \
        return no_such_type(c, "fmi3Set" #T, #T, vr, nvr);                                                      \
    }
NO_SUCH_TYPE(Float32, fmi3Float32, const)
NO_SUCH_TYPE(Int8, fmi3Int8, const)
NO_SUCH_TYPE(UInt8, fmi3UInt8, const)
NO_SUCH_TYPE(Int16, fmi3Int16, const)
NO_SUCH_TYPE(UInt16, fmi3UInt16, const)
NO_SUCH_TYPE(UInt32, fmi3UInt32, const)
NO_SUCH_TYPE(Int64, fmi3Int64, const)
NO_SUCH_TYPE(UInt64, fmi3UInt64, const)
NO_SUCH_TYPE(String, fmi3String, const)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)values; (void)nValues;
    return no_such_type(c, "fmi3GetBinary", "Binary", vr, nvr);
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)values; (void)nValues;
    return no_such_type(c, "fmi3SetBinary", "Binary", vr, nvr);
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
{
    (void)values;
    return no_such_type(c, "fmi3GetClock", "Clock", vr, nvr);
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[])
{
    (void)values;
    return no_such_type(c, "fmi3SetClock", "Clock", vr, nvr);
}

/* ------------------------------------------------------------------ FMU states */

static fmu_state *owned(instance *inst, fmi3FMUState state)
{
    for (fmu_state *s = inst->states; s != NULL; s = s->next)
        if ((void *)s == state) return s;
    return NULL;
}

static fmi3Status not_owned(fmi3Instance c)
{
    return refuse(c, "the FMU state is not one of this instance's (NULL, freed, or from another instance)");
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

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    REQUIRE(c, "fmi3GetFMUState");
    instance *inst = INSTANCE(c);
    if (FMUState == NULL) return not_owned(c);
    fmu_state *reuse = *FMUState != NULL ? owned(inst, *FMUState) : NULL;
    if (*FMUState != NULL && reuse == NULL) return not_owned(c);
    const size_t size = castor_state_size(inst->component);
    unsigned char *bytes = (unsigned char *)malloc(size > 0 ? size : 1);
    if (bytes == NULL) return refuse(c, "out of memory");
    const int status = castor_state_save(inst->component, bytes, size);
    if (status != CASTOR_STATUS_OK) {
        free(bytes);
        return (fmi3Status)status;
    }
    fmu_state *s = hold(inst, reuse, bytes, size);
    if (s == NULL) return refuse(c, "out of memory");
    *FMUState = s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState)
{
    REQUIRE(c, "fmi3SetFMUState");
    fmu_state *s = owned(INSTANCE(c), FMUState);
    if (s == NULL) return not_owned(c);
    return (fmi3Status)castor_state_restore(COMPONENT(c), s->bytes, s->size);
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    REQUIRE(c, "fmi3FreeFMUState");
    instance *inst = INSTANCE(c);
    if (FMUState == NULL) return not_owned(c);
    if (*FMUState == NULL) return fmi3OK;
    for (fmu_state **link = &inst->states; *link != NULL; link = &(*link)->next)
        if ((void *)*link == *FMUState) {
            fmu_state *s = *link;
            *link = s->next;
            free(s->bytes);
            free(s);
            *FMUState = NULL;
            return fmi3OK;
        }
    return not_owned(c);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size)
{
    REQUIRE(c, "fmi3SerializedFMUStateSize");
    fmu_state *s = owned(INSTANCE(c), FMUState);
    if (s == NULL) return not_owned(c);
    if (size == NULL) return refuse(c, "size is NULL");
    *size = s->size;
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    REQUIRE(c, "fmi3SerializeFMUState");
    fmu_state *s = owned(INSTANCE(c), FMUState);
    if (s == NULL) return not_owned(c);
    if (serializedState == NULL || size < s->size) {
        castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "the buffer holds %lu bytes, the state needs %lu",
                   (unsigned long)(serializedState == NULL ? 0 : size), (unsigned long)s->size);
        return fmi3Error;
    }
    memcpy(serializedState, s->bytes, s->size);
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    REQUIRE(c, "fmi3DeserializeFMUState");
    instance *inst = INSTANCE(c);
    if (FMUState == NULL) return not_owned(c);
    fmu_state *reuse = *FMUState != NULL ? owned(inst, *FMUState) : NULL;
    if (*FMUState != NULL && reuse == NULL) return not_owned(c);
    const int status = castor_state_check(inst->component, serializedState, size);
    if (status != CASTOR_STATUS_OK) return (fmi3Status)status;
    unsigned char *copy = (unsigned char *)malloc(size > 0 ? size : 1);
    fmu_state *s = NULL;
    if (copy != NULL) {
        memcpy(copy, serializedState, size);
        s = hold(inst, reuse, copy, size);
    }
    if (s == NULL) return refuse(c, "out of memory");
    *FMUState = s;
    return fmi3OK;
}

/* ------------------------------------------------------------------ co-simulation */

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    REQUIRE(c, "fmi3DoStep");
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL
        || lastSuccessfulTime == NULL)
        return refuse(c, "eventHandlingNeeded, terminateSimulation, earlyReturn and lastSuccessfulTime must not be "
                      "NULL");
    const int status = castor_do_step(COMPONENT(c), currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;     /* no event mode in co-simulation */
    *earlyReturn = fmi3False;             /* a step always reaches its end, or is discarded */
    /* after a discarded step the model cannot go on without a restored state or a reset */
    *terminateSimulation = castor_phase(COMPONENT(c)) == CASTOR_PHASE_STEP_FAILED;
    *lastSuccessfulTime = model_time(c);
    return (fmi3Status)status;
}

fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    REQUIRE(c, "fmi3EnterStepMode");
    if (INSTANCE(c)->interface == MODEL_EXCHANGE)
        return refuse(c, "step mode is illegal in an instance of Model Exchange (co-simulation's)");
    return refuse(c, "a co-simulation instance of " CASTOR_MODEL_IDENTIFIER " is in step mode from the end of "
                  "initialization (it has no event mode to leave)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    int indicators;
    REQUIRE(c, "fmi3GetOutputDerivatives");
    if (!counts_agree(c, nvr, nValues, vr, values)) return fmi3Error;
    if (glue_references(vr, nvr, &indicators) > 0)
        return refuse(c, "the output derivatives are the outputs': 'time' and the event indicators have none");
    return (fmi3Status)castor_get_output_derivatives(COMPONENT(c), vr, nvr, (const int *)orders, values);
}

/* ------------------------------------------------------------------ derivatives */

/* the component's derivatives know the catalogue's and the states' references; the glue's have none */
static int derivative_arguments(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                const fmi3ValueReference knowns[], size_t nKnowns)
{
    int indicators;
    if ((nUnknowns > 0 && unknowns == NULL) || (nKnowns > 0 && knowns == NULL)) return 1;   /* the component's */
    if (glue_references(unknowns, nUnknowns, &indicators) + glue_references(knowns, nKnowns, &indicators) > 0) {
        refuse(c, "'time' and the event indicators are no unknowns or knowns of a derivative: allowed unknowns "
               "outputs and der(state.<slot>), knowns inputs and state.<slot>");
        return 0;
    }
    return 1;
}

/* every variable is a scalar: a directional derivative's seed has one value per known, its sensitivity one per
 * unknown; an adjoint one's the reverse */
static int seed_count(fmi3Instance c, size_t nSeed, size_t seeds, size_t nSensitivity, size_t sensitivities)
{
    if (nSeed == seeds && nSensitivity == sensitivities) return 1;
    castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "nSeed = %lu, nSensitivity = %lu: allowed nSeed = %lu and "
               "nSensitivity = %lu (every variable is a scalar)", (unsigned long)nSeed, (unsigned long)nSensitivity,
               (unsigned long)seeds, (unsigned long)sensitivities);
    return 0;
}

/* sensitivity = J seed, J = d unknowns / d knowns: the component's central differences */
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    REQUIRE(c, "fmi3GetDirectionalDerivative");
    if (!seed_count(c, nSeed, nKnowns, nSensitivity, nUnknowns)
        || !derivative_arguments(c, unknowns, nUnknowns, knowns, nKnowns))
        return fmi3Error;
    return (fmi3Status)castor_directional_derivative(COMPONENT(c), unknowns, nUnknowns, knowns, nKnowns, seed,
                                                     sensitivity);
}

/* sensitivity = J^T seed: one directional derivative per known (its column of J), each of the component's
 * error bound; the seed is checked finite before any is computed */
fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    REQUIRE(c, "fmi3GetAdjointDerivative");
    if (!seed_count(c, nSeed, nUnknowns, nSensitivity, nKnowns)
        || !derivative_arguments(c, unknowns, nUnknowns, knowns, nKnowns))
        return fmi3Error;
    if ((nUnknowns > 0 && seed == NULL) || (nKnowns > 0 && sensitivity == NULL))
        return refuse(c, "NULL seed or sensitivity array");
    for (size_t k = 0; k < nUnknowns; ++k)
        if (!(seed[k] - seed[k] == 0.0)) {      /* NaN or infinite */
            castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "seed[%lu] is not finite: allowed a finite seed",
                       (unsigned long)k);
            return fmi3Error;
        }
    double *column = (double *)malloc((nUnknowns > 0 ? nUnknowns : 1) * sizeof(double));
    if (column == NULL) return refuse(c, "out of memory");
    int status = CASTOR_STATUS_OK;
    const double one = 1.0;
    for (size_t j = 0; j < nKnowns && status <= CASTOR_STATUS_WARNING; ++j) {
        const int s = castor_directional_derivative(COMPONENT(c), unknowns, nUnknowns, &knowns[j], 1, &one, column);
        if (s > status) status = s;
        double sum = 0.0;
        for (size_t k = 0; k < nUnknowns; ++k) sum += seed[k] * column[k];
        sensitivity[j] = sum;
    }
    if (nKnowns == 0 && nUnknowns > 0)      /* the unknowns checked all the same */
        status = castor_directional_derivative(COMPONENT(c), unknowns, nUnknowns, NULL, 0, NULL, column);
    free(column);
    return (fmi3Status)status;
}

/* ------------------------------------------------------------------ not provided */

static fmi3Status unsupported(fmi3Instance c, const char *call, const char *why)
{
    REQUIRE(c, call);
    return refuse(c, why);
}

#define NO_PER_ELEMENT "not supported by " CASTOR_MODEL_IDENTIFIER " (providesPerElementDependencies=\"false\": " \
                       "the dependencies are those of <ModelStructure>)"
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference; (void)nDependencies;
    return unsupported(c, "fmi3GetNumberOfVariableDependencies", NO_PER_ELEMENT);
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return unsupported(c, "fmi3GetVariableDependencies", NO_PER_ELEMENT);
}

#define NO_CONFIGURATION "not supported by " CASTOR_MODEL_IDENTIFIER " (it has no structural parameters)"
fmi3Status fmi3EnterConfigurationMode(fmi3Instance c)
{
    return unsupported(c, "fmi3EnterConfigurationMode", NO_CONFIGURATION);
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c)
{
    return unsupported(c, "fmi3ExitConfigurationMode", NO_CONFIGURATION);
}

#define NO_CLOCKS "not supported by " CASTOR_MODEL_IDENTIFIER " (it has no clocks)"
fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    return unsupported(c, "fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    return unsupported(c, "fmi3GetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return unsupported(c, "fmi3GetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return unsupported(c, "fmi3GetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[])
{
    (void)vr; (void)nvr; (void)intervals;
    return unsupported(c, "fmi3SetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return unsupported(c, "fmi3SetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return unsupported(c, "fmi3SetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return unsupported(c, "fmi3SetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference, fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime;
    return unsupported(c, "fmi3ActivateModelPartition", NO_CLOCKS);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c)
{
    return unsupported(c, "fmi3EvaluateDiscreteStates", "not supported by " CASTOR_MODEL_IDENTIFIER
                       " (providesEvaluateDiscreteStates=\"false\")");
}

/* ------------------------------------------------------------------ Model Exchange */

static fmi3Boolean *nonnull(fmi3Boolean *p, fmi3Boolean *spare) { return p != NULL ? p : spare; }

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    castor_event_info info;
    fmi3Boolean spare;
    REQUIRE(c, "fmi3UpdateDiscreteStates");
    memset(&info, 0, sizeof(info));
    const int status = castor_new_discrete_states(COMPONENT(c), &info);
    if (status > CASTOR_STATUS_WARNING) return (fmi3Status)status;
    /* a host may leave out what it does not read */
    *nonnull(discreteStatesNeedUpdate, &spare) = info.new_discrete_states_needed != 0;
    *nonnull(terminateSimulation, &spare) = info.terminate_simulation != 0;
    *nonnull(nominalsOfContinuousStatesChanged, &spare) = info.nominals_changed != 0;
    *nonnull(valuesOfContinuousStatesChanged, &spare) = info.values_changed != 0;
    *nonnull(nextEventTimeDefined, &spare) = info.next_event_time_defined != 0;
    if (nextEventTime != NULL) *nextEventTime = info.next_event_time_defined ? info.next_event_time : 0.0;
    return (fmi3Status)status;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c)
{
    REQUIRE(c, "fmi3EnterContinuousTimeMode");
    return (fmi3Status)castor_enter_continuous_time_mode(COMPONENT(c));
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    int enter = 0, terminate = 0;
    (void)noSetFMUStatePriorToCurrentPoint;
    REQUIRE(c, "fmi3CompletedIntegratorStep");
    if (enterEventMode == NULL || terminateSimulation == NULL)
        return refuse(c, "enterEventMode or terminateSimulation is NULL");
    const int status = castor_completed_integrator_step(COMPONENT(c), &enter, &terminate);
    *enterEventMode = enter != 0;
    *terminateSimulation = terminate != 0;
    return (fmi3Status)status;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    REQUIRE(c, "fmi3SetTime");
    return (fmi3Status)castor_set_time(COMPONENT(c), time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    REQUIRE(c, "fmi3SetContinuousStates");
    return (fmi3Status)castor_set_continuous_states(COMPONENT(c), continuousStates, nContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[], size_t nContinuousStates)
{
    REQUIRE(c, "fmi3GetContinuousStateDerivatives");
    return (fmi3Status)castor_get_derivatives(COMPONENT(c), derivatives, nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    REQUIRE(c, "fmi3GetEventIndicators");
    return (fmi3Status)castor_get_event_indicators(COMPONENT(c), eventIndicators, nEventIndicators);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    REQUIRE(c, "fmi3GetContinuousStates");
    return (fmi3Status)castor_get_continuous_states(COMPONENT(c), continuousStates, nContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nContinuousStates)
{
    REQUIRE(c, "fmi3GetNominalsOfContinuousStates");
    return (fmi3Status)castor_get_nominal_states(COMPONENT(c), nominals, nContinuousStates);
}

/* the numbers the model description declares (the same in every phase) */
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators)
{
    REQUIRE(c, "fmi3GetNumberOfEventIndicators");
    if (nEventIndicators == NULL) return refuse(c, "nEventIndicators is NULL");
    *nEventIndicators = CASTOR_N_EVENT_INDICATORS;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates)
{
    REQUIRE(c, "fmi3GetNumberOfContinuousStates");
    if (nContinuousStates == NULL) return refuse(c, "nContinuousStates is NULL");
    *nContinuousStates = CASTOR_N_CONTINUOUS_STATES;
    return fmi3OK;
}
