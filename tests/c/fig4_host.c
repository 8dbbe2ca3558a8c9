/* The Fig. 4 case (defaults, v = 40 m/s, 1 s in steps of 1 ms), or another configuration, in
 * CastorNative.fmu's binary, loaded the way a Windows host loads it (LoadLibrary, GetProcAddress)
 * when compiled with mingw-w64, and with dlopen elsewhere, so that the win64 DLL under wine and
 * the linux64 library run the same host code (tests/test_native_platforms.py and
 * benchmarks/bench_platforms.py compare them).
 *
 *   x86_64-w64-mingw32-gcc -std=c99 -O2 -static -I CSRC -o fig4_host.exe fig4_host.c
 *   wine64 fig4_host.exe 'Z:\path\binaries\win64\CastorNative.dll' '{GUID}' [SETTING...]
 *   cc -std=c99 -O2 -I CSRC -o fig4_host fig4_host.c -ldl
 *   ./fig4_host /path/binaries/linux64/CastorNative.so '{GUID}' [SETTING...]
 *
 * A SETTING is h=STEP (s, default 1e-3), n=STEPS (default 1000), or rVR=VALUE, iVR=VALUE, bVR=0|1:
 * a Real, Integer or Boolean variable set by value reference before initialization (a parameter,
 * or an input then held). Prints "platform NAME", a "set" line per setting with the value as set
 * (%a: the exact bits, so both platforms can be seen to set the same), then "t delta delta_dot psi
 * psi_dot F_lat F_normal M_A_z energy" rows with 17 significant digits (they read back to the same
 * doubles), after a complete run a "derivatives" line (fmi2GetDirectionalDerivative of those outputs
 * along F_load, then along v, then fmi2GetRealOutputDerivatives of order 1, 17 digits each), and
 * "end STATUS t=TIME". Exit status 0 after a complete FMI life cycle (whatever the
 * FMU's status), 2 when the library or a function cannot be loaded or a setting is malformed.
 */
#define __USE_MINGW_ANSI_STDIO 1    /* mingw-w64: C99 printf (exact %.17g), not msvcrt's */
#define _POSIX_C_SOURCE 200809L
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "castor_layout.h"          /* the value references */
#include "fmi2FunctionTypes.h"       /* the function types only: a host declares no FMI function */

#ifdef _WIN32
#include <windows.h>
typedef HMODULE library;
static library open_library(const char *path) { return LoadLibraryA(path); }
static void *symbol(library lib, const char *name)
{
    FARPROC p = GetProcAddress(lib, name);
    void *address;
    memcpy(&address, &p, sizeof(address));
    return address;
}
static int close_library(library lib) { return FreeLibrary(lib) ? 0 : 1; }
#define PLATFORM "win64"
#else
#include <dlfcn.h>
typedef void *library;
static library open_library(const char *path)
{
    library lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) fprintf(stderr, "%s\n", dlerror());
    return lib;
}
static void *symbol(library lib, const char *name) { return dlsym(lib, name); }
static int close_library(library lib) { return dlclose(lib); }
#define PLATFORM "linux64"
#endif

static const char *const STATUS[] = {"ok", "warning", "discard", "error", "fatal", "pending"};

static int only_escaped_percents(const char *message)
{
    for (const char *p = message; *p != '\0'; ++p)
        if (*p == '%') {
            if (p[1] != '%') return 0;
            ++p;
        }
    return 1;
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    fprintf(stderr, "log %s %s [%s]: ", STATUS[(unsigned)status <= 5 ? status : 5], category ? category : "?",
            name ? name : "?");
    if (message != NULL && only_escaped_percents(message)) {
        va_list args;
        va_start(args, message);
        vfprintf(stderr, message, args);
        va_end(args);
    } else {
        fprintf(stderr, "%s", message ? message : "(no message)");
    }
    fprintf(stderr, "\n");
}

static fmi2Status worst = fmi2OK;

static fmi2Status note(fmi2Status s)
{
    if (s > worst) worst = s;
    return s;
}

