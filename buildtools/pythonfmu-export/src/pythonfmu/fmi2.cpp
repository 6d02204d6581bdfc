
#include "CallState.hpp"
#include "Logger.hpp"
#include "ModelDescription.hpp"
#include "ResourceUri.hpp"
#include "SlaveInstance.hpp"
#include "fmi/fmi2Functions.h"
#include "fmu_except.hpp"

#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>

using namespace pythonfmu;

namespace
{

// Category of a message that names none: the LogCategories of our model descriptions.
const char* categoryOf(fmi2Status s)
{
    switch (s) {
        case fmi2Warning: return "logStatusWarning";
        case fmi2Discard: return "logStatusDiscard";
        case fmi2Error: return "logStatusError";
        case fmi2Fatal: return "logStatusFatal";
        default: return "logEvents";
    }
}

class Fmi2Logger : public pythonfmu::PyLogger
{

public:
    explicit Fmi2Logger(const std::string& instanceName, const fmi2CallbackFunctions* f)
        : PyLogger(instanceName)
        , f_(f)
    { }

protected:
    void debugLog(fmi2Status s, const std::string& category, const std::string& message) override
    {
        // FMI 2.0: the message is a printf format; a literal % is written %% (paths may contain one)
        std::string text;
        for (const char ch : message) {
            text += ch;
            if (ch == '%') text += '%';
        }
        f_->logger(f_->componentEnvironment, instanceName_.c_str(),
            s, category.empty() ? categoryOf(s) : category.c_str(), text.c_str());
    }

private:
    const fmi2CallbackFunctions* f_;
};

// A struct that holds all the data for one model instance.
struct Fmi2Component
{

    Fmi2Component(std::unique_ptr<pythonfmu::SlaveInstance> slave, std::unique_ptr<Fmi2Logger> logger,
        ModelDescription md)
        : slave(std::move(slave))
        , logger(std::move(logger))
        , modelDescription(std::move(md))
    { }

    unsigned state{Instantiated};
    bool experimentSetUp{false};
    double startTime{0.0};
    double lastSuccessfulTime{0.0};

    std::unique_ptr<pythonfmu::SlaveInstance> slave;
    std::unique_ptr<Fmi2Logger> logger;
    ModelDescription modelDescription;
    std::map<fmi2FMUstate, unsigned> savedStates; // FMU states handed out -> call state they were taken in

