/*
 * fmi2_glue.c -- FMI 2.0 interface shared by every mrpquad C FMU: Co-Simulation, and Model
 * Exchange when config.h sets GLUE_HAS_ME. The model is known only through config.h (the
 * contract is at the top of fmi_glue.h). Every entry point checks its instance and calling
 * state against ALLOWED; a refused call logs a message naming the function and the state and
 * returns fmi2Error without changing anything.
 */
#include <stdarg.h>

#include "fmi2Functions.h"
#include "config.h"
#include "fmi_glue.h"

#define ST_I GLUE_ST_INSTANTIATED
#define ST_N GLUE_ST_INIT
#define ST_S GLUE_ST_STEP
#define ST_T GLUE_ST_TERMINATED
#define ST_E GLUE_ST_EVENT
#define ST_C GLUE_ST_CONTINUOUS
#define ST_RUN (ST_S | ST_E | ST_C)

enum {
    F_SetDebugLogging, F_SetupExperiment, F_EnterInitializationMode,
    F_ExitInitializationMode, F_Terminate, F_Reset, F_GetReal, F_GetInteger, F_GetBoolean,
    F_GetString, F_SetReal, F_SetInteger, F_SetBoolean, F_SetString, F_GetFMUstate,
    F_SetFMUstate, F_FreeFMUstate, F_SerializedFMUstateSize, F_SerializeFMUstate,
    F_DeSerializeFMUstate, F_GetDirectionalDerivative, F_SetRealInputDerivatives,
    F_GetRealOutputDerivatives, F_DoStep, F_CancelStep, F_GetStatus, F_EnterEventMode,
    F_NewDiscreteStates, F_EnterContinuousTimeMode, F_CompletedIntegratorStep, F_SetTime,
    F_SetContinuousStates, F_GetDerivatives, F_GetEventIndicators, F_GetContinuousStates,
    F_GetNominalsOfContinuousStates, F_N
};
/* Where each function may be called (FMI 2.0 state machines; CS and ME). */
static const struct {
    const char *name;
    int states;
} ALLOWED[F_N] = {
    {"fmi2SetDebugLogging", GLUE_ST_ANY},
    {"fmi2SetupExperiment", ST_I},
    {"fmi2EnterInitializationMode", ST_I},
    {"fmi2ExitInitializationMode", ST_N},
    {"fmi2Terminate", ST_N | ST_RUN},
    {"fmi2Reset", GLUE_ST_ANY},
    {"fmi2GetReal", ST_N | ST_RUN | ST_T},
    {"fmi2GetInteger", ST_N | ST_RUN | ST_T},
    {"fmi2GetBoolean", ST_N | ST_RUN | ST_T},
    {"fmi2GetString", ST_N | ST_RUN | ST_T},
    {"fmi2SetReal", ST_I | ST_N | ST_RUN},
    {"fmi2SetInteger", ST_I | ST_N | ST_RUN},
    {"fmi2SetBoolean", ST_I | ST_N | ST_RUN},
    {"fmi2SetString", ST_I | ST_N | ST_RUN},
    {"fmi2GetFMUstate", GLUE_ST_ANY},
    {"fmi2SetFMUstate", GLUE_ST_ANY},
    {"fmi2FreeFMUstate", GLUE_ST_ANY},
    {"fmi2SerializedFMUstateSize", GLUE_ST_ANY},
    {"fmi2SerializeFMUstate", GLUE_ST_ANY},
    {"fmi2DeSerializeFMUstate", GLUE_ST_ANY},
    {"fmi2GetDirectionalDerivative", ST_N | ST_RUN | ST_T},
    {"fmi2SetRealInputDerivatives", ST_N | ST_S},
    {"fmi2GetRealOutputDerivatives", ST_S | ST_T},
    {"fmi2DoStep", ST_S},
    {"fmi2CancelStep", ST_S},
    {"fmi2GetStatus", ST_S | ST_T},
    {"fmi2EnterEventMode", ST_E | ST_C},
    {"fmi2NewDiscreteStates", ST_E},
    {"fmi2EnterContinuousTimeMode", ST_E},
    {"fmi2CompletedIntegratorStep", ST_C},
    {"fmi2SetTime", ST_I | ST_N | ST_E | ST_C},
    {"fmi2SetContinuousStates", ST_E | ST_C},
    {"fmi2GetDerivatives", ST_N | ST_E | ST_C | ST_T},
    {"fmi2GetEventIndicators", ST_N | ST_E | ST_C | ST_T},
    {"fmi2GetContinuousStates", ST_N | ST_E | ST_C | ST_T},
    {"fmi2GetNominalsOfContinuousStates", ST_I | ST_N | ST_E | ST_C | ST_T},
};

