/*
 * fmi2_glue.c -- FMI 2.0 Co-Simulation and Model Exchange interface, shared by the plant FMUs.
 *
 * The model equations live in the model's own C file (quadrotor_model.c, realistic_model.c);
 * this file only holds the FMI state machine, variable access, FMU-state handling and logging.
 * It knows a model only through the binding in the model's config.h, which must define:
 *
 *   MODEL_GUID, N_STATES, N_EVENT_INDICATORS, N_COMPUTED (Real outputs computed from the
 *   state), N_INPUTS, N_PARAMS (Real fixed parameters), DEFAULT_SUBSTEPS, X0_HINT (text);
 *   the Real value references, in this order and contiguous:
 *     VR_X (= 0, states) .. VR_DER (derivatives) .. VR_COMPUTED .. VR_INPUT .. VR_PARAM ..
 *     VR_X0 (initial-state parameters) .. VR_REAL_END; Integer VR_SUBSTEPS (= VR_REAL_END);
 *   names STATE_NAMES[N_STATES], X0_NAMES[N_STATES], INPUT_NAMES[N_INPUTS];
 *   start values PARAM_DEFAULTS[N_PARAMS], INPUT_DEFAULTS[N_INPUTS], X0_DEFAULTS[N_STATES];
 *   a type ModelParams (validated parameters) and the functions
 *     int  model_params_init(ModelParams *P, const double prm[N_PARAMS], char *msg, size_t n);
 *          0 = valid, else msg names the parameter;
 *     int  model_check_x0(const double x0[N_STATES], char *msg, size_t n);
 *          0 = fine, 1 = warning (msg), 2 = error (msg); x0 is known to be finite;
 *     void model_rhs(const double x[], const double u[], const ModelParams *P, double dx[]);
 *     void model_rk4(double x[], const double u[], double dt, int substeps, const ModelParams *P);
 *     void model_computed(const double x[], const ModelParams *P, double y[N_COMPUTED]);
 *
 * Behaviour on bad data (the host must never crash):
 *  - fmi2ExitInitializationMode validates the parameters (model_params_init, substeps, the
 *    initial state: finite, then model_check_x0). On failure it logs an error naming the parameter and returns fmi2Error; the
 *    instance stays in initialization mode, so the parameter can be corrected and
 *    fmi2ExitInitializationMode called again (or fmi2Reset / fmi2FreeInstance).
 *  - fmi2DoStep with a non-finite input logs an error naming it and returns fmi2Error;
 *    a step whose result is non-finite returns fmi2Discard. In both cases the step is not taken
 *    (state and time unchanged), so the master may fix the input and continue, or reset.
 *  - fmi2GetDerivatives with non-finite inputs returns fmi2Error; non-finite derivatives from a
 *    non-finite state return fmi2Discard.
 *  - substeps must be in 1 .. MAX_SUBSTEPS (config.h; default 100000 here), so a doStep is
 *    bounded (2**31 - 1 substeps ran for hours, uninterruptibly).
 *  - fmi2SetFMUstate / fmi2DeSerializeFMUstate accept only a state that passes valid_data (mode,
 *    parameters revalidated with J^-1 recomputed, substeps in range); otherwise fmi2Error with
 *    the reason, the instance unchanged.
 *  - A second fmi2FreeInstance of the same pointer is ignored (best effort: the instance's magic
 *    number is cleared when it is freed; FMI leaves the call undefined).
 *  - Errors, discards and warnings are always passed to the logger; debug messages (category
 *    logAll) only when logging is on.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "config.h"

#ifndef MAX_SUBSTEPS
#define MAX_SUBSTEPS 100000 /* a config.h may lower it; bounds the work of one doStep */
#endif

/* ---------------------------------------------------------------------------------------- */
/* Instance data                                                                            */
/* ---------------------------------------------------------------------------------------- */

enum {
    MODE_INSTANTIATED = 1 << 0,
    MODE_INITIALIZATION = 1 << 1,
    MODE_STEP_COMPLETE = 1 << 2, /* CS */
    MODE_EVENT = 1 << 3,         /* ME */
    MODE_CONTINUOUS = 1 << 4,    /* ME */
    MODE_TERMINATED = 1 << 5
};
#define MASK_SETUP (MODE_INSTANTIATED | MODE_INITIALIZATION)
#define MASK_RUNNING (MODE_STEP_COMPLETE | MODE_EVENT | MODE_CONTINUOUS)
#define MASK_ANY (MASK_SETUP | MASK_RUNNING | MODE_TERMINATED)

#define CAT_WARNING (1u << 0)
#define CAT_DISCARD (1u << 1)
#define CAT_ERROR (1u << 2)
#define CAT_FATAL (1u << 3)
#define CAT_ALL (1u << 4)
static const char *const CATEGORY_NAMES[] = {"logStatusWarning", "logStatusDiscard",
                                             "logStatusError", "logStatusFatal", "logAll"};
