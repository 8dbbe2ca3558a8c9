/* VehicleNative.fmu's C (vehicle_*.c and its FMI 2.0 glue) driven as a hostile or careless host would,
 * for the ASan/UBSan build of tests/test_sanitizers.py:
 *
 *   - every call in every phase of the life cycle: a refused one is fmi2Error and leaves the instance's
 *     serialized state byte for byte as it was;
 *   - bad values of both types for every value reference (unknown ones too), in two phases;
 *   - NULL components, arrays and handles, foreign and freed FMU states;
 *   - seeded corruptions of real serialized states (byte changes, half of them re-signed with the
 *     record's CRC-32 so that its own checks run, and truncations): a refused one changes nothing, an
 *     accepted one is restored and stepped;
 *   - a long run with random wrenches, rates and braking;
 *   - Model Exchange: every call in every phase of its life cycle (the other interface's calls too),
 *     states and arrays of every bad kind, and corruptions of a Model Exchange state.
 * Nothing may be fmi2Fatal; every log message has only doubled '%'. Prints "ok CHECKS MUTATIONS
 * ACCEPTED" and exits 0, or names the first failure and exits 1.
 *
 *   cc -std=c99 -fsanitize=address,undefined -I GUID_DIR -I CSRC vehicle_fuzz.c <vehicle sources> -lm
 *   ./vehicle_fuzz [MUTATIONS] [SEED]
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
#include "castor_guid.h"
#include "vehicle_layout.h"

static long checks;
static int failed;

#define CHECK(cond, ...) do { ++checks; if (!(cond)) { fprintf(stderr, "FAIL %s:%d: ", __FILE__, __LINE__); \
    fprintf(stderr, __VA_ARGS__); fputc('\n', stderr); failed = 1; return 1; } } while (0)

static unsigned long long rng_state = 88172645463325252ull;
static unsigned rnd(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (unsigned)(rng_state >> 11);
}

static int bad_percent;
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env; (void)name; (void)status; (void)category;
    for (const char *p = message; p && *p; ++p)
        if (*p == '%') {
            if (p[1] != '%') bad_percent = 1;
            ++p;
        }
}

static const fmi2CallbackFunctions CALLBACKS = {logger, calloc, free, NULL, NULL};

static fmi2Type interface = fmi2CoSimulation;     /* of the instances make() creates */

static fmi2Component make(void)
{
    return fmi2Instantiate("v", interface, CASTOR_GUID, "file:///nowhere", &CALLBACKS, fmi2False, fmi2True);
}

/* the instance's serialized state, malloc'ed into *bytes (size returned; 0 on failure) */
static size_t snapshot(fmi2Component c, unsigned char **bytes)
{
    fmi2FMUstate s = NULL;
    size_t size = 0;
    *bytes = NULL;
    if (fmi2GetFMUstate(c, &s) != fmi2OK) return 0;
    if (fmi2SerializedFMUstateSize(c, s, &size) == fmi2OK && (*bytes = malloc(size)) != NULL
        && fmi2SerializeFMUstate(c, s, (fmi2Byte *)*bytes, size) != fmi2OK) size = 0;
    fmi2FreeFMUstate(c, &s);
    return size;
}

static int unchanged(fmi2Component c, const unsigned char *before, size_t size, const char *what)
{
    unsigned char *after;
    const size_t n = snapshot(c, &after);
    const int same = n == size && memcmp(after, before, size) == 0;
    free(after);
    CHECK(same, "%s: a refused call changed the instance", what);
    return 0;
}

enum { P_INSTANTIATED, P_INITIALIZATION, P_STEPPING, P_STEP_FAILED, P_TERMINATED, P_ERROR, N_PHASES };

