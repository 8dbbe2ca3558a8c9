/* A Model Exchange host in plain C99 with POSIX's dlopen: a self-contained FMU's (VehicleNative.fmu's)
 * states integrated by the host's own classical Runge-Kutta at a fixed step, no Python anywhere
 * (tests/test_vehicle_native.py runs it under env -i and valgrind, against the FMU's co-simulation).
 *
 *   cc -std=c99 -O1 -I CSRC -o me_host me_host.c -ldl
 *   ./me_host LIBRARY GUID NX STEP STEPS EVERY [VR=VALUE ...]
 *
 * Sets the Real variables VR = VALUE before initialization, runs the event iteration, enters
 * continuous-time mode and takes STEPS steps of STEP s (fmi2SetTime, fmi2SetContinuousStates and
 * fmi2GetDerivatives at the four stages, fmi2CompletedIntegratorStep after each step), printing "t x..."
 * with 17 significant digits every EVERY steps and "end STATUS t=TIME"; exit 0 after a complete life
 * cycle (whatever the FMU's status), 2 on bad arguments or a library that cannot be loaded.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2FunctionTypes.h"

#define MAX_STATES 64

static const char *const STATUS[] = {"ok", "warning", "discard", "error", "fatal", "pending"};

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    /* printed verbatim: no directive of the FMU's text is interpreted */
    fprintf(stderr, "log %s %s [%s]: %s\n", STATUS[(unsigned)status <= 5 ? status : 5], category ? category : "?",
            name ? name : "?", message ? message : "(no message)");
}

static void *lib;
static void *bind(const char *name)
{
    void *p = dlsym(lib, name);
    if (p == NULL) fprintf(stderr, "no %s\n", name);
    return p;
}
#define BIND(type, var, name) type *var; do { void *p_ = bind(name); if (p_ == NULL) return 2; \
                                              memcpy(&var, &p_, sizeof(p_)); } while (0)

static int worst = fmi2OK;
static int ok(fmi2Status s)
{
    if ((int)s > worst) worst = (int)s;
    return s == fmi2OK || s == fmi2Warning;
}

int main(int argc, char **argv)
{
    if (argc < 7) {
        fprintf(stderr, "usage: %s LIBRARY GUID NX STEP STEPS EVERY [VR=VALUE ...]\n", argv[0]);
        return 2;
    }
    const size_t nx = (size_t)atol(argv[3]);
    const double h = atof(argv[4]);
    const long steps = atol(argv[5]), every = atol(argv[6]);
    if (nx == 0 || nx > MAX_STATES || !(h > 0.0) || steps < 1 || every < 1) return 2;
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "%s\n", dlerror());
        return 2;
    }
    BIND(fmi2InstantiateTYPE, instantiate, "fmi2Instantiate");
    BIND(fmi2FreeInstanceTYPE, free_instance, "fmi2FreeInstance");
    BIND(fmi2SetupExperimentTYPE, setup, "fmi2SetupExperiment");
    BIND(fmi2EnterInitializationModeTYPE, enter, "fmi2EnterInitializationMode");
    BIND(fmi2ExitInitializationModeTYPE, exit_init, "fmi2ExitInitializationMode");
    BIND(fmi2SetRealTYPE, set_real, "fmi2SetReal");
    BIND(fmi2NewDiscreteStatesTYPE, new_discrete_states, "fmi2NewDiscreteStates");
    BIND(fmi2EnterContinuousTimeModeTYPE, enter_continuous, "fmi2EnterContinuousTimeMode");
    BIND(fmi2GetContinuousStatesTYPE, get_states, "fmi2GetContinuousStates");
    BIND(fmi2SetContinuousStatesTYPE, set_states, "fmi2SetContinuousStates");
    BIND(fmi2GetDerivativesTYPE, get_derivatives, "fmi2GetDerivatives");
    BIND(fmi2SetTimeTYPE, set_time, "fmi2SetTime");
    BIND(fmi2CompletedIntegratorStepTYPE, completed, "fmi2CompletedIntegratorStep");
    BIND(fmi2TerminateTYPE, terminate, "fmi2Terminate");
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("me", fmi2ModelExchange, argv[2], "file:///nowhere", &callbacks, fmi2False,
                                  fmi2False);
    double t = 0.0;
    int alive = c != NULL && ok(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0)) && ok(enter(c));
    for (int i = 7; i < argc && alive; ++i) {
        unsigned vr;
        double value;
        if (sscanf(argv[i], "%u=%lf", &vr, &value) != 2) return 2;
        alive = ok(set_real(c, &vr, 1, &value));
    }
    alive = alive && ok(exit_init(c));
    fmi2EventInfo info = {fmi2True, fmi2False, fmi2False, fmi2False, fmi2False, 0.0};
    for (int k = 0; k < 100 && alive && info.newDiscreteStatesNeeded; ++k) alive = ok(new_discrete_states(c, &info));
    alive = alive && ok(enter_continuous(c));
    double x[MAX_STATES], y[MAX_STATES], k1[MAX_STATES], k2[MAX_STATES], k3[MAX_STATES], k4[MAX_STATES];
    alive = alive && ok(get_states(c, x, nx));
    for (long n = 0; n <= steps && alive; ++n) {
        if (n % every == 0) {
            printf("%.17g", t);
            for (size_t i = 0; i < nx; ++i) printf(" %.17g", x[i]);
            printf("\n");
        }
        if (n == steps) break;
        /* the host's integrator: classical Runge-Kutta through the FMU's derivatives */
        alive = ok(set_time(c, t)) && ok(set_states(c, x, nx)) && ok(get_derivatives(c, k1, nx));
        for (size_t i = 0; i < nx; ++i) y[i] = x[i] + 0.5 * h * k1[i];
        alive = alive && ok(set_time(c, t + 0.5 * h)) && ok(set_states(c, y, nx)) && ok(get_derivatives(c, k2, nx));
        for (size_t i = 0; i < nx; ++i) y[i] = x[i] + 0.5 * h * k2[i];
        alive = alive && ok(set_states(c, y, nx)) && ok(get_derivatives(c, k3, nx));
        for (size_t i = 0; i < nx; ++i) y[i] = x[i] + h * k3[i];
        alive = alive && ok(set_time(c, t + h)) && ok(set_states(c, y, nx)) && ok(get_derivatives(c, k4, nx));
        for (size_t i = 0; i < nx; ++i) x[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        t = (double)(n + 1) * h;
        fmi2Boolean event = fmi2False, stop = fmi2False;
        alive = alive && ok(set_time(c, t)) && ok(set_states(c, x, nx)) && ok(completed(c, fmi2True, &event, &stop))
                && !event && !stop;
    }
    if (c != NULL) {
        if (alive) ok(terminate(c));
        free_instance(c);
    }
    dlclose(lib);
    printf("end %s t=%.17g\n", STATUS[worst], t);
    return 0;
}
