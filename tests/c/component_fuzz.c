/* CastorNative.fmu's C layer driven through its FMI 2.0 API by a hostile or careless host,
 * for a build with -fsanitize=address,undefined (tests/test_sanitizers.py):
 *
 *   (a) every value reference (and unknown ones) with bad, edge and in-range values of every
 *       type, in every state; in-range extremes of each parameter and input run a few steps;
 *   (b) every call in every state of the FMI state machine, NULL components, NULL pointers and
 *       arrays where a host may pass them, nvr = 0, the named illegal sequences;
 *   (c) seeded corruptions of real serialized states (truncations, bit flips, re-signed
 *       structural and value mutations, splices) fed to fmi2DeSerializeFMUstate, to
 *       fmi2SetFMUstate through a handle whose bytes were overwritten, and to the restore routine;
 *   (d) FMU-state edges: reuse of *FMUstate, FreeFMUstate's NULL, foreign and freed handles,
 *       serialization into small and large buffers with guard bytes;
 *   (e) long runs with the tyre, friction, freeplay, the elastic support and moving inputs,
 *       with states saved, serialized and restored in other instances mid-run;
 *   (f) Model Exchange: its calls in every phase, NULL and wrongly sized arrays, non-finite states,
 *       a host's integration (Runge-Kutta) through state events and an input jump with the event
 *       iteration, its FMU states saved, serialized and restored, refused by a co-simulation instance.
 *
 * Every refused call must return fmi2Error (never fmi2Fatal) and leave the instance as it was
 * (its serialized state byte for byte); no call may return fmi2Fatal; every log message must be
 * one whose '%' are all doubled, so that a host that formats it (FMI 2.0 loggers take varargs)
 * prints it verbatim. Prints "FAIL ..." lines and a last "summary ..." line; exit 0 when no
 * check failed.
 *
 * It includes castor_fmi2.c (white box: the instance's list of live states, its component).
 * Compile with the other C files of csrc/ and a castor_guid.h on the include path:
 *
 *   cc -std=c99 -g -fsanitize=address,undefined -fno-sanitize-recover=all -I GUIDDIR -I CSRC \
 *      tests/c/component_fuzz.c CSRC/castor_{model,sim,component,state,layout}.c CSRC/dop853.c -lm
 *   ./a.out [--seed N] [--mutations N] [--parts abcdef] [--slow 1]
 */
#include "castor_fmi2.c"

#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* ------------------------------------------------------------------ checks and counters */

static unsigned long n_checks, n_failures, n_calls, n_messages, n_escaped, n_status[6];
static unsigned long n_mutations, n_accepted, n_refused, n_runs_after_accept, n_steps;
static int slow;           /* --slow: longer runs of the in-range extremes, a step of 1e300 s */
static char last_message[4 * CASTOR_MESSAGE_SIZE];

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

static const char *STATUS_NAME[] = {"OK", "Warning", "Discard", "Error", "Fatal", "Pending"};

static const char *status_name(fmi2Status s) { return (unsigned)s <= 5 ? STATUS_NAME[s] : "?"; }

/* every FMI call's status passes here: counted, and fmi2Fatal is a failure wherever it comes */
static fmi2Status seen(fmi2Status s, int line)
{
    ++n_calls;
    if ((unsigned)s <= 5) ++n_status[s];
    ++n_checks;
    if (s == fmi2Fatal || (unsigned)s > 4) failed(line, "a call returned %s (%d); last message: %s", status_name(s),
                                                 (int)s, last_message);
    return s;
}

#define S(call) seen((call), __LINE__)
#define EXPECT_STATUS(call, want, ...) do { \
        const fmi2Status got_ = S(call); \
        CHECK(got_ == (want), "%s returned %s, expected %s (%s)", #call, status_name(got_), \
              status_name(want), __VA_ARGS__); \
    } while (0)

/* ------------------------------------------------------------------ the host's logger */

static const char *const CATEGORIES[] = {"logAll", "logStatusWarning", "logStatusDiscard", "logStatusError",
                                         "logStatusFatal"};
static int expected_env;        /* &expected_env is the componentEnvironment given to every instance */

/* A host's logger: it formats the message with its varargs, as FMI 2.0 hosts do. It first checks
 * that the message cannot inject a directive (every '%' doubled), then formats it and compares
 * the result with the message unescaped. */
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    char unescaped[4 * CASTOR_MESSAGE_SIZE], formatted[4 * CASTOR_MESSAGE_SIZE];
    size_t j = 0;
    int safe = 1;
    ++n_messages;
    CHECK(env == &expected_env, "the logger got componentEnvironment %p, not the instance's", env);
    CHECK(name != NULL, "the logger got a NULL instance name");
    CHECK(category != NULL, "the logger got a NULL category");
    CHECK(message != NULL, "the logger got a NULL message");
    CHECK(status != fmi2Fatal, "a message was logged as fmi2Fatal: %s", message ? message : "(null)");
    if (category != NULL) {
        int known = 0;
        for (size_t k = 0; k < sizeof(CATEGORIES) / sizeof(CATEGORIES[0]); ++k)
            known |= strcmp(category, CATEGORIES[k]) == 0;
        CHECK(known, "unknown log category '%s'", category);
        if ((unsigned)status <= 4)
            CHECK(strcmp(category, CATEGORIES[status]) == 0, "status %s logged in category '%s'",
                  status_name(status), category);
    }
    if (message == NULL) return;
    for (size_t i = 0; message[i] != '\0'; ++i) {
        if (message[i] == '%') {
            if (message[i + 1] != '%') {
                safe = 0;
                break;
            }
            ++i;
            ++n_escaped;
        }
        if (j + 1 < sizeof(unescaped)) unescaped[j++] = message[i];
    }
    unescaped[j] = '\0';
    snprintf(last_message, sizeof(last_message), "%s", safe ? unescaped : "(unsafe message)");
    CHECK(safe, "a log message holds an unescaped '%%' directive: the host would interpret it");
    if (!safe) return;
    va_list args;
    va_start(args, message);
    vsnprintf(formatted, sizeof(formatted), message, args);   /* what a host prints: safe, checked above */
    va_end(args);
    CHECK(strcmp(formatted, unescaped) == 0, "the message formatted by the host differs from its text");
}

static const fmi2CallbackFunctions CALLBACKS = {logger, calloc, free, NULL, &expected_env};

/* ------------------------------------------------------------------ random numbers (seeded) */

static uint64_t rng_state = 1;

static uint64_t next_random(void)
{
    uint64_t z = (rng_state += 0x9E3779B97F4A7C15ull);      /* splitmix64 */
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static size_t below(size_t n) { return n == 0 ? 0 : (size_t)(next_random() % n); }

/* ------------------------------------------------------------------ instances and their states */

enum { ST_INSTANTIATED, ST_INIT, ST_STEPPING, ST_FAILED, ST_TERMINATED, ST_ERROR, N_STATES };
static const char *const STATE_LABEL[] = {"instantiated", "initialization mode", "stepping", "step failed",
                                          "terminated", "error"};
static const int FMI_STATE_OF[] = {CASTOR_PHASE_INSTANTIATED, CASTOR_PHASE_INITIALIZATION, CASTOR_PHASE_STEPPING,
                                   CASTOR_PHASE_STEP_FAILED, CASTOR_PHASE_TERMINATED, CASTOR_PHASE_ERROR};

#define STEP 1e-3

static fmi2Component new_instance(const char *name)
{
    fmi2Component c = fmi2Instantiate(name, fmi2CoSimulation, CASTOR_GUID, "file:///nonexistent/resources",
                                      &CALLBACKS, fmi2False, fmi2False);
    CHECK(c != NULL, "fmi2Instantiate(%s) returned NULL", name);
    if (c == NULL) exit(3);
    return c;
}

static double now(fmi2Component c)
{
    fmi2Real t = NAN;
    S(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &t));
    return t;
}

static fmi2Status set_real(fmi2Component c, fmi2ValueReference vr, double x) { return fmi2SetReal(c, &vr, 1, &x); }

static double get_real(fmi2Component c, fmi2ValueReference vr)
{
    fmi2Real x = NAN;
    S(fmi2GetReal(c, &vr, 1, &x));
    return x;
}