static fmi2Component in_phase(int phase)
{
    fmi2Component c = make();
    const fmi2ValueReference thrust = VEHICLE_VR_F_thrust, x_main = VEHICLE_VR_x_main;
    const double huge = -1e12, ahead = 10.0;
    if (c == NULL || phase == P_INSTANTIATED) return c;
    fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    fmi2EnterInitializationMode(c);
    if (phase == P_INITIALIZATION) return c;
    if (phase == P_ERROR) {
        fmi2SetReal(c, &x_main, 1, &ahead);
        fmi2ExitInitializationMode(c);
        return c;
    }
    fmi2ExitInitializationMode(c);
    if (interface == fmi2ModelExchange) {      /* P_STEPPING: continuous-time mode, P_STEP_FAILED: event mode */
        const double x[6] = {0.1, 0.2, 0.01, 4.0, 0.02, 0.03};
        fmi2NewDiscreteStates(c, &(fmi2EventInfo){0});
        if (phase != P_STEP_FAILED) fmi2EnterContinuousTimeMode(c);
        fmi2SetTime(c, 1e-3);
        if (phase != P_STEP_FAILED) fmi2SetContinuousStates(c, x, 6);
        if (phase == P_TERMINATED) fmi2Terminate(c);
        return c;
    }
    fmi2DoStep(c, 0.0, 1e-3, fmi2True);
    if (phase == P_STEP_FAILED || phase == P_TERMINATED) {
        fmi2SetReal(c, &thrust, 1, &huge);
        fmi2DoStep(c, 1e-3, 1e-3, fmi2True);
    }
    if (phase == P_TERMINATED) fmi2Terminate(c);
    return c;
}

#define N_CALLS 12
static fmi2Status call(fmi2Component c, int which)
{
    const fmi2ValueReference in = VEHICLE_VR_Fy_1, par = VEHICLE_VR_g, out = VEHICLE_VR_rd;
    const double value = 1.0;
    double got;
    fmi2FMUstate s = NULL;
    fmi2Status status;
    switch (which) {
    case 0: return fmi2SetupExperiment(c, fmi2True, 1e-4, 0.0, fmi2True, 1.0);
    case 1: return fmi2EnterInitializationMode(c);
    case 2: return fmi2ExitInitializationMode(c);
    case 3: return fmi2DoStep(c, fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &got) == fmi2OK ? got : 0.0, 1e-3,
                              fmi2True);
    case 4: return fmi2Terminate(c);
    case 5: return fmi2SetReal(c, &in, 1, &value);
    case 6: return fmi2SetReal(c, &par, 1, &value);
    case 7: return fmi2GetReal(c, &out, 1, &got);
    case 8:
        status = fmi2GetFMUstate(c, &s);
        fmi2FreeFMUstate(c, &s);
        return status;
    case 9: return fmi2SetupExperiment(c, fmi2False, 0.0, NAN, fmi2False, 0.0);
    case 10: return fmi2DoStep(c, 0.0, -1.0, fmi2True);
    default: return fmi2Reset(c);
    }
}

static int every_call_in_every_phase(void)
{
    for (int phase = 0; phase < N_PHASES; ++phase)
        for (int which = 0; which < N_CALLS; ++which) {
            fmi2Component c = in_phase(phase);
            unsigned char *before;
            CHECK(c != NULL, "instantiate");
            const size_t size = snapshot(c, &before);
            CHECK(size == VEHICLE_STATE_SIZE, "phase %d: a state of %lu bytes", phase, (unsigned long)size);
            const fmi2Status status = call(c, which);
            CHECK(status != fmi2Fatal && status != fmi2Pending, "phase %d call %d: status %d", phase, which, status);
            if (status == fmi2Error && unchanged(c, before, size, "every call")) return 1;
            free(before);
            fmi2FreeInstance(c);
        }
    return 0;
}

#define N_ME_CALLS 14
static fmi2Status me_call(fmi2Component c, int which)
{
    double x[8] = {0.1, 0.2, 0.01, 4.0, 0.02, 0.03, 0.0, 0.0};
    const double bad[6] = {0.0, NAN, 0.0, 4.0, 0.0, 0.0};
    fmi2EventInfo info;
    fmi2Boolean a, b;
    switch (which) {
    case 0: return fmi2SetTime(c, 2e-3);
    case 1: return fmi2SetTime(c, NAN);
    case 2: return fmi2SetContinuousStates(c, x, 6);
    case 3: return fmi2SetContinuousStates(c, bad, 6);
    case 4: return fmi2SetContinuousStates(c, x, 7);
    case 5: return fmi2GetDerivatives(c, x, 6);
    case 6: return fmi2GetContinuousStates(c, x, 5);
    case 7: return fmi2GetNominalsOfContinuousStates(c, x, 6);
    case 8: return fmi2GetEventIndicators(c, x, 1);
    case 9: return fmi2EnterEventMode(c);
    case 10: return fmi2NewDiscreteStates(c, &info);
    case 11: return fmi2EnterContinuousTimeMode(c);
    case 12: return fmi2CompletedIntegratorStep(c, fmi2True, &a, &b);
    default: return fmi2DoStep(c, 0.0, 1e-3, fmi2True);
    }
}

