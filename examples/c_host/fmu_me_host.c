/* A plain FMI 2.0 Model Exchange host in C: it integrates CastorNative.fmu's continuous states
 * itself (the classical Runge-Kutta method at a fixed step), watches the event indicators, runs the
 * event iteration where one changes sign or an input is scheduled to jump, calls
 * fmi2CompletedIntegratorStep after every step, then terminates, frees the instance, unloads the
 * library and returns from main normally. C99 and POSIX's dlopen:
 *
 *   cc -std=c99 -o fmu_me_host fmu_me_host.c -ldl -lm
 *   ./fmu_me_host UNZIPPED_FMU_DIR STOP STEP OUT1,OUT2,... [NAME=VALUE ...] [NAME@T=VALUE ...]
 *
 * NAME=VALUE sets a Real before initialization; NAME@T=VALUE sets it in event mode at the first step
 * boundary at or after T [s] (an input jump: the FMU projects the velocities by its impulse law).
 * Prints "time OUT1 OUT2 ..." rows after every step (17 significant digits), "event T" for each
 * event, every log message on stderr (formatted only when each '%' is a "%%", as fmu_host.c does),
 * and "end STATUS t=TIME", STATUS the worst FMI status met. Exit status 0 when the run followed the
 * standard's sequence whatever the FMU's status, 2 for a usage or loading problem.
 *
 * An event is located to the step in which an indicator changes sign (no root finding): a host that
 * needs event times to a tolerance (fmpy's CVode) locates them; this one shows the call sequence.
 */
#define _POSIX_C_SOURCE 200809L     /* dlopen, dlsym, dlclose */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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
typedef struct {
    fmi2Boolean newDiscreteStatesNeeded, terminateSimulation, nominalsOfContinuousStatesChanged,
        valuesOfContinuousStatesChanged, nextEventTimeDefined;
    fmi2Real nextEventTime;
} fmi2EventInfo;

static const char *STATUS[] = {"ok", "warning", "discard", "error", "fatal", "pending"};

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
    fprintf(stderr, "log %s %s [%s]: ", STATUS[status < 0 || status > 5 ? 5 : status], category, name ? name : "?");
    if (message == NULL) {
        fprintf(stderr, "(no message)");
    } else if (only_escaped_percents(message)) {
        va_list args;
        va_start(args, message);
        vfprintf(stderr, message, args);
        va_end(args);
    } else {
        fprintf(stderr, "%s", message);
    }
    fprintf(stderr, "\n");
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

static int value_reference(const char *xml, const char *name, fmi2ValueReference *vr)
{
    char anchor[300], text[32];
    snprintf(anchor, sizeof anchor, "name=\"%s\"", name);
    if (find_attr(xml, anchor, "valueReference=\"", text, sizeof text)) {
        fprintf(stderr, "variable '%s' is not in modelDescription.xml\n", name);
        return 1;
    }
    *vr = (fmi2ValueReference)strtoul(text, NULL, 10);
    return 0;
}

/* the number in the attribute key of the root element (numberOfEventIndicators) or 0 */
static size_t count_attr(const char *xml, const char *key)
{
    char text[32];
    return find_attr(xml, "<fmiModelDescription", key, text, sizeof text) ? 0 : (size_t)strtoul(text, NULL, 10);
}

/* the continuous states: the <Unknown> elements of <Derivatives> */
static size_t count_states(const char *xml)
{
    const char *p = strstr(xml, "<Derivatives>"), *end = p ? strstr(p, "</Derivatives>") : NULL;
    size_t n = 0;
    for (const char *q = p; q && end && (q = strstr(q + 1, "<Unknown")) != NULL && q < end;) ++n;
    return n;
}

typedef struct { fmi2ValueReference vr; double time; double value; int done; } Setting;

typedef fmi2Component (*fmi2Instantiate_t)(fmi2String, int, fmi2String, fmi2String, const fmi2CallbackFunctions *,
                                           fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*fmi2SetupExperiment_t)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*fmi2Component_t)(fmi2Component);
typedef fmi2Status (*fmi2Values_t)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*fmi2SetValues_t)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef fmi2Status (*fmi2Vector_t)(fmi2Component, fmi2Real *, size_t);
typedef fmi2Status (*fmi2SetVector_t)(fmi2Component, const fmi2Real *, size_t);
typedef fmi2Status (*fmi2SetTime_t)(fmi2Component, fmi2Real);
typedef fmi2Status (*fmi2NewDiscreteStates_t)(fmi2Component, fmi2EventInfo *);
typedef fmi2Status (*fmi2CompletedIntegratorStep_t)(fmi2Component, fmi2Boolean, fmi2Boolean *, fmi2Boolean *);
typedef void (*fmi2FreeInstance_t)(fmi2Component);

