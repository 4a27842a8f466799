/*
 * fmi2_glue.c -- FMI 2.0 Co-Simulation interface of the native controller (model.c).
 *
 * Every entry point checks its instance pointer and the calling state against one table of
 * allowed states (ALLOWED below, as in the Modelica Reference-FMUs); a refused call logs a
 * message naming the function and the state and returns fmi2Error without changing anything.
 * Memory comes from calloc/free (canNotUseMemoryManagementFunctions="true").
 * Log messages always carry a category ("logStatusError", ...), never NULL; errors, discards
 * and warnings are always logged, debug messages (logAll) only with logging on.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

#define ST_INSTANTIATED MRPQ_ST_INSTANTIATED
#define ST_INIT MRPQ_ST_INIT
#define ST_STEP MRPQ_ST_STEP
#define ST_TERMINATED MRPQ_ST_TERMINATED
#define ST_ANY MRPQ_ST_ANY

/* The functions whose calling state is checked, and where each is allowed. */
enum {
    F_SetDebugLogging, F_SetupExperiment, F_EnterInitializationMode,
    F_ExitInitializationMode, F_Terminate, F_Reset, F_GetReal, F_GetInteger, F_GetBoolean,
    F_GetString, F_SetReal, F_SetInteger, F_SetBoolean, F_SetString, F_GetFMUstate,
    F_SetFMUstate, F_FreeFMUstate, F_SerializedFMUstateSize, F_SerializeFMUstate,
    F_DeSerializeFMUstate, F_GetDirectionalDerivative, F_SetRealInputDerivatives,
    F_GetRealOutputDerivatives, F_DoStep, F_CancelStep, F_GetStatus, F_N
};
static const struct {
    const char *name;
    int states;
} ALLOWED[F_N] = {
    {"fmi2SetDebugLogging", ST_ANY},
    {"fmi2SetupExperiment", ST_INSTANTIATED},
    {"fmi2EnterInitializationMode", ST_INSTANTIATED},
    {"fmi2ExitInitializationMode", ST_INIT},
    {"fmi2Terminate", ST_INIT | ST_STEP},
    {"fmi2Reset", ST_ANY},
    {"fmi2GetReal", ST_INIT | ST_STEP | ST_TERMINATED},
    {"fmi2GetInteger", ST_INIT | ST_STEP | ST_TERMINATED},
    {"fmi2GetBoolean", ST_INIT | ST_STEP | ST_TERMINATED},
    {"fmi2GetString", ST_INIT | ST_STEP | ST_TERMINATED},
    {"fmi2SetReal", ST_INSTANTIATED | ST_INIT | ST_STEP},
    {"fmi2SetInteger", ST_INSTANTIATED | ST_INIT | ST_STEP},
    {"fmi2SetBoolean", ST_INSTANTIATED | ST_INIT | ST_STEP},
    {"fmi2SetString", ST_INSTANTIATED | ST_INIT | ST_STEP},
    {"fmi2GetFMUstate", ST_ANY},
    {"fmi2SetFMUstate", ST_ANY},
    {"fmi2FreeFMUstate", ST_ANY},
    {"fmi2SerializedFMUstateSize", ST_ANY},
    {"fmi2SerializeFMUstate", ST_ANY},
    {"fmi2DeSerializeFMUstate", ST_ANY},
    {"fmi2GetDirectionalDerivative", ST_INIT | ST_STEP | ST_TERMINATED},
    {"fmi2SetRealInputDerivatives", ST_INIT | ST_STEP},
    {"fmi2GetRealOutputDerivatives", ST_STEP | ST_TERMINATED},
    {"fmi2DoStep", ST_STEP},
    {"fmi2CancelStep", ST_STEP},
    {"fmi2GetStatus", ST_STEP | ST_TERMINATED},
};

typedef struct {
    MrpqSnapshot s;
    char *name;
    fmi2CallbackFunctions cb;
    fmi2Boolean logging_on;
    unsigned categories;
} Instance;

/* ------------------------------------------------------------------------------ helpers */
static void say(const Instance *c, fmi2Status status, const char *fmt, ...) {
    char raw[1024], esc[2100];
    size_t i, j;
    va_list ap;
    if (!c || !c->cb.logger) return;
    if (status == fmi2OK && !(c->logging_on && (c->categories & MRPQ_CATEGORY_DEBUG))) return;
    va_start(ap, fmt);
    vsnprintf(raw, sizeof(raw), fmt, ap);
    va_end(ap);
    for (i = 0, j = 0; raw[i] && j + 2 < sizeof(esc); i++) { /* the message is a format */
        esc[j++] = raw[i];
        if (raw[i] == '%') esc[j++] = '%';
    }
    esc[j] = '\0';
    c->cb.logger(c->cb.componentEnvironment, c->name, status, mrpq_category(status), esc);
}

