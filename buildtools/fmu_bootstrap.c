/* Bootstrap binary of a pythonfmu FMU: finds the FMU's Python, then hands every FMI call to the export library.
 *
 * An FMU's binaries/linux64/<modelIdentifier>.so (FMI 3.0: binaries/x86_64-linux/) is this library; the pythonfmu
 * export library sits beside it as <modelIdentifier>_pythonfmu.so. The export library refers to libpython's
 * symbols without linking it, so a host
 * that is not a Python process cannot even dlopen it. This one has no Python symbols: on the first
 * fmi2Instantiate of the process it
 *
 *   1. uses the Python already in the process if there is one (fmpy, libcosimpy, a Dask worker), after checking
 *      its version is the one the export library was compiled for;
 *   2. otherwise reads the FMU's record of its Python environment, resources/python_environment.txt (written by
 *      build_fmu.py, rewritten by `twospeed fmu configure FMU --python PATH`), or, when the environment variable
 *      TWOSPEED_FMU_PYTHON names an interpreter, asks that interpreter for its record
 *      (resources/python_environment.py, a copy of twospeed/cosim/fmu_environment.py, prints it), loads its
 *      libpython globally (extension modules resolve against it), and initializes the interpreter with the
 *      recorded home and module search path;
 *   3. imports the modules the record requires (numpy, numba, pythonfmu, ...);
 *   4. loads the export library and resolves its fmi2 (fmi3) functions.
 *
 * If any step fails, fmi2Instantiate (fmi3Instantiate*) logs one message (what is missing and the command that
 * fixes it) through the host's logger and returns NULL; later calls try again. Every other function is forwarded
 * unchanged (the instance pointer is the export library's own). Compiled once per FMI version (FMU_BOOTSTRAP_FMI).
 */

#define _GNU_SOURCE
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <dlfcn.h>
#include <errno.h>
#include <limits.h>
#include <pthread.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

/* FMU_BOOTSTRAP_FMI (2 or 3) picks the FMI version the binary speaks; for FMI 3.0, fmu_bootstrap.py generates
 * fmi3_forwarders.h from the standard's fmi3FunctionTypes.h (the list of functions and their forwarders). */
#ifndef FMU_BOOTSTRAP_FMI
#define FMU_BOOTSTRAP_FMI 2
#endif
#if FMU_BOOTSTRAP_FMI == 3
#include "fmi3Functions.h"
#else
#include "fmi2Functions.h"
#endif

#define EXPORT __attribute__((visibility("default")))
#define RECORD_NAME "python_environment.txt"
#define RECORD_SCRIPT "python_environment.py"
#define OVERRIDE_VARIABLE "TWOSPEED_FMU_PYTHON"
#define EXPORT_SUFFIX "_pythonfmu.so"
#define FIX_HINT "install the FMU's Python dependencies (pip install 'twospeed[fmu]') or point the FMU at a Python " \
                 "that has them (twospeed fmu configure FMU --python PATH, or the environment variable " \
                 OVERRIDE_VARIABLE "=PATH)"
#define MAX_PATHS 64
#define MAX_REQUIRES 32
#define MESSAGE_SIZE 4096

extern char** environ;

/* ---- the record: key=value lines, '#' comments ---- */

typedef struct
{
    char executable[PATH_MAX];
    char version[32];
    char libpython[PATH_MAX];
    char home[PATH_MAX];
    char paths[MAX_PATHS][PATH_MAX];
    int n_paths;
    char requires[MAX_REQUIRES][128];
    int n_requires;
} Record;

static void copy_field(char* dst, size_t size, const char* src)
{
    snprintf(dst, size, "%s", src);
}

static void parse_record(FILE* in, Record* r)
{
    char line[PATH_MAX + 64];
    memset(r, 0, sizeof(*r));
    while (fgets(line, sizeof(line), in)) {
        line[strcspn(line, "\r\n")] = '\0';
        char* eq = strchr(line, '=');
        if (line[0] == '#' || eq == NULL) continue;
        *eq = '\0';
        const char* value = eq + 1;
        if (strcmp(line, "executable") == 0) copy_field(r->executable, sizeof(r->executable), value);
        else if (strcmp(line, "version") == 0) copy_field(r->version, sizeof(r->version), value);
        else if (strcmp(line, "libpython") == 0) copy_field(r->libpython, sizeof(r->libpython), value);
        else if (strcmp(line, "home") == 0) copy_field(r->home, sizeof(r->home), value);
        else if (strcmp(line, "path") == 0 && r->n_paths < MAX_PATHS)
            copy_field(r->paths[r->n_paths++], PATH_MAX, value);
        else if (strcmp(line, "requires") == 0 && r->n_requires < MAX_REQUIRES)
            copy_field(r->requires[r->n_requires++], 128, value);
    }
}

