/* A system of self-contained FMUs (an SSP's: VehicleNative.fmu and CastorNative.fmu) co-simulated by a
 * Jacobi master in plain C99 with POSIX's dlopen: no Python anywhere (tests/test_vehicle_native.py runs
 * it under env -i and valgrind, and compares it with castor.cosim.masters' Jacobi master).
 *
 *   cc -std=c99 -O1 -I CSRC -o system_host system_host.c -ldl
 *   ./system_host PLAN
 *
 * PLAN is a text file of lines, which the test writes from the SSP (every name resolved to a value
 * reference):
 *   fmu NAME LIBRARY GUID RESOURCE_URI       a component (at most 4), instantiated in this order
 *   param NAME r|i VR VALUE                  a parameter, set before initialization
 *   link FROM VR TO VR                       a connection: FROM's output to TO's (Real) input
 *   record NAME VR                           a Real printed in every row
 *   run STEP STEPS
 * The components are initialized in plan order, each with the inputs of the links from those already
 * initialized (as castor.cosim.masters does: the vehicle first, then each castor at the vehicle's
 * outputs); then the links are applied in order until no linked value changes by more than 1e-13
 * (relative, at most 30 passes); then each Jacobi step sets every input from the outputs at t_n and
 * steps every component. Prints "t value ..." rows with 17 significant digits and "end STATUS t=TIME";
 * exit 0 after a complete life cycle (whatever the FMUs' status), 2 on a malformed plan or a library
 * that cannot be loaded.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2FunctionTypes.h"

#define MAX_FMUS 4
#define MAX_ITEMS 256
#define CONSISTENT 1e-13
#define PASSES 30

typedef struct {
    char name[64];
    void *lib;
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2TerminateTYPE *terminate;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2DoStepTYPE *do_step;
} fmu;

typedef struct { int fmu; char kind; unsigned vr; double value; } param;
typedef struct { int from; unsigned from_vr; int to; unsigned to_vr; double value; } link;
typedef struct { int fmu; unsigned vr; } record;

static fmu FMUS[MAX_FMUS];
static param PARAMS[MAX_ITEMS];
static link LINKS[MAX_ITEMS];
static record RECORDS[MAX_ITEMS];
static int n_fmus, n_params, n_links, n_records;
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
    fputc('\n', stderr);
}

static int find(const char *name)
{
    for (int i = 0; i < n_fmus; ++i)
        if (strcmp(FMUS[i].name, name) == 0) return i;
    fprintf(stderr, "plan: no fmu named %s\n", name);
    return -1;
}

static void *bind(fmu *f, const char *name)
{
    void *p = dlsym(f->lib, name);
    if (p == NULL) fprintf(stderr, "%s: no %s\n", f->name, name);
    return p;
}

static int load(fmu *f, const char *path)
{
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (f->lib == NULL) {
        fprintf(stderr, "%s\n", dlerror());
        return 1;
    }
    /* POSIX: a data pointer converts to a function pointer through memcpy */
#define BIND(field, symbol) do { void *p = bind(f, symbol); if (p == NULL) return 1; \
                                 memcpy(&f->field, &p, sizeof(p)); } while (0)
    BIND(instantiate, "fmi2Instantiate");
    BIND(free_instance, "fmi2FreeInstance");
    BIND(setup, "fmi2SetupExperiment");
    BIND(enter, "fmi2EnterInitializationMode");
    BIND(exit_init, "fmi2ExitInitializationMode");
    BIND(terminate, "fmi2Terminate");
    BIND(set_real, "fmi2SetReal");
    BIND(get_real, "fmi2GetReal");
    BIND(set_integer, "fmi2SetInteger");
    BIND(do_step, "fmi2DoStep");
    return 0;
}

static int worst = fmi2OK;

static int ok(fmi2Status status)
{
    if ((int)status > worst) worst = (int)status;
    return status == fmi2OK || status == fmi2Warning;
}

/* the links' values from their sources now; returns the largest relative change */
static double read_links(void)
{
    double change = 0.0;
    for (int i = 0; i < n_links; ++i) {
        link *l = &LINKS[i];
        double value = NAN;
        if (!ok(FMUS[l->from].get_real(FMUS[l->from].c, &l->from_vr, 1, &value))) return INFINITY;
        change = fmax(change, fabs(value - l->value) / (1.0 + fabs(l->value)));
        l->value = value;
    }
    return change;
}

static int set_links(int to)
{
    for (int i = 0; i < n_links; ++i)
        if (LINKS[i].to == to && !ok(FMUS[to].set_real(FMUS[to].c, &LINKS[i].to_vr, 1, &LINKS[i].value))) return 1;
    return 0;
}

