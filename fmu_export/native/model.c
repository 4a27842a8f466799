/*
 * model.c -- model layer of the native controller FMU (see model.h).
 *
 * Parameter rules are those of mrpquad_ctrl.params.ControllerParams.__post_init__, the code
 * ranges of mrpquad_ctrl.fmi.CODES and Assumption 1 (eq 9) of the internal reference; input
 * rules those of mrpquad_ctrl.law (finite values, unit quaternions to MRPQ_QUAT_TOL). One
 * sample is mrpquad_ctrl.HybridController.update: sign lift against the previous sample, the
 * initial set (mrp_set_start, or the shortest set), the law and the jump rule -- the last two
 * in the generated mrpq_step.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"
#include "mrpq_law.h"


void mrpq_hover_output(MrpqData *d) {
    d->real[VR_T] = d->real[VR_m] * d->real[VR_g];
}

void mrpq_defaults(MrpqData *d) {
    int vr;
    memset(d, 0, sizeof(*d));
    for (vr = 0; vr < MRPQ_N_VARS; vr++) {
        if (MRPQ_VARS[vr].is_integer) {
            d->integer[vr] = (int)MRPQ_VARS[vr].start;
        } else {
            d->real[vr] = MRPQ_VARS[vr].start;
        }
    }
    d->params_dirty = 1;
    d->preview_stale = 1;
    mrpq_hover_output(d);
}

/* Coded Integer parameter vr in 1..n, else a message listing the codes. */
static int check_code(const MrpqData *d, int vr, int n, const char *text, char *msg,
                      size_t len) {
    int v = d->integer[vr];
    if (v >= 1 && v <= n) return 0;
    snprintf(msg, len, "%s must be one of %s; got %d", MRPQ_VARS[vr].name, text, v);
    return 1;
}

static int check_inertia(const MrpqData *d, char *msg, size_t len) {
    const double xx = d->real[VR_Jxx], yy = d->real[VR_Jyy], zz = d->real[VR_Jzz];
    const double xy = d->real[VR_Jxy], xz = d->real[VR_Jxz], yz = d->real[VR_Jyz];
    const double m2 = xx * yy - xy * xy;
    const double m3 = xx * (yy * zz - yz * yz) - xy * (xy * zz - yz * xz) +
                      xz * (xy * yz - yy * xz);
    int vr;
    for (vr = VR_Jxx; vr <= VR_Jyz; vr++) {
        if (!isfinite(d->real[vr])) {
            snprintf(msg, len, "J must be a finite 3x3 matrix: %s = %g", MRPQ_VARS[vr].name,
                     d->real[vr]);
            return 1;
        }
    }
    /* Sylvester's criterion: J (symmetric by construction) is positive definite */
    if (!(xx > 0.0 && m2 > 0.0 && m3 > 0.0)) {
        snprintf(msg, len, "J must be positive definite (Jxx, Jyy, Jzz, Jxy, Jxz, Jyz = %g, "
                 "%g, %g, %g, %g, %g; leading minors %g, %g, %g)", xx, yy, zz, xy, xz, yz, xx,
                 m2, m3);
        return 1;
    }
    return 0;
}

/* Assumption 1, eq (9): the bound ControllerParams.accel_bound (M_i in the sum when k_i > 0,
 * D11) must be > 0 for any reference, the external one included (mrpquad_ctrl.trajectory.
 * check_accel_bound); the internal reference must stay below it (Trajectory.check_controller). */
