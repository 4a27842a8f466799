/*
 * plant_binding.h -- the binding of a fixed-step plant (states x, inputs u held over a step,
 * Real fixed parameters, initial-state parameters x0, an Integer `substeps`) to the shared
 * FMI glue (fmi_glue/; contract in fmi_model.h). Included at the end of a plant's config.h,
 * which first defines:
 *
 *   N_STATES, N_COMPUTED (Real outputs computed from the state), N_INPUTS, N_PARAMS,
 *   DEFAULT_SUBSTEPS, X0_HINT (text), optionally MAX_SUBSTEPS;
 *   the Real value references, in this order and contiguous:
 *     VR_X (= 0, states) .. VR_DER (derivatives) .. VR_COMPUTED .. VR_INPUT .. VR_PARAM ..
 *     VR_X0 (initial-state parameters) .. VR_REAL_END; Integer VR_SUBSTEPS (= VR_REAL_END);
 *   names STATE_NAMES, DER_NAMES, X0_NAMES [N_STATES], COMPUTED_NAMES[N_COMPUTED],
 *   INPUT_NAMES[N_INPUTS], PARAM_NAMES[N_PARAMS];
 *   start values PARAM_DEFAULTS, INPUT_DEFAULTS, X0_DEFAULTS; INPUT_MAX_ABS[N_INPUTS]
 *   (declared input range);
 *   a type ModelParams (validated parameters) and the functions
 *     int  model_params_init(ModelParams *P, const double prm[N_PARAMS], char *msg, size_t n);
 *          0 = valid, else msg names the parameter;
 *     int  model_check_x0(const double x0[N_STATES], char *msg, size_t n);
 *          0 = fine, 1 = warning (msg), 2 = error (msg); x0 is known to be finite;
 *     void model_rhs(const double x[], const double u[], const ModelParams *P, double dx[]);
 *     void model_rk4(double x[], const double u[], double dt, int substeps, const ModelParams *P);
 *     void model_computed(const double x[], const ModelParams *P, double y[N_COMPUTED]).
 *
 * Behaviour on bad data (the glue adds the state machine and the access checks):
 *  - fmiExitInitializationMode validates the parameters (model_params_init, substeps in
 *    1 .. MAX_SUBSTEPS, the initial state: finite, then model_check_x0); on failure fmiError
 *    with a message naming the parameter, the instance stays in initialization mode.
 *  - doStep with a non-finite input: fmiError naming it; a step whose result is not finite:
 *    fmiDiscard. In both cases the step is not taken (state and time unchanged).
 *  - derivatives (GetReal of a derivative, fmi2GetDerivatives) with non-finite inputs:
 *    fmiError; non-finite derivatives or state: fmiDiscard.
 *  - substeps <= MAX_SUBSTEPS bounds the work of one doStep (2**31 - 1 substeps ran for hours).
 *  - a restored FMU state is revalidated (parameters, J^-1 recomputed, substeps in range).
 */
#ifndef MRPQUAD_PLANT_BINDING_H
#define MRPQUAD_PLANT_BINDING_H

#include <math.h>
#include <stdio.h>
#include <string.h>

#ifndef MAX_SUBSTEPS
#define MAX_SUBSTEPS 100000
#endif

#define GLUE_N_VARS (VR_SUBSTEPS + 1)
#define GLUE_N_STATES N_STATES
#define GLUE_SET_HINT "; set the initial state with the parameters " X0_HINT
#define GLUE_VAR_IS_INTEGER(vr) ((vr) == VR_SUBSTEPS)
#define GLUE_VAR_KIND(vr) \
    ((vr) < VR_INPUT ? GLUE_OUTPUT : (vr) < VR_PARAM ? GLUE_INPUT : GLUE_FIXED)
#define GLUE_VAR_MAX_ABS(vr) \
    ((vr) >= VR_INPUT && (vr) < VR_PARAM ? INPUT_MAX_ABS[(vr) - VR_INPUT] : 0.0)
#define GLUE_VAR_NAME(vr) plant_var_name(vr)