#define N_CATEGORIES 5

/* Everything that defines the simulation state: copied by fmi2Get/SetFMUstate. */
typedef struct {
    int mode;
    double time;
    double x[N_STATES];  /* p, v, q_state, w */
    double x0[N_STATES];  /* initial-state parameters */
    double u[N_INPUTS];   /* inputs */
    double prm[N_PARAMS]; /* Real fixed parameters, in value-reference order */
    int substeps;
    int params_ok; /* P is valid for the current parameter values */
    ModelParams P;
} ModelData;

#define INSTANCE_MAGIC 0x4d525149u /* "MRPI"; cleared by fmi2FreeInstance */

typedef struct {
    unsigned magic;
    ModelData d;
    char *name;
    fmi2Type type;
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocate;
    fmi2CallbackFreeMemory release;
    fmi2ComponentEnvironment env;
    fmi2Boolean logging_on;
    unsigned categories;
} Instance;

#define STATE_MAGIC 0x4d525051u /* "MRPQ" */
#define SERIAL_VERSION 1u
static const char SERIAL_TAG[8] = {'M', 'R', 'P', 'Q', 'P', 'L', 'N', 'T'};

typedef struct {
    uint32_t magic;
    ModelData d;
} SavedState;

typedef struct {
    char tag[8];
    uint32_t version;
    uint32_t size;
} SerialHeader;

/* STATE_NAMES, X0_NAMES, INPUT_NAMES: from config.h */

/* ---------------------------------------------------------------------------------------- */
/* Helpers                                                                                  */
/* ---------------------------------------------------------------------------------------- */

static void *mem_alloc(const Instance *c, size_t size) {
    if (c && c->allocate) return c->allocate(1, size);
    return calloc(1, size);
}

static void mem_free(const Instance *c, void *p) {
    if (!p) return;
    if (c && c->release) {
        c->release(p);
    } else {
        free(p);
    }
}

static void log_msg(const Instance *c, fmi2Status status, const char *fmt, ...) {
    char raw[1024], esc[2048];
    const char *category;
    unsigned bit;
    size_t i, j;
    va_list ap;

    if (!c || !c->logger) return;
    switch (status) {
    case fmi2Warning: category = CATEGORY_NAMES[0]; bit = CAT_WARNING; break;
    case fmi2Discard: category = CATEGORY_NAMES[1]; bit = CAT_DISCARD; break;
    case fmi2Error: category = CATEGORY_NAMES[2]; bit = CAT_ERROR; break;
    case fmi2Fatal: category = CATEGORY_NAMES[3]; bit = CAT_FATAL; break;
    default: category = CATEGORY_NAMES[4]; bit = CAT_ALL; break;
    }
    /* problems are always reported; debug messages only when logging is enabled */
    if (status == fmi2OK && !(c->logging_on && (c->categories & bit))) return;

    va_start(ap, fmt);
    vsnprintf(raw, sizeof(raw), fmt, ap);
    va_end(ap);
    /* the logger's message argument is a printf format: escape '%' */
    for (i = 0, j = 0; raw[i] != '\0' && j + 2 < sizeof(esc); i++) {
        esc[j++] = raw[i];
        if (raw[i] == '%') esc[j++] = '%';
    }
    esc[j] = '\0';
    c->logger(c->env, c->name ? c->name : "", status, category, esc);
}

static const char *mode_name(int mode) {
    switch (mode) {
    case MODE_INSTANTIATED: return "instantiated";
    case MODE_INITIALIZATION: return "initialization mode";
    case MODE_STEP_COMPLETE: return "step complete";
    case MODE_EVENT: return "event mode";
    case MODE_CONTINUOUS: return "continuous-time mode";
    case MODE_TERMINATED: return "terminated";
    default: return "invalid";
    }
}

/* Check the calling state; log and return 0 if the call is not allowed. */
static int allowed(Instance *c, const char *fn, int mask) {
    if (!c) return 0;
    if (!(c->d.mode & mask)) {
        log_msg(c, fmi2Error, "%s must not be called in state %s", fn, mode_name(c->d.mode));
        return 0;
    }
    return 1;
}

static int need_type(Instance *c, const char *fn, fmi2Type type) {
    if (c->type != type) {
        log_msg(c, fmi2Error, "%s is only available for %s instances", fn,
                type == fmi2CoSimulation ? "Co-Simulation" : "Model Exchange");
        return 0;
    }
    return 1;
}

static void set_defaults(ModelData *d) {
    memset(d, 0, sizeof(*d));
    d->mode = MODE_INSTANTIATED;
    d->time = 0.0;
    memcpy(d->x0, X0_DEFAULTS, sizeof(d->x0));
    memcpy(d->x, d->x0, sizeof(d->x));
    memcpy(d->u, INPUT_DEFAULTS, sizeof(d->u));
    memcpy(d->prm, PARAM_DEFAULTS, sizeof(d->prm));
    d->substeps = DEFAULT_SUBSTEPS;
    d->params_ok = 0;
}

