/* CastorNative3.fmu's FMI 3.0 glue (castor_fmi3.c) driven by a hostile or careless host, for a build
 * with -fsanitize=address,undefined (tests/test_fmi3_sanitizers.py). The component under it is
 * fuzzed through FMI 2.0 by component_fuzz.c; this driver covers what the FMI 3.0 glue adds:
 *
 *   (a) every value reference (unknown ones, 'time' and UINT32_MAX too) through fmi3Get/SetFloat64,
 *       Int32 and Boolean with bad, edge and in-range values (Boolean bytes other than 0 and 1), in
 *       every state; the types the model has not with 0 and 1 references; nValues != nValueReferences;
 *   (b) every FMI 3.0 function with a NULL instance, and in every state with NULL pointers where a
 *       host may pass them (doStep's outputs, the state handles, sizes), the named illegal sequences,
 *       the refused instantiations;
 *   (c) seeded truncations and bit flips of a real serialized state fed to fmi3DeserializeFMUState;
 *   (d) FMU-state edges: reuse of *FMUState, FreeFMUState's NULL, foreign and freed handles,
 *       serialization into small buffers;
 *   (e) a run with the tyre and freeplay, its state serialized mid-run, deserialized in another
 *       instance and run on there: the same numbers, bit for bit;
 *   (f) Model Exchange: a host's explicit Euler run with freeplay events (indicators' sign changes
 *       handled in event mode), an FMU state saved and restored mid-run, every call in both modes.
 *
 * Every refused call must return fmi3Error (never fmi3Fatal) and a refused set leaves the instance's
 * serialized state byte for byte as it was; every message must name the FMI 3.0 call it comes from
 * ("fmi3...: "). Prints "FAIL ..." lines and a last "summary ..." line; exit 0 when no check failed.
 *
 * It includes castor_fmi3.c (white box: the instance's component). Compile with the component's C
 * files and a castor_guid.h (CASTOR_GUID, CASTOR_MODEL_IDENTIFIER, CASTOR_VR_TIME,
 * CASTOR_VR_FIRST_INDICATOR) on the include path:
 *
 *   cc -std=c99 -g -fsanitize=address,undefined -I GUIDDIR -I CSRC tests/c/fmi3_fuzz.c CSRC/castor_*.c \
 *      CSRC/dop853.c -lm          (castor_fmi2.c and castor_fmi3.c excluded from the list)
 *   ./a.out [--seed N] [--mutations N]
 */
#include "castor_fmi3.c"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static unsigned long n_checks, n_failures, n_calls, n_messages, n_status[5], n_mutations, n_accepted, n_steps, n_events;
static char last_message[2 * CASTOR_MESSAGE_SIZE];

static void failed(int line, const char *format, ...)
{
    va_list args;
    ++n_failures;
    if (n_failures > 60) return;
    fprintf(stdout, "FAIL line %d: ", line);
    va_start(args, format);
    vfprintf(stdout, format, args);
    va_end(args);
    fprintf(stdout, "\n");
    fflush(stdout);
}

#define CHECK(cond, ...) do { ++n_checks; if (!(cond)) failed(__LINE__, __VA_ARGS__); } while (0)

static const char *status_name(fmi3Status s)
{
    static const char *const NAMES[] = {"OK", "Warning", "Discard", "Error", "Fatal"};
    return (unsigned)s <= 4 ? NAMES[s] : "?";
}

/* every call's status passes here: counted; fmi3Fatal or an unknown status is a failure */
static fmi3Status seen(fmi3Status s, int line)
{
    ++n_calls;
    if ((unsigned)s <= 4) ++n_status[s];
    ++n_checks;
    if (s == fmi3Fatal || (unsigned)s > 4) failed(line, "a call returned %s (%d); last message: %s", status_name(s),
                                                 (int)s, last_message);
    return s;
}

#define S(call) seen((call), __LINE__)
#define EXPECT(call, want) do { \
        const fmi3Status got_ = S(call); \
        CHECK(got_ == (want), "%s returned %s, expected %s (last message: %s)", #call, status_name(got_), \
              status_name(want), last_message); \
    } while (0)

static int environment;       /* &environment is every instance's instanceEnvironment */

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    ++n_messages;
    CHECK(env == &environment, "the logger got instanceEnvironment %p, not the instance's", env);
    CHECK(category != NULL && message != NULL, "the logger got a NULL category or message");
    CHECK(status != fmi3Fatal, "a message was logged as fmi3Fatal");
    if (category == NULL || message == NULL) return;
    CHECK(strncmp(message, "fmi3", 4) == 0 && strstr(message, ": ") != NULL,
          "the message does not start with the FMI 3.0 call: %s", message);
    snprintf(last_message, sizeof(last_message), "%s", message);
}

/* ------------------------------------------------------------------ random numbers (seeded) */

static uint64_t rng = 88172645463325252ull;
static uint64_t next_random(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return rng;
}

/* ------------------------------------------------------------------ instances and their states */

/* the component's phases (CASTOR_PHASE_ has the same numbers); the last two are Model Exchange's */
enum { ST_INSTANTIATED, ST_INIT, ST_STEPPING, ST_FAILED, ST_TERMINATED, ST_ERROR, ST_EVENT, ST_CONTINUOUS, N_STATES };
#define STEP 1e-3

static fmi3Instance new_instance(void)
{
    fmi3Instance c = fmi3InstantiateCoSimulation("fuzz", CASTOR_GUID, NULL, fmi3False, fmi3True, fmi3False,
                                                 fmi3False, NULL, 0, &environment, logger, NULL);
    CHECK(c != NULL, "fmi3InstantiateCoSimulation returned NULL");
    if (c == NULL) exit(3);
    return c;
}

