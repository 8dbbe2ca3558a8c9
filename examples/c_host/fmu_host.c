/* A plain FMI 2.0 co-simulation host in C, the way simulators use an FMU: it
 * loads the library, instantiates, initializes, steps, terminates, frees the
 * instance, unloads the library and returns from main normally (no _exit).
 * It runs any of this project's FMUs (unzipped). C99 and POSIX's dlopen:
 *
 *   cc -std=c99 -o fmu_host fmu_host.c -ldl
 *   ./fmu_host UNZIPPED_FMU_DIR STOP STEP OUT1,OUT2,... [NAME=VALUE ...] [NAME@T=VALUE ...]
 *
 * CastorNative.fmu needs nothing else (it runs with an empty environment,
 * env -i). Castor.fmu (pythonfmu) needs Python in the host process, no package:
 *
 *   LD_PRELOAD=/path/to/libpython3.11.so ./fmu_host ...
 *
 * (its export layer takes the interpreter's symbols from the process; any shared
 * libpython of Python 3.10 or later). Chassis.fmu's slave imports numpy and scipy:
 * put the bin of a venv that has them first on PATH, so that the embedded
 * interpreter finds that venv:
 *
 *   LD_PRELOAD=/path/to/libpython3.11.so PATH=/path/to/venv/bin:$PATH ./fmu_host ...
 *
 * NAME=VALUE sets a Real before initialization; NAME@T=VALUE sets it before the
 * first step that starts at or after T [s]. Prints "time OUT1 OUT2 ..." rows on
 * stdout (values with 17 significant digits: they read back to the same
 * doubles), every log message as "log STATUS CATEGORY [INSTANCE]: MESSAGE" on
 * stderr (the logger dereferences the category: a NULL one would crash here, as
 * it does in C++ hosts), and a last line "end STATUS t=TIME" on stdout, STATUS
 * being the worst FMI status met (ok, warning, discard, error, fatal).
 *
 * Log messages: an FMI 2.0 logger receives the message as a printf format with
 * its arguments (the varargs), so an FMU writes a literal '%' as "%%" (this
 * project's FMUs escape every '%' of text they did not write themselves). The
 * host cannot know how many arguments an FMU passed, so it formats a message
 * only when every '%' in it is a "%%"; any other directive ("%s", "%n", ...)
 * would read arguments that were never passed, and such a message is printed
 * verbatim instead: an FMU cannot make this host crash or disclose memory.
 *
 * Exit status: 0 when the run was carried out as the FMI 2.0 standard asks,
 * whatever the FMU's status (after fmi2Discard or fmi2Error the host stops
 * stepping, terminates and frees; after fmi2Fatal it calls no other function
 * of the FMU, as the standard says, and unloads the library); 2 for a usage or
 * loading problem.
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

static const char *STATUS[] = {"ok", "warning", "discard", "error", "fatal", "pending"};

/* 1 when every '%' of the message is part of a "%%": formatting it reads no argument */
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
    size_t n = strlen(category);            /* deliberately dereferenced */
    fprintf(stderr, "log %s %.*s [%s]: ", STATUS[status < 0 || status > 5 ? 5 : status], (int)n, category,
            name ? name : "?");
    if (message == NULL) {
        fprintf(stderr, "(no message)");
    } else if (only_escaped_percents(message)) {
        va_list args;
        va_start(args, message);
        vfprintf(stderr, message, args);    /* "%%" becomes '%'; no argument is read */
        va_end(args);
    } else {
        fprintf(stderr, "%s", message);     /* directives the host cannot honour: the text as it is */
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

typedef struct { fmi2ValueReference vr; double time; double value; int done; } Setting;

typedef fmi2Component (*fmi2Instantiate_t)(fmi2String, int, fmi2String, fmi2String, const fmi2CallbackFunctions *,
                                           fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*fmi2SetupExperiment_t)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*fmi2Component_t)(fmi2Component);
typedef fmi2Status (*fmi2DoStep_t)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*fmi2Values_t)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*fmi2SetValues_t)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef void (*fmi2FreeInstance_t)(fmi2Component);

static fmi2Status worst = fmi2OK;
static fmi2Status note(fmi2Status s) { if (s > worst) worst = s; return s; }

