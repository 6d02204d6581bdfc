/* Copyright 2016-2019, SINTEF Ocean.
 * This Source Code Form is subject to the terms of the Mozilla Public
 * License, v. 2.0. If a copy of the MPL was not distributed with this
 * file, You can obtain one at http://mozilla.org/MPL/2.0/.
 */
#include "cppfmu/cppfmu_cs.hpp"

#include <exception>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>

namespace
{
// The FMI 3.0 co-simulation states of this FMU (FMI 3.0.2, section 4.2.1) as bits. It declares no
// structural parameters, no event mode and no clocks, so Configuration, Reconfiguration, Event, Clock
// Activation and Intermediate Update mode never occur; fmi3ExitInitializationMode goes to Step Mode.
// A doStep that returns fmi3Discard rolls the step back and stays in Step Mode. fmu_src/README.md has the
// call x state table.
enum CallState : unsigned
{
    Instantiated = 1u << 0,
    InitializationMode = 1u << 1,
    StepMode = 1u << 2,
    Terminated = 1u << 3,
    ErrorState = 1u << 4,
    FatalState = 1u << 5,
};

constexpr unsigned ANY_STATE = Instantiated | InitializationMode | StepMode | Terminated | ErrorState | FatalState;
constexpr unsigned NOT_FATAL = ANY_STATE & ~FatalState;
constexpr unsigned MASK_EnterInitializationMode = Instantiated;
constexpr unsigned MASK_ExitInitializationMode = InitializationMode;
constexpr unsigned MASK_DoStep = StepMode;
constexpr unsigned MASK_Terminate = StepMode;
constexpr unsigned MASK_Reset = NOT_FATAL;
constexpr unsigned MASK_Get = InitializationMode | StepMode | Terminated | ErrorState;
constexpr unsigned MASK_Set = Instantiated | InitializationMode | StepMode;
constexpr unsigned MASK_FMUState = NOT_FATAL;
constexpr unsigned MASK_SetDebugLogging = NOT_FATAL;
constexpr unsigned MASK_Never = 0; // modes this FMU does not have (see above)

std::string stateName(unsigned state)
{
    switch (state) {
        case Instantiated: return "Instantiated";
        case InitializationMode: return "InitializationMode";
        case StepMode: return "StepMode";
        case Terminated: return "Terminated";
        case ErrorState: return "Error";
        case FatalState: return "Fatal";
        default: return "unknown";
    }
}

std::string stateNames(unsigned mask)
{
    std::string out;
    for (unsigned bit = 1; bit <= FatalState; bit <<= 1) {
        if (mask & bit) out += (out.empty() ? "" : ", ") + stateName(bit);
    }
    return out.empty() ? "none: this FMU has no configuration, event or clock modes" : out;
}
} // namespace

// An FMI function this library does not provide: fmi3Error with a message (an exception leaving an
// extern "C" function would terminate the host process).
#define NOT_IMPLEMENTED_IN(instance) do { \
    if (instance == nullptr) return fmi3Error; \
    reinterpret_cast<Component*>(instance)->logger.Log( \
        fmi3Error, "logStatusError", (std::string("function ") + __func__ + " is not implemented").c_str()); \
    return fmi3Error; } while (false)


#define NOT_IMPLEMENTED_GETTER(suffix, var) fmi3Status fmi3Get##suffix( \
    fmi3Instance c, \
    const fmi3ValueReference vr[], \
    size_t nValueReferences, \
    var values[], \
    size_t nValues) { NOT_IMPLEMENTED_IN(c);}  

#define NOT_IMPLEMENTED_SETTER(suffix, var) fmi3Status fmi3Set##suffix ( \
    fmi3Instance c, \
    const fmi3ValueReference vr[], \
    size_t nValueReferences, \
    const var values[], \
    size_t nValues) { NOT_IMPLEMENTED_IN(c);}  

namespace
{
// A struct that holds all the data for one model instance.
struct Component
{
    Component(cppfmu::FMIComponentEnvironment instanceEnvironment,
        cppfmu::FMICallbackLogger logCallback,
        cppfmu::FMIBoolean loggingOn) : loggerSettings{std::make_shared<cppfmu::Logger::Settings>()},
        logger{instanceEnvironment, logCallback, loggerSettings}
    {
        loggerSettings->debugLoggingEnabled = (loggingOn == cppfmu::FMITrue);
    }