typedef struct {
    GlueSnapshot s;
    char *name;
    int me; /* a Model Exchange instance */
    fmi2CallbackFunctions cb;
    fmi2Boolean logging_on;
    unsigned categories;
} Instance;

/* ------------------------------------------------------------------------------ helpers */
static void say(const Instance *c, int status, const char *fmt, ...) {
    char raw[1024], esc[2100];
    size_t i, j;
    va_list ap;
    if (!c || !c->cb.logger || !glue_logged(status, c->logging_on, c->categories)) return;
    va_start(ap, fmt);
    vsnprintf(raw, sizeof(raw), fmt, ap);
    va_end(ap);
    for (i = 0, j = 0; raw[i] && j + 2 < sizeof(esc); i++) { /* the message is a format */
        esc[j++] = raw[i];
        if (raw[i] == '%') esc[j++] = '%';
    }
    esc[j] = '\0';
    c->cb.logger(c->cb.componentEnvironment, c->name, (fmi2Status)status,
                 glue_category(status), esc);
}

/* The instance if comp is one and function f is allowed in its state, else NULL. */
static Instance *enter(fmi2Component comp, int f) {
    Instance *c = (Instance *)comp;
    if (!c || c->s.magic != GLUE_MAGIC_INSTANCE) return NULL;
    if (!(c->s.state & ALLOWED[f].states)) {
        say(c, fmi2Error, "%s must not be called in state %s", ALLOWED[f].name,
            glue_state_name(c->s.state));
        return NULL;
    }
    return c;
}

/* As enter, and the instance must be of the type (CS: me = 0, ME: me = 1). */
static Instance *enter_type(fmi2Component comp, int f, int me) {
    Instance *c = enter(comp, f);
    if (c && c->me != me) {
        say(c, fmi2Error, "%s is only available for %s instances", ALLOWED[f].name,
            me ? "Model Exchange" : "Co-Simulation");
        return NULL;
    }
    return c;
}

/* Log msg with the status of a model or glue call (unless OK) and return the status. */
static fmi2Status report(const Instance *c, const char *fn, int status, const char *msg) {
    if (status != GLUE_OK && msg[0]) say(c, status, "%s: %s", fn, msg);
    return (fmi2Status)status;
}

static fmi2Status result(const Instance *c, int failed, const char *msg) {
    if (!failed) return fmi2OK;
    say(c, fmi2Error, "%s", msg);
    return fmi2Error;
}

static int null_args(const Instance *c, int f, size_t nvr, const void *vr, const void *value) {
    if (nvr > 0 && (!vr || !value)) {
        say(c, fmi2Error, "%s: NULL argument (vr or value array)", ALLOWED[f].name);
        return 1;
    }
    return 0;
}