/* Record of the FMU (resources/python_environment.txt); 0 or an error message in msg. */
static int read_record_file(const char* resources, Record* r, char* msg)
{
    char path[PATH_MAX];
    snprintf(path, sizeof(path), "%s/%s", resources, RECORD_NAME);
    FILE* in = fopen(path, "r");
    if (in == NULL) {
        snprintf(msg, MESSAGE_SIZE, "the FMU's Python environment record %s cannot be read (%s); "
                 "rebuild the FMU or run: twospeed fmu configure FMU --python PATH", path, strerror(errno));
        return -1;
    }
    parse_record(in, r);
    fclose(in);
    return 0;
}

/* Record of the interpreter named by TWOSPEED_FMU_PYTHON: run `PYTHON resources/RECORD_SCRIPT`. */
static int read_record_of(const char* python, const char* resources, Record* r, char* msg)
{
    char script[PATH_MAX];
    snprintf(script, sizeof(script), "%s/%s", resources, RECORD_SCRIPT);
    int fds[2];
    if (pipe(fds) != 0) {
        snprintf(msg, MESSAGE_SIZE, "%s=%s: pipe failed (%s)", OVERRIDE_VARIABLE, python, strerror(errno));
        return -1;
    }
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
    posix_spawn_file_actions_addclose(&actions, fds[0]);
    char* argv[] = {(char*)python, script, NULL};
    pid_t pid;
    int rc = posix_spawn(&pid, python, &actions, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    close(fds[1]);
    if (rc != 0) {
        close(fds[0]);
        snprintf(msg, MESSAGE_SIZE, "%s=%s cannot be started (%s); " FIX_HINT, OVERRIDE_VARIABLE, python,
                 strerror(rc));
        return -1;
    }
    FILE* in = fdopen(fds[0], "r");
    parse_record(in, r);
    fclose(in);
    int status = 0;
    waitpid(pid, &status, 0);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || r->libpython[0] == '\0') {
        snprintf(msg, MESSAGE_SIZE, "%s=%s did not describe its environment (%s %s exited with status %d)",
                 OVERRIDE_VARIABLE, python, python, script, WIFEXITED(status) ? WEXITSTATUS(status) : -1);
        return -1;
    }
    return 0;
}