    // General
    std::shared_ptr<cppfmu::Logger::Settings> loggerSettings;
    cppfmu::Logger logger;
    unsigned state{Instantiated};
    std::map<fmi3FMUState, unsigned> savedStates; // FMU states handed out -> call state taken in

    // Co-simulation
    std::unique_ptr<cppfmu::SlaveInstance> slave;
};

// False (after one fmi3Error message naming the call, the state and the states it is allowed in) if `fn`
// may not be called now; a NULL instance is refused without a message (there is no logger).
bool allowed(Component* c, const char* fn, unsigned mask)
{
    if (c == nullptr) return false;
    if (c->state & mask) return true;
    c->logger.Log(fmi3Error, "logStatusError", (std::string(fn) + " is not allowed in state " +
        stateName(c->state) + " (allowed in: " + stateNames(mask) + ")").c_str());
    return false;
}

// Runs `body` (returning a status) if `fn` is allowed in the current state. An exception is logged and
// becomes fmi3Error (fmi3Fatal for cppfmu::FatalError, which moves the instance to Fatal); with
// `failureIsError` a failed model computation (an exception or an fmi3Error) moves it to Error (a refused
// value does not: it changes nothing).
template<typename Body>
fmi3Status guarded(Component* c, const char* fn, unsigned mask, bool failureIsError, Body&& body)
{
    if (!allowed(c, fn, mask)) return fmi3Error;
    try {
        const fmi3Status status = body();
        if (status == fmi3Fatal) c->state = FatalState;
        else if (status == fmi3Error && failureIsError) c->state = ErrorState;
        return status;
    } catch (const cppfmu::FatalError& e) {
        c->logger.Log(fmi3Fatal, "logStatusFatal", e.what());
        c->state = FatalState;
        return fmi3Fatal;
    } catch (const std::exception& e) {
        c->logger.Log(fmi3Error, "logStatusError", e.what());
        if (failureIsError) c->state = ErrorState;
        return fmi3Error;
    }
}

// A handle of fmi3GetFMUState/fmi3DeserializeFMUState of this instance, not yet freed.
bool knownState(Component* c, const char* fn, fmi3FMUState state)
{
    if (state != nullptr && c->savedStates.count(state)) return true;
    c->logger.Log(fmi3Error, "logStatusError", (std::string(fn) +
        ": the FMU state is NULL or was not made by this instance (or already freed)").c_str());
    return false;
}
} // namespace


// FMI functions
extern "C" {

// =============================================================================
// FMI 3.0 functions
// =============================================================================


const char* fmi3GetVersion()
{
    return "3.0";
}


fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName,
    fmi3String instantiationToken,
    fmi3String fmuResourceLocation,
    fmi3Boolean visible,
    fmi3Boolean loggingOn,
    fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed,
    fmi3ValueReference const[],
    size_t nRequiredIntermediateVariables,
    fmi3InstanceEnvironment environment,
    fmi3LogMessageCallback logMessage,
    fmi3IntermediateUpdateCallback intermediateUpdate )
{
    try {
        auto component = std::make_unique<Component>(
            environment,
            logMessage,
            loggingOn);
        component->slave = CppfmuInstantiateSlave(
            instanceName,
            instantiationToken,
            fmuResourceLocation,
            "application/x-fmu-sharedlibrary",
            0.0,
            visible,
            cppfmu::FMIFalse,
            component->logger);
        return component.release();
    } catch (const cppfmu::FatalError& e) {
        if (logMessage)
        {
            logMessage(environment, fmi3Fatal, "logStatusFatal", e.what());
        }
        return nullptr;
    } catch (const std::exception& e) {
        if (logMessage)
        {
            logMessage(environment, fmi3Error, "logStatusError", e.what());
        }
        return nullptr;
    }
}

