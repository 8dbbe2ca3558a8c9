/* A minimal FMI 2.0 co-simulation host in C: runs Castor.fmu (unzipped) without Python
 * in the host program, to show what a non-Python simulator needs.
 *
 *   cc -o castor_host castor_host.c -ldl
 *   LD_PRELOAD=/path/to/libpython3.11.so PATH=/path/to/venv/bin:$PATH \
 *       ./castor_host UNZIPPED_FMU_DIR [stop_time] [step_size]
 *
 * Prints "time delta F_lat" rows. The pythonfmu binary embeds CPython; the
 * preload makes the interpreter's symbols global (so numpy's extension
 * modules resolve them) and the venv's bin first on PATH lets the embedded
 * interpreter find the venv with numpy and scipy.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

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

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s] %d ", name, (int)status);
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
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
    memcpy(out, p, end - p);
    out[end - p] = '\0';
    return 0;
}

#define LOAD(name) name##_t name = (name##_t)dlsym(lib, #name); if (!name) { fprintf(stderr, "missing %s\n", #name); return 2; }
typedef fmi2Component (*fmi2Instantiate_t)(fmi2String, int, fmi2String, fmi2String, const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*fmi2SetupExperiment_t)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*fmi2EnterInitializationMode_t)(fmi2Component);
typedef fmi2Status (*fmi2ExitInitializationMode_t)(fmi2Component);
typedef fmi2Status (*fmi2DoStep_t)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*fmi2GetReal_t)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*fmi2Terminate_t)(fmi2Component);
typedef void (*fmi2FreeInstance_t)(fmi2Component);

int main(int argc, char **argv)
{
    if (argc < 2) { fprintf(stderr, "usage: %s UNZIPPED_FMU_DIR [stop_time] [step_size]\n", argv[0]); return 2; }
    const char *dir = argv[1];
    double stop = argc > 2 ? atof(argv[2]) : 1.0, h = argc > 3 ? atof(argv[3]) : 1e-3;
    char path[4096], guid[256], vr_delta[32], vr_flat[32], uri[4200];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    FILE *f = fopen(path, "rb");
    if (!f) { fprintf(stderr, "cannot open %s\n", path); return 2; }
    static char xml[1 << 20];
    size_t len = fread(xml, 1, sizeof xml - 1, f);
    xml[len] = '\0';
    fclose(f);
    if (find_attr(xml, "<fmiModelDescription", "guid=\"", guid, sizeof guid)
        || find_attr(xml, "name=\"delta\"", "valueReference=\"", vr_delta, sizeof vr_delta)
        || find_attr(xml, "name=\"F_lat\"", "valueReference=\"", vr_flat, sizeof vr_flat)) {
        fprintf(stderr, "modelDescription.xml lacks guid, delta or F_lat\n");
        return 2;
    }
    snprintf(path, sizeof path, "%s/binaries/linux64/Castor.so", dir);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2GetReal) LOAD(fmi2Terminate)
    LOAD(fmi2FreeInstance)

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    fmi2Component c = fmi2Instantiate("castor", 1 /* fmi2CoSimulation */, guid, uri, &callbacks, 0, 1);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 1; }
    if (fmi2SetupExperiment(c, 0, 0.0, 0.0, 1, stop) > fmi2Warning
        || fmi2EnterInitializationMode(c) > fmi2Warning || fmi2ExitInitializationMode(c) > fmi2Warning) {
        fprintf(stderr, "initialization failed\n");
        return 1;
    }
    fmi2ValueReference vrs[2] = {(fmi2ValueReference)atoi(vr_delta), (fmi2ValueReference)atoi(vr_flat)};
    fmi2Real values[2];
    long n = (long)(stop / h + 0.5);
    for (long i = 0; i <= n; ++i) {
        double t = i * h;
        fmi2GetReal(c, vrs, 2, values);
        printf("%.6f %.12e %.12e\n", t, values[0], values[1]);
        if (i < n && fmi2DoStep(c, t, h, 1) > fmi2Warning) { fprintf(stderr, "doStep failed at t = %g\n", t); return 1; }
    }
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    /* pythonfmu 0.7.0 finalizes the interpreter it started from a library destructor at
     * exit, and that teardown corrupts the heap (PythonFMU issue #229): leave without
     * running destructors once all output is written. */
    fflush(stdout);
    fflush(stderr);
    _exit(0);
}