static fmi3Instance new_model(void)
{
    fmi3Instance c = fmi3InstantiateModelExchange("fuzz", CASTOR_GUID, NULL, fmi3False, fmi3True, &environment, logger);
    CHECK(c != NULL, "fmi3InstantiateModelExchange returned NULL");
    if (c == NULL) exit(3);
    return c;
}

static fmi3Status set_real(fmi3Instance c, fmi3ValueReference vr, double x) { return fmi3SetFloat64(c, &vr, 1, &x, 1); }

static double now(fmi3Instance c)
{
    fmi3ValueReference vr = CASTOR_VR_TIME;
    fmi3Float64 t = NAN;
    S(fmi3GetFloat64(c, &vr, 1, &t, 1));
    return t;
}

static fmi3Status step(fmi3Instance c, double h)
{
    fmi3Boolean event = fmi3True, terminate = fmi3True, early = fmi3True;
    fmi3Float64 last = NAN;
    const double t = now(c);
    const fmi3Status s = S(fmi3DoStep(c, t, h, fmi3True, &event, &terminate, &early, &last));
    ++n_steps;
    CHECK(!event && !early, "doStep said eventHandlingNeeded or earlyReturn");
    CHECK(terminate == (s == fmi3Discard), "terminateSimulation = %d after %s", terminate, status_name(s));
    if (s == fmi3OK) CHECK(last == t + h, "lastSuccessfulTime %.17g after a step from %.17g over %g", last, t, h);
    return s;
}

static fmi3Instance instance_in(int state)
{
    fmi3Instance c = state >= ST_EVENT ? new_model() : new_instance();
    switch (state) {
    case ST_EVENT:
    case ST_CONTINUOUS:
        S(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0));
        S(fmi3ExitInitializationMode(c));
        if (state == ST_CONTINUOUS) S(fmi3EnterContinuousTimeMode(c));
        break;
    case ST_INSTANTIATED: break;
    case ST_INIT: S(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0)); break;
    case ST_STEPPING:
    case ST_TERMINATED:
        S(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0));
        S(fmi3ExitInitializationMode(c));
        step(c, STEP);
        if (state == ST_TERMINATED) S(fmi3Terminate(c));
        break;
    case ST_FAILED:    /* a steer moment that drives delta out of the model's range within one step */
        S(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0));
        S(fmi3ExitInitializationMode(c));
        S(set_real(c, CASTOR_VR_M_steer, 1e6));
        CHECK(step(c, 0.05) == fmi3Discard, "M_steer = 1e6 did not fail the step");
        break;
    case ST_ERROR:     /* the hinge below the ground: refused at fmi3ExitInitializationMode */
        S(set_real(c, CASTOR_VR_rake, 1.2));
        S(set_real(c, CASTOR_VR_trail, -3.0));
        S(set_real(c, CASTOR_VR_h_arm, 0.1));
        S(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0));
        EXPECT(fmi3ExitInitializationMode(c), fmi3Error);
        break;
    }
    CHECK(castor_phase(COMPONENT(c)) == state, "instance_in(%d) reached phase %d", state, castor_phase(COMPONENT(c)));
    return c;
}

/* the instance's serialized state (malloc'd, *size bytes) */
static unsigned char *snapshot(fmi3Instance c, size_t *size)
{
    fmi3FMUState s = NULL;
    *size = 0;
    if (S(fmi3GetFMUState(c, &s)) != fmi3OK) return NULL;
    S(fmi3SerializedFMUStateSize(c, s, size));
    unsigned char *bytes = (unsigned char *)malloc(*size > 0 ? *size : 1);
    if (bytes != NULL) S(fmi3SerializeFMUState(c, s, bytes, *size));
    S(fmi3FreeFMUState(c, &s));
    return bytes;
}

static int unchanged(fmi3Instance c, const unsigned char *before, size_t size)
{
    size_t n = 0;
    unsigned char *after = snapshot(c, &n);
    const int same = after != NULL && before != NULL && n == size && memcmp(after, before, n) == 0;
    free(after);
    return same;
}

/* ------------------------------------------------------------------ (a) values */

static const double REALS[] = {0.0, 1.0, -1.0, 0.5, 30.0, 1e300, -1e300, 5e-324, NAN, INFINITY, -INFINITY};
static const int INTS[] = {0, 1, 2, -1, 2147483647, -2147483647 - 1};
static const unsigned char BYTES[] = {0, 1, 2, 255};