fmi3Instance fmi3InstantiateModelExchange(
    fmi3String                 instanceName,
    fmi3String                 instantiationToken,
    fmi3String                 resourcePath,
    fmi3Boolean                visible,
    fmi3Boolean                loggingOn,
    fmi3InstanceEnvironment    environment,
    fmi3LogMessageCallback     logMessage)
{
    try {
        auto component = std::make_unique<Component>(
            environment,
            logMessage,
            loggingOn);
        component->slave = CppfmuInstantiateSlave(
            instanceName,
            instantiationToken,
            resourcePath,
            "application/x-fmu-sharedlibrary",
            0.0,
            visible,
            cppfmu::FMIFalse,
            component->logger);
        return component.release();
    } catch (const cppfmu::FatalError& e) {
        if (logMessage)
        {
            logMessage(environment, fmi3Fatal, "logStatusFatal", e.what());
        }
        return nullptr;
    } catch (const std::exception& e) {
        if (logMessage)
        {
            logMessage(environment, fmi3Error, "logStatusError", e.what());
        }
        return nullptr;
    }

}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String                     instanceName,
    fmi3String                     instantiationToken,
    fmi3String                     resourcePath,
    fmi3Boolean                    visible,
    fmi3Boolean                    loggingOn,
    fmi3InstanceEnvironment        instanceEnvironment,
    fmi3LogMessageCallback         logMessage,
    fmi3ClockUpdateCallback        clockUpdate,
    fmi3LockPreemptionCallback     lockPreemption,
    fmi3UnlockPreemptionCallback   unlockPreemption)
{
    if (logMessage) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
            "scheduled execution is not supported (only co-simulation)");
    }
    return nullptr;
}


void fmi3FreeInstance(fmi3Instance c)
{
    // allowed in every state; the slave frees the FMU states it handed out with itself
    delete reinterpret_cast<Component*>(c);
}


fmi3Status fmi3SetDebugLogging(
    fmi3Instance c,
    fmi3Boolean loggingOn,
    size_t nCategories,
    const fmi3String categories[])
{
    const auto component = reinterpret_cast<Component*>(c);
    if (!allowed(component, "fmi3SetDebugLogging", MASK_SetDebugLogging)) return fmi3Error;
    if (nCategories > 0 && categories == nullptr) {
        component->logger.Log(fmi3Error, "logStatusError", "fmi3SetDebugLogging: NULL categories");
        return fmi3Error;
    }

    std::vector<cppfmu::String> newCategories;
    for (size_t i = 0; i < nCategories; ++i) {
        newCategories.push_back(categories[i]);
    }

    component->loggerSettings->debugLoggingEnabled = (loggingOn == fmi3True);
    component->loggerSettings->loggedCategories.swap(newCategories);
    return fmi3OK;
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
    fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3EnterInitializationMode", MASK_EnterInitializationMode, true, [&]() -> fmi3Status {
            // the slave learns the start time here (setup_experiment), as in FMI 2.0's fmi2SetupExperiment
            component->slave->SetupExperiment(toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
            component->slave->EnterInitializationMode();
            component->state = InitializationMode;
            return fmi3OK;
    });
}


fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3ExitInitializationMode", MASK_ExitInitializationMode, true, [&]() -> fmi3Status {
            component->slave->ExitInitializationMode();
            component->state = StepMode; // no event mode: straight to Step Mode
            return fmi3OK;
    });
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c)
{
    // no structural parameters, no event mode: never allowed (see CallState above)
    return allowed(reinterpret_cast<Component*>(c), "fmi3EnterConfigurationMode", MASK_Never) ? fmi3OK : fmi3Error;
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c)
{
    // no structural parameters, no event mode: never allowed (see CallState above)
    return allowed(reinterpret_cast<Component*>(c), "fmi3ExitConfigurationMode", MASK_Never) ? fmi3OK : fmi3Error;
}

fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    // no structural parameters, no event mode: never allowed (see CallState above)
    return allowed(reinterpret_cast<Component*>(c), "fmi3EnterEventMode", MASK_Never) ? fmi3OK : fmi3Error;
}

fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    // no structural parameters, no event mode: never allowed (see CallState above)
    return allowed(reinterpret_cast<Component*>(c), "fmi3EnterStepMode", MASK_Never) ? fmi3OK : fmi3Error;
}


fmi3Status fmi3Terminate(fmi3Instance c)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3Terminate", MASK_Terminate, true, [&]() -> fmi3Status {
            component->slave->Terminate();
            component->state = Terminated;
            return fmi3OK;
    });
}


fmi3Status fmi3Reset(fmi3Instance c)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3Reset", MASK_Reset, true, [&]() -> fmi3Status {
            component->slave->Reset();
            component->state = Instantiated;
            return fmi3OK;
    });
}


fmi3Status fmi3GetFloat64(
    fmi3Instance c,
    const fmi3ValueReference vr[],
    size_t nvr,
    fmi3Float64 values[],
    size_t nValues)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3GetFloat64", MASK_Get, false, [&]() -> fmi3Status {
            component->slave->GetFloat64(vr, nvr, values, nValues);
            return fmi3OK;
    });
}