/* Validate the physical parameters into d->P; on failure msg names the parameter. */
static int update_params(ModelData *d, char *msg, size_t msglen) {
    if (d->params_ok) return 0;
    if (model_params_init(&d->P, d->prm, msg, msglen) != 0) return 1;
    d->params_ok = 1;
    return 0;
}

/* Before initialization is done the states follow their start parameters. */
static void sync_initial(ModelData *d) {
    if (d->mode & MASK_SETUP) memcpy(d->x, d->x0, sizeof(d->x));
}

static int inputs_finite(Instance *c) {
    int i;
    for (i = 0; i < N_INPUTS; i++) {
        if (!isfinite(c->d.u[i])) {
            log_msg(c, fmi2Error, "input %s is not finite (%g)", INPUT_NAMES[i], c->d.u[i]);
            return 0;
        }
    }
    return 1;
}

/* Derivatives at the current state and inputs. */
static fmi2Status derivatives(Instance *c, const char *fn, double dx[N_STATES]) {
    char msg[512];
    int i;
    sync_initial(&c->d);
    if (update_params(&c->d, msg, sizeof(msg)) != 0) {
        log_msg(c, fmi2Error, "%s: %s", fn, msg);
        return fmi2Error;
    }
    if (!inputs_finite(c)) return fmi2Error;
    model_rhs(c->d.x, c->d.u, &c->d.P, dx);
    for (i = 0; i < N_STATES; i++) {
        if (!isfinite(c->d.x[i])) {
            log_msg(c, fmi2Discard, "%s: state %s is not finite (%g)", fn, STATE_NAMES[i],
                    c->d.x[i]);
            return fmi2Discard;
        }
    }
    for (i = 0; i < N_STATES; i++) {
        if (!isfinite(dx[i])) {
            log_msg(c, fmi2Discard, "%s: derivative of %s is not finite (overflow)", fn,
                    STATE_NAMES[i]);
            return fmi2Discard;
        }
    }
    return fmi2OK;
}

