/*
 * model.h -- the native controller's model layer, independent of the FMI version.
 *
 * The math is in generated/mrpq_law.c (traced from mrpquad_ctrl's Python source); this layer
 * holds the variable values, validates parameters and inputs, samples the internal reference,
 * lifts the quaternion signs and keeps the hybrid memory. The FMI glue (fmi2_glue.c) adds the
 * state machine, variable access and logging.
 */
#ifndef MRPQ_MODEL_H
#define MRPQ_MODEL_H

#include <stddef.h>
#include <stdint.h>

#include "mrpq_interface.h"

/* Everything that defines the simulation state (the FMU state copies it). */
typedef struct {
    double real[MRPQ_N_VARS]; /* Real values by value reference */
    int integer[MRPQ_N_VARS]; /* Integer values by value reference */
    double start_time;
    double time;       /* end of the last communication step (FMI 3 independent variable) */
    /* hybrid memory (mrpquad_ctrl.hybrid.HybridMemory) */
    int h;             /* MRP set in force: +1, -1, 0 not chosen yet */
    int n_jumps;
    int have_prev;     /* q_prev / qr_prev hold the last sample */
    double z[MRPQ_N_Z];  /* integral-action states used at the last sample (D11) */
    double dz[MRPQ_N_Z]; /* their rate there: the next sample uses z + dz (t - t_prev) */
    double t_prev;       /* time of the last sample (valid with have_prev) */
    double q_prev[4];  /* measured quaternion of the last sample, after the sign lift */
    double qr_prev[4]; /* reference quaternion of the last sample, after the sign lift */
    int have_output;   /* the outputs hold a computed sample (else: hover thrust m g) */
    int params_dirty;  /* parameters changed since the last validation */
    double P[MRPQ_N_P]; /* validated ControllerParams.as_array() */
    int rule_paper;    /* validated jump rule is "paper" */
} MrpqData;

/* Results of mrpq_sample. */
enum { MRPQ_OK = 0, MRPQ_BAD_PARAMETER = 1, MRPQ_BAD_INPUT = 2, MRPQ_SINGULAR = 3 };

/* Start values of every variable; outputs: hover thrust m g, no torque. */
void mrpq_defaults(MrpqData *d);

/* Validate all parameters (the rules of ControllerParams.__post_init__, the code ranges and
 * Assumption 1 of the internal reference) into d->P; 0 if valid, else 1 with msg naming the
 * parameter. */
int mrpq_validate(MrpqData *d, char *msg, size_t len);

/* One controller sample at time t (HybridController.update): outputs written on success;
 * the hybrid memory is committed only if commit is nonzero (0: initialization preview).
 * Returns MRPQ_OK or an error code with msg set; on error nothing changes. */
int mrpq_sample(MrpqData *d, double t, int commit, char *msg, size_t len);

/* Hover thrust m g on the T output (before the first valid sample). */
void mrpq_hover_output(MrpqData *d);

/* ---- shared by the FMI 2 and FMI 3 glue ------------------------------------------- */

/* Instance states (the same codes in both glues, so FMU states are interchangeable). */
enum { MRPQ_ST_INSTANTIATED = 1, MRPQ_ST_INIT = 2, MRPQ_ST_STEP = 4, MRPQ_ST_TERMINATED = 8 };
#define MRPQ_ST_ANY (MRPQ_ST_INSTANTIATED | MRPQ_ST_INIT | MRPQ_ST_STEP | MRPQ_ST_TERMINATED)
#define MRPQ_MAGIC_INSTANCE 0x4d525149u /* "MRQI" */
#define MRPQ_MAGIC_STATE 0x4d525153u    /* "MRQS" */

/* What an instance is, apart from its callbacks: copied by the FMU-state functions. */
typedef struct {
    uint32_t magic;
    int state;
    int preview_stale; /* inputs or parameters changed since the initialization preview */
    MrpqData d;
} MrpqSnapshot;

const char *mrpq_state_name(int state);

/* Log categories: the category of an FMI status (0 OK .. 4 Fatal, equal in FMI 2 and 3),
 * and the mask of a list of category names (0, or 1 with msg naming an unknown one). */
#define MRPQ_N_CATEGORIES 5
#define MRPQ_ALL_CATEGORIES ((1u << MRPQ_N_CATEGORIES) - 1u)
#define MRPQ_CATEGORY_DEBUG (1u << 4)
const char *mrpq_category(int status);
int mrpq_category_mask(size_t n, const char *const names[], unsigned *mask, char *msg,
                       size_t len);

/* A fresh instance (state instantiated, start values); also fmiReset. */
void mrpq_instance_reset(MrpqSnapshot *s);

/* End of initialization: 0 done (warn[0] != 0 if the preview failed), 1 invalid parameters
 * with msg (the instance stays in initialization mode). */
int mrpq_exit_initialization(MrpqSnapshot *s, char *msg, size_t len, char *warn,
                             size_t wlen);

/* One communication step [t, t + dt): 0 done, else 1 with msg (step discarded: outputs and
 * memory unchanged), or 2 with msg if t is before the last communication point (an error:
 * time cannot go backwards). */
int mrpq_do_step(MrpqSnapshot *s, double t, double dt, char *msg, size_t len);

/* Initialization preview (no memory committed); 1 with a warning in msg if the outputs
 * could not be computed (T then stays at the hover thrust until a valid sample). */
int mrpq_preview(MrpqSnapshot *s, char *msg, size_t len);

/* Whether value reference vr exists, has the type (is_integer) and -- if set -- may be set
 * in state; 0 with msg (naming fn and the variable) if not. */
int mrpq_check_access(const MrpqSnapshot *s, const char *fn, unsigned vr, int is_integer,
                      int set, char *msg, size_t len);

/* Store a value set through the FMI (marks parameters for revalidation). */
void mrpq_set_real(MrpqSnapshot *s, unsigned vr, double value);
void mrpq_set_integer(MrpqSnapshot *s, unsigned vr, int value);

/* FMU states (heap copies of the snapshot, calloc/free). Each returns 0, or 1 with msg
 * (fn names the calling FMI function): a NULL or foreign state pointer, a buffer too small,
 * serialized bytes of the wrong size, tag, version or checksum, or corrupt content. */
int mrpq_state_get(const char *fn, const MrpqSnapshot *cur, void **slot, char *msg,
                   size_t len);
int mrpq_state_set(const char *fn, MrpqSnapshot *cur, const void *state, char *msg,
                   size_t len);
int mrpq_state_free(const char *fn, void **slot, char *msg, size_t len);
/* Serialized form: tag, version, size, FNV-1a checksum, snapshot. */
size_t mrpq_serialized_size(void);
int mrpq_state_size(const char *fn, const void *state, size_t *size, char *msg, size_t len);
int mrpq_state_serialize(const char *fn, const void *state, unsigned char *out, size_t size,
                         char *msg, size_t len);
int mrpq_state_deserialize(const char *fn, const unsigned char *in, size_t size, void **slot,
                           char *msg, size_t len);

#endif