/* Model Exchange: every call (both interfaces') in every phase; a refused one changes nothing */
static int model_exchange(void)
{
    interface = fmi2ModelExchange;
    for (int phase = 0; phase < N_PHASES; ++phase)
        for (int which = 0; which < N_ME_CALLS + N_CALLS; ++which) {
            fmi2Component c = in_phase(phase);
            unsigned char *before;
            CHECK(c != NULL, "instantiate for Model Exchange");
            const size_t size = snapshot(c, &before);
            const fmi2Status status = which < N_ME_CALLS ? me_call(c, which) : call(c, which - N_ME_CALLS);
            CHECK(status != fmi2Fatal && status != fmi2Pending, "ME phase %d call %d: status %d", phase, which,
                  status);
            if (status == fmi2Error && unchanged(c, before, size, "Model Exchange call")) return 1;
            free(before);
            fmi2FreeInstance(c);
        }
    /* the NULL arrays and the other interface's instance */
    fmi2Component c = in_phase(P_STEPPING);
    CHECK(fmi2GetDerivatives(c, NULL, 6) == fmi2Error && fmi2SetContinuousStates(c, NULL, 6) == fmi2Error
          && fmi2NewDiscreteStates(c, NULL) == fmi2Error, "ME NULL arrays");
    fmi2FreeInstance(c);
    interface = fmi2CoSimulation;
    c = in_phase(P_STEPPING);
    double x[6];
    CHECK(fmi2SetTime(c, 0.5) == fmi2Error && fmi2GetContinuousStates(c, x, 6) == fmi2Error, "ME calls in CS");
    fmi2FreeInstance(c);
    return 0;
}

static int bad_values(void)
{
    static const double values[] = {NAN, INFINITY, -INFINITY, 1e308, -1e308, -1.0, 0.0, 0.5, 1.0, 2.0, 3.0, 1e-300};
    for (int phase = P_INSTANTIATED; phase <= P_STEPPING; phase += 2)
        for (fmi2ValueReference vr = 0; vr < VEHICLE_N_VARIABLES + 3; ++vr)
            for (size_t k = 0; k < sizeof(values) / sizeof(values[0]); ++k) {
                fmi2Component c = in_phase(phase);
                unsigned char *before;
                const size_t size = snapshot(c, &before);
                const fmi2Integer whole = isfinite(values[k]) && fabs(values[k]) < 2e9 ? (fmi2Integer)values[k] : -7;
                fmi2Status a = fmi2SetReal(c, &vr, 1, &values[k]);
                if (a == fmi2Error && unchanged(c, before, size, "setReal")) return 1;
                fmi2Status b = fmi2SetInteger(c, &vr, 1, &whole);
                CHECK(a <= fmi2Error && b <= fmi2Error, "vr %u: status %d %d", vr, a, b);
                double out[VEHICLE_N_OUTPUTS];
                fmi2ValueReference outputs[VEHICLE_N_OUTPUTS];
                for (int i = 0; i < VEHICLE_N_OUTPUTS; ++i) outputs[i] = VEHICLE_VR_X + (fmi2ValueReference)i;
                if (fmi2GetReal(c, outputs, VEHICLE_N_OUTPUTS, out) == fmi2OK)
                    for (int i = 0; i < VEHICLE_N_OUTPUTS; ++i) CHECK(isfinite(out[i]), "output %d not finite", i);
                free(before);
                fmi2FreeInstance(c);
            }
    return 0;
}