    void error(const std::string& message) const { logger->log(fmi2Error, "logStatusError", message); }
};

// The state machine: false (after one message naming the call and the state) if `fn` is not allowed now.
bool allowed(Fmi2Component* c, const char* fn, unsigned mask)
{
    if (c->state & mask) return true;
    c->error(std::string(fn) + " is not allowed in state " + stateName(c->state) + " (allowed in: " +
        stateNames(mask) + ")");
    return false;
}

// Runs `body` (returning an fmi2Status); an exception becomes fmi2Error with its message, and
// moves the instance to the Error state if `errorState` (a failed model computation, not a refused value).
template<typename Body>
fmi2Status guarded(Fmi2Component* c, const char* fn, Body&& body, bool errorState)
{
    try {
        return body();
    } catch (const std::exception& e) {
        c->error(std::string(fn) + ": " + e.what());
        if (errorState) c->state = ErrorState;
        return fmi2Error;
    }
}

bool arraysGiven(Fmi2Component* c, const char* fn, const void* vr, size_t nvr, const void* value)
{
    if (nvr > 0 && (vr == nullptr || value == nullptr)) {
        c->error(std::string(fn) + ": NULL value reference or value array for " + std::to_string(nvr) + " values");
        return false;
    }
    return true;
}

std::string describe(unsigned int vr, const VariableInfo* v)
{
    return v->name + " (value reference " + std::to_string(vr) + ")";
}

// Every value reference exists with this type; for setters also: the variable may be set in this state.
bool variablesOk(Fmi2Component* c, const char* fn, const fmi2ValueReference vr[], size_t nvr, const char* type,
    bool set)
{
    for (size_t i = 0; i < nvr; ++i) {
        const VariableInfo* v = c->modelDescription.find(vr[i], type);
        if (v == nullptr) {
            c->error(std::string(fn) + ": value reference " + std::to_string(vr[i]) + " is not a " + type +
                " variable of this FMU");
            return false;
        }
        if (!set) continue;
        if (v->causality != "input" && v->causality != "parameter") {
            c->error(std::string(fn) + ": " + describe(vr[i], v) + " is " +
                (v->causality == "output" ? "an output" : "a " + v->causality + " variable") +
                ": only parameters and inputs can be set");
            return false;
        }
        if (v->causality == "parameter" && v->variability != "tunable" && c->state == StepComplete) {
            c->error(std::string(fn) + ": " + describe(vr[i], v) + " is a fixed parameter: it can be set only " +
                "before fmi2ExitInitializationMode (state now: " + stateName(c->state) + ")");
            return false;
        }
    }
    return true;
}

// FMU states: the host gets the slave's handles; Fmi2Component::savedStates remembers the call state each
// was taken in, so fmi2SetFMUstate restores that too (a retry after fmi2Discard or fmi2Error).
bool knownState(Fmi2Component* c, const char* fn, fmi2FMUstate state)
{
    if (state != nullptr && c->savedStates.count(state)) return true;
    c->error(std::string(fn) + ": the FMU state is NULL or was not made by this instance (or already freed)");
    return false;
}

fmi2Component instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
    fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions, fmi2Boolean visible,
    fmi2Boolean loggingOn)
{
    auto logger = std::make_unique<Fmi2Logger>(instanceName, functions);
    logger->setDebugLogging(loggingOn);
    const auto refuse = [&logger](const std::string& why) {
        logger->log(fmi2Error, "logStatusError", "fmi2Instantiate: " + why);
        return nullptr;
    };
    if (fmuType != fmi2CoSimulation) {
        return refuse("this FMU supports co-simulation only, not model exchange (fmuType = " +
            std::to_string(static_cast<int>(fmuType)) + ")");
    }
    std::string why;
    const auto resources = resourceUriToPath(fmuResourceLocation, why);
    if (!resources) return refuse(why);
    auto md = readModelDescription(*resources, why);
    if (!md) return refuse(why);
    if (fmuGUID == nullptr || md->guid != fmuGUID) {
        return refuse(std::string("GUID mismatch: the host passed '") + (fmuGUID ? fmuGUID : "(null)") +
            "', this FMU is '" + md->guid + "'");
    }
    try {
        auto instance = pythonfmu::createInstance(
            {logger.get(),
                visible == fmi2True,
                instanceName,
                *resources,
                nullptr});

        auto component = std::make_unique<Fmi2Component>(std::move(instance), std::move(logger), std::move(*md));
        return component.release();
    } catch (const std::exception& e) {
        return refuse(e.what());
    }
}

} // namespace


// FMI functions
extern "C" {

// =============================================================================
// FMI 2.0 functions
// =============================================================================


const char* fmi2GetTypesPlatform()
{
    return fmi2TypesPlatform;
}


const char* fmi2GetVersion()
{
    return "2.0";
}


fmi2Component fmi2Instantiate(fmi2String instanceName,
    fmi2Type fmuType,
    fmi2String fmuGUID,
    fmi2String fmuResourceLocation,
    const fmi2CallbackFunctions* functions,
    fmi2Boolean visible,
    fmi2Boolean loggingOn)
{
    if (functions == nullptr || functions->logger == nullptr) {
        return nullptr; // nobody to tell why
    }
    if (instanceName == nullptr || *instanceName == '\0') {
        functions->logger(functions->componentEnvironment, "", fmi2Error, "logStatusError",
            "fmi2Instantiate: the instance name is NULL or empty");
        return nullptr;
    }
    return instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible, loggingOn);
}


void fmi2FreeInstance(fmi2Component c)
{
    if (c) {
        const auto component = static_cast<Fmi2Component*>(c);
        delete component;
    }
}


fmi2Status fmi2SetDebugLogging(
    fmi2Component c,
    fmi2Boolean loggingOn,
    size_t nCategories,
    const fmi2String categories[])
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (nCategories > 0 && categories == nullptr) {
        component->error("fmi2SetDebugLogging: NULL category array for " + std::to_string(nCategories) +
            " categories");
        return fmi2Error;
    }

    std::vector<std::string> categoriesVec;
    if (nCategories > 0) {
        // Convert categories to std::vector<std::string>
        categoriesVec.reserve(nCategories);
        for (size_t i = 0; i < nCategories; ++i) {
            if (categories[i] == nullptr) {
                component->error("fmi2SetDebugLogging: category " + std::to_string(i) + " is NULL");
                return fmi2Error;
            }
            categoriesVec.emplace_back(categories[i]);
        }
    }

    component->logger->setDebugLogging(loggingOn, categoriesVec);

    return fmi2OK;
}