static fmi2Status initialize(fmi2Component c)
{
    fmi2Status s = S(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    if (s >= fmi2Error) return s;
    s = S(fmi2EnterInitializationMode(c));
    if (s >= fmi2Error) return s;
    return S(fmi2ExitInitializationMode(c));
}

static fmi2Status steps(fmi2Component c, int n, double h)
{
    fmi2Status worst = fmi2OK;
    for (int i = 0; i < n; ++i) {
        const fmi2Status s = S(fmi2DoStep(c, now(c), h, fmi2True));
        ++n_steps;
        if (s > worst) worst = s;
        if (s >= fmi2Discard) break;
    }
    return worst;
}

/* an instance in one of the FMI states */
static fmi2Component instance_in(int state, const char *name)
{
    fmi2Component c = new_instance(name);
    switch (state) {
    case ST_INSTANTIATED: break;
    case ST_INIT:
        S(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        S(fmi2EnterInitializationMode(c));
        break;
    case ST_STEPPING:
        initialize(c);
        steps(c, 1, STEP);
        break;
    case ST_FAILED:    /* a steer moment that drives delta out of the model's range within one step */
        initialize(c);
        S(set_real(c, CASTOR_VR_M_steer, 1e6));
        CHECK(S(fmi2DoStep(c, 0.0, 0.05, fmi2True)) == fmi2Discard, "M_steer = 1e6 did not fail the step");
        break;
    case ST_TERMINATED:
        initialize(c);
        steps(c, 1, STEP);
        S(fmi2Terminate(c));
        break;
    case ST_ERROR:     /* a geometry with the hinge below the ground: refused at fmi2ExitInitializationMode */
        S(set_real(c, CASTOR_VR_rake, 1.2));
        S(set_real(c, CASTOR_VR_trail, -3.0));
        S(set_real(c, CASTOR_VR_h_arm, 0.1));
        CHECK(initialize(c) == fmi2Error, "the buried hinge was not refused at fmi2ExitInitializationMode");
        break;
    }
    CHECK(castor_phase(COMPONENT(c)) == FMI_STATE_OF[state], "could not bring an instance into state %s "
          "(it is in %d)", STATE_LABEL[state], castor_phase(COMPONENT(c)));
    return c;
}

static size_t live_states(fmi2Component c)
{
    size_t n = 0;
    for (const fmu_state *s = ((instance *)c)->states; s != NULL; s = s->next) ++n;
    return n;
}

/* the instance's serialized state (malloc'ed, *size bytes): what a refused call must not change */
static unsigned char *snapshot(fmi2Component c, size_t *size)
{
    fmi2FMUstate s = NULL;
    unsigned char *bytes = NULL;
    *size = 0;
    if (S(fmi2GetFMUstate(c, &s)) != fmi2OK) return NULL;
    S(fmi2SerializedFMUstateSize(c, s, size));
    bytes = (unsigned char *)malloc(*size);
    if (bytes == NULL || S(fmi2SerializeFMUstate(c, s, (fmi2Byte *)bytes, *size)) != fmi2OK) {
        free(bytes);
        bytes = NULL;
    }
    S(fmi2FreeFMUstate(c, &s));
    return bytes;
}

static int same_snapshot(fmi2Component c, const unsigned char *before, size_t size)
{
    size_t after_size;
    unsigned char *after = snapshot(c, &after_size);
    const int same = after != NULL && before != NULL && after_size == size && memcmp(after, before, size) == 0;
    free(after);
    return same;
}

static int all_outputs_finite(fmi2Component c, fmi2Status *status)
{
    fmi2ValueReference vr[CASTOR_N_VARIABLES];
    fmi2Real x[CASTOR_N_VARIABLES];
    size_t n = 0;
    for (int i = 0; i < CASTOR_N_VARIABLES; ++i)
        if (CASTOR_VARIABLES[i].causality == CASTOR_OUTPUT && CASTOR_VARIABLES[i].kind == CASTOR_REAL)
            vr[n++] = (fmi2ValueReference)i;
    *status = S(fmi2GetReal(c, vr, n, x));
    if (*status != fmi2OK) return 1;
    for (size_t i = 0; i < n; ++i)
        if (!isfinite(x[i])) return 0;
    return 1;
}

/* ------------------------------------------------------------------ (a) values */

/* the catalogue's range, written here again (not the component's check) */
static int in_range(const castor_variable *v, double x)
{
    if (!isfinite(x)) return 0;
    if (v->has_low && !(x >= v->low)) return 0;          /* ranges are inclusive */
    if (v->has_high && !(x <= v->high)) return 0;
    if (v->kind == CASTOR_INTEGER && x != floor(x)) return 0;
    return 1;
}

static int settable(const castor_variable *v, int state)
{
    if (state == ST_TERMINATED || state == ST_ERROR) return 0;
    if (v->causality == CASTOR_INPUT) return 1;
    if (v->causality == CASTOR_PARAMETER) return state == ST_INSTANTIATED || state == ST_INIT;
    return 0;
}

static const double SPECIAL[] = {NAN, INFINITY, -INFINITY, 1e300, -1e300, DBL_MAX, -DBL_MAX, DBL_MIN, -DBL_MIN,
                                 4.9406564584124654e-324, -0.0, 0.0, 1.0, -1.0, 0.5, 2.0, 1e15, -1e15, 1e-300,
                                 3.0, 150.0, 1e7};
static const int SPECIAL_INT[] = {INT_MIN, INT_MIN + 1, -2, -1, 0, 1, 2, 3, 255, 256, INT_MAX};

static int edge_values(const castor_variable *v, double *x)
{
    int n = 0;
    for (size_t i = 0; i < sizeof(SPECIAL) / sizeof(SPECIAL[0]); ++i) x[n++] = SPECIAL[i];
    x[n++] = v->start;
    if (v->has_low) {
        x[n++] = v->low;
        x[n++] = nextafter(v->low, -INFINITY);
        x[n++] = nextafter(v->low, INFINITY);
    }
    if (v->has_high) {
        x[n++] = v->high;
        x[n++] = nextafter(v->high, INFINITY);
        x[n++] = nextafter(v->high, -INFINITY);
    }
    return n;
}

/* past the catalogue's variables come Model Exchange's states and derivatives (declared in both interfaces) */
static const fmi2ValueReference UNKNOWN_VR[] = {CASTOR_VR_END_OF_STATES, CASTOR_VR_END_OF_STATES + 1, 1000,
                                                0x7FFFFFFFu, 0xFFFFFFFEu, 0xFFFFFFFFu};

static void part_a_values(void)
{
    for (int state = 0; state < N_STATES; ++state) {
        fmi2Component c = instance_in(state, "values");
        size_t size;
        unsigned char *before = snapshot(c, &size);
        const size_t n_vr = CASTOR_N_VARIABLES + sizeof(UNKNOWN_VR) / sizeof(UNKNOWN_VR[0]);
        for (size_t k = 0; k < n_vr; ++k) {
            const fmi2ValueReference vr = k < CASTOR_N_VARIABLES ? (fmi2ValueReference)k
                                                                 : UNKNOWN_VR[k - CASTOR_N_VARIABLES];
            const castor_variable *v = vr < CASTOR_N_VARIABLES ? &CASTOR_VARIABLES[vr] : NULL;
            double x[64];
            const int nx = v != NULL ? edge_values(v, x) : (int)(sizeof(SPECIAL) / sizeof(SPECIAL[0]));
            if (v == NULL) memcpy(x, SPECIAL, sizeof(SPECIAL));
            /* Real */
            for (int i = 0; i < nx; ++i) {
                const int ok = v != NULL && v->kind == CASTOR_REAL && settable(v, state) && in_range(v, x[i]);
                double old = NAN;
                if (ok) old = get_real(c, vr);
                const fmi2Status s = S(fmi2SetReal(c, &vr, 1, &x[i]));
                CHECK(s == (ok ? fmi2OK : fmi2Error), "fmi2SetReal(vr %u = %.17g) in state %s returned %s",
                      (unsigned)vr, x[i], STATE_LABEL[state], status_name(s));
                if (ok && s == fmi2OK) {
                    const double back = get_real(c, vr);
                    CHECK(memcmp(&back, &x[i], sizeof(double)) == 0, "vr %u set to %.17g reads back %.17g",
                          (unsigned)vr, x[i], back);
                    S(set_real(c, vr, old));
                    free(before);               /* 'changed' and 'inputs_set' are part of the state */
                    before = snapshot(c, &size);
                }
                if (s != fmi2OK) CHECK(same_snapshot(c, before, size), "a refused fmi2SetReal(vr %u = %.17g) in "
                                       "state %s changed the instance", (unsigned)vr, x[i], STATE_LABEL[state]);
            }
            /* Integer and Boolean */
            for (int kind = CASTOR_INTEGER; kind <= CASTOR_BOOLEAN; ++kind)
                for (size_t i = 0; i < sizeof(SPECIAL_INT) / sizeof(SPECIAL_INT[0]); ++i) {
                    const int value = SPECIAL_INT[i];
                    const int ok = v != NULL && v->kind == kind && settable(v, state)
                                   && (kind == CASTOR_BOOLEAN || in_range(v, (double)value));
                    int old = 0, back = -7;
                    if (ok) S(kind == CASTOR_INTEGER ? fmi2GetInteger(c, &vr, 1, &old) : fmi2GetBoolean(c, &vr, 1, &old));
                    const fmi2Status s = S(kind == CASTOR_INTEGER ? fmi2SetInteger(c, &vr, 1, &value)
                                                                  : fmi2SetBoolean(c, &vr, 1, &value));
                    CHECK(s == (ok ? fmi2OK : fmi2Error), "fmi2Set%s(vr %u = %d) in state %s returned %s",
                          kind == CASTOR_INTEGER ? "Integer" : "Boolean", (unsigned)vr, value, STATE_LABEL[state],
                          status_name(s));
                    if (ok && s == fmi2OK) {
                        S(kind == CASTOR_INTEGER ? fmi2GetInteger(c, &vr, 1, &back) : fmi2GetBoolean(c, &vr, 1, &back));
                        CHECK(back == (kind == CASTOR_BOOLEAN ? value != 0 : value), "vr %u set to %d reads back %d",
                              (unsigned)vr, value, back);
                        S(kind == CASTOR_INTEGER ? fmi2SetInteger(c, &vr, 1, &old) : fmi2SetBoolean(c, &vr, 1, &old));
                        free(before);
                        before = snapshot(c, &size);
                    }
                    if (s != fmi2OK) CHECK(same_snapshot(c, before, size), "a refused fmi2Set(vr %u = %d) changed "
                                           "the instance", (unsigned)vr, value);
                }
            /* reading: the wrong type or an unknown reference is refused */
            for (int kind = CASTOR_REAL; kind <= CASTOR_BOOLEAN; ++kind) {
                double xr = 0.0;
                int xi = 0;
                const fmi2Status s = S(kind == CASTOR_REAL ? fmi2GetReal(c, &vr, 1, &xr)
                                       : kind == CASTOR_INTEGER ? fmi2GetInteger(c, &vr, 1, &xi)
                                                                : fmi2GetBoolean(c, &vr, 1, &xi));
                if (v == NULL || v->kind != kind)
                    CHECK(s == fmi2Error, "fmi2Get of vr %u as kind %d returned %s", (unsigned)vr, kind,
                          status_name(s));
                else if (v->causality != CASTOR_OUTPUT || state != ST_ERROR)
                    CHECK(s == fmi2OK, "fmi2Get of vr %u (%s) in state %s returned %s", (unsigned)vr, v->name,
                          STATE_LABEL[state], status_name(s));
            }
            free(before);       /* reading outputs applies inputs set since the last step (inputs_set) */
            before = snapshot(c, &size);
        }
        /* all values are checked before any is set: a refused call changes nothing */
        {
            const fmi2ValueReference in_pair[] = {CASTOR_VR_v, CASTOR_VR_F_load};
            const fmi2ValueReference par_pair[] = {CASTOR_VR_m_arm, CASTOR_VR_sigma};
            const fmi2ValueReference with_unknown[] = {CASTOR_VR_v, 1000};
            const fmi2ValueReference with_output[] = {CASTOR_VR_v, CASTOR_VR_delta};
            const double bad_second[] = {30.0, NAN}, bad_par[] = {20.0, -1.0}, fine[] = {30.0, 1.0};
            EXPECT_STATUS(fmi2SetReal(c, in_pair, 2, bad_second), fmi2Error, "v = 30, F_load = nan");
            EXPECT_STATUS(fmi2SetReal(c, par_pair, 2, bad_par), fmi2Error, "m_arm = 20, sigma = -1");
            EXPECT_STATUS(fmi2SetReal(c, with_unknown, 2, fine), fmi2Error, "v = 30, vr 1000");
            EXPECT_STATUS(fmi2SetReal(c, with_output, 2, fine), fmi2Error, "v = 30, delta = 1");
            CHECK(same_snapshot(c, before, size), "a refused two-value fmi2SetReal changed the instance (%s)",
                  STATE_LABEL[state]);
        }
        free(before);
        fmi2FreeInstance(c);
    }
}

/* in-range extremes of each parameter (before initialization) and each input (while stepping) run:
 * refusals are fmi2Error with a reason, divergence is fmi2Discard, nothing is fatal, OK outputs
 * are finite */
static void part_a_extremes(void)
{
    for (int i = 0; i < CASTOR_N_VARIABLES; ++i) {
        const castor_variable *v = &CASTOR_VARIABLES[i];
        if (v->causality != CASTOR_PARAMETER && v->causality != CASTOR_INPUT) continue;
        double x[6];
        int n = 0;
        if (v->has_low) x[n++] = v->low;
        if (v->has_high) x[n++] = v->high;
        if (v->has_low && v->has_high) x[n++] = 0.5 * (v->low + v->high);
        /* stiff extremes (M_friction = 1e6: eigenvalues near -4e8 1/s) spend the integrator's step
         * budget in one step of 1 ms; the default run takes steps of 0.1 ms */
        const int n_steps_run = slow ? 5 : 3;
        const double h = slow ? STEP : 1e-4;
        for (int k = 0; k < n; ++k) {
            fmi2Component c = new_instance("extreme");
            fmi2ValueReference vr = (fmi2ValueReference)i;
            const int value = v->kind == CASTOR_REAL ? 0 : (int)x[k];
            fmi2Status s;
            if (v->causality == CASTOR_PARAMETER) {
                s = S(v->kind == CASTOR_REAL ? fmi2SetReal(c, &vr, 1, &x[k])
                      : v->kind == CASTOR_INTEGER ? fmi2SetInteger(c, &vr, 1, &value) : fmi2SetBoolean(c, &vr, 1, &value));
                CHECK(s == fmi2OK, "in-range %s = %.17g refused", v->name, x[k]);
                s = initialize(c);
                CHECK(s <= fmi2Warning || (s == fmi2Error && (strstr(last_message, "parameter '") != NULL
                                                              || strstr(last_message, "singular") != NULL)),
                      "%s = %.17g: initialization returned %s: %s", v->name, x[k], status_name(s), last_message);
                if (s <= fmi2Warning) s = steps(c, n_steps_run, h);
            } else {
                initialize(c);
                steps(c, 2, STEP);
                s = S(fmi2SetReal(c, &vr, 1, &x[k]));
                CHECK(s == fmi2OK, "in-range input %s = %.17g refused", v->name, x[k]);
                s = steps(c, n_steps_run, h);
                CHECK(s != fmi2Error || strstr(last_message, "singular") != NULL, "input %s = %.17g: a step returned "
                      "fmi2Error: %s", v->name, x[k], last_message);
            }
            fmi2Status g;
            const int finite = all_outputs_finite(c, &g);
            CHECK(finite, "%s = %.17g: fmi2GetReal returned OK with non-finite outputs", v->name, x[k]);
            if (s < fmi2Error && castor_phase(COMPONENT(c)) == CASTOR_PHASE_STEPPING) S(fmi2Terminate(c));
            fmi2FreeInstance(c);
        }
    }
}

/* ------------------------------------------------------------------ (b) calls in every state */

enum {
    C_SETUP, C_ENTER, C_EXIT, C_DOSTEP, C_TERMINATE, C_RESET, C_SET_PARAMETER, C_SET_INPUT, C_GET_OUTPUT,
    C_GET_PARAMETER, C_GET_STATE, C_SET_STATE, C_STATE_SIZE, C_CANCEL, C_INPUT_DERIVATIVES,
    C_OUTPUT_DERIVATIVES, C_DIRECTIONAL, C_STATUS, C_REAL_STATUS, C_BOOLEAN_STATUS, C_INTEGER_STATUS,
    C_STRING_STATUS, C_DEBUG_LOGGING, C_SET_STRING, C_GET_STRING, C_SET_INTEGER, C_SET_BOOLEAN, C_GET_INTEGER,
    C_GET_BOOLEAN_OUTPUT, C_STEP_WRONG_TIME, C_STEP_NAN, C_STEP_NEGATIVE, C_STEP_ZERO, C_STEP_INFINITE,
    C_STEP_TINY, C_SETUP_NAN_START, C_SETUP_INF_START, C_SETUP_NAN_STOP, C_SETUP_STOP_BEFORE_START,
    C_SETUP_NAN_TOLERANCE, C_SETUP_NEGATIVE_TOLERANCE, C_SETUP_LARGE_TOLERANCE, N_CALLS
};
static const char *const CALL_LABEL[] = {
    "SetupExperiment", "EnterInitializationMode", "ExitInitializationMode", "DoStep", "Terminate", "Reset",
    "SetReal(parameter)", "SetReal(input)", "GetReal(output)", "GetReal(parameter)", "GetFMUstate",
    "SetFMUstate", "SerializedFMUstateSize", "CancelStep", "SetRealInputDerivatives", "GetRealOutputDerivatives",
    "GetDirectionalDerivative", "GetStatus(DoStepStatus)", "GetRealStatus(LastSuccessfulTime)",
    "GetBooleanStatus(Terminated)", "GetIntegerStatus", "GetStringStatus", "SetDebugLogging", "SetString",
    "GetString", "SetInteger(tyre)", "SetBoolean(rigid_camber)", "GetInteger(tyre)", "GetBoolean(contact_ok)",
    "DoStep(wrong time)", "DoStep(nan)", "DoStep(-1 ms)", "DoStep(0)", "DoStep(inf)", "DoStep(1e-300)",
    "SetupExperiment(nan start)", "SetupExperiment(inf start)", "SetupExperiment(nan stop)",
    "SetupExperiment(stop before start)", "SetupExperiment(nan tolerance)", "SetupExperiment(tolerance -1e-6)",
    "SetupExperiment(tolerance 1)"};

/* the status each call must return in each state: the FMU's state machine (its messages say
 * "allowed in"); status queries of kinds the FMU does not provide return fmi2Discard (FMI 2.0) */
static fmi2Status expected_status(int call, int state)
{
    const int in = state == ST_INSTANTIATED, init = state == ST_INIT, stepping = state == ST_STEPPING;
    const int before_init = in || init, ended = state == ST_TERMINATED || state == ST_ERROR;
    switch (call) {
    case C_SETUP: case C_ENTER: return in ? fmi2OK : fmi2Error;
    case C_EXIT: return init ? fmi2OK : fmi2Error;
    case C_DOSTEP: return stepping ? fmi2OK : fmi2Error;
    case C_TERMINATE: return stepping || state == ST_FAILED ? fmi2OK : fmi2Error;
    case C_RESET: case C_GET_PARAMETER: case C_GET_STATE: case C_SET_STATE: case C_STATE_SIZE: case C_STATUS:
    case C_REAL_STATUS: case C_BOOLEAN_STATUS: case C_DEBUG_LOGGING: case C_GET_INTEGER:
        return fmi2OK;
    case C_SET_PARAMETER: case C_SET_INTEGER: case C_SET_BOOLEAN: return before_init ? fmi2OK : fmi2Error;
    case C_SET_INPUT: return ended ? fmi2Error : fmi2OK;
    case C_GET_OUTPUT: case C_GET_BOOLEAN_OUTPUT: return state == ST_ERROR ? fmi2Error : fmi2OK;
    case C_INTEGER_STATUS: case C_STRING_STATUS: return fmi2Discard;
    case C_OUTPUT_DERIVATIVES: case C_DIRECTIONAL:      /* castor_derivatives.c */
        return init || stepping || state == ST_TERMINATED ? fmi2OK : fmi2Error;
    default: return fmi2Error;   /* unsupported functions, strings, bad step or start arguments */
    }
}

static fmi2Status make_call(fmi2Component c, int call, fmi2FMUstate own)
{
    fmi2ValueReference vr;
    fmi2Real x = 0.0, dx = 0.0;
    fmi2Integer i = 0, order = 1;
    fmi2Boolean b = 0;
    fmi2Status status = fmi2OK;
    fmi2String text = "x";
    const fmi2ValueReference delta = CASTOR_VR_delta, v_in = CASTOR_VR_v;
    const double t = now(c);
    switch (call) {
    case C_SETUP: return fmi2SetupExperiment(c, fmi2True, 1e-6, 0.0, fmi2True, 1.0);
    case C_ENTER: return fmi2EnterInitializationMode(c);
    case C_EXIT: return fmi2ExitInitializationMode(c);
    case C_DOSTEP: return fmi2DoStep(c, t, STEP, fmi2True);
    case C_TERMINATE: return fmi2Terminate(c);
    case C_RESET: return fmi2Reset(c);
    case C_SET_PARAMETER: return set_real(c, CASTOR_VR_sigma, 25.0);
    case C_SET_INPUT: return set_real(c, CASTOR_VR_v, 35.0);
    case C_GET_OUTPUT: return fmi2GetReal(c, &delta, 1, &x);
    case C_GET_PARAMETER: vr = CASTOR_VR_sigma; return fmi2GetReal(c, &vr, 1, &x);
    case C_GET_STATE: {
        fmi2FMUstate s = NULL;
        status = fmi2GetFMUstate(c, &s);
        if (s != NULL) fmi2FreeFMUstate(c, &s);
        return status;
    }
    case C_SET_STATE: return fmi2SetFMUstate(c, own);
    case C_STATE_SIZE: {
        size_t size = 0;
        return fmi2SerializedFMUstateSize(c, own, &size);
    }
    case C_CANCEL: return fmi2CancelStep(c);
    case C_INPUT_DERIVATIVES: return fmi2SetRealInputDerivatives(c, &v_in, 1, &order, &dx);
    case C_OUTPUT_DERIVATIVES: return fmi2GetRealOutputDerivatives(c, &delta, 1, &order, &dx);
    case C_DIRECTIONAL: return fmi2GetDirectionalDerivative(c, &delta, 1, &v_in, 1, &x, &dx);
    case C_STATUS: return fmi2GetStatus(c, fmi2DoStepStatus, &status);
    case C_REAL_STATUS: return fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &x);
    case C_BOOLEAN_STATUS: return fmi2GetBooleanStatus(c, fmi2Terminated, &b);
    case C_INTEGER_STATUS: return fmi2GetIntegerStatus(c, fmi2DoStepStatus, &i);
    case C_STRING_STATUS: return fmi2GetStringStatus(c, fmi2PendingStatus, &text);
    case C_DEBUG_LOGGING: return fmi2SetDebugLogging(c, fmi2True, 0, NULL);
    case C_SET_STRING: vr = 0; return fmi2SetString(c, &vr, 1, &text);
    case C_GET_STRING: vr = 0; return fmi2GetString(c, &vr, 1, &text);
    case C_SET_INTEGER: vr = CASTOR_VR_tyre; i = 1; return fmi2SetInteger(c, &vr, 1, &i);
    case C_SET_BOOLEAN: vr = CASTOR_VR_rigid_camber; b = 0; return fmi2SetBoolean(c, &vr, 1, &b);
    case C_GET_INTEGER: vr = CASTOR_VR_tyre; return fmi2GetInteger(c, &vr, 1, &i);
    case C_GET_BOOLEAN_OUTPUT: vr = CASTOR_VR_contact_ok; return fmi2GetBoolean(c, &vr, 1, &b);
    case C_STEP_WRONG_TIME: return fmi2DoStep(c, t + 1e-6, STEP, fmi2True);
    case C_STEP_NAN: return fmi2DoStep(c, t, NAN, fmi2True);
    case C_STEP_NEGATIVE: return fmi2DoStep(c, t, -STEP, fmi2True);
    case C_STEP_ZERO: return fmi2DoStep(c, t, 0.0, fmi2True);
    case C_STEP_INFINITE: return fmi2DoStep(c, t, INFINITY, fmi2True);
    case C_STEP_TINY: return fmi2DoStep(c, t, 1e-300, fmi2True);
    case C_SETUP_NAN_START: return fmi2SetupExperiment(c, fmi2False, 0.0, NAN, fmi2False, 0.0);
    case C_SETUP_INF_START: return fmi2SetupExperiment(c, fmi2False, 0.0, INFINITY, fmi2False, 0.0);
    case C_SETUP_NAN_STOP: return fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, NAN);
    case C_SETUP_STOP_BEFORE_START: return fmi2SetupExperiment(c, fmi2False, 0.0, 1.0, fmi2True, 0.5);
    case C_SETUP_NAN_TOLERANCE: return fmi2SetupExperiment(c, fmi2True, NAN, 0.0, fmi2False, 0.0);
    case C_SETUP_NEGATIVE_TOLERANCE: return fmi2SetupExperiment(c, fmi2True, -1e-6, 0.0, fmi2False, 0.0);
    case C_SETUP_LARGE_TOLERANCE: return fmi2SetupExperiment(c, fmi2True, 1.0, 0.0, fmi2False, 0.0);
    }
    return fmi2Fatal;
}