/* The instance if comp is one and function f is allowed in its state, else NULL. */
static Instance *enter(fmi2Component comp, int f) {
    Instance *c = (Instance *)comp;
    if (!c || c->s.magic != MRPQ_MAGIC_INSTANCE) return NULL;
    if (!(c->s.state & ALLOWED[f].states)) {
        say(c, fmi2Error, "%s must not be called in state %s", ALLOWED[f].name,
            mrpq_state_name(c->s.state));
        return NULL;
    }
    return c;
}

/* vr may be read (set = 0) or written (set = 1) as is_integer; else logs why not. */
static int access_ok(const Instance *c, const char *fn, fmi2ValueReference vr, int is_integer,
                     int set) {
    char msg[256];
    if (mrpq_check_access(&c->s, fn, vr, is_integer, set, msg, sizeof(msg))) return 1;
    say(c, fmi2Error, "%s", msg);
    return 0;
}

static void preview(Instance *c) {
    char msg[768];
    if (mrpq_preview(&c->s, msg, sizeof(msg))) say(c, fmi2Warning, "%s", msg);
}

static fmi2Status check_args(const Instance *c, const char *fn, size_t nvr, const void *vr,
                             const void *value) {
    if (nvr > 0 && (!vr || !value)) {
        say(c, fmi2Error, "%s: NULL vr or value array", fn);
        return fmi2Error;
    }
    return fmi2OK;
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
    if (fmuType != fmi2CoSimulation) {
        say(&tmp, fmi2Error, "fmi2Instantiate: %s supports Co-Simulation only (a sampled "
            "controller has no continuous states)", MRPQ_MODEL_NAME);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MRPQ_GUID) != 0) {
        say(&tmp, fmi2Error, "fmi2Instantiate: wrong GUID %s, expected %s",
            fmuGUID ? fmuGUID : "(null)", MRPQ_GUID);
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
    c->logging_on = loggingOn;
    c->categories = MRPQ_ALL_CATEGORIES;
    mrpq_instance_reset(&c->s);
    say(c, fmi2OK, "instantiated (GUID %s)", MRPQ_GUID);
    return (fmi2Component)c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c || c->s.magic != MRPQ_MAGIC_INSTANCE) return;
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
    if (mrpq_category_mask(nCategories, categories, &mask, msg, sizeof(msg))) {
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
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!c) return fmi2Error;
    if (!isfinite(startTime)) {
        say(c, fmi2Error, "fmi2SetupExperiment: startTime %g is not finite", startTime);
        return fmi2Error;
    }
    c->s.d.start_time = c->s.d.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = enter(comp, F_EnterInitializationMode);
    if (!c) return fmi2Error;
    c->s.state = ST_INIT;
    c->s.preview_stale = 1;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = enter(comp, F_ExitInitializationMode);
    char msg[512], warn[768];
    if (!c) return fmi2Error;
    if (mrpq_exit_initialization(&c->s, msg, sizeof(msg), warn, sizeof(warn))) {
        say(c, fmi2Error, "fmi2ExitInitializationMode: invalid parameters: %s (the instance "
            "stays in initialization mode)", msg);
        return fmi2Error;
    }
    if (warn[0]) say(c, fmi2Warning, "%s", warn);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = enter(comp, F_Terminate);
    if (!c) return fmi2Error;
    c->s.state = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = enter(comp, F_Reset);
    if (!c) return fmi2Error;
    mrpq_instance_reset(&c->s);
    return fmi2OK;
}