fmi2Status fmi2SetupExperiment(
    fmi2Component c,
    fmi2Boolean toleranceDefined,
    fmi2Real tolerance,
    fmi2Real startTime,
    fmi2Boolean stopTimeDefined,
    fmi2Real stopTime)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2SetupExperiment", MASK_SetupExperiment)) return fmi2Error;
    if (!std::isfinite(startTime) || (stopTimeDefined && !(std::isfinite(stopTime) && stopTime >= startTime)) ||
        (toleranceDefined && !(std::isfinite(tolerance) && tolerance > 0))) {
        component->error("fmi2SetupExperiment: startTime = " + std::to_string(startTime) +
            (stopTimeDefined ? ", stopTime = " + std::to_string(stopTime) : "") +
            (toleranceDefined ? ", tolerance = " + std::to_string(tolerance) : "") +
            " is not allowed; allowed: finite times, stopTime >= startTime, tolerance > 0");
        return fmi2Error;
    }
    return guarded(component, "fmi2SetupExperiment", [&] {
        component->slave->SetupExperiment(
            startTime,
            stopTimeDefined ? std::optional(stopTime) : std::nullopt,
            toleranceDefined ? std::optional(tolerance) : std::nullopt);
        component->experimentSetUp = true;
        component->startTime = startTime;
        return fmi2OK;
    }, false);
}


fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2EnterInitializationMode", MASK_EnterInitializationMode)) return fmi2Error;
    if (!component->experimentSetUp) {
        component->error("fmi2EnterInitializationMode: call fmi2SetupExperiment first (FMI 2.0: "
                         "fmi2SetupExperiment must precede fmi2EnterInitializationMode)");
        return fmi2Error;
    }
    return guarded(component, "fmi2EnterInitializationMode", [&] {
        component->slave->EnterInitializationMode();
        component->state = InitializationMode;
        return fmi2OK;
    }, true);
}


fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2ExitInitializationMode", MASK_ExitInitializationMode)) return fmi2Error;
    return guarded(component, "fmi2ExitInitializationMode", [&] {
        component->slave->ExitInitializationMode();
        component->state = StepComplete;
        component->lastSuccessfulTime = component->startTime;
        return fmi2OK;
    }, true);
}


fmi2Status fmi2Terminate(fmi2Component c)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2Terminate", MASK_Terminate)) return fmi2Error;
    return guarded(component, "fmi2Terminate", [&] {
        component->slave->Terminate();
        component->state = Terminated;
        return fmi2OK;
    }, true);
}


fmi2Status fmi2Reset(fmi2Component c)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2Reset", MASK_Reset)) return fmi2Error;
    return guarded(component, "fmi2Reset", [&] {
        component->slave->Reset();
        component->state = Instantiated;
        component->experimentSetUp = false;
        component->startTime = 0.0;
        component->lastSuccessfulTime = 0.0;
        return fmi2OK;
    }, true);
}

#define PYTHONFMU_GET(TYPE_NAME, FMI_TYPE, METHOD)                                                         \
    if (!c) return fmi2Error;                                                                              \
    const auto component = static_cast<Fmi2Component*>(c);                                                 \
    if (!allowed(component, "fmi2Get" TYPE_NAME, MASK_Get)) return fmi2Error;                              \
    if (!arraysGiven(component, "fmi2Get" TYPE_NAME, vr, nvr, value)) return fmi2Error;                    \
    if (!variablesOk(component, "fmi2Get" TYPE_NAME, vr, nvr, TYPE_NAME, false)) return fmi2Error;         \
    return guarded(component, "fmi2Get" TYPE_NAME, [&] {                                                   \
        component->slave->METHOD(vr, nvr, value);                                                          \
        return fmi2OK;                                                                                     \
    }, false)