#define LOAD(name) \
    name##TYPE *name; \
    { \
        void *address_ = symbol(lib, #name); \
        if (address_ == NULL) { fprintf(stderr, "missing %s\n", #name); return 2; } \
        memcpy(&name, &address_, sizeof(name)); \
    }

int main(int argc, char **argv)
{
    if (argc < 3) {
        fprintf(stderr, "usage: %s LIBRARY GUID\n", argv[0]);
        return 2;
    }
    library lib = open_library(argv[1]);
    if (lib == NULL) {
        fprintf(stderr, "cannot load %s\n", argv[1]);
        return 2;
    }
    LOAD(fmi2GetVersion) LOAD(fmi2GetTypesPlatform) LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationMode) LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2GetReal)
    LOAD(fmi2SetReal) LOAD(fmi2SetInteger) LOAD(fmi2SetBoolean) LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)
    LOAD(fmi2GetDirectionalDerivative) LOAD(fmi2GetRealOutputDerivatives)
    const fmi2ValueReference outputs[] = {CASTOR_VR_delta, CASTOR_VR_delta_dot, CASTOR_VR_psi, CASTOR_VR_psi_dot,
                                          CASTOR_VR_F_lat, CASTOR_VR_F_normal, CASTOR_VR_M_A_z, CASTOR_VR_energy};
    enum { N_OUT = sizeof(outputs) / sizeof(outputs[0]) };
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    double h = 1e-3;
    long n = 1000;
    double t = 0.0;
    printf("platform %s fmi %s %s\n", PLATFORM, fmi2GetVersion(), fmi2GetTypesPlatform());
    fmi2Component c = fmi2Instantiate("fig4", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
    if (c == NULL) worst = fmi2Fatal;
    for (int a = 3; c != NULL && a < argc; ++a) {
        const char *arg = argv[a], *equals = strchr(arg, '=');
        char *end = NULL;
        if (equals == NULL || equals[1] == '\0') {
            fprintf(stderr, "setting %d is not NAME=VALUE\n", a - 2);
            return 2;
        }
        const double value = strtod(equals + 1, &end);
        if (*end != '\0') {
            fprintf(stderr, "setting %d has no number after '='\n", a - 2);
            return 2;
        }
        if (strncmp(arg, "h=", 2) == 0) {
            h = value;
        } else if (strncmp(arg, "n=", 2) == 0) {
            n = (long)value;
        } else {
            const fmi2ValueReference vr = (fmi2ValueReference)strtoul(arg + 1, &end, 10);
            if (end != equals || (arg[0] != 'r' && arg[0] != 'i' && arg[0] != 'b')) {
                fprintf(stderr, "setting %d is not h=, n=, rVR=, iVR= or bVR=\n", a - 2);
                return 2;
            }
            if (arg[0] == 'r') {
                note(fmi2SetReal(c, &vr, 1, &value));
            } else if (arg[0] == 'i') {
                const fmi2Integer k = (fmi2Integer)value;
                note(fmi2SetInteger(c, &vr, 1, &k));
            } else {
                const fmi2Boolean b = value != 0.0;
                note(fmi2SetBoolean(c, &vr, 1, &b));
            }
        }
        printf("set %.*s %a\n", (int)(equals - arg), arg, value);
    }
    int alive = c != NULL && worst < fmi2Error
                && note(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, n * h)) < fmi2Error
                && note(fmi2EnterInitializationMode(c)) < fmi2Error && note(fmi2ExitInitializationMode(c)) < fmi2Error;
    for (long i = 0; alive && i <= n; ++i) {
        fmi2Real values[N_OUT];
        t = i * h;
        if (note(fmi2GetReal(c, outputs, N_OUT, values)) >= fmi2Error) break;
        printf("%.9f", t);
        for (int k = 0; k < N_OUT; ++k) printf(" %.17g", values[k]);
        printf("\n");
        if (i == n || note(fmi2DoStep(c, t, h, fmi2True)) >= fmi2Discard) break;
    }
    if (alive && worst < fmi2Error) {   /* the derivatives at the end: along F_load, along v, in time */
        const fmi2ValueReference knowns[] = {CASTOR_VR_F_load, CASTOR_VR_v};
        const fmi2Integer orders[N_OUT] = {1, 1, 1, 1, 1, 1, 1, 1};
        const fmi2Real one = 1.0;
        fmi2Real values[3][N_OUT];
        int ok = 1;
        for (int k = 0; k < 2; ++k)
            ok = ok && note(fmi2GetDirectionalDerivative(c, outputs, N_OUT, &knowns[k], 1, &one, values[k])) == fmi2OK;
        ok = ok && note(fmi2GetRealOutputDerivatives(c, outputs, N_OUT, orders, values[2])) == fmi2OK;
        if (ok) {
            printf("derivatives");
            for (int k = 0; k < 3; ++k)
                for (int j = 0; j < N_OUT; ++j) printf(" %.17g", values[k][j]);
            printf("\n");
        }
    }
    if (c != NULL && worst != fmi2Fatal) {
        if (worst < fmi2Error) note(fmi2Terminate(c));
        fmi2FreeInstance(c);
    }
    printf("end %s t=%.9f\n", STATUS[worst], t);
    fflush(stdout);
    return close_library(lib) == 0 ? 0 : 2;
}