static int null_arguments(void)
{
    const fmi2ValueReference vr = VEHICLE_VR_X;
    double x;
    fmi2FMUstate s = NULL;
    size_t size;
    CHECK(fmi2Instantiate("v", fmi2CoSimulation, CASTOR_GUID, NULL, NULL, fmi2False, fmi2False) == NULL, "NULL cb");
    CHECK(fmi2Instantiate(NULL, fmi2CoSimulation, CASTOR_GUID, NULL, &CALLBACKS, fmi2False, fmi2False) == NULL, "name");
    CHECK(fmi2Instantiate("v", fmi2CoSimulation, "{nope}", NULL, &CALLBACKS, fmi2False, fmi2False) == NULL, "guid");
    CHECK(fmi2Instantiate("v", (fmi2Type)7, CASTOR_GUID, NULL, &CALLBACKS, fmi2False, fmi2False) == NULL, "type");
    CHECK(fmi2GetReal(NULL, &vr, 1, &x) == fmi2Error && fmi2DoStep(NULL, 0, 1, 0) == fmi2Error, "NULL component");
    fmi2FreeInstance(NULL);
    fmi2Component c = in_phase(P_STEPPING), other = in_phase(P_STEPPING);
    CHECK(fmi2GetReal(c, NULL, 1, &x) == fmi2Error && fmi2GetReal(c, &vr, 1, NULL) == fmi2Error, "NULL arrays");
    CHECK(fmi2SetReal(c, NULL, 1, &x) == fmi2Error && fmi2SetInteger(c, &vr, 1, NULL) == fmi2Error, "NULL set");
    CHECK(fmi2GetFMUstate(c, NULL) == fmi2Error && fmi2SetFMUstate(c, NULL) == fmi2Error, "NULL state");
    CHECK(fmi2GetFMUstate(other, &s) == fmi2OK, "other's state");
    CHECK(fmi2SetFMUstate(c, s) == fmi2Error && fmi2SerializedFMUstateSize(c, s, &size) == fmi2Error, "foreign");
    CHECK(fmi2FreeFMUstate(other, &s) == fmi2OK && s == NULL, "free");
    CHECK(fmi2DeSerializeFMUstate(c, NULL, 0, &s) == fmi2Error && s == NULL, "NULL bytes");
    CHECK(fmi2GetBoolean(c, &vr, 1, NULL) == fmi2Error && fmi2GetString(c, &vr, 1, NULL) == fmi2Error, "no bools");
    fmi2FreeInstance(c);
    fmi2FreeInstance(other);
    return 0;
}

static void resign(unsigned char *b, size_t size)
{
    unsigned crc = 0xFFFFFFFFu;
    for (size_t i = 28; i < size; ++i) {
        crc ^= b[i];
        for (int k = 0; k < 8; ++k) crc = (crc & 1u) ? (crc >> 1) ^ 0xEDB88320u : crc >> 1;
    }
    crc ^= 0xFFFFFFFFu;
    for (int i = 0; i < 4; ++i) b[24 + i] = (unsigned char)(crc >> (8 * i));
}