fmi3Status fmi3GetInt32(
    fmi3Instance c,
    const fmi3ValueReference vr[],
    size_t nvr,
    fmi3Int32 values[],
    size_t nValues)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3GetInt32", MASK_Get, false, [&]() -> fmi3Status {
            component->slave->GetInt32(vr, nvr, values, nValues);
            return fmi3OK;
    });
}

fmi3Status fmi3GetInt64(
    fmi3Instance c,
    const fmi3ValueReference vr[],
    size_t nvr,
    fmi3Int64 values[],
    size_t nValues)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3GetInt64", MASK_Get, false, [&]() -> fmi3Status {
            component->slave->GetInt64(vr, nvr, values, nValues);
            return fmi3OK;
    });
}

fmi3Status fmi3GetUInt64(
    fmi3Instance c,
    const fmi3ValueReference vr[],
    size_t nvr,
    fmi3UInt64 values[],
    size_t nValues)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3GetUInt64", MASK_Get, false, [&]() -> fmi3Status {
            component->slave->GetUInt64(vr, nvr, values, nValues);
            return fmi3OK;
    });
}

fmi3Status fmi3GetBoolean(
    fmi3Instance c,
    const fmi3ValueReference vr[],
    size_t nvr,
    fmi3Boolean values[],
    size_t nValues)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3GetBoolean", MASK_Get, false, [&]() -> fmi3Status {
            component->slave->GetBoolean(vr, nvr, values, nValues);
            return fmi3OK;
    });
}

fmi3Status fmi3GetString(
    fmi3Instance c,
    const fmi3ValueReference vr[],
    size_t nvr,
    fmi3String values[],
    size_t nValues)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3GetString", MASK_Get, false, [&]() -> fmi3Status {
            component->slave->GetString(vr, nvr, values, nValues);
            return fmi3OK;
    });
}


fmi3Status fmi3SetFloat64(
    fmi3Instance c,
    const fmi3ValueReference vr[],
    size_t nvr,
    const fmi3Float64 value[],
    size_t nValues)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3SetFloat64", MASK_Set, false, [&]() -> fmi3Status {
            component->slave->SetFloat64(vr, nvr, value, nValues);
            return fmi3OK;
    });
}

fmi3Status fmi3SetInt32(
    fmi3Instance c,
    const fmi3ValueReference vr[],
    size_t nvr,
    const fmi3Int32 values[],
    size_t nValues)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3SetInt32", MASK_Set, false, [&]() -> fmi3Status {
            component->slave->SetInt32(vr, nvr, values, nValues);
            return fmi3OK;
    });
}

fmi3Status fmi3SetInt64(
    fmi3Instance c,
    const fmi3ValueReference vr[],
    size_t nvr,
    const fmi3Int64 values[],
    size_t nValues)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3SetInt64", MASK_Set, false, [&]() -> fmi3Status {
            component->slave->SetInt64(vr, nvr, values, nValues);
            return fmi3OK;
    });
}

fmi3Status fmi3SetUInt64(
    fmi3Instance c,
    const fmi3ValueReference vr[],
    size_t nvr,
    const fmi3UInt64 values[],
    size_t nValues)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3SetUInt64", MASK_Set, false, [&]() -> fmi3Status {
            component->slave->SetUInt64(vr, nvr, values, nValues);
            return fmi3OK;
    });
}

fmi3Status fmi3SetBoolean(
    fmi3Instance c,
    const fmi3ValueReference vr[],
    size_t nvr,
    const fmi3Boolean values[],
    size_t nValues)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3SetBoolean", MASK_Set, false, [&]() -> fmi3Status {
            component->slave->SetBoolean(vr, nvr, values, nValues);
            return fmi3OK;
    });
}

fmi3Status fmi3SetString(
    fmi3Instance c,
    const fmi3ValueReference vr[],
    size_t nvr,
    const fmi3String values[],
    size_t nValues)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3SetString", MASK_Set, false, [&]() -> fmi3Status {
            component->slave->SetString(vr, nvr, values, nValues);
            return fmi3OK;
    });
}