static void part_a(void)
{
    const fmi3ValueReference extra[] = {CASTOR_VR_END_OF_STATES, CASTOR_VR_END_OF_STATES + 1, CASTOR_VR_TIME,
                                        CASTOR_VR_TIME - 1, CASTOR_VR_FIRST_INDICATOR,
                                        CASTOR_VR_FIRST_INDICATOR + CASTOR_N_EVENT_INDICATORS - 1,
                                        CASTOR_VR_FIRST_INDICATOR + CASTOR_N_EVENT_INDICATORS, UINT32_MAX};
    for (int state = 0; state < N_STATES; ++state) {
        fmi3Instance c = instance_in(state);
        const size_t n_refs = CASTOR_VR_END_OF_STATES + sizeof(extra) / sizeof(extra[0]);
        for (size_t k = 0; k < n_refs; ++k) {
            const fmi3ValueReference vr = k < CASTOR_VR_END_OF_STATES ? (fmi3ValueReference)k
                                                                       : extra[k - CASTOR_VR_END_OF_STATES];
            fmi3Float64 x = NAN;
            fmi3Int32 i = 0;
            fmi3Boolean b = fmi3False;
            const fmi3Status got = S(fmi3GetFloat64(c, &vr, 1, &x, 1));
            S(fmi3GetInt32(c, &vr, 1, &i, 1));
            S(fmi3GetBoolean(c, &vr, 1, &b, 1));
            if (got == fmi3OK) CHECK(!isnan(x) || state == ST_FAILED, "vr %u read NaN with OK", (unsigned)vr);
            CHECK(got != fmi3Discard || state >= ST_EVENT, "a get of vr %u was discarded", (unsigned)vr);
            for (size_t j = 0; j < sizeof(REALS) / sizeof(REALS[0]) + sizeof(BYTES); ++j) {
                size_t size = 0;
                unsigned char *before = snapshot(c, &size);
                fmi3Status status;
                if (j < sizeof(REALS) / sizeof(REALS[0])) {
                    status = S(fmi3SetFloat64(c, &vr, 1, &REALS[j], 1));
                } else {
                    fmi3Boolean value;
                    memcpy(&value, &BYTES[j - sizeof(REALS) / sizeof(REALS[0])], 1);   /* a host's byte */
                    status = S(fmi3SetBoolean(c, &vr, 1, &value, 1));
                }
                if (status == fmi3Error)
                    CHECK(unchanged(c, before, size), "a refused set (case %lu) of vr %u changed the state",
                          (unsigned long)j, (unsigned)vr);
                free(before);
            }
            for (size_t j = 0; j < sizeof(INTS) / sizeof(INTS[0]); ++j)
                S(fmi3SetInt32(c, &vr, 1, &INTS[j], 1));
        }
        /* many values in one call, with 'time' among them, on and beyond the glue's local buffers */
        fmi3ValueReference refs[100];
        fmi3Float64 xs[100];
        fmi3Boolean bs[100];
        for (size_t k = 0; k < 100; ++k)
            refs[k] = k % 7 == 3 ? CASTOR_VR_TIME : k % 11 == 5 ? CASTOR_VR_FIRST_INDICATOR + (fmi3ValueReference)(k % 8)
                      : (fmi3ValueReference)(k % CASTOR_VR_END_OF_STATES);
        S(fmi3GetFloat64(c, refs, 100, xs, 100));
        S(fmi3GetBoolean(c, refs, 100, bs, 100));
        const fmi3ValueReference booleans[20] = {CASTOR_VR_rigid_lateral, CASTOR_VR_rigid_lateral};
        fmi3Boolean values[20] = {fmi3True, fmi3False};
        S(fmi3GetBoolean(c, booleans, 2, values, 2));
        /* counts and NULLs */
        const fmi3ValueReference one = 0;
        EXPECT(fmi3GetFloat64(c, &one, 1, xs, 2), fmi3Error);
        EXPECT(fmi3SetFloat64(c, &one, 1, xs, 0), fmi3Error);
        EXPECT(fmi3GetFloat64(c, NULL, 1, xs, 1), fmi3Error);
        EXPECT(fmi3GetFloat64(c, &one, 1, NULL, 1), fmi3Error);
        EXPECT(fmi3SetInt32(c, NULL, 3, NULL, 3), fmi3Error);
        EXPECT(fmi3GetBoolean(c, &one, 1, NULL, 1), fmi3Error);
        EXPECT(fmi3GetFloat64(c, NULL, 0, NULL, 0), fmi3OK);
        EXPECT(fmi3SetBoolean(c, NULL, 0, NULL, 0), state <= ST_FAILED || state >= ST_EVENT ? fmi3OK : fmi3Error);   /* the phases' rule */
        /* the types the model has not: 0 references are OK, 1 is an error naming it */
        fmi3Float32 f32 = 0;
        fmi3Int8 i8 = 0;
        fmi3UInt64 u64 = 0;
        fmi3String text = "x";
        size_t sizes[1] = {1};
        fmi3Binary binary = (fmi3Binary)"x";
        fmi3Clock clock = fmi3False;
        for (size_t k = 0; k < 5; ++k) {
            const fmi3ValueReference vr = k == 0 ? 0u : k == 1 ? (fmi3ValueReference)CASTOR_VR_TIME : k == 2 ? UINT32_MAX
                                          : k == 3 ? (fmi3ValueReference)CASTOR_VR_FIRST_INDICATOR + 2u
                                          : (fmi3ValueReference)CASTOR_VR_FIRST_STATE;
            EXPECT(fmi3GetFloat32(c, &vr, 1, &f32, 1), fmi3Error);
            EXPECT(fmi3SetInt8(c, &vr, 1, &i8, 1), fmi3Error);
            EXPECT(fmi3GetUInt64(c, &vr, 1, &u64, 1), fmi3Error);
            EXPECT(fmi3SetString(c, &vr, 1, &text, 1), fmi3Error);
            EXPECT(fmi3GetBinary(c, &vr, 1, sizes, &binary, 1), fmi3Error);
            EXPECT(fmi3SetClock(c, &vr, 1, &clock), fmi3Error);
        }
        EXPECT(fmi3GetString(c, NULL, 0, NULL, 0), fmi3OK);
        EXPECT(fmi3SetUInt16(c, NULL, 1, NULL, 1), fmi3Error);
        fmi3FreeInstance(c);
    }
}

/* ------------------------------------------------------------------ (b) calls in every state */

