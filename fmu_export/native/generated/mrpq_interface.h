/* mrpq_interface.h -- generated from mrpquad_ctrl/fmi.py (VARIABLES, CODES) and
 * mrpquad_ctrl/params.py (PARAM_LAYOUT) by `python -m mrpquad_fmu.native.generate`. Do not edit. */
#ifndef MRPQ_INTERFACE_H
#define MRPQ_INTERFACE_H

#define MRPQ_MODEL_NAME "MRPQuadController"
#define MRPQ_GUID "{41d709cc-991b-be50-058a-8169adcd9e38}"
#define MRPQ_N_VARS 86
#define MRPQ_N_STATE 13
#define MRPQ_N_REF 25
#define MRPQ_N_LAW 93
#define MRPQ_N_Y 9
#define MRPQ_N_P 35
#define MRPQ_N_Z 10 /* integral-action states (mrpquad_ctrl.law.Z_BLOCKS) */
#define MRPQ_LAW_DZ 80 /* their rate in the law output */
#define MRPQ_QUAT_TOL 1e-06 /* mrpquad_ctrl.law.QUAT_TOL */
#define MRPQ_PAPER_MAX_ACCEL 0.813868428575047 /* PaperTrajectory().max_accel(), m/s2 */

#define MRPQ_Y_H 0
#define MRPQ_Y_JUMPED 1
#define MRPQ_Y_T 2
#define MRPQ_Y_TAU1 3
#define MRPQ_Y_TAU2 4
#define MRPQ_Y_TAU3 5
#define MRPQ_Y_P_ERR_NORM 6
#define MRPQ_Y_THETA_ERR_NORM 7
#define MRPQ_Y_V2 8
#define MRPQ_JUMPRULE_PAPER 1
#define MRPQ_JUMPRULE_V2_DECREASE 2
#define MRPQ_JUMPRULE_N 2
#define MRPQ_JUMPRULE_TEXT "1 paper, 2 v2_decrease"
#define MRPQ_YAWRATE_EXACT 1
#define MRPQ_YAWRATE_PAPER 2
#define MRPQ_YAWRATE_N 2
#define MRPQ_YAWRATE_TEXT "1 exact, 2 paper"
#define MRPQ_REFERENCE_EXTERNAL 1
#define MRPQ_REFERENCE_PAPER 2
#define MRPQ_REFERENCE_HOVER 3
#define MRPQ_REFERENCE_N 3
#define MRPQ_REFERENCE_TEXT "1 external, 2 paper, 3 hover"

enum MrpqVR {
    VR_p_1 = 0,
    VR_p_2 = 1,
    VR_p_3 = 2,
    VR_v_1 = 3,
    VR_v_2 = 4,
    VR_v_3 = 5,
    VR_q_1 = 6,
    VR_q_2 = 7,
    VR_q_3 = 8,
    VR_q_4 = 9,
    VR_w_1 = 10,
    VR_w_2 = 11,
    VR_w_3 = 12,
    VR_pd_1 = 13,
    VR_pd_2 = 14,
    VR_pd_3 = 15,
    VR_vd_1 = 16,
    VR_vd_2 = 17,
    VR_vd_3 = 18,
    VR_ad_1 = 19,
    VR_ad_2 = 20,
    VR_ad_3 = 21,
    VR_jd_1 = 22,
    VR_jd_2 = 23,
    VR_jd_3 = 24,
    VR_sd_1 = 25,
    VR_sd_2 = 26,
    VR_sd_3 = 27,
    VR_qr_1 = 28,
    VR_qr_2 = 29,
    VR_qr_3 = 30,
    VR_qr_4 = 31,
    VR_wr_1 = 32,
    VR_wr_2 = 33,
    VR_wr_3 = 34,
    VR_dwr_1 = 35,
    VR_dwr_2 = 36,
    VR_dwr_3 = 37,
    VR_T = 38,
    VR_tau_1 = 39,
    VR_tau_2 = 40,
    VR_tau_3 = 41,
    VR_p_err_norm = 42,
    VR_theta_err_norm = 43,
    VR_mrp_set = 44,
    VR_V2 = 45,
    VR_n_jumps = 46,
    VR_k_p = 47,
    VR_k_v = 48,
    VR_k_omega = 49,
    VR_k_theta = 50,
    VR_k_b = 51,
    VR_M_p = 52,
    VR_M_v = 53,
    VR_delta = 54,
    VR_k_q = 55,
    VR_jump_rule = 56,
    VR_m = 57,
    VR_Jxx = 58,
    VR_Jyy = 59,
    VR_Jzz = 60,
    VR_Jxy = 61,
    VR_Jxz = 62,
    VR_Jyz = 63,
    VR_g = 64,
    VR_yaw_rate = 65,
    VR_reference = 66,
    VR_hover_x = 67,
    VR_hover_y = 68,
    VR_hover_z = 69,
    VR_hover_yaw = 70,
    VR_mrp_set_start = 71,
    VR_k_i = 72,
    VR_M_i = 73,
    VR_k_iw = 74,
    VR_M_iw = 75,
    VR_tau_c = 76,
    VR_drag_lin0 = 77,
    VR_drag_lin1 = 78,
    VR_drag_lin2 = 79,
    VR_drag_quad0 = 80,
    VR_drag_quad1 = 81,
    VR_drag_quad2 = 82,
    VR_c_v = 83,
    VR_xy_scale = 84,
    VR_z_up_scale = 85,
};