static int check_reference(const MrpqData *d, char *msg, size_t len) {
    const int ref = d->integer[VR_reference];
    const int integral = d->real[VR_k_i] > 0.0;
    const double bound = d->real[VR_g] - sqrt(3.0) * (d->real[VR_M_p] + d->real[VR_M_v]
                                                      + (integral ? d->real[VR_M_i] : 0.0));
    const char *terms = integral ? "M_p + M_v + M_i" : "M_p + M_v";
    double amax;
    int vr;
    if (!(bound > 0.0)) {
        snprintf(msg, len, "Assumption 1, eq (9) holds for no reference, not even hover: "
                 "g - sqrt(3)(%s) = %.4g m/s^2 <= 0 (M_p = %g, M_v = %g, M_i = %g, k_i = %g, "
                 "g = %g); allowed: %s < g / sqrt(3) = %.4g m/s^2", terms, bound,
                 d->real[VR_M_p], d->real[VR_M_v], d->real[VR_M_i], d->real[VR_k_i],
                 d->real[VR_g], terms, d->real[VR_g] / sqrt(3.0));
        return 1;
    }
    if (ref == MRPQ_REFERENCE_EXTERNAL) return 0;
    if (ref == MRPQ_REFERENCE_HOVER) {
        for (vr = VR_hover_x; vr <= VR_hover_yaw; vr++) {
            if (!isfinite(d->real[vr])) {
                snprintf(msg, len, "%s must be finite, got %g", MRPQ_VARS[vr].name,
                         d->real[vr]);
                return 1;
            }
        }
    }
    amax = ref == MRPQ_REFERENCE_PAPER ? MRPQ_PAPER_MAX_ACCEL : 0.0;
    if (!(amax < bound)) {
        snprintf(msg, len, "reference: Assumption 1, eq (9): sup||p_d''|| = %.4g m/s^2 >= "
                 "g - sqrt(3)(%s) = %.4g m/s^2 (internal reference %s, M_p = %g, "
                 "M_v = %g, g = %g)", amax, terms, bound,
                 ref == MRPQ_REFERENCE_PAPER ? "paper" : "hover", d->real[VR_M_p],
                 d->real[VR_M_v], d->real[VR_g]);
        return 1;
    }
    return 0;
}

int mrpq_validate(MrpqData *d, char *msg, size_t len) {
    int k, h0;
    for (k = 0; k < MRPQ_N_POSITIVE; k++) {
        const double v = d->real[MRPQ_POSITIVE_VR[k]];
        if (!(isfinite(v) && v > 0.0)) {
            snprintf(msg, len, "%s must be finite and > 0, got %g", MRPQ_VARS[MRPQ_POSITIVE_VR[k]].name,
                     v);
            return 1;
        }
    }
    for (k = 0; k < MRPQ_N_NONNEG; k++) {
        const double v = d->real[MRPQ_NONNEG_VR[k]];
        if (!(isfinite(v) && v >= 0.0)) {
            snprintf(msg, len, "%s must be finite and >= 0, got %g",
                     MRPQ_VARS[MRPQ_NONNEG_VR[k]].name, v);
            return 1;
        }
    }
    if (!(d->real[VR_c_v] * d->real[VR_k_v] < 4.0)) {
        if (d->real[VR_c_v] == 1.0)
            snprintf(msg, len, "k_v must satisfy 0 < k_v < 4 (W in eq 22 is positive definite "
                     "only then), got %g", d->real[VR_k_v]);
        else
            snprintf(msg, len, "k_v and c_v must satisfy c_v k_v < 4 (W of D14 is positive "
                     "definite only then), got c_v = %g, k_v = %g", d->real[VR_c_v],
                     d->real[VR_k_v]);
        return 1;
    }
    if (check_inertia(d, msg, len)) return 1;
    if (check_code(d, VR_yaw_rate, MRPQ_YAWRATE_N, MRPQ_YAWRATE_TEXT, msg, len) ||
        check_code(d, VR_jump_rule, MRPQ_JUMPRULE_N, MRPQ_JUMPRULE_TEXT, msg, len) ||
        check_code(d, VR_reference, MRPQ_REFERENCE_N, MRPQ_REFERENCE_TEXT, msg, len))
        return 1;
    h0 = d->integer[VR_mrp_set_start];
    if (h0 < -1 || h0 > 1) {
        snprintf(msg, len, "mrp_set_start must be 0 (shortest set), +1 or -1, got %d", h0);
        return 1;
    }
    if (check_reference(d, msg, len)) return 1;
    for (k = 0; k < MRPQ_N_P; k++) {
        d->P[k] = MRPQ_P_VR[k] >= 0 ? d->real[MRPQ_P_VR[k]] : 0.0;
    }
    d->P[MRPQ_P_YAW_PAPER] = d->integer[VR_yaw_rate] == MRPQ_YAW_PAPER_CODE ? 1.0 : 0.0;
    d->rule_paper = d->integer[VR_jump_rule] == MRPQ_RULE_PAPER_CODE;
    d->params_dirty = 0;
    return 0;
}

