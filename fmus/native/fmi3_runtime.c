/* The FMI 3.0 co-simulation binding of this project's Python FMUs.
 *
 * Every FMI 3.0 FMU's binaries/x86_64-linux/<model>.so is this library (with python_binding.c and
 * instance.c, see runtime.h): the same pythonfmu slaves as the FMI 2.0 build, the same instance
 * core, FMI 3.0's calls. The FMUs' variables are Float64, Int32, Boolean and String scalars (the
 * 2.0 Real, Integer, Boolean and String); the independent variable `time` (value reference
 * FCHEV_TIME_VR) is answered here from the instance's time. There is no event mode, no
 * intermediate update and no early return: a step either completes (OK), is refused by the model
 * (Discard, with the time it reached) or fails (Error). Every other function of the standard is
 * exported and refuses with a message saying why. */
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "runtime.h"
#include "runtime_helper.h" /* FCHEV_TIME_VR, from the build */

static const CallNames CALLS = {
    {"fmi3GetFloat64", "fmi3GetInt32", "fmi3GetBoolean", "fmi3GetString"},
    {"fmi3SetFloat64", "fmi3SetInt32", "fmi3SetBoolean", "fmi3SetString"},
    "fmi3ExitInitializationMode",
};

/* What instantiation logs: everything with loggingOn, nothing without (FMI 3.0: "If loggingOn =
 * fmi3False, then any logging is disabled and the logMessage callback function must not be called
 * by the FMU"); fmi3SetDebugLogging changes it per instance. The failure is still returned. */
static const unsigned LOG_ALL_ON = LOG_EVERY, LOG_ALL_OFF = 0;

static void emit(const Sink *sink, const char *instance, int status, const char *category, const char *text)
{
    (void)instance; /* FMI 3.0's logger knows the instance by its environment */
    ((fmi3LogMessageCallback)sink->logger)(sink->environment, (fmi3Status)status, category, text);
}

EXPORT const char *fmi3GetVersion(void) { return fmi3Version; }

EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance instance_pointer, fmi3Boolean loggingOn, size_t nCategories,
                                      const fmi3String categories[])
{
    ENTER("fmi3SetDebugLogging", ANY_LIVE | S(ST_FATAL));
    return (fmi3Status)rt_set_logging(c, "fmi3SetDebugLogging", loggingOn, nCategories, categories);
}

EXPORT fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                                fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                                fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                                const fmi3ValueReference requiredIntermediateVariables[],
                                                size_t nRequiredIntermediateVariables,
                                                fmi3InstanceEnvironment instanceEnvironment,
                                                fmi3LogMessageCallback logMessage,
                                                fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)earlyReturnAllowed; /* a step never returns early */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    const char *name = instanceName ? instanceName : "";
    Sink sink = {emit, (void (*)(void))logMessage, instanceEnvironment, loggingOn ? &LOG_ALL_ON : &LOG_ALL_OFF};
    const char *f = "fmi3InstantiateCoSimulation";
    if (!instanceName || !*instanceName) {
        rt_error(&sink, "", "%s: the instance name is missing", f);
        return NULL;
    }
    if (eventModeUsed) {
        rt_error(&sink, name, "%s: this FMU has no event mode (hasEventMode=false): eventModeUsed must be false", f);
        return NULL;
    }
    if (nRequiredIntermediateVariables) {
        rt_error(&sink, name, "%s: this FMU provides no intermediate updates (providesIntermediateUpdate=false)", f);
        return NULL;
    }
    if (!resourcePath || !*resourcePath) {
        rt_error(&sink, name, "%s: the resource path is missing", f);
        return NULL;
    }
    char *resources = strdup(resourcePath); /* a native path: nothing to decode */
    if (!resources) {
        rt_error(&sink, name, "%s: out of memory", f);
        return NULL;
    }
    size_t len = strlen(resources);
    while (len > 1 && resources[len - 1] == '/')
        resources[--len] = 0;
    Instance *c = rt_instantiate(f, name, instantiationToken, "instantiationToken", resources, visible, loggingOn,
                                 sink, &CALLS);
    free(resources);
    return c;
}