fmi3Status fmi3GetContinuousStates(
    fmi3Instance c,
    fmi3Float64 continuousStates[],
    size_t nStates)
{
    auto component = reinterpret_cast<Component*>(c);
    try {
        component->slave->GetContinuousStates(continuousStates, nStates);
        return fmi3OK;  
    } catch (const cppfmu::FatalError& e) {
        component->logger.Log(fmi3Fatal, "logStatusFatal", e.what());
        return fmi3Fatal;
    } catch (const std::exception& e) {
        component->logger.Log(fmi3Error, "logStatusError", e.what());
        return fmi3Error;
    }
}

fmi3Status fmi3GetContinuousStateDerivatives(
    fmi3Instance c,
    fmi3Float64 derivatives[],
    size_t nStates)
{
    auto component = reinterpret_cast<Component*>(c);
    try {
        component->slave->GetContinuousStateDerivatives(derivatives, nStates);
        return fmi3OK;
    } catch (const cppfmu::FatalError& e) {
        component->logger.Log(fmi3Fatal, "logStatusFatal", e.what());
        return fmi3Fatal;
    } catch (const std::exception& e) {
        component->logger.Log(fmi3Error, "logStatusError", e.what());
        return fmi3Error;
    }
}

fmi3Status fmi3SetTime(
    fmi3Instance c,
    fmi3Float64 time)
{
    auto component = reinterpret_cast<Component*>(c);
    try {
        component->slave->SetTime(time);
        return fmi3OK;
    } catch (const cppfmu::FatalError& e) {
        component->logger.Log(fmi3Fatal, "logStatusFatal", e.what());
        return fmi3Fatal;
    } catch (const std::exception& e) {
        component->logger.Log(fmi3Error, "logStatusError", e.what());
        return fmi3Error;
    }
}

fmi3Status fmi3SetContinuousStates(
    fmi3Instance c,
    const fmi3Float64 continuousStates[],
    size_t nStates)
{
    auto component = reinterpret_cast<Component*>(c);
    try {
        component->slave->SetContinuousStates(continuousStates, nStates);
        return fmi3OK;
    } catch (const cppfmu::FatalError& e) {
        component->logger.Log(fmi3Fatal, "logStatusFatal", e.what());
        return fmi3Fatal;
    } catch (const std::exception& e) {
        component->logger.Log(fmi3Error, "logStatusError", e.what());
        return fmi3Error;
    }
}

fmi3Status fmi3GetEventIndicators(
    fmi3Instance c,
    fmi3Float64 eventIndicators[],
    size_t nEventIndicators)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3GetEventIndicators", MASK_Never, false, [&]() -> fmi3Status {
            component->slave->GetEventIndicators(eventIndicators, nEventIndicators);
            return fmi3OK;
    });
}

fmi3Status fmi3GetNominalsOfContinuousStates(
    fmi3Instance c,
    fmi3Float64 nominalContinuousStates[],
    size_t nStates)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3GetNominalsOfContinuousStates", MASK_Never, false, [&]() -> fmi3Status {
            component->slave->GetNominalsOfContinuousStates(nominalContinuousStates, nStates);
            return fmi3OK;  
    });
}

fmi3Status fmi3GetNumberOfContinuousStates(
    fmi3Instance c, 
    std::size_t * nContinuousStates)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3GetNumberOfContinuousStates", MASK_Never, false, [&]() -> fmi3Status {
            component->slave->GetNumberOfContinuousStates(*nContinuousStates);
            return fmi3OK;
    });
}

fmi3Status fmi3GetNumberOfEventIndicators(
    fmi3Instance c, 
    std::size_t * nEventIndicators)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3GetNumberOfEventIndicators", MASK_Never, false, [&]() -> fmi3Status {
            component->slave->GetNumberOfEventIndicators(*nEventIndicators);
            return fmi3OK;
    });
}


fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c,
    fmi3Boolean* discreteStatesNeedUpdate,
    fmi3Boolean* terminateSimulation,
    fmi3Boolean* nominalContinuousStatesChanged,
    fmi3Boolean* valuesOfContinuousStatesChanged,
    fmi3Boolean* nextEventTimeDefined,
    fmi3Float64* nextEventTime)
{
    const auto component = reinterpret_cast<Component*>(c);
    return guarded(component, "fmi3UpdateDiscreteStates", MASK_Never, false, [&]() -> fmi3Status {
            component->slave->UpdateDiscreteStates(
                discreteStatesNeedUpdate,
                terminateSimulation,
                nominalContinuousStatesChanged,
                valuesOfContinuousStatesChanged,
                nextEventTimeDefined,
                nextEventTime);
            return fmi3OK;
    });
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c)
{
    // no structural parameters, no event mode: never allowed (see CallState above)
    return allowed(reinterpret_cast<Component*>(c), "fmi3EnterContinuousTimeMode", MASK_Never) ? fmi3OK : fmi3Error;
}

