/*
 * model.h -- the native controller's model layer, independent of the FMI version.
 *
 * The math is in generated/mrpq_law.c (traced from mrpquad_ctrl's Python source); this layer
 * holds the variable values, validates parameters and inputs, samples the internal reference,
 * lifts the quaternion signs and keeps the hybrid memory. The shared FMI glue
 * (mrpquad_models' fmi_glue/fmi2_glue.c and fmi3_glue.c, bound to this layer by config.h)
 * adds the state machine, variable access, FMU states and logging.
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
    int preview_stale; /* inputs or parameters changed since the initialization preview */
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

/* ---- used by config.h (the binding to the shared FMI glue) ------------------------ */

/* End of initialization: 0 done, 1 done but the preview failed (a warning in msg: T stays at
 * the hover thrust until a valid sample), 2 invalid parameters (msg). */
int mrpq_exit_initialization(MrpqData *d, double start_time, char *msg, size_t len);

/* One communication step at t: 0 done, else 1 with msg (step discarded: outputs and memory
 * unchanged). */
int mrpq_do_step(MrpqData *d, double t, char *msg, size_t len);

/* Initialization preview (no memory committed) if inputs or parameters changed since the
 * last one; 1 with a warning in msg if the outputs could not be computed. */
int mrpq_preview(MrpqData *d, double start_time, char *msg, size_t len);

/* A value was set through the FMI at vr (marks parameters for revalidation). */
void mrpq_mark_set(MrpqData *d, unsigned vr);

/* Whether a restored FMU state's data are in range (1), else 0 with msg; marks the
 * parameters for revalidation at the next sample. */
int mrpq_check_data(MrpqData *d, char *msg, size_t len);

#endif
