/*
 * fmi_glue.h -- the FMI-version-independent half of the shared FMI glue: life cycle, doStep
 * checks, variable-access checks, log categories, FMU states. Included by fmi2_glue.c and
 * fmi3_glue.c after the model's config.h; the contract with the model is in fmi_model.h.
 */
#ifndef MRPQUAD_FMI_GLUE_H
#define MRPQUAD_FMI_GLUE_H

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi_model.h"

#define GLUE_MAGIC_INSTANCE 0x4d525149u /* cleared when the instance is freed */
#define GLUE_MAGIC_STATE 0x4d525153u

#ifndef GLUE_SET_HINT
#define GLUE_SET_HINT ""
#endif

/* What an instance is, apart from its callbacks: copied by the FMU-state functions. */
typedef struct {
    uint32_t magic;
    int state;
    double start_time;
    double time; /* end of the last communication step (FMI 3 independent variable) */
    ModelData d;
} GlueSnapshot;

static const char *glue_state_name(int state) {
    switch (state) {
    case GLUE_ST_INSTANTIATED: return "instantiated";
    case GLUE_ST_INIT: return "initialization mode";
    case GLUE_ST_STEP: return "step mode";
    case GLUE_ST_TERMINATED: return "terminated";
    case GLUE_ST_EVENT: return "event mode";
    case GLUE_ST_CONTINUOUS: return "continuous-time mode";
    default: return "invalid";
    }
}

/* ------------------------------------------------------------------------- logging */
#define GLUE_N_CATEGORIES 5
#define GLUE_ALL_CATEGORIES ((1u << GLUE_N_CATEGORIES) - 1u)
#define GLUE_CATEGORY_DEBUG (1u << 4)
static const char *const GLUE_CATEGORIES[GLUE_N_CATEGORIES] = {
    "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"};

/* The category of an FMI status (1 Warning .. 4 Fatal; anything else: logAll). */
static const char *glue_category(int status) {
    return status >= 1 && status <= 4 ? GLUE_CATEGORIES[status - 1] : GLUE_CATEGORIES[4];
}

/* Whether a message of this status is logged. */
static int glue_logged(int status, int logging_on, unsigned categories) {
    return status != GLUE_OK || (logging_on && (categories & GLUE_CATEGORY_DEBUG));
}

/* The mask of a list of category names (none: all); 1 with msg for an unknown one. */
static int glue_category_mask(size_t n, const char *const names[], unsigned *mask, char *msg,
                              size_t len) {
    size_t i;
    int k;
    *mask = n ? 0u : GLUE_ALL_CATEGORIES;
    if (n > 0 && !names) {
        snprintf(msg, len, "the categories array is NULL");
        return 1;
    }
    for (i = 0; i < n; i++) {
        for (k = 0; k < GLUE_N_CATEGORIES; k++) {
            if (names[i] && strcmp(names[i], GLUE_CATEGORIES[k]) == 0) break;
        }
        if (k == GLUE_N_CATEGORIES) {
            snprintf(msg, len, "unknown log category \"%s\"", names[i] ? names[i] : "(null)");
            return 1;
        }
        *mask |= 1u << k;
    }
    return 0;
}

/* ------------------------------------------------------------------- life cycle */
/* A fresh instance (instantiated, start values); also fmiReset. */
static void glue_reset(GlueSnapshot *s) {
    memset(s, 0, sizeof(*s));
    s->magic = GLUE_MAGIC_INSTANCE;
    s->state = GLUE_ST_INSTANTIATED;
    model_reset(&s->d);
}

/* End of initialization: the model validates; on success the instance enters `next`. */
static int glue_exit_init(GlueSnapshot *s, int next, char *msg, size_t len) {
    int st;
    msg[0] = '\0';
    st = model_exit_init(&s->d, s->start_time, msg, len);
    if (st <= GLUE_WARNING) s->state = next;
    return st;
}

/* One communication step [t, t + h). */
static int glue_do_step(GlueSnapshot *s, double t, double h, char *msg, size_t len) {
    int st;
    if (!(isfinite(t) && isfinite(h) && h > 0.0)) {
        snprintf(msg, len, "the communication step size must be a finite number > 0 at a "
                 "finite time, got t = %g, h = %g; step refused, state unchanged", t, h);
        return GLUE_ERROR;
    }
    if (t < s->time - 1e-9 * fmax(1.0, fabs(s->time))) {
        snprintf(msg, len, "a step must start at the last communication point t = %.9g s, "
                 "got t = %.9g s (time cannot go backwards; restore an FMU state to repeat a "
                 "step)", s->time, t);
        return GLUE_ERROR;
    }
    st = model_do_step(&s->d, t, h, msg, len);
    if (st <= GLUE_WARNING) s->time = t + h;
    return st;
}

