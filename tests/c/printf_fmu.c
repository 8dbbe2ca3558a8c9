/* A minimal FMI 2.0 co-simulation FMU (one output y = t) whose log messages carry printf
 * directives, for tests/test_c_host.py: examples/c_host/fmu_host.c must print the escaped ones
 * formatted ("%%" -> "%") and the others verbatim, never reading the arguments the FMU did not
 * pass. Not an FMU of this project: it does what a careless FMU does (passes text as the format).
 *
 *   cc -std=c99 -shared -fPIC -o PrintfFMU.so printf_fmu.c
 */
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

typedef struct {
    const fmi2CallbackFunctions *cb;    /* FMI 2.0: the host keeps it valid */
    char name[64];
    double t;
} instance;

static void say(instance *c, const char *message)
{
    if (c->cb->logger != NULL) c->cb->logger(c->cb->componentEnvironment, c->name, fmi2OK, "logAll", message);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)type; (void)guid; (void)location; (void)visible; (void)loggingOn;
    instance *c = (instance *)calloc(1, sizeof(instance));
    if (c == NULL || functions == NULL) {
        free(c);
        return NULL;
    }
    c->cb = functions;
    strncpy(c->name, name != NULL ? name : "", sizeof(c->name) - 1);
    say(c, "unescaped: x_%n%s%n%s_dir %x%x%x %p %s");          /* directives without arguments */
    say(c, "escaped: 100%% done, %%s stays, %%n too");          /* what an FMU should send */
    say(c, "mixed: 50%% and %d");                              /* one real directive: verbatim */
    say(c, "trailing %");
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean a, fmi2Real b, fmi2Real start, fmi2Boolean d, fmi2Real e)
{
    (void)a; (void)b; (void)d; (void)e;
    ((instance *)c)->t = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { say((instance *)c, "terminated at 100%%"); return fmi2OK; }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no)
{
    (void)no;
    ((instance *)c)->t = t + h;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[])
{
    for (size_t i = 0; i < n; ++i) value[i] = vr[i] == 0 ? ((instance *)c)->t : 0.0;
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[])
{
    (void)c; (void)vr; (void)n; (void)value;
    return fmi2OK;
}