/* ---------------------------------------------------------------------------------------- */
/* Common functions                                                                         */
/* ---------------------------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    int k;
    if (!c) return fmi2Error;
    if (nCategories > 0 && !categories) {
        log_msg(c, fmi2Error, "fmi2SetDebugLogging: categories is NULL");
        return fmi2Error;
    }
    c->logging_on = loggingOn;
    if (nCategories == 0) {
        c->categories = CAT_WARNING | CAT_DISCARD | CAT_ERROR | CAT_FATAL | CAT_ALL;
        return fmi2OK;
    }
    c->categories = 0;
    for (i = 0; i < nCategories; i++) {
        int found = 0;
        for (k = 0; k < N_CATEGORIES; k++) {
            if (categories[i] && strcmp(categories[i], CATEGORY_NAMES[k]) == 0) {
                c->categories |= 1u << k;
                found = 1;
            }
        }
        if (!found) {
            log_msg(c, fmi2Error, "fmi2SetDebugLogging: unknown log category \"%s\"",
                    categories[i] ? categories[i] : "(null)");
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    Instance tmp, *c;
    size_t len;
    (void)fmuResourceLocation;
    (void)visible;

    if (!functions) return NULL;
    memset(&tmp, 0, sizeof(tmp));
    tmp.logger = functions->logger;
    tmp.allocate = functions->allocateMemory;
    tmp.release = functions->freeMemory;
    tmp.env = functions->componentEnvironment;
    tmp.name = (char *)(instanceName ? instanceName : "");

    if (!instanceName || instanceName[0] == '\0') {
        log_msg(&tmp, fmi2Error, "fmi2Instantiate: missing instance name");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        log_msg(&tmp, fmi2Error, "fmi2Instantiate: unknown fmuType %d", (int)fmuType);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        log_msg(&tmp, fmi2Error, "fmi2Instantiate: wrong GUID %s, expected %s",
                fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        return NULL;
    }

    c = (Instance *)mem_alloc(&tmp, sizeof(Instance));
    if (!c) {
        log_msg(&tmp, fmi2Error, "fmi2Instantiate: out of memory");
        return NULL;
    }
    memset(c, 0, sizeof(*c));
    c->logger = tmp.logger;
    c->allocate = tmp.allocate;
    c->release = tmp.release;
    c->env = tmp.env;
    len = strlen(instanceName);
    c->name = (char *)mem_alloc(c, len + 1);
    if (!c->name) {
        log_msg(&tmp, fmi2Error, "fmi2Instantiate: out of memory");
        mem_free(c, c);
        return NULL;
    }
    memcpy(c->name, instanceName, len + 1);
    c->magic = INSTANCE_MAGIC;
    c->type = fmuType;
    c->logging_on = loggingOn;
    c->categories = CAT_WARNING | CAT_DISCARD | CAT_ERROR | CAT_FATAL | CAT_ALL;
    set_defaults(&c->d);
    log_msg(c, fmi2OK, "instantiated (%s)",
            fmuType == fmi2CoSimulation ? "Co-Simulation" : "Model Exchange");
    return (fmi2Component)c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c || c->magic != INSTANCE_MAGIC) return; /* NULL, or freed already */
    c->magic = 0;
    mem_free(c, c->name);
    c->name = NULL;
    mem_free(c, c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *c = (Instance *)comp;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!allowed(c, "fmi2SetupExperiment", MODE_INSTANTIATED)) return fmi2Error;
    if (!isfinite(startTime)) {
        log_msg(c, fmi2Error, "fmi2SetupExperiment: startTime is not finite");
        return fmi2Error;
    }
    c->d.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2EnterInitializationMode", MODE_INSTANTIATED)) return fmi2Error;
    c->d.mode = MODE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    ModelData *d;
    char msg[512];
    int i;
    fmi2Status status = fmi2OK;

    if (!allowed(c, "fmi2ExitInitializationMode", MODE_INITIALIZATION)) return fmi2Error;
    d = &c->d;
    d->params_ok = 0;
    if (update_params(d, msg, sizeof(msg)) != 0) {
        log_msg(c, fmi2Error, "fmi2ExitInitializationMode: %s", msg);
        return fmi2Error;
    }
    if (d->substeps < 1 || d->substeps > MAX_SUBSTEPS) {
        log_msg(c, fmi2Error, "fmi2ExitInitializationMode: parameter substeps must be in 1 .. "
                "%d, got %d", MAX_SUBSTEPS, d->substeps);
        return fmi2Error;
    }
    for (i = 0; i < N_STATES; i++) {
        if (!isfinite(d->x0[i])) {
            log_msg(c, fmi2Error, "fmi2ExitInitializationMode: parameter %s (initial state) "
                    "must be finite, got %g", X0_NAMES[i], d->x0[i]);
            return fmi2Error;
        }
    }
    switch (model_check_x0(d->x0, msg, sizeof(msg))) {
    case 0: break;
    case 1:
        log_msg(c, fmi2Warning, "fmi2ExitInitializationMode: %s", msg);
        status = fmi2Warning;
        break;
    default:
        log_msg(c, fmi2Error, "fmi2ExitInitializationMode: %s", msg);
        return fmi2Error;
    }
    memcpy(d->x, d->x0, sizeof(d->x));
    d->mode = c->type == fmi2CoSimulation ? MODE_STEP_COMPLETE : MODE_EVENT;
    return status;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2Terminate", MASK_ANY)) return fmi2Error;
    c->d.mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    set_defaults(&c->d);
    return fmi2OK;
}