int main(int argc, char **argv)
{
    double step = 0.0;
    long steps = 0;
    char line[1024];
    if (argc != 2) {
        fprintf(stderr, "usage: %s PLAN\n", argv[0]);
        return 2;
    }
    FILE *plan = fopen(argv[1], "r");
    if (plan == NULL) {
        fprintf(stderr, "cannot read %s\n", argv[1]);
        return 2;
    }
    static char guids[MAX_FMUS][128], uris[MAX_FMUS][1024];
    while (fgets(line, sizeof(line), plan) != NULL) {
        char a[64], b[64], path[1024];
        unsigned vr, vr2;
        double value;
        char kind;
        if (sscanf(line, "fmu %63s %1023s %127s %1023s", a, path, guids[n_fmus < MAX_FMUS ? n_fmus : 0],
                   uris[n_fmus < MAX_FMUS ? n_fmus : 0]) == 4) {
            if (n_fmus == MAX_FMUS) return 2;
            snprintf(FMUS[n_fmus].name, sizeof(FMUS[n_fmus].name), "%s", a);
            if (load(&FMUS[n_fmus], path)) return 2;
            ++n_fmus;
        } else if (sscanf(line, "param %63s %c %u %lf", a, &kind, &vr, &value) == 4) {
            if (n_params == MAX_ITEMS || (PARAMS[n_params].fmu = find(a)) < 0) return 2;
            PARAMS[n_params].kind = kind;
            PARAMS[n_params].vr = vr;
            PARAMS[n_params++].value = value;
        } else if (sscanf(line, "link %63s %u %63s %u", a, &vr, b, &vr2) == 4) {
            if (n_links == MAX_ITEMS || (LINKS[n_links].from = find(a)) < 0 || (LINKS[n_links].to = find(b)) < 0)
                return 2;
            LINKS[n_links].from_vr = vr;
            LINKS[n_links].to_vr = vr2;
            LINKS[n_links++].value = 0.0;
        } else if (sscanf(line, "record %63s %u", a, &vr) == 2) {
            if (n_records == MAX_ITEMS || (RECORDS[n_records].fmu = find(a)) < 0) return 2;
            RECORDS[n_records++].vr = vr;
        } else if (sscanf(line, "run %lf %ld", &step, &steps) == 2) {
        } else if (line[0] != '\n' && line[0] != '#') {
            fprintf(stderr, "plan: cannot read the line %s", line);
            return 2;
        }
    }
    fclose(plan);
    if (n_fmus == 0 || !(step > 0.0) || steps <= 0) return 2;
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    int alive = 1;
    int instantiated = 0;
    for (int i = 0; i < n_fmus && alive; ++i) {
        fmu *f = &FMUS[i];
        f->c = f->instantiate(f->name, fmi2CoSimulation, guids[i], uris[i], &callbacks, fmi2False, fmi2False);
        if (f->c == NULL) {
            alive = 0;
            break;
        }
        instantiated = i + 1;
        alive = ok(f->setup(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0)) && ok(f->enter(f->c));
        for (int k = 0; k < n_params && alive; ++k) {
            const param *p = &PARAMS[k];
            if (p->fmu != i) continue;
            if (p->kind == 'i') {
                const fmi2Integer x = (fmi2Integer)p->value;
                alive = ok(f->set_integer(f->c, &p->vr, 1, &x));
            } else {
                alive = ok(f->set_real(f->c, &p->vr, 1, &p->value));
            }
        }
        /* the inputs from the components already initialized */
        for (int k = 0; k < n_links && alive; ++k)
            if (LINKS[k].to == i && LINKS[k].from < i) {
                fmu *s = &FMUS[LINKS[k].from];
                alive = ok(s->get_real(s->c, &LINKS[k].from_vr, 1, &LINKS[k].value))
                        && ok(f->set_real(f->c, &LINKS[k].to_vr, 1, &LINKS[k].value));
            }
        alive = alive && ok(f->exit_init(f->c));
    }
    /* consistent connections at the start */
    if (alive) read_links();
    for (int pass = 0; pass < PASSES && alive; ++pass) {
        for (int i = 0; i < n_fmus && alive; ++i) alive = !set_links(i);
        const double change = read_links();
        alive = alive && isfinite(change);
        if (change < CONSISTENT) break;
    }
    double t = 0.0;
    for (long n = 0; n <= steps && alive; ++n) {
        printf("%.17g", t);
        for (int k = 0; k < n_records; ++k) {
            double value = NAN;
            alive = alive && ok(FMUS[RECORDS[k].fmu].get_real(FMUS[RECORDS[k].fmu].c, &RECORDS[k].vr, 1, &value));
            printf(" %.17g", value);
        }
        printf("\n");
        if (n == steps || !alive) break;
        /* Jacobi: every input from the outputs at t_n, then every component steps */
        alive = isfinite(read_links());
        for (int i = 0; i < n_fmus && alive; ++i) alive = !set_links(i) && ok(FMUS[i].do_step(FMUS[i].c, t, step,
                                                                                                  fmi2True));
        if (alive) t += step;        /* the time as a master sums it (castor.host.runner) */
    }
    for (int i = 0; i < instantiated; ++i) {
        if (alive) ok(FMUS[i].terminate(FMUS[i].c));
        FMUS[i].free_instance(FMUS[i].c);
    }
    for (int i = 0; i < n_fmus; ++i) dlclose(FMUS[i].lib);
    printf("end %s t=%.17g\n", STATUS[worst], t);
    return 0;
}
