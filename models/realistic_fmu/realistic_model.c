/*
 * realistic_model.c -- equations of the realistic quadrotor plant (no FMI here).
 *
 * Port of models/realistic.py; keep the order of operations identical to _mix_into,
 * _rl_rhs_into and _rl_rk4_kernel there. The rigid body is quad_rhs and the RK4 plant_rk4
 * (quadrotor_model.c), as in Python.
 */
#include "realistic_model.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* indices of the flat parameter vector (models/realistic.py _M .. _MIX) */
enum { I_M, I_G, I_KNORM, I_KETA, I_KM, I_TAUM, I_KD, I_KZ, I_CDX, I_CDY, I_CDZ, I_FMIN,
       I_FMAX, I_RPOS = 13, I_DIR = 25, I_MIX = 29 };

const char *const RL_PARAM_NAMES[RL_NPARAM] = {
    "m", "Jxx", "Jyy", "Jzz", "Jxy", "Jxz", "Jyz", "g", "k_norm", "k_eta", "k_m", "tau_m",
    "omega_min", "omega_max", "k_d", "k_z", "c_D[1]", "c_D[2]", "c_D[3]", "rotor_x[1]",
    "rotor_x[2]", "rotor_x[3]", "rotor_x[4]", "rotor_y[1]", "rotor_y[2]", "rotor_y[3]",
    "rotor_y[4]", "rotor_z[1]", "rotor_z[2]", "rotor_z[3]", "rotor_z[4]", "rotor_dir[1]",
    "rotor_dir[2]", "rotor_dir[3]", "rotor_dir[4]"};

/* Gauss-Jordan inverse with partial pivoting; returns 0 if A is (numerically) singular. */
static int invert4(const double A[4][4], double out[4][4]) {
    double M[4][8], scale = 0.0;
    int r, c, k;
    for (r = 0; r < 4; r++)
        for (c = 0; c < 4; c++) {
            M[r][c] = A[r][c];
            M[r][c + 4] = (r == c) ? 1.0 : 0.0;
            if (fabs(A[r][c]) > scale) scale = fabs(A[r][c]);
        }
    for (k = 0; k < 4; k++) {
        int piv = k;
        double pv;
        for (r = k + 1; r < 4; r++)
            if (fabs(M[r][k]) > fabs(M[piv][k])) piv = r;
        if (!(fabs(M[piv][k]) > 1e-10 * scale)) return 0;
        if (piv != k)
            for (c = 0; c < 8; c++) {
                double t = M[k][c];
                M[k][c] = M[piv][c];
                M[piv][c] = t;
            }
        pv = M[k][k];
        for (c = 0; c < 8; c++) M[k][c] /= pv;
        for (r = 0; r < 4; r++) {
            double fct;
            if (r == k) continue;
            fct = M[r][k];
            for (c = 0; c < 8; c++) M[r][c] -= fct * M[k][c];
        }
    }
    for (r = 0; r < 4; r++)
        for (c = 0; c < 4; c++) out[r][c] = M[r][c + 4];
    return 1;
}