fmi3Status fmi3CompletedIntegratorStep(
    fmi3Instance c,
    fmi3Boolean,
    fmi3Boolean*,
    fmi3Boolean*)
{
    // a model-exchange function: this is a co-simulation FMU
    return allowed(reinterpret_cast<Component*>(c), "fmi3CompletedIntegratorStep", MASK_Never) ? fmi3OK : fmi3Error;
}



fmi3Status fmi3GetFMUState(
    fmi3Instance c,
    fmi3FMUState* state)
{
    const auto component = reinterpret_cast<Component*>(c);
    if (!allowed(component, "fmi3GetFMUState", MASK_FMUState)) return fmi3Error;
    if (state == nullptr) {
        component->logger.Log(fmi3Error, "logStatusError", "fmi3GetFMUState: NULL pointer for the state");
        return fmi3Error;
    }
    return guarded(component, "fmi3GetFMUState", MASK_FMUState, false, [&]() -> fmi3Status {
            // FMI 3.0: a non-NULL *state is a state of this instance to overwrite
            if (*state != nullptr && component->savedStates.count(*state)) {
                component->slave->FreeFMUstate(*state);
                component->savedStates.erase(*state);
            }
            fmi3FMUState fresh = nullptr;
            component->slave->GetFMUstate(fresh);
            component->savedStates[fresh] = component->state;
            *state = fresh;
            return fmi3OK;
    });
}

fmi3Status fmi3SetFMUState(
    fmi3Instance c,
    fmi3FMUState state)
{
    const auto component = reinterpret_cast<Component*>(c);
    if (!allowed(component, "fmi3SetFMUState", MASK_FMUState)) return fmi3Error;
    if (!knownState(component, "fmi3SetFMUState", state)) return fmi3Error;
    return guarded(component, "fmi3SetFMUState", MASK_FMUState, true, [&]() -> fmi3Status {
            component->slave->SetFMUstate(state);
            component->state = component->savedStates[state]; // the call state it was taken in
            return fmi3OK;
    });
}

fmi3Status fmi3FreeFMUState(
    fmi3Instance c,
    fmi3FMUState* state)
{
    const auto component = reinterpret_cast<Component*>(c);
    if (!allowed(component, "fmi3FreeFMUState", MASK_FMUState)) return fmi3Error;
    if (state == nullptr || *state == nullptr) return fmi3OK; // freeing NULL is a no-op
    if (!knownState(component, "fmi3FreeFMUState", *state)) return fmi3Error;
    return guarded(component, "fmi3FreeFMUState", MASK_FMUState, false, [&]() -> fmi3Status {
            component->slave->FreeFMUstate(*state);
            component->savedStates.erase(*state);
            *state = nullptr;
            return fmi3OK;
    });
}

// Serialized state: one byte of call state, then the slave's bytes.
fmi3Status fmi3SerializedFMUStateSize(
    fmi3Instance c,
    fmi3FMUState state,
    size_t* size)
{
    const auto component = reinterpret_cast<Component*>(c);
    if (!allowed(component, "fmi3SerializedFMUStateSize", MASK_FMUState)) return fmi3Error;
    if (!knownState(component, "fmi3SerializedFMUStateSize", state)) return fmi3Error;
    if (size == nullptr) {
        component->logger.Log(fmi3Error, "logStatusError", "fmi3SerializedFMUStateSize: NULL pointer for the size");
        return fmi3Error;
    }
    return guarded(component, "fmi3SerializedFMUStateSize", MASK_FMUState, false, [&]() -> fmi3Status {
            *size = component->slave->SerializedFMUstateSize(state) + 1;
            return fmi3OK;
    });
}

fmi3Status fmi3SerializeFMUState(
    fmi3Instance c,
    fmi3FMUState state,
    fmi3Byte bytes[],
    size_t size)
{
    const auto component = reinterpret_cast<Component*>(c);
    if (!allowed(component, "fmi3SerializeFMUState", MASK_FMUState)) return fmi3Error;
    if (!knownState(component, "fmi3SerializeFMUState", state)) return fmi3Error;
    return guarded(component, "fmi3SerializeFMUState", MASK_FMUState, false, [&]() -> fmi3Status {
            const size_t needed = component->slave->SerializedFMUstateSize(state) + 1;
            if (bytes == nullptr || size < needed) {
                throw std::runtime_error("fmi3SerializeFMUState: the buffer holds " + std::to_string(size) +
                    " bytes, the state needs " + std::to_string(needed) + " (fmi3SerializedFMUStateSize)");
            }
            bytes[0] = static_cast<fmi3Byte>(component->savedStates[state]);
            component->slave->SerializeFMUstate(state, bytes + 1, size - 1);
            return fmi3OK;
    });
}