EXPORT fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                                 fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                                 fmi3InstanceEnvironment instanceEnvironment,
                                                 fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    Sink sink = {emit, (void (*)(void))logMessage, instanceEnvironment, loggingOn ? &LOG_ALL_ON : &LOG_ALL_OFF};
    rt_error(&sink, instanceName, "fmi3InstantiateModelExchange: this FMU supports co-simulation only");
    return NULL;
}

EXPORT fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                                      fmi3String resourcePath, fmi3Boolean visible,
                                                      fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                                      fmi3LogMessageCallback logMessage,
                                                      fmi3ClockUpdateCallback clockUpdate,
                                                      fmi3LockPreemptionCallback lockPreemption,
                                                      fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    Sink sink = {emit, (void (*)(void))logMessage, instanceEnvironment, loggingOn ? &LOG_ALL_ON : &LOG_ALL_OFF};
    rt_error(&sink, instanceName, "fmi3InstantiateScheduledExecution: this FMU supports co-simulation only");
    return NULL;
}

EXPORT void fmi3FreeInstance(fmi3Instance instance_pointer)
{
    Instance *c = rt_instance_of(instance_pointer);
    if (rt_check(c, "fmi3FreeInstance", ANY_LIVE | S(ST_FATAL)) == RT_OK)
        rt_free(c);
}

EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance instance_pointer, fmi3Boolean toleranceDefined,
                                              fmi3Float64 tolerance, fmi3Float64 startTime,
                                              fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    ENTER("fmi3EnterInitializationMode", S(ST_INSTANTIATED));
    int status = rt_setup_experiment(c, "fmi3EnterInitializationMode", toleranceDefined, tolerance, startTime,
                                     stopTimeDefined, stopTime);
    return status != RT_OK ? status : rt_enter_initialization(c, "fmi3EnterInitializationMode");
}

EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance instance_pointer)
{
    ENTER("fmi3ExitInitializationMode", S(ST_INIT));
    return rt_exit_initialization(c, "fmi3ExitInitializationMode");
}

EXPORT fmi3Status fmi3Terminate(fmi3Instance instance_pointer)
{
    ENTER("fmi3Terminate", S(ST_STEP) | S(ST_ERROR));
    return rt_terminate(c, "fmi3Terminate");
}

EXPORT fmi3Status fmi3Reset(fmi3Instance instance_pointer)
{
    ENTER("fmi3Reset", ANY_LIVE);
    return rt_reset(c, "fmi3Reset");
}

/* ---- values --------------------------------------------------------------------------------- */
#define GET_STATES (S(ST_INIT) | S(ST_STEP) | S(ST_TERMINATED) | S(ST_ERROR))
#define SET_STATES (S(ST_INSTANTIATED) | S(ST_INIT) | S(ST_STEP))

/* Every variable here is a scalar: as many values as value references. */
static int scalars(Instance *c, const char *function, size_t nValueReferences, size_t nValues)
{
    if (nValues == nValueReferences)
        return RT_OK;
    FAIL(c, RT_ERROR, "%s: %zu values for %zu value references (this FMU's variables are all scalars)", function,
         nValues, nValueReferences);
}

static int time_index(const fmi3ValueReference vr[], size_t n)
{
    for (size_t k = 0; k < n; k++)
        if (vr[k] == FCHEV_TIME_VR)
            return (int)k;
    return -1;
}

EXPORT fmi3Status fmi3GetFloat64(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                                 fmi3Float64 values[], size_t nValues)
{
    ENTER("fmi3GetFloat64", GET_STATES);
    int status = scalars(c, "fmi3GetFloat64", nvr, nValues);
    if (status != RT_OK || !vr || !values || time_index(vr, nvr) < 0)
        return status != RT_OK ? status : rt_get(c, T_REAL, vr, nvr, values);
    for (size_t k = 0; k < nvr && status <= RT_WARNING; k++) /* the independent variable among others */
        status = vr[k] == FCHEV_TIME_VR ? (values[k] = c->time, RT_OK) : rt_get(c, T_REAL, vr + k, 1, values + k);
    return status;
}