int rl_params_init(RealisticParams *R, const double prm[RL_NPARAM], char *msg, size_t msglen) {
    double A[4][4], Ainv[4][4], dirsum = 0.0;
    int i, r, c;
    if (msglen > 0) msg[0] = '\0';
    if (quad_params_init(&R->rb, prm[0], prm + 1, prm[7], prm[8], msg, msglen) != 0) return 1;
    for (i = 9; i < RL_NPARAM; i++) {
        if (!isfinite(prm[i])) {
            snprintf(msg, msglen, "parameter %s must be finite, got %g", RL_PARAM_NAMES[i], prm[i]);
            return 1;
        }
    }
    for (i = 9; i <= 11; i++) { /* k_eta, k_m, tau_m */
        if (!(prm[i] > 0.0)) {
            snprintf(msg, msglen, "parameter %s must be > 0, got %g", RL_PARAM_NAMES[i], prm[i]);
            return 1;
        }
    }
    if (prm[12] < 0.0) {
        snprintf(msg, msglen, "parameter omega_min must be >= 0, got %g", prm[12]);
        return 1;
    }
    if (!(prm[13] > prm[12])) {
        snprintf(msg, msglen, "parameter omega_max must be > omega_min, got %g <= %g", prm[13],
                 prm[12]);
        return 1;
    }
    for (i = 14; i <= 18; i++) { /* k_d, k_z, c_D */
        if (prm[i] < 0.0) {
            snprintf(msg, msglen, "parameter %s must be >= 0, got %g", RL_PARAM_NAMES[i], prm[i]);
            return 1;
        }
    }
    for (i = 31; i < 35; i++) {
        if (prm[i] != 1.0 && prm[i] != -1.0) {
            snprintf(msg, msglen, "parameter %s must be +1 or -1, got %g", RL_PARAM_NAMES[i], prm[i]);
            return 1;
        }
        dirsum += prm[i];
    }
    if (dirsum != 0.0) {
        snprintf(msg, msglen, "parameter rotor_dir: the four signs must sum to 0, got %g",
                 dirsum);
        return 1;
    }
    for (i = 0; i < 4; i++) { /* allocation matrix: rows 1, r_y, -r_x, d k_m / k_eta */
        A[0][i] = 1.0;
        A[1][i] = prm[23 + i];
        A[2][i] = -prm[19 + i];
        A[3][i] = prm[31 + i] * (prm[10] / prm[9]);
    }
    if (!invert4(A, Ainv)) {
        snprintf(msg, msglen, "parameters rotor_x, rotor_y, rotor_dir give a singular "
                 "allocation matrix");
        return 1;
    }
    R->P[I_M] = prm[0];
    R->P[I_G] = prm[7];
    R->P[I_KNORM] = prm[8];
    R->P[I_KETA] = prm[9];
    R->P[I_KM] = prm[10];
    R->P[I_TAUM] = prm[11];
    R->P[I_KD] = prm[14];
    R->P[I_KZ] = prm[15];
    R->P[I_CDX] = prm[16];
    R->P[I_CDY] = prm[17];
    R->P[I_CDZ] = prm[18];
    R->P[I_FMIN] = prm[9] * (prm[12] * prm[12]);
    R->P[I_FMAX] = prm[9] * (prm[13] * prm[13]);
    for (i = 0; i < 4; i++) {
        R->P[I_RPOS + 3 * i] = prm[19 + i];
        R->P[I_RPOS + 3 * i + 1] = prm[23 + i];
        R->P[I_RPOS + 3 * i + 2] = prm[27 + i];
        R->P[I_DIR + i] = prm[31 + i];
    }
    for (r = 0; r < 4; r++)
        for (c = 0; c < 4; c++) R->P[I_MIX + 4 * r + c] = Ainv[r][c];
    return 0;
}

static double scale_into_limits(const double f[4], const double d[4], double lo, double hi) {
    double s = 1.0, si;
    int i;
    for (i = 0; i < 4; i++) {
        if (d[i] > 0.0) {
            si = (hi - f[i]) / d[i];
        } else if (d[i] < 0.0) {
            si = (lo - f[i]) / d[i];
        } else {
            continue;
        }
        if (si < s) s = si;
    }
    if (0.0 > s) s = 0.0;
    return s;
}

void rl_mix(double T, double tx, double ty, double tz, const double *P, double f[4],
            double *beta_out, double *alpha_out) {
    const double lo = P[I_FMIN], hi = P[I_FMAX];
    double tlo = -INFINITY, thi = INFINITY, Tc, d[4], beta, alpha, v;
    int i;
    for (i = 0; i < 4; i++) {
        const double c = P[I_MIX + 4 * i];
        if (c > 0.0) {
            if (lo / c > tlo) tlo = lo / c;
            if (hi / c < thi) thi = hi / c;
        } else if (c < 0.0) {
            if (hi / c > tlo) tlo = hi / c;
            if (lo / c < thi) thi = lo / c;
        }
    }
    Tc = T;
    if (tlo > Tc) Tc = tlo;
    if (thi < Tc) Tc = thi;
    for (i = 0; i < 4; i++) {
        f[i] = P[I_MIX + 4 * i] * Tc;
        d[i] = P[I_MIX + 4 * i + 1] * tx + P[I_MIX + 4 * i + 2] * ty;
    }
    beta = scale_into_limits(f, d, lo, hi);
    for (i = 0; i < 4; i++) {
        f[i] = f[i] + beta * d[i];
        d[i] = P[I_MIX + 4 * i + 3] * tz;
    }
    alpha = scale_into_limits(f, d, lo, hi);
    for (i = 0; i < 4; i++) { /* clip: rounding only */
        v = f[i] + alpha * d[i];
        if (lo > v) v = lo;
        if (hi < v) v = hi;
        f[i] = v;
    }
    if (beta_out) *beta_out = beta;
    if (alpha_out) *alpha_out = alpha;
}

static void omega_cmd(const double u[RL_NU], const double *P, double wcmd[4]) {
    int i;
    rl_mix(u[0], u[1], u[2], u[3], P, wcmd, NULL, NULL);
    for (i = 0; i < 4; i++) wcmd[i] = sqrt(wcmd[i] / P[I_KETA]);
}