static fmi2Status worst = fmi2OK;
static int note(fmi2Status s) { if (s > worst) worst = s; return s >= fmi2Error; }

#define MAX_N 64

int main(int argc, char **argv)
{
    if (argc < 5) {
        fprintf(stderr, "usage: %s UNZIPPED_FMU_DIR STOP STEP OUT1,OUT2,... [NAME=VALUE] [NAME@T=VALUE]\n", argv[0]);
        return 2;
    }
    const char *dir = argv[1];
    const double stop = atof(argv[2]), h = atof(argv[3]);
    char path[4096], guid[256], model[256], uri[4200];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    char *xml = read_file(path);
    if (!xml) { fprintf(stderr, "cannot read %s\n", path); return 2; }
    if (find_attr(xml, "<fmiModelDescription", "guid=\"", guid, sizeof guid)
        || find_attr(xml, "<ModelExchange", "modelIdentifier=\"", model, sizeof model)) {
        fprintf(stderr, "modelDescription.xml lacks a guid or a ModelExchange modelIdentifier\n");
        return 2;
    }
    const size_t nx = count_states(xml), nz = count_attr(xml, "numberOfEventIndicators=\"");
    if (nx == 0 || nx > MAX_N || nz > MAX_N || !(h > 0.0) || !(stop >= 0.0)) {
        fprintf(stderr, "%lu states, %lu event indicators, step %g, stop %g: not supported\n", (unsigned long)nx,
                (unsigned long)nz, h, stop);
        return 2;
    }
    fmi2ValueReference outputs[MAX_N];
    size_t n_out = 0;
    char *names = malloc(strlen(argv[4]) + 1);
    if (!names) { fprintf(stderr, "out of memory\n"); return 2; }
    memcpy(names, argv[4], strlen(argv[4]) + 1);
    for (char *tok = strtok(names, ","); tok && n_out < MAX_N; tok = strtok(NULL, ","))
        if (value_reference(xml, tok, &outputs[n_out++])) { free(names); free(xml); return 2; }
    free(names);
    Setting settings[MAX_N];
    int n_set = 0;
    for (int i = 5; i < argc && n_set < MAX_N; ++i) {
        char name[256];
        const char *eq = strchr(argv[i], '='), *at = strchr(argv[i], '@');
        if (!eq) { fprintf(stderr, "setting '%s' is malformed: allowed NAME=VALUE or NAME@T=VALUE\n", argv[i]); return 2; }
        const char *end = (at && at < eq) ? at : eq;
        snprintf(name, sizeof name, "%.*s", (int)(end - argv[i]), argv[i]);
        Setting *s = &settings[n_set++];
        if (value_reference(xml, name, &s->vr)) { free(xml); return 2; }
        s->time = (at && at < eq) ? atof(at + 1) : -INFINITY;
        s->value = strtod(eq + 1, NULL);
        s->done = 0;
    }
    free(xml);

    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, model);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
