/* A plain FMI 3.0 co-simulation host in C, as examples/c_host/fmu_host.c is for FMI 2.0: it loads
 * the library with dlopen, instantiates, initializes, steps, terminates, frees the instance, unloads
 * the library and returns from main normally. It takes its types from the standard's headers
 * (fmi3FunctionTypes.h, as vendored in castor.native.csrc) and nothing else of the FMU:
 *
 *   cc -std=c99 -I CSRC -o fmi3_host fmi3_host.c -ldl
 *   ./fmi3_host UNZIPPED_FMU_DIR STOP STEP OUT1,OUT2,... [NAME=VALUE ...] [state@T] [me=N]
 *
 * NAME=VALUE sets a Float64 before initialization. state@T: before the step that starts at T [s],
 * the FMU state is got, serialized, freed, deserialized into a new handle, set, and freed (a round
 * trip that must leave the run as it was). me=N: Model Exchange instead of co-simulation, the host
 * integrating the continuous states with the classical Runge-Kutta method, N steps per output
 * interval STEP, an event iteration where an event indicator changes sign over a step (no root
 * finding: the event is handled at the step's end). Prints "time OUT1 OUT2 ..." rows (17 significant
 * digits) on stdout, every log message as "log STATUS CATEGORY: MESSAGE" on stderr (FMI 3.0 passes
 * the message as plain text: printed with "%s"), and a last line "end STATUS t=TIME", STATUS being
 * the worst status met. Exit status 0 when the run was carried out as FMI 3.0 asks, whatever the
 * FMU's status; 2 for a usage or loading problem.
 */
#define _POSIX_C_SOURCE 200809L     /* dlopen, dlsym, dlclose */
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi3FunctionTypes.h"

static const char *STATUS[] = {"ok", "warning", "discard", "error", "fatal"};

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env;
    fprintf(stderr, "log %s %s: %s\n", STATUS[status > fmi3Fatal ? fmi3Fatal : status], category,
            message != NULL ? message : "(no message)");
}

static char *read_file(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long size = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *text = malloc((size_t)size + 1);
    if (text && fread(text, 1, (size_t)size, f) != (size_t)size) { free(text); text = NULL; }
    if (text) text[size] = '\0';
    fclose(f);
    return text;
}

/* the attribute value following `key` after the first occurrence of `anchor` in text */
static int find_attr(const char *text, const char *anchor, const char *key, char *out, size_t n)
{
    const char *p = strstr(text, anchor);
    if (!p) return 1;
    p = strstr(p, key);
    if (!p) return 1;
    p += strlen(key);
    const char *end = strchr(p, '"');
    if (!end || (size_t)(end - p) >= n) return 1;
    memcpy(out, p, (size_t)(end - p));
    out[end - p] = '\0';
    return 0;
}

static int value_reference(const char *xml, const char *name, fmi3ValueReference *vr)
{
    char anchor[300], text[32];
    snprintf(anchor, sizeof anchor, "name=\"%s\"", name);
    if (find_attr(xml, anchor, "valueReference=\"", text, sizeof text)) {
        fprintf(stderr, "variable '%s' is not in modelDescription.xml\n", name);
        return 1;
    }
    *vr = (fmi3ValueReference)strtoul(text, NULL, 10);
    return 0;
}

static fmi3Status worst = fmi3OK;
static fmi3Status note(fmi3Status s) { if (s > worst) worst = s; return s; }