static void part_b_matrix(void)
{
    for (int state = 0; state < N_STATES; ++state)
        for (int call = 0; call < N_CALLS; ++call) {
            fmi2Component c = instance_in(state, "matrix");
            fmi2FMUstate own = NULL;
            S(fmi2GetFMUstate(c, &own));
            size_t size;
            unsigned char *before = snapshot(c, &size);
            const fmi2Status want = expected_status(call, state);
            const fmi2Status got = S(make_call(c, call, own));
            CHECK(got == want, "%s in state %s returned %s, expected %s (%s)", CALL_LABEL[call], STATE_LABEL[state],
                  status_name(got), status_name(want), last_message);
            if (got == fmi2Error || got == fmi2Discard)
                CHECK(same_snapshot(c, before, size), "the refused %s in state %s changed the instance",
                      CALL_LABEL[call], STATE_LABEL[state]);
            free(before);
            /* whatever happened, the instance frees cleanly with its states */
            fmi2FreeInstance(c);
        }
}

/* every function with a NULL component: fmi2Error, never a dereference */
static void part_b_null_component(void)
{
    fmi2ValueReference vr = 0;
    fmi2Real x = 0.0;
    fmi2Integer i = 0;
    fmi2Boolean b = 0;
    fmi2String text = NULL;
    fmi2Status status;
    fmi2FMUstate s = NULL;
    size_t size = 0;
    fmi2Byte bytes[64] = {0};
    EXPECT_STATUS(fmi2SetDebugLogging(NULL, 1, 0, NULL), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2SetupExperiment(NULL, 0, 0.0, 0.0, 0, 0.0), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2EnterInitializationMode(NULL), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2ExitInitializationMode(NULL), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2Terminate(NULL), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2Reset(NULL), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2GetReal(NULL, &vr, 1, &x), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2GetInteger(NULL, &vr, 1, &i), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2GetBoolean(NULL, &vr, 1, &b), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2GetString(NULL, &vr, 1, &text), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2SetReal(NULL, &vr, 1, &x), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2SetInteger(NULL, &vr, 1, &i), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2SetBoolean(NULL, &vr, 1, &b), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2SetString(NULL, &vr, 1, &text), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2GetFMUstate(NULL, &s), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2SetFMUstate(NULL, s), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2FreeFMUstate(NULL, &s), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2SerializedFMUstateSize(NULL, s, &size), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2SerializeFMUstate(NULL, s, bytes, sizeof(bytes)), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2DeSerializeFMUstate(NULL, bytes, sizeof(bytes), &s), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2GetDirectionalDerivative(NULL, &vr, 1, &vr, 1, &x, &x), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2SetRealInputDerivatives(NULL, &vr, 1, &i, &x), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2GetRealOutputDerivatives(NULL, &vr, 1, &i, &x), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2DoStep(NULL, 0.0, STEP, 1), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2CancelStep(NULL), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2GetStatus(NULL, fmi2DoStepStatus, &status), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2GetRealStatus(NULL, fmi2LastSuccessfulTime, &x), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2GetIntegerStatus(NULL, fmi2DoStepStatus, &i), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2GetBooleanStatus(NULL, fmi2Terminated, &b), fmi2Error, "NULL component");
    EXPECT_STATUS(fmi2GetStringStatus(NULL, fmi2PendingStatus, &text), fmi2Error, "NULL component");
    fmi2FreeInstance(NULL);
    CHECK(s == NULL, "a call with a NULL component wrote a state handle");
}

/* fmi2Instantiate's arguments, and NULL pointers and arrays where a host may pass them */
static void part_b_null_arguments(void)
{
    fmi2CallbackFunctions no_logger = {NULL, calloc, free, NULL, NULL};
    CHECK(fmi2Instantiate("a", fmi2CoSimulation, CASTOR_GUID, NULL, NULL, 0, 0) == NULL, "NULL callbacks accepted");
    CHECK(fmi2Instantiate(NULL, fmi2CoSimulation, CASTOR_GUID, NULL, &CALLBACKS, 0, 0) == NULL, "NULL name accepted");
    fmi2Component me = fmi2Instantiate("a", fmi2ModelExchange, CASTOR_GUID, NULL, &CALLBACKS, 0, 0);
    CHECK(me != NULL, "fmi2ModelExchange refused");     /* both interfaces, part f */
    fmi2FreeInstance(me);
    CHECK(fmi2Instantiate("a", (fmi2Type)7, CASTOR_GUID, NULL, &CALLBACKS, 0, 0) == NULL, "fmuType 7 accepted");
    CHECK(fmi2Instantiate("a", fmi2CoSimulation, NULL, NULL, &CALLBACKS, 0, 0) == NULL, "NULL GUID accepted");
    CHECK(fmi2Instantiate("a", fmi2CoSimulation, "{00000000-0000-0000-0000-000000000000}", NULL, &CALLBACKS, 0, 0)
          == NULL, "a foreign GUID accepted");
    CHECK(fmi2Instantiate("a", fmi2CoSimulation, "", NULL, &CALLBACKS, 0, 0) == NULL, "an empty GUID accepted");
    {   /* no logger, a '%'-laden name, an empty name, any resource location: instances that run */
        const char *names[] = {"x_%n%s%n%s_%x%x%x", "", "\xff\xfe", "%%%"};
        const char *locations[] = {NULL, "", "file:///a%20b/%25n/resources", "file:/x", "%n%s"};
        for (size_t k = 0; k < sizeof(names) / sizeof(names[0]); ++k) {
            fmi2Component c = fmi2Instantiate(names[k], fmi2CoSimulation, CASTOR_GUID, locations[k % 5],
                                              k == 0 ? &no_logger : &CALLBACKS, fmi2True, fmi2True);
            CHECK(c != NULL, "instance name #%u refused", (unsigned)k);
            if (c == NULL) continue;
            CHECK(initialize(c) == fmi2OK, "instance #%u did not initialize", (unsigned)k);
            EXPECT_STATUS(fmi2DoStep(c, 0.0, STEP, 1), fmi2OK, "a step with debug logging on");
            EXPECT_STATUS(fmi2SetDebugLogging(c, fmi2False, 3, NULL), fmi2OK, "categories NULL, nCategories 3");
            fmi2FreeInstance(c);
        }
    }
    fmi2Component c = instance_in(ST_STEPPING, "nulls");
    size_t size;
    unsigned char *before = snapshot(c, &size);
    const fmi2ValueReference vr = CASTOR_VR_delta;
    fmi2Real x = 0.0;
    fmi2Integer i = 0;
    fmi2Boolean b = 0;
    fmi2String text = NULL;
    fmi2FMUstate s = NULL;
    /* nvr = 0 with NULL arrays: nothing to do, OK */
    EXPECT_STATUS(fmi2GetReal(c, NULL, 0, NULL), fmi2OK, "nvr = 0");
    EXPECT_STATUS(fmi2GetInteger(c, NULL, 0, NULL), fmi2OK, "nvr = 0");
    EXPECT_STATUS(fmi2GetBoolean(c, NULL, 0, NULL), fmi2OK, "nvr = 0");
    EXPECT_STATUS(fmi2GetString(c, NULL, 0, NULL), fmi2OK, "nvr = 0");
    EXPECT_STATUS(fmi2SetReal(c, NULL, 0, NULL), fmi2OK, "nvr = 0");
    EXPECT_STATUS(fmi2SetInteger(c, NULL, 0, NULL), fmi2OK, "nvr = 0");
    EXPECT_STATUS(fmi2SetBoolean(c, NULL, 0, NULL), fmi2OK, "nvr = 0");
    EXPECT_STATUS(fmi2SetString(c, NULL, 0, NULL), fmi2OK, "nvr = 0");
    /* nvr > 0 with a NULL array: refused */
    EXPECT_STATUS(fmi2GetReal(c, NULL, 1, &x), fmi2Error, "NULL vr");
    EXPECT_STATUS(fmi2GetReal(c, &vr, 1, NULL), fmi2Error, "NULL value");
    EXPECT_STATUS(fmi2GetInteger(c, NULL, 1, &i), fmi2Error, "NULL vr");
    EXPECT_STATUS(fmi2GetInteger(c, &vr, 1, NULL), fmi2Error, "NULL value");
    EXPECT_STATUS(fmi2GetBoolean(c, NULL, 1, &b), fmi2Error, "NULL vr");
    EXPECT_STATUS(fmi2GetBoolean(c, &vr, 1, NULL), fmi2Error, "NULL value");
    EXPECT_STATUS(fmi2GetString(c, NULL, 1, &text), fmi2Error, "NULL vr");
    EXPECT_STATUS(fmi2SetReal(c, NULL, 1, &x), fmi2Error, "NULL vr");
    EXPECT_STATUS(fmi2SetReal(c, &vr, 1, NULL), fmi2Error, "NULL value");
    EXPECT_STATUS(fmi2SetInteger(c, NULL, 1, &i), fmi2Error, "NULL vr");
    EXPECT_STATUS(fmi2SetInteger(c, &vr, 1, NULL), fmi2Error, "NULL value");
    EXPECT_STATUS(fmi2SetBoolean(c, NULL, 1, &b), fmi2Error, "NULL vr");
    EXPECT_STATUS(fmi2SetBoolean(c, &vr, 1, NULL), fmi2Error, "NULL value");
    EXPECT_STATUS(fmi2SetString(c, NULL, 1, &text), fmi2Error, "NULL vr");
    /* many values at once: the heap path of the Integer and Boolean conversions */
    {
        fmi2ValueReference many[40];
        fmi2Integer values[40];
        for (int k = 0; k < 40; ++k) many[k] = CASTOR_VR_tyre;
        EXPECT_STATUS(fmi2GetInteger(c, many, 40, values), fmi2OK, "40 references");
        EXPECT_STATUS(fmi2SetInteger(c, many, 40, values), fmi2Error, "a parameter while stepping");
    }
    /* FMU-state functions with NULL pointers */
    EXPECT_STATUS(fmi2GetFMUstate(c, NULL), fmi2Error, "NULL FMUstate pointer");
    EXPECT_STATUS(fmi2SetFMUstate(c, NULL), fmi2Error, "NULL FMUstate");
    EXPECT_STATUS(fmi2FreeFMUstate(c, NULL), fmi2Error, "NULL FMUstate pointer");
    EXPECT_STATUS(fmi2FreeFMUstate(c, &s), fmi2OK, "*FMUstate NULL: nothing to free");
    EXPECT_STATUS(fmi2DeSerializeFMUstate(c, NULL, 100, &s), fmi2Error, "NULL bytes");
    EXPECT_STATUS(fmi2DeSerializeFMUstate(c, NULL, 0, &s), fmi2Error, "NULL bytes, size 0");
    CHECK(s == NULL, "a refused fmi2DeSerializeFMUstate wrote *FMUstate");
    S(fmi2GetFMUstate(c, &s));
    {
        size_t n = 0;
        fmi2Byte byte = 0;
        EXPECT_STATUS(fmi2DeSerializeFMUstate(c, &byte, 1, NULL), fmi2Error, "NULL FMUstate pointer");
        EXPECT_STATUS(fmi2SerializedFMUstateSize(c, s, NULL), fmi2Error, "NULL size");
        EXPECT_STATUS(fmi2SerializedFMUstateSize(c, NULL, &n), fmi2Error, "NULL FMUstate");
        EXPECT_STATUS(fmi2SerializeFMUstate(c, s, NULL, 100000), fmi2Error, "NULL buffer");
        EXPECT_STATUS(fmi2SerializeFMUstate(c, NULL, &byte, 1), fmi2Error, "NULL FMUstate");
    }
    EXPECT_STATUS(fmi2GetStatus(c, fmi2DoStepStatus, NULL), fmi2Error, "NULL value");
    EXPECT_STATUS(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, NULL), fmi2Error, "NULL value");
    EXPECT_STATUS(fmi2GetBooleanStatus(c, fmi2Terminated, NULL), fmi2Error, "NULL value");
    EXPECT_STATUS(fmi2GetRealStatus(c, (fmi2StatusKind)99, &x), fmi2Discard, "unknown status kind");
    EXPECT_STATUS(fmi2GetBooleanStatus(c, (fmi2StatusKind)-1, &b), fmi2Discard, "unknown status kind");
    EXPECT_STATUS(fmi2GetStatus(c, fmi2PendingStatus, &(fmi2Status){fmi2OK}), fmi2Discard, "pending status");
    {   /* the derivatives' bad arguments: each refused, naming it, the instance unchanged */
        const fmi2ValueReference delta = CASTOR_VR_delta, v_in = CASTOR_VR_v, bad = 1000, m_arm = CASTOR_VR_m_arm;
        const fmi2Integer second = 2;
        const fmi2Real nan_seed = NAN;
        fmi2Real dx;
        EXPECT_STATUS(fmi2GetDirectionalDerivative(c, NULL, 1, NULL, 1, NULL, NULL), fmi2Error, "NULL arrays");
        EXPECT_STATUS(fmi2GetDirectionalDerivative(c, &delta, 1, &bad, 1, &x, &dx), fmi2Error, "unknown known");
        EXPECT_STATUS(fmi2GetDirectionalDerivative(c, &bad, 1, &v_in, 1, &x, &dx), fmi2Error, "unknown unknown");
        EXPECT_STATUS(fmi2GetDirectionalDerivative(c, &delta, 1, &m_arm, 1, &x, &dx), fmi2Error, "parameter known");
        EXPECT_STATUS(fmi2GetDirectionalDerivative(c, &v_in, 1, &v_in, 1, &x, &dx), fmi2Error, "input unknown");
        EXPECT_STATUS(fmi2GetDirectionalDerivative(c, &delta, 1, &v_in, 1, &nan_seed, &dx), fmi2Error, "NaN seed");
        EXPECT_STATUS(fmi2GetRealOutputDerivatives(c, NULL, 1, NULL, NULL), fmi2Error, "NULL arrays");
        EXPECT_STATUS(fmi2GetRealOutputDerivatives(c, &delta, 1, &second, &dx), fmi2Error, "order 2");
        EXPECT_STATUS(fmi2GetRealOutputDerivatives(c, &bad, 1, &second, &dx), fmi2Error, "unknown output");
    }
    S(fmi2FreeFMUstate(c, &s));
    CHECK(same_snapshot(c, before, size), "the refused NULL-argument calls changed the instance");
    free(before);
    fmi2FreeInstance(c);
}