/* ------------------------------------------------------------------------ life cycle */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    Instance tmp, *c;
    size_t n;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions) return NULL;
    memset(&tmp, 0, sizeof(tmp));
    tmp.cb = *functions;
    tmp.name = (char *)(instanceName ? instanceName : "");
    if (!instanceName || !instanceName[0]) {
        say(&tmp, fmi2Error, "fmi2Instantiate: missing instance name");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation && !(GLUE_HAS_ME && fmuType == fmi2ModelExchange)) {
        say(&tmp, fmi2Error, "fmi2Instantiate: %s supports %s only, got fmuType %d",
            GLUE_MODEL_NAME, GLUE_HAS_ME ? "Co-Simulation and Model Exchange" :
            "Co-Simulation", (int)fmuType);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, GLUE_GUID) != 0) {
        say(&tmp, fmi2Error, "fmi2Instantiate: wrong GUID %s, expected %s",
            fmuGUID ? fmuGUID : "(null)", GLUE_GUID);
        return NULL;
    }
    n = strlen(instanceName) + 1;
    c = (Instance *)calloc(1, sizeof(Instance));
    if (c) c->name = (char *)malloc(n);
    if (!c || !c->name) {
        say(&tmp, fmi2Error, "fmi2Instantiate: out of memory");
        free(c);
        return NULL;
    }
    memcpy(c->name, instanceName, n);
    c->cb = *functions;
    c->me = fmuType == fmi2ModelExchange;
    c->logging_on = loggingOn;
    c->categories = GLUE_ALL_CATEGORIES;
    glue_reset(&c->s);
    say(c, fmi2OK, "instantiated (%s, GUID %s)", c->me ? "Model Exchange" : "Co-Simulation",
        GLUE_GUID);
    return (fmi2Component)c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c || c->s.magic != GLUE_MAGIC_INSTANCE) return; /* NULL, or freed already */
    c->s.magic = 0;
    free(c->name);
    free(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *c = enter(comp, F_SetDebugLogging);
    char msg[256];
    unsigned mask;
    if (!c) return fmi2Error;
    if (glue_category_mask(nCategories, categories, &mask, msg, sizeof(msg))) {
        say(c, fmi2Error, "fmi2SetDebugLogging: %s", msg);
        return fmi2Error;
    }
    c->logging_on = loggingOn;
    c->categories = mask;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *c = enter(comp, F_SetupExperiment);
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!c) return fmi2Error;
    if (!isfinite(startTime)) {
        say(c, fmi2Error, "fmi2SetupExperiment: startTime %g is not finite", startTime);
        return fmi2Error;
    }
    c->s.start_time = c->s.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = enter(comp, F_EnterInitializationMode);
    if (!c) return fmi2Error;
    c->s.state = ST_N;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = enter(comp, F_ExitInitializationMode);
    char msg[768];
    if (!c) return fmi2Error;
    return report(c, "fmi2ExitInitializationMode",
                  glue_exit_init(&c->s, c->me ? ST_E : ST_S, msg, sizeof(msg)), msg);
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = enter(comp, F_Terminate);
    if (!c) return fmi2Error;
    c->s.state = ST_T;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = enter(comp, F_Reset);
    if (!c) return fmi2Error;
    glue_reset(&c->s);
    return fmi2OK;
}

