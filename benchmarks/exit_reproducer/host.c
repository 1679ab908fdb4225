/* Minimal FMI 2.0 co-simulation host in C: no Python of its own. */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>

typedef void *fmi2Component;
typedef int fmi2Status;
typedef struct {
    void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

static void logger(void *env, const char *name, fmi2Status s, const char *cat, const char *msg, ...)
{
    fprintf(stderr, "[%s] status %d %s: %s\n", name, s, cat, msg);
}

int main(int argc, char **argv)
{
    if (argc != 8) { fprintf(stderr, "usage: host BINARY RESOURCE_URI GUID VR_Z VR_FZ Z STEPS\n"); return 2; }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    fmi2Component (*instantiate)(const char *, int, const char *, const char *,
                                 const fmi2CallbackFunctions *, int, int) = dlsym(lib, "fmi2Instantiate");
    fmi2Status (*setup)(fmi2Component, int, double, double, int, double) = dlsym(lib, "fmi2SetupExperiment");
    fmi2Status (*enter)(fmi2Component) = dlsym(lib, "fmi2EnterInitializationMode");
    fmi2Status (*leave)(fmi2Component) = dlsym(lib, "fmi2ExitInitializationMode");
    fmi2Status (*set_real)(fmi2Component, const unsigned *, size_t, const double *) = dlsym(lib, "fmi2SetReal");
    fmi2Status (*get_real)(fmi2Component, const unsigned *, size_t, double *) = dlsym(lib, "fmi2GetReal");
    fmi2Status (*do_step)(fmi2Component, double, double, int) = dlsym(lib, "fmi2DoStep");
    fmi2Status (*terminate)(fmi2Component) = dlsym(lib, "fmi2Terminate");
    void (*free_instance)(fmi2Component) = dlsym(lib, "fmi2FreeInstance");

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("host", 1 /* fmi2CoSimulation */, argv[3], argv[2], &callbacks, 0, 1);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 1; }
    unsigned vr_z = (unsigned)atoi(argv[4]), vr_fz = (unsigned)atoi(argv[5]);
    double z = atof(argv[6]), fz = 0.0, h = 1e-3;
    int steps = atoi(argv[7]);
    if (setup(c, 0, 0.0, 0.0, 0, 0.0) || enter(c) || set_real(c, &vr_z, 1, &z) || leave(c)) return 1;
    for (int k = 0; k < steps; k++)
        if (do_step(c, k * h, h, 1)) { fprintf(stderr, "fmi2DoStep failed\n"); return 1; }
    if (get_real(c, &vr_fz, 1, &fz)) return 1;
    printf("%.17g\n", fz);
    fflush(stdout);
    terminate(c);
    free_instance(c);
    printf("done\n");
    fflush(stdout);
    return 0;
}
