
#ifndef PYTHONFMU_CALLSTATE_HPP
#define PYTHONFMU_CALLSTATE_HPP

#include <string>

namespace pythonfmu
{

// The states of an FMI 2.0 co-simulation slave (FMI 2.0.4, section 4.2.4) as bits,
// and for each function the states it may be called in (fmu_src/README.md has the table).
enum CallState : unsigned
{
    Instantiated = 1u << 0,
    InitializationMode = 1u << 1,
    StepComplete = 1u << 2,
    StepInProgress = 1u << 3,
    StepFailed = 1u << 4,
    StepCanceled = 1u << 5,
    Terminated = 1u << 6,
    ErrorState = 1u << 7,
};

constexpr unsigned ANY_STATE = Instantiated | InitializationMode | StepComplete | StepInProgress | StepFailed |
    StepCanceled | Terminated | ErrorState;
constexpr unsigned MASK_FreeInstance = ANY_STATE & ~StepInProgress;
constexpr unsigned MASK_SetupExperiment = Instantiated;
constexpr unsigned MASK_EnterInitializationMode = Instantiated;
constexpr unsigned MASK_ExitInitializationMode = InitializationMode;
constexpr unsigned MASK_Terminate = StepComplete | StepFailed;
constexpr unsigned MASK_Reset = MASK_FreeInstance;
constexpr unsigned MASK_Get = InitializationMode | StepComplete | StepFailed | StepCanceled | Terminated | ErrorState;
constexpr unsigned MASK_Set = Instantiated | InitializationMode | StepComplete;
constexpr unsigned MASK_FMUstate = MASK_FreeInstance;
constexpr unsigned MASK_DirectionalDerivative = MASK_Get;
constexpr unsigned MASK_SetRealInputDerivatives = Instantiated | InitializationMode | StepComplete;
constexpr unsigned MASK_GetRealOutputDerivatives = StepComplete | StepFailed | StepCanceled | Terminated | ErrorState;
constexpr unsigned MASK_DoStep = StepComplete;
constexpr unsigned MASK_CancelStep = StepInProgress;
constexpr unsigned MASK_GetStatus = StepComplete | StepInProgress | StepFailed | Terminated;

inline std::string stateName(unsigned state)
{
    switch (state) {
        case Instantiated: return "Instantiated";
        case InitializationMode: return "InitializationMode";
        case StepComplete: return "StepComplete";
        case StepInProgress: return "StepInProgress";
        case StepFailed: return "StepFailed";
        case StepCanceled: return "StepCanceled";
        case Terminated: return "Terminated";
        case ErrorState: return "Error";
        default: return "unknown";
    }
}

inline std::string stateNames(unsigned mask)
{
    std::string out;
    for (unsigned bit = 1; bit <= ErrorState; bit <<= 1) {
        if (mask & bit) out += (out.empty() ? "" : ", ") + stateName(bit);
    }
    return out;
}

} // namespace pythonfmu

#endif // PYTHONFMU_CALLSTATE_HPP