#define PYTHONFMU_SET(TYPE_NAME, METHOD)                                                                   \
    if (!c) return fmi2Error;                                                                              \
    const auto component = static_cast<Fmi2Component*>(c);                                                 \
    if (!allowed(component, "fmi2Set" TYPE_NAME, MASK_Set)) return fmi2Error;                              \
    if (!arraysGiven(component, "fmi2Set" TYPE_NAME, vr, nvr, value)) return fmi2Error;                    \
    if (!variablesOk(component, "fmi2Set" TYPE_NAME, vr, nvr, TYPE_NAME, true)) return fmi2Error;          \
    return guarded(component, "fmi2Set" TYPE_NAME, [&] {                                                   \
        component->slave->METHOD(vr, nvr, value);                                                          \
        return fmi2OK;                                                                                     \
    }, false)


fmi2Status fmi2GetReal(
    fmi2Component c,
    const fmi2ValueReference vr[],
    size_t nvr,
    fmi2Real value[])
{
    PYTHONFMU_GET("Real", fmi2Real, GetReal);
}

fmi2Status fmi2GetInteger(
    fmi2Component c,
    const fmi2ValueReference vr[],
    size_t nvr,
    fmi2Integer value[])
{
    PYTHONFMU_GET("Integer", fmi2Integer, GetInteger);
}

fmi2Status fmi2GetBoolean(
    fmi2Component c,
    const fmi2ValueReference vr[],
    size_t nvr,
    fmi2Boolean value[])
{
    PYTHONFMU_GET("Boolean", fmi2Boolean, GetBoolean);
}

fmi2Status fmi2GetString(
    fmi2Component c,
    const fmi2ValueReference vr[],
    size_t nvr,
    fmi2String value[])
{
    PYTHONFMU_GET("String", fmi2String, GetString);
}


fmi2Status fmi2SetReal(
    fmi2Component c,
    const fmi2ValueReference vr[],
    size_t nvr,
    const fmi2Real value[])
{
    PYTHONFMU_SET("Real", SetReal);
}

fmi2Status fmi2SetInteger(
    fmi2Component c,
    const fmi2ValueReference vr[],
    size_t nvr,
    const fmi2Integer value[])
{
    PYTHONFMU_SET("Integer", SetInteger);
}

fmi2Status fmi2SetBoolean(
    fmi2Component c,
    const fmi2ValueReference vr[],
    size_t nvr,
    const fmi2Boolean value[])
{
    PYTHONFMU_SET("Boolean", SetBoolean);
}

fmi2Status fmi2SetString(
    fmi2Component c,
    const fmi2ValueReference vr[],
    size_t nvr,
    const fmi2String value[])
{
    if (c && value) {
        for (size_t i = 0; i < nvr; ++i) {
            if (value[i] == nullptr) {
                static_cast<Fmi2Component*>(c)->error("fmi2SetString: value " + std::to_string(i) + " is NULL");
                return fmi2Error;
            }
        }
    }
    PYTHONFMU_SET("String", SetString);
}


fmi2Status fmi2GetFMUstate(
    fmi2Component c,
    fmi2FMUstate* state)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2GetFMUstate", MASK_FMUstate)) return fmi2Error;
    if (state == nullptr) {
        component->error("fmi2GetFMUstate: NULL pointer for the state");
        return fmi2Error;
    }
    return guarded(component, "fmi2GetFMUstate", [&] {
        // FMI 2.0: a non-NULL *state is a state of this instance to overwrite
        if (*state != nullptr && component->savedStates.count(*state)) {
            component->slave->FreeFMUstate(*state);
            component->savedStates.erase(*state);
        }
        fmi2FMUstate fresh = nullptr;
        component->slave->GetFMUstate(fresh);
        component->savedStates[fresh] = component->state;
        *state = fresh;
        return fmi2OK;
    }, false);
}

fmi2Status fmi2SetFMUstate(
    fmi2Component c,
    fmi2FMUstate state)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2SetFMUstate", MASK_FMUstate)) return fmi2Error;
    if (!knownState(component, "fmi2SetFMUstate", state)) return fmi2Error;
    return guarded(component, "fmi2SetFMUstate", [&] {
        component->slave->SetFMUstate(state);
        component->state = component->savedStates[state];
        return fmi2OK;
    }, true);
}