static const char *plant_var_name(unsigned vr) {
    if (vr < VR_DER) return STATE_NAMES[vr - VR_X];
    if (vr < VR_COMPUTED) return DER_NAMES[vr - VR_DER];
    if (vr < VR_INPUT) return COMPUTED_NAMES[vr - VR_COMPUTED];
    if (vr < VR_PARAM) return INPUT_NAMES[vr - VR_INPUT];
    if (vr < VR_X0) return PARAM_NAMES[vr - VR_PARAM];
    if (vr < VR_REAL_END) return X0_NAMES[vr - VR_X0];
    return "substeps";
}

/* Everything of the plant an FMU state copies. */
typedef struct {
    double x[N_STATES];   /* states */
    double x0[N_STATES];  /* initial-state parameters */
    double u[N_INPUTS];   /* inputs, held over a step */
    double prm[N_PARAMS]; /* Real fixed parameters, in value-reference order */
    int substeps;
    int params_ok; /* P is valid for the current parameter values */
    ModelParams P;
} ModelData;

static void model_reset(ModelData *d) {
    memset(d, 0, sizeof(*d));
    memcpy(d->x0, X0_DEFAULTS, sizeof(d->x0));
    memcpy(d->x, d->x0, sizeof(d->x));
    memcpy(d->u, INPUT_DEFAULTS, sizeof(d->u));
    memcpy(d->prm, PARAM_DEFAULTS, sizeof(d->prm));
    d->substeps = DEFAULT_SUBSTEPS;
}

/* Validate the physical parameters into d->P; on failure msg names the parameter. */
static int update_params(ModelData *d, char *msg, size_t n) {
    if (d->params_ok) return 0;
    if (model_params_init(&d->P, d->prm, msg, n) != 0) return 1;
    d->params_ok = 1;
    return 0;
}

/* Before initialization is done the states follow their start parameters. */
static void sync_initial(ModelData *d, int state) {
    if (state & GLUE_ST_SETUP) memcpy(d->x, d->x0, sizeof(d->x));
}

/* Whether every input is finite; else msg names the first that is not (at doStep time t if
 * step is nonzero). */
static int inputs_finite(const ModelData *d, int step, double t, char *msg, size_t n) {
    int i;
    for (i = 0; i < N_INPUTS; i++) {
        if (isfinite(d->u[i])) continue;
        if (step) {
            snprintf(msg, n, "input %s is not finite (%g) at t = %g; step rejected, state "
                     "unchanged", INPUT_NAMES[i], d->u[i], t);
        } else {
            snprintf(msg, n, "input %s is not finite (%g)", INPUT_NAMES[i], d->u[i]);
        }
        return 0;
    }
    return 1;
}

static int model_derivatives(ModelData *d, int state, double dx[N_STATES], char *msg,
                             size_t n) {
    int i;
    sync_initial(d, state);
    if (update_params(d, msg, n) != 0) return GLUE_ERROR;
    if (!inputs_finite(d, 0, 0.0, msg, n)) return GLUE_ERROR;
    for (i = 0; i < N_STATES; i++) {
        if (!isfinite(d->x[i])) {
            snprintf(msg, n, "state %s is not finite (%g)", STATE_NAMES[i], d->x[i]);
            return GLUE_DISCARD;
        }
    }
    model_rhs(d->x, d->u, &d->P, dx);
    for (i = 0; i < N_STATES; i++) {
        if (!isfinite(dx[i])) {
            snprintf(msg, n, "derivative of %s is not finite (overflow)", STATE_NAMES[i]);
            return GLUE_DISCARD;
        }
    }
    return GLUE_OK;
}

static int model_exit_init(ModelData *d, double t0, char *msg, size_t n) {
    int i, st;
    (void)t0;
    d->params_ok = 0;
    if (update_params(d, msg, n) != 0) return GLUE_ERROR;
    if (d->substeps < 1 || d->substeps > MAX_SUBSTEPS) {
        snprintf(msg, n, "parameter substeps must be in 1 .. %d, got %d", MAX_SUBSTEPS,
                 d->substeps);
        return GLUE_ERROR;
    }
    for (i = 0; i < N_STATES; i++) {
        if (!isfinite(d->x0[i])) {
            snprintf(msg, n, "parameter %s (initial state) must be finite, got %g", X0_NAMES[i],
                     d->x0[i]);
            return GLUE_ERROR;
        }
    }
    st = model_check_x0(d->x0, msg, n);
    if (st > 1) return GLUE_ERROR;
    memcpy(d->x, d->x0, sizeof(d->x));
    return st ? GLUE_WARNING : GLUE_OK;
}

