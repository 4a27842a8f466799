/*
 * fmi3_glue.c -- FMI 3.0 Co-Simulation interface shared by the mrpquad C FMUs (today the
 * native controller). The model is known only through config.h (contract: fmi_glue.h); the
 * FMI 3 variables are arrays over the FMI 2 storage (GLUE_VAR3_FIRST / GLUE_VAR3_COUNT), plus
 * the independent variable GLUE_VR3_TIME. Every entry point checks its instance and the
 * calling state against one table (ALLOWED); refused calls log a message with a category and
 * return fmi3Error. Co-Simulation only, without event mode.
 */
#include <stdarg.h>

#include "fmi3Functions.h"
#include "config.h"
#include "fmi_glue.h"

#define ST_ANY GLUE_ST_ANY
#define ST_READ (GLUE_ST_INIT | GLUE_ST_STEP | GLUE_ST_TERMINATED)
#define ST_WRITE (GLUE_ST_INSTANTIATED | GLUE_ST_INIT | GLUE_ST_STEP)

enum {
    F_SetDebugLogging, F_EnterInitializationMode, F_ExitInitializationMode, F_Terminate,
    F_Reset, F_GetFloat64, F_SetFloat64, F_GetInt32, F_SetInt32, F_GetFMUState,
    F_SetFMUState, F_FreeFMUState, F_SerializedFMUStateSize, F_SerializeFMUState,
    F_DeserializeFMUState, F_DoStep, F_Other, F_N
};
static const struct {
    const char *name;
    int states;
} ALLOWED[F_N] = {
    {"fmi3SetDebugLogging", ST_ANY},
    {"fmi3EnterInitializationMode", GLUE_ST_INSTANTIATED},
    {"fmi3ExitInitializationMode", GLUE_ST_INIT},
    {"fmi3Terminate", GLUE_ST_INIT | GLUE_ST_STEP},
    {"fmi3Reset", ST_ANY},
    {"fmi3GetFloat64", ST_READ},
    {"fmi3SetFloat64", ST_WRITE},
    {"fmi3GetInt32", ST_READ},
    {"fmi3SetInt32", ST_WRITE},
    {"fmi3GetFMUState", ST_ANY},
    {"fmi3SetFMUState", ST_ANY},
    {"fmi3FreeFMUState", ST_ANY},
    {"fmi3SerializedFMUStateSize", ST_ANY},
    {"fmi3SerializeFMUState", ST_ANY},
    {"fmi3DeserializeFMUState", ST_ANY},
    {"fmi3DoStep", GLUE_ST_STEP},
    {"(unsupported function)", ST_ANY},
};

typedef struct {
    GlueSnapshot s;
    char *name;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
    fmi3Boolean logging_on;
    unsigned categories;
} Instance;

static void say(const Instance *c, fmi3Status status, const char *fmt, ...) {
    char msg[1200], full[1400];
    va_list ap;
    if (!c || !c->logger || !glue_logged(status, c->logging_on, c->categories)) return;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof(msg), fmt, ap);
    va_end(ap);
    snprintf(full, sizeof(full), "%s: %s", c->name, msg); /* FMI 3 passes no instance name */
    c->logger(c->env, status, glue_category(status), full);
}

static Instance *enter(fmi3Instance instance, int f) {
    Instance *c = (Instance *)instance;
    if (!c || c->s.magic != GLUE_MAGIC_INSTANCE) return NULL;
    if (!(c->s.state & ALLOWED[f].states)) {
        say(c, fmi3Error, "%s must not be called in state %s", ALLOWED[f].name,
            glue_state_name(c->s.state));
        return NULL;
    }
    return c;
}

static fmi3Status result(const Instance *c, int failed, const char *msg) {
    if (!failed) return fmi3OK;
    say(c, fmi3Error, "%s", msg);
    return fmi3Error;
}

/* Log msg with the status of a model or glue call (unless OK) and return the status. */
static fmi3Status report(const Instance *c, const char *fn, int status, const char *msg) {
    if (status != GLUE_OK && msg[0]) say(c, status, "%s: %s", fn, msg);
    return (fmi3Status)status;
}