static int exists(const char* path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

/* ---- Python, through function pointers (this library must load without libpython) ---- */

#define PY_FUNCTIONS(X)                \
    X(Py_IsInitialized)                \
    X(Py_GetVersion)                   \
    X(PyPreConfig_InitIsolatedConfig)  \
    X(Py_PreInitialize)                \
    X(PyConfig_InitIsolatedConfig)     \
    X(PyConfig_SetBytesString)         \
    X(PyWideStringList_Append)         \
    X(Py_DecodeLocale)                 \
    X(PyMem_RawFree)                   \
    X(Py_InitializeFromConfig)         \
    X(PyConfig_Clear)                  \
    X(PyStatus_Exception)              \
    X(PyEval_SaveThread)               \
    X(PyGILState_Ensure)               \
    X(PyGILState_Release)              \
    X(PyImport_ImportModule)           \
    X(Py_DecRef)                       \
    X(PyErr_Clear)

#define DECLARE(name) static __typeof__(&name) p_##name;
PY_FUNCTIONS(DECLARE)

static int resolve_python(void* handle, char* msg)
{
#define RESOLVE(name)                                                                              \
    p_##name = (__typeof__(&name))dlsym(handle, #name);                                             \
    if (p_##name == NULL) {                                                                         \
        snprintf(msg, MESSAGE_SIZE, "libpython has no %s: it is not Python %d.%d", #name, PY_MAJOR_VERSION, \
                 PY_MINOR_VERSION);                                                                 \
        return -1;                                                                                  \
    }
    PY_FUNCTIONS(RESOLVE)
    return 0;
}

static int version_matches(const char* version)
{
    char expected[16];
    snprintf(expected, sizeof(expected), "%d.%d", PY_MAJOR_VERSION, PY_MINOR_VERSION);
    size_t n = strlen(expected);
    return strncmp(version, expected, n) == 0 && (version[n] == '\0' || version[n] == '.' || version[n] == ' ');
}

static int status_failed(PyStatus status, const char* what, char* msg)
{
    if (!p_PyStatus_Exception(status)) return 0;
    snprintf(msg, MESSAGE_SIZE, "%s failed: %s", what, status.err_msg ? status.err_msg : "(no message)");
    return -1;
}

/* Initialize the interpreter with the record's home and module search path (libpython just loaded). */
static int initialize_python(const Record* r, char* msg)
{
    PyPreConfig pre;
    p_PyPreConfig_InitIsolatedConfig(&pre);
    pre.utf8_mode = 1; /* the record is UTF-8, whatever the host's locale (env -i: "C") */
    if (status_failed(p_Py_PreInitialize(&pre), "Py_PreInitialize", msg)) return -1;
    PyConfig config;
    p_PyConfig_InitIsolatedConfig(&config);
    int rc = -1;
    if (status_failed(p_PyConfig_SetBytesString(&config, &config.home, r->home), "PyConfig home", msg)) goto done;
    if (r->executable[0] != '\0' &&
        status_failed(p_PyConfig_SetBytesString(&config, &config.executable, r->executable), "PyConfig executable",
                      msg))
        goto done;
    config.site_import = 0; /* the recorded path is sys.path after site ran: exactly that, nothing else */
    config.module_search_paths_set = 1;
    for (int i = 0; i < r->n_paths; i++) {
        wchar_t* wide = p_Py_DecodeLocale(r->paths[i], NULL);
        if (wide == NULL) {
            snprintf(msg, MESSAGE_SIZE, "cannot decode the recorded path %s", r->paths[i]);
            goto done;
        }
        PyStatus status = p_PyWideStringList_Append(&config.module_search_paths, wide);
        p_PyMem_RawFree(wide);
        if (status_failed(status, "PyConfig module_search_paths", msg)) goto done;
    }
    if (status_failed(p_Py_InitializeFromConfig(&config), "Py_InitializeFromConfig", msg)) goto done;
    p_PyEval_SaveThread(); /* release the GIL: the export library takes it per call, from any thread */
    rc = 0;
done:
    p_PyConfig_Clear(&config);
    return rc;
}

/* Load (or find) Python in this process; 0 or an error message. */
static int ensure_python(const char* resources, char* msg)
{
    void* self = dlopen(NULL, RTLD_NOW);
    if (dlsym(self, "Py_IsInitialized") != NULL && resolve_python(self, msg) == 0 && p_Py_IsInitialized()) {
        if (!version_matches(p_Py_GetVersion())) {
            snprintf(msg, MESSAGE_SIZE, "this process runs Python %.20s, the FMU's binary is built for Python %d.%d",
                     p_Py_GetVersion(), PY_MAJOR_VERSION, PY_MINOR_VERSION);
            return -1;
        }
        return 0;
    }
    Record r;
    const char* python = getenv(OVERRIDE_VARIABLE);
    if (python != NULL && python[0] != '\0') {
        if (read_record_of(python, resources, &r, msg) != 0) return -1;
    } else if (read_record_file(resources, &r, msg) != 0) {
        return -1;
    }
    const char* origin = (python && python[0]) ? OVERRIDE_VARIABLE : RECORD_NAME;
    if (r.libpython[0] == '\0') {
        snprintf(msg, MESSAGE_SIZE, "%s names no shared libpython (%s is statically linked?): configure a Python "
                 "built with --enable-shared: twospeed fmu configure FMU --python PATH", origin, r.executable);
        return -1;
    }
    if (!version_matches(r.version)) {
        snprintf(msg, MESSAGE_SIZE, "%s names Python %s (%s), the FMU's binary is built for Python %d.%d: "
                 "configure a Python %d.%d (twospeed fmu configure FMU --python PATH)", origin, r.version,
                 r.executable, PY_MAJOR_VERSION, PY_MINOR_VERSION, PY_MAJOR_VERSION, PY_MINOR_VERSION);
        return -1;
    }
    const char* missing = !exists(r.libpython) ? r.libpython : !exists(r.home) ? r.home : NULL;
    for (int i = 0; missing == NULL && i < r.n_paths; i++) {
        if (!exists(r.paths[i])) missing = r.paths[i];
    }
    if (missing != NULL) {
        snprintf(msg, MESSAGE_SIZE, "the Python environment of %s (%s) is incomplete: %s does not exist; " FIX_HINT,
                 origin, r.executable, missing);
        return -1;
    }
    void* lib = dlopen(r.libpython, RTLD_NOW | RTLD_GLOBAL);
    if (lib == NULL) {
        snprintf(msg, MESSAGE_SIZE, "cannot load %s (from %s): %s", r.libpython, origin, dlerror());
        return -1;
    }
    if (resolve_python(lib, msg) != 0) return -1;
    if (p_Py_IsInitialized()) return 0;
    return initialize_python(&r, msg);
}

/* Import every module the record requires; 0 or an error message naming the first one missing. */
static int check_requirements(const char* resources, char* msg)
{
    Record r;
    char ignored[MESSAGE_SIZE];
    if (read_record_file(resources, &r, ignored) != 0) return 0; /* nothing recorded: nothing to check */
    PyGILState_STATE gil = p_PyGILState_Ensure();
    int rc = 0;
    for (int i = 0; i < r.n_requires && rc == 0; i++) {
        PyObject* module = p_PyImport_ImportModule(r.requires[i]);
        if (module == NULL) {
            p_PyErr_Clear();
            snprintf(msg, MESSAGE_SIZE, "the FMU's Python lacks the module %s; " FIX_HINT, r.requires[i]);
            rc = -1;
        } else {
            p_Py_DecRef(module);
        }
    }
    p_PyGILState_Release(gil);
    return rc;
}

/* ---- the export library ---- */

#define FMI2_FUNCTIONS(X)             \
    X(fmi2SetDebugLogging)            \
    X(fmi2Instantiate)                \
    X(fmi2FreeInstance)               \
    X(fmi2SetupExperiment)            \
    X(fmi2EnterInitializationMode)    \
    X(fmi2ExitInitializationMode)     \
    X(fmi2Terminate)                  \
    X(fmi2Reset)                      \
    X(fmi2GetReal)                    \
    X(fmi2GetInteger)                 \
    X(fmi2GetBoolean)                 \
    X(fmi2GetString)                  \
    X(fmi2SetReal)                    \
    X(fmi2SetInteger)                 \
    X(fmi2SetBoolean)                 \
    X(fmi2SetString)                  \
    X(fmi2GetFMUstate)                \
    X(fmi2SetFMUstate)                \
    X(fmi2FreeFMUstate)               \
    X(fmi2SerializedFMUstateSize)     \
    X(fmi2SerializeFMUstate)          \
    X(fmi2DeSerializeFMUstate)        \
    X(fmi2GetDirectionalDerivative)   \
    X(fmi2SetRealInputDerivatives)    \
    X(fmi2GetRealOutputDerivatives)   \
    X(fmi2DoStep)                     \
    X(fmi2CancelStep)                 \
    X(fmi2GetStatus)                  \
    X(fmi2GetRealStatus)              \
    X(fmi2GetIntegerStatus)           \
    X(fmi2GetBooleanStatus)           \
    X(fmi2GetStringStatus)

#if FMU_BOOTSTRAP_FMI == 3
#include "fmi3_forwarders.h" /* FMI_FUNCTIONS(X), the f_ pointers and every function but the instantiations */
#else
#define FMI_FUNCTIONS FMI2_FUNCTIONS
#define DECLARE_FMI(name) static name##TYPE* f_##name;
FMI2_FUNCTIONS(DECLARE_FMI)
#endif

static pthread_mutex_t load_lock = PTHREAD_MUTEX_INITIALIZER;
static int loaded = 0;

/* Folder of this library and its file name (dladdr: as the host named it when loading). */
static int own_location(char* dir, size_t size, char* base, size_t base_size)
{
    Dl_info info;
    if (dladdr((void*)&own_location, &info) == 0 || info.dli_fname == NULL) return -1;
    const char* slash = strrchr(info.dli_fname, '/');
    if (slash == NULL) {
        snprintf(dir, size, ".");
        snprintf(base, base_size, "%s", info.dli_fname);
    } else {
        snprintf(dir, size, "%.*s", (int)(slash - info.dli_fname), info.dli_fname);
        snprintf(base, base_size, "%s", slash + 1);
    }
    return 0;
}

static int load_export_library(char* msg)
{
    char dir[PATH_MAX], base[PATH_MAX], resources[PATH_MAX], library[PATH_MAX];
    if (own_location(dir, sizeof(dir), base, sizeof(base)) != 0) {
        snprintf(msg, MESSAGE_SIZE, "dladdr cannot tell where the FMU's binary is");
        return -1;
    }
    snprintf(resources, sizeof(resources), "%s/../../resources", dir);
    if (ensure_python(resources, msg) != 0 || check_requirements(resources, msg) != 0) return -1;
    char* dot = strrchr(base, '.');
    if (dot != NULL) *dot = '\0';
    snprintf(library, sizeof(library), "%s/%s" EXPORT_SUFFIX, dir, base);
    void* handle = dlopen(library, RTLD_NOW | RTLD_LOCAL);
    if (handle == NULL) {
        snprintf(msg, MESSAGE_SIZE, "cannot load the FMU's export library: %s", dlerror());
        return -1;
    }
#define RESOLVE_FMI(name)                                                                               \
    f_##name = (name##TYPE*)dlsym(handle, #name);                                                        \
    if (f_##name == NULL) {                                                                              \
        snprintf(msg, MESSAGE_SIZE, "the export library %s has no %s", library, #name);                  \
        return -1;                                                                                       \
    }
    FMI_FUNCTIONS(RESOLVE_FMI)
    return 0;
}

/* Load Python and the export library on the first instantiation of the process; false after logging why not
 * through `log(message)`. */
static int ensure_loaded(void (*log)(void* context, const char* message), void* context)
{
    char msg[MESSAGE_SIZE] = "";
    pthread_mutex_lock(&load_lock);
    if (!loaded) loaded = load_export_library(msg) == 0;
    pthread_mutex_unlock(&load_lock);
    if (!loaded && log != NULL) log(context, msg);
    return loaded;
}

#if FMU_BOOTSTRAP_FMI == 3

/* ---- the FMI 3.0 instantiation functions (every other one is forwarded by fmi3_forwarders.h) ---- */

typedef struct
{
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log;
} Fmi3Logger;

static void log_fmi3(void* context, const char* message)
{
    const Fmi3Logger* logger = context;
    if (logger->log != NULL) logger->log(logger->environment, fmi3Error, "logStatusError", message);
}

EXPORT const char* fmi3GetVersion(void)
{
    return fmi3Version;
}

EXPORT fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
    fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    Fmi3Logger logger = {instanceEnvironment, logMessage};
    if (!ensure_loaded(log_fmi3, &logger)) return NULL;
    return f_fmi3InstantiateCoSimulation(instanceName, instantiationToken, resourcePath, visible, loggingOn,
        eventModeUsed, earlyReturnAllowed, requiredIntermediateVariables, nRequiredIntermediateVariables,
        instanceEnvironment, logMessage, intermediateUpdate);
}

EXPORT fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
    fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage)
{
    Fmi3Logger logger = {instanceEnvironment, logMessage};
    if (!ensure_loaded(log_fmi3, &logger)) return NULL;
    return f_fmi3InstantiateModelExchange(instanceName, instantiationToken, resourcePath, visible, loggingOn,
        instanceEnvironment, logMessage);
}