/* The reference sample at time t: the inputs, or the internal reference (generated). */
static void reference(const MrpqData *d, double t, double r[MRPQ_N_REF]) {
    const double *arg[4];
    double *res[2];
    casadi_int iw[1];
    double w[1];
    res[0] = r;
    arg[0] = &t;
    switch (d->integer[VR_reference]) {
    case MRPQ_REFERENCE_PAPER:
        mrpq_ref_paper(arg, res, iw, w, 0);
        break;
    case MRPQ_REFERENCE_HOVER:
        arg[1] = &d->real[VR_hover_x]; /* hover_x, hover_y, hover_z are consecutive */
        arg[2] = &d->real[VR_hover_yaw];
        mrpq_ref_hover(arg, res, iw, w, 0);
        break;
    default:
        memcpy(r, &d->real[VR_pd_1], MRPQ_N_REF * sizeof(double));
    }
}

static int all_finite(const double *a, int n) {
    int i;
    for (i = 0; i < n; i++) {
        if (!isfinite(a[i])) return 0;
    }
    return 1;
}

static double qnorm(const double q[4]) {
    return sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
}

/* mrpquad_ctrl.law._check_inputs (same order, same messages). */
static int check_inputs(const double *x, const double *r, char *msg, size_t len) {
    if (!all_finite(x, MRPQ_N_STATE)) {
        snprintf(msg, len, "measured state contains NaN or inf");
        return 1;
    }
    if (!all_finite(r, MRPQ_N_REF)) {
        snprintf(msg, len, "reference sample contains NaN or inf");
        return 1;
    }
    if (fabs(qnorm(x + 6) - 1.0) > MRPQ_QUAT_TOL) {
        snprintf(msg, len, "attitude quaternion q must be unit norm, got |q| = %.6g",
                 qnorm(x + 6));
        return 1;
    }
    if (fabs(qnorm(r + 15) - 1.0) > MRPQ_QUAT_TOL) {
        snprintf(msg, len, "reference quaternion qr must be unit norm, got |qr| = %.6g",
                 qnorm(r + 15));
        return 1;
    }
    return 0;
}

/* Sign lift (q and -q are one rotation): flip q to the sign continuous with prev. */
static void lift(double q[4], const double *prev) {
    int i;
    if (prev && q[0] * prev[0] + q[1] * prev[1] + q[2] * prev[2] + q[3] * prev[3] < 0.0) {
        for (i = 0; i < 4; i++) q[i] = -q[i];
    }
}

int mrpq_sample(MrpqData *d, double t, int commit, char *msg, size_t len) {
    double x[MRPQ_N_STATE], r[MRPQ_N_REF], y[MRPQ_N_Y], law[MRPQ_N_LAW], h, rule;
    double z[MRPQ_N_Z];
    const double *arg[mrpq_step_SZ_ARG + 1];
    double *res[mrpq_step_SZ_RES + 1];
    casadi_int iw[mrpq_step_SZ_IW + 1];
    double w[mrpq_step_SZ_W + 1];
    int jumped, k;

    if (d->params_dirty && mrpq_validate(d, msg, len)) return MRPQ_BAD_PARAMETER;
    memcpy(x, &d->real[VR_p_1], sizeof(x));
    reference(d, t, r);
    if (check_inputs(x, r, msg, len)) return MRPQ_BAD_INPUT;
    lift(x + 6, d->have_prev ? d->q_prev : NULL);
    lift(r + 15, d->have_prev ? d->qr_prev : NULL);
    h = d->h ? d->h : d->integer[VR_mrp_set_start];
    rule = d->rule_paper;
    /* integral-action states (D11): forward Euler from the last sample, as
     * mrpquad_ctrl.hybrid.hybrid_step_kernel */
    for (k = 0; k < MRPQ_N_Z; k++) {
        /* mrpquad_ctrl.law.z_step: the actuator model (k >= 6) by its exact ZOH step */
        const double dt = t - d->t_prev, tc = d->P[MRPQ_P_TAU_C];
        const double step = (k >= 6 && tc > 0.0) ? -tc * expm1(-dt / tc) : dt;
        z[k] = d->have_prev ? d->z[k] + d->dz[k] * step : d->z[k];
    }
    if (!d->have_prev && d->P[MRPQ_P_TAU_C] > 0.0 && z[6] == 0.0) {
        z[6] = d->P[MRPQ_P_M] * d->P[MRPQ_P_G]; /* the actuator model starts at hover */
    }
    arg[0] = x;
    arg[1] = r;
    arg[2] = z;
    arg[3] = &h;
    arg[4] = d->P;
    arg[5] = &rule;
    res[0] = y;
    res[1] = law;
    mrpq_step(arg, res, iw, w, 0);
    if (!all_finite(y, MRPQ_N_Y) || !all_finite(law, MRPQ_N_LAW)) {
        snprintf(msg, len, "control law output is not finite: the state is at the singularity "
                 "of the chosen MRP set (error rotation of 360 deg in that set) or |u_p| = 0 "
                 "(reference violates Assumption 1); use mrp_set=0 or the other set");
        return MRPQ_SINGULAR;
    }
    jumped = y[MRPQ_Y_JUMPED] != 0.0;
    d->real[VR_T] = y[MRPQ_Y_T];
    d->real[VR_tau_1] = y[MRPQ_Y_TAU1];
    d->real[VR_tau_2] = y[MRPQ_Y_TAU2];
    d->real[VR_tau_3] = y[MRPQ_Y_TAU3];
    d->real[VR_p_err_norm] = y[MRPQ_Y_P_ERR_NORM];
    d->real[VR_theta_err_norm] = y[MRPQ_Y_THETA_ERR_NORM];
    d->real[VR_V2] = y[MRPQ_Y_V2];
    d->integer[VR_mrp_set] = (int)y[MRPQ_Y_H];
    d->integer[VR_n_jumps] = d->n_jumps + jumped;
    d->have_output = 1;
    if (commit) {
        d->h = (int)y[MRPQ_Y_H];
        d->n_jumps += jumped;
        memcpy(d->q_prev, x + 6, sizeof(d->q_prev));
        memcpy(d->qr_prev, r + 15, sizeof(d->qr_prev));
        memcpy(d->z, z, sizeof(d->z));
        memcpy(d->dz, law + MRPQ_LAW_DZ, sizeof(d->dz));
        d->t_prev = t;
        d->have_prev = 1;
    }
    return MRPQ_OK;
}

