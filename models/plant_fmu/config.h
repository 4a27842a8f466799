/*
 * config.h -- identity, value references and model binding of the mrpquad quadrotor plant FMU
 * (FMI 2.0 CS + ME, compiled with the shared glue fmi_glue/fmi2_glue.c). The binding (names,
 * start values, model_* functions) is what plant_binding.h needs; see the list there.
 *
 * The value references below must agree with modelDescription.xml (tests/test_plant_fmu.py
 * checks this). FMI structured names are 1-based: FMU "p[1]" is the Python contract's "p[0]".
 *
 *   Real vr   FMU name                    Python contract name / meaning
 *   0..2      p[1..3]      output, state  p[0..2]  position (m)
 *   3..5      v[1..3]      output, state  v[0..2]  velocity (m/s)
 *   6..9      q_state[1..4] local, state  state quaternion, NOT normalised (x[6..9])
 *   10..12    w[1..3]      output, state  w[0..2]  body angular velocity (rad/s)
 *   13..25    der(p[1]) .. der(w[3])      the 13 state derivatives, same order
 *   26..29    q[1..4]      output         q[0..3]  = q_state / |q_state|
 *   30        T            input          T        thrust (N)
 *   31..33    tau[1..3]    input          tau[0..2] body torque (N m)
 *   34        m            parameter      mass (kg)
 *   35..40    Jxx Jyy Jzz Jxy Jxz Jyz     inertia tensor entries (kg m2)
 *   41        g            parameter      gravity (m/s2)
 *   42        k_norm       parameter      quaternion norm-stabiliser gain (1/s)
 *   43..55    p0[1..3] v0[1..3] q0[1..4] w0[1..3]   initial state (parameters)
 *   Integer vr
 *   56        substeps     parameter      RK4 substeps per doStep
 */
#ifndef MRPQUAD_PLANT_CONFIG_H
#define MRPQUAD_PLANT_CONFIG_H

#include "fmi_model.h"

/* Must equal the guid attribute of modelDescription.xml (fmu_build.py substitutes it there). */
#define MODEL_GUID "{7b6cf66c-67f8-49cc-b1cd-4be88f21c997}"
#define GLUE_GUID MODEL_GUID
#define GLUE_MODEL_NAME "the mrpquad quadrotor plant"
#define GLUE_SERIAL_TAG "MRPQPLNT"
#define GLUE_HAS_ME 1

#define N_STATES 13
#define GLUE_N_EVENT_INDICATORS 0

#define VR_X 0         /* 0..12: states p, v, q_state, w */
#define VR_DER 13      /* 13..25: derivatives */
#define VR_Q_OUT 26    /* 26..29: normalised quaternion output */
#define VR_T 30
#define VR_TAU 31      /* 31..33 */
#define VR_M 34
#define VR_J 35        /* 35..40: Jxx, Jyy, Jzz, Jxy, Jxz, Jyz */
#define VR_G 41
#define VR_K_NORM 42
#define VR_X0 43       /* 43..55: p0, v0, q0, w0 */
#define VR_REAL_END 56 /* one past the last Real value reference */
#define VR_SUBSTEPS 56 /* Integer */

/* The glue's generic names for the same layout. */
#define N_COMPUTED 4
#define N_INPUTS 4
#define N_PARAMS 9 /* m, Jxx, Jyy, Jzz, Jxy, Jxz, Jyz, g, k_norm */
#define VR_COMPUTED VR_Q_OUT
#define VR_INPUT VR_T
#define VR_PARAM VR_M
#define X0_HINT "p0, v0, q0, w0"

/* Start values (must equal the start attributes of modelDescription.xml). */
#define DEFAULT_M 0.46
#define DEFAULT_JXX 2.24e-3
#define DEFAULT_JYY 2.90e-3
#define DEFAULT_JZZ 5.30e-3
#define DEFAULT_G 9.81
#define DEFAULT_K_NORM 1.0
#define DEFAULT_SUBSTEPS 10
#define MAX_SUBSTEPS 100000 /* substeps range 1 .. MAX_SUBSTEPS (modelDescription min/max) */
#define DEFAULT_T 4.5126 /* hover thrust m g for the default m and g */