/* ------------------------------------------------------------------- variable access */
/* Get values of one type after checking every reference; a model warning is logged. */
static fmi2Status get_values(fmi2Component comp, int f, const fmi2ValueReference vr[],
                             size_t nvr, int is_int, void *value) {
    Instance *c = enter(comp, f);
    char msg[768];
    size_t i;
    int st, worst;
    if (!c || null_args(c, f, nvr, vr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (!glue_check_access(&c->s, ALLOWED[f].name, vr[i], is_int, 0, 0.0, msg,
                               sizeof(msg)))
            return result(c, 1, msg);
    }
    worst = model_before_get(&c->s.d, c->s.state, c->s.start_time, msg, sizeof(msg));
    report(c, ALLOWED[f].name, worst, msg);
    if (worst > GLUE_WARNING) return (fmi2Status)worst;
    for (i = 0; i < nvr; i++) {
        if (is_int) {
            model_get_integer(&c->s.d, vr[i], &((fmi2Integer *)value)[i]);
            continue;
        }
        st = model_get_real(&c->s.d, c->s.state, vr[i], &((fmi2Real *)value)[i], msg,
                            sizeof(msg));
        if (st > GLUE_WARNING) return report(c, ALLOWED[f].name, st, msg);
    }
    return (fmi2Status)worst;
}

/* Set values of one type; nothing is changed unless every reference and value is valid. */
static fmi2Status set_values(fmi2Component comp, int f, const fmi2ValueReference vr[],
                             size_t nvr, int is_int, const void *value) {
    Instance *c = enter(comp, f);
    char msg[512];
    size_t i;
    if (!c || null_args(c, f, nvr, vr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const double v = is_int ? 0.0 : ((const fmi2Real *)value)[i];
        if (!glue_check_access(&c->s, ALLOWED[f].name, vr[i], is_int, 1, v, msg, sizeof(msg)))
            return result(c, 1, msg);
    }
    for (i = 0; i < nvr; i++) {
        if (is_int) model_set_integer(&c->s.d, vr[i], ((const fmi2Integer *)value)[i]);
        else model_set_real(&c->s.d, vr[i], ((const fmi2Real *)value)[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    return get_values(comp, F_GetReal, vr, nvr, 0, value);
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    return get_values(comp, F_GetInteger, vr, nvr, 1, value);
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    return set_values(comp, F_SetReal, vr, nvr, 0, value);
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    return set_values(comp, F_SetInteger, vr, nvr, 1, value);
}

/* Boolean and String: the models have none. */
static fmi2Status none_of_type(fmi2Component comp, int f, size_t nvr) {
    Instance *c = enter(comp, f);
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    say(c, fmi2Error, "%s: the model has no variables of this type", ALLOWED[f].name);
    return fmi2Error;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    (void)vr; (void)value;
    return none_of_type(comp, F_GetBoolean, nvr);
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)vr; (void)value;
    return none_of_type(comp, F_SetBoolean, nvr);
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)vr; (void)value;
    return none_of_type(comp, F_GetString, nvr);
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)vr; (void)value;
    return none_of_type(comp, F_SetString, nvr);
}

/* ------------------------------------------------------------------------- FMU state */
fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    Instance *c = enter(comp, F_GetFMUstate);
    char msg[256];
    return c ? result(c, glue_state_get("fmi2GetFMUstate", &c->s, FMUstate, msg, sizeof(msg)),
                      msg) : fmi2Error;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
    Instance *c = enter(comp, F_SetFMUstate);
    char msg[768];
    /* a Co-Simulation instance cannot take a Model Exchange state, nor the other way */
    return c ? result(c, glue_state_set("fmi2SetFMUstate", &c->s, FMUstate, GLUE_ST_ANY &
                                        ~(c->me ? ST_S : ST_E | ST_C), msg, sizeof(msg)), msg)
             : fmi2Error;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    Instance *c = enter(comp, F_FreeFMUstate);
    char msg[256];
    return c ? result(c, glue_state_free("fmi2FreeFMUstate", FMUstate, msg, sizeof(msg)), msg)
             : fmi2Error;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate,
                                      size_t *size) {
    Instance *c = enter(comp, F_SerializedFMUstateSize);
    char msg[256];
    return c ? result(c, glue_state_size("fmi2SerializedFMUstateSize", FMUstate, size, msg,
                                         sizeof(msg)), msg) : fmi2Error;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    Instance *c = enter(comp, F_SerializeFMUstate);
    char msg[256];
    return c ? result(c, glue_state_serialize("fmi2SerializeFMUstate", FMUstate,
                                              (unsigned char *)serializedState, size, msg,
                                              sizeof(msg)), msg) : fmi2Error;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    Instance *c = enter(comp, F_DeSerializeFMUstate);
    char msg[768];
    return c ? result(c, glue_state_deserialize("fmi2DeSerializeFMUstate",
                                                (const unsigned char *)serializedState, size,
                                                FMUstate, msg, sizeof(msg)), msg)
             : fmi2Error;
}

/* ------------------------------------------------------------- not supported (flags) */
static fmi2Status unsupported(fmi2Component comp, int f, const char *why) {
    Instance *c = enter(comp, f);
    if (!c) return fmi2Error;
    say(c, fmi2Error, "%s is not supported (%s)", ALLOWED[f].name, why);
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp,
                                        const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown;
    (void)dvUnknown;
    return unsupported(comp, F_GetDirectionalDerivative, "providesDirectionalDerivative=false");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(comp, F_SetRealInputDerivatives, "canInterpolateInputs=false");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(comp, F_GetRealOutputDerivatives, "maxOutputDerivativeOrder=0");
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    return unsupported(comp, F_CancelStep, "doStep never returns fmi2Pending");
}

/* ---------------------------------------------------------------------- Co-Simulation */
fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *c = enter_type(comp, F_DoStep, 0);
    char msg[768];
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    return report(c, "fmi2DoStep", glue_do_step(&c->s, currentCommunicationPoint,
                                                communicationStepSize, msg, sizeof(msg)), msg);
}