int mrpq_check_data(MrpqData *d, char *msg, size_t len) {
    if (d->h < -1 || d->h > 1 || d->n_jumps < 0 || (d->have_prev & ~1) ||
        (d->have_output & ~1) || (d->params_dirty & ~1) || (d->rule_paper & ~1) ||
        (d->preview_stale & ~1)) {
        snprintf(msg, len, "hybrid memory out of range (mrp_set %d, n_jumps %d)", d->h,
                 d->n_jumps);
        return 0;
    }
    if (!all_finite(d->q_prev, 4) || !all_finite(d->qr_prev, 4) || !all_finite(d->z, MRPQ_N_Z)
        || !all_finite(d->dz, MRPQ_N_Z) || !isfinite(d->t_prev)) {
        snprintf(msg, len, "previous quaternions, integral states or sample time not finite");
        return 0;
    }
    d->params_dirty = 1; /* revalidated at the next sample */
    return 1;
}

int mrpq_exit_initialization(MrpqData *d, double start_time, char *msg, size_t len) {
    char why[512];
    if (mrpq_validate(d, why, sizeof(why)) != 0) {
        snprintf(msg, len, "invalid parameters: %s (the instance stays in initialization "
                 "mode)", why);
        return 2;
    }
    d->preview_stale = 1;
    return mrpq_preview(d, start_time, msg, len);
}

int mrpq_do_step(MrpqData *d, double t, char *msg, size_t len) {
    char why[512];
    if (mrpq_sample(d, t, 1, why, sizeof(why)) != MRPQ_OK) {
        snprintf(msg, len, "doStep at t = %.6g s discarded: %s (outputs and memory "
                 "unchanged)", t, why);
        return 1;
    }
    return 0;
}

int mrpq_preview(MrpqData *d, double start_time, char *msg, size_t len) {
    char why[512];
    if (!d->preview_stale) return 0;
    d->preview_stale = 0;
    if (mrpq_sample(d, start_time, 0, why, sizeof(why)) == MRPQ_OK) return 0;
    if (!d->have_output) mrpq_hover_output(d);
    snprintf(msg, len, "initial outputs not computed: %s", why);
    return 1;
}

void mrpq_mark_set(MrpqData *d, unsigned vr) {
    if (MRPQ_VARS[vr].kind != MRPQ_INPUT) d->params_dirty = 1;
    d->preview_stale = 1;
}
