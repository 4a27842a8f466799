/*
 * config.h -- identity, value references and model binding of the mrpquad realistic plant FMU
 * (FMI 2.0 Co-Simulation, compiled with the shared glue fmi_glue/fmi2_glue.c). The binding
 * is what plant_binding.h needs (see the list there); the equations are in realistic_model.c.
 *
 * The value references below must agree with modelDescription.xml, which
 * models/realistic_fmu_build.py generates from the same table (tests/test_realistic_fmu.py
 * checks both). FMI structured names are 1-based: FMU "p[1]" is the Python contract's "p[0]".
 *
 *   Real vr   FMU name                     meaning
 *   0..12     p, v, q_state, w [..]        rigid-body states (outputs p, v, w; q_state local)
 *   13..16    omega[1..4]                  rotor speeds (rad/s), local states
 *   17..33    (derivatives, not in the model description)
 *   34..37    q[1..4]                      output, q_state / |q_state|
 *   38..44    T, tau[1..3], wind[1..3]     inputs
 *   45..79    m .. rotor_dir[4]            fixed parameters (order of RL_NPARAM in
 *                                          realistic_model.h)
 *   80..96    p0, v0, q0, w0, omega0       initial state (parameters)
 *   Integer vr
 *   97        substeps                     RK4 substeps per doStep
 */
#ifndef MRPQUAD_REALISTIC_CONFIG_H
#define MRPQUAD_REALISTIC_CONFIG_H

#include "fmi_model.h"

/* Must equal the guid attribute of modelDescription.xml. */
#define MODEL_GUID "{3f0b8a52-6d0e-4c8e-9a51-2b7f4c1e9d63}"
#define GLUE_GUID MODEL_GUID
#define GLUE_MODEL_NAME "the mrpquad realistic plant"
#define GLUE_SERIAL_TAG "MRPQREAL"
#define GLUE_HAS_ME 0 /* Co-Simulation only: the model description declares no ME */

#define N_STATES 17
#define N_COMPUTED 4
#define N_INPUTS 7
#define N_PARAMS 35

#define VR_X 0
#define VR_DER 17
#define VR_COMPUTED 34
#define VR_INPUT 38
#define VR_PARAM 45
#define VR_X0 80
#define VR_REAL_END 97
#define VR_SUBSTEPS 97 /* Integer */

#define DEFAULT_SUBSTEPS 10
#define X0_HINT "p0, v0, q0, w0, omega0"

/* AR.Drone 2.0-class defaults = RotorcraftParams.ardrone2() (see models/realistic.py). */
#define ARM_XY 0.12621856044179872 /* 0.1785 / sqrt(2) */
#define OMEGA_HOVER 374.40310348155543 /* sqrt(m g / (4 k_eta)) */

/* ---------------------------------------------------------------------------------------- */
/* Model binding for plant_binding.h (included by the glue only)                          */
/* ---------------------------------------------------------------------------------------- */
#include <math.h>
#include <stdio.h>

#include "realistic_model.h"

typedef RealisticParams ModelParams;

static const char *const STATE_NAMES[N_STATES] = {
    "p[1]", "p[2]", "p[3]", "v[1]", "v[2]", "v[3]", "q_state[1]", "q_state[2]", "q_state[3]",
    "q_state[4]", "w[1]", "w[2]", "w[3]", "omega[1]", "omega[2]", "omega[3]", "omega[4]"};
static const char *const X0_NAMES[N_STATES] = {
    "p0[1]", "p0[2]", "p0[3]", "v0[1]", "v0[2]", "v0[3]", "q0[1]", "q0[2]", "q0[3]", "q0[4]",
    "w0[1]", "w0[2]", "w0[3]", "omega0[1]", "omega0[2]", "omega0[3]", "omega0[4]"};
static const char *const DER_NAMES[N_STATES] = {
    "der(p[1])", "der(p[2])", "der(p[3])", "der(v[1])", "der(v[2])", "der(v[3])",
    "der(q_state[1])", "der(q_state[2])", "der(q_state[3])", "der(q_state[4])", "der(w[1])",
    "der(w[2])", "der(w[3])", "der(omega[1])", "der(omega[2])", "der(omega[3])",
    "der(omega[4])"};