/* the named illegal sequences, one after the other on one instance, and reset then run */
static void part_b_sequences(void)
{
    fmi2Component c = new_instance("sequences");
    EXPECT_STATUS(fmi2DoStep(c, 0.0, STEP, 1), fmi2Error, "step before initialization");
    EXPECT_STATUS(fmi2Terminate(c), fmi2Error, "terminate before initialization");
    EXPECT_STATUS(fmi2ExitInitializationMode(c), fmi2Error, "exit before enter");
    EXPECT_STATUS(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK, "setup");
    EXPECT_STATUS(fmi2SetupExperiment(c, 0, 0.0, 0.5, 0, 0.0), fmi2OK, "setup again (instantiated)");
    EXPECT_STATUS(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK, "setup back to 0");
    EXPECT_STATUS(fmi2EnterInitializationMode(c), fmi2OK, "enter");
    EXPECT_STATUS(fmi2EnterInitializationMode(c), fmi2Error, "enter twice");
    EXPECT_STATUS(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2Error, "setup in initialization mode");
    EXPECT_STATUS(fmi2DoStep(c, 0.0, STEP, 1), fmi2Error, "step in initialization mode");
    EXPECT_STATUS(set_real(c, CASTOR_VR_sigma, 28.0), fmi2OK, "a parameter in initialization mode");
    EXPECT_STATUS(fmi2ExitInitializationMode(c), fmi2OK, "exit");
    EXPECT_STATUS(fmi2ExitInitializationMode(c), fmi2Error, "exit twice");
    EXPECT_STATUS(set_real(c, CASTOR_VR_sigma, 29.0), fmi2Error, "a parameter after initialization");
    CHECK(get_real(c, CASTOR_VR_sigma) == 28.0, "the refused parameter changed sigma");
    EXPECT_STATUS(fmi2DoStep(c, 0.0, STEP, 1), fmi2OK, "step");
    EXPECT_STATUS(fmi2DoStep(c, 0.0, STEP, 1), fmi2Error, "the same step again (time went on)");
    EXPECT_STATUS(fmi2DoStep(c, 2 * STEP, STEP, 1), fmi2Error, "a step from the future");
    EXPECT_STATUS(fmi2DoStep(c, STEP, STEP, 1), fmi2OK, "the next step");
    EXPECT_STATUS(fmi2Terminate(c), fmi2OK, "terminate");
    EXPECT_STATUS(fmi2Terminate(c), fmi2Error, "terminate twice");
    EXPECT_STATUS(fmi2DoStep(c, 2 * STEP, STEP, 1), fmi2Error, "step after terminate");
    EXPECT_STATUS(set_real(c, CASTOR_VR_v, 30.0), fmi2Error, "an input after terminate");
    {
        fmi2Real delta = NAN;
        const fmi2ValueReference vr = CASTOR_VR_delta;
        EXPECT_STATUS(fmi2GetReal(c, &vr, 1, &delta), fmi2OK, "outputs after terminate");
        CHECK(isfinite(delta), "delta after terminate is not finite");
    }
    /* the experiment: a defined stop time is honoured (a step past it refused, the instance unchanged),
     * a defined tolerance is rtol, a restored state keeps the experiment, a reset clears it */
    EXPECT_STATUS(fmi2Reset(c), fmi2OK, "reset");
    EXPECT_STATUS(fmi2SetupExperiment(c, fmi2True, 1e-7, 0.0, fmi2True, 2 * STEP), fmi2OK, "setup with a stop");
    CHECK(get_real(c, CASTOR_VR_rtol) == 1e-7, "the tolerance 1e-7 left rtol = %g", get_real(c, CASTOR_VR_rtol));
    EXPECT_STATUS(fmi2EnterInitializationMode(c), fmi2OK, "enter");
    EXPECT_STATUS(fmi2ExitInitializationMode(c), fmi2OK, "exit");
    EXPECT_STATUS(fmi2DoStep(c, 0.0, STEP, 1), fmi2OK, "a step before the stop time");
    {
        fmi2FMUstate early = NULL;
        S(fmi2GetFMUstate(c, &early));
        EXPECT_STATUS(fmi2DoStep(c, STEP, STEP, 1), fmi2OK, "a step to the stop time");
        size_t size;
        unsigned char *before = snapshot(c, &size);
        EXPECT_STATUS(fmi2DoStep(c, 2 * STEP, STEP, 1), fmi2Error, "a step past the stop time");
        CHECK(strstr(last_message, "stopTime") != NULL, "the step past the stop time said: %s", last_message);
        CHECK(same_snapshot(c, before, size), "the refused step past the stop time changed the instance");
        free(before);
        EXPECT_STATUS(fmi2SetFMUstate(c, early), fmi2OK, "restore a state before the stop");
        EXPECT_STATUS(fmi2DoStep(c, STEP, 2 * STEP, 1), fmi2Error, "past the stop time after a restore");
        S(fmi2FreeFMUstate(c, &early));
    }
    /* reset then run: the defaults again (no stop time, rtol's start), the same run as a fresh instance's,
     * bit for bit */
    EXPECT_STATUS(fmi2Reset(c), fmi2OK, "reset");
    CHECK(get_real(c, CASTOR_VR_sigma) == CASTOR_VARIABLES[CASTOR_VR_sigma].start, "reset kept sigma = %g",
          get_real(c, CASTOR_VR_sigma));
    {
        fmi2Boolean terminated = 1;
        S(fmi2GetBooleanStatus(c, fmi2Terminated, &terminated));
        CHECK(!terminated, "fmi2Terminated is still true after fmi2Reset");
    }
    fmi2Component fresh = new_instance("fresh");
    CHECK(initialize(c) == fmi2OK && initialize(fresh) == fmi2OK, "initialization after reset failed");
    CHECK(steps(c, 30, STEP) == fmi2OK && steps(fresh, 30, STEP) == fmi2OK, "a run after reset failed");
    const double a = get_real(c, CASTOR_VR_delta), b = get_real(fresh, CASTOR_VR_delta);
    CHECK(memcmp(&a, &b, sizeof(a)) == 0, "after reset delta(30 ms) = %.17g, a fresh instance gives %.17g", a, b);
    /* reset from every state, then run */
    for (int state = 0; state < N_STATES; ++state) {
        fmi2Component d = instance_in(state, "reset");
        EXPECT_STATUS(fmi2Reset(d), fmi2OK, STATE_LABEL[state]);
        CHECK(castor_phase(COMPONENT(d)) == CASTOR_PHASE_INSTANTIATED, "reset from %s did not instantiate",
              STATE_LABEL[state]);
        CHECK(initialize(d) == fmi2OK && steps(d, 30, STEP) == fmi2OK, "no run after reset from %s",
              STATE_LABEL[state]);
        const double x = get_real(d, CASTOR_VR_delta);
        CHECK(memcmp(&x, &b, sizeof(x)) == 0, "reset from %s: delta(30 ms) = %.17g, fresh %.17g", STATE_LABEL[state],
              x, b);
        fmi2FreeInstance(d);
    }
    /* a discarded step: the instance stays failed until a state is restored or it is reset */
    {
        fmi2Component d = instance_in(ST_FAILED, "failed");
        fmi2Boolean terminated = 0;
        fmi2Real last = NAN;
        S(fmi2GetBooleanStatus(d, fmi2Terminated, &terminated));
        S(fmi2GetRealStatus(d, fmi2LastSuccessfulTime, &last));
        CHECK(terminated && last == 0.0, "after the discard: terminated %d, last successful time %g", terminated,
              last);
        EXPECT_STATUS(fmi2DoStep(d, 0.0, STEP, 1), fmi2Error, "a step after a discard");
        EXPECT_STATUS(fmi2Terminate(d), fmi2OK, "terminate after a discard");
        fmi2FreeInstance(d);
    }
    /* a huge step: bounded work (the integrator's step limit, 1e5 steps), then a discard */
    if (slow) {
        fmi2Component d = instance_in(ST_STEPPING, "huge");
        const fmi2Status s = S(fmi2DoStep(d, now(d), 1e300, 1));
        CHECK(s == fmi2Discard, "a step of 1e300 s returned %s", status_name(s));
        fmi2FreeInstance(d);
    }
    fmi2FreeInstance(fresh);
    fmi2FreeInstance(c);
}

/* ------------------------------------------------------------------ (d) FMU-state edges */