EXPORT fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
    fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    Fmi3Logger logger = {instanceEnvironment, logMessage};
    if (!ensure_loaded(log_fmi3, &logger)) return NULL;
    return f_fmi3InstantiateScheduledExecution(instanceName, instantiationToken, resourcePath, visible, loggingOn,
        instanceEnvironment, logMessage, clockUpdate, lockPreemption, unlockPreemption);
}

#else

/* ---- the FMI 2.0 functions ---- */

typedef struct
{
    const fmi2CallbackFunctions* functions;
    fmi2String instanceName;
} Fmi2Logger;

static void log_fmi2(void* context, const char* message)
{
    const Fmi2Logger* logger = context;
    if (logger->functions != NULL && logger->functions->logger != NULL) {
        logger->functions->logger(logger->functions->componentEnvironment, logger->instanceName, fmi2Error,
                                  "logStatusError", "%s", message);
    }
}

EXPORT const char* fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

EXPORT const char* fmi2GetVersion(void)
{
    return fmi2Version;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Fmi2Logger logger = {functions, instanceName};
    if (!ensure_loaded(log_fmi2, &logger)) return NULL;
    return f_fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible, loggingOn);
}

/* Every other function: forwarded (an instance exists only once the export library is loaded). */
#define ARGS_fmi2SetDebugLogging (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[])
#define CALL_fmi2SetDebugLogging (c, on, n, categories)
#define ARGS_fmi2FreeInstance (fmi2Component c)
#define CALL_fmi2FreeInstance (c)
#define ARGS_fmi2SetupExperiment (fmi2Component c, fmi2Boolean tol_on, fmi2Real tol, fmi2Real t0, fmi2Boolean stop_on, \
                                  fmi2Real stop)