/* ---------------------------------------------------------------------------------------- */
/* Variable access                                                                          */
/* ---------------------------------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    ModelData *d;
    double dx[N_STATES], y[N_COMPUTED > 0 ? N_COMPUTED : 1];
    int have_dx = 0, have_y = 0;
    size_t i;

    if (!allowed(c, "fmi2GetReal", MASK_ANY)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!vr || !value) {
        log_msg(c, fmi2Error, "fmi2GetReal: NULL argument");
        return fmi2Error;
    }
    d = &c->d;
    sync_initial(d);
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference r = vr[i];
        if (r < VR_DER) {
            value[i] = d->x[r - VR_X];
        } else if (r < VR_COMPUTED) {
            if (!have_dx) {
                fmi2Status s = derivatives(c, "fmi2GetReal", dx);
                if (s > fmi2Warning) return s;
                have_dx = 1;
            }
            value[i] = dx[r - VR_DER];
        } else if (r < VR_INPUT) {
            if (!have_y) {
                model_computed(d->x, &d->P, y);
                have_y = 1;
            }
            value[i] = y[r - VR_COMPUTED];
        } else if (r < VR_PARAM) {
            value[i] = d->u[r - VR_INPUT];
        } else if (r < VR_X0) {
            value[i] = d->prm[r - VR_PARAM];
        } else if (r < VR_REAL_END) {
            value[i] = d->x0[r - VR_X0];
        } else {
            log_msg(c, fmi2Error, "fmi2GetReal: unknown value reference %u", (unsigned)r);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    ModelData *d;
    size_t i;

    if (!allowed(c, "fmi2SetReal", MASK_SETUP | MASK_RUNNING)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!vr || !value) {
        log_msg(c, fmi2Error, "fmi2SetReal: NULL argument");
        return fmi2Error;
    }
    d = &c->d;
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference r = vr[i];
        if (r >= VR_INPUT && r < VR_PARAM) { /* inputs: any time (non-finite: at doStep) */
            const size_t k = r - VR_INPUT;
            if (isfinite(value[i]) && fabs(value[i]) > INPUT_MAX_ABS[k]) {
                log_msg(c, fmi2Error, "fmi2SetReal: input %s = %g is outside its declared "
                        "range [%g, %g]; value not set", INPUT_NAMES[k], value[i],
                        -INPUT_MAX_ABS[k], INPUT_MAX_ABS[k]);
                return fmi2Error;
            }
            d->u[k] = value[i];
            continue;
        }
        if (r >= VR_PARAM && r < VR_REAL_END) { /* fixed parameters */
            if (!(d->mode & MASK_SETUP)) {
                log_msg(c, fmi2Error, "fmi2SetReal: value reference %u is a fixed parameter; "
                        "it cannot be set after initialization", (unsigned)r);
                return fmi2Error;
            }
            if (r < VR_X0) d->prm[r - VR_PARAM] = value[i];
            else d->x0[r - VR_X0] = value[i];
            d->params_ok = 0;
            continue;
        }
        if (r < VR_COMPUTED) {
            log_msg(c, fmi2Error, "fmi2SetReal: value reference %u is calculated (set the "
                    "initial state with the parameters " X0_HINT ")", (unsigned)r);
        } else {
            log_msg(c, fmi2Error, "fmi2SetReal: value reference %u cannot be set",
                    (unsigned)r);
        }
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    if (!allowed(c, "fmi2GetInteger", MASK_ANY)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!vr || !value) {
        log_msg(c, fmi2Error, "fmi2GetInteger: NULL argument");
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] != VR_SUBSTEPS) {
            log_msg(c, fmi2Error, "fmi2GetInteger: unknown value reference %u",
                    (unsigned)vr[i]);
            return fmi2Error;
        }
        value[i] = c->d.substeps;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    if (!allowed(c, "fmi2SetInteger", MASK_SETUP | MASK_RUNNING)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!vr || !value) {
        log_msg(c, fmi2Error, "fmi2SetInteger: NULL argument");
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] != VR_SUBSTEPS) {
            log_msg(c, fmi2Error, "fmi2SetInteger: unknown value reference %u",
                    (unsigned)vr[i]);
            return fmi2Error;
        }
        if (!(c->d.mode & MASK_SETUP)) {
            log_msg(c, fmi2Error, "fmi2SetInteger: substeps is a fixed parameter; it cannot "
                    "be set after initialization");
            return fmi2Error;
        }
        c->d.substeps = value[i];
    }
    return fmi2OK;
}

static fmi2Status no_variables(Instance *c, const char *fn, size_t nvr) {
    if (!allowed(c, fn, MASK_ANY)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    log_msg(c, fmi2Error, "%s: the model has no variables of this type", fn);
    return fmi2Error;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return no_variables((Instance *)comp, "fmi2GetBoolean", nvr);
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return no_variables((Instance *)comp, "fmi2SetBoolean", nvr);
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)vr;
    (void)value;
    return no_variables((Instance *)comp, "fmi2GetString", nvr);
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)vr;
    (void)value;
    return no_variables((Instance *)comp, "fmi2SetString", nvr);
}

/* ---------------------------------------------------------------------------------------- */
/* FMU state                                                                                */
/* ---------------------------------------------------------------------------------------- */

/* Validate a state about to be restored (from fmi2SetFMUstate or fmi2DeSerializeFMUstate,
   i.e. possibly foreign bytes): a known mode; after initialization valid parameters and
   substeps in range; parameters marked valid are revalidated and J^-1 recomputed (never taken
   from the state). Returns 0 with the reason in msg if the state must be refused. */