EXPORT fmi3Status fmi3SetFloat64(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                                 const fmi3Float64 values[], size_t nValues)
{
    ENTER("fmi3SetFloat64", SET_STATES);
    int status = scalars(c, "fmi3SetFloat64", nvr, nValues);
    if (status != RT_OK)
        return status;
    if (vr && time_index(vr, nvr) >= 0)
        FAIL(c, fmi3Error, "fmi3SetFloat64: 'time' (value reference %u) is the independent variable and cannot be "
             "set", FCHEV_TIME_VR);
    return rt_set(c, T_REAL, vr, nvr, values);
}

EXPORT fmi3Status fmi3GetInt32(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Int32 values[], size_t nValues)
{
    ENTER("fmi3GetInt32", GET_STATES);
    int status = scalars(c, "fmi3GetInt32", nvr, nValues);
    return status != RT_OK ? status : rt_get(c, T_INTEGER, vr, nvr, values);
}

EXPORT fmi3Status fmi3SetInt32(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Int32 values[], size_t nValues)
{
    ENTER("fmi3SetInt32", SET_STATES);
    int status = scalars(c, "fmi3SetInt32", nvr, nValues);
    return status != RT_OK ? status : rt_set(c, T_INTEGER, vr, nvr, values);
}

/* fmi3Boolean is a C bool; the core's Booleans are int. */
#define BOOL_STACK 64

EXPORT fmi3Status fmi3GetBoolean(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                                 fmi3Boolean values[], size_t nValues)
{
    ENTER("fmi3GetBoolean", GET_STATES);
    int status = scalars(c, "fmi3GetBoolean", nvr, nValues);
    if (status != RT_OK || nvr == 0)
        return status;
    if (!values)
        return rt_get(c, T_BOOLEAN, vr, nvr, NULL);
    int stack[BOOL_STACK], *ints = nvr <= BOOL_STACK ? stack : malloc(nvr * sizeof *ints);
    if (!ints)
        FAIL(c, fmi3Error, "fmi3GetBoolean: out of memory");
    status = rt_get(c, T_BOOLEAN, vr, nvr, ints);
    if (status <= RT_WARNING)
        for (size_t k = 0; k < nvr; k++)
            values[k] = ints[k] != 0;
    if (ints != stack)
        free(ints);
    return status;
}

EXPORT fmi3Status fmi3SetBoolean(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                                 const fmi3Boolean values[], size_t nValues)
{
    ENTER("fmi3SetBoolean", SET_STATES);
    int status = scalars(c, "fmi3SetBoolean", nvr, nValues);
    if (status != RT_OK || nvr == 0)
        return status;
    if (!values)
        return rt_set(c, T_BOOLEAN, vr, nvr, NULL);
    int stack[BOOL_STACK], *ints = nvr <= BOOL_STACK ? stack : malloc(nvr * sizeof *ints);
    if (!ints)
        FAIL(c, fmi3Error, "fmi3SetBoolean: out of memory");
    for (size_t k = 0; k < nvr; k++)
        ints[k] = values[k] ? 1 : 0;
    status = rt_set(c, T_BOOLEAN, vr, nvr, ints);
    if (ints != stack)
        free(ints);
    return status;
}

EXPORT fmi3Status fmi3GetString(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                                fmi3String values[], size_t nValues)
{
    ENTER("fmi3GetString", GET_STATES);
    int status = scalars(c, "fmi3GetString", nvr, nValues);
    return status != RT_OK ? status : rt_get(c, T_STRING, vr, nvr, values);
}

EXPORT fmi3Status fmi3SetString(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3String values[], size_t nValues)
{
    ENTER("fmi3SetString", SET_STATES);
    int status = scalars(c, "fmi3SetString", nvr, nValues);
    return status != RT_OK ? status : rt_set(c, T_STRING, vr, nvr, values);
}