#define CALL_fmi2SetupExperiment (c, tol_on, tol, t0, stop_on, stop)
#define ARGS_VOID (fmi2Component c)
#define CALL_VOID (c)
#define ARGS_GET(T) (fmi2Component c, const fmi2ValueReference vr[], size_t n, T value[])
#define ARGS_SET(T) (fmi2Component c, const fmi2ValueReference vr[], size_t n, const T value[])
#define CALL_VALUES (c, vr, n, value)

#define FORWARD(ret, name, args, call) \
    EXPORT ret name args { return f_##name call; }
#define FORWARD_VOID(name, args, call) \
    EXPORT void name args { if (f_##name != NULL) f_##name call; }

FORWARD(fmi2Status, fmi2SetDebugLogging, ARGS_fmi2SetDebugLogging, CALL_fmi2SetDebugLogging)
FORWARD_VOID(fmi2FreeInstance, ARGS_fmi2FreeInstance, CALL_fmi2FreeInstance)
FORWARD(fmi2Status, fmi2SetupExperiment, ARGS_fmi2SetupExperiment, CALL_fmi2SetupExperiment)
FORWARD(fmi2Status, fmi2EnterInitializationMode, ARGS_VOID, CALL_VOID)
FORWARD(fmi2Status, fmi2ExitInitializationMode, ARGS_VOID, CALL_VOID)
FORWARD(fmi2Status, fmi2Terminate, ARGS_VOID, CALL_VOID)
FORWARD(fmi2Status, fmi2Reset, ARGS_VOID, CALL_VOID)
FORWARD(fmi2Status, fmi2GetReal, ARGS_GET(fmi2Real), CALL_VALUES)
FORWARD(fmi2Status, fmi2GetInteger, ARGS_GET(fmi2Integer), CALL_VALUES)
FORWARD(fmi2Status, fmi2GetBoolean, ARGS_GET(fmi2Boolean), CALL_VALUES)
FORWARD(fmi2Status, fmi2GetString, ARGS_GET(fmi2String), CALL_VALUES)
FORWARD(fmi2Status, fmi2SetReal, ARGS_SET(fmi2Real), CALL_VALUES)
FORWARD(fmi2Status, fmi2SetInteger, ARGS_SET(fmi2Integer), CALL_VALUES)
FORWARD(fmi2Status, fmi2SetBoolean, ARGS_SET(fmi2Boolean), CALL_VALUES)
FORWARD(fmi2Status, fmi2SetString, ARGS_SET(fmi2String), CALL_VALUES)
FORWARD(fmi2Status, fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate* s), (c, s))
FORWARD(fmi2Status, fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s), (c, s))
FORWARD(fmi2Status, fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate* s), (c, s))
FORWARD(fmi2Status, fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t* size), (c, s, size))
FORWARD(fmi2Status, fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte data[], size_t size),
        (c, s, data, size))