static void part_d_states(void)
{
    fmi2Component a = instance_in(ST_STEPPING, "a"), b = instance_in(ST_STEPPING, "b");
    fmi2FMUstate s = NULL, t = NULL, stale;
    size_t size = 0, n0;
    EXPECT_STATUS(fmi2GetFMUstate(a, &s), fmi2OK, "a new state");
    CHECK(s != NULL && live_states(a) == 1, "GetFMUstate gave no handle");
    /* a non-NULL *FMUstate of this instance is reused, not leaked */
    stale = s;
    for (int k = 0; k < 20000; ++k) {
        if (k % 1000 == 0) steps(a, 1, STEP);
        if (S(fmi2GetFMUstate(a, &s)) != fmi2OK) break;
    }
    CHECK(s == stale && live_states(a) == 1, "GetFMUstate with *FMUstate set made a new state (%u live)",
          (unsigned)live_states(a));
    /* foreign, freed and made-up handles are refused, never dereferenced */
    S(fmi2GetFMUstate(b, &t));
    n0 = live_states(a);
    {
        fmi2FMUstate foreign = t, made_up = (fmi2FMUstate)&size;
        fmi2Byte buffer[16];
        EXPECT_STATUS(fmi2SetFMUstate(a, foreign), fmi2Error, "b's state in a");
        EXPECT_STATUS(fmi2SerializedFMUstateSize(a, foreign, &size), fmi2Error, "b's state in a");
        EXPECT_STATUS(fmi2SerializeFMUstate(a, foreign, buffer, sizeof(buffer)), fmi2Error, "b's state in a");
        EXPECT_STATUS(fmi2FreeFMUstate(a, &foreign), fmi2Error, "b's state in a");
        CHECK(foreign == t, "a refused FreeFMUstate changed the handle");
        EXPECT_STATUS(fmi2GetFMUstate(a, &foreign), fmi2Error, "reuse of b's state by a");
        CHECK(foreign == t, "a refused GetFMUstate changed the handle");
        EXPECT_STATUS(fmi2SetFMUstate(a, made_up), fmi2Error, "a made-up handle");
        EXPECT_STATUS(fmi2FreeFMUstate(a, &made_up), fmi2Error, "a made-up handle");
        EXPECT_STATUS(fmi2GetFMUstate(a, &made_up), fmi2Error, "a made-up handle");
        CHECK(live_states(a) == n0 && live_states(b) == 1, "refused handles changed the lists of states");
    }
    /* FreeFMUstate sets NULL; the freed handle is refused afterwards */
    stale = s;
    EXPECT_STATUS(fmi2FreeFMUstate(a, &s), fmi2OK, "free");
    CHECK(s == NULL, "FreeFMUstate left the handle set");
    EXPECT_STATUS(fmi2FreeFMUstate(a, &s), fmi2OK, "free of NULL");
    EXPECT_STATUS(fmi2SetFMUstate(a, stale), fmi2Error, "a freed handle");
    EXPECT_STATUS(fmi2SerializedFMUstateSize(a, stale, &size), fmi2Error, "a freed handle");
    EXPECT_STATUS(fmi2FreeFMUstate(a, &stale), fmi2Error, "a freed handle");
    EXPECT_STATUS(fmi2GetFMUstate(a, &stale), fmi2Error, "reuse of a freed handle");
    CHECK(live_states(a) == 0, "%u states remain after free", (unsigned)live_states(a));
    /* serialization into small and large buffers, with guard bytes around them */
    S(fmi2GetFMUstate(a, &s));
    S(fmi2SerializedFMUstateSize(a, s, &size));
    CHECK(size == castor_state_size(COMPONENT(a)), "SerializedFMUstateSize %u differs from the state's",
          (unsigned)size);
    {
        const size_t sizes[] = {0, 1, 27, 28, 29, size / 2, size - 1, size, size + 1, size + 4096};
        enum { GUARD = 64 };
        unsigned char *reference = (unsigned char *)malloc(size);
        S(fmi2SerializeFMUstate(a, s, (fmi2Byte *)reference, size));
        for (size_t k = 0; k < sizeof(sizes) / sizeof(sizes[0]); ++k) {
            unsigned char *raw = (unsigned char *)malloc(sizes[k] + 2 * GUARD);
            memset(raw, 0xA5, sizes[k] + 2 * GUARD);
            const fmi2Status st = S(fmi2SerializeFMUstate(a, s, (fmi2Byte *)(raw + GUARD), sizes[k]));
            int guards = 1, untouched = 1;
            for (size_t i = 0; i < GUARD; ++i) guards &= raw[i] == 0xA5 && raw[GUARD + sizes[k] + i] == 0xA5;
            if (sizes[k] < size) {
                CHECK(st == fmi2Error, "Serialize into %u bytes (needs %u) returned %s", (unsigned)sizes[k],
                      (unsigned)size, status_name(st));
                for (size_t i = 0; i < sizes[k]; ++i) untouched &= raw[GUARD + i] == 0xA5;
                CHECK(untouched, "a refused Serialize wrote into the buffer");
            } else {
                CHECK(st == fmi2OK && memcmp(raw + GUARD, reference, size) == 0, "Serialize into %u bytes",
                      (unsigned)sizes[k]);
                for (size_t i = size; i < sizes[k]; ++i) untouched &= raw[GUARD + i] == 0xA5;
                CHECK(untouched, "Serialize wrote past the state into a larger buffer");
            }
            CHECK(guards, "Serialize wrote outside the buffer it was given (%u bytes)", (unsigned)sizes[k]);
            free(raw);
            /* an exact heap buffer: AddressSanitizer sees any byte written past it */
            unsigned char *exact = (unsigned char *)malloc(sizes[k] > 0 ? sizes[k] : 1);
            S(fmi2SerializeFMUstate(a, s, (fmi2Byte *)exact, sizes[k]));
            free(exact);
        }
        /* DeSerialize into a new handle, into an existing one (reused), a refused one into an existing */
        fmi2FMUstate d = NULL, kept;
        EXPECT_STATUS(fmi2DeSerializeFMUstate(b, (const fmi2Byte *)reference, size, &d), fmi2OK, "a's state in b");
        kept = d;
        EXPECT_STATUS(fmi2DeSerializeFMUstate(b, (const fmi2Byte *)reference, size, &d), fmi2OK, "again, reused");
        CHECK(d == kept && live_states(b) == 2, "DeSerialize into an existing handle made a new one");
        EXPECT_STATUS(fmi2DeSerializeFMUstate(b, (const fmi2Byte *)reference, size - 1, &d), fmi2Error, "truncated");
        CHECK(d == kept && live_states(b) == 2, "a refused DeSerialize changed the handle or the states");
        {
            size_t n = 0;
            unsigned char *back = (unsigned char *)malloc(size);
            S(fmi2SerializedFMUstateSize(b, d, &n));
            S(fmi2SerializeFMUstate(b, d, (fmi2Byte *)back, n));
            CHECK(n == size && memcmp(back, reference, size) == 0, "a refused DeSerialize altered the kept state");
            free(back);
        }
        EXPECT_STATUS(fmi2SetFMUstate(b, d), fmi2OK, "a's state set in b");
        CHECK(now(b) == now(a), "b after a's state is at t = %g, a at %g", now(b), now(a));
        steps(a, 3, STEP);
        steps(b, 3, STEP);
        const double xa = get_real(a, CASTOR_VR_delta), xb = get_real(b, CASTOR_VR_delta);
        CHECK(memcmp(&xa, &xb, sizeof(xa)) == 0, "a and b diverge after b took a's state: %.17g, %.17g", xa, xb);
        S(fmi2FreeFMUstate(b, &d));
        free(reference);
    }
    /* states left live are freed with their instance (LeakSanitizer checks) */
    t = NULL;
    S(fmi2GetFMUstate(a, &t));
    t = NULL;
    S(fmi2GetFMUstate(a, &t));
    fmi2FreeInstance(a);
    fmi2FreeInstance(b);
}

/* the escaping of log messages: a text with printf directives arrives with every '%' doubled */
/* the derivatives' accepted calls (castor_derivatives.c): ramps of the inputs held constant through
 * steps, a saved state and its serialization; directional and output derivatives along the way, all
 * finite; and the ramps' refusals (a motion input, order 2, a NaN rate) leaving the instance as it was */
static void part_d_derivatives(void)
{
    fmi2Component c = new_instance("derivatives");
    const fmi2ValueReference ramped[] = {CASTOR_VR_F_load, CASTOR_VR_M_steer, CASTOR_VR_delta_command};
    const fmi2ValueReference outputs[] = {CASTOR_VR_delta, CASTOR_VR_F_A_z, CASTOR_VR_energy, CASTOR_VR_J_A_x};
    const fmi2ValueReference psi = CASTOR_VR_psi_support;
    const fmi2Integer ones[] = {1, 1, 1, 1}, two = 2;
    const fmi2Real rates[] = {2e4, 50.0, 0.2}, seeds[] = {1.0, -2.0, 0.5}, nan_rate = NAN;
    fmi2Real sensitivity[4], rate[3];
    fmi2FMUstate s = NULL;
    size_t size = 0;
    S(initialize(c));
    EXPECT_STATUS(fmi2SetRealInputDerivatives(c, ramped, 3, ones, rates), fmi2OK, "three ramps");
    S(steps(c, 3, STEP));
    EXPECT_STATUS(fmi2GetFMUstate(c, &s), fmi2OK, "a state mid-ramp");
    EXPECT_STATUS(fmi2SerializedFMUstateSize(c, s, &size), fmi2OK, "its size");
    unsigned char *blob = (unsigned char *)malloc(size);
    CHECK(blob != NULL, "out of memory");
    if (blob != NULL) {
        EXPECT_STATUS(fmi2SerializeFMUstate(c, s, (fmi2Byte *)blob, size), fmi2OK, "serialized");
        EXPECT_STATUS(fmi2DeSerializeFMUstate(c, (const fmi2Byte *)blob, size, &s), fmi2OK, "deserialized");
        free(blob);
    }
    S(steps(c, 3, STEP));
    EXPECT_STATUS(fmi2SetFMUstate(c, s), fmi2OK, "restored mid-ramp");
    EXPECT_STATUS(fmi2GetDirectionalDerivative(c, outputs, 4, ramped, 3, seeds, sensitivity), fmi2OK, "directional");
    for (int k = 0; k < 4; ++k) CHECK(isfinite(sensitivity[k]), "directional derivative %d not finite", k);
    EXPECT_STATUS(fmi2GetRealOutputDerivatives(c, outputs, 3, ones, rate), fmi2OK, "output derivatives");
    for (int k = 0; k < 3; ++k) CHECK(isfinite(rate[k]), "output derivative %d not finite", k);
    size_t before_size = 0;
    unsigned char *before = snapshot(c, &before_size);
    EXPECT_STATUS(fmi2SetRealInputDerivatives(c, &psi, 1, ones, rates), fmi2Error, "a motion input");
    EXPECT_STATUS(fmi2SetRealInputDerivatives(c, ramped, 1, &two, rates), fmi2Error, "order 2");
    EXPECT_STATUS(fmi2SetRealInputDerivatives(c, ramped, 1, ones, &nan_rate), fmi2Error, "NaN rate");
    EXPECT_STATUS(fmi2SetRealInputDerivatives(c, NULL, 1, NULL, NULL), fmi2Error, "NULL arrays");
    CHECK(before != NULL && same_snapshot(c, before, before_size), "a refused input derivative changed the instance");
    free(before);
    S(steps(c, 3, STEP));
    S(fmi2FreeFMUstate(c, &s));
    fmi2FreeInstance(c);
    {   /* Model Exchange's directional derivatives on the component: every state and input as knowns, every
         * state derivative and output as unknowns; a state known before initialization ends and a NaN seed
         * refused */
        castor_component *me = castor_component_new("me", NULL, NULL);
        const castor_experiment experiment = {0.0, 0, 0.0, 0, 0.0};
        unsigned knowns[CASTOR_N_CONTINUOUS_STATES + CASTOR_N_INPUTS], unknowns[CASTOR_N_CONTINUOUS_STATES + 3];
        double seed[CASTOR_N_CONTINUOUS_STATES + CASTOR_N_INPUTS], out[CASTOR_N_CONTINUOUS_STATES + 3];
        castor_event_info info;
        int n_known = 0, n_unknown = 0;
        CHECK(me != NULL, "out of memory");
        if (me == NULL) return;
        for (int k = 0; k < CASTOR_N_CONTINUOUS_STATES; ++k) {
            knowns[n_known] = CASTOR_VR_FIRST_STATE + k;
            seed[n_known++] = 1.0 + k;
            unknowns[n_unknown++] = CASTOR_VR_FIRST_DERIVATIVE + k;
        }
        for (int i = 0; i < CASTOR_N_VARIABLES; ++i)
            if (CASTOR_VARIABLES[i].group == CASTOR_IN_INPUTS) {
                knowns[n_known] = (unsigned)i;
                seed[n_known++] = 0.5;
            }
        unknowns[n_unknown++] = CASTOR_VR_delta;
        unknowns[n_unknown++] = CASTOR_VR_F_A_y;
        unknowns[n_unknown++] = CASTOR_VR_J_A_x;
        CHECK(castor_component_set_interface(me, CASTOR_INTERFACE_MODEL_EXCHANGE, 1) == CASTOR_STATUS_OK, "ME");
        CHECK(castor_setup_experiment(me, &experiment) == CASTOR_STATUS_OK, "ME setup");
        CHECK(castor_enter_initialization_mode(me) == CASTOR_STATUS_OK, "ME initialization");
        CHECK(castor_directional_derivative(me, unknowns, (size_t)n_unknown, knowns, (size_t)n_known, seed, out)
              == CASTOR_STATUS_ERROR, "a state known before initialization ends accepted");
        CHECK(castor_exit_initialization_mode(me) == CASTOR_STATUS_OK, "ME end of initialization");
        CHECK(castor_directional_derivative(me, unknowns, (size_t)n_unknown, knowns, (size_t)n_known, seed, out)
              == CASTOR_STATUS_OK, "ME directional derivative in event mode");
        CHECK(castor_new_discrete_states(me, &info) == CASTOR_STATUS_OK, "ME event iteration");
        CHECK(castor_enter_continuous_time_mode(me) == CASTOR_STATUS_OK, "ME continuous-time mode");
        CHECK(castor_directional_derivative(me, unknowns, (size_t)n_unknown, knowns, (size_t)n_known, seed, out)
              == CASTOR_STATUS_OK, "ME directional derivative");
        for (int k = 0; k < n_unknown; ++k) CHECK(isfinite(out[k]), "ME directional derivative %d not finite", k);
        seed[0] = NAN;
        CHECK(castor_directional_derivative(me, unknowns, (size_t)n_unknown, knowns, (size_t)n_known, seed, out)
              == CASTOR_STATUS_ERROR, "ME NaN seed accepted");
        castor_component_free(me);
    }
}

static void part_d_escaping(void)
{
    fmi2Component c = new_instance("escape");
    char text[CASTOR_MESSAGE_SIZE + 100];
    const unsigned long before = n_escaped;
    castor_log(COMPONENT(c), CASTOR_STATUS_ERROR, "%s", "x_%n%s%n%s_dir %x%x%x %% %");
    CHECK(strcmp(last_message, "fmi2Instantiate: x_%n%s%n%s_dir %x%x%x %% %") == 0, "the escaped message, after "
          "the name of the call it came from, reads back as '%s'", last_message);
    ((instance *)c)->call = NULL;   /* the component's text alone */
    memset(text, '%', sizeof(text) - 1);
    text[sizeof(text) - 1] = '\0';
    castor_log(COMPONENT(c), CASTOR_STATUS_WARNING, "%s", text);   /* truncated to the message size, all '%' */
    CHECK(strlen(last_message) == CASTOR_MESSAGE_SIZE - 1, "a message of '%%' only: %u characters arrived",
          (unsigned)strlen(last_message));
    CHECK(n_escaped - before >= CASTOR_MESSAGE_SIZE, "the '%%' were not escaped (%lu)", n_escaped - before);
    fmi2FreeInstance(c);
}

/* the tyre law's switch: a model selector is checked against its choices, whatever range the catalogue
 * declares (here widened to 0..5), and an unknown model is refused by name, by the checks and by the model */
static void part_d_tyre_models(void)
{
    castor_variable wide = CASTOR_VARIABLES[CASTOR_VR_tyre];
    double par[CASTOR_N_PARAMETERS];
    char why[CASTOR_MESSAGE_SIZE] = "";
    castor_model m;
    wide.high = 5.0;
    CHECK(castor_value_in_range(&wide, CASTOR_TYRE_ELASTIC), "the elastic tyre refused");
    CHECK(!castor_value_in_range(&wide, 2.0) && !castor_value_in_range(&wide, 0.5), "a tyre model 2 or 0.5 "
          "accepted under a range up to 5");
    for (int i = 0; i < CASTOR_N_VARIABLES; ++i)
        if (CASTOR_VARIABLES[i].group == CASTOR_IN_PARAMETERS) par[CASTOR_VARIABLES[i].index] = CASTOR_VARIABLES[i].start;
    CHECK(castor_model_init(&m, par) == 0 && m.tyre_model == CASTOR_TYRE_RIGID, "the default tyre model");
    const double unknown[] = {2.0, 0.5, -1.0, NAN, 1e300};
    for (size_t k = 0; k < sizeof(unknown) / sizeof(unknown[0]); ++k) {
        par[CASTOR_P_tyre] = unknown[k];
        CHECK(castor_model_init(&m, par) == 1, "castor_model_init took tyre = %g", unknown[k]);
        CHECK(castor_check_parameters(par, NULL, 1, why, sizeof(why)) == CASTOR_STATUS_ERROR
              && strstr(why, "parameter 'tyre' = ") != NULL && strstr(why, "a tyre model: 0 (rigid) or 1 (elastic)"),
              "tyre = %g: %s", unknown[k], why);
    }
}

/* ------------------------------------------------------------------ (c) corrupted states */

#define HEADER 28