enum MrpqKind { MRPQ_INPUT, MRPQ_OUTPUT, MRPQ_TUNABLE, MRPQ_FIXED };

typedef struct {
    const char *name;
    int is_integer;
    int kind;
    double start;
} MrpqVar;

static const MrpqVar MRPQ_VARS[MRPQ_N_VARS] = {
    {"p[1]", 0, MRPQ_INPUT, 0.0},
    {"p[2]", 0, MRPQ_INPUT, 0.0},
    {"p[3]", 0, MRPQ_INPUT, 0.0},
    {"v[1]", 0, MRPQ_INPUT, 0.0},
    {"v[2]", 0, MRPQ_INPUT, 0.0},
    {"v[3]", 0, MRPQ_INPUT, 0.0},
    {"q[1]", 0, MRPQ_INPUT, 1.0},
    {"q[2]", 0, MRPQ_INPUT, 0.0},
    {"q[3]", 0, MRPQ_INPUT, 0.0},
    {"q[4]", 0, MRPQ_INPUT, 0.0},
    {"w[1]", 0, MRPQ_INPUT, 0.0},
    {"w[2]", 0, MRPQ_INPUT, 0.0},
    {"w[3]", 0, MRPQ_INPUT, 0.0},
    {"pd[1]", 0, MRPQ_INPUT, 0.0},
    {"pd[2]", 0, MRPQ_INPUT, 0.0},
    {"pd[3]", 0, MRPQ_INPUT, 0.0},
    {"vd[1]", 0, MRPQ_INPUT, 0.0},
    {"vd[2]", 0, MRPQ_INPUT, 0.0},
    {"vd[3]", 0, MRPQ_INPUT, 0.0},
    {"ad[1]", 0, MRPQ_INPUT, 0.0},
    {"ad[2]", 0, MRPQ_INPUT, 0.0},
    {"ad[3]", 0, MRPQ_INPUT, 0.0},
    {"jd[1]", 0, MRPQ_INPUT, 0.0},
    {"jd[2]", 0, MRPQ_INPUT, 0.0},
    {"jd[3]", 0, MRPQ_INPUT, 0.0},
    {"sd[1]", 0, MRPQ_INPUT, 0.0},
    {"sd[2]", 0, MRPQ_INPUT, 0.0},
    {"sd[3]", 0, MRPQ_INPUT, 0.0},
    {"qr[1]", 0, MRPQ_INPUT, 1.0},
    {"qr[2]", 0, MRPQ_INPUT, 0.0},
    {"qr[3]", 0, MRPQ_INPUT, 0.0},
    {"qr[4]", 0, MRPQ_INPUT, 0.0},
    {"wr[1]", 0, MRPQ_INPUT, 0.0},
    {"wr[2]", 0, MRPQ_INPUT, 0.0},
    {"wr[3]", 0, MRPQ_INPUT, 0.0},
    {"dwr[1]", 0, MRPQ_INPUT, 0.0},
    {"dwr[2]", 0, MRPQ_INPUT, 0.0},
    {"dwr[3]", 0, MRPQ_INPUT, 0.0},
    {"T", 0, MRPQ_OUTPUT, 0.0},
    {"tau[1]", 0, MRPQ_OUTPUT, 0.0},
    {"tau[2]", 0, MRPQ_OUTPUT, 0.0},
    {"tau[3]", 0, MRPQ_OUTPUT, 0.0},
    {"p_err_norm", 0, MRPQ_OUTPUT, 0.0},
    {"theta_err_norm", 0, MRPQ_OUTPUT, 0.0},
    {"mrp_set", 1, MRPQ_OUTPUT, 0.0},
    {"V2", 0, MRPQ_OUTPUT, 0.0},
    {"n_jumps", 1, MRPQ_OUTPUT, 0.0},
    {"k_p", 0, MRPQ_TUNABLE, 6.0},
    {"k_v", 0, MRPQ_TUNABLE, 3.0},
    {"k_omega", 0, MRPQ_TUNABLE, 0.01},
    {"k_theta", 0, MRPQ_TUNABLE, 100.0},
    {"k_b", 0, MRPQ_TUNABLE, 0.001},
    {"M_p", 0, MRPQ_TUNABLE, 1.0},
    {"M_v", 0, MRPQ_TUNABLE, 1.0},
    {"delta", 0, MRPQ_TUNABLE, 0.06},
    {"k_q", 0, MRPQ_TUNABLE, 1.0},
    {"jump_rule", 1, MRPQ_TUNABLE, 1.0},
    {"m", 0, MRPQ_TUNABLE, 0.46},
    {"Jxx", 0, MRPQ_TUNABLE, 0.00224},
    {"Jyy", 0, MRPQ_TUNABLE, 0.0029},
    {"Jzz", 0, MRPQ_TUNABLE, 0.0053},
    {"Jxy", 0, MRPQ_TUNABLE, 0.0},
    {"Jxz", 0, MRPQ_TUNABLE, 0.0},
    {"Jyz", 0, MRPQ_TUNABLE, 0.0},
    {"g", 0, MRPQ_TUNABLE, 9.81},
    {"yaw_rate", 1, MRPQ_TUNABLE, 1.0},
    {"reference", 1, MRPQ_FIXED, 1.0},
    {"hover_x", 0, MRPQ_FIXED, 0.0},
    {"hover_y", 0, MRPQ_FIXED, 0.0},
    {"hover_z", 0, MRPQ_FIXED, 1.0},
    {"hover_yaw", 0, MRPQ_FIXED, 0.0},
    {"mrp_set_start", 1, MRPQ_FIXED, 0.0},
    {"k_i", 0, MRPQ_TUNABLE, 0.0},
    {"M_i", 0, MRPQ_TUNABLE, 1.0},
    {"k_iw", 0, MRPQ_TUNABLE, 0.0},
    {"M_iw", 0, MRPQ_TUNABLE, 1.0},
    {"tau_c", 0, MRPQ_TUNABLE, 0.0},
    {"drag_lin0", 0, MRPQ_TUNABLE, 0.0},
    {"drag_lin1", 0, MRPQ_TUNABLE, 0.0},
    {"drag_lin2", 0, MRPQ_TUNABLE, 0.0},
    {"drag_quad0", 0, MRPQ_TUNABLE, 0.0},
    {"drag_quad1", 0, MRPQ_TUNABLE, 0.0},
    {"drag_quad2", 0, MRPQ_TUNABLE, 0.0},
    {"c_v", 0, MRPQ_TUNABLE, 1.0},
    {"xy_scale", 0, MRPQ_TUNABLE, 1.0},
    {"z_up_scale", 0, MRPQ_TUNABLE, 1.0},
};

