/* A timing host for CastorNative.fmu (unzipped): the calls a C simulator makes, timed, nothing printed
 * while the clock runs. Used by bench_native.py.
 *
 *   cc -O2 -o native_timing_host native_timing_host.c -ldl
 *   ./native_timing_host UNZIPPED_FMU_DIR MODEL_IDENTIFIER GUID STOP STEP RUNS VR1,VR2,...
 *
 * Each run instantiates, sets up (stop time STOP), initializes, then makes STOP/STEP doSteps of STEP,
 * reading the outputs VR1,VR2,... at every communication point (the start included), as fmpy's
 * simulate_fmu does, terminates and frees. Prints one line per run:
 *
 *   run TOTAL_S STEPS_S VALUE
 *
 * TOTAL_S from fmi2Instantiate through fmi2FreeInstance, STEPS_S the doStep/getReal loop alone, VALUE
 * the first output at the end (a check that the run computed the same numbers). With RUNS = 0 it makes
 * one run per line read from stdin, until its end (a benchmark interleaves it with other workers).
 * Exit status 0, or 1 when a call did not return fmi2OK, 2 for a usage or loading problem.
 */
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*fmi2Instantiate_t)(fmi2String, int, fmi2String, fmi2String, const fmi2CallbackFunctions *,
                                           fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*fmi2SetupExperiment_t)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*fmi2Component_t)(fmi2Component);
typedef fmi2Status (*fmi2DoStep_t)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*fmi2GetReal_t)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef void (*fmi2FreeInstance_t)(fmi2Component);

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    fprintf(stderr, "log %d %s [%s]: %s\n", (int)status, category ? category : "", name ? name : "", message);
}

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

#define MAX_OUT 256

int main(int argc, char **argv)
{
    if (argc != 8) {
        fprintf(stderr, "usage: %s UNZIPPED_FMU_DIR MODEL_IDENTIFIER GUID STOP STEP RUNS VR1,VR2,...\n", argv[0]);
        return 2;
    }
    const char *dir = argv[1], *model = argv[2], *guid = argv[3];
    double stop = atof(argv[4]), h = atof(argv[5]);
    int runs = atoi(argv[6]);
    fmi2ValueReference vrs[MAX_OUT];
    size_t n_out = 0;
    char *list = strdup(argv[7]);
    for (char *tok = strtok(list, ","); tok && n_out < MAX_OUT; tok = strtok(NULL, ","))
        vrs[n_out++] = (fmi2ValueReference)strtoul(tok, NULL, 10);
    free(list);
    if (n_out == 0 || runs < 0 || !(h > 0) || !(stop > 0)) { fprintf(stderr, "bad arguments\n"); return 2; }

    char path[4096], uri[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, model);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
#define LOAD(type, name) type name = (type)dlsym(lib, #name); if (!name) { fprintf(stderr, "missing %s\n", #name); return 2; }
    LOAD(fmi2Instantiate_t, fmi2Instantiate) LOAD(fmi2SetupExperiment_t, fmi2SetupExperiment)
    LOAD(fmi2Component_t, fmi2EnterInitializationMode) LOAD(fmi2Component_t, fmi2ExitInitializationMode)
    LOAD(fmi2DoStep_t, fmi2DoStep) LOAD(fmi2GetReal_t, fmi2GetReal)
    LOAD(fmi2Component_t, fmi2Terminate) LOAD(fmi2FreeInstance_t, fmi2FreeInstance)

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    long n = (long)(stop / h + 0.5);
    fmi2Real values[MAX_OUT];
    int failed = 0;
    char line[64];
    for (int r = 0; (runs == 0 ? fgets(line, sizeof line, stdin) != NULL : r < runs) && !failed; ++r) {
        double t0 = now();
        fmi2Component c = fmi2Instantiate("timing", 1 /* fmi2CoSimulation */, guid, uri, &callbacks, 0, 0);
        if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 1; }
        failed |= fmi2SetupExperiment(c, 0, 0.0, 0.0, 1, stop) != fmi2OK;
        failed |= fmi2EnterInitializationMode(c) != fmi2OK;
        failed |= fmi2ExitInitializationMode(c) != fmi2OK;
        double t1 = now();
        failed |= fmi2GetReal(c, vrs, n_out, values) != fmi2OK;
        for (long i = 0; i < n && !failed; ++i) {
            failed |= fmi2DoStep(c, (double)i * h, h, 1) != fmi2OK;
            failed |= fmi2GetReal(c, vrs, n_out, values) != fmi2OK;
        }
        double t2 = now();
        failed |= fmi2Terminate(c) != fmi2OK;
        fmi2FreeInstance(c);
        double t3 = now();
        printf("run %.9e %.9e %.17g\n", t3 - t0, t2 - t1, values[0]);
        fflush(stdout);
    }
    dlclose(lib);
    return failed ? 1 : 0;
}