static void every_call(fmi3Instance c)
{
    fmi3Boolean a = 0, b = 0, d = 0, e = 0, f = 0;
    fmi3Float64 x[4] = {0}, t = 0;
    size_t n = 0;
    fmi3ValueReference vr[2] = {0, 1};
    fmi3Int32 orders[2] = {1, 1};
    fmi3IntervalQualifier q[2];
    fmi3UInt64 u[2];
    fmi3DependencyKind kinds[2];
    S(fmi3SetDebugLogging(c, fmi3True, 0, NULL));
    const int me = INSTANCE(c)->interface == MODEL_EXCHANGE;
    double xs[CASTOR_N_CONTINUOUS_STATES] = {0}, zs[CASTOR_N_EVENT_INDICATORS];
    /* Model Exchange's calls: errors in a co-simulation instance; in a Model Exchange one as its phase says */
#define ME_CALL(call) do { if (me) S(call); else EXPECT(call, fmi3Error); } while (0)
    ME_CALL(fmi3EnterEventMode(c));
    ME_CALL(fmi3UpdateDiscreteStates(c, &a, &b, &d, &e, &f, &t));
    ME_CALL(fmi3UpdateDiscreteStates(c, NULL, NULL, NULL, NULL, NULL, NULL));
    ME_CALL(fmi3SetTime(c, 0.5));
    ME_CALL(fmi3SetTime(c, NAN));
    S(fmi3GetContinuousStates(c, xs, CASTOR_N_CONTINUOUS_STATES));      /* a terminated co-simulation's too */
    S(fmi3GetContinuousStateDerivatives(c, xs, CASTOR_N_CONTINUOUS_STATES));
    S(fmi3GetEventIndicators(c, zs, CASTOR_N_EVENT_INDICATORS));
    ME_CALL(fmi3EnterContinuousTimeMode(c));
    xs[0] = NAN;
    ME_CALL(fmi3SetContinuousStates(c, xs, CASTOR_N_CONTINUOUS_STATES));
    ME_CALL(fmi3CompletedIntegratorStep(c, fmi3True, &a, &b));
    EXPECT(fmi3CompletedIntegratorStep(c, fmi3True, NULL, &b), fmi3Error);
    EXPECT(fmi3EnterStepMode(c), fmi3Error);
    EXPECT(fmi3EnterConfigurationMode(c), fmi3Error);
    EXPECT(fmi3ExitConfigurationMode(c), fmi3Error);
    EXPECT(fmi3EvaluateDiscreteStates(c), fmi3Error);
    EXPECT(fmi3SetContinuousStates(c, x, 4), fmi3Error);               /* the wrong counts and NULLs */
    EXPECT(fmi3GetContinuousStateDerivatives(c, x, 4), fmi3Error);
    EXPECT(fmi3GetEventIndicators(c, x, 4), fmi3Error);
    EXPECT(fmi3GetContinuousStates(c, NULL, CASTOR_N_CONTINUOUS_STATES), fmi3Error);
    EXPECT(fmi3GetNominalsOfContinuousStates(c, x, 4), fmi3Error);
    EXPECT(fmi3GetNominalsOfContinuousStates(c, xs, CASTOR_N_CONTINUOUS_STATES), fmi3OK);
    EXPECT(fmi3GetNumberOfEventIndicators(c, &n), fmi3OK);
    CHECK(n == CASTOR_N_EVENT_INDICATORS, "%lu event indicators", (unsigned long)n);
    EXPECT(fmi3GetNumberOfContinuousStates(c, NULL), fmi3Error);
    EXPECT(fmi3GetOutputDerivatives(c, vr, 2, orders, x, 2), fmi3Error);
    EXPECT(fmi3GetDirectionalDerivative(c, vr, 2, vr, 2, x, 2, x + 2, 2), fmi3Error);
    EXPECT(fmi3GetAdjointDerivative(c, vr, 2, vr, 2, x, 2, x + 2, 2), fmi3Error);
    EXPECT(fmi3GetNumberOfVariableDependencies(c, 0, &n), fmi3Error);
    EXPECT(fmi3GetVariableDependencies(c, 0, &n, vr, &n, kinds, 1), fmi3Error);
    EXPECT(fmi3GetIntervalDecimal(c, vr, 1, x, q), fmi3Error);
    EXPECT(fmi3GetIntervalFraction(c, vr, 1, u, u, q), fmi3Error);
    EXPECT(fmi3GetShiftDecimal(c, vr, 1, x), fmi3Error);
    EXPECT(fmi3GetShiftFraction(c, vr, 1, u, u), fmi3Error);
    EXPECT(fmi3SetIntervalDecimal(c, vr, 1, x), fmi3Error);
    EXPECT(fmi3SetIntervalFraction(c, vr, 1, u, u), fmi3Error);
    EXPECT(fmi3SetShiftDecimal(c, vr, 1, x), fmi3Error);
    EXPECT(fmi3SetShiftFraction(c, vr, 1, u, u), fmi3Error);
    EXPECT(fmi3ActivateModelPartition(c, 0, 0.0), fmi3Error);
    EXPECT(fmi3DoStep(c, 0.0, STEP, fmi3True, NULL, &b, &d, &t), fmi3Error);
    EXPECT(fmi3DoStep(c, 0.0, STEP, fmi3True, &a, &b, &d, NULL), fmi3Error);
    EXPECT(fmi3GetFMUState(c, NULL), fmi3Error);
    EXPECT(fmi3SetFMUState(c, NULL), fmi3Error);
    EXPECT(fmi3FreeFMUState(c, NULL), fmi3Error);
    EXPECT(fmi3SerializedFMUStateSize(c, NULL, &n), fmi3Error);
    EXPECT(fmi3SerializeFMUState(c, NULL, NULL, 0), fmi3Error);
    EXPECT(fmi3DeserializeFMUState(c, NULL, 0, NULL), fmi3Error);
    fmi3FMUState none = NULL;
    EXPECT(fmi3DeserializeFMUState(c, NULL, 0, &none), fmi3Error);
    EXPECT(fmi3DeserializeFMUState(c, (const fmi3Byte *)"CASTOR", 6, &none), fmi3Error);
    CHECK(none == NULL, "a refused deserialization gave a handle");
    /* the life cycle's calls, whatever the state: a refusal is an error, never a crash */
    S(fmi3EnterInitializationMode(c, fmi3True, 1e-300, NAN, fmi3True, -INFINITY));
    S(fmi3EnterInitializationMode(c, fmi3True, 1e-6, 0.0, fmi3True, 1.0));
    S(fmi3ExitInitializationMode(c));
    S(fmi3DoStep(c, 0.0, -1.0, fmi3True, &a, &b, &d, &t));
    S(fmi3DoStep(c, NAN, STEP, fmi3True, &a, &b, &d, &t));
    S(fmi3DoStep(c, 0.0, 2.0, fmi3True, &a, &b, &d, &t));          /* past the stop time of 1 s, if set */
    S(fmi3Terminate(c));
    S(fmi3Terminate(c));
    EXPECT(fmi3Reset(c), fmi3OK);
    CHECK(castor_phase(COMPONENT(c)) == CASTOR_PHASE_INSTANTIATED, "fmi3Reset did not return to instantiated");
}