FORWARD(fmi2Status, fmi2DeSerializeFMUstate, (fmi2Component c, const fmi2Byte data[], size_t size, fmi2FMUstate* s),
        (c, data, size, s))
FORWARD(fmi2Status, fmi2GetDirectionalDerivative,
        (fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz,
         const fmi2Real dv[], fmi2Real dz[]),
        (c, u, nu, z, nz, dv, dz))
FORWARD(fmi2Status, fmi2SetRealInputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], const fmi2Real value[]),
        (c, vr, n, order, value))
FORWARD(fmi2Status, fmi2GetRealOutputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], fmi2Real value[]),
        (c, vr, n, order, value))
FORWARD(fmi2Status, fmi2DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior),
        (c, t, h, no_prior))
FORWARD(fmi2Status, fmi2CancelStep, ARGS_VOID, CALL_VOID)
FORWARD(fmi2Status, fmi2GetStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Status* v), (c, k, v))
FORWARD(fmi2Status, fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Real* v), (c, k, v))
FORWARD(fmi2Status, fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Integer* v), (c, k, v))
FORWARD(fmi2Status, fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Boolean* v), (c, k, v))
FORWARD(fmi2Status, fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind k, fmi2String* v), (c, k, v))

#endif /* FMU_BOOTSTRAP_FMI */