int main(int argc, char **argv)
{
    if (argc < 5) {
        fprintf(stderr, "usage: %s UNZIPPED_FMU_DIR STOP STEP OUT1,OUT2,... [NAME=VALUE] [state@T]\n", argv[0]);
        return 2;
    }
    const char *dir = argv[1];
    double stop = atof(argv[2]), h = atof(argv[3]), state_at = -1.0;
    int me = 0;         /* Runge-Kutta steps per output interval under Model Exchange; 0: co-simulation */
    char path[4096], token[256], model[256], resources[4200];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    char *xml = read_file(path);
    if (!xml) { fprintf(stderr, "cannot read %s\n", path); return 2; }
    if (find_attr(xml, "<fmiModelDescription", "instantiationToken=\"", token, sizeof token)
        || find_attr(xml, "<CoSimulation", "modelIdentifier=\"", model, sizeof model)) {   /* the same for ME */
        fprintf(stderr, "modelDescription.xml lacks an instantiationToken or a CoSimulation modelIdentifier\n");
        return 2;
    }
    fmi3ValueReference outputs[64], set_vr[64];
    fmi3Float64 set_value[64];
    size_t n_out = 0, n_set = 0;
    char *names = malloc(strlen(argv[4]) + 1);
    if (!names) { fprintf(stderr, "out of memory\n"); return 2; }
    memcpy(names, argv[4], strlen(argv[4]) + 1);
    for (char *tok = strtok(names, ","); tok && n_out < 64; tok = strtok(NULL, ","))
        if (value_reference(xml, tok, &outputs[n_out++])) return 2;
    free(names);
    for (int i = 5; i < argc && n_set < 64; ++i) {
        char name[256];
        if (strncmp(argv[i], "state@", 6) == 0) { state_at = atof(argv[i] + 6); continue; }
        if (strncmp(argv[i], "me=", 3) == 0) { me = atoi(argv[i] + 3); continue; }
        const char *eq = strchr(argv[i], '=');
        if (!eq) { fprintf(stderr, "setting '%s' is malformed: allowed NAME=VALUE or state@T\n", argv[i]); return 2; }
        snprintf(name, sizeof name, "%.*s", (int)(eq - argv[i]), argv[i]);
        if (value_reference(xml, name, &set_vr[n_set])) return 2;
        set_value[n_set++] = strtod(eq + 1, NULL);
    }
    free(xml);

    snprintf(path, sizeof path, "%s/binaries/x86_64-linux/%s.so", dir, model);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    /* ISO C does not convert void * to a function pointer: the symbol's address is copied (POSIX) */
#define LOAD(name) name##TYPE *name; { void *sym_ = dlsym(lib, #name); \
        if (!sym_) { fprintf(stderr, "missing %s\n", #name); return 2; } memcpy(&name, &sym_, sizeof(name)); }
    LOAD(fmi3InstantiateCoSimulation) LOAD(fmi3EnterInitializationMode) LOAD(fmi3ExitInitializationMode)
    LOAD(fmi3DoStep) LOAD(fmi3GetFloat64) LOAD(fmi3SetFloat64) LOAD(fmi3Terminate) LOAD(fmi3FreeInstance)
    LOAD(fmi3GetFMUState) LOAD(fmi3SetFMUState) LOAD(fmi3FreeFMUState) LOAD(fmi3SerializedFMUStateSize)
    LOAD(fmi3SerializeFMUState) LOAD(fmi3DeserializeFMUState) LOAD(fmi3InstantiateModelExchange)
    LOAD(fmi3GetNumberOfContinuousStates) LOAD(fmi3GetNumberOfEventIndicators) LOAD(fmi3GetContinuousStates)
    LOAD(fmi3SetContinuousStates) LOAD(fmi3GetContinuousStateDerivatives) LOAD(fmi3GetEventIndicators)
    LOAD(fmi3SetTime) LOAD(fmi3EnterEventMode) LOAD(fmi3UpdateDiscreteStates) LOAD(fmi3EnterContinuousTimeMode)
    LOAD(fmi3CompletedIntegratorStep)

    snprintf(resources, sizeof resources, "%s/resources/", dir);
    fmi3Instance c = me > 0 ? fmi3InstantiateModelExchange("host", token, resources, fmi3False, fmi3False, NULL, logger)
                     : fmi3InstantiateCoSimulation("host", token, resources, fmi3False, fmi3False, fmi3False,
                                                   fmi3False, NULL, 0, NULL, logger, NULL);
    double t = 0.0;
    int alive = c != NULL;
    if (!c) worst = fmi3Fatal;
    if (alive && n_set > 0 && note(fmi3SetFloat64(c, set_vr, n_set, set_value, n_set)) >= fmi3Error) alive = 0;
    if (alive && (note(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3True, stop)) >= fmi3Error
                  || note(fmi3ExitInitializationMode(c)) >= fmi3Error))
        alive = 0;
    /* Model Exchange: the event iteration that initialization ends in, then continuous-time mode */
    size_t nx = 0, nz = 0;
    double *x = NULL, *k = NULL, *x0 = NULL, *z = NULL, *z0 = NULL;
    fmi3Boolean again = fmi3True, stop_now = fmi3False, nominals, jumped, defined;
    fmi3Float64 next;
    if (alive && me > 0) {
        if (note(fmi3GetNumberOfContinuousStates(c, &nx)) >= fmi3Error
            || note(fmi3GetNumberOfEventIndicators(c, &nz)) >= fmi3Error) alive = 0;
        x = calloc(nx + 1, sizeof(double)); x0 = calloc(nx + 1, sizeof(double)); k = calloc(4 * nx + 1, sizeof(double));
        z = calloc(nz + 1, sizeof(double)); z0 = calloc(nz + 1, sizeof(double));
        if (!x || !x0 || !k || !z || !z0) { fprintf(stderr, "out of memory\n"); return 2; }
        while (alive && again)
            if (note(fmi3UpdateDiscreteStates(c, &again, &stop_now, &nominals, &jumped, &defined, &next)) >= fmi3Error)
                alive = 0;
        if (alive && (note(fmi3EnterContinuousTimeMode(c)) >= fmi3Error
                      || note(fmi3GetEventIndicators(c, z0, nz)) >= fmi3Error)) alive = 0;
    }
    long n = (long)(stop / h + 0.5);
    fmi3Float64 values[64];
    for (long i = 0; alive && worst < fmi3Discard && i <= n; ++i) {
        t = i * h;
        if (note(fmi3GetFloat64(c, outputs, n_out, values, n_out)) >= fmi3Error) { alive = 0; break; }
        printf("%.9f", t);
        for (size_t k = 0; k < n_out; ++k) printf(" %.17g", values[k]);
        printf("\n");
        if (i == n) break;
        if (state_at >= 0.0 && fabs(t - state_at) < 0.5 * h) {
            fmi3FMUState saved = NULL, restored = NULL;
            size_t size = 0;
            fmi3Byte *bytes = NULL;
            if (note(fmi3GetFMUState(c, &saved)) >= fmi3Error || note(fmi3SerializedFMUStateSize(c, saved, &size))
                >= fmi3Error || (bytes = malloc(size)) == NULL || note(fmi3SerializeFMUState(c, saved, bytes, size))
                >= fmi3Error || note(fmi3FreeFMUState(c, &saved)) >= fmi3Error
                || note(fmi3DeserializeFMUState(c, bytes, size, &restored)) >= fmi3Error
                || note(fmi3SetFMUState(c, restored)) >= fmi3Error || note(fmi3FreeFMUState(c, &restored)) >= fmi3Error)
                alive = 0;
            free(bytes);
            fprintf(stderr, "state round trip at t=%.9f: %lu bytes\n", t, (unsigned long)size);
        }
        fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
        fmi3Float64 last = 0.0;
        if (alive && me > 0) {      /* me Runge-Kutta steps over [t, t + h] */
            const double dt = h / me;
            for (int j = 0; alive && j < me; ++j) {
                const double t0 = t + j * dt;
                static const double STAGE[4] = {0.0, 0.5, 0.5, 1.0}, WEIGHT[4] = {1.0, 2.0, 2.0, 1.0};
                if (note(fmi3GetContinuousStates(c, x0, nx)) >= fmi3Error) { alive = 0; break; }
                for (int q = 0; alive && q < 4; ++q) {
                    for (size_t i = 0; i < nx; ++i) x[i] = x0[i] + (q ? STAGE[q] * dt * k[(q - 1) * nx + i] : 0.0);
                    if (note(fmi3SetTime(c, t0 + STAGE[q] * dt)) >= fmi3Error
                        || note(fmi3SetContinuousStates(c, x, nx)) >= fmi3Error
                        || note(fmi3GetContinuousStateDerivatives(c, k + q * nx, nx)) >= fmi3Error) alive = 0;
                }
                for (size_t i = 0; alive && i < nx; ++i) {
                    double sum = 0.0;
                    for (int q = 0; q < 4; ++q) sum += WEIGHT[q] * k[q * nx + i];
                    x[i] = x0[i] + dt / 6.0 * sum;
                }
                if (!alive || note(fmi3SetTime(c, t0 + dt)) >= fmi3Error || note(fmi3SetContinuousStates(c, x, nx))
                    >= fmi3Error || note(fmi3CompletedIntegratorStep(c, fmi3True, &event, &terminate)) >= fmi3Error
                    || note(fmi3GetEventIndicators(c, z, nz)) >= fmi3Error) { alive = 0; break; }
                int crossed = event;
                for (size_t i = 0; i < nz; ++i) crossed |= (z[i] > 0.0) != (z0[i] > 0.0);
                if (crossed) {          /* the event at the step's end */
                    again = fmi3True;
                    if (note(fmi3EnterEventMode(c)) >= fmi3Error) alive = 0;
                    while (alive && again)
                        if (note(fmi3UpdateDiscreteStates(c, &again, &stop_now, &nominals, &jumped, &defined, &next))
                            >= fmi3Error) alive = 0;
                    if (alive && note(fmi3EnterContinuousTimeMode(c)) >= fmi3Error) alive = 0;
                    fprintf(stderr, "event at t=%.9f\n", t0 + dt);
                }
                memcpy(z0, z, nz * sizeof(double));
                if (terminate || stop_now) { fprintf(stderr, "the FMU ended the simulation\n"); worst = fmi3Error; }
            }
            event = fmi3False;
        } else if (alive && note(fmi3DoStep(c, t, h, fmi3True, &event, &terminate, &early, &last)) >= fmi3Error) {
            alive = 0;
        }
        if (alive && (event || early || terminate) && worst < fmi3Discard) {
            fprintf(stderr, "doStep said event=%d early=%d terminate=%d at t=%.9f\n", event, early, terminate, t);
            worst = fmi3Error;
        }
    }
    if (worst == fmi3Fatal) alive = 0;          /* no further call after fmi3Fatal */
    else alive = c != NULL;                     /* after Discard or Error: terminate and free */
    if (alive) {
        if (worst < fmi3Error) note(fmi3Terminate(c));
        fmi3FreeInstance(c);
    }
    free(x); free(x0); free(k); free(z); free(z0);
    printf("end %s t=%.9f\n", STATUS[worst], t);
    fflush(stdout);
    if (dlclose(lib) != 0) { fprintf(stderr, "dlclose: %s\n", dlerror()); return 2; }
    return 0;
}