static void part_b(void)
{
    /* a NULL instance, everywhere */
    fmi3Float64 x = 0;
    fmi3ValueReference vr = 0;
    fmi3FMUState s = NULL;
    size_t n = 0;
    EXPECT(fmi3SetDebugLogging(NULL, fmi3True, 0, NULL), fmi3Error);
    EXPECT(fmi3EnterInitializationMode(NULL, fmi3False, 0, 0, fmi3False, 0), fmi3Error);
    EXPECT(fmi3ExitInitializationMode(NULL), fmi3Error);
    EXPECT(fmi3Terminate(NULL), fmi3Error);
    EXPECT(fmi3Reset(NULL), fmi3Error);
    EXPECT(fmi3GetFloat64(NULL, &vr, 1, &x, 1), fmi3Error);
    EXPECT(fmi3SetFloat64(NULL, &vr, 1, &x, 1), fmi3Error);
    EXPECT(fmi3GetInt8(NULL, &vr, 1, NULL, 1), fmi3Error);
    EXPECT(fmi3GetFMUState(NULL, &s), fmi3Error);
    EXPECT(fmi3SerializedFMUStateSize(NULL, s, &n), fmi3Error);
    EXPECT(fmi3DoStep(NULL, 0, STEP, fmi3True, NULL, NULL, NULL, NULL), fmi3Error);
    EXPECT(fmi3SetTime(NULL, 0), fmi3Error);
    EXPECT(fmi3GetDirectionalDerivative(NULL, NULL, 0, NULL, 0, NULL, 0, NULL, 0), fmi3Error);
    fmi3FreeInstance(NULL);
    CHECK(strcmp(fmi3GetVersion(), "3.0") == 0, "fmi3GetVersion is %s", fmi3GetVersion());
    /* refused instantiations: NULL, and no instance */
    CHECK(fmi3InstantiateCoSimulation(NULL, CASTOR_GUID, NULL, 0, 0, 0, 0, NULL, 0, &environment, logger, NULL) == NULL,
          "a NULL instanceName was instantiated");
    CHECK(fmi3InstantiateCoSimulation("x", NULL, NULL, 0, 0, 0, 0, NULL, 0, &environment, NULL, NULL) == NULL,
          "a NULL token was instantiated");
    CHECK(fmi3InstantiateCoSimulation("x", "{wrong}", NULL, 0, 0, 0, 0, NULL, 0, &environment, logger, NULL) == NULL,
          "a wrong token was instantiated");
    CHECK(fmi3InstantiateCoSimulation("x", CASTOR_GUID, NULL, 0, 0, fmi3True, 0, NULL, 0, &environment, logger,
                                      NULL) == NULL, "eventModeUsed was instantiated");
    CHECK(fmi3InstantiateModelExchange("x", "{wrong}", NULL, 0, 0, &environment, logger) == NULL,
          "Model Exchange was instantiated with a wrong token");
    CHECK(fmi3InstantiateModelExchange(NULL, CASTOR_GUID, NULL, 0, 0, &environment, logger) == NULL,
          "Model Exchange was instantiated without a name");
    CHECK(fmi3InstantiateScheduledExecution("x", CASTOR_GUID, NULL, 0, 0, &environment, logger, NULL, NULL,
                                            NULL) == NULL, "scheduled execution was instantiated");
    /* a host's texts with directives go in as data */
    fmi3Instance odd = fmi3InstantiateCoSimulation("%s%n%x", CASTOR_GUID, "%s%s%s%n", 0, fmi3True, 0, 0, NULL, 0,
                                                   &environment, logger, NULL);
    CHECK(odd != NULL && strstr(last_message, "'%s%n%x'") != NULL, "the instance name did not arrive as text: %s",
          last_message);
    fmi3FreeInstance(odd);
    for (int state = 0; state < N_STATES; ++state) {
        fmi3Instance c = instance_in(state);
        every_call(c);
        fmi3FreeInstance(c);
    }
}

