/* CastorNative3.fmu: the FMI 3.0 API over the castor component (castor_component.h).
 *
 * Glue only, as castor_fmi2.c is for FMI 2.0: this file maps FMI 3.0 calls onto the component,
 * which knows no FMI version, and keeps what FMI 3.0 asks of the binary itself: the instance and
 * its callback, the instantiation token, the interface it was instantiated for, the independent
 * variable `time` (a value reference outside the component's, CASTOR_VR_TIME of castor_guid.h), the
 * FMU states as handles owned by their instance (a freed or foreign handle is refused, never
 * dereferenced), and log messages prefixed with the FMI call they come from. FMI 3.0's logger takes
 * the message as plain text (no format, no varargs), so no escaping is needed; the component never
 * lets outside text reach a format either. The FMU needs no resources: the resource path is not read.
 *
 * The variables keep the FMI 2.0 FMU's value references, units, ranges and start values; their
 * types map fmi2Real -> Float64, fmi2Integer -> Int32, fmi2Boolean -> Boolean (docs/fmu_interface.md,
 * "FMI 3.0"). The other FMI 3.0 types, clocks, configuration mode, event mode in co-simulation,
 * early return and scheduled execution are refused with a message.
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
#if CASTOR_VR_TIME < CASTOR_N_VARIABLES
#error "CASTOR_VR_TIME must lie outside the component's value references"
#endif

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
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    early_log(logMessage, instanceEnvironment, "fmi3InstantiateModelExchange: " CASTOR_MODEL_IDENTIFIER
              " provides co-simulation only");
    return NULL;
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
    return refuse(c, "a co-simulation instance of " CASTOR_MODEL_IDENTIFIER " has no event mode");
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

static size_t time_references(const fmi3ValueReference vr[], size_t n)
{
    size_t k = 0;
    for (size_t i = 0; i < n; ++i) k += vr[i] == CASTOR_VR_TIME;
    return k;
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues)
{
    REQUIRE(c, "fmi3GetFloat64");
    if (!counts_agree(c, nvr, nValues, vr, values)) return fmi3Error;
    const size_t k = time_references(vr, nvr);
    if (k == 0) return (fmi3Status)castor_get_real(COMPONENT(c), vr, nvr, values);
    /* 'time' is the glue's: the others are the component's, gathered in one call */
    const size_t m = nvr - k;
    unsigned *refs = (unsigned *)malloc((m > 0 ? m : 1) * sizeof(unsigned));
    double *x = (double *)malloc((m > 0 ? m : 1) * sizeof(double));
    int status = CASTOR_STATUS_ERROR;
    if (refs == NULL || x == NULL) {
        castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "out of memory for %lu values", (unsigned long)nvr);
    } else {
        for (size_t i = 0, j = 0; i < nvr; ++i)
            if (vr[i] != CASTOR_VR_TIME) refs[j++] = vr[i];
        status = castor_get_real(COMPONENT(c), refs, m, x);
        if (status == CASTOR_STATUS_OK)
            for (size_t i = 0, j = 0; i < nvr; ++i) values[i] = vr[i] == CASTOR_VR_TIME ? model_time(c) : x[j++];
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
    if (time_references(vr, nvr) > 0) {
        castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "variable 'time' (valueReference %u) is the independent "
                   "variable: it cannot be set", (unsigned)CASTOR_VR_TIME);
        return fmi3Error;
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
    if (vr[0] == CASTOR_VR_TIME)
        castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "variable 'time' (valueReference %u) is a Float64, not a %s "
                   "(" CASTOR_MODEL_IDENTIFIER " has no %s variable)", (unsigned)vr[0], type, type);
    else if (vr[0] < CASTOR_N_VARIABLES)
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
    if (INSTANCE(c)->interface != CO_SIMULATION) return refuse(c, "a Model Exchange instance takes no steps");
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
    return refuse(c, "a co-simulation instance of " CASTOR_MODEL_IDENTIFIER " is in step mode from the end of "
                  "initialization (it has no event mode to leave)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    REQUIRE(c, "fmi3GetOutputDerivatives");
    return refuse(c, "not supported by " CASTOR_MODEL_IDENTIFIER " (maxOutputDerivativeOrder=\"0\")");
}

/* ------------------------------------------------------------------ not provided */

static fmi3Status unsupported(fmi3Instance c, const char *call, const char *why)
{
    REQUIRE(c, call);
    return refuse(c, why);
}

#define NO_DERIVATIVES "not supported by " CASTOR_MODEL_IDENTIFIER " (providesDirectionalDerivatives=\"false\")"
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return unsupported(c, "fmi3GetDirectionalDerivative", NO_DERIVATIVES);
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return unsupported(c, "fmi3GetAdjointDerivative", "not supported by " CASTOR_MODEL_IDENTIFIER
                       " (providesAdjointDerivatives=\"false\")");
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

/* ------------------------------------------------------------------ Model Exchange (not provided yet) */

#define NO_MODEL_EXCHANGE "a co-simulation instance has no Model Exchange calls"
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    return unsupported(c, "fmi3UpdateDiscreteStates", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c)
{
    return unsupported(c, "fmi3EnterContinuousTimeMode", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return unsupported(c, "fmi3CompletedIntegratorStep", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    (void)time;
    return unsupported(c, "fmi3SetTime", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return unsupported(c, "fmi3SetContinuousStates", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[], size_t nContinuousStates)
{
    (void)derivatives; (void)nContinuousStates;
    return unsupported(c, "fmi3GetContinuousStateDerivatives", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    (void)eventIndicators; (void)nEventIndicators;
    return unsupported(c, "fmi3GetEventIndicators", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return unsupported(c, "fmi3GetContinuousStates", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nContinuousStates)
{
    (void)nominals; (void)nContinuousStates;
    return unsupported(c, "fmi3GetNominalsOfContinuousStates", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    return unsupported(c, "fmi3GetNumberOfEventIndicators", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    return unsupported(c, "fmi3GetNumberOfContinuousStates", NO_MODEL_EXCHANGE);
}