static uint32_t crc32_bitwise(const unsigned char *p, size_t n)
{
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; ++i) {
        crc ^= p[i];
        for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

static uint32_t get32(const unsigned char *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static void put32(unsigned char *p, uint32_t x)
{
    for (int i = 0; i < 4; ++i) p[i] = (unsigned char)(x >> (8 * i));
}

/* a valid header for the payload that follows it (the blob is size bytes) */
static void resign(unsigned char *blob, size_t size)
{
    put32(blob + 20, (uint32_t)(size - HEADER));
    put32(blob + 24, crc32_bitwise(blob + HEADER, size - HEADER));
}

typedef struct {
    unsigned char *bytes;
    size_t size;
    const char *label;
    size_t field_at[CASTOR_N_STATE_FIELDS];     /* offset of each field's header in the blob */
    uint32_t count[CASTOR_N_STATE_FIELDS];
} blob;

enum { N_BLOBS_MAX = 16 };
static blob blobs[N_BLOBS_MAX];
static int n_blobs;

static const size_t DTYPE_SIZE[] = {8, 4, 1};

static void add_blob(fmi2Component c, const char *label)
{
    blob *b = &blobs[n_blobs++];
    b->label = label;
    b->bytes = snapshot(c, &b->size);
    CHECK(b->bytes != NULL && b->size > HEADER, "no state of %s", label);
    CHECK(get32(b->bytes + 24) == crc32_bitwise(b->bytes + HEADER, b->size - HEADER), "the CRC-32 of %s is not "
          "zlib's", label);
    CHECK(get32(b->bytes + 20) == b->size - HEADER, "the payload size of %s", label);
    size_t at = HEADER;
    for (int f = 0; f < CASTOR_N_STATE_FIELDS; ++f) {
        b->field_at[f] = at;
        CHECK(at + 8 <= b->size && (b->bytes[at] | b->bytes[at + 1] << 8) == f, "field %d of %s", f, label);
        b->count[f] = get32(b->bytes + at + 4);
        at += 8 + b->count[f] * DTYPE_SIZE[CASTOR_STATE_FIELDS[f].dtype];
    }
    CHECK(at == b->size, "the fields of %s do not fill it", label);
}

static void make_blobs(void)
{
    fmi2Component c;
    add_blob(c = instance_in(ST_INSTANTIATED, "blob"), "instantiated");
    fmi2FreeInstance(c);
    c = instance_in(ST_INIT, "blob");
    S(set_real(c, CASTOR_VR_sigma, 31.0));
    add_blob(c, "initialization mode");
    fmi2FreeInstance(c);
    c = instance_in(ST_INSTANTIATED, "blob");
    initialize(c);
    add_blob(c, "initialized, t = 0");
    steps(c, 50, STEP);
    add_blob(c, "rigid wheel, t = 50 ms");
    S(set_real(c, CASTOR_VR_v, 30.0));
    S(set_real(c, CASTOR_VR_y_support, 0.01));
    add_blob(c, "inputs set, not yet applied");
    steps(c, 1, STEP);
    add_blob(c, "after an input jump");
    S(fmi2Terminate(c));
    add_blob(c, "terminated");
    fmi2FreeInstance(c);
    add_blob(c = instance_in(ST_FAILED, "blob"), "step failed");
    fmi2FreeInstance(c);
    add_blob(c = instance_in(ST_ERROR, "blob"), "error");
    fmi2FreeInstance(c);
    {   /* the tyre on an elastic support with free camber: the largest state */
        const fmi2ValueReference vr[] = {CASTOR_VR_rigid_lateral};
        const fmi2Boolean no[] = {0};
        const fmi2Integer one[] = {1};
        const fmi2ValueReference tyre[] = {CASTOR_VR_tyre};
        c = new_instance("blob");
        S(fmi2SetBoolean(c, vr, 1, no));
        S(fmi2SetInteger(c, tyre, 1, one));
        S(set_real(c, CASTOR_VR_kappa_tyre, 5.0));
        S(set_real(c, CASTOR_VR_alpha_sat, 0.1));
        initialize(c);
        S(set_real(c, CASTOR_VR_vy_support, 0.1));
        S(set_real(c, CASTOR_VR_ay_support, -1.0));
        steps(c, 20, STEP);
        add_blob(c, "tyre, elastic support, moving");
        fmi2FreeInstance(c);
    }
    {   /* friction, freeplay and a steer spring, rigid camber with the tyre */
        const fmi2ValueReference rc[] = {CASTOR_VR_rigid_camber}, tyre[] = {CASTOR_VR_tyre};
        const fmi2Boolean yes[] = {1};
        const fmi2Integer one[] = {1};
        c = new_instance("blob");
        S(fmi2SetBoolean(c, rc, 1, yes));
        S(fmi2SetInteger(c, tyre, 1, one));
        S(set_real(c, CASTOR_VR_K_steer, 2000.0));
        S(set_real(c, CASTOR_VR_freeplay, 0.01));
        S(set_real(c, CASTOR_VR_M_friction, 3.0));
        initialize(c);
        steps(c, 20, STEP);
        add_blob(c, "rigid camber, tyre, friction, freeplay");
        fmi2FreeInstance(c);
    }
}

static const double SPECIAL_F64[] = {NAN, -NAN, INFINITY, -INFINITY, 1e300, -1e300, DBL_MAX, 4.9406564584124654e-324,
                                     -0.0, 0.0, 1.0, -1.0, 1.3, 1.3000000000000003, 2.0, 1e9, -1e9, 1e-300};
static const uint32_t SPECIAL_U32[] = {0, 1, 2, 3, 5, 6, 9, 10, 11, 16, 0x7FFFFFFFu, 0x80000000u, 0xFFFFFFFFu,
                                       0xFFFFFFF0u, 0x20000000u, 0x1000u};

enum { MUT_TRUNCATE, MUT_APPEND, MUT_FLIP, MUT_HEADER_BYTE, N_UNSIGNED, MUT_SIGNED_FLIP = N_UNSIGNED,
       MUT_SIGNED_BYTE, MUT_F64_SPECIAL, MUT_F64_NUDGE, MUT_FIELD_HEADER, MUT_FLAG, MUT_I32, MUT_SIGNED_TRUNCATE,
       MUT_SIGNED_APPEND, MUT_SPLICE, MUT_FIELD_FROM_OTHER, MUT_VERSION, N_MUTATIONS };

/* a mutated copy of a random base blob into *out (malloc'ed); returns its size and the kind */
static size_t mutate(unsigned char **out, int *kind_out, const blob **base_out)
{
    const blob *b = &blobs[below((size_t)n_blobs)];
    const int kind = (int)below(N_MUTATIONS);
    size_t size = b->size;
    unsigned char *m = (unsigned char *)malloc(b->size + 512);
    memcpy(m, b->bytes, b->size);
    const int f = (int)below(CASTOR_N_STATE_FIELDS);
    const size_t at = b->field_at[f], data = at + 8;
    const uint32_t count = b->count[f];
    const int dtype = CASTOR_STATE_FIELDS[f].dtype;
    switch (kind) {
    case MUT_TRUNCATE: size = below(b->size); break;
    case MUT_APPEND: {
        const size_t extra = 1 + below(64);
        for (size_t i = 0; i < extra; ++i) m[size + i] = (unsigned char)next_random();
        size += extra;
        break;
    }
    case MUT_FLIP: {
        const size_t flips = 1 + below(3);
        size_t where[3];
        for (size_t i = 0; i < flips; ++i) {
            size_t bit;
            int fresh;
            do {    /* distinct bits: two flips of one bit would cancel */
                bit = below(size * 8);
                fresh = 1;
                for (size_t j = 0; j < i; ++j) fresh &= where[j] != bit;
            } while (!fresh);
            where[i] = bit;
            m[bit / 8] ^= (unsigned char)(1u << (bit % 8));
        }
        break;
    }
    case MUT_HEADER_BYTE: {
        const size_t i = below(HEADER);
        m[i] = (unsigned char)(m[i] ^ (1 + below(255)));
        break;
    }
    case MUT_SIGNED_FLIP: {
        const size_t flips = 1 + below(8);
        for (size_t i = 0; i < flips; ++i) {
            const size_t bit = HEADER * 8 + below((size - HEADER) * 8);
            m[bit / 8] ^= (unsigned char)(1u << (bit % 8));
        }
        break;
    }
    case MUT_SIGNED_BYTE: m[HEADER + below(size - HEADER)] = (unsigned char)next_random(); break;
    case MUT_F64_SPECIAL: case MUT_F64_NUDGE:
        if (dtype == CASTOR_F64 && count > 0) {
            const size_t k = data + 8 * below(count);
            double x;
            uint64_t bits = 0;
            for (int i = 0; i < 8; ++i) bits |= (uint64_t)m[k + i] << (8 * i);
            memcpy(&x, &bits, 8);
            if (kind == MUT_F64_SPECIAL) x = SPECIAL_F64[below(sizeof(SPECIAL_F64) / sizeof(SPECIAL_F64[0]))];
            else x = next_random() % 2 ? nextafter(x, INFINITY) : x * (1.0 + 1e-6 * (double)(below(2000)) - 1e-3);
            memcpy(&bits, &x, 8);
            for (int i = 0; i < 8; ++i) m[k + i] = (unsigned char)(bits >> (8 * i));
        } else {
            m[HEADER + below(size - HEADER)] ^= 0x10;
        }
        break;
    case MUT_FIELD_HEADER:
        switch (below(4)) {
        case 0: m[at] = (unsigned char)next_random(); break;                         /* index */
        case 1: m[at + 2] = (unsigned char)below(5); break;                            /* dtype */
        case 2: m[at + 3] = (unsigned char)(1 + below(255)); break;                  /* padding */
        default: put32(m + at + 4, next_random() % 2 ? SPECIAL_U32[below(sizeof(SPECIAL_U32) / 4)]
                                                     : count + (uint32_t)below(3) - 1u);    /* count */
        }
        break;
    case MUT_FLAG: {   /* a u8 field's byte set to 0..255 */
        int g = f;
        for (int tries = 0; tries < 64 && (CASTOR_STATE_FIELDS[g].dtype != CASTOR_U8 || b->count[g] == 0); ++tries)
            g = (int)below(CASTOR_N_STATE_FIELDS);
        if (CASTOR_STATE_FIELDS[g].dtype == CASTOR_U8 && b->count[g] > 0)
            m[b->field_at[g] + 8 + below(b->count[g])] = (unsigned char)(next_random() % 3 ? below(2) : next_random());
        break;
    }
    case MUT_I32: {   /* fmi_state or n_state */
        const int g = next_random() % 2 ? CASTOR_FIELD_phase : CASTOR_FIELD_n_state;
        const uint32_t values[] = {0, 1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 0xFFFFFFFFu, 0x80000000u, 0x7FFFFFFFu};
        put32(m + b->field_at[g] + 8, values[below(sizeof(values) / sizeof(values[0]))]);
        break;
    }
    case MUT_SIGNED_TRUNCATE: size = HEADER + below(size - HEADER); break;
    case MUT_SIGNED_APPEND: {
        const size_t extra = 1 + below(64);
        for (size_t i = 0; i < extra; ++i) m[size + i] = (unsigned char)(next_random() % 2 ? 0 : next_random());
        size += extra;
        break;
    }
    case MUT_SPLICE: {   /* a prefix of this blob and the suffix of another, at the same field */
        const blob *o = &blobs[below((size_t)n_blobs)];
        const size_t cut_here = b->field_at[f], cut_there = o->field_at[f];
        const size_t tail = o->size - cut_there;
        unsigned char *n = (unsigned char *)malloc(cut_here + tail + 512);
        memcpy(n, m, cut_here);
        memcpy(n + cut_here, o->bytes + cut_there, tail);
        free(m);
        m = n;
        size = cut_here + tail;
        break;
    }
    case MUT_FIELD_FROM_OTHER: {   /* one field's values from another blob, when they have the same size */
        const blob *o = &blobs[below((size_t)n_blobs)];
        if (o->count[f] == count && count > 0)
            memcpy(m + data, o->bytes + o->field_at[f] + 8, count * DTYPE_SIZE[dtype]);
        else
            m[HEADER + below(size - HEADER)] ^= 0x01;
        break;
    }
    case MUT_VERSION: put32(m + 16, get32(m + 16) + 1u + (uint32_t)below(4)); break;
    }
    if (kind >= N_UNSIGNED && size >= HEADER) resign(m, size);
    *out = m;
    *kind_out = kind;
    *base_out = b;
    return size;
}

/* the states the fuzz found accepted with non-finite outputs (each value finite, together extreme):
 * refused by the record's checks, naming the field; and the GetReal path refuses non-finite outputs by
 * itself */
static void part_c_regressions(void)
{
    const blob *b = NULL;
    for (int i = 0; i < n_blobs; ++i)
        if (strcmp(blobs[i].label, "tyre, elastic support, moving") == 0) b = &blobs[i];
    CHECK(b != NULL, "no tyre blob");
    if (b == NULL) return;
    fmi2Component c = instance_in(ST_STEPPING, "regressions");
    const struct { int field; int index; double value; } cases[] = {
        {CASTOR_FIELD_held_t0, 0, -1e300},      /* held inputs from t = -1e300 s with ay_support = -1 */
        {CASTOR_FIELD_state, 5, 1e300},         /* a support velocity of 1e300 m/s */
        {CASTOR_FIELD_state, 6, -1e300},        /* a steer rate of -1e300 rad/s */
    };
    for (size_t k = 0; k < sizeof(cases) / sizeof(cases[0]); ++k) {
        unsigned char *m = (unsigned char *)malloc(b->size);
        uint64_t bits;
        memcpy(m, b->bytes, b->size);
        memcpy(&bits, &cases[k].value, 8);
        for (int i = 0; i < 8; ++i)
            m[b->field_at[cases[k].field] + 8 + 8 * (size_t)cases[k].index + (size_t)i] = (unsigned char)(bits >> (8 * i));
        resign(m, b->size);
        fmi2FMUstate s = NULL;
        const fmi2Status st = S(fmi2DeSerializeFMUstate(c, (const fmi2Byte *)m, b->size, &s));
        CHECK(st == fmi2Error && s == NULL && strstr(last_message, CASTOR_STATE_FIELDS[cases[k].field].name) != NULL,
              "crafted state #%u: DeSerialize returned %s (%s)", (unsigned)k, status_name(st), last_message);
        free(m);
    }
    /* each value finite and harmless alone, but the model's state no longer the solver's at that
     * time: a wheel angle of 1e300 rad in 'state' only is refused, naming both fields */
    {
        unsigned char *m = (unsigned char *)malloc(b->size);
        const double theta = 1e300;
        uint64_t bits;
        fmi2FMUstate s = NULL;
        memcpy(m, b->bytes, b->size);
        memcpy(&bits, &theta, 8);
        for (int i = 0; i < 8; ++i)
            m[b->field_at[CASTOR_FIELD_state] + 8 + 8 * 4 + (size_t)i] = (unsigned char)(bits >> (8 * i));
        resign(m, b->size);
        EXPECT_STATUS(fmi2DeSerializeFMUstate(c, (const fmi2Byte *)m, b->size, &s), fmi2Error, "theta = 1e300 rad");
        CHECK(strstr(last_message, "'state'") != NULL, "the refusal names 'state': %s", last_message);
        if (s != NULL) S(fmi2FreeFMUstate(c, &s));
        free(m);
    }
    /* white box: a state that gives non-finite outputs (as one could by a bug elsewhere) */
    castor_component *component = COMPONENT(c);
    component->sim.s[component->sim.model.L.npos] = 1e300;       /* the first free velocity */
    component->out_valid = 0;
    fmi2Real x = 0.0;
    const fmi2ValueReference vr = CASTOR_VR_F_normal;
    const fmi2Status st = S(fmi2GetReal(c, &vr, 1, &x));
    CHECK(st == fmi2Error && strstr(last_message, "not finite") != NULL, "GetReal of non-finite outputs returned "
          "%s (%s)", status_name(st), last_message);
    fmi2FreeInstance(c);
}

static void part_c_corruption(unsigned long n_total)
{
    fmi2Component decoder = instance_in(ST_STEPPING, "decoder"), runner = instance_in(ST_STEPPING, "runner");
    size_t decoder_size, runner_size;
    unsigned char *decoder_before = snapshot(decoder, &decoder_size);
    fmi2FMUstate kept = NULL, victim = NULL;
    unsigned long refused_unsigned = 0, n_unsigned = 0, accepted_by_kind[N_MUTATIONS] = {0};
    S(fmi2GetFMUstate(decoder, &kept));
    for (unsigned long k = 0; k < n_total; ++k) {
        unsigned char *m;
        int kind;
        const blob *base;
        const size_t size = mutate(&m, &kind, &base);
        const int unchanged = size == base->size && memcmp(m, base->bytes, size) == 0;
        ++n_mutations;
        /* 1. fmi2DeSerializeFMUstate into a new handle and into a kept one */
        fmi2FMUstate s = NULL;
        const size_t live = live_states(decoder);
        const fmi2Status st = S(fmi2DeSerializeFMUstate(decoder, (const fmi2Byte *)m, size, &s));
        CHECK(st == fmi2OK || st == fmi2Error, "DeSerialize returned %s", status_name(st));
        if (kind < N_UNSIGNED) {
            ++n_unsigned;
            refused_unsigned += st == fmi2Error;
            CHECK(st == fmi2Error || unchanged, "an unsigned %s mutation of '%s' (%u bytes) was accepted",
                  kind == MUT_TRUNCATE ? "truncation" : kind == MUT_APPEND ? "extension"
                  : kind == MUT_FLIP ? "bit flip" : "header", base->label, (unsigned)size);
        }
        if (kind == MUT_VERSION) CHECK(st == fmi2Error, "a state of another format version was accepted");
        if (st != fmi2OK) {
            ++n_refused;
            CHECK(s == NULL && live_states(decoder) == live, "a refused DeSerialize wrote *FMUstate or kept a state");
            if (k % 4 == 0) {   /* into a kept handle: refused, the handle and its bytes unchanged */
                fmi2FMUstate before = kept;
                S(fmi2DeSerializeFMUstate(decoder, (const fmi2Byte *)m, size, &kept));
                CHECK(kept == before, "a refused DeSerialize replaced the kept handle");
            }
        } else {
            ++n_accepted;
            ++accepted_by_kind[kind];
            size_t n = 0;
            S(fmi2SerializedFMUstateSize(decoder, s, &n));
            unsigned char *back = (unsigned char *)malloc(n > 0 ? n : 1);
            S(fmi2SerializeFMUstate(decoder, s, (fmi2Byte *)back, n));
            CHECK(n == size && memcmp(back, m, size) == 0, "an accepted state does not serialize to its bytes");
            free(back);
            /* it must be one the model can run from: set it in the runner and step */
            fmi2FMUstate rs = NULL;
            CHECK(S(fmi2DeSerializeFMUstate(runner, (const fmi2Byte *)m, size, &rs)) == fmi2OK, "a state accepted by "
                  "one instance was refused by another");
            const fmi2Status set = S(fmi2SetFMUstate(runner, rs));
            CHECK(set == fmi2OK, "a deserialized state was refused by SetFMUstate (%s)", last_message);
            if (rs != NULL) S(fmi2FreeFMUstate(runner, &rs));
            if (set == fmi2OK) {
                fmi2Status g;
                ++n_runs_after_accept;
                CHECK(all_outputs_finite(runner, &g), "an accepted state gives non-finite outputs with OK");
                if (castor_phase(COMPONENT(runner)) == CASTOR_PHASE_STEPPING) {
                    const fmi2Status r = steps(runner, 3, STEP);
                    CHECK(r != fmi2Fatal, "steps after an accepted state");
                    CHECK(all_outputs_finite(runner, &g), "steps after an accepted state: non-finite outputs with OK");
                }
            }
            S(fmi2FreeFMUstate(decoder, &s));
        }
        /* 2. the restore routine itself (what fmi2SetFMUstate runs) on the raw bytes: the same
         *    verdict, and a refused state leaves the runner untouched */
        {
            unsigned char *runner_before = snapshot(runner, &runner_size);
            const int r = castor_state_restore(COMPONENT(runner), m, size);
            CHECK((r == CASTOR_STATUS_OK) == (st == fmi2OK), "restore and DeSerialize disagree on a %s mutation "
                  "of '%s'", kind < N_UNSIGNED ? "plain" : "re-signed", base->label);
            if (r != CASTOR_STATUS_OK)
                CHECK(same_snapshot(runner, runner_before, runner_size), "a refused restore changed the instance");
            free(runner_before);
        }
        /* 3. a handle whose bytes the host overwrote: fmi2SetFMUstate re-validates them */
        if (k % 8 == 0) {
            if (victim == NULL) S(fmi2GetFMUstate(runner, &victim));
            fmu_state *v = owned((instance *)runner, victim);
            if (v != NULL) {
                unsigned char *runner_before = snapshot(runner, &runner_size);
                unsigned char *copy = (unsigned char *)malloc(size > 0 ? size : 1);
                memcpy(copy, m, size);
                free(v->bytes);
                v->bytes = copy;
                v->size = size;
                const fmi2Status r = S(fmi2SetFMUstate(runner, victim));
                CHECK((r == fmi2OK) == (st == fmi2OK), "SetFMUstate of overwritten bytes: %s", status_name(r));
                if (r != fmi2OK)
                    CHECK(same_snapshot(runner, runner_before, runner_size), "a refused SetFMUstate changed the "
                          "instance");
                free(runner_before);
            }
        }
        free(m);
    }
    CHECK(n_unsigned == 0 || refused_unsigned == n_unsigned, "%lu of %lu unsigned corruptions were accepted",
          n_unsigned - refused_unsigned, n_unsigned);
    CHECK(same_snapshot(decoder, decoder_before, decoder_size), "DeSerialize changed the decoding instance");
    printf("corruption: %lu mutations, %lu unsigned (all refused: %s), %lu accepted (re-signed flips %lu, bytes %lu, "
           "f64 special %lu, f64 nudged %lu, field headers %lu, flags %lu, i32 %lu, splices %lu, fields from "
           "another %lu), %lu refused\n", n_total, n_unsigned, refused_unsigned == n_unsigned ? "yes" : "no",
           n_accepted, accepted_by_kind[MUT_SIGNED_FLIP], accepted_by_kind[MUT_SIGNED_BYTE],
           accepted_by_kind[MUT_F64_SPECIAL], accepted_by_kind[MUT_F64_NUDGE], accepted_by_kind[MUT_FIELD_HEADER],
           accepted_by_kind[MUT_FLAG], accepted_by_kind[MUT_I32], accepted_by_kind[MUT_SPLICE],
           accepted_by_kind[MUT_FIELD_FROM_OTHER], n_refused);
    free(decoder_before);
    fmi2FreeInstance(decoder);
    fmi2FreeInstance(runner);
}

/* ------------------------------------------------------------------ (e) long runs */

typedef struct { fmi2ValueReference vr; double value; } setting;

typedef struct {
    const char *label;
    setting parameters[12];
    int n_parameters;
    setting inputs[6];          /* set at t = 0.3 s */
    int n_inputs;
    double t_end;
    int may_discard;
} scenario;

static const scenario SCENARIOS[] = {
    {"rigid wheel (defaults)", {{0, 0}}, 0, {{CASTOR_VR_v, 30.0}}, 1, 2.0, 0},
    {"elastic tyre, saturating, damped", {{CASTOR_VR_tyre, 1}, {CASTOR_VR_alpha_sat, 0.08}, {CASTOR_VR_kappa_tyre, 2.0},
     {CASTOR_VR_C_M_alpha, 1.0}, {CASTOR_VR_y_tyre_0, 0.002}}, 5, {{CASTOR_VR_M_steer, 50.0}}, 1, 2.0, 0},
    {"friction, freeplay, steer spring", {{CASTOR_VR_M_friction, 5.0}, {CASTOR_VR_friction_rate, 0.02},
     {CASTOR_VR_K_steer, 3000.0}, {CASTOR_VR_freeplay, 0.02}, {CASTOR_VR_delta_0, 0.1}}, 5,
     {{CASTOR_VR_M_steer, -20.0}, {CASTOR_VR_F_load, 2000.0}}, 2, 2.0, 0},
    {"elastic support, moving, with the tyre", {{CASTOR_VR_rigid_lateral, 0}, {CASTOR_VR_K_lateral, 2e5},
     {CASTOR_VR_tyre, 1}, {CASTOR_VR_y_0, 0.001}, {CASTOR_VR_psi_0, 0.01}}, 5,
     {{CASTOR_VR_vy_support, 0.2}, {CASTOR_VR_ay_support, -0.5}, {CASTOR_VR_y_support, 0.002}}, 3, 2.0, 0},
    {"rigid camber, tyre, friction", {{CASTOR_VR_rigid_camber, 1}, {CASTOR_VR_tyre, 1}, {CASTOR_VR_M_friction, 2.0},
     {CASTOR_VR_K_steer, 500.0}}, 4, {{CASTOR_VR_v, 60.0}}, 1, 2.0, 0},
    {"no damper: diverges", {{CASTOR_VR_sigma, 0.0}}, 1, {{0, 0}}, 0, 2.0, 1},
};

static fmi2Status set_any(fmi2Component c, setting s)
{
    const int kind = CASTOR_VARIABLES[s.vr].kind;
    const fmi2Integer i = (fmi2Integer)s.value;
    if (kind == CASTOR_REAL) return fmi2SetReal(c, &s.vr, 1, &s.value);
    if (kind == CASTOR_INTEGER) return fmi2SetInteger(c, &s.vr, 1, &i);
    return fmi2SetBoolean(c, &s.vr, 1, &i);
}

static fmi2Component scenario_instance(const scenario *sc)
{
    fmi2Component c = new_instance(sc->label);
    for (int i = 0; i < sc->n_parameters; ++i)
        CHECK(S(set_any(c, sc->parameters[i])) == fmi2OK, "%s: parameter %d refused", sc->label, i);
    CHECK(initialize(c) == fmi2OK, "%s: initialization: %s", sc->label, last_message);
    return c;
}

static void part_e_long_runs(void)
{
    for (size_t k = 0; k < sizeof(SCENARIOS) / sizeof(SCENARIOS[0]); ++k) {
        const scenario *sc = &SCENARIOS[k];
        fmi2Component c = scenario_instance(sc);
        fmi2FMUstate mid = NULL;
        unsigned char *blob_mid = NULL;
        size_t blob_size = 0;
        const long n = (long)(sc->t_end / STEP + 0.5), n_mid = n / 2;
        fmi2Status worst = fmi2OK;
        long i;
        double end_a = NAN;
        for (i = 0; i < n; ++i) {
            const double t = i * STEP;
            if (i == 300)
                for (int j = 0; j < sc->n_inputs; ++j) S(set_any(c, sc->inputs[j]));
            if (i == n_mid) {   /* saved, and serialized for another instance */
                S(fmi2GetFMUstate(c, &mid));
                S(fmi2SerializedFMUstateSize(c, mid, &blob_size));
                blob_mid = (unsigned char *)malloc(blob_size);
                S(fmi2SerializeFMUstate(c, mid, (fmi2Byte *)blob_mid, blob_size));
            }
            const fmi2Status s = S(fmi2DoStep(c, t, STEP, fmi2False));
            ++n_steps;
            if (s > worst) worst = s;
            if (s >= fmi2Discard) break;
            fmi2Status g;
            CHECK(all_outputs_finite(c, &g) && g == fmi2OK, "%s: outputs at t = %g", sc->label, t + STEP);
        }
        if (sc->may_discard) {
            CHECK(worst == fmi2Discard, "%s: no discard (%s)", sc->label, status_name(worst));
        } else {
            CHECK(worst <= fmi2Warning && i == n, "%s: the run ended at step %ld with %s: %s", sc->label, i,
                  status_name(worst), last_message);
            end_a = get_real(c, CASTOR_VR_delta);
            /* back to the middle: the same trajectory, bit for bit, in this instance and in another */
            if (mid != NULL && S(fmi2SetFMUstate(c, mid)) == fmi2OK) {
                for (long j = n_mid; j < n; ++j) S(fmi2DoStep(c, j * STEP, STEP, fmi2False));
                const double end_b = get_real(c, CASTOR_VR_delta);
                CHECK(memcmp(&end_a, &end_b, sizeof(end_a)) == 0, "%s: restored run ends at %.17g, not %.17g",
                      sc->label, end_b, end_a);
            }
            if (blob_mid != NULL) {
                fmi2Component other = new_instance("other");
                fmi2FMUstate d = NULL;
                CHECK(S(fmi2DeSerializeFMUstate(other, (const fmi2Byte *)blob_mid, blob_size, &d)) == fmi2OK
                      && S(fmi2SetFMUstate(other, d)) == fmi2OK, "%s: the serialized state was refused", sc->label);
                for (long j = n_mid; j < n; ++j) S(fmi2DoStep(other, j * STEP, STEP, fmi2False));
                const double end_c = get_real(other, CASTOR_VR_delta);
                CHECK(memcmp(&end_a, &end_c, sizeof(end_a)) == 0, "%s: another instance ends at %.17g, not %.17g",
                      sc->label, end_c, end_a);
                S(fmi2FreeFMUstate(other, &d));
                S(fmi2Terminate(other));
                fmi2FreeInstance(other);
            }
            S(fmi2Terminate(c));
        }
        printf("run: %s: %ld steps, %s, delta(end) = %.17g\n", sc->label, i, status_name(worst), end_a);
        free(blob_mid);
        if (mid != NULL) S(fmi2FreeFMUstate(c, &mid));
        fmi2FreeInstance(c);
    }
}

/* ------------------------------------------------------------------ (f) Model Exchange */

#define NX CASTOR_N_CONTINUOUS_STATES
#define NZ CASTOR_N_EVENT_INDICATORS

static fmi2Component new_me_instance(const char *name)
{
    fmi2Component c = fmi2Instantiate(name, fmi2ModelExchange, CASTOR_GUID, "file:///nonexistent/resources",
                                      &CALLBACKS, fmi2False, fmi2False);
    CHECK(c != NULL, "fmi2Instantiate(%s, fmi2ModelExchange) returned NULL", name);
    if (c == NULL) exit(3);
    return c;
}

/* the event iteration until no new discrete states are needed; 1 when the states jumped */
static int event_iteration(fmi2Component c)
{
    fmi2EventInfo info = {fmi2True, fmi2False, fmi2False, fmi2False, fmi2False, 0.0};
    int changed = 0, passes = 0;
    while (info.newDiscreteStatesNeeded && passes++ < 10) {
        EXPECT_STATUS(fmi2NewDiscreteStates(c, &info), fmi2OK, "the event iteration");
        changed |= info.valuesOfContinuousStatesChanged == fmi2True;
    }
    CHECK(!info.newDiscreteStatesNeeded && !info.terminateSimulation && !info.nextEventTimeDefined,
          "the event iteration asks for more (the model has no discrete state, no time event)");
    return changed;
}

/* n classical Runge-Kutta steps of h from t with the events the indicators show and v jumping to
 * v_jump at step jump_at (< 0: never); the number of state events */
static int me_steps(fmi2Component c, double *t, int n, double h, int jump_at, double v_jump)
{
    static const double a[4] = {0.0, 0.5, 0.5, 1.0};
    double x[NX], y[NX], k[4][NX], z[NZ], z_old[NZ];
    int events = 0;
    EXPECT_STATUS(fmi2GetContinuousStates(c, x, NX), fmi2OK, "the states");
    EXPECT_STATUS(fmi2GetEventIndicators(c, z_old, NZ), fmi2OK, "the indicators");
    for (int i = 0; i < n; ++i) {
        for (int s = 0; s < 4; ++s) {
            for (int j = 0; j < NX; ++j) y[j] = s == 0 ? x[j] : x[j] + a[s] * h * k[s - 1][j];
            S(fmi2SetTime(c, *t + a[s] * h));
            S(fmi2SetContinuousStates(c, y, NX));
            EXPECT_STATUS(fmi2GetDerivatives(c, k[s], NX), fmi2OK, "the derivatives in a run");
        }
        for (int j = 0; j < NX; ++j) x[j] += h / 6.0 * (k[0][j] + 2.0 * k[1][j] + 2.0 * k[2][j] + k[3][j]);
        *t += h;
        ++n_steps;
        fmi2Boolean enter = fmi2True, terminate = fmi2True;
        S(fmi2SetTime(c, *t));
        S(fmi2SetContinuousStates(c, x, NX));
        EXPECT_STATUS(fmi2CompletedIntegratorStep(c, fmi2True, &enter, &terminate), fmi2OK, "a completed step");
        CHECK(!enter && !terminate, "completedIntegratorStep asks for an event or the end");
        S(fmi2GetEventIndicators(c, z, NZ));
        int crossed = 0;
        for (int j = 0; j < NZ; ++j) crossed |= (z[j] > 0.0) != (z_old[j] > 0.0);
        if (!crossed && i != jump_at) {
            memcpy(z_old, z, sizeof(z));
            continue;
        }
        events += crossed;
        EXPECT_STATUS(fmi2EnterEventMode(c), fmi2OK, "entering event mode");
        if (i == jump_at) {
            EXPECT_STATUS(fmi2SetContinuousStates(c, x, NX), fmi2Error, "setting the states in event mode");
            EXPECT_STATUS(set_real(c, CASTOR_VR_v, v_jump), fmi2OK, "an input jump in event mode");
        }
        const int changed = event_iteration(c);
        CHECK(changed == (i == jump_at), "valuesOfContinuousStatesChanged = %d at step %d (jump at %d)", changed, i,
              jump_at);
        EXPECT_STATUS(fmi2EnterContinuousTimeMode(c), fmi2OK, "back to continuous time");
        S(fmi2GetContinuousStates(c, x, NX));
        S(fmi2GetEventIndicators(c, z_old, NZ));
    }
    return events;
}

static void part_f_model_exchange(void)
{
    double x[NX + 1], dx[NX + 1], z[NZ + 1], nominal[NX + 1];
    fmi2EventInfo info;
    fmi2Boolean enter, terminate;
    size_t size;
    fmi2Component c = new_me_instance("model exchange");
    /* before initialization: the nominals only */
    EXPECT_STATUS(fmi2GetNominalsOfContinuousStates(c, nominal, NX), fmi2OK, "nominals when instantiated");
    CHECK(nominal[CASTOR_X_delta] == CASTOR_STATE_SLOTS[CASTOR_X_delta].nominal, "the nominal of delta");
    EXPECT_STATUS(fmi2GetDerivatives(c, dx, NX), fmi2Error, "derivatives when instantiated");
    EXPECT_STATUS(fmi2SetTime(c, 0.0), fmi2Error, "setting the time when instantiated");
    EXPECT_STATUS(fmi2EnterEventMode(c), fmi2Error, "event mode when instantiated");
    EXPECT_STATUS(fmi2DoStep(c, 0.0, STEP, fmi2True), fmi2Error, "doStep of Model Exchange");
    S(set_real(c, CASTOR_VR_K_steer, 800.0));
    S(set_real(c, CASTOR_VR_freeplay, 0.004));
    S(set_real(c, CASTOR_VR_alpha_sat, 0.2));
    {
        const fmi2ValueReference vr = CASTOR_VR_tyre;
        const fmi2Integer elastic = CASTOR_TYRE_ELASTIC;
        S(fmi2SetInteger(c, &vr, 1, &elastic));
    }
    CHECK(initialize(c) == fmi2OK, "Model Exchange initializes");
    CHECK(((instance *)c)->component->phase == CASTOR_PHASE_EVENT_MODE, "event mode after initialization");
    EXPECT_STATUS(fmi2NewDiscreteStates(c, NULL), fmi2Error, "a NULL event info");
    EXPECT_STATUS(fmi2NewDiscreteStates(c, &info), fmi2OK, "the initial event iteration");
    EXPECT_STATUS(fmi2CompletedIntegratorStep(c, fmi2True, &enter, &terminate), fmi2Error, "a step in event mode");
    EXPECT_STATUS(fmi2EnterContinuousTimeMode(c), fmi2OK, "continuous time");
    EXPECT_STATUS(fmi2NewDiscreteStates(c, &info), fmi2Error, "the event iteration in continuous time");
    EXPECT_STATUS(fmi2EnterContinuousTimeMode(c), fmi2Error, "continuous time twice");
    /* NULL and wrongly sized arrays, non-finite states: refused, nothing changed */
    unsigned char *before = snapshot(c, &size);
    EXPECT_STATUS(fmi2GetContinuousStates(c, NULL, NX), fmi2Error, "NULL states");
    EXPECT_STATUS(fmi2GetContinuousStates(c, x, NX + 1), fmi2Error, "too many states");
    EXPECT_STATUS(fmi2GetDerivatives(c, dx, NX - 1), fmi2Error, "too few derivatives");
    EXPECT_STATUS(fmi2GetDerivatives(c, NULL, NX), fmi2Error, "NULL derivatives");
    EXPECT_STATUS(fmi2GetEventIndicators(c, z, NZ + 1), fmi2Error, "too many indicators");
    EXPECT_STATUS(fmi2GetEventIndicators(c, NULL, NZ), fmi2Error, "NULL indicators");
    EXPECT_STATUS(fmi2GetNominalsOfContinuousStates(c, nominal, 0), fmi2Error, "no nominals");
    EXPECT_STATUS(fmi2SetContinuousStates(c, NULL, NX), fmi2Error, "NULL states set");
    EXPECT_STATUS(fmi2CompletedIntegratorStep(c, fmi2True, NULL, &terminate), fmi2Error, "NULL enterEventMode");
    EXPECT_STATUS(fmi2CompletedIntegratorStep(c, fmi2True, &enter, NULL), fmi2Error, "NULL terminateSimulation");
    EXPECT_STATUS(fmi2SetTime(c, NAN), fmi2Error, "a NaN time");
    EXPECT_STATUS(fmi2SetTime(c, INFINITY), fmi2Error, "an infinite time");
    S(fmi2GetContinuousStates(c, x, NX));
    for (size_t k = 0; k < sizeof(SPECIAL) / sizeof(SPECIAL[0]); ++k) {
        double bad[NX];
        memcpy(bad, x, sizeof(bad));
        bad[CASTOR_X_delta] = SPECIAL[k];
        const fmi2Status s = S(fmi2SetContinuousStates(c, bad, NX));
        CHECK(isfinite(SPECIAL[k]) ? s == fmi2OK : s == fmi2Error, "state delta = %g: %s", SPECIAL[k], status_name(s));
        if (s == fmi2OK) {     /* evaluated or refused, never a crash or a Fatal */
            S(fmi2GetDerivatives(c, dx, NX));
            S(fmi2GetEventIndicators(c, z, NZ));
            S(fmi2CompletedIntegratorStep(c, fmi2True, &enter, &terminate));
        }
    }
    S(fmi2SetContinuousStates(c, x, NX));
    CHECK(same_snapshot(c, before, size), "refused Model Exchange calls changed the instance");
    free(before);
    /* a host's integration through state events and an input jump, saved and restored mid-run */
    double t = 0.0;
    const int events = me_steps(c, &t, 150, 1e-3, 100, 32.0);
    CHECK(events >= 4, "only %d state events in 0.15 s of a shimmying castor with freeplay", events);
    fmi2FMUstate saved = NULL, copy = NULL;
    EXPECT_STATUS(fmi2GetFMUstate(c, &saved), fmi2OK, "saving a Model Exchange state");
    S(fmi2SerializedFMUstateSize(c, saved, &size));
    fmi2Byte *bytes = (fmi2Byte *)malloc(size);
    CHECK(bytes != NULL && S(fmi2SerializeFMUstate(c, saved, bytes, size)) == fmi2OK, "serializing it");
    double x_saved[NX], x_later[NX];
    S(fmi2GetContinuousStates(c, x_saved, NX));
    const double t_saved = t;
    me_steps(c, &t, 50, 1e-3, -1, 0.0);
    EXPECT_STATUS(fmi2SetFMUstate(c, saved), fmi2OK, "restoring it");
    S(fmi2GetContinuousStates(c, x_later, NX));
    CHECK(memcmp(x_saved, x_later, sizeof(x_saved)) == 0, "the restored states differ");
    t = t_saved;
    me_steps(c, &t, 20, 1e-3, -1, 0.0);
    fmi2Component other = new_me_instance("model exchange, restored");
    if (bytes != NULL) {
        EXPECT_STATUS(fmi2DeSerializeFMUstate(other, bytes, size, &copy), fmi2OK, "deserializing into another");
        EXPECT_STATUS(fmi2SetFMUstate(other, copy), fmi2OK, "restoring in another instance");
        t = t_saved;
        me_steps(other, &t, 20, 1e-3, -1, 0.0);
        fmi2Component cs = new_instance("co-simulation, given a Model Exchange state");
        fmi2FMUstate refused = NULL;
        EXPECT_STATUS(fmi2DeSerializeFMUstate(cs, bytes, size, &refused), fmi2Error, "an ME state in CS");
        CHECK(strstr(last_message, "is Model Exchange's") != NULL, "the refusal says why: %s", last_message);
        initialize(cs);
        unsigned char *cs_bytes = snapshot(cs, &size);
        if (cs_bytes != NULL) {
            EXPECT_STATUS(fmi2DeSerializeFMUstate(other, (fmi2Byte *)cs_bytes, size, &refused), fmi2Error,
                          "a CS state in ME");
            free(cs_bytes);
        }
        fmi2FreeInstance(cs);
    }
    free(bytes);
    S(fmi2Terminate(other));
    fmi2FreeInstance(other);
    /* a state out of the model's range ends the run with an error */
    S(fmi2GetContinuousStates(c, x, NX));
    x[CASTOR_X_delta] = 1.5;
    S(fmi2SetContinuousStates(c, x, NX));
    EXPECT_STATUS(fmi2CompletedIntegratorStep(c, fmi2True, &enter, &terminate), fmi2Error, "delta out of range");
    S(fmi2FreeFMUstate(c, &saved));
    EXPECT_STATUS(fmi2Terminate(c), fmi2OK, "terminating Model Exchange");
    EXPECT_STATUS(fmi2GetDerivatives(c, dx, NX), fmi2OK, "derivatives when terminated");
    EXPECT_STATUS(fmi2SetTime(c, 1.0), fmi2Error, "setting the time when terminated");
    fmi2FreeInstance(c);
    /* the Model Exchange calls on a NULL instance */
    EXPECT_STATUS(fmi2SetTime(NULL, 0.0), fmi2Error, "NULL instance");
    EXPECT_STATUS(fmi2GetDerivatives(NULL, dx, NX), fmi2Error, "NULL instance");
    EXPECT_STATUS(fmi2NewDiscreteStates(NULL, &info), fmi2Error, "NULL instance");
    EXPECT_STATUS(fmi2CompletedIntegratorStep(NULL, fmi2True, &enter, &terminate), fmi2Error, "NULL instance");
}

/* ------------------------------------------------------------------ main */

int main(int argc, char **argv)
{
    unsigned long seed = 1, mutations = 2000;
    const char *parts = "abcdef";
    for (int i = 1; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--seed") == 0) seed = strtoul(argv[i + 1], NULL, 10);
        else if (strcmp(argv[i], "--mutations") == 0) mutations = strtoul(argv[i + 1], NULL, 10);
        else if (strcmp(argv[i], "--parts") == 0) parts = argv[i + 1];
        else if (strcmp(argv[i], "--slow") == 0) slow = atoi(argv[i + 1]);
    }
    rng_state = seed;
    printf("component_fuzz: seed %lu, %lu mutations, parts %s%s\n", seed, mutations, parts, slow ? ", slow" : "");
    fflush(stdout);
    if (strchr(parts, 'b')) {
        part_b_null_component();
        part_b_null_arguments();
        part_b_sequences();
        part_b_matrix();
        printf("part b done: %lu calls, %.1f s\n", n_calls, (double)clock() / CLOCKS_PER_SEC);
    }
    if (strchr(parts, 'a')) {
        part_a_values();
        part_a_extremes();
        printf("part a done: %lu calls, %.1f s\n", n_calls, (double)clock() / CLOCKS_PER_SEC);
    }
    if (strchr(parts, 'd')) {
        part_d_states();
        part_d_escaping();
        part_d_derivatives();
        part_d_tyre_models();
        printf("part d done: %lu calls, %.1f s\n", n_calls, (double)clock() / CLOCKS_PER_SEC);
    }
    if (strchr(parts, 'c')) {
        make_blobs();
        part_c_regressions();
        part_c_corruption(mutations);
        for (int i = 0; i < n_blobs; ++i) free(blobs[i].bytes);
        printf("part c done: %lu calls, %.1f s\n", n_calls, (double)clock() / CLOCKS_PER_SEC);
    }
    if (strchr(parts, 'f')) {
        part_f_model_exchange();
        printf("part f done: %lu calls, %.1f s\n", n_calls, (double)clock() / CLOCKS_PER_SEC);
    }
    if (strchr(parts, 'e')) {
        part_e_long_runs();
        printf("part e done: %lu calls, %.1f s\n", n_calls, (double)clock() / CLOCKS_PER_SEC);
    }
    printf("summary checks=%lu failures=%lu calls=%lu ok=%lu warning=%lu discard=%lu error=%lu fatal=%lu "
           "messages=%lu escaped=%lu mutations=%lu accepted=%lu refused=%lu runs_after_accept=%lu steps=%lu\n",
           n_checks, n_failures, n_calls, n_status[fmi2OK], n_status[fmi2Warning], n_status[fmi2Discard],
           n_status[fmi2Error], n_status[fmi2Fatal], n_messages, n_escaped, n_mutations, n_accepted, n_refused,
           n_runs_after_accept, n_steps);
    return n_failures == 0 ? 0 : 1;
}