/* ------------------------------------------------------------------ (c) corrupted states, (d) handle edges */

static void part_c(unsigned long mutations)
{
    fmi3Instance c = instance_in(ST_STEPPING);
    for (int k = 0; k < 50; ++k) step(c, STEP);
    size_t size = 0;
    unsigned char *blob = snapshot(c, &size);
    unsigned char *copy = (unsigned char *)malloc(size);
    if (blob == NULL || copy == NULL) exit(3);
    for (unsigned long m = 0; m < mutations; ++m) {
        memcpy(copy, blob, size);
        size_t used = size;
        switch (next_random() % 3) {
        case 0: used = (size_t)(next_random() % size); break;                          /* truncated */
        case 1: copy[next_random() % size] ^= (unsigned char)(1u << (next_random() % 8)); break;   /* a bit */
        default:                                                                         /* a byte */
            copy[next_random() % size] = (unsigned char)next_random();
        }
        fmi3FMUState s = NULL;
        const fmi3Status got = S(fmi3DeserializeFMUState(c, copy, used, &s));
        ++n_mutations;
        CHECK(got == fmi3OK || got == fmi3Error, "deserialization returned %s", status_name(got));
        CHECK((got == fmi3OK) == (s != NULL), "deserialization's status and handle disagree");
        if (s != NULL) {        /* a flip the checks cannot see (a value within its range): it runs */
            ++n_accepted;
            if (S(fmi3SetFMUState(c, s)) == fmi3OK) step(c, STEP);
            S(fmi3FreeFMUState(c, &s));
            fmi3FMUState original = NULL;
            S(fmi3DeserializeFMUState(c, blob, size, &original));
            S(fmi3SetFMUState(c, original));
            S(fmi3FreeFMUState(c, &original));
        }
    }
    CHECK(unchanged(c, blob, size), "the instance is not back at its state after the mutations");
    free(copy);
    free(blob);
    fmi3FreeInstance(c);
}

static void part_d(void)
{
    fmi3Instance c = instance_in(ST_STEPPING), other = instance_in(ST_STEPPING);
    fmi3FMUState s = NULL, foreign = NULL, reused;
    size_t n = 0;
    unsigned char small[8], *big;
    EXPECT(fmi3GetFMUState(c, &s), fmi3OK);
    reused = s;
    step(c, STEP);
    EXPECT(fmi3GetFMUState(c, &s), fmi3OK);
    CHECK(s == reused, "GetFMUState on a handle of this instance made another one");
    EXPECT(fmi3GetFMUState(other, &foreign), fmi3OK);
    EXPECT(fmi3SetFMUState(c, foreign), fmi3Error);
    EXPECT(fmi3GetFMUState(c, &foreign), fmi3Error);
    EXPECT(fmi3SerializedFMUStateSize(c, foreign, &n), fmi3Error);
    EXPECT(fmi3FreeFMUState(c, &foreign), fmi3Error);
    EXPECT(fmi3SerializedFMUStateSize(c, s, NULL), fmi3Error);
    EXPECT(fmi3SerializedFMUStateSize(c, s, &n), fmi3OK);
    EXPECT(fmi3SerializeFMUState(c, s, small, sizeof(small)), fmi3Error);
    EXPECT(fmi3SerializeFMUState(c, s, NULL, n), fmi3Error);
    big = (unsigned char *)malloc(n + 16);
    if (big == NULL) exit(3);
    memset(big, 0xA5, n + 16);
    EXPECT(fmi3SerializeFMUState(c, s, big, n + 16), fmi3OK);
    for (size_t k = n; k < n + 16; ++k) CHECK(big[k] == 0xA5, "serialization wrote past the state's size");
    EXPECT(fmi3DeserializeFMUState(c, big, n, &s), fmi3OK);         /* into the existing handle */
    CHECK(s == reused, "deserializing into a handle of this instance made another one");
    EXPECT(fmi3DeserializeFMUState(c, big, n, &foreign), fmi3Error); /* into another instance's handle */
    free(big);
    fmi3FMUState none = NULL;
    EXPECT(fmi3FreeFMUState(c, &none), fmi3OK);
    EXPECT(fmi3FreeFMUState(c, &s), fmi3OK);
    CHECK(s == NULL, "FreeFMUState left the handle");
    s = reused;                                                       /* a freed handle */
    EXPECT(fmi3SetFMUState(c, s), fmi3Error);
    EXPECT(fmi3FreeFMUState(c, &s), fmi3Error);
    fmi3FreeInstance(other);        /* frees foreign with it */
    EXPECT(fmi3GetFMUState(c, &none), fmi3OK);
    fmi3FreeInstance(c);            /* a live state freed with its instance: no leak */
}

/* ------------------------------------------------------------------ (e) a run moved between instances */

static void trace(fmi3Instance c, int n, double *out)
{
    const fmi3ValueReference refs[2] = {CASTOR_VR_delta, CASTOR_VR_F_lat};
    for (int k = 0; k < n; ++k) {
        step(c, STEP);
        S(fmi3GetFloat64(c, refs, 2, out + 2 * k, 2));
    }
}