static void rhs_into(const double x[RL_NX], const double wcmd[4], double wx, double wy,
                     double wz, const RealisticParams *R, double out[RL_NX]) {
    const double *P = R->P;
    const double q0 = x[6], q1 = x[7], q2 = x[8], q3 = x[9];
    const double w0 = x[10], w1 = x[11], w2 = x[12];
    const double n2 = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3;
    const double inv = n2 > 0.0 ? 1.0 / n2 : 0.0;
    /* R(q/|q|) = (rotation matrix of the unnormalised q) / |q|^2 */
    const double r00 = (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3) * inv;
    const double r01 = 2.0 * (q1 * q2 - q0 * q3) * inv;
    const double r02 = 2.0 * (q1 * q3 + q0 * q2) * inv;
    const double r10 = 2.0 * (q1 * q2 + q0 * q3) * inv;
    const double r11 = (q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3) * inv;
    const double r12 = 2.0 * (q2 * q3 - q0 * q1) * inv;
    const double r20 = 2.0 * (q1 * q3 - q0 * q2) * inv;
    const double r21 = 2.0 * (q2 * q3 + q0 * q1) * inv;
    const double r22 = (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) * inv;
    /* body-frame airspeed v_B = R^T (v - wind) */
    const double ax = x[3] - wx, ay = x[4] - wy, az = x[5] - wz;
    const double vb0 = r00 * ax + r10 * ay + r20 * az;
    const double vb1 = r01 * ax + r11 * ay + r21 * az;
    const double vb2 = r02 * ax + r12 * ay + r22 * az;
    /* quadratic body drag at the centre of mass */
    const double speed = sqrt(vb0 * vb0 + vb1 * vb1 + vb2 * vb2);
    double F0 = -speed * P[I_CDX] * vb0;
    double F1 = -speed * P[I_CDY] * vb1;
    double F2 = -speed * P[I_CDZ] * vb2;
    double M0 = 0.0, M1 = 0.0, M2 = 0.0, s;
    int i;
    for (i = 0; i < 4; i++) {
        const double om = x[13 + i];
        const double rx = P[I_RPOS + 3 * i], ry = P[I_RPOS + 3 * i + 1];
        const double rz = P[I_RPOS + 3 * i + 2];
        /* hub airspeed a_i = v_B + w x r_i; rotor force f_i e3 + H_i */
        const double a0 = vb0 + (w1 * rz - w2 * ry);
        const double a1 = vb1 + (w2 * rx - w0 * rz);
        const double a2 = vb2 + (w0 * ry - w1 * rx);
        const double f0 = -om * P[I_KD] * a0;
        const double f1 = -om * P[I_KD] * a1;
        const double f2 = P[I_KETA] * om * om - om * P[I_KZ] * a2;
        F0 += f0;
        F1 += f1;
        F2 += f2;
        M0 += ry * f2 - rz * f1;
        M1 += rz * f0 - rx * f2;
        M2 += rx * f1 - ry * f0 + P[I_DIR + i] * P[I_KM] * om * om;
        out[13 + i] = (wcmd[i] - om) / P[I_TAUM];
    }
    /* eq (6) with thrust F2 along z_B and torque M; then the in-plane body force R (F0, F1, 0) */
    quad_rhs(x, F2, M0, M1, M2, &R->rb, out);
    s = 1.0 / P[I_M];
    out[3] += s * (r00 * F0 + r01 * F1);
    out[4] += s * (r10 * F0 + r11 * F1);
    out[5] += s * (r20 * F0 + r21 * F1);
}

void rl_rhs(const double x[RL_NX], const double u[RL_NU], const RealisticParams *R,
            double out[RL_NX]) {
    double wcmd[4];
    omega_cmd(u, R->P, wcmd);
    rhs_into(x, wcmd, u[4], u[5], u[6], R, out);
}

/* plant_rk4's buffers hold the realistic state (a negative array size stops the build). */
typedef char rl_state_fits_plant_rk4[(RL_NX <= PLANT_RK4_MAX_NX) ? 1 : -1];

/* The held quantities of rl_rk4: rotor commands (the mixer runs once per call), wind. */
typedef struct {
    double wcmd[4];
    const double *u;
    const RealisticParams *R;
} RlHeld;

static void rl_rhs_held(const double *x, const void *held, double *out) {
    const RlHeld *h = (const RlHeld *)held;
    rhs_into(x, h->wcmd, h->u[4], h->u[5], h->u[6], h->R, out);
}

void rl_rk4(double x[RL_NX], const double u[RL_NU], double dt, int substeps,
            const RealisticParams *R) {
    RlHeld held;
    held.u = u;
    held.R = R;
    omega_cmd(u, R->P, held.wcmd);
    plant_rk4(x, RL_NX, rl_rhs_held, &held, dt, substeps);
}