/* value reference of each entry of ControllerParams.as_array() (-1: yaw_paper, 1 when yaw_rate is the paper's code) */
static const int MRPQ_P_VR[MRPQ_N_P] = {VR_k_p, VR_k_v, VR_k_omega, VR_k_theta, VR_k_b, VR_M_p, VR_M_v, VR_delta, VR_m, VR_g, VR_Jxx, VR_Jxy, VR_Jxz, VR_Jxy, VR_Jyy, VR_Jyz, VR_Jxz, VR_Jyz, VR_Jzz, -1, VR_k_q, VR_k_i, VR_M_i, VR_k_iw, VR_M_iw, VR_drag_lin0, VR_drag_lin1, VR_drag_lin2, VR_drag_quad0, VR_drag_quad1, VR_drag_quad2, VR_tau_c, VR_c_v, VR_xy_scale, VR_z_up_scale};
/* parameters that must be finite and > 0 (ControllerParams' POSITIVE_FIELDS) */
static const int MRPQ_POSITIVE_VR[] = {VR_k_p, VR_k_v, VR_k_omega, VR_k_theta, VR_k_b, VR_M_p, VR_M_v, VR_delta, VR_m, VR_g, VR_k_q, VR_M_i, VR_M_iw, VR_c_v, VR_xy_scale, VR_z_up_scale};
#define MRPQ_N_POSITIVE ((int)(sizeof(MRPQ_POSITIVE_VR) / sizeof(MRPQ_POSITIVE_VR[0])))
/* parameters that must be finite and >= 0 (NONNEGATIVE_FIELDS and the drag vectors) */
static const int MRPQ_NONNEG_VR[] = {VR_k_i, VR_k_iw, VR_tau_c, VR_drag_lin0, VR_drag_lin1, VR_drag_lin2, VR_drag_quad0, VR_drag_quad1, VR_drag_quad2};
#define MRPQ_N_NONNEG ((int)(sizeof(MRPQ_NONNEG_VR) / sizeof(MRPQ_NONNEG_VR[0])))
#define MRPQ_P_YAW_PAPER 19
#define MRPQ_P_TAU_C 31
#define MRPQ_P_M 8
#define MRPQ_P_G 9
#define MRPQ_YAW_PAPER_CODE 2
#define MRPQ_RULE_PAPER_CODE 1