#define LOAD(type, name) type name; { void *sym_ = dlsym(lib, #name); \
        if (!sym_) { fprintf(stderr, "missing %s\n", #name); return 2; } memcpy(&name, &sym_, sizeof(name)); }
    LOAD(fmi2Instantiate_t, fmi2Instantiate) LOAD(fmi2SetupExperiment_t, fmi2SetupExperiment)
    LOAD(fmi2Component_t, fmi2EnterInitializationMode) LOAD(fmi2Component_t, fmi2ExitInitializationMode)
    LOAD(fmi2Values_t, fmi2GetReal) LOAD(fmi2SetValues_t, fmi2SetReal)
    LOAD(fmi2Component_t, fmi2Terminate) LOAD(fmi2FreeInstance_t, fmi2FreeInstance)
    LOAD(fmi2SetTime_t, fmi2SetTime) LOAD(fmi2SetVector_t, fmi2SetContinuousStates)
    LOAD(fmi2Vector_t, fmi2GetContinuousStates) LOAD(fmi2Vector_t, fmi2GetDerivatives)
    LOAD(fmi2Vector_t, fmi2GetEventIndicators) LOAD(fmi2Component_t, fmi2EnterEventMode)
    LOAD(fmi2NewDiscreteStates_t, fmi2NewDiscreteStates) LOAD(fmi2Component_t, fmi2EnterContinuousTimeMode)
    LOAD(fmi2CompletedIntegratorStep_t, fmi2CompletedIntegratorStep)

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    fmi2Component c = fmi2Instantiate("host", 0 /* fmi2ModelExchange */, guid, uri, &callbacks, 0, 0);
    double t = 0.0, x[MAX_N], k[4][MAX_N], y[MAX_N], z[MAX_N], z_old[MAX_N];
    fmi2Real values[MAX_N];
    fmi2EventInfo info;
    int alive = c != NULL, failed = c == NULL;
    if (!c) worst = fmi2Fatal;
    for (int i = 0; alive && i < n_set; ++i)
        if (settings[i].time == -INFINITY) {
            settings[i].done = 1;
            if (note(fmi2SetReal(c, &settings[i].vr, 1, &settings[i].value))) failed = 1;
        }
    if (!failed && (note(fmi2SetupExperiment(c, 0, 0.0, 0.0, 1, stop)) || note(fmi2EnterInitializationMode(c))
                    || note(fmi2ExitInitializationMode(c))))
        failed = 1;
    /* the initial event iteration, then continuous time */
    info.newDiscreteStatesNeeded = 1;
    info.terminateSimulation = 0;
    while (!failed && info.newDiscreteStatesNeeded && !info.terminateSimulation)
        if (note(fmi2NewDiscreteStates(c, &info))) failed = 1;
    if (!failed && (note(fmi2EnterContinuousTimeMode(c)) || note(fmi2GetContinuousStates(c, x, nx))
                    || note(fmi2GetEventIndicators(c, z_old, nz))))
        failed = 1;
    const long n = (long)(stop / h + 0.5);
    for (long i = 0; !failed && i <= n; ++i) {
        t = i * h;
        if (note(fmi2GetReal(c, outputs, n_out, values))) { failed = 1; break; }
        printf("%.9f", t);
        for (size_t j = 0; j < n_out; ++j) printf(" %.17g", values[j]);
        printf("\n");
        if (i == n || info.terminateSimulation) break;
        /* one step of the classical Runge-Kutta method from (t, x) */
        static const double a[4] = {0.0, 0.5, 0.5, 1.0};
        for (int s = 0; s < 4 && !failed; ++s) {
            for (size_t j = 0; j < nx; ++j) y[j] = s == 0 ? x[j] : x[j] + a[s] * h * k[s - 1][j];
            if (note(fmi2SetTime(c, t + a[s] * h)) || note(fmi2SetContinuousStates(c, y, nx))
                || note(fmi2GetDerivatives(c, k[s], nx)))
                failed = 1;
        }
        if (failed) break;
        for (size_t j = 0; j < nx; ++j) x[j] += h / 6.0 * (k[0][j] + 2.0 * k[1][j] + 2.0 * k[2][j] + k[3][j]);
        const double t_next = (i + 1) * h;
        fmi2Boolean enter = 0, terminate = 0;
        if (note(fmi2SetTime(c, t_next)) || note(fmi2SetContinuousStates(c, x, nx))
            || note(fmi2CompletedIntegratorStep(c, 1, &enter, &terminate)) || note(fmi2GetEventIndicators(c, z, nz))) {
            failed = 1;
            break;
        }
        int state_event = 0, input_event = 0;
        for (size_t j = 0; j < nz; ++j) state_event |= (z[j] > 0.0) != (z_old[j] > 0.0);
        for (int s = 0; s < n_set; ++s) input_event |= !settings[s].done && settings[s].time <= t_next + 1e-12;
        if (terminate) info.terminateSimulation = 1;
        if (!(enter || state_event || input_event)) {
            memcpy(z_old, z, sizeof(double) * nz);
            continue;
        }
        printf("event %.9f\n", t_next);
        if (note(fmi2EnterEventMode(c))) { failed = 1; break; }
        for (int s = 0; s < n_set && !failed; ++s)
            if (!settings[s].done && settings[s].time <= t_next + 1e-12) {
                settings[s].done = 1;
                if (note(fmi2SetReal(c, &settings[s].vr, 1, &settings[s].value))) failed = 1;
            }
        info.newDiscreteStatesNeeded = 1;
        info.valuesOfContinuousStatesChanged = 0;
        int changed = 0;
        while (!failed && info.newDiscreteStatesNeeded && !info.terminateSimulation) {
            if (note(fmi2NewDiscreteStates(c, &info))) failed = 1;
            changed |= info.valuesOfContinuousStatesChanged;
        }
        if (failed || note(fmi2EnterContinuousTimeMode(c))) { failed = 1; break; }
        if ((changed && note(fmi2GetContinuousStates(c, x, nx))) || note(fmi2GetEventIndicators(c, z_old, nz))) {
            failed = 1;
            break;
        }
    }
    if (worst != fmi2Fatal && c != NULL) {      /* after Error: no terminate, but free */
        if (worst < fmi2Error) note(fmi2Terminate(c));
        fmi2FreeInstance(c);
    }
    printf("end %s t=%.9f\n", STATUS[worst], t);
    fflush(stdout);
    if (dlclose(lib) != 0) { fprintf(stderr, "dlclose: %s\n", dlerror()); return 2; }
    return 0;
}
