/* A minimal non-Python FMI 2.0 co-simulation host, as a C or C++ master would be: dlopen, instantiate, step, read.
 *
 * usage: c_host BINARY RESOURCE_URI GUID N_STEPS STEP_SIZE_S VR...
 * Prints every message the FMU logs ("log <status> <message>"), then one line "values v1 v2 ..." with the Real
 * outputs VR... after the last step. Exit codes: 0 ok, 2 dlopen/dlsym failed, 3 fmi2Instantiate returned NULL,
 * 4 an FMI call failed, 5 a value is not finite.
 */

#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    (void)instance;
    (void)category;
    va_list args;
    va_start(args, message);
    printf("log %d ", (int)status);
    vprintf(message, args);
    printf("\n");
    va_end(args);
    fflush(stdout);
}

#define CHECK(call)                                                      \
    if ((call) > fmi2Warning) {                                          \
        printf("failed: %s\n", #call);                                   \
        return 4;                                                        \
    }

int main(int argc, char** argv)
{
    if (argc < 7) {
        fprintf(stderr, "usage: %s BINARY RESOURCE_URI GUID N_STEPS STEP_SIZE_S VR...\n", argv[0]);
        return 1;
    }
    void* lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        printf("dlopen failed: %s\n", dlerror());
        return 2;
    }
#define LOAD(name)                                                      \
    name##TYPE* name = (name##TYPE*)dlsym(lib, #name);                  \
    if (name == NULL) {                                                 \
        printf("dlsym failed: %s\n", #name);                            \
        return 2;                                                       \
    }
    LOAD(fmi2Instantiate)
    LOAD(fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode)
    LOAD(fmi2DoStep)
    LOAD(fmi2GetReal)
    LOAD(fmi2Terminate)
    LOAD(fmi2FreeInstance)
    int n_steps = atoi(argv[4]);
    double h = atof(argv[5]);
    int n_vr = argc - 6;
    fmi2ValueReference* vr = malloc(sizeof(fmi2ValueReference) * n_vr);
    fmi2Real* values = malloc(sizeof(fmi2Real) * n_vr);
    for (int i = 0; i < n_vr; i++) vr[i] = (fmi2ValueReference)strtoul(argv[6 + i], NULL, 10);
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("c_host", fmi2CoSimulation, argv[3], argv[2], &callbacks, fmi2False, fmi2False);
    if (c == NULL) {
        printf("fmi2Instantiate returned NULL\n");
        return 3;
    }
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
    CHECK(fmi2EnterInitializationMode(c))
    CHECK(fmi2ExitInitializationMode(c))
    for (int k = 0; k < n_steps; k++) {
        CHECK(fmi2DoStep(c, k * h, h, fmi2True))
        CHECK(fmi2GetReal(c, vr, n_vr, values))
    }
    printf("values");
    int finite = 1;
    for (int i = 0; i < n_vr; i++) {
        printf(" %.17g", values[i]);
        finite = finite && isfinite(values[i]);
    }
    printf("\n");
    CHECK(fmi2Terminate(c))
    fmi2FreeInstance(c);
    free(vr);
    free(values);
    return finite ? 0 : 5;
}
