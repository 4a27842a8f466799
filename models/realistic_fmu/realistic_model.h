/*
 * realistic_model.h -- the realistic quadrotor plant of models/realistic.py, independent of FMI.
 *
 * Rigid body of eq (6) (the kernel quad_rhs of quadrotor_model.c, shared) driven by four rotors:
 * mixer with saturation priority (thrust > roll/pitch > yaw), first-order rotor lag, thrust and
 * yaw moment k_eta w^2, k_m w^2, RotorPy-style rotor drag, quadratic body drag, wind. A
 * line-by-line port of _mix_into, _rl_rhs_into and _rl_rk4_kernel (its RK4 is plant_rk4 of
 * quadrotor_model.c, as rk4 of models/rk4.py is shared in Python) with the same order of
 * floating-point operations (compile with -ffp-contract=off). No sensor noise.
 *
 * State x[0..16]: p[0..2] (m), v[0..2] (m/s), q[0..3] (not normalised), w[0..2] (rad/s, body),
 * omega[0..3] (rotor speeds, rad/s). Input u[0..6]: T (N), tau[0..2] (N m), wind[0..2] (m/s).
 */
#ifndef MRPQUAD_REALISTIC_MODEL_H
#define MRPQUAD_REALISTIC_MODEL_H

#include <stddef.h>

#include "quadrotor_model.h"

#define RL_NX 17
#define RL_NU 7
/* Raw parameters, in this order: m, Jxx, Jyy, Jzz, Jxy, Jxz, Jyz, g, k_norm (as the rigid-body
   plant), k_eta, k_m, tau_m, omega_min, omega_max, k_d, k_z, c_D[3], rotor_x[4], rotor_y[4],
   rotor_z[4], rotor_dir[4]. */
#define RL_NPARAM 35

/* Their FMU variable names, in that order. */
extern const char *const RL_PARAM_NAMES[RL_NPARAM];

/* Validated parameters; the flat vector P mirrors RotorcraftParams.as_vector(). */
typedef struct {
    QuadParams rb;
    double P[45];
} RealisticParams;

/* Validate the raw parameters into R (computes the mixer A^-1 and the thrust limits).
   Returns 0 on success; otherwise nonzero and a message naming the parameter in msg. */
int rl_params_init(RealisticParams *R, const double prm[RL_NPARAM], char *msg, size_t msglen);

/* mixer_priority "thrust" of models/realistic.py (the C FMU has only that one). */
/* Per-rotor thrusts f (N) for the command with the saturation priority; returns beta in *beta,
   alpha in *alpha (may be NULL). */
void rl_mix(double T, double tx, double ty, double tz, const double *P, double f[4],
            double *beta, double *alpha);

/* Right-hand side at x for the input u (T, tau, wind). */
void rl_rhs(const double x[RL_NX], const double u[RL_NU], const RealisticParams *R,
            double out[RL_NX]);

/* plant_rk4 (quadrotor_model.c) on the realistic right-hand side, u held (the mixer runs once
   per call); x updated in place. */
void rl_rk4(double x[RL_NX], const double u[RL_NU], double dt, int substeps,
            const RealisticParams *R);

#endif