fmi3Status fmi3DeserializeFMUState(
    fmi3Instance c,
    const fmi3Byte bytes[],
    size_t size,
    fmi3FMUState* state)
{
    const auto component = reinterpret_cast<Component*>(c);
    if (!allowed(component, "fmi3DeserializeFMUState", MASK_FMUState)) return fmi3Error;
    if (bytes == nullptr || size < 2 || state == nullptr) {
        component->logger.Log(fmi3Error, "logStatusError", ("fmi3DeserializeFMUState: NULL or too short (" +
            std::to_string(size) + " bytes) serialized state, or NULL state pointer").c_str());
        return fmi3Error;
    }
    const unsigned callState = static_cast<unsigned char>(bytes[0]);
    if (stateName(callState) == "unknown" || callState == FatalState) {
        component->logger.Log(fmi3Error, "logStatusError",
            "fmi3DeserializeFMUState: the bytes are not a serialized state of this FMU");
        return fmi3Error;
    }
    return guarded(component, "fmi3DeserializeFMUState", MASK_FMUState, false, [&]() -> fmi3Status {
            fmi3FMUState fresh = nullptr;
            component->slave->DeSerializeFMUstate(bytes + 1, size - 1, fresh);
            component->savedStates[fresh] = callState;
            *state = fresh;
            return fmi3OK;
    });
}


fmi3Status fmi3GetDirectionalDerivative(
    fmi3Instance c,
    const fmi3ValueReference[],
    size_t,
    const fmi3ValueReference[],
    size_t,
    const fmi3Float64[],
    size_t,
    fmi3Float64[],
    size_t)
{
    if (c == nullptr) return fmi3Error;
    reinterpret_cast<Component*>(c)->logger.Log(fmi3Error, "logStatusError",
        "FMI function not supported: fmi3GetDirectionalDerivative");
    return fmi3Error;
}

fmi3Status fmi3GetOutputDerivatives(
    fmi3Instance c,
    const fmi3ValueReference[],
    size_t,
    const fmi3Int32[],
    fmi3Float64[],
    size_t)
{
    if (c == nullptr) return fmi3Error;
    reinterpret_cast<Component*>(c)->logger.Log(fmi3Error, "logStatusError",
        "FMI function not supported: fmi3GetOutputDerivatives");
    return fmi3Error;
}

fmi3Status fmi3DoStep(
    fmi3Instance c,
    fmi3Float64 currentCommunicationPoint,
    fmi3Float64 communicationStepSize,
    fmi3Boolean noSetFmuStatePriorToCurrentPoint,
    fmi3Boolean* eventHandlingNeeded ,
    fmi3Boolean* terminateSimulation,
    fmi3Boolean* earlyReturn,
    fmi3Float64* lastSuccessfulTime)
{
    const auto component = reinterpret_cast<Component*>(c);
    if (lastSuccessfulTime == nullptr || eventHandlingNeeded == nullptr || terminateSimulation == nullptr ||
        earlyReturn == nullptr) {
        if (component != nullptr) {
            component->logger.Log(fmi3Error, "logStatusError", "fmi3DoStep: NULL pointer for an output argument");
        }
        return fmi3Error;
    }
    // fmi3Discard (a refused step budget, a numerical blow-up) rolls the step back: the instance stays in
    // Step Mode, at the start of the step, for a retry with a smaller step or a saved state
    return guarded(component, "fmi3DoStep", MASK_DoStep, true, [&]() -> fmi3Status {
            double endTime = currentCommunicationPoint;
            const auto status = component->slave->DoStep(
                currentCommunicationPoint,
                communicationStepSize,
                noSetFmuStatePriorToCurrentPoint,
                eventHandlingNeeded,
                terminateSimulation,
                earlyReturn,
                endTime);
            if (status == fmi3Status::fmi3OK) {
                *lastSuccessfulTime =
                    currentCommunicationPoint + communicationStepSize;
                return fmi3OK;
            } else {
                *lastSuccessfulTime = endTime;
                return status;
            }
    });
}
}