int main(int argc, char **argv)
{
    if (argc < 5) {
        fprintf(stderr, "usage: %s UNZIPPED_FMU_DIR STOP STEP OUT1,OUT2,... [NAME=VALUE] [NAME@T=VALUE]\n", argv[0]);
        return 2;
    }
    const char *dir = argv[1];
    double stop = atof(argv[2]), h = atof(argv[3]);
    char path[4096], guid[256], model[256], uri[4200];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    char *xml = read_file(path);
    if (!xml) { fprintf(stderr, "cannot read %s\n", path); return 2; }
    if (find_attr(xml, "<fmiModelDescription", "guid=\"", guid, sizeof guid)
        || find_attr(xml, "<CoSimulation", "modelIdentifier=\"", model, sizeof model)) {
        fprintf(stderr, "modelDescription.xml lacks a guid or a CoSimulation modelIdentifier\n");
        return 2;
    }

    fmi2ValueReference outputs[64];
    size_t n_out = 0;
    char *names = malloc(strlen(argv[4]) + 1);
    if (!names) { fprintf(stderr, "out of memory\n"); return 2; }
    memcpy(names, argv[4], strlen(argv[4]) + 1);
    for (char *tok = strtok(names, ","); tok && n_out < 64; tok = strtok(NULL, ","))
        if (value_reference(xml, tok, &outputs[n_out++])) return 2;
    free(names);
    Setting settings[64];
    int n_set = 0;
    for (int i = 5; i < argc && n_set < 64; ++i) {
        char name[256];
        const char *eq = strchr(argv[i], '='), *at = strchr(argv[i], '@');
        if (!eq) { fprintf(stderr, "setting '%s' is malformed: allowed NAME=VALUE or NAME@T=VALUE\n", argv[i]); return 2; }
        const char *end = (at && at < eq) ? at : eq;
        snprintf(name, sizeof name, "%.*s", (int)(end - argv[i]), argv[i]);
        Setting *s = &settings[n_set++];
        if (value_reference(xml, name, &s->vr)) return 2;
        s->time = (at && at < eq) ? atof(at + 1) : -INFINITY;
        s->value = strtod(eq + 1, NULL);
        s->done = 0;
    }
    free(xml);

    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, model);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    /* ISO C does not convert void * to a function pointer: the symbol's address is copied (POSIX) */
#define LOAD(type, name) type name; { void *sym_ = dlsym(lib, #name); \
        if (!sym_) { fprintf(stderr, "missing %s\n", #name); return 2; } memcpy(&name, &sym_, sizeof(name)); }
    LOAD(fmi2Instantiate_t, fmi2Instantiate) LOAD(fmi2SetupExperiment_t, fmi2SetupExperiment)
    LOAD(fmi2Component_t, fmi2EnterInitializationMode) LOAD(fmi2Component_t, fmi2ExitInitializationMode)
    LOAD(fmi2DoStep_t, fmi2DoStep) LOAD(fmi2Values_t, fmi2GetReal) LOAD(fmi2SetValues_t, fmi2SetReal)
    LOAD(fmi2Component_t, fmi2Terminate) LOAD(fmi2FreeInstance_t, fmi2FreeInstance)

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    fmi2Component c = fmi2Instantiate("host", 1 /* fmi2CoSimulation */, guid, uri, &callbacks, 0, 0);
    double t = 0.0;
    int alive = c != NULL;      /* FMI functions may still be called */
    if (!c) worst = fmi2Fatal;
    for (int i = 0; alive && i < n_set; ++i)
        if (settings[i].time == -INFINITY) {
            settings[i].done = 1;
            if (note(fmi2SetReal(c, &settings[i].vr, 1, &settings[i].value)) >= fmi2Error) alive = 0;
        }
    if (alive && (note(fmi2SetupExperiment(c, 0, 0.0, 0.0, 1, stop)) >= fmi2Error
                  || note(fmi2EnterInitializationMode(c)) >= fmi2Error
                  || note(fmi2ExitInitializationMode(c)) >= fmi2Error))
        alive = 0;
    long n = (long)(stop / h + 0.5);
    fmi2Real values[64];
    for (long i = 0; alive && worst < fmi2Discard && i <= n; ++i) {
        t = i * h;
        if (note(fmi2GetReal(c, outputs, n_out, values)) >= fmi2Error) { alive = 0; break; }
        printf("%.9f", t);
        for (size_t k = 0; k < n_out; ++k) printf(" %.17g", values[k]);
        printf("\n");
        if (i == n) break;
        for (int s = 0; s < n_set; ++s)
            if (!settings[s].done && settings[s].time <= t + 1e-12) {
                settings[s].done = 1;
                if (note(fmi2SetReal(c, &settings[s].vr, 1, &settings[s].value)) >= fmi2Error) alive = 0;
            }
        if (alive && note(fmi2DoStep(c, t, h, 1)) >= fmi2Error) alive = 0;
    }
    if (worst == fmi2Fatal) alive = 0;          /* FMI 2.0: no further call after fmi2Fatal */
    else alive = c != NULL;                     /* after Discard or Error: terminate and free */
    if (alive) {
        if (worst < fmi2Error) note(fmi2Terminate(c));
        fmi2FreeInstance(c);
    }
    printf("end %s t=%.9f\n", STATUS[worst], t);
    fflush(stdout);
    if (dlclose(lib) != 0) { fprintf(stderr, "dlclose: %s\n", dlerror()); return 2; }
    return 0;
}