/* FMI 3.0: array variables over the FMI 2 storage (fmu_export/native/fmi3.py) */
#define MRPQ_TOKEN3 "{544cc5c6-c6cf-aa23-c3a2-41c9ecf71e95}"
#define MRPQ_N_VARS3 59
#define MRPQ_VR3_TIME 58
typedef struct {
    int first; /* FMI 2 value reference of element 1 (-1: time) */
    int count;
} MrpqVar3;
static const MrpqVar3 MRPQ_VARS3[MRPQ_N_VARS3] = {
    {0, 3}, /* 0: p */
    {3, 3}, /* 1: v */
    {6, 4}, /* 2: q */
    {10, 3}, /* 3: w */
    {13, 3}, /* 4: pd */
    {16, 3}, /* 5: vd */
    {19, 3}, /* 6: ad */
    {22, 3}, /* 7: jd */
    {25, 3}, /* 8: sd */
    {28, 4}, /* 9: qr */
    {32, 3}, /* 10: wr */
    {35, 3}, /* 11: dwr */
    {38, 1}, /* 12: T */
    {39, 3}, /* 13: tau */
    {42, 1}, /* 14: p_err_norm */
    {43, 1}, /* 15: theta_err_norm */
    {44, 1}, /* 16: mrp_set */
    {45, 1}, /* 17: V2 */
    {46, 1}, /* 18: n_jumps */
    {47, 1}, /* 19: k_p */
    {48, 1}, /* 20: k_v */
    {49, 1}, /* 21: k_omega */
    {50, 1}, /* 22: k_theta */
    {51, 1}, /* 23: k_b */
    {52, 1}, /* 24: M_p */
    {53, 1}, /* 25: M_v */
    {54, 1}, /* 26: delta */
    {55, 1}, /* 27: k_q */
    {56, 1}, /* 28: jump_rule */
    {57, 1}, /* 29: m */
    {58, 1}, /* 30: Jxx */
    {59, 1}, /* 31: Jyy */
    {60, 1}, /* 32: Jzz */
    {61, 1}, /* 33: Jxy */
    {62, 1}, /* 34: Jxz */
    {63, 1}, /* 35: Jyz */
    {64, 1}, /* 36: g */
    {65, 1}, /* 37: yaw_rate */
    {66, 1}, /* 38: reference */
    {67, 1}, /* 39: hover_x */
    {68, 1}, /* 40: hover_y */
    {69, 1}, /* 41: hover_z */
    {70, 1}, /* 42: hover_yaw */
    {71, 1}, /* 43: mrp_set_start */
    {72, 1}, /* 44: k_i */
    {73, 1}, /* 45: M_i */
    {74, 1}, /* 46: k_iw */
    {75, 1}, /* 47: M_iw */
    {76, 1}, /* 48: tau_c */
    {77, 1}, /* 49: drag_lin0 */
    {78, 1}, /* 50: drag_lin1 */
    {79, 1}, /* 51: drag_lin2 */
    {80, 1}, /* 52: drag_quad0 */
    {81, 1}, /* 53: drag_quad1 */
    {82, 1}, /* 54: drag_quad2 */
    {83, 1}, /* 55: c_v */
    {84, 1}, /* 56: xy_scale */
    {85, 1}, /* 57: z_up_scale */
    {-1, 1}, /* 58: time */
};

#endif