fmi2Status fmi2FreeFMUstate(
    fmi2Component c,
    fmi2FMUstate* state)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2FreeFMUstate", MASK_FMUstate)) return fmi2Error;
    if (state == nullptr || *state == nullptr) return fmi2OK; // FMI 2.0: freeing NULL is a no-op
    if (!knownState(component, "fmi2FreeFMUstate", *state)) return fmi2Error;
    return guarded(component, "fmi2FreeFMUstate", [&] {
        component->slave->FreeFMUstate(*state);
        component->savedStates.erase(*state);
        *state = nullptr;
        return fmi2OK;
    }, false);
}

// Serialized state: one byte of call state, then the slave's bytes.
fmi2Status fmi2SerializedFMUstateSize(
    fmi2Component c,
    fmi2FMUstate state,
    size_t* size)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2SerializedFMUstateSize", MASK_FMUstate)) return fmi2Error;
    if (!knownState(component, "fmi2SerializedFMUstateSize", state)) return fmi2Error;
    if (size == nullptr) {
        component->error("fmi2SerializedFMUstateSize: NULL pointer for the size");
        return fmi2Error;
    }
    return guarded(component, "fmi2SerializedFMUstateSize", [&] {
        *size = component->slave->SerializedFMUstateSize(state) + 1;
        return fmi2OK;
    }, false);
}

fmi2Status fmi2SerializeFMUstate(
    fmi2Component c,
    fmi2FMUstate state,
    fmi2Byte bytes[],
    size_t size)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2SerializeFMUstate", MASK_FMUstate)) return fmi2Error;
    if (!knownState(component, "fmi2SerializeFMUstate", state)) return fmi2Error;
    return guarded(component, "fmi2SerializeFMUstate", [&] {
        const size_t needed = component->slave->SerializedFMUstateSize(state) + 1;
        if (bytes == nullptr || size != needed) {
            throw std::runtime_error("the buffer holds " + std::to_string(size) + " bytes, the state needs " +
                std::to_string(needed) + " (fmi2SerializedFMUstateSize)");
        }
        bytes[0] = static_cast<fmi2Byte>(component->savedStates[state]);
        component->slave->SerializeFMUstate(state, bytes + 1, size - 1);
        return fmi2OK;
    }, false);
}

fmi2Status fmi2DeSerializeFMUstate(
    fmi2Component c,
    const fmi2Byte bytes[],
    size_t size,
    fmi2FMUstate* state)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2DeSerializeFMUstate", MASK_FMUstate)) return fmi2Error;
    if (bytes == nullptr || size < 2 || state == nullptr) {
        component->error("fmi2DeSerializeFMUstate: NULL or too short (" + std::to_string(size) +
            " bytes) serialized state, or NULL state pointer");
        return fmi2Error;
    }
    const unsigned callState = static_cast<unsigned char>(bytes[0]);
    if (stateName(callState) == "unknown" || !(callState & (Instantiated | InitializationMode | StepComplete |
                                                   StepFailed | Terminated | ErrorState))) {
        component->error("fmi2DeSerializeFMUstate: the bytes are not a serialized state of this FMU");
        return fmi2Error;
    }
    return guarded(component, "fmi2DeSerializeFMUstate", [&] {
        fmi2FMUstate fresh = nullptr;
        component->slave->DeSerializeFMUstate(bytes + 1, size - 1, fresh);
        component->savedStates[fresh] = callState;
        *state = fresh;
        return fmi2OK;
    }, false);
}