/* ---------------------------------------------------------------------------------------- */
/* Model binding for plant_binding.h (included by the glue only)                          */
/* ---------------------------------------------------------------------------------------- */
#include <math.h>
#include <stdio.h>

#include "quadrotor_model.h"

typedef QuadParams ModelParams;

static const char *const STATE_NAMES[N_STATES] = {
    "p[1]", "p[2]", "p[3]", "v[1]", "v[2]", "v[3]", "q_state[1]",
    "q_state[2]", "q_state[3]", "q_state[4]", "w[1]", "w[2]", "w[3]"};
static const char *const X0_NAMES[N_STATES] = {
    "p0[1]", "p0[2]", "p0[3]", "v0[1]", "v0[2]", "v0[3]", "q0[1]",
    "q0[2]", "q0[3]", "q0[4]", "w0[1]", "w0[2]", "w0[3]"};
static const char *const DER_NAMES[N_STATES] = {
    "der(p[1])", "der(p[2])", "der(p[3])", "der(v[1])", "der(v[2])", "der(v[3])",
    "der(q_state[1])", "der(q_state[2])", "der(q_state[3])", "der(q_state[4])", "der(w[1])",
    "der(w[2])", "der(w[3])"};
static const char *const COMPUTED_NAMES[N_COMPUTED] = {"q[1]", "q[2]", "q[3]", "q[4]"};
static const char *const INPUT_NAMES[N_INPUTS] = {"T", "tau[1]", "tau[2]", "tau[3]"};
static const char *const PARAM_NAMES[N_PARAMS] = {"m", "Jxx", "Jyy", "Jzz", "Jxy", "Jxz",
                                                  "Jyz", "g", "k_norm"};

static const double PARAM_DEFAULTS[N_PARAMS] = {DEFAULT_M, DEFAULT_JXX, DEFAULT_JYY,
                                                DEFAULT_JZZ, 0.0, 0.0, 0.0, DEFAULT_G,
                                                DEFAULT_K_NORM};
static const double INPUT_DEFAULTS[N_INPUTS] = {DEFAULT_T, 0.0, 0.0, 0.0};
/* Declared input range |u| <= INPUT_MAX_ABS (min/max in modelDescription.xml): the glue's
 * fmi2SetReal refuses a finite value outside it. */
static const double INPUT_MAX_ABS[N_INPUTS] = {1e6, 1e6, 1e6, 1e6};
/* q0 = identity, all other initial states zero */
static const double X0_DEFAULTS[N_STATES] = {0, 0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0};

static int model_params_init(ModelParams *P, const double prm[N_PARAMS], char *msg,
                             size_t msglen) {
    return quad_params_init(P, prm[0], prm + 1, prm[7], prm[8], msg, msglen);
}

static int model_check_x0(const double x0[N_STATES], char *msg, size_t msglen) {
    const double n2 = x0[6] * x0[6] + x0[7] * x0[7] + x0[8] * x0[8] + x0[9] * x0[9];
    if (!(n2 > 0.0)) {
        snprintf(msg, msglen, "parameter q0 (initial quaternion) must not be zero");
        return 2;
    }
    if (fabs(n2 - 1.0) > 1e-6) {
        snprintf(msg, msglen, "parameter q0 is not a unit quaternion (|q0|^2 = %.17g); it is "
                 "used as given (the norm stabiliser k_norm drives |q_state| to 1; the output q "
                 "is normalised)", n2);
        return 1;
    }
    return 0;
}

static void model_rhs(const double x[N_STATES], const double u[N_INPUTS], const ModelParams *P,
                      double dx[N_STATES]) {
    quad_rhs(x, u[0], u[1], u[2], u[3], P, dx);
}

static void model_rk4(double x[N_STATES], const double u[N_INPUTS], double dt, int substeps,
                      const ModelParams *P) {
    quad_rk4(x, u[0], u[1], u[2], u[3], dt, substeps, P);
}

static void model_computed(const double x[N_STATES], const ModelParams *P,
                           double y[N_COMPUTED]) {
    (void)P;
    quad_output_q(x, y);
}

#include "param_ranges.h" /* generated: python -m mrpquad_models.fmu_ranges */
#include "plant_binding.h"

#endif