/* ------------------------------------------------------------------------ life cycle */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    Instance tmp, *c;
    size_t n;
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    memset(&tmp, 0, sizeof(tmp));
    tmp.env = instanceEnvironment;
    tmp.logger = logMessage;
    tmp.name = (char *)(instanceName ? instanceName : "?");
    if (!instanceName || !instanceName[0]) {
        say(&tmp, fmi3Error, "fmi3InstantiateCoSimulation: missing instance name");
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, GLUE_TOKEN3) != 0) {
        say(&tmp, fmi3Error, "fmi3InstantiateCoSimulation: wrong instantiationToken %s, "
            "expected %s", instantiationToken ? instantiationToken : "(null)", GLUE_TOKEN3);
        return NULL;
    }
    if (eventModeUsed) {
        say(&tmp, fmi3Error, "fmi3InstantiateCoSimulation: event mode is not supported "
            "(hasEventMode=false)");
        return NULL;
    }
    n = strlen(instanceName) + 1;
    c = (Instance *)calloc(1, sizeof(Instance));
    if (c) c->name = (char *)malloc(n);
    if (!c || !c->name) {
        say(&tmp, fmi3Error, "fmi3InstantiateCoSimulation: out of memory");
        free(c);
        return NULL;
    }
    memcpy(c->name, instanceName, n);
    c->env = instanceEnvironment;
    c->logger = logMessage;
    c->logging_on = loggingOn;
    c->categories = GLUE_ALL_CATEGORIES;
    glue_reset(&c->s);
    say(c, fmi3OK, "instantiated (token %s)", GLUE_TOKEN3);
    return (fmi3Instance)c;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *c = (Instance *)instance;
    if (!c || c->s.magic != GLUE_MAGIC_INSTANCE) return;
    c->s.magic = 0;
    free(c->name);
    free(c);
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                               size_t nCategories, const fmi3String categories[]) {
    Instance *c = enter(instance, F_SetDebugLogging);
    char msg[256];
    unsigned mask;
    if (!c) return fmi3Error;
    if (glue_category_mask(nCategories, categories, &mask, msg, sizeof(msg))) {
        say(c, fmi3Error, "fmi3SetDebugLogging: %s", msg);
        return fmi3Error;
    }
    c->logging_on = loggingOn;
    c->categories = mask;
    return fmi3OK;
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Instance *c = enter(instance, F_EnterInitializationMode);
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!c) return fmi3Error;
    if (!isfinite(startTime)) {
        return result(c, 1, "fmi3EnterInitializationMode: startTime is not finite");
    }
    c->s.start_time = c->s.time = startTime;
    c->s.state = GLUE_ST_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Instance *c = enter(instance, F_ExitInitializationMode);
    char msg[768];
    if (!c) return fmi3Error;
    return report(c, "fmi3ExitInitializationMode",
                  glue_exit_init(&c->s, GLUE_ST_STEP, msg, sizeof(msg)), msg);
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    Instance *c = enter(instance, F_Terminate);
    if (!c) return fmi3Error;
    c->s.state = GLUE_ST_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    Instance *c = enter(instance, F_Reset);
    if (!c) return fmi3Error;
    glue_reset(&c->s);
    return fmi3OK;
}

/* ------------------------------------------------------------------- variable access */
/* Check every element of the FMI 3 variables vr[0..nvr) and that they hold nValues values;
 * 0 with a logged message if not. */
static int check_vars(const Instance *c, int f, const fmi3ValueReference vr[], size_t nvr,
                      const void *values, size_t nValues, int is_integer, int set) {
    char msg[512];
    size_t i, k = 0, total = 0;
    int j;
    if (nvr > 0 && (!vr || !values)) {
        say(c, fmi3Error, "%s: NULL valueReferences or values array", ALLOWED[f].name);
        return 0;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= GLUE_N_VARS3) {
            say(c, fmi3Error, "%s: value reference %u does not exist (this FMU has 0 .. %d)",
                ALLOWED[f].name, (unsigned)vr[i], GLUE_N_VARS3 - 1);
            return 0;
        }
        if (vr[i] == GLUE_VR3_TIME && (set || is_integer)) {
            say(c, fmi3Error, "%s: time (value reference %u) is a Float64 and cannot be set",
                ALLOWED[f].name, (unsigned)vr[i]);
            return 0;
        }
        total += (size_t)GLUE_VAR3_COUNT(vr[i]);
    }
    if (total != nValues) {
        say(c, fmi3Error, "%s: the variables hold %u values, nValues is %u", ALLOWED[f].name,
            (unsigned)total, (unsigned)nValues);
        return 0;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] == GLUE_VR3_TIME) {
            k++;
            continue;
        }
        for (j = 0; j < GLUE_VAR3_COUNT(vr[i]); j++, k++) {
            const double v = set && !is_integer ? ((const fmi3Float64 *)values)[k] : 0.0;
            if (!glue_check_access(&c->s, ALLOWED[f].name,
                                   (unsigned)(GLUE_VAR3_FIRST(vr[i]) + j), is_integer, set, v,
                                   msg, sizeof(msg)))
                return result(c, 1, msg) == fmi3OK;
        }
    }
    return 1;
}