/* The types this FMU has no variables of. */
#define NO_VARIABLES(Function, Type, Const)                                                                   \
    EXPORT fmi3Status Function(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,       \
                               Const Type values[], size_t nValues)                                           \
    {                                                                                                         \
        ENTER(#Function, ANY_LIVE);                                                                           \
        (void)values, (void)nValues;                                                                          \
        if (nvr == 0)                                                                                         \
            return fmi3OK;                                                                                    \
        FAIL(c, fmi3Error, "%s: this FMU has no " #Type " variables (value reference %u)", #Function,          \
             vr ? vr[0] : 0u);                                                                                \
    }
NO_VARIABLES(fmi3GetFloat32, fmi3Float32, )
NO_VARIABLES(fmi3GetInt8, fmi3Int8, )
NO_VARIABLES(fmi3GetUInt8, fmi3UInt8, )
NO_VARIABLES(fmi3GetInt16, fmi3Int16, )
NO_VARIABLES(fmi3GetUInt16, fmi3UInt16, )
NO_VARIABLES(fmi3GetUInt32, fmi3UInt32, )
NO_VARIABLES(fmi3GetInt64, fmi3Int64, )
NO_VARIABLES(fmi3GetUInt64, fmi3UInt64, )
NO_VARIABLES(fmi3SetFloat32, fmi3Float32, const)
NO_VARIABLES(fmi3SetInt8, fmi3Int8, const)
NO_VARIABLES(fmi3SetUInt8, fmi3UInt8, const)
NO_VARIABLES(fmi3SetInt16, fmi3Int16, const)
NO_VARIABLES(fmi3SetUInt16, fmi3UInt16, const)
NO_VARIABLES(fmi3SetUInt32, fmi3UInt32, const)
NO_VARIABLES(fmi3SetInt64, fmi3Int64, const)
NO_VARIABLES(fmi3SetUInt64, fmi3UInt64, const)

EXPORT fmi3Status fmi3GetBinary(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                                size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    ENTER("fmi3GetBinary", ANY_LIVE);
    (void)valueSizes, (void)values, (void)nValues;
    if (nvr == 0)
        return fmi3OK;
    FAIL(c, fmi3Error, "fmi3GetBinary: this FMU has no Binary variables (value reference %u)", vr ? vr[0] : 0u);
}

EXPORT fmi3Status fmi3SetBinary(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                                const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    ENTER("fmi3SetBinary", ANY_LIVE);
    (void)valueSizes, (void)values, (void)nValues;
    if (nvr == 0)
        return fmi3OK;
    FAIL(c, fmi3Error, "fmi3SetBinary: this FMU has no Binary variables (value reference %u)", vr ? vr[0] : 0u);
}

/* ---- stepping ------------------------------------------------------------------------------- */
EXPORT fmi3Status fmi3DoStep(fmi3Instance instance_pointer, fmi3Float64 currentCommunicationPoint,
                             fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                             fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                             fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    ENTER("fmi3DoStep", S(ST_STEP));
    (void)noSetFMUStatePriorToCurrentPoint;
    int status = rt_do_step(c, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    /* no events, no early return; the simulation is never ended by the FMU itself */
    if (eventHandlingNeeded)
        *eventHandlingNeeded = fmi3False;
    if (terminateSimulation)
        *terminateSimulation = fmi3False;
    if (earlyReturn)
        *earlyReturn = fmi3False;
    if (lastSuccessfulTime)
        *lastSuccessfulTime = c->time;
    return status;
}

/* ---- FMU state ------------------------------------------------------------------------------ */
EXPORT fmi3Status fmi3GetFMUState(fmi3Instance instance_pointer, fmi3FMUState *FMUState)
{
    ENTER("fmi3GetFMUState", STATE_CALLS);
    return rt_get_state(c, "fmi3GetFMUState", FMUState);
}

EXPORT fmi3Status fmi3SetFMUState(fmi3Instance instance_pointer, fmi3FMUState FMUState)
{
    ENTER("fmi3SetFMUState", STATE_CALLS);
    return rt_set_state(c, "fmi3SetFMUState", FMUState);
}

EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance instance_pointer, fmi3FMUState *FMUState)
{
    ENTER("fmi3FreeFMUState", ANY_LIVE);
    return rt_free_state(c, "fmi3FreeFMUState", FMUState);
}

EXPORT fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance_pointer, fmi3FMUState FMUState, size_t *size)
{
    ENTER("fmi3SerializedFMUStateSize", STATE_CALLS);
    return rt_serialized_size(c, "fmi3SerializedFMUStateSize", FMUState, size);
}