static int model_before_get(ModelData *d, int state, double t0, char *msg, size_t n) {
    (void)t0; (void)msg; (void)n;
    sync_initial(d, state);
    return GLUE_OK;
}

static int model_get_real(ModelData *d, int state, unsigned vr, double *v, char *msg,
                          size_t n) {
    if (vr < VR_DER) {
        *v = d->x[vr - VR_X];
    } else if (vr < VR_COMPUTED) {
        double dx[N_STATES];
        const int st = model_derivatives(d, state, dx, msg, n);
        if (st > GLUE_WARNING) return st;
        *v = dx[vr - VR_DER];
    } else if (vr < VR_INPUT) {
        double y[N_COMPUTED];
        model_computed(d->x, &d->P, y);
        *v = y[vr - VR_COMPUTED];
    } else if (vr < VR_PARAM) {
        *v = d->u[vr - VR_INPUT];
    } else if (vr < VR_X0) {
        *v = d->prm[vr - VR_PARAM];
    } else {
        *v = d->x0[vr - VR_X0];
    }
    return GLUE_OK;
}

static void model_get_integer(ModelData *d, unsigned vr, int *v) {
    (void)vr;
    *v = d->substeps;
}

static void model_set_real(ModelData *d, unsigned vr, double v) {
    if (vr < VR_PARAM) {
        d->u[vr - VR_INPUT] = v; /* an input (non-finite values are refused at doStep) */
        return;
    }
    if (vr < VR_X0) d->prm[vr - VR_PARAM] = v;
    else d->x0[vr - VR_X0] = v;
    d->params_ok = 0;
}

static void model_set_integer(ModelData *d, unsigned vr, int v) {
    (void)vr;
    d->substeps = v;
}

static int model_do_step(ModelData *d, double t, double h, char *msg, size_t n) {
    double xn[N_STATES];
    int i;
    if (!d->params_ok || d->substeps < 1 || d->substeps > MAX_SUBSTEPS) {
        /* cannot happen after a successful initialization or a validated FMU state */
        snprintf(msg, n, "parameters not initialized");
        return GLUE_ERROR;
    }
    if (!inputs_finite(d, 1, t, msg, n)) return GLUE_ERROR;
    memcpy(xn, d->x, sizeof(xn));
    model_rk4(xn, d->u, h, d->substeps, &d->P);
    for (i = 0; i < N_STATES; i++) {
        if (!isfinite(xn[i])) {
            snprintf(msg, n, "state %s became non-finite in the step from t = %g (h = %g); "
                     "step rejected, state unchanged", STATE_NAMES[i], t, h);
            return GLUE_DISCARD;
        }
    }
    memcpy(d->x, xn, sizeof(xn));
    return GLUE_OK;
}

/* A restored state: after initialization valid parameters and substeps in range; parameters
 * marked valid are revalidated and J^-1 recomputed (never taken from the state). */
static int model_check_restored(ModelData *d, int state, char *msg, size_t n) {
    if (d->params_ok != 0 && d->params_ok != 1) {
        snprintf(msg, n, "corrupt parameter flag %d", d->params_ok);
        return 0;
    }
    if (!(state & GLUE_ST_SETUP)) {
        if (!d->params_ok) {
            snprintf(msg, n, "state after initialization without valid parameters");
            return 0;
        }
        if (d->substeps < 1 || d->substeps > MAX_SUBSTEPS) {
            snprintf(msg, n, "parameter substeps must be in 1 .. %d, got %d", MAX_SUBSTEPS,
                     d->substeps);
            return 0;
        }
    }
    if (d->params_ok) {
        d->params_ok = 0;
        if (update_params(d, msg, n) != 0) return 0;
    }
    return 1;
}

#if GLUE_HAS_ME
static void model_get_states(ModelData *d, int state, double x[N_STATES]) {
    sync_initial(d, state);
    memcpy(x, d->x, sizeof(d->x));
}

static void model_set_states(ModelData *d, const double x[N_STATES]) {
    memcpy(d->x, x, sizeof(d->x));
}
#endif

#endif
