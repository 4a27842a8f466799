/*
 * quadrotor_model.h -- the rigid-body quadrotor of eq (6) of the paper, independent of FMI.
 *
 * A line-by-line port of models/quadrotor.py (_rhs_into, _output_kernel) and models/rk4.py
 * with the same order of floating-point operations, so that a build with -O2
 * -ffp-contract=off (no FMA contraction, no -ffast-math) reproduces the Python/numba results
 * to the last bit or nearly.
 *
 * State layout x[0..12]: p[0..2] (m), v[0..2] (m/s), q[0..3] (quaternion body -> inertial,
 * scalar first, Hamilton; not normalised), w[0..2] (rad/s, body frame).
 */
#ifndef MRPQUAD_QUADROTOR_MODEL_H
#define MRPQUAD_QUADROTOR_MODEL_H

#include <stddef.h>

#define QUAD_NX 13

/* Validated physical parameters; J_inv is computed once by quad_params_init. */
typedef struct {
    double m;
    double J[3][3];
    double J_inv[3][3];
    double g;
    double k_norm;
} QuadParams;

/*
 * Validate m (finite, > 0), J (finite, symmetric positive definite; entries Jxx, Jyy, Jzz, Jxy,
 * Jxz, Jyz), g (finite, > 0), k_norm (finite, >= 0) and fill P (including J^-1).
 * Returns 0 on success; otherwise a nonzero code and a message naming the parameter in msg.
 */
int quad_params_init(QuadParams *P, double m, const double Jentries[6], double g, double k_norm,
                     char *msg, size_t msglen);

/* Right-hand side of eq (6) at state x with inputs T, tau; writes out[0..12]. */
void quad_rhs(const double x[QUAD_NX], double T, double tau0, double tau1, double tau2,
              const QuadParams *P, double out[QUAD_NX]);

/* A right-hand side for plant_rk4: writes f(x) into out; `held` carries the held inputs and
   parameters. */
typedef void (*plant_rhs_fn)(const double *x, const void *held, double *out);

/* Largest state plant_rk4 takes (the realistic plant has 17). */
#define PLANT_RK4_MAX_NX 32

/*
 * The one classic RK4 of the C plants (the rigid body here, the realistic plant): `substeps`
 * steps of h = dt / substeps of x' = rhs(x, held), x (nx <= PLANT_RK4_MAX_NX entries) updated in
 * place; the order of operations of mrpquad_models.rk4.rk4.
 */
void plant_rk4(double *x, int nx, plant_rhs_fn rhs, const void *held, double dt, int substeps);

/* plant_rk4 on quad_rhs, inputs held; x is updated in place. */
void quad_rk4(double x[QUAD_NX], double T, double tau0, double tau1, double tau2, double dt,
              int substeps, const QuadParams *P);

/* Output quaternion q / |q| (q copied unchanged, i.e. zeros, if the state q is exactly zero). */
void quad_output_q(const double x[QUAD_NX], double q_out[4]);

#endif