/* Copy values between the model (by FMI 2 value reference) and the FMI 3 arrays. */
static fmi3Status access(fmi3Instance instance, int f, const fmi3ValueReference vr[],
                         size_t nvr, void *values, size_t nValues, int is_integer, int set) {
    Instance *c = enter(instance, f);
    char msg[768];
    size_t i, k = 0;
    int j, st, worst = GLUE_OK;
    if (!c || !check_vars(c, f, vr, nvr, values, nValues, is_integer, set)) return fmi3Error;
    if (!set) {
        worst = model_before_get(&c->s.d, c->s.state, c->s.start_time, msg,
                                 sizeof(msg));
        report(c, ALLOWED[f].name, worst, msg);
        if (worst > GLUE_WARNING) return (fmi3Status)worst;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] == GLUE_VR3_TIME) {
            ((fmi3Float64 *)values)[k++] = c->s.time;
            continue;
        }
        for (j = 0; j < GLUE_VAR3_COUNT(vr[i]); j++, k++) {
            const unsigned v = (unsigned)(GLUE_VAR3_FIRST(vr[i]) + j);
            if (is_integer && set) {
                model_set_integer(&c->s.d, v, ((const fmi3Int32 *)values)[k]);
            } else if (is_integer) {
                model_get_integer(&c->s.d, v, &((fmi3Int32 *)values)[k]);
            } else if (set) {
                model_set_real(&c->s.d, v, ((const fmi3Float64 *)values)[k]);
            } else {
                st = model_get_real(&c->s.d, c->s.state, v, &((fmi3Float64 *)values)[k], msg,
                                    sizeof(msg));
                if (st > GLUE_WARNING) return report(c, ALLOWED[f].name, st, msg);
            }
        }
    }
    return (fmi3Status)worst;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    return access(instance, F_GetFloat64, valueReferences, nValueReferences, values, nValues,
                  0, 0);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[],
                          size_t nValues) {
    return access(instance, F_SetFloat64, valueReferences, nValueReferences, (void *)values,
                  nValues, 0, 1);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues) {
    return access(instance, F_GetInt32, valueReferences, nValueReferences, values, nValues,
                  1, 0);
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues) {
    return access(instance, F_SetInt32, valueReferences, nValueReferences, (void *)values,
                  nValues, 1, 1);
}

/* ------------------------------------------------------------------------- FMU state */
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    Instance *c = enter(instance, F_GetFMUState);
    char msg[256];
    return c ? result(c, glue_state_get("fmi3GetFMUState", &c->s, FMUState, msg, sizeof(msg)),
                      msg) : fmi3Error;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    Instance *c = enter(instance, F_SetFMUState);
    char msg[768];
    return c ? result(c, glue_state_set("fmi3SetFMUState", &c->s, FMUState,
                                        GLUE_ST_SETUP | GLUE_ST_STEP | GLUE_ST_TERMINATED, msg,
                                        sizeof(msg)), msg) : fmi3Error;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    Instance *c = enter(instance, F_FreeFMUState);
    char msg[256];
    return c ? result(c, glue_state_free("fmi3FreeFMUState", FMUState, msg, sizeof(msg)), msg)
             : fmi3Error;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                      size_t *size) {
    Instance *c = enter(instance, F_SerializedFMUStateSize);
    char msg[256];
    return c ? result(c, glue_state_size("fmi3SerializedFMUStateSize", FMUState, size, msg,
                                         sizeof(msg)), msg) : fmi3Error;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    Instance *c = enter(instance, F_SerializeFMUState);
    char msg[256];
    return c ? result(c, glue_state_serialize("fmi3SerializeFMUState", FMUState,
                                              serializedState, size, msg, sizeof(msg)), msg)
             : fmi3Error;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    Instance *c = enter(instance, F_DeserializeFMUState);
    char msg[768];
    return c ? result(c, glue_state_deserialize("fmi3DeserializeFMUState", serializedState,
                                                size, FMUState, msg, sizeof(msg)), msg)
             : fmi3Error;
}