static int mutations(long count, long *accepted)
{
    fmi2Component c = in_phase(P_STEPPING);
    const fmi2ValueReference wrench[3] = {VEHICLE_VR_Fy_1, VEHICLE_VR_dMz_1, VEHICLE_VR_M_brake};
    const double values[3] = {120.0, -40.0, 900.0};
    fmi2SetReal(c, wrench, 3, values);
    fmi2DoStep(c, 1e-3, 1e-3, fmi2True);
    unsigned char *real, *before;
    const size_t size = snapshot(c, &real);
    CHECK(size == VEHICLE_STATE_SIZE, "a real state");
    unsigned char *blob = malloc(size + 8);
    for (long m = 0; m < count; ++m) {
        memcpy(blob, real, size);
        size_t n = size;
        const unsigned kind = rnd() % 8;
        if (kind == 0) {
            n = rnd() % size;
        } else {
            for (unsigned k = 0, changes = 1 + rnd() % 4; k < changes; ++k) {
                const size_t at = kind == 1 ? rnd() % 28 : 28 + rnd() % (size - 28);
                blob[at] = kind < 4 ? (unsigned char)rnd() : (unsigned char)(blob[at] ^ (1u << (rnd() % 8)));
            }
            if (kind >= 2 && (rnd() & 1u)) resign(blob, size);
        }
        const size_t before_size = snapshot(c, &before);
        fmi2FMUstate s = NULL;
        const fmi2Status status = fmi2DeSerializeFMUstate(c, (const fmi2Byte *)blob, n, &s);
        CHECK(status == fmi2OK || status == fmi2Error, "mutation %ld: status %d", m, status);
        if (status == fmi2Error) {
            CHECK(s == NULL, "mutation %ld: a refused record gave a handle", m);
            if (unchanged(c, before, before_size, "deserialize")) return 1;
        } else {
            ++*accepted;
            CHECK(fmi2SetFMUstate(c, s) == fmi2OK, "mutation %ld: an accepted record not restored", m);
            double t = 0.0, out[VEHICLE_N_OUTPUTS];
            fmi2ValueReference outputs[VEHICLE_N_OUTPUTS];
            for (int i = 0; i < VEHICLE_N_OUTPUTS; ++i) outputs[i] = VEHICLE_VR_X + (fmi2ValueReference)i;
            fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &t);
            const fmi2Status step = fmi2DoStep(c, t, 1e-3, fmi2True);
            CHECK(step <= fmi2Error, "mutation %ld: step status %d", m, step);
            if (fmi2GetReal(c, outputs, VEHICLE_N_OUTPUTS, out) == fmi2OK)
                for (int i = 0; i < VEHICLE_N_OUTPUTS; ++i) CHECK(isfinite(out[i]), "mutation %ld: output %d", m, i);
            fmi2FreeFMUstate(c, &s);
            fmi2Reset(c);        /* back to a known instance for the next record */
            fmi2FreeInstance(c);
            c = in_phase(P_STEPPING);
        }
        free(before);
    }
    free(blob);
    free(real);
    fmi2FreeInstance(c);
    return 0;
}

static int long_run(void)
{
    fmi2Component c = in_phase(P_STEPPING);
    const fmi2ValueReference vr[7] = {VEHICLE_VR_Fx_1, VEHICLE_VR_Fy_1, VEHICLE_VR_Mz_1, VEHICLE_VR_dFy_1,
                                      VEHICLE_VR_Fy_2, VEHICLE_VR_dMz_2, VEHICLE_VR_M_brake};
    double t = 1e-3, values[7], out;
    const fmi2ValueReference rd = VEHICLE_VR_rd;
    for (int n = 0; n < 5000; ++n) {
        for (int i = 0; i < 7; ++i) values[i] = ((double)(rnd() % 2001) - 1000.0);
        CHECK(fmi2SetReal(c, vr, 7, values) == fmi2OK, "set at step %d", n);
        CHECK(fmi2DoStep(c, t, 1e-3, fmi2True) == fmi2OK, "step %d", n);
        t += 1e-3;
        CHECK(fmi2GetReal(c, &rd, 1, &out) == fmi2OK && isfinite(out), "rd at step %d", n);
    }
    CHECK(fmi2Terminate(c) == fmi2OK, "terminate");
    fmi2FreeInstance(c);
    return 0;
}

int main(int argc, char **argv)
{
    const long count = argc > 1 ? atol(argv[1]) : 2000;
    if (argc > 2) rng_state ^= (unsigned long long)atoll(argv[2]) * 0x9E3779B97F4A7C15ull;
    long accepted = 0;
    if (every_call_in_every_phase() || bad_values() || null_arguments() || mutations(count, &accepted) || long_run()
        || model_exchange())
        return 1;
    interface = fmi2ModelExchange;      /* corruptions of a Model Exchange state (in continuous-time mode) */
    if (mutations(count / 4, &accepted)) return 1;
    if (bad_percent) {
        fprintf(stderr, "FAIL: a log message has an undoubled '%%'\n");
        return 1;
    }
    printf("ok %ld %ld %ld\n", checks, count, accepted);
    return failed;
}