// NOT IMPLEMENTED

NOT_IMPLEMENTED_GETTER(Float32, fmi3Float32);
NOT_IMPLEMENTED_SETTER(Float32, fmi3Float32);

NOT_IMPLEMENTED_GETTER(Int8, fmi3Int8);
NOT_IMPLEMENTED_SETTER(Int8, fmi3Int8);
NOT_IMPLEMENTED_GETTER(Int16, fmi3Int16);
NOT_IMPLEMENTED_SETTER(Int16, fmi3Int16);

NOT_IMPLEMENTED_GETTER(UInt8, fmi3UInt8);
NOT_IMPLEMENTED_SETTER(UInt8, fmi3UInt8);
NOT_IMPLEMENTED_GETTER(UInt16, fmi3UInt16);
NOT_IMPLEMENTED_SETTER(UInt16, fmi3UInt16);
NOT_IMPLEMENTED_GETTER(UInt32, fmi3UInt32);
NOT_IMPLEMENTED_SETTER(UInt32, fmi3UInt32);


fmi3Status fmi3GetClock(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3Clock values[])
{
    NOT_IMPLEMENTED_IN(instance);
}

fmi3Status fmi3SetClock(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3Clock values[])
{
    NOT_IMPLEMENTED_IN(instance);
}

fmi3Status fmi3GetBinary(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    size_t valueSizes[],
    fmi3Binary values[],
    size_t nValues)
{

    NOT_IMPLEMENTED_IN(instance);
}

fmi3Status fmi3SetBinary(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const size_t valueSizes[],
    const fmi3Binary values[],
    size_t nValues)
{
    NOT_IMPLEMENTED_IN(instance);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
    fmi3ValueReference valueReference,
    size_t* nDependencies)
{
    NOT_IMPLEMENTED_IN(instance);
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance,
    fmi3ValueReference dependent,
    size_t elementIndicesOfDependent[],
    fmi3ValueReference independents[],
    size_t elementIndicesOfIndependents[],
    fmi3DependencyKind dependencyKinds[],
    size_t nDependencies)
{
    NOT_IMPLEMENTED_IN(instance);
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance,
    const fmi3ValueReference unknowns[],
    size_t nUnknowns,
    const fmi3ValueReference knowns[],
    size_t nKnowns,
    const fmi3Float64 seed[],
    size_t nSeed,
    fmi3Float64 sensitivity[],
    size_t nSensitivity)
{
    NOT_IMPLEMENTED_IN(instance);
}

fmi3Status fmi3GetIntervalDecimal(
    fmi3Instance instance, 
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences, 
    fmi3Float64 intervals[],
    fmi3IntervalQualifier qualifiers[])
{
  NOT_IMPLEMENTED_IN(instance);
}

fmi3Status fmi3GetIntervalFraction(
    fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3UInt64 intervalCounters[],
    fmi3UInt64 resolutions[],
    fmi3IntervalQualifier qualifiers[])
{
  NOT_IMPLEMENTED_IN(instance);
}

fmi3Status
fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
    size_t nValueReferences, fmi3Float64 shifts[])
{
  NOT_IMPLEMENTED_IN(instance);
}

fmi3Status
fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
    size_t nValueReferences, fmi3UInt64 shiftCounters[], fmi3UInt64 resolutions[])
{
  NOT_IMPLEMENTED_IN(instance);
}

fmi3Status
fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
    size_t nValueReferences, const fmi3Float64 intervals[])
{
  NOT_IMPLEMENTED_IN(instance);
}

fmi3Status
fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
    size_t nValueReferences, const fmi3UInt64 intervalCounters[],
    const fmi3UInt64 resolutions[])
{
  NOT_IMPLEMENTED_IN(instance);
}

fmi3Status
fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
    size_t nValueReferences, const fmi3Float64 shifts[])
{
  NOT_IMPLEMENTED_IN(instance);
}

fmi3Status
fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
    size_t nValueReferences, const fmi3UInt64 shiftCounters[],
    const fmi3UInt64 resolutions[])
{
  NOT_IMPLEMENTED_IN(instance);
}

fmi3Status
fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
  NOT_IMPLEMENTED_IN(instance);
}


fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
    fmi3Float64 activationTime)
{
  NOT_IMPLEMENTED_IN(instance);
}