/* ---------------------------------------------------------------------- Co-Simulation */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Instance *c = enter(instance, F_DoStep);
    char msg[768];
    int st;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi3Error;
    st = glue_do_step(&c->s, currentCommunicationPoint, communicationStepSize, msg,
                      sizeof(msg));
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = c->s.time;
    return report(c, "fmi3DoStep", st, msg);
}

/* ------------------------------------------- not provided by this FMU (capability flags) */
static fmi3Status refuse(fmi3Instance instance, const char *fn, const char *why) {
    Instance *c = enter(instance, F_Other);
    if (!c) return fmi3Error;
    say(c, fmi3Error, "%s is not supported (%s)", fn, why);
    return fmi3Error;
}

/* a type the model has no variables of: an empty call is fine, anything else an error */
static fmi3Status no_such_type(fmi3Instance instance, const char *fn, size_t nvr) {
    Instance *c = enter(instance, F_Other);
    if (!c) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    say(c, fmi3Error, "%s: the model has no variables of this type", fn);
    return fmi3Error;
}

#define NO_VARIABLES(NAME, T)                                                            \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,    \
                    T values[], size_t nValues) {                                        \
        (void)vr; (void)values; (void)nValues;                                           \
        return no_such_type(instance, #NAME, nvr);                                       \
    }
NO_VARIABLES(fmi3GetFloat32, fmi3Float32)
NO_VARIABLES(fmi3SetFloat32, const fmi3Float32)
NO_VARIABLES(fmi3GetInt8, fmi3Int8)
NO_VARIABLES(fmi3SetInt8, const fmi3Int8)
NO_VARIABLES(fmi3GetUInt8, fmi3UInt8)
NO_VARIABLES(fmi3SetUInt8, const fmi3UInt8)
NO_VARIABLES(fmi3GetInt16, fmi3Int16)
NO_VARIABLES(fmi3SetInt16, const fmi3Int16)
NO_VARIABLES(fmi3GetUInt16, fmi3UInt16)
NO_VARIABLES(fmi3SetUInt16, const fmi3UInt16)
NO_VARIABLES(fmi3GetUInt32, fmi3UInt32)
NO_VARIABLES(fmi3SetUInt32, const fmi3UInt32)
NO_VARIABLES(fmi3GetInt64, fmi3Int64)
NO_VARIABLES(fmi3SetInt64, const fmi3Int64)
NO_VARIABLES(fmi3GetUInt64, fmi3UInt64)
NO_VARIABLES(fmi3SetUInt64, const fmi3UInt64)
NO_VARIABLES(fmi3GetBoolean, fmi3Boolean)
NO_VARIABLES(fmi3SetBoolean, const fmi3Boolean)
NO_VARIABLES(fmi3GetString, fmi3String)
NO_VARIABLES(fmi3SetString, const fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return no_such_type(instance, "fmi3GetBinary", nvr);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[],
                         size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return no_such_type(instance, "fmi3SetBinary", nvr);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[]) {
    (void)vr; (void)values;
    return no_such_type(instance, "fmi3GetClock", nvr);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) {
    (void)vr; (void)values;
    return no_such_type(instance, "fmi3SetClock", nvr);
}

#define CLOCK_QUERY(NAME, ...)                                                           \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,    \
                    __VA_ARGS__) {                                                       \
        (void)vr;                                                                        \
        return no_such_type(instance, #NAME, nvr);                                       \
    }
CLOCK_QUERY(fmi3GetIntervalDecimal, fmi3Float64 intervals[] __attribute__((unused)),
            fmi3IntervalQualifier qualifiers[] __attribute__((unused)))
CLOCK_QUERY(fmi3GetIntervalFraction, fmi3UInt64 counters[] __attribute__((unused)),
            fmi3UInt64 resolutions[] __attribute__((unused)),
            fmi3IntervalQualifier qualifiers[] __attribute__((unused)))
CLOCK_QUERY(fmi3GetShiftDecimal, fmi3Float64 shifts[] __attribute__((unused)))
CLOCK_QUERY(fmi3GetShiftFraction, fmi3UInt64 counters[] __attribute__((unused)),
            fmi3UInt64 resolutions[] __attribute__((unused)))
CLOCK_QUERY(fmi3SetIntervalDecimal, const fmi3Float64 intervals[] __attribute__((unused)))
CLOCK_QUERY(fmi3SetIntervalFraction, const fmi3UInt64 counters[] __attribute__((unused)),
            const fmi3UInt64 resolutions[] __attribute__((unused)))
CLOCK_QUERY(fmi3SetShiftDecimal, const fmi3Float64 shifts[] __attribute__((unused)))
CLOCK_QUERY(fmi3SetShiftFraction, const fmi3UInt64 counters[] __attribute__((unused)),
            const fmi3UInt64 resolutions[] __attribute__((unused)))

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: this FMU supports Co-Simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU supports Co-Simulation "
                   "only");
    return NULL;
}

