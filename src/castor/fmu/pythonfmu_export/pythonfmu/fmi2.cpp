
#include "Logger.hpp"
#include "SlaveInstance.hpp"
#include "fmi/fmi2Functions.h"
#include "fmu_except.hpp"

#include <cctype>   // castor patch 13: std::isxdigit
#include <exception>
#include <fstream>   // castor patch 13: the GUID file
#include <limits>
#include <set>   // castor patch 16: the states handed out
#include <memory>
#include <optional>
#include <regex>

namespace
{

class Fmi2Logger : public pythonfmu::PyLogger
{

public:
    explicit Fmi2Logger(const std::string& instanceName, const fmi2CallbackFunctions* f)
        : PyLogger(instanceName)
        , f_(f)
    { }

protected:
    // castor patch 4: never a null category (hosts build std::string from it)
    void debugLog(fmi2Status s, const std::string& category, const std::string& message) override
    {
        if (f_ == nullptr || f_->logger == nullptr) return;   // castor patch 7: NULL callbacks
        const std::string cat = category.empty() ? statusCategory(s) : category;
        // castor patch 12: the host's logger treats the message as a printf format (it takes
        // varargs), and messages carry text the FMU did not write (paths, names): every '%' is
        // doubled, so that no such text becomes a directive
        std::string escaped;
        escaped.reserve(message.size() + 8);
        for (const char ch : message) {
            if (ch == '%') escaped.push_back('%');
            escaped.push_back(ch);
        }
        f_->logger(f_->componentEnvironment, instanceName_.c_str(), s, cat.c_str(), escaped.c_str());
    }

    static const char* statusCategory(fmi2Status s)
    {
        switch (s) {
            case fmi2Warning: return "logStatusWarning";
            case fmi2Discard: return "logStatusDiscard";
            case fmi2Error: return "logStatusError";
            case fmi2Fatal: return "logStatusFatal";
            case fmi2Pending: return "logStatusPending";
            default: return "logAll";
        }
    }

private:
    const fmi2CallbackFunctions* f_;
};

// A struct that holds all the data for one model instance.
struct Fmi2Component
{

    Fmi2Component(std::unique_ptr<pythonfmu::SlaveInstance> slave, std::unique_ptr<Fmi2Logger> logger)
        : lastSuccessfulTime{std::numeric_limits<double>::quiet_NaN()}
        , slave(std::move(slave))
        , logger(std::move(logger))
    { }

    double lastSuccessfulTime{0};
    bool wantsToTerminate{false};
    // castor patch 16: the FMU states this instance handed out and has not freed (a freed,
    // foreign or forged handle is refused, never dereferenced)
    std::set<fmi2FMUstate> states;

    std::unique_ptr<pythonfmu::SlaveInstance> slave;
    std::unique_ptr<Fmi2Logger> logger;

    bool owns(fmi2FMUstate state) const { return state != nullptr && states.count(state) > 0; }

    fmi2Status notOwned(const char* call) const
    {
        logger->log(fmi2Error, std::string(call) + ": the FMU state is not one of this instance's (NULL, freed, "
                                                   "or from another instance)");
        return fmi2Error;
    }

