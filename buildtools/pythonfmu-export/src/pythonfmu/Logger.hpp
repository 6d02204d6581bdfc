
#ifndef PYTHONFMU_LOGGER_HPP
#define PYTHONFMU_LOGGER_HPP

#include "fmi/fmi2Functions.h"

#include <algorithm>
#include <string>
#include <vector>

namespace pythonfmu
{

class PyLogger
{

public:
    explicit PyLogger(std::string instanceName)
        : instanceName_(std::move(instanceName))
    { }

    void setDebugLogging(bool flag, const std::vector<std::string>& categories = {})
    {
        debugLogging_ = flag;
        categories_ = categories;
    }

    // Logs a message.
    void log(fmi2Status s, const std::string& message)
    {
        log(s, "", message);
    }

    void log(fmi2Status s, const std::string& category, const std::string& message)
    {
        if (s == fmi2Discard || s == fmi2Error || s == fmi2Fatal) {
            debugLog(s, category, message); // why a call failed is not debug output: always report it
            return;
        }
        if (debugLogging_) {
            const auto enabled = [this](const std::string& c) {
                return std::find(categories_.begin(), categories_.end(), c) != categories_.end();
            };
            if (categories_.empty() || enabled("logAll") || enabled(category)) {
                debugLog(s, category, message);
            }
        }
    }

    virtual ~PyLogger() = default;

private:
    bool debugLogging_{false};

protected:
    std::string instanceName_;
    std::vector<std::string> categories_;

    virtual void debugLog(fmi2Status s, const std::string& category, const std::string& message) = 0;
};

} // namespace pythonfmu

#endif // PYTHONFMU_LOGGER_HPP
