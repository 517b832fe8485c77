/* The FMI 2.0 co-simulation binding of this project's Python FMUs.
 *
 * Every FMI 2.0 FMU's binaries/linux64/<model>.so is this library (with python_binding.c and
 * instance.c, see runtime.h). It implements the FMI 2.0 co-simulation functions over pythonfmu's
 * Python slave API (an Fmi2Slave subclass in resources/, named by resources/slavemodule.txt), which
 * stays the way the FMUs are written; fmi3_runtime.c is the same over FMI 3.0. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "runtime.h"

static const CallNames CALLS = {
    {"fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString"},
    {"fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString"},
    "fmi2ExitInitializationMode",
};

/* The logger's message is a printf format: '%' is escaped. */
static void emit(const Sink *sink, const char *instance, int status, const char *category, const char *text)
{
    fmi2CallbackLogger logger = (fmi2CallbackLogger)sink->logger;
    size_t n = strlen(text), extra = 0;
    for (size_t k = 0; k < n; k++)
        extra += text[k] == '%';
    if (!extra) {
        logger(sink->environment, instance, (fmi2Status)status, category, text);
        return;
    }
    char *escaped = malloc(n + extra + 1);
    if (!escaped)
        return;
    char *p = escaped;
    for (size_t k = 0; k < n; k++) {
        *p++ = text[k];
        if (text[k] == '%')
            *p++ = '%';
    }
    *p = 0;
    logger(sink->environment, instance, (fmi2Status)status, category, escaped);
    free(escaped);
}

EXPORT const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
EXPORT const char *fmi2GetVersion(void) { return fmi2Version; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    const char *name = instanceName ? instanceName : "";
    if (!functions || !functions->logger) {
        fprintf(stderr, "%s: fmi2Instantiate needs callback functions with a logger\n", name);
        return NULL;
    }
    Sink sink = {emit, (void (*)(void))functions->logger, functions->componentEnvironment};
    if (!instanceName || !*instanceName) {
        rt_error(&sink, "", "fmi2Instantiate: the instance name is missing");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        rt_error(&sink, name, "fmi2Instantiate: this FMU supports co-simulation only");
        return NULL;
    }
    if (!fmuResourceLocation || !*fmuResourceLocation) {
        rt_error(&sink, name, "fmi2Instantiate: the resource location is missing");
        return NULL;
    }
    char *resources = rt_resource_path(fmuResourceLocation);
    if (!resources) {
        rt_error(&sink, name, "fmi2Instantiate: out of memory");
        return NULL;
    }
    Instance *c = rt_instantiate("fmi2Instantiate", name, fmuGUID, "guid", resources, visible, loggingOn, sink, &CALLS);
    free(resources);
    return c;
}

EXPORT void fmi2FreeInstance(fmi2Component instance_pointer)
{
    Instance *c = rt_instance_of(instance_pointer);
    if (rt_check(c, "fmi2FreeInstance", ANY_LIVE | S(ST_FATAL)) == RT_OK)
        rt_free(c);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component instance_pointer, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[])
{
    ENTER("fmi2SetDebugLogging", ANY_LIVE | S(ST_FATAL));
    (void)nCategories;
    (void)categories;
    c->logging_on = loggingOn;
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component instance_pointer, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                      fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    ENTER("fmi2SetupExperiment", S(ST_INSTANTIATED));
    return rt_setup_experiment(c, "fmi2SetupExperiment", toleranceDefined, tolerance, startTime, stopTimeDefined,
                               stopTime);
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component instance_pointer)
{
    ENTER("fmi2EnterInitializationMode", S(ST_INSTANTIATED));
    return rt_enter_initialization(c, "fmi2EnterInitializationMode");
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component instance_pointer)
{
    ENTER("fmi2ExitInitializationMode", S(ST_INIT));
    return rt_exit_initialization(c, "fmi2ExitInitializationMode");
}

EXPORT fmi2Status fmi2Terminate(fmi2Component instance_pointer)
{
    ENTER("fmi2Terminate", S(ST_STEP) | S(ST_ERROR));
    return rt_terminate(c, "fmi2Terminate");
}

EXPORT fmi2Status fmi2Reset(fmi2Component instance_pointer)
{
    ENTER("fmi2Reset", ANY_LIVE);
    return rt_reset(c, "fmi2Reset");
}