    ~Fmi2Component()
    {
        for (auto state : states) {
            try {
                slave->FreeFMUstate(state);
            } catch (...) {
            }
        }
    }
};


// castor patch 13: a file URI (RFC 8089) as a local path, percent-decoded; false if it is none
bool resourcePath(const char* uri, std::string& path)
{
    std::string text(uri);
    if (text.compare(0, 5, "file:") != 0) return false;
    text.erase(0, 5);
    if (text.compare(0, 11, "//localhost") == 0 && (text.size() == 11 || text[11] == '/')) {
        text.erase(0, 11);
    } else if (text.compare(0, 2, "//") == 0) {
        if (text.size() < 3 || text[2] != '/') return false;   // another host: not a local folder
        text.erase(0, 2);
    }
    if (text.empty() || text[0] != '/') return false;
#ifdef _WIN32
    if (text.size() >= 3 && text[2] == ':') text.erase(0, 1);   // /C:/dir -> C:/dir
#endif
    path.clear();
    for (size_t i = 0; i < text.size(); ++i) {
        if (text[i] != '%') {
            path.push_back(text[i]);
            continue;
        }
        if (i + 2 >= text.size() || !std::isxdigit(static_cast<unsigned char>(text[i + 1])) ||
            !std::isxdigit(static_cast<unsigned char>(text[i + 2]))) {
            return false;
        }
        const char byte = static_cast<char>(std::stoi(text.substr(i + 1, 2), nullptr, 16));
        if (byte == '\0') return false;
        path.push_back(byte);
        i += 2;
    }
    return true;
}

// castor patch 13: the GUID written into the resources by the build (empty: none written)
std::string builtGuid(const std::string& resources)
{
    std::ifstream file(resources + "/castor_guid.txt");
    std::string guid;
    if (file) std::getline(file, guid);
    if (guid.size() > 64) guid.clear();
    return guid;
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

    // castor patch 7: refuse null arguments with a logged reason instead of crashing
    // (std::string from a null pointer aborts)
    if (instanceName == nullptr || fmuResourceLocation == nullptr) {
        Fmi2Logger early(instanceName ? instanceName : "", functions);
        early.log(fmi2Fatal, std::string("fmi2Instantiate: ") +
            (instanceName == nullptr ? "instanceName is NULL" : "fmuResourceLocation is NULL"));
        return nullptr;
    }
    if (fmuType != fmi2CoSimulation) {
        Fmi2Logger early(instanceName, functions);
        early.log(fmi2Fatal, "fmi2Instantiate: this FMU supports fmi2CoSimulation only");
        return nullptr;
    }

    // castor patch 13: the resource location as a file URI (RFC 8089: file:///path, file:/path,
    // file://localhost/path, percent-encoded), and the GUID the FMU was built with
    std::string resources;
    if (!resourcePath(fmuResourceLocation, resources)) {
        Fmi2Logger early(instanceName, functions);
        early.log(fmi2Error, "fmi2Instantiate: fmuResourceLocation is not a file URI of a local folder "
                             "(allowed: file:///path, file:/path, file://localhost/path, percent-encoded)");
        return nullptr;
    }
    const std::string expected = builtGuid(resources);
    if (!expected.empty() && (fmuGUID == nullptr || expected != fmuGUID)) {
        Fmi2Logger early(instanceName, functions);
        early.log(fmi2Error, "fmi2Instantiate: the fmuGUID is not this FMU's " + expected +
                             ": the model description and the FMU come from different builds");
        return nullptr;
    }

    auto logger = std::make_unique<Fmi2Logger>(instanceName, functions);
    logger->setDebugLogging(loggingOn);

    try {

        auto instance = pythonfmu::createInstance(
            {logger.get(),
                visible == fmi2True,
                instanceName,
                resources,
                nullptr});

        auto component = std::make_unique<Fmi2Component>(std::move(instance), std::move(logger));
        return component.release();
    } catch (const std::exception& e) {
        logger->log(fmi2Fatal, e.what());
        return nullptr;
    }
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
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17

    std::vector<std::string> categoriesVec;
    if (nCategories > 0) {
        // Convert categories to std::vector<std::string>
        categoriesVec.reserve(nCategories);
        for (size_t i = 0; i < nCategories; ++i) {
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
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    try {
        component->slave->SetupExperiment(
            startTime,
            stopTimeDefined ? std::optional(stopTime) : std::nullopt,
            toleranceDefined ? std::optional(tolerance) : std::nullopt);
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}


fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    try {
        component->slave->EnterInitializationMode();
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}


fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    try {
        component->slave->ExitInitializationMode();
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}


fmi2Status fmi2Terminate(fmi2Component c)
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    try {
        component->slave->Terminate();
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}


fmi2Status fmi2Reset(fmi2Component c)
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    try {
        component->slave->Reset();
        // castor patch 15: a reset instance is as instantiated: it does not want to terminate
        component->wantsToTerminate = false;
        component->lastSuccessfulTime = std::numeric_limits<double>::quiet_NaN();
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}


fmi2Status fmi2GetReal(
    fmi2Component c,
    const fmi2ValueReference vr[],
    size_t nvr,
    fmi2Real value[])
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    try {
        component->slave->GetReal(vr, nvr, value);
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}

fmi2Status fmi2GetInteger(
    fmi2Component c,
    const fmi2ValueReference vr[],
    size_t nvr,
    fmi2Integer value[])
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    try {
        component->slave->GetInteger(vr, nvr, value);
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}

fmi2Status fmi2GetBoolean(
    fmi2Component c,
    const fmi2ValueReference vr[],
    size_t nvr,
    fmi2Boolean value[])
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    try {
        component->slave->GetBoolean(vr, nvr, value);
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}

fmi2Status fmi2GetString(
    fmi2Component c,
    const fmi2ValueReference vr[],
    size_t nvr,
    fmi2String value[])
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    try {
        component->slave->GetString(vr, nvr, value);
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}


fmi2Status fmi2SetReal(
    fmi2Component c,
    const fmi2ValueReference vr[],
    size_t nvr,
    const fmi2Real value[])
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    try {
        component->slave->SetReal(vr, nvr, value);
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}

fmi2Status fmi2SetInteger(
    fmi2Component c,
    const fmi2ValueReference vr[],
    size_t nvr,
    const fmi2Integer value[])
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    try {
        component->slave->SetInteger(vr, nvr, value);
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}

fmi2Status fmi2SetBoolean(
    fmi2Component c,
    const fmi2ValueReference vr[],
    size_t nvr,
    const fmi2Boolean value[])
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    try {
        component->slave->SetBoolean(vr, nvr, value);
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}

fmi2Status fmi2SetString(
    fmi2Component c,
    const fmi2ValueReference vr[],
    size_t nvr,
    const fmi2String value[])
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    try {
        component->slave->SetString(vr, nvr, value);
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}


fmi2Status fmi2GetFMUstate(
    fmi2Component c,
    fmi2FMUstate* state)
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    // castor patch 16: a state passed in must be one of this instance's
    if (state == nullptr) return component->notOwned("fmi2GetFMUstate");
    if (*state != nullptr && !component->owns(*state)) return component->notOwned("fmi2GetFMUstate");
    try {
        // castor patch 16: a state passed in is reused (its old content released), not leaked
        fmi2FMUstate fresh = nullptr;
        component->slave->GetFMUstate(fresh);
        if (*state != nullptr) {
            component->slave->FreeFMUstate(*state);
            component->states.erase(*state);
        }
        component->states.insert(fresh);
        *state = fresh;
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}

fmi2Status fmi2SetFMUstate(
    fmi2Component c,
    fmi2FMUstate state)
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    // castor patch 16: a live state of this instance only
    if (!component->owns(state)) return component->notOwned("fmi2SetFMUstate");
    try {
        component->slave->SetFMUstate(state);
        component->wantsToTerminate = false;   // castor patch 16: the restored state goes on
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}

fmi2Status fmi2FreeFMUstate(
    fmi2Component c,
    fmi2FMUstate* state)
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    // castor patch 16: NULL is freed already; a foreign or forged handle is refused
    if (state == nullptr) return component->notOwned("fmi2FreeFMUstate");
    if (*state == nullptr) return fmi2OK;
    if (!component->owns(*state)) return component->notOwned("fmi2FreeFMUstate");
    try {
        // castor patch 16: the handle is forgotten and the caller's pointer cleared
        component->slave->FreeFMUstate(*state);
        component->states.erase(*state);
        *state = nullptr;
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}

fmi2Status fmi2SerializedFMUstateSize(
    fmi2Component c,
    fmi2FMUstate state,
    size_t* size)
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    // castor patch 16: a live state of this instance only, and a size to write to
    if (!component->owns(state)) return component->notOwned("fmi2SerializedFMUstateSize");
    if (size == nullptr) return component->notOwned("fmi2SerializedFMUstateSize");
    try {
        *size = component->slave->SerializedFMUstateSize(state);
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}

fmi2Status fmi2SerializeFMUstate(
    fmi2Component c,
    fmi2FMUstate state,
    fmi2Byte bytes[],
    size_t size)
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    // castor patch 16: a live state of this instance only
    if (!component->owns(state)) return component->notOwned("fmi2SerializeFMUstate");
    try {
        // castor patch 16: the slave refuses a buffer smaller than the state (refused_error)
        component->slave->SerializeFMUstate(state, bytes, size);
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}

fmi2Status fmi2DeSerializeFMUstate(
    fmi2Component c,
    const fmi2Byte bytes[],
    size_t size,
    fmi2FMUstate* state)
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    if (state == nullptr) return component->notOwned("fmi2DeSerializeFMUstate");   // castor patch 16
    try {
        fmi2FMUstate fresh = nullptr;
        component->slave->DeSerializeFMUstate(bytes, size, fresh);
        if (component->owns(*state)) {     // castor patch 16: reused, not leaked
            component->slave->FreeFMUstate(*state);
            component->states.erase(*state);
        }
        component->states.insert(fresh);
        *state = fresh;
        return fmi2OK;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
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
    if (c == nullptr) return fmi2Error;   // castor patch 17
    static_cast<Fmi2Component*>(c)->logger->log(
        fmi2Error,
        "cppfmu",
        "FMI function not supported: fmi2GetDirectionalDerivative");
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(
    fmi2Component c,
    const fmi2ValueReference[],
    size_t,
    const fmi2Integer[],
    const fmi2Real[])
{
    if (c == nullptr) return fmi2Error;   // castor patch 17
    static_cast<Fmi2Component*>(c)->logger->log(
        fmi2Error,
        "cppfmu",
        "FMI function not supported: fmi2SetRealInputDerivatives");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(
    fmi2Component c,
    const fmi2ValueReference[],
    size_t,
    const fmi2Integer[],
    fmi2Real[])
{
    if (c == nullptr) return fmi2Error;   // castor patch 17
    static_cast<Fmi2Component*>(c)->logger->log(
        fmi2Error,
        "cppfmu",
        "FMI function not supported: fmiGetRealOutputDerivatives");
    return fmi2Error;
}

fmi2Status fmi2DoStep(
    fmi2Component c,
    fmi2Real currentCommunicationPoint,
    fmi2Real communicationStepSize,
    fmi2Boolean /*noSetFMUStatePriorToCurrentPoint*/)
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    try {
        double endTime = currentCommunicationPoint;
        const auto ok = component->slave->DoStep(
            currentCommunicationPoint,
            communicationStepSize);
        if (ok) {
            component->lastSuccessfulTime =
                currentCommunicationPoint + communicationStepSize;
            return fmi2OK;
        }

        component->lastSuccessfulTime = endTime;
        component->wantsToTerminate = true;
        return fmi2Discard;
    } catch (const pythonfmu::refused_error&) {
        return fmi2Error;   // castor patch 14: refused and already logged by the slave
    } catch (const pythonfmu::fatal_error& e) {
        component->logger->log(fmi2Fatal, e.what());
        return fmi2Fatal;
    } catch (const std::exception& e) {
        component->logger->log(fmi2Error, e.what());
        return fmi2Error;
    }
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    if (c == nullptr) return fmi2Error;   // castor patch 17
    static_cast<Fmi2Component*>(c)->logger->log(
        fmi2Error,
        "FMI function not supported: fmi2CancelStep");
    return fmi2Error;
}


/* Inquire slave status */
fmi2Status fmi2GetStatus(
    fmi2Component c,
    const fmi2StatusKind,
    fmi2Status*)
{
    if (c == nullptr) return fmi2Error;   // castor patch 17
    static_cast<Fmi2Component*>(c)->logger->log(
        fmi2Error,
        "FMI function not supported: fmi2GetStatus");
    return fmi2Error;
}

fmi2Status fmi2GetRealStatus(
    fmi2Component c,
    const fmi2StatusKind s,
    fmi2Real* value)
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    if (s == fmi2LastSuccessfulTime) {
        *value = component->lastSuccessfulTime;
        return fmi2OK;
    } else {
        component->logger->log(
            fmi2Discard,
            "Invalid status inquiry for fmi2GetRealStatus");
        return fmi2Discard;
    }
}

fmi2Status fmi2GetIntegerStatus(
    fmi2Component c,
    const fmi2StatusKind,
    fmi2Integer*)
{
    if (c == nullptr) return fmi2Error;   // castor patch 17
    static_cast<Fmi2Component*>(c)->logger->log(
        fmi2Discard,
        "FMI function not supported: fmi2GetIntegerStatus");
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(
    fmi2Component c,
    const fmi2StatusKind s,
    fmi2Boolean* value)
{
    const auto component = static_cast<Fmi2Component*>(c);
    if (component == nullptr) return fmi2Error;   // castor patch 17
    if (s == fmi2Terminated) {
        *value = component->wantsToTerminate ? fmi2True : fmi2False;
        return fmi2OK;
    }
    component->logger->log(
        fmi2Discard, "FMI function not supported: fmi2GetBooleanStatus");
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(
    fmi2Component c,
    const fmi2StatusKind,
    fmi2String*)
{
    if (c == nullptr) return fmi2Error;   // castor patch 17
    static_cast<Fmi2Component*>(c)->logger->log(
        fmi2Discard, "FMI function not supported: fmi2GetStringStatus");
    return fmi2Discard;
}
}
