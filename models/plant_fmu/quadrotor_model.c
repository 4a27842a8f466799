/*
 * quadrotor_model.c -- equations of the quadrotor plant, eq (6) of the paper (no FMI here).
 *
 * Port of models/quadrotor.py and models/rk4.py; keep the order of operations identical to
 * _rhs_into there and to rk4 (plant_rk4 here, the one RK4 of both C plants). Compile with
 * -ffp-contract=off.
 */
#include "quadrotor_model.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static int check_finite(const char *name, double value, char *msg, size_t msglen) {
    if (!isfinite(value)) {
        snprintf(msg, msglen, "parameter %s must be finite, got %g", name, value);
        return 1;
    }
    return 0;
}

int quad_params_init(QuadParams *P, double m, const double Je[6], double g, double k_norm,
                     char *msg, size_t msglen) {
    static const char *jnames[6] = {"Jxx", "Jyy", "Jzz", "Jxy", "Jxz", "Jyz"};
    double Jxx, Jyy, Jzz, Jxy, Jxz, Jyz, minor1, minor2, det;
    int i;

    if (msglen > 0) msg[0] = '\0';
    if (check_finite("m", m, msg, msglen)) return 1;
    if (m <= 0.0) {
        snprintf(msg, msglen, "parameter m (mass) must be > 0, got %g", m);
        return 1;
    }
    for (i = 0; i < 6; i++) {
        if (check_finite(jnames[i], Je[i], msg, msglen)) return 2;
    }
    if (check_finite("g", g, msg, msglen)) return 3;
    if (g <= 0.0) {
        snprintf(msg, msglen, "parameter g must be > 0, got %g", g);
        return 3;
    }
    if (check_finite("k_norm", k_norm, msg, msglen)) return 4;
    if (k_norm < 0.0) {
        snprintf(msg, msglen, "parameter k_norm must be >= 0, got %g", k_norm);
        return 4;
    }

    Jxx = Je[0]; Jyy = Je[1]; Jzz = Je[2]; Jxy = Je[3]; Jxz = Je[4]; Jyz = Je[5];
    /* Sylvester's criterion: J symmetric positive definite <=> leading principal minors > 0 */
    minor1 = Jxx;
    minor2 = Jxx * Jyy - Jxy * Jxy;
    det = Jxx * (Jyy * Jzz - Jyz * Jyz) - Jxy * (Jxy * Jzz - Jyz * Jxz)
          + Jxz * (Jxy * Jyz - Jyy * Jxz);
    if (!(minor1 > 0.0 && minor2 > 0.0 && det > 0.0)) {
        snprintf(msg, msglen,
                 "parameter J (Jxx=%g, Jyy=%g, Jzz=%g, Jxy=%g, Jxz=%g, Jyz=%g) must be "
                 "symmetric positive definite; leading principal minors %g, %g, %g are not "
                 "all > 0", Jxx, Jyy, Jzz, Jxy, Jxz, Jyz, minor1, minor2, det);
        return 2;
    }

    P->m = m;
    P->g = g;
    P->k_norm = k_norm;
    P->J[0][0] = Jxx; P->J[0][1] = Jxy; P->J[0][2] = Jxz;
    P->J[1][0] = Jxy; P->J[1][1] = Jyy; P->J[1][2] = Jyz;
    P->J[2][0] = Jxz; P->J[2][1] = Jyz; P->J[2][2] = Jzz;

    if (Jxy == 0.0 && Jxz == 0.0 && Jyz == 0.0) {
        /* diagonal J: the exact reciprocals (what numpy.linalg.inv returns for a diagonal) */
        memset(P->J_inv, 0, sizeof(P->J_inv));
        P->J_inv[0][0] = 1.0 / Jxx;
        P->J_inv[1][1] = 1.0 / Jyy;
        P->J_inv[2][2] = 1.0 / Jzz;
    } else {
        /* adjugate / determinant, then symmetrised like models/quadrotor.py _inverse_inertia;
           may differ from LAPACK's inverse in the last bit */
        double A[3][3];
        int r, c;
        A[0][0] = (Jyy * Jzz - Jyz * Jyz) / det;
        A[0][1] = (Jxz * Jyz - Jxy * Jzz) / det;
        A[0][2] = (Jxy * Jyz - Jxz * Jyy) / det;
        A[1][0] = (Jyz * Jxz - Jxy * Jzz) / det;
        A[1][1] = (Jxx * Jzz - Jxz * Jxz) / det;
        A[1][2] = (Jxz * Jxy - Jxx * Jyz) / det;
        A[2][0] = (Jxy * Jyz - Jyy * Jxz) / det;
        A[2][1] = (Jxy * Jxz - Jxx * Jyz) / det;
        A[2][2] = (Jxx * Jyy - Jxy * Jxy) / det;
        for (r = 0; r < 3; r++)
            for (c = 0; c < 3; c++) P->J_inv[r][c] = 0.5 * (A[r][c] + A[c][r]);
    }
    return 0;
}