/* The status functions: no asynchronous steps, so only two questions have answers. */
static Instance *status_call(fmi2Component comp, const void *value) {
    Instance *c = enter_type(comp, F_GetStatus, 0);
    if (c && !value) {
        say(c, fmi2Error, "fmi2Get*Status: NULL argument (value)");
        return NULL;
    }
    return c;
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    return status_call(comp, value) ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    Instance *c = status_call(comp, value);
    if (!c) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = c->s.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s,
                                fmi2Integer *value) {
    (void)s;
    return status_call(comp, value) ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s,
                                fmi2Boolean *value) {
    if (!status_call(comp, value)) return fmi2Error;
    if (s != fmi2Terminated) return fmi2Discard;
    *value = fmi2False; /* the FMU never asks the master to stop */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    return status_call(comp, value) ? fmi2Discard : fmi2Error;
}

/* ---------------------------------------------------------------------- Model Exchange */
#if GLUE_HAS_ME
#define ME_ENTER(F) Instance *c = enter_type(comp, F, 1); if (!c) return fmi2Error

static int states_arg(const Instance *c, int f, const void *x, size_t nx, size_t expected) {
    if (!x || nx != expected) {
        say(c, fmi2Error, "%s: expected %u values, got %u%s", ALLOWED[f].name,
            (unsigned)expected, (unsigned)nx, x ? "" : " (NULL array)");
        return 0;
    }
    return 1;
}

fmi2Status fmi2EnterEventMode(fmi2Component comp) {
    ME_ENTER(F_EnterEventMode);
    c->s.state = ST_E;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *eventInfo) {
    ME_ENTER(F_NewDiscreteStates);
    if (!eventInfo) {
        say(c, fmi2Error, "fmi2NewDiscreteStates: NULL argument");
        return fmi2Error;
    }
    memset(eventInfo, 0, sizeof(*eventInfo)); /* no events: nothing needed, no next time */
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp) {
    ME_ENTER(F_EnterContinuousTimeMode);
    c->s.state = ST_C;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp,
                                       fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation) {
    ME_ENTER(F_CompletedIntegratorStep);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!enterEventMode || !terminateSimulation) {
        say(c, fmi2Error, "fmi2CompletedIntegratorStep: NULL argument");
        return fmi2Error;
    }
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time) {
    ME_ENTER(F_SetTime);
    if (!isfinite(time)) {
        say(c, fmi2Error, "fmi2SetTime: time %g is not finite", time);
        return fmi2Error;
    }
    c->s.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx) {
    ME_ENTER(F_SetContinuousStates);
    if (!states_arg(c, F_SetContinuousStates, x, nx, GLUE_N_STATES)) return fmi2Error;
    model_set_states(&c->s.d, x);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx) {
    double dx[GLUE_N_STATES];
    char msg[512];
    int st;
    ME_ENTER(F_GetDerivatives);
    if (!states_arg(c, F_GetDerivatives, derivatives, nx, GLUE_N_STATES)) return fmi2Error;
    st = model_derivatives(&c->s.d, c->s.state, dx, msg, sizeof(msg));
    if (st > GLUE_WARNING) return report(c, "fmi2GetDerivatives", st, msg);
    memcpy(derivatives, dx, sizeof(dx));
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni) {
    ME_ENTER(F_GetEventIndicators);
    (void)eventIndicators;
    if (ni != GLUE_N_EVENT_INDICATORS) {
        say(c, fmi2Error, "fmi2GetEventIndicators: the model has %d event indicators, got "
            "ni = %u", GLUE_N_EVENT_INDICATORS, (unsigned)ni);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx) {
    ME_ENTER(F_GetContinuousStates);
    if (!states_arg(c, F_GetContinuousStates, x, nx, GLUE_N_STATES)) return fmi2Error;
    model_get_states(&c->s.d, c->s.state, x);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[],
                                             size_t nx) {
    size_t i;
    ME_ENTER(F_GetNominalsOfContinuousStates);
    if (!states_arg(c, F_GetNominalsOfContinuousStates, x_nominal, nx, GLUE_N_STATES))
        return fmi2Error;
    for (i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}
#endif
