/* fmi2Instantiate with the arguments that crashed pythonfmu's stock export layer:
 * a resource URI of the FMU root, a missing folder, a NULL location, a NULL instance
 * name, a non-UTF-8 instance name, all-NULL callbacks. Each must return NULL (or a
 * usable instance, for NULL callbacks) without crashing; the host then unloads the
 * library and returns normally. Prints one line per case: "CASE null|instance".
 *
 *   cc -o instantiate_edges instantiate_edges.c -ldl
 *   ./instantiate_edges UNZIPPED_FMU_DIR GUID
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

typedef void *fmi2Component;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef struct {
    void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;
typedef fmi2Component (*instantiate_t)(const char *, int, const char *, const char *,
                                       const fmi2CallbackFunctions *, int, int);
typedef void (*free_t)(fmi2Component);

static void logger(void *env, const char *name, fmi2Status status, const char *category, const char *message, ...)
{
    (void)env;
    (void)name;
    fprintf(stderr, "log %d %s: %s\n", (int)status, category, message);   /* category dereferenced */
}

int main(int argc, char **argv)
{
    if (argc < 3) { fprintf(stderr, "usage: %s UNZIPPED_FMU_DIR GUID\n", argv[0]); return 2; }
    char path[4096], resources[4200], root[4200], missing[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/Castor.so", argv[1]);
    snprintf(resources, sizeof resources, "file://%s/resources", argv[1]);
    snprintf(root, sizeof root, "file://%s", argv[1]);
    snprintf(missing, sizeof missing, "file://%s/no_such_folder", argv[1]);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    instantiate_t instantiate = (instantiate_t)dlsym(lib, "fmi2Instantiate");
    free_t free_instance = (free_t)dlsym(lib, "fmi2FreeInstance");
    fmi2CallbackFunctions callbacks = {logger, NULL, NULL, NULL, NULL};
    fmi2CallbackFunctions none = {NULL, NULL, NULL, NULL, NULL};
    struct { const char *label, *name, *uri; const fmi2CallbackFunctions *cb; } cases[] = {
        {"fmu_root", "a", root, &callbacks},
        {"missing_folder", "b", missing, &callbacks},
        {"null_location", "c", NULL, &callbacks},
        {"null_name", NULL, resources, &callbacks},
        {"non_utf8_name", "\xff\xfe\xfa", resources, &callbacks},
        {"null_callbacks", "d", resources, &none},
        {"valid", "e", resources, &callbacks},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; ++i) {
        fmi2Component c = instantiate(cases[i].name, 1, argv[2], cases[i].uri, cases[i].cb, 0, 0);
        printf("%s %s\n", cases[i].label, c ? "instance" : "null");
        fflush(stdout);
        if (c) free_instance(c);
    }
    if (dlclose(lib) != 0) { fprintf(stderr, "dlclose: %s\n", dlerror()); return 2; }
    return 0;
}