EXPORT fmi3Status fmi3SerializeFMUState(fmi3Instance instance_pointer, fmi3FMUState FMUState,
                                        fmi3Byte serializedState[], size_t size)
{
    ENTER("fmi3SerializeFMUState", STATE_CALLS);
    return rt_serialize(c, "fmi3SerializeFMUState", FMUState, serializedState, size);
}

EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance instance_pointer, const fmi3Byte serializedState[],
                                          size_t size, fmi3FMUState *FMUState)
{
    ENTER("fmi3DeserializeFMUState", STATE_CALLS);
    return rt_deserialize(c, "fmi3DeserializeFMUState", serializedState, size, FMUState);
}

/* ---- what this FMU does not offer ----------------------------------------------------------- */
#define REFUSE(function, why)                                                                                 \
    do {                                                                                                      \
        ENTER(function, ANY_LIVE);                                                                            \
        FAIL(c, fmi3Error, "%s: %s", function, why);                                                          \
    } while (0)
#define NO_EVENTS "this FMU has no event mode (hasEventMode=false)"
#define NO_ME "this FMU supports co-simulation only"
#define NO_CLOCKS "this FMU has no clocks"

EXPORT fmi3Status fmi3EnterEventMode(fmi3Instance instance_pointer) { REFUSE("fmi3EnterEventMode", NO_EVENTS); }
EXPORT fmi3Status fmi3EnterStepMode(fmi3Instance instance_pointer) { REFUSE("fmi3EnterStepMode", NO_EVENTS); }
EXPORT fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance_pointer)
{
    REFUSE("fmi3EnterConfigurationMode", "this FMU has no structural parameters");
}
EXPORT fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance_pointer)
{
    REFUSE("fmi3ExitConfigurationMode", "this FMU has no structural parameters");
}
EXPORT fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance_pointer)
{
    REFUSE("fmi3EvaluateDiscreteStates", "not supported (providesEvaluateDiscreteStates=false)");
}
EXPORT fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance_pointer, fmi3Boolean *discreteStatesNeedUpdate,
                                           fmi3Boolean *terminateSimulation,
                                           fmi3Boolean *nominalsOfContinuousStatesChanged,
                                           fmi3Boolean *valuesOfContinuousStatesChanged,
                                           fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate, (void)terminateSimulation, (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged, (void)nextEventTimeDefined, (void)nextEventTime;
    REFUSE("fmi3UpdateDiscreteStates", NO_EVENTS);
}
EXPORT fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance_pointer, fmi3ValueReference valueReference,
                                                      size_t *nDependencies)
{
    (void)valueReference, (void)nDependencies;
    REFUSE("fmi3GetNumberOfVariableDependencies", "not supported: the dependencies are in the model description");
}
EXPORT fmi3Status fmi3GetVariableDependencies(fmi3Instance instance_pointer, fmi3ValueReference dependent,
                                              size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                              size_t elementIndicesOfIndependents[],
                                              fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    REFUSE("fmi3GetVariableDependencies", "not supported: the dependencies are in the model description");
}
EXPORT fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance_pointer, const fmi3ValueReference unknowns[],
                                               size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                               const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                               size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    REFUSE("fmi3GetDirectionalDerivative", "not supported (providesDirectionalDerivatives=false)");
}
EXPORT fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance_pointer, const fmi3ValueReference unknowns[],
                                           size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                           const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                           size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    REFUSE("fmi3GetAdjointDerivative", "not supported (providesAdjointDerivatives=false)");
}
EXPORT fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                                           const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    REFUSE("fmi3GetOutputDerivatives", "not supported (maxOutputDerivativeOrder=0)");
}
EXPORT fmi3Status fmi3GetClock(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Clock values[])
{
    (void)vr, (void)nvr, (void)values;
    REFUSE("fmi3GetClock", NO_CLOCKS);
}
EXPORT fmi3Status fmi3SetClock(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Clock values[])
{
    (void)vr, (void)nvr, (void)values;
    REFUSE("fmi3SetClock", NO_CLOCKS);
}
EXPORT fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                                         fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)vr, (void)nvr, (void)intervals, (void)qualifiers;
    REFUSE("fmi3GetIntervalDecimal", NO_CLOCKS);
}
EXPORT fmi3Status fmi3GetIntervalFraction(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                                          fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                          fmi3IntervalQualifier qualifiers[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions, (void)qualifiers;
    REFUSE("fmi3GetIntervalFraction", NO_CLOCKS);
}
EXPORT fmi3Status fmi3GetShiftDecimal(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                                      fmi3Float64 shifts[])
{
    (void)vr, (void)nvr, (void)shifts;
    REFUSE("fmi3GetShiftDecimal", NO_CLOCKS);
}
EXPORT fmi3Status fmi3GetShiftFraction(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                                       fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    REFUSE("fmi3GetShiftFraction", NO_CLOCKS);
}
EXPORT fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                                         const fmi3Float64 intervals[])
{
    (void)vr, (void)nvr, (void)intervals;
    REFUSE("fmi3SetIntervalDecimal", NO_CLOCKS);
}
EXPORT fmi3Status fmi3SetIntervalFraction(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                                          const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    REFUSE("fmi3SetIntervalFraction", NO_CLOCKS);
}
EXPORT fmi3Status fmi3SetShiftDecimal(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                                      const fmi3Float64 shifts[])
{
    (void)vr, (void)nvr, (void)shifts;
    REFUSE("fmi3SetShiftDecimal", NO_CLOCKS);
}
EXPORT fmi3Status fmi3SetShiftFraction(fmi3Instance instance_pointer, const fmi3ValueReference vr[], size_t nvr,
                                       const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    REFUSE("fmi3SetShiftFraction", NO_CLOCKS);
}
EXPORT fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance_pointer)
{
    REFUSE("fmi3EnterContinuousTimeMode", NO_ME);
}
EXPORT fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance_pointer,
                                              fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                              fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    REFUSE("fmi3CompletedIntegratorStep", NO_ME);
}
EXPORT fmi3Status fmi3SetTime(fmi3Instance instance_pointer, fmi3Float64 time)
{
    (void)time;
    REFUSE("fmi3SetTime", NO_ME);
}
EXPORT fmi3Status fmi3SetContinuousStates(fmi3Instance instance_pointer, const fmi3Float64 continuousStates[],
                                          size_t nContinuousStates)
{
    (void)continuousStates, (void)nContinuousStates;
    REFUSE("fmi3SetContinuousStates", NO_ME);
}
EXPORT fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance_pointer, fmi3Float64 derivatives[],
                                                    size_t nContinuousStates)
{
    (void)derivatives, (void)nContinuousStates;
    REFUSE("fmi3GetContinuousStateDerivatives", NO_ME);
}
EXPORT fmi3Status fmi3GetEventIndicators(fmi3Instance instance_pointer, fmi3Float64 eventIndicators[],
                                         size_t nEventIndicators)
{
    (void)eventIndicators, (void)nEventIndicators;
    REFUSE("fmi3GetEventIndicators", NO_ME);
}
EXPORT fmi3Status fmi3GetContinuousStates(fmi3Instance instance_pointer, fmi3Float64 continuousStates[],
                                          size_t nContinuousStates)
{
    (void)continuousStates, (void)nContinuousStates;
    REFUSE("fmi3GetContinuousStates", NO_ME);
}
EXPORT fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance_pointer, fmi3Float64 nominals[],
                                                    size_t nContinuousStates)
{
    (void)nominals, (void)nContinuousStates;
    REFUSE("fmi3GetNominalsOfContinuousStates", NO_ME);
}
EXPORT fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance_pointer, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    REFUSE("fmi3GetNumberOfEventIndicators", NO_ME);
}
EXPORT fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance_pointer, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    REFUSE("fmi3GetNumberOfContinuousStates", NO_ME);
}
EXPORT fmi3Status fmi3ActivateModelPartition(fmi3Instance instance_pointer, fmi3ValueReference clockReference,
                                             fmi3Float64 activationTime)
{
    (void)clockReference, (void)activationTime;
    REFUSE("fmi3ActivateModelPartition", "this FMU supports co-simulation only");
}