/* --------------------------------------------------------------- variable access */
/* Whether FMI 2 value reference vr exists, has the type and -- if set -- may be set now to
 * value (checked against the declared range); 0 with msg (naming fn and the variable) if not. */
static int glue_check_access(const GlueSnapshot *s, const char *fn, unsigned vr,
                             int is_integer, int set, double value, char *msg, size_t len) {
    if (vr >= (unsigned)GLUE_N_VARS) {
        snprintf(msg, len, "%s: unknown value reference %u (this FMU has 0 .. %d)", fn, vr,
                 GLUE_N_VARS - 1);
        return 0;
    }
    if (!!GLUE_VAR_IS_INTEGER(vr) != !!is_integer) {
        snprintf(msg, len, "%s: value reference %u is not of this type (variable \"%s\" is %s)",
                 fn, vr, GLUE_VAR_NAME(vr), GLUE_VAR_IS_INTEGER(vr) ? "an Integer" : "a Real");
        return 0;
    }
    if (!set) return 1;
    switch (GLUE_VAR_KIND(vr)) {
    case GLUE_OUTPUT:
        snprintf(msg, len, "%s: value reference %u is calculated and cannot be set (variable "
                 "\"%s\", an output or state)%s", fn, vr, GLUE_VAR_NAME(vr), GLUE_SET_HINT);
        return 0;
    case GLUE_FIXED:
        if (!(s->state & GLUE_ST_SETUP)) {
            snprintf(msg, len, "%s: value reference %u is a fixed parameter (variable \"%s\"); "
                     "it can only be set before the end of initialization", fn, vr,
                     GLUE_VAR_NAME(vr));
            return 0;
        }
        return 1;
    case GLUE_INPUT:
        if (GLUE_VAR_MAX_ABS(vr) > 0.0 && isfinite(value) && fabs(value) > GLUE_VAR_MAX_ABS(vr)) {
            snprintf(msg, len, "%s: input %s = %g is outside its declared range [%g, %g]; value "
                     "not set", fn, GLUE_VAR_NAME(vr), value, -GLUE_VAR_MAX_ABS(vr),
                     GLUE_VAR_MAX_ABS(vr));
            return 0;
        }
        return 1;
    default:
        return 1;
    }
}

/* ------------------------------------------------------------------- FMU states */
typedef struct {
    char tag[8];
    uint32_t version, size;
    uint64_t checksum;
} GlueSerialHeader;
#define GLUE_SERIAL_VERSION 2u

static uint64_t glue_fnv1a(const void *p, size_t n) {
    const unsigned char *b = (const unsigned char *)p;
    uint64_t h = 1469598103934665603ull;
    size_t i;
    for (i = 0; i < n; i++) h = (h ^ b[i]) * 1099511628211ull;
    return h;
}

static size_t glue_serialized_size(void) {
    return sizeof(GlueSerialHeader) + sizeof(GlueSnapshot);
}

/* The snapshot behind an FMU-state pointer, or NULL with msg. */
static GlueSnapshot *glue_state_of(const char *fn, const void *state, char *msg, size_t len) {
    GlueSnapshot *s = (GlueSnapshot *)state;
    if (s && s->magic == GLUE_MAGIC_STATE) return s;
    snprintf(msg, len, "%s: not an FMU state of this FMU (NULL, freed or foreign)", fn);
    return NULL;
}

/* *slot if it is a state of this FMU, a new one if *slot is NULL, else NULL with msg. */
static GlueSnapshot *glue_slot(const char *fn, void **slot, char *msg, size_t len) {
    GlueSnapshot *s;
    if (!slot) {
        snprintf(msg, len, "%s: NULL argument (the FMU-state pointer)", fn);
        return NULL;
    }
    if (*slot) return glue_state_of(fn, *slot, msg, len);
    if (!(s = (GlueSnapshot *)calloc(1, sizeof(GlueSnapshot)))) {
        snprintf(msg, len, "%s: out of memory", fn);
        return NULL;
    }
    return s;
}

/* A state about to be restored (possibly foreign bytes): one known instance state among
 * `states`, finite times, then the model's own check. 0 with msg if it must be refused. */