#define REFUSED(NAME, WHY, ...)                                                          \
    fmi3Status NAME(fmi3Instance instance, ##__VA_ARGS__) { return refuse(instance, #NAME, WHY); }
#define U __attribute__((unused))
REFUSED(fmi3EnterEventMode, "hasEventMode=false")
REFUSED(fmi3EnterStepMode, "hasEventMode=false")
REFUSED(fmi3EnterConfigurationMode, "no structural parameters")
REFUSED(fmi3ExitConfigurationMode, "no structural parameters")
REFUSED(fmi3EvaluateDiscreteStates, "Co-Simulation without event mode")
REFUSED(fmi3UpdateDiscreteStates, "Co-Simulation without event mode",
        fmi3Boolean *a U, fmi3Boolean *b U, fmi3Boolean *c U, fmi3Boolean *d U,
        fmi3Boolean *e U, fmi3Float64 *f U)
REFUSED(fmi3EnterContinuousTimeMode, "Model Exchange is not provided")
REFUSED(fmi3CompletedIntegratorStep, "Model Exchange is not provided", fmi3Boolean a U,
        fmi3Boolean *b U, fmi3Boolean *c U)
REFUSED(fmi3SetTime, "Model Exchange is not provided", fmi3Float64 t U)
REFUSED(fmi3SetContinuousStates, "Model Exchange is not provided", const fmi3Float64 x[] U,
        size_t n U)
REFUSED(fmi3GetContinuousStateDerivatives, "Model Exchange is not provided",
        fmi3Float64 dx[] U, size_t n U)
REFUSED(fmi3GetEventIndicators, "Model Exchange is not provided", fmi3Float64 z[] U,
        size_t n U)
REFUSED(fmi3GetContinuousStates, "Model Exchange is not provided", fmi3Float64 x[] U,
        size_t n U)
REFUSED(fmi3GetNominalsOfContinuousStates, "Model Exchange is not provided",
        fmi3Float64 x[] U, size_t n U)
REFUSED(fmi3GetNumberOfEventIndicators, "Model Exchange is not provided", size_t *n U)
REFUSED(fmi3GetNumberOfContinuousStates, "Model Exchange is not provided", size_t *n U)
REFUSED(fmi3GetNumberOfVariableDependencies, "dependencies are in the modelDescription",
        fmi3ValueReference vr U, size_t *n U)
REFUSED(fmi3GetVariableDependencies, "dependencies are in the modelDescription",
        fmi3ValueReference vr U, size_t a[] U, fmi3ValueReference b[] U, size_t c[] U,
        fmi3DependencyKind d[] U, size_t n U)
REFUSED(fmi3GetDirectionalDerivative, "providesDirectionalDerivative=false",
        const fmi3ValueReference a[] U, size_t b U, const fmi3ValueReference c[] U,
        size_t d U, const fmi3Float64 e[] U, size_t f U, fmi3Float64 g[] U, size_t h U)
REFUSED(fmi3GetAdjointDerivative, "providesAdjointDerivatives=false",
        const fmi3ValueReference a[] U, size_t b U, const fmi3ValueReference c[] U,
        size_t d U, const fmi3Float64 e[] U, size_t f U, fmi3Float64 g[] U, size_t h U)
REFUSED(fmi3GetOutputDerivatives, "maxOutputDerivativeOrder=0",
        const fmi3ValueReference a[] U, size_t b U, const fmi3Int32 c[] U, fmi3Float64 d[] U,
        size_t e U)
REFUSED(fmi3ActivateModelPartition, "no clocks", fmi3ValueReference a U, fmi3Float64 b U)