static void part_e(void)
{
    enum { N = 1000 };
    static double first[2 * N], second[2 * N];
    fmi3Instance a = new_instance(), b = new_instance();
    const fmi3ValueReference tyre = CASTOR_VR_tyre;
    const fmi3Int32 elastic = CASTOR_TYRE_ELASTIC;
    S(fmi3SetInt32(a, &tyre, 1, &elastic, 1));
    S(set_real(a, CASTOR_VR_freeplay, 0.004));
    S(set_real(a, CASTOR_VR_delta_dot_0, 2.0));
    EXPECT(fmi3EnterInitializationMode(a, fmi3True, 1e-8, 0.0, fmi3True, 2.5), fmi3OK);
    EXPECT(fmi3ExitInitializationMode(a), fmi3OK);
    trace(a, N, first);
    size_t size = 0;
    unsigned char *blob = snapshot(a, &size);
    trace(a, N, first);
    EXPECT(fmi3EnterInitializationMode(b, fmi3False, 0.0, 0.0, fmi3False, 0.0), fmi3OK);
    EXPECT(fmi3ExitInitializationMode(b), fmi3OK);
    fmi3FMUState s = NULL;
    EXPECT(fmi3DeserializeFMUState(b, blob, size, &s), fmi3OK);
    EXPECT(fmi3SetFMUState(b, s), fmi3OK);
    CHECK(fabs(now(b) - 1.0) < 1e-12, "the restored instance is at t = %.17g, not 1 s", now(b));
    trace(b, N, second);
    CHECK(memcmp(first, second, sizeof(first)) == 0, "the run moved to another instance went another way");
    /* derivatives at a point: directional, adjoint (w . J v = J^T w . v), the outputs' rates */
    const fmi3ValueReference unknowns[3] = {CASTOR_VR_delta, CASTOR_VR_F_A_y, CASTOR_VR_F_lat},
                             knowns[2] = {CASTOR_VR_v, CASTOR_VR_M_steer};
    const fmi3Float64 v[2] = {0.3, -1.0}, w[3] = {1.0, 0.01, -0.02};
    const fmi3Int32 orders[3] = {1, 1, 1};
    fmi3Float64 jv[3], jtw[2], rates[3];
    EXPECT(fmi3GetDirectionalDerivative(b, unknowns, 3, knowns, 2, v, 2, jv, 3), fmi3OK);
    EXPECT(fmi3GetAdjointDerivative(b, unknowns, 3, knowns, 2, w, 3, jtw, 2), fmi3OK);
    const double left = w[0] * jv[0] + w[1] * jv[1] + w[2] * jv[2], right = jtw[0] * v[0] + jtw[1] * v[1];
    CHECK(fabs(left - right) <= 1e-6 * (fabs(left) + fabs(right) + 1e-12), "w.Jv = %.17g, J^T w.v = %.17g", left, right);
    EXPECT(fmi3GetOutputDerivatives(b, unknowns, 3, orders, rates, 3), fmi3OK);
    EXPECT(fmi3GetOutputDerivatives(b, unknowns, 3, orders, rates, 2), fmi3Error);
    EXPECT(fmi3GetDirectionalDerivative(b, unknowns, 3, knowns, 2, v, 1, jv, 3), fmi3Error);
    EXPECT(fmi3GetAdjointDerivative(b, unknowns, 3, knowns, 2, NULL, 3, jtw, 2), fmi3Error);
    EXPECT(fmi3GetAdjointDerivative(b, unknowns, 3, NULL, 2, w, 3, jtw, 2), fmi3Error);
    EXPECT(fmi3GetAdjointDerivative(b, unknowns, 3, knowns, 0, w, 3, NULL, 0), fmi3OK);
    const fmi3ValueReference glue[1] = {CASTOR_VR_FIRST_INDICATOR};
    EXPECT(fmi3GetDirectionalDerivative(b, glue, 1, knowns, 1, v, 1, jv, 1), fmi3Error);
    free(blob);
    fmi3FreeInstance(a);
    fmi3FreeInstance(b);        /* with its live state s */
}

/* a host's explicit Euler over Model Exchange, with the event iteration at each indicator's sign change;
 * returns the number of events */
static int euler(fmi3Instance c, int n_steps, double h, double *trace)
{
    double x[CASTOR_N_CONTINUOUS_STATES], dx[CASTOR_N_CONTINUOUS_STATES], z[CASTOR_N_EVENT_INDICATORS],
        before[CASTOR_N_EVENT_INDICATORS];
    const fmi3ValueReference delta = CASTOR_VR_delta;
    int events = 0;
    S(fmi3GetEventIndicators(c, before, CASTOR_N_EVENT_INDICATORS));
    for (int k = 0; k < n_steps; ++k) {
        fmi3Boolean enter = fmi3False, terminate = fmi3False;
        if (S(fmi3GetContinuousStates(c, x, CASTOR_N_CONTINUOUS_STATES)) != fmi3OK
            || S(fmi3GetContinuousStateDerivatives(c, dx, CASTOR_N_CONTINUOUS_STATES)) != fmi3OK)
            return -1;
        for (int i = 0; i < CASTOR_N_CONTINUOUS_STATES; ++i) x[i] += h * dx[i];
        S(fmi3SetTime(c, now(c) + h));
        S(fmi3SetContinuousStates(c, x, CASTOR_N_CONTINUOUS_STATES));
        S(fmi3CompletedIntegratorStep(c, fmi3True, &enter, &terminate));
        CHECK(!enter && !terminate, "completedIntegratorStep asked for an event or the end");
        S(fmi3GetEventIndicators(c, z, CASTOR_N_EVENT_INDICATORS));
        int crossed = 0;
        for (int i = 0; i < CASTOR_N_EVENT_INDICATORS; ++i) crossed |= (z[i] > 0) != (before[i] > 0);
        if (crossed) {
            fmi3Boolean again = fmi3True, stop, nominals, values, defined;
            fmi3Float64 next;
            ++events;
            ++n_events;
            EXPECT(fmi3EnterEventMode(c), fmi3OK);
            for (int iteration = 0; again && iteration < 10; ++iteration)
                EXPECT(fmi3UpdateDiscreteStates(c, &again, &stop, &nominals, &values, &defined, &next), fmi3OK);
            CHECK(!again, "the event iteration did not end");
            EXPECT(fmi3EnterContinuousTimeMode(c), fmi3OK);
        }
        memcpy(before, z, sizeof(z));
        if (trace != NULL) S(fmi3GetFloat64(c, &delta, 1, &trace[k], 1));
    }
    return events;
}