static const char *const COMPUTED_NAMES[N_COMPUTED] = {"q[1]", "q[2]", "q[3]", "q[4]"};
static const char *const INPUT_NAMES[N_INPUTS] = {"T", "tau[1]", "tau[2]", "tau[3]",
                                                  "wind[1]", "wind[2]", "wind[3]"};
#define PARAM_NAMES RL_PARAM_NAMES /* realistic_model.c */

static const double PARAM_DEFAULTS[N_PARAMS] = {
    0.46, 2.24e-3, 2.90e-3, 5.30e-3, 0.0, 0.0, 0.0, 9.81, 1.0,  /* m, J, g, k_norm */
    8.048e-6, 2.4144e-07, 0.03,                                  /* k_eta, k_m, tau_m */
    0.0, 485.8842444512522,                                      /* omega_min, omega_max */
    1.19e-4, 2.32e-4, 0.5e-2, 0.5e-2, 1.0e-2,                    /* k_d, k_z, c_D */
    ARM_XY, ARM_XY, -ARM_XY, -ARM_XY,                            /* rotor_x */
    ARM_XY, -ARM_XY, -ARM_XY, ARM_XY,                            /* rotor_y */
    0.0, 0.0, 0.0, 0.0,                                          /* rotor_z */
    1.0, -1.0, 1.0, -1.0};                                       /* rotor_dir */
static const double INPUT_DEFAULTS[N_INPUTS] = {4.5126, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
/* Declared input range |u| <= INPUT_MAX_ABS (the modelDescription's min/max, written from
 * INPUT_MAX_ABS of realistic_fmu_build.py): the glue's fmi2SetReal refuses a finite value
 * outside it. */
static const double INPUT_MAX_ABS[N_INPUTS] = {1e6, 1e6, 1e6, 1e6, 1e3, 1e3, 1e3};
/* at rest, identity attitude, rotors at hover speed */
static const double X0_DEFAULTS[N_STATES] = {0, 0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0,
                                             OMEGA_HOVER, OMEGA_HOVER, OMEGA_HOVER,
                                             OMEGA_HOVER};

static int model_params_init(ModelParams *P, const double prm[N_PARAMS], char *msg,
                             size_t msglen) {
    return rl_params_init(P, prm, msg, msglen);
}

static int model_check_x0(const double x0[N_STATES], char *msg, size_t msglen) {
    const double n2 = x0[6] * x0[6] + x0[7] * x0[7] + x0[8] * x0[8] + x0[9] * x0[9];
    int i;
    if (!(n2 > 0.0)) {
        snprintf(msg, msglen, "parameter q0 (initial quaternion) must not be zero");
        return 2;
    }
    for (i = 13; i < N_STATES; i++) {
        if (x0[i] < 0.0) {
            snprintf(msg, msglen, "parameter %s (initial rotor speed) must be >= 0, got %g",
                     X0_NAMES[i], x0[i]);
            return 2;
        }
    }
    if (fabs(n2 - 1.0) > 1e-6) {
        snprintf(msg, msglen, "parameter q0 is not a unit quaternion (|q0|^2 = %.17g); it is "
                 "used as given (the output q is normalised)", n2);
        return 1;
    }
    return 0;
}

static void model_rhs(const double x[N_STATES], const double u[N_INPUTS], const ModelParams *P,
                      double dx[N_STATES]) {
    rl_rhs(x, u, P, dx);
}

static void model_rk4(double x[N_STATES], const double u[N_INPUTS], double dt, int substeps,
                      const ModelParams *P) {
    rl_rk4(x, u, dt, substeps, P);
}

static void model_computed(const double x[N_STATES], const ModelParams *P,
                           double y[N_COMPUTED]) {
    (void)P;
    quad_output_q(x, y);
}

#include "param_ranges.h" /* generated: python -m mrpquad_models.fmu_ranges */
#include "plant_binding.h"

#endif