void quad_rhs(const double x[QUAD_NX], double T, double tau0, double tau1, double tau2,
              const QuadParams *P, double out[QUAD_NX]) {
    const double v0 = x[3], v1 = x[4], v2 = x[5];
    const double q0 = x[6], q1 = x[7], q2 = x[8], q3 = x[9];
    const double w0 = x[10], w1 = x[11], w2 = x[12];
    const double (*J)[3] = P->J;
    const double (*J_inv)[3] = P->J_inv;
    double n2, s, c, h0, h1, h2, b0, b1, b2;

    /* (6a) p' = v */
    out[0] = v0;
    out[1] = v1;
    out[2] = v2;

    /* (6a) v' = -g e3 + R e3 T/m, R = R(q/|q|): R e3 = (third column of R(q)) / |q|^2 */
    n2 = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3;
    if (n2 > 0.0) {
        s = T / (P->m * n2);
    } else { /* zero quaternion: thrust term taken as zero, stays finite */
        s = 0.0;
    }
    out[3] = s * (2.0 * (q1 * q3 + q0 * q2));
    out[4] = s * (2.0 * (q2 * q3 - q0 * q1));
    out[5] = s * (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) - P->g;

    /* (6b) q' = 0.5 q (x) (0, w) - k_norm (|q|^2 - 1) q */
    c = P->k_norm * (n2 - 1.0);
    out[6] = 0.5 * (-q1 * w0 - q2 * w1 - q3 * w2) - c * q0;
    out[7] = 0.5 * (q0 * w0 + q2 * w2 - q3 * w1) - c * q1;
    out[8] = 0.5 * (q0 * w1 + q3 * w0 - q1 * w2) - c * q2;
    out[9] = 0.5 * (q0 * w2 + q1 * w1 - q2 * w0) - c * q3;

    /* (6b) w' = J^-1 ((J w) x w + tau) */
    h0 = J[0][0] * w0 + J[0][1] * w1 + J[0][2] * w2;
    h1 = J[1][0] * w0 + J[1][1] * w1 + J[1][2] * w2;
    h2 = J[2][0] * w0 + J[2][1] * w1 + J[2][2] * w2;
    b0 = (h1 * w2 - h2 * w1) + tau0;
    b1 = (h2 * w0 - h0 * w2) + tau1;
    b2 = (h0 * w1 - h1 * w0) + tau2;
    out[10] = J_inv[0][0] * b0 + J_inv[0][1] * b1 + J_inv[0][2] * b2;
    out[11] = J_inv[1][0] * b0 + J_inv[1][1] * b1 + J_inv[1][2] * b2;
    out[12] = J_inv[2][0] * b0 + J_inv[2][1] * b1 + J_inv[2][2] * b2;
}

void plant_rk4(double *x, int nx, plant_rhs_fn rhs, const void *held, double dt, int substeps) {
    const double h = dt / (double)substeps;
    const double h_half = 0.5 * h;
    const double h_sixth = h / 6.0;
    double xt[PLANT_RK4_MAX_NX], k1[PLANT_RK4_MAX_NX], k2[PLANT_RK4_MAX_NX],
        k3[PLANT_RK4_MAX_NX], k4[PLANT_RK4_MAX_NX];
    int n, i;

    for (n = 0; n < substeps; n++) {
        rhs(x, held, k1);
        for (i = 0; i < nx; i++) xt[i] = x[i] + h_half * k1[i];
        rhs(xt, held, k2);
        for (i = 0; i < nx; i++) xt[i] = x[i] + h_half * k2[i];
        rhs(xt, held, k3);
        for (i = 0; i < nx; i++) xt[i] = x[i] + h * k3[i];
        rhs(xt, held, k4);
        for (i = 0; i < nx; i++)
            x[i] = x[i] + h_sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/* plant_rk4's buffers hold the rigid-body state (a negative array size stops the build). */
typedef char quad_state_fits_plant_rk4[(QUAD_NX <= PLANT_RK4_MAX_NX) ? 1 : -1];

/* The held inputs of quad_rk4. */
typedef struct {
    double T, tau0, tau1, tau2;
    const QuadParams *P;
} QuadHeld;

static void quad_rhs_held(const double *x, const void *held, double *out) {
    const QuadHeld *u = (const QuadHeld *)held;
    quad_rhs(x, u->T, u->tau0, u->tau1, u->tau2, u->P, out);
}

void quad_rk4(double x[QUAD_NX], double T, double tau0, double tau1, double tau2, double dt,
              int substeps, const QuadParams *P) {
    const QuadHeld held = {T, tau0, tau1, tau2, P};
    plant_rk4(x, QUAD_NX, quad_rhs_held, &held, dt, substeps);
}

void quad_output_q(const double x[QUAD_NX], double q_out[4]) {
    const double n2 = x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9];
    int i;
    if (n2 > 0.0) {
        const double inv = 1.0 / sqrt(n2);
        for (i = 0; i < 4; i++) q_out[i] = x[6 + i] * inv;
    } else {
        for (i = 0; i < 4; i++) q_out[i] = x[6 + i];
    }
}