static void part_f(void)
{
    enum { N = 400 };
    static double first[N], second[N];
    for (int state = ST_EVENT; state <= ST_CONTINUOUS; ++state) {
        fmi3Instance c = instance_in(state);
        every_call(c);
        fmi3FreeInstance(c);
    }
    /* freeplay in the steer spring, and a steer rate that crosses the band's edges */
    fmi3Instance c = new_model();
    S(set_real(c, CASTOR_VR_K_steer, 2000.0));
    S(set_real(c, CASTOR_VR_freeplay, 0.01));
    S(set_real(c, CASTOR_VR_delta_dot_0, 1.0));
    EXPECT(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0), fmi3OK);
    EXPECT(fmi3ExitInitializationMode(c), fmi3OK);
    fmi3Boolean again, stop, nominals, values, defined;
    fmi3Float64 next;
    EXPECT(fmi3UpdateDiscreteStates(c, &again, &stop, &nominals, &values, &defined, &next), fmi3OK);
    EXPECT(fmi3EnterContinuousTimeMode(c), fmi3OK);
    EXPECT(fmi3EnterStepMode(c), fmi3Error);        /* named as Model Exchange's refusal, not co-simulation's */
    CHECK(strstr(last_message, "illegal in an instance of Model Exchange") != NULL, "fmi3EnterStepMode on an "
          "instance of Model Exchange: %s", last_message);
    CHECK(euler(c, N, 1e-4, NULL) > 0, "no freeplay event in the first run");
    size_t size = 0;
    unsigned char *blob = snapshot(c, &size);
    const int events = euler(c, N, 1e-4, first);
    fmi3FMUState s = NULL;
    EXPECT(fmi3DeserializeFMUState(c, blob, size, &s), fmi3OK);
    EXPECT(fmi3SetFMUState(c, s), fmi3OK);
    CHECK(euler(c, N, 1e-4, second) == events, "the restored run met other events");
    CHECK(memcmp(first, second, sizeof(first)) == 0, "the restored Model Exchange run went another way");
    {   /* the state derivatives' derivatives with respect to the states and an input */
        const fmi3ValueReference unknowns[2] = {CASTOR_VR_FIRST_DERIVATIVE + CASTOR_X_delta_dot,
                                                CASTOR_VR_FIRST_DERIVATIVE + CASTOR_X_y_tyre},
                                 knowns[3] = {CASTOR_VR_FIRST_STATE + CASTOR_X_delta, CASTOR_VR_FIRST_STATE + CASTOR_X_psi,
                                              CASTOR_VR_M_steer};
        const fmi3Float64 seed[3] = {1.0, 0.5, 2.0};
        fmi3Float64 out[3];
        EXPECT(fmi3GetDirectionalDerivative(c, unknowns, 2, knowns, 3, seed, 3, out, 2), fmi3OK);
        EXPECT(fmi3GetAdjointDerivative(c, unknowns, 2, knowns, 3, seed, 2, out, 3), fmi3OK);
    }
    /* an input set in continuous-time mode, then one in event mode (an impulse: the states jump) */
    S(set_real(c, CASTOR_VR_v, 30.0));
    CHECK(euler(c, 10, 1e-4, NULL) >= 0, "the run after an input change failed");
    EXPECT(fmi3EnterEventMode(c), fmi3OK);
    S(set_real(c, CASTOR_VR_v, 20.0));
    EXPECT(fmi3UpdateDiscreteStates(c, &again, &stop, &nominals, &values, &defined, &next), fmi3OK);
    CHECK(values, "a speed jump in event mode did not change the states' values");
    EXPECT(fmi3EnterContinuousTimeMode(c), fmi3OK);
    EXPECT(fmi3Terminate(c), fmi3OK);
    free(blob);
    fmi3FreeInstance(c);
}

int main(int argc, char **argv)
{
    unsigned long mutations = 500;
    for (int i = 1; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--seed") == 0) rng ^= strtoull(argv[i + 1], NULL, 10) * 0x9E3779B97F4A7C15ull;
        else if (strcmp(argv[i], "--mutations") == 0) mutations = strtoul(argv[i + 1], NULL, 10);
    }
    part_a();
    part_b();
    part_c(mutations);
    part_d();
    part_e();
    part_f();
    printf("summary checks=%lu failures=%lu calls=%lu messages=%lu ok=%lu error=%lu discard=%lu fatal=%lu "
           "mutations=%lu accepted=%lu steps=%lu events=%lu\n", n_checks, n_failures, n_calls, n_messages,
           n_status[fmi3OK], n_status[fmi3Error], n_status[fmi3Discard], n_status[fmi3Fatal], n_mutations, n_accepted,
           n_steps, n_events);
    return n_failures == 0 ? 0 : 1;
}