static int valid_data(ModelData *d, char *msg, size_t msglen) {
    char why[512];
    switch (d->mode) {
    case MODE_INSTANTIATED: case MODE_INITIALIZATION: case MODE_STEP_COMPLETE:
    case MODE_EVENT: case MODE_CONTINUOUS: case MODE_TERMINATED: break;
    default:
        snprintf(msg, msglen, "unknown mode %d", d->mode);
        return 0;
    }
    if (d->params_ok != 0 && d->params_ok != 1) {
        snprintf(msg, msglen, "corrupt parameter flag %d", d->params_ok);
        return 0;
    }
    if (!(d->mode & MASK_SETUP)) {
        if (!d->params_ok) {
            snprintf(msg, msglen, "state after initialization without valid parameters");
            return 0;
        }
        if (d->substeps < 1 || d->substeps > MAX_SUBSTEPS) {
            snprintf(msg, msglen, "parameter substeps must be in 1 .. %d, got %d",
                     MAX_SUBSTEPS, d->substeps);
            return 0;
        }
    }
    if (d->params_ok) {
        d->params_ok = 0;
        if (update_params(d, why, sizeof(why)) != 0) {
            snprintf(msg, msglen, "%s", why);
            return 0;
        }
    }
    return 1;
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    Instance *c = (Instance *)comp;
    SavedState *s;
    if (!allowed(c, "fmi2GetFMUstate", MASK_ANY)) return fmi2Error;
    if (!FMUstate) {
        log_msg(c, fmi2Error, "fmi2GetFMUstate: NULL argument");
        return fmi2Error;
    }
    s = (SavedState *)*FMUstate;
    if (s && s->magic != STATE_MAGIC) {
        log_msg(c, fmi2Error, "fmi2GetFMUstate: *FMUstate is not a state of this FMU");
        return fmi2Error;
    }
    if (!s) {
        s = (SavedState *)mem_alloc(c, sizeof(SavedState));
        if (!s) {
            log_msg(c, fmi2Error, "fmi2GetFMUstate: out of memory");
            return fmi2Error;
        }
        s->magic = STATE_MAGIC;
    }
    s->d = c->d;
    *FMUstate = (fmi2FMUstate)s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
    Instance *c = (Instance *)comp;
    const SavedState *s = (const SavedState *)FMUstate;
    ModelData d;
    char msg[512];
    if (!allowed(c, "fmi2SetFMUstate", MASK_ANY)) return fmi2Error;
    if (!s || s->magic != STATE_MAGIC) {
        log_msg(c, fmi2Error, "fmi2SetFMUstate: not a valid state of this FMU");
        return fmi2Error;
    }
    d = s->d;
    if (!valid_data(&d, msg, sizeof(msg))) {
        log_msg(c, fmi2Error, "fmi2SetFMUstate: not a valid state of this FMU: %s", msg);
        return fmi2Error;
    }
    c->d = d;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    Instance *c = (Instance *)comp;
    SavedState *s;
    if (!c) return fmi2Error;
    if (!FMUstate || !*FMUstate) return fmi2OK;
    s = (SavedState *)*FMUstate;
    if (s->magic != STATE_MAGIC) {
        log_msg(c, fmi2Error, "fmi2FreeFMUstate: not a state of this FMU");
        return fmi2Error;
    }
    s->magic = 0;
    mem_free(c, s);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate,
                                      size_t *size) {
    Instance *c = (Instance *)comp;
    const SavedState *s = (const SavedState *)FMUstate;
    if (!allowed(c, "fmi2SerializedFMUstateSize", MASK_ANY)) return fmi2Error;
    if (!size || !s || s->magic != STATE_MAGIC) {
        log_msg(c, fmi2Error, "fmi2SerializedFMUstateSize: invalid argument");
        return fmi2Error;
    }
    *size = sizeof(SerialHeader) + sizeof(ModelData);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    Instance *c = (Instance *)comp;
    const SavedState *s = (const SavedState *)FMUstate;
    SerialHeader h;
    if (!allowed(c, "fmi2SerializeFMUstate", MASK_ANY)) return fmi2Error;
    if (!serializedState || !s || s->magic != STATE_MAGIC) {
        log_msg(c, fmi2Error, "fmi2SerializeFMUstate: invalid argument");
        return fmi2Error;
    }
    if (size < sizeof(SerialHeader) + sizeof(ModelData)) {
        log_msg(c, fmi2Error, "fmi2SerializeFMUstate: buffer too small (%u < %u bytes)",
                (unsigned)size, (unsigned)(sizeof(SerialHeader) + sizeof(ModelData)));
        return fmi2Error;
    }
    memset(&h, 0, sizeof(h));
    memcpy(h.tag, SERIAL_TAG, sizeof(h.tag));
    h.version = SERIAL_VERSION;
    h.size = (uint32_t)sizeof(ModelData);
    memcpy(serializedState, &h, sizeof(h));
    memcpy(serializedState + sizeof(h), &s->d, sizeof(ModelData));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    Instance *c = (Instance *)comp;
    SerialHeader h;
    ModelData d;
    SavedState *s;
    char msg[512];
    if (!allowed(c, "fmi2DeSerializeFMUstate", MASK_ANY)) return fmi2Error;
    if (!serializedState || !FMUstate) {
        log_msg(c, fmi2Error, "fmi2DeSerializeFMUstate: NULL argument");
        return fmi2Error;
    }
    if (size != sizeof(SerialHeader) + sizeof(ModelData)) {
        log_msg(c, fmi2Error, "fmi2DeSerializeFMUstate: wrong size %u (expected %u bytes)",
                (unsigned)size, (unsigned)(sizeof(SerialHeader) + sizeof(ModelData)));
        return fmi2Error;
    }
    memcpy(&h, serializedState, sizeof(h));
    if (memcmp(h.tag, SERIAL_TAG, sizeof(h.tag)) != 0 || h.version != SERIAL_VERSION ||
        h.size != sizeof(ModelData)) {
        log_msg(c, fmi2Error, "fmi2DeSerializeFMUstate: not a serialized state of this FMU "
                "version");
        return fmi2Error;
    }
    memcpy(&d, serializedState + sizeof(h), sizeof(ModelData));
    if (!valid_data(&d, msg, sizeof(msg))) {
        log_msg(c, fmi2Error, "fmi2DeSerializeFMUstate: corrupt state: %s", msg);
        return fmi2Error;
    }
    s = (SavedState *)*FMUstate;
    if (s && s->magic != STATE_MAGIC) {
        log_msg(c, fmi2Error, "fmi2DeSerializeFMUstate: *FMUstate is not a state of this FMU");
        return fmi2Error;
    }
    if (!s) {
        s = (SavedState *)mem_alloc(c, sizeof(SavedState));
        if (!s) {
            log_msg(c, fmi2Error, "fmi2DeSerializeFMUstate: out of memory");
            return fmi2Error;
        }
        s->magic = STATE_MAGIC;
    }
    s->d = d;
    *FMUstate = (fmi2FMUstate)s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp,
                                        const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    Instance *c = (Instance *)comp;
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown;
    (void)dvUnknown;
    if (!c) return fmi2Error;
    log_msg(c, fmi2Error, "fmi2GetDirectionalDerivative is not supported "
            "(providesDirectionalDerivative=false)");
    return fmi2Error;
}