/* ------------------------------------------------------------------- variable access */
fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    Instance *c = enter(comp, F_GetReal);
    size_t i;
    if (!c || check_args(c, "fmi2GetReal", nvr, vr, value)) return fmi2Error;
    preview(c);
    for (i = 0; i < nvr; i++) {
        if (!access_ok(c, "fmi2GetReal", vr[i], 0, 0)) return fmi2Error;
        value[i] = c->s.d.real[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    Instance *c = enter(comp, F_GetInteger);
    size_t i;
    if (!c || check_args(c, "fmi2GetInteger", nvr, vr, value)) return fmi2Error;
    preview(c);
    for (i = 0; i < nvr; i++) {
        if (!access_ok(c, "fmi2GetInteger", vr[i], 1, 0)) return fmi2Error;
        value[i] = c->s.d.integer[vr[i]];
    }
    return fmi2OK;
}

/* Set values of one type; nothing is changed unless every reference is valid. */
static fmi2Status set_values(Instance *c, const char *fn, const fmi2ValueReference vr[],
                             size_t nvr, int is_int, const void *value) {
    size_t i;
    if (check_args(c, fn, nvr, vr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (!access_ok(c, fn, vr[i], is_int, 1)) return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        if (is_int) {
            mrpq_set_integer(&c->s, vr[i], ((const fmi2Integer *)value)[i]);
        } else {
            mrpq_set_real(&c->s, vr[i], ((const fmi2Real *)value)[i]);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    Instance *c = enter(comp, F_SetReal);
    return c ? set_values(c, "fmi2SetReal", vr, nvr, 0, value) : fmi2Error;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    Instance *c = enter(comp, F_SetInteger);
    return c ? set_values(c, "fmi2SetInteger", vr, nvr, 1, value) : fmi2Error;
}

/* Boolean and String: the model has none. */
static fmi2Status none_of_type(fmi2Component comp, int f, size_t nvr) {
    Instance *c = enter(comp, f);
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    say(c, fmi2Error, "%s: the model has no variables of this type", ALLOWED[f].name);
    return fmi2Error;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return none_of_type(comp, F_GetBoolean, nvr);
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return none_of_type(comp, F_SetBoolean, nvr);
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)vr;
    (void)value;
    return none_of_type(comp, F_GetString, nvr);
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)vr;
    (void)value;
    return none_of_type(comp, F_SetString, nvr);
}

/* ------------------------------------------------------------------------- FMU state */
/* Log msg as an error if failed; the status of a shared model-layer call. */
static fmi2Status result(const Instance *c, int failed, const char *msg) {
    if (!failed) return fmi2OK;
    say(c, fmi2Error, "%s", msg);
    return fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    Instance *c = enter(comp, F_GetFMUstate);
    char msg[256];
    return c ? result(c, mrpq_state_get("fmi2GetFMUstate", &c->s, FMUstate, msg, sizeof(msg)),
                      msg) : fmi2Error;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
    Instance *c = enter(comp, F_SetFMUstate);
    char msg[256];
    return c ? result(c, mrpq_state_set("fmi2SetFMUstate", &c->s, FMUstate, msg, sizeof(msg)),
                      msg) : fmi2Error;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    Instance *c = enter(comp, F_FreeFMUstate);
    char msg[256];
    return c ? result(c, mrpq_state_free("fmi2FreeFMUstate", FMUstate, msg, sizeof(msg)), msg)
             : fmi2Error;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate,
                                      size_t *size) {
    Instance *c = enter(comp, F_SerializedFMUstateSize);
    char msg[256];
    return c ? result(c, mrpq_state_size("fmi2SerializedFMUstateSize", FMUstate, size, msg,
                                         sizeof(msg)), msg) : fmi2Error;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    Instance *c = enter(comp, F_SerializeFMUstate);
    char msg[256];
    return c ? result(c, mrpq_state_serialize("fmi2SerializeFMUstate", FMUstate,
                                              (unsigned char *)serializedState, size, msg,
                                              sizeof(msg)), msg) : fmi2Error;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    Instance *c = enter(comp, F_DeSerializeFMUstate);
    char msg[384];
    return c ? result(c, mrpq_state_deserialize("fmi2DeSerializeFMUstate",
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
    Instance *c = enter(comp, F_DoStep);
    char msg[768];
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    switch (mrpq_do_step(&c->s, currentCommunicationPoint, communicationStepSize, msg,
                         sizeof(msg))) {
    case 0: return fmi2OK;
    case 2: say(c, fmi2Error, "%s", msg); return fmi2Error; /* time went backwards */
    default: say(c, fmi2Discard, "%s", msg); return fmi2Discard;
    }
}

static fmi2Status no_status(fmi2Component comp, const void *value) {
    Instance *c = enter(comp, F_GetStatus);
    if (!c) return fmi2Error;
    if (!value) {
        say(c, fmi2Error, "fmi2Get*Status: value is NULL");
        return fmi2Error;
    }
    return fmi2Discard; /* no asynchronous steps: no status to report */
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    return no_status(comp, value);
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    (void)s;
    return no_status(comp, value);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s,
                                fmi2Integer *value) {
    (void)s;
    return no_status(comp, value);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s,
                                fmi2Boolean *value) {
    Instance *c;
    if (s != fmi2Terminated) return no_status(comp, value);
    if (!(c = enter(comp, F_GetStatus))) return fmi2Error;
    if (!value) {
        say(c, fmi2Error, "fmi2GetBooleanStatus: value is NULL");
        return fmi2Error;
    }
    *value = fmi2False; /* the FMU never asks the master to stop */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    return no_status(comp, value);
}