fmi2Status fmi2GetDirectionalDerivative(
    fmi2Component c,
    const fmi2ValueReference[],
    size_t,
    const fmi2ValueReference[],
    size_t,
    const fmi2Real[],
    fmi2Real[])
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2GetDirectionalDerivative", MASK_DirectionalDerivative)) return fmi2Error;
    component->error("fmi2GetDirectionalDerivative is not supported (providesDirectionalDerivative=false)");
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(
    fmi2Component c,
    const fmi2ValueReference[],
    size_t,
    const fmi2Integer[],
    const fmi2Real[])
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2SetRealInputDerivatives", MASK_SetRealInputDerivatives)) return fmi2Error;
    component->error("fmi2SetRealInputDerivatives is not supported (canInterpolateInputs=false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(
    fmi2Component c,
    const fmi2ValueReference[],
    size_t,
    const fmi2Integer[],
    fmi2Real[])
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2GetRealOutputDerivatives", MASK_GetRealOutputDerivatives)) return fmi2Error;
    component->error("fmi2GetRealOutputDerivatives is not supported (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(
    fmi2Component c,
    fmi2Real currentCommunicationPoint,
    fmi2Real communicationStepSize,
    fmi2Boolean /*noSetFMUStatePriorToCurrentPoint*/)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2DoStep", MASK_DoStep)) return fmi2Error;
    return guarded(component, "fmi2DoStep", [&] {
        const auto ok = component->slave->DoStep(
            currentCommunicationPoint,
            communicationStepSize);
        if (ok) {
            component->lastSuccessfulTime =
                currentCommunicationPoint + communicationStepSize;
            return fmi2OK;
        }
        // the slave rolled the step back: nothing of it was computed
        component->lastSuccessfulTime = currentCommunicationPoint;
        component->state = StepFailed;
        return fmi2Discard;
    }, true);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    allowed(component, "fmi2CancelStep", MASK_CancelStep); // fmi2DoStep never returns fmi2Pending
    return fmi2Error;
}


/* Inquire slave status */
fmi2Status fmi2GetStatus(
    fmi2Component c,
    const fmi2StatusKind s,
    fmi2Status* value)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2GetStatus", MASK_GetStatus)) return fmi2Error;
    if (value == nullptr) {
        component->error("fmi2GetStatus: NULL pointer for the value");
        return fmi2Error;
    }
    if (s == fmi2DoStepStatus) {
        // only meaningful after fmi2Pending, which this FMU never returns (asynchronous steps unsupported)
        component->logger->log(fmi2Discard, "logStatusDiscard",
            "fmi2GetStatus(fmi2DoStepStatus): fmi2DoStep never returns fmi2Pending here");
        return fmi2Discard;
    }
    component->logger->log(fmi2Discard, "logStatusDiscard",
        "fmi2GetStatus: status kind " + std::to_string(static_cast<int>(s)) + " has no fmi2Status value");
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(
    fmi2Component c,
    const fmi2StatusKind s,
    fmi2Real* value)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2GetRealStatus", MASK_GetStatus)) return fmi2Error;
    if (value == nullptr) {
        component->error("fmi2GetRealStatus: NULL pointer for the value");
        return fmi2Error;
    }
    if (s == fmi2LastSuccessfulTime) {
        *value = component->lastSuccessfulTime;
        return fmi2OK;
    }
    component->logger->log(fmi2Discard, "logStatusDiscard",
        "fmi2GetRealStatus: status kind " + std::to_string(static_cast<int>(s)) +
            " has no Real value (only fmi2LastSuccessfulTime)");
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(
    fmi2Component c,
    const fmi2StatusKind s,
    fmi2Integer*)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2GetIntegerStatus", MASK_GetStatus)) return fmi2Error;
    component->logger->log(fmi2Discard, "logStatusDiscard",
        "fmi2GetIntegerStatus: status kind " + std::to_string(static_cast<int>(s)) + " has no Integer value");
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(
    fmi2Component c,
    const fmi2StatusKind s,
    fmi2Boolean* value)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2GetBooleanStatus", MASK_GetStatus)) return fmi2Error;
    if (value == nullptr) {
        component->error("fmi2GetBooleanStatus: NULL pointer for the value");
        return fmi2Error;
    }
    if (s == fmi2Terminated) {
        // the slave never asks to end the simulation: a fmi2Discard rolled the step back, retry is possible
        *value = fmi2False;
        return fmi2OK;
    }
    component->logger->log(fmi2Discard, "logStatusDiscard",
        "fmi2GetBooleanStatus: status kind " + std::to_string(static_cast<int>(s)) +
            " has no Boolean value (only fmi2Terminated)");
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(
    fmi2Component c,
    const fmi2StatusKind s,
    fmi2String*)
{
    if (!c) return fmi2Error;
    const auto component = static_cast<Fmi2Component*>(c);
    if (!allowed(component, "fmi2GetStringStatus", MASK_GetStatus)) return fmi2Error;
    component->logger->log(fmi2Discard, "logStatusDiscard",
        "fmi2GetStringStatus: status kind " + std::to_string(static_cast<int>(s)) + " has no String value");
    return fmi2Discard;
}
}