/* ---------------------------------------------------------------------------------------- */
/* Co-Simulation                                                                            */
/* ---------------------------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    (void)vr; (void)order; (void)value;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    log_msg(c, fmi2Error, "fmi2SetRealInputDerivatives is not supported "
            "(canInterpolateInputs=false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    (void)vr; (void)order; (void)value;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    log_msg(c, fmi2Error, "fmi2GetRealOutputDerivatives is not supported "
            "(maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *c = (Instance *)comp;
    ModelData *d;
    double xn[N_STATES];
    int i;
    (void)noSetFMUStatePriorToCurrentPoint;

    if (!allowed(c, "fmi2DoStep", MODE_STEP_COMPLETE)) return fmi2Error;
    if (!need_type(c, "fmi2DoStep", fmi2CoSimulation)) return fmi2Error;
    d = &c->d;
    if (!isfinite(currentCommunicationPoint) || !isfinite(communicationStepSize) ||
        communicationStepSize < 0.0) {
        log_msg(c, fmi2Error, "fmi2DoStep: invalid communication point %g or step size %g",
                currentCommunicationPoint, communicationStepSize);
        return fmi2Error;
    }
    if (currentCommunicationPoint < d->time - 1e-9 * fmax(1.0, fabs(d->time))) {
        log_msg(c, fmi2Error, "fmi2DoStep: a step must start at the last communication "
                "point t = %.9g s, got t = %.9g s (time cannot go backwards; restore an FMU "
                "state to repeat a step)", d->time, currentCommunicationPoint);
        return fmi2Error;
    }
    if (!d->params_ok || d->substeps < 1 || d->substeps > MAX_SUBSTEPS) {
        /* cannot happen after a successful initialization or a validated FMU state */
        log_msg(c, fmi2Error, "fmi2DoStep: parameters not initialized");
        return fmi2Error;
    }
    for (i = 0; i < N_INPUTS; i++) {
        if (!isfinite(d->u[i])) {
            log_msg(c, fmi2Error, "fmi2DoStep: input %s is not finite (%g) at t = %g; step "
                    "rejected, state unchanged", INPUT_NAMES[i], d->u[i],
                    currentCommunicationPoint);
            return fmi2Error;
        }
    }
    if (communicationStepSize == 0.0) {
        d->time = currentCommunicationPoint;
        return fmi2OK;
    }
    memcpy(xn, d->x, sizeof(xn));
    model_rk4(xn, d->u, communicationStepSize, d->substeps, &d->P);
    for (i = 0; i < N_STATES; i++) {
        if (!isfinite(xn[i])) {
            log_msg(c, fmi2Discard, "fmi2DoStep: state %s became non-finite in the step from "
                    "t = %g (h = %g); step rejected, state unchanged", STATE_NAMES[i],
                    currentCommunicationPoint, communicationStepSize);
            return fmi2Discard;
        }
    }
    memcpy(d->x, xn, sizeof(xn));
    d->time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    log_msg(c, fmi2Error, "fmi2CancelStep: doStep never returns fmi2Pending");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    Instance *c = (Instance *)comp;
    (void)s;
    if (!c || !value) return fmi2Error;
    return fmi2Discard; /* no asynchronous steps */
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    Instance *c = (Instance *)comp;
    if (!c || !value) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = c->d.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s,
                                fmi2Integer *value) {
    Instance *c = (Instance *)comp;
    (void)s;
    if (!c || !value) return fmi2Error;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s,
                                fmi2Boolean *value) {
    Instance *c = (Instance *)comp;
    if (!c || !value) return fmi2Error;
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    Instance *c = (Instance *)comp;
    (void)s;
    if (!c || !value) return fmi2Error;
    return fmi2Discard;
}

