/*
 * config.h -- binding of the native controller (model.c, generated/mrpq_interface.h) to the
 * shared FMI glue of mrpquad_models (fmi_glue/fmi2_glue.c, fmi3_glue.c; the contract is in
 * fmi_model.h). Value references, names, kinds and start values are the generated interface
 * table (MRPQ_VARS, MRPQ_VARS3), which comes from mrpquad_ctrl.fmi.VARIABLES.
 */
#ifndef MRPQ_CONFIG_H
#define MRPQ_CONFIG_H

#include "fmi_model.h"
#include "model.h"

#define GLUE_MODEL_NAME MRPQ_MODEL_NAME
#define GLUE_GUID MRPQ_GUID
#define GLUE_TOKEN3 MRPQ_TOKEN3
#define GLUE_SERIAL_TAG "MRPQCTRL"
#define GLUE_HAS_ME 0 /* a sampled controller has no continuous states */

/* the generated kinds MRPQ_INPUT, MRPQ_OUTPUT, MRPQ_TUNABLE, MRPQ_FIXED equal the glue's */
#define GLUE_N_VARS MRPQ_N_VARS
#define GLUE_VAR_NAME(vr) (MRPQ_VARS[vr].name)
#define GLUE_VAR_IS_INTEGER(vr) (MRPQ_VARS[vr].is_integer)
#define GLUE_VAR_KIND(vr) (MRPQ_VARS[vr].kind)
#define GLUE_VAR_MAX_ABS(vr) 0.0
#define GLUE_N_VARS3 MRPQ_N_VARS3
#define GLUE_VR3_TIME MRPQ_VR3_TIME
#define GLUE_VAR3_FIRST(vr) (MRPQ_VARS3[vr].first)
#define GLUE_VAR3_COUNT(vr) (MRPQ_VARS3[vr].count)

typedef MrpqData ModelData;

static void model_reset(ModelData *d) { mrpq_defaults(d); }

static int model_exit_init(ModelData *d, double t0, char *msg, size_t n) {
    switch (mrpq_exit_initialization(d, t0, msg, n)) {
    case 0: return GLUE_OK;
    case 1: return GLUE_WARNING; /* the preview failed: T stays at the hover thrust */
    default: return GLUE_ERROR;
    }
}

/* In initialization mode the outputs are a preview of the first sample. */
static int model_before_get(ModelData *d, int state, double t0, char *msg, size_t n) {
    return state == GLUE_ST_INIT && mrpq_preview(d, t0, msg, n) ? GLUE_WARNING : GLUE_OK;
}

static int model_get_real(ModelData *d, int state, unsigned vr, double *v, char *msg,
                          size_t n) {
    (void)state; (void)msg; (void)n;
    *v = d->real[vr];
    return GLUE_OK;
}

static void model_get_integer(ModelData *d, unsigned vr, int *v) { *v = d->integer[vr]; }

static void model_set_real(ModelData *d, unsigned vr, double v) {
    d->real[vr] = v;
    mrpq_mark_set(d, vr);
}

static void model_set_integer(ModelData *d, unsigned vr, int v) {
    d->integer[vr] = v;
    mrpq_mark_set(d, vr);
}

/* NaN or non-unit quaternion inputs, invalid tunables, singular evaluations: fmi2Discard
 * (the contract shared with the pythonfmu controller FMU), memory and outputs unchanged. */
static int model_do_step(ModelData *d, double t, double h, char *msg, size_t n) {
    (void)h;
    return mrpq_do_step(d, t, msg, n) ? GLUE_DISCARD : GLUE_OK;
}

static int model_check_restored(ModelData *d, int state, char *msg, size_t n) {
    (void)state;
    return mrpq_check_data(d, msg, n);
}

#endif