/* ---- values --------------------------------------------------------------------------------- */
#define GET_STATES (S(ST_INIT) | S(ST_STEP) | S(ST_TERMINATED) | S(ST_ERROR))
#define SET_STATES (S(ST_INSTANTIATED) | S(ST_INIT) | S(ST_STEP))
#define GETTER(Name, type, Type)                                                                              \
    EXPORT fmi2Status fmi2Get##Name(fmi2Component instance_pointer, const fmi2ValueReference vr[], size_t n,     \
                                    Type value[])                                                             \
    {                                                                                                         \
        ENTER("fmi2Get" #Name, GET_STATES);                                                                   \
        return rt_get(c, type, vr, n, value);                                                                 \
    }
#define SETTER(Name, type, Type)                                                                              \
    EXPORT fmi2Status fmi2Set##Name(fmi2Component instance_pointer, const fmi2ValueReference vr[], size_t n,     \
                                    const Type value[])                                                       \
    {                                                                                                         \
        ENTER("fmi2Set" #Name, SET_STATES);                                                                   \
        return rt_set(c, type, vr, n, value);                                                                 \
    }
GETTER(Real, T_REAL, fmi2Real)
GETTER(Integer, T_INTEGER, fmi2Integer)
GETTER(Boolean, T_BOOLEAN, fmi2Boolean)
GETTER(String, T_STRING, fmi2String)
SETTER(Real, T_REAL, fmi2Real)
SETTER(Integer, T_INTEGER, fmi2Integer)
SETTER(Boolean, T_BOOLEAN, fmi2Boolean)
SETTER(String, T_STRING, fmi2String)

/* ---- stepping ------------------------------------------------------------------------------- */
EXPORT fmi2Status fmi2DoStep(fmi2Component instance_pointer, fmi2Real currentCommunicationPoint,
                             fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    ENTER("fmi2DoStep", S(ST_STEP));
    (void)noSetFMUStatePriorToCurrentPoint;
    return rt_do_step(c, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component instance_pointer)
{
    ENTER("fmi2CancelStep", S(ST_STEP));
    FAIL(c, fmi2Error, "fmi2CancelStep: steps are never asynchronous here (canRunAsynchronuously=false)");
}

EXPORT fmi2Status fmi2GetStatus(fmi2Component instance_pointer, const fmi2StatusKind s, fmi2Status *value)
{
    ENTER("fmi2GetStatus", ANY_LIVE);
    (void)s;
    if (value)
        *value = fmi2OK;
    FAIL(c, fmi2Discard, "fmi2GetStatus: no asynchronous step is ever pending");
}

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component instance_pointer, const fmi2StatusKind s, fmi2Real *value)
{
    ENTER("fmi2GetRealStatus", ANY_LIVE);
    if (s == fmi2LastSuccessfulTime && value) {
        *value = c->time;
        return fmi2OK;
    }
    FAIL(c, fmi2Discard, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is available");
}

EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component instance_pointer, const fmi2StatusKind s, fmi2Integer *value)
{
    ENTER("fmi2GetIntegerStatus", ANY_LIVE);
    (void)s;
    (void)value;
    FAIL(c, fmi2Discard, "fmi2GetIntegerStatus: no integer status is defined");
}

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component instance_pointer, const fmi2StatusKind s, fmi2Boolean *value)
{
    ENTER("fmi2GetBooleanStatus", ANY_LIVE);
    if (s == fmi2Terminated && value) {
        *value = fmi2False;
        return fmi2OK;
    }
    FAIL(c, fmi2Discard, "fmi2GetBooleanStatus: only fmi2Terminated is available");
}

EXPORT fmi2Status fmi2GetStringStatus(fmi2Component instance_pointer, const fmi2StatusKind s, fmi2String *value)
{
    ENTER("fmi2GetStringStatus", ANY_LIVE);
    (void)s;
    (void)value;
    FAIL(c, fmi2Discard, "fmi2GetStringStatus: no asynchronous step is ever pending");
}

EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component instance_pointer, const fmi2ValueReference vr[], size_t n,
                                              const fmi2Integer order[], const fmi2Real value[])
{
    ENTER("fmi2SetRealInputDerivatives", ANY_LIVE);
    (void)vr, (void)n, (void)order, (void)value;
    FAIL(c, fmi2Error, "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs=false)");
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component instance_pointer, const fmi2ValueReference vr[], size_t n,
                                               const fmi2Integer order[], fmi2Real value[])
{
    ENTER("fmi2GetRealOutputDerivatives", ANY_LIVE);
    (void)vr, (void)n, (void)order, (void)value;
    FAIL(c, fmi2Error, "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder=0)");
}

EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component instance_pointer, const fmi2ValueReference vUnknown[],
                                               size_t nUnknown, const fmi2ValueReference vKnown[], size_t nKnown,
                                               const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    ENTER("fmi2GetDirectionalDerivative", ANY_LIVE);
    (void)vUnknown, (void)nUnknown, (void)vKnown, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    FAIL(c, fmi2Error, "fmi2GetDirectionalDerivative: not supported (providesDirectionalDerivative=false)");
}

/* ---- FMU state ------------------------------------------------------------------------------ */
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component instance_pointer, fmi2FMUstate *FMUstate)
{
    ENTER("fmi2GetFMUstate", STATE_CALLS);
    return rt_get_state(c, "fmi2GetFMUstate", FMUstate);
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component instance_pointer, fmi2FMUstate FMUstate)
{
    ENTER("fmi2SetFMUstate", STATE_CALLS);
    return rt_set_state(c, "fmi2SetFMUstate", FMUstate);
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component instance_pointer, fmi2FMUstate *FMUstate)
{
    ENTER("fmi2FreeFMUstate", ANY_LIVE);
    return rt_free_state(c, "fmi2FreeFMUstate", FMUstate);
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component instance_pointer, fmi2FMUstate FMUstate, size_t *size)
{
    ENTER("fmi2SerializedFMUstateSize", STATE_CALLS);
    return rt_serialized_size(c, "fmi2SerializedFMUstateSize", FMUstate, size);
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component instance_pointer, fmi2FMUstate FMUstate,
                                        fmi2Byte serializedState[], size_t size)
{
    ENTER("fmi2SerializeFMUstate", STATE_CALLS);
    return rt_serialize(c, "fmi2SerializeFMUstate", FMUstate, (uint8_t *)serializedState, size);
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component instance_pointer, const fmi2Byte serializedState[],
                                          size_t size, fmi2FMUstate *FMUstate)
{
    ENTER("fmi2DeSerializeFMUstate", STATE_CALLS);
    return rt_deserialize(c, "fmi2DeSerializeFMUstate", (const uint8_t *)serializedState, size, FMUstate);
}