/* ---------------------------------------------------------------------------------------- */
/* Model Exchange                                                                           */
/* ---------------------------------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2EnterEventMode", MODE_EVENT | MODE_CONTINUOUS)) return fmi2Error;
    if (!need_type(c, "fmi2EnterEventMode", fmi2ModelExchange)) return fmi2Error;
    c->d.mode = MODE_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *eventInfo) {
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2NewDiscreteStates", MODE_EVENT)) return fmi2Error;
    if (!need_type(c, "fmi2NewDiscreteStates", fmi2ModelExchange)) return fmi2Error;
    if (!eventInfo) {
        log_msg(c, fmi2Error, "fmi2NewDiscreteStates: NULL argument");
        return fmi2Error;
    }
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2EnterContinuousTimeMode", MODE_EVENT)) return fmi2Error;
    if (!need_type(c, "fmi2EnterContinuousTimeMode", fmi2ModelExchange)) return fmi2Error;
    c->d.mode = MODE_CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp,
                                       fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation) {
    Instance *c = (Instance *)comp;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(c, "fmi2CompletedIntegratorStep", MODE_CONTINUOUS)) return fmi2Error;
    if (!enterEventMode || !terminateSimulation) {
        log_msg(c, fmi2Error, "fmi2CompletedIntegratorStep: NULL argument");
        return fmi2Error;
    }
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time) {
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2SetTime", MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT |
                 MODE_CONTINUOUS)) return fmi2Error;
    if (!need_type(c, "fmi2SetTime", fmi2ModelExchange)) return fmi2Error;
    if (!isfinite(time)) {
        log_msg(c, fmi2Error, "fmi2SetTime: time is not finite");
        return fmi2Error;
    }
    c->d.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx) {
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2SetContinuousStates", MODE_EVENT | MODE_CONTINUOUS)) return fmi2Error;
    if (!need_type(c, "fmi2SetContinuousStates", fmi2ModelExchange)) return fmi2Error;
    if (!x || nx != N_STATES) {
        log_msg(c, fmi2Error, "fmi2SetContinuousStates: expected %d states, got %u", N_STATES,
                (unsigned)nx);
        return fmi2Error;
    }
    memcpy(c->d.x, x, sizeof(c->d.x));
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives_out[], size_t nx) {
    Instance *c = (Instance *)comp;
    double dx[N_STATES];
    fmi2Status s;
    if (!allowed(c, "fmi2GetDerivatives", MASK_ANY)) return fmi2Error;
    if (!need_type(c, "fmi2GetDerivatives", fmi2ModelExchange)) return fmi2Error;
    if (!derivatives_out || nx != N_STATES) {
        log_msg(c, fmi2Error, "fmi2GetDerivatives: expected %d states, got %u", N_STATES,
                (unsigned)nx);
        return fmi2Error;
    }
    s = derivatives(c, "fmi2GetDerivatives", dx);
    if (s > fmi2Warning) return s;
    memcpy(derivatives_out, dx, sizeof(dx));
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni) {
    Instance *c = (Instance *)comp;
    (void)eventIndicators;
    if (!allowed(c, "fmi2GetEventIndicators", MASK_ANY)) return fmi2Error;
    if (ni != N_EVENT_INDICATORS) {
        log_msg(c, fmi2Error, "fmi2GetEventIndicators: the model has no event indicators, "
                "got ni = %u", (unsigned)ni);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx) {
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2GetContinuousStates", MASK_ANY)) return fmi2Error;
    if (!need_type(c, "fmi2GetContinuousStates", fmi2ModelExchange)) return fmi2Error;
    if (!x || nx != N_STATES) {
        log_msg(c, fmi2Error, "fmi2GetContinuousStates: expected %d states, got %u", N_STATES,
                (unsigned)nx);
        return fmi2Error;
    }
    sync_initial(&c->d);
    memcpy(x, c->d.x, sizeof(c->d.x));
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[],
                                             size_t nx) {
    Instance *c = (Instance *)comp;
    size_t i;
    if (!allowed(c, "fmi2GetNominalsOfContinuousStates", MASK_ANY)) return fmi2Error;
    if (!x_nominal || nx != N_STATES) {
        log_msg(c, fmi2Error, "fmi2GetNominalsOfContinuousStates: expected %d states, got %u",
                N_STATES, (unsigned)nx);
        return fmi2Error;
    }
    for (i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}