static int glue_valid(GlueSnapshot *s, int states, char *msg, size_t len) {
    if (!(s->state & states) || (s->state & (s->state - 1))) {
        snprintf(msg, len, "unknown mode %d", s->state);
        return 0;
    }
    if (!isfinite(s->start_time) || !isfinite(s->time)) {
        snprintf(msg, len, "start time or time not finite");
        return 0;
    }
    return model_check_restored(&s->d, s->state, msg, len);
}

static int glue_state_get(const char *fn, const GlueSnapshot *cur, void **slot, char *msg,
                          size_t len) {
    GlueSnapshot *s = glue_slot(fn, slot, msg, len);
    if (!s) return 1;
    *s = *cur;
    s->magic = GLUE_MAGIC_STATE;
    *slot = s;
    return 0;
}

/* Restore `state` into cur if it is valid for an instance that may be in `states`. */
static int glue_state_set(const char *fn, GlueSnapshot *cur, const void *state, int states,
                          char *msg, size_t len) {
    const GlueSnapshot *s = glue_state_of(fn, state, msg, len);
    GlueSnapshot tmp;
    char why[512];
    if (!s) return 1;
    tmp = *s;
    if (!glue_valid(&tmp, states, why, sizeof(why))) {
        snprintf(msg, len, "%s: not a valid state of this FMU: %s", fn, why);
        return 1;
    }
    tmp.magic = GLUE_MAGIC_INSTANCE;
    *cur = tmp;
    return 0;
}

static int glue_state_free(const char *fn, void **slot, char *msg, size_t len) {
    GlueSnapshot *s;
    if (!slot || !*slot) return 0;
    if (!(s = glue_state_of(fn, *slot, msg, len))) return 1;
    s->magic = 0;
    free(s);
    *slot = NULL;
    return 0;
}

static int glue_state_size(const char *fn, const void *state, size_t *size, char *msg,
                           size_t len) {
    if (!glue_state_of(fn, state, msg, len)) return 1;
    if (!size) {
        snprintf(msg, len, "%s: NULL argument (size)", fn);
        return 1;
    }
    *size = glue_serialized_size();
    return 0;
}

static int glue_state_serialize(const char *fn, const void *state, unsigned char *out,
                                size_t size, char *msg, size_t len) {
    const GlueSnapshot *s = glue_state_of(fn, state, msg, len);
    GlueSerialHeader h;
    if (!s) return 1;
    if (!out || size < glue_serialized_size()) {
        snprintf(msg, len, "%s: buffer NULL or too small (%u < %u bytes)", fn, (unsigned)size,
                 (unsigned)glue_serialized_size());
        return 1;
    }
    memset(&h, 0, sizeof(h));
    memcpy(h.tag, GLUE_SERIAL_TAG, sizeof(h.tag));
    h.version = GLUE_SERIAL_VERSION;
    h.size = (uint32_t)sizeof(*s);
    h.checksum = glue_fnv1a(s, sizeof(*s));
    memcpy(out, &h, sizeof(h));
    memcpy(out + sizeof(h), s, sizeof(*s));
    return 0;
}

static int glue_state_deserialize(const char *fn, const unsigned char *in, size_t size,
                                  void **slot, char *msg, size_t len) {
    GlueSerialHeader h;
    GlueSnapshot tmp, *s;
    char why[512];
    if (!in || !slot) {
        snprintf(msg, len, "%s: NULL argument", fn);
        return 1;
    }
    if (size != glue_serialized_size()) {
        snprintf(msg, len, "%s: wrong size %u (a serialized state of this FMU has %u bytes)",
                 fn, (unsigned)size, (unsigned)glue_serialized_size());
        return 1;
    }
    memcpy(&h, in, sizeof(h));
    memcpy(&tmp, in + sizeof(h), sizeof(tmp));
    if (memcmp(h.tag, GLUE_SERIAL_TAG, sizeof(h.tag)) != 0 || h.version != GLUE_SERIAL_VERSION
        || h.size != sizeof(tmp) || h.checksum != glue_fnv1a(&tmp, sizeof(tmp))) {
        snprintf(msg, len, "%s: not a serialized state of this FMU version (tag, version, "
                 "size or checksum mismatch)", fn);
        return 1;
    }
    if (tmp.magic != GLUE_MAGIC_STATE) {
        snprintf(msg, len, "%s: corrupt state: magic number %#x", fn, (unsigned)tmp.magic);
        return 1;
    }
    if (!glue_valid(&tmp, GLUE_ST_ANY, why, sizeof(why))) {
        snprintf(msg, len, "%s: corrupt state: %s", fn, why);
        return 1;
    }
    if (!(s = glue_slot(fn, slot, msg, len))) return 1;
    *s = tmp;
    *slot = s;
    return 0;
}

#endif
