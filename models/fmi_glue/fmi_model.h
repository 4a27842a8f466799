/*
 * fmi_glue.h -- the FMI-version-independent half of the shared FMI glue, and the contract
 * between the glue (fmi2_glue.c, fmi3_glue.c) and a model. As in the Modelica Reference-FMUs,
 * an FMU is its model file(s) plus a config.h; every FMU of mrpquad (the native controller,
 * the rigid and the realistic plant) is compiled from one of the two glue files.
 *
 * A glue file includes the model's "config.h" (which includes this header) and then
 * fmi_glue.h: one translation unit. config.h defines:
 *
 *   GLUE_MODEL_NAME, GLUE_GUID (FMI 2 guid), GLUE_TOKEN3 (FMI 3 instantiationToken, only for
 *   fmi3_glue.c), GLUE_SERIAL_TAG (8 characters naming the serialized FMU state);
 *   GLUE_HAS_ME: 1 if the FMI 2 FMU also offers Model Exchange (then GLUE_N_STATES,
 *   GLUE_N_EVENT_INDICATORS and the model_*states / model_derivatives functions below);
 *   GLUE_N_VARS and, for each FMI 2 value reference vr < GLUE_N_VARS, GLUE_VAR_NAME(vr),
 *   GLUE_VAR_IS_INTEGER(vr), GLUE_VAR_KIND(vr) (GLUE_INPUT, GLUE_OUTPUT -- also states and
 *   derivatives: calculated, never set --, GLUE_TUNABLE, GLUE_FIXED) and GLUE_VAR_MAX_ABS(vr)
 *   (declared range |value| <= bound of an input; 0: none);
 *   optionally GLUE_SET_HINT (text appended when a calculated variable is set);
 *   for FMI 3: GLUE_N_VARS3, GLUE_VR3_TIME (the independent variable) and GLUE_VAR3_FIRST(vr),
 *   GLUE_VAR3_COUNT(vr): the FMI 3 variable vr is the FMI 2 variables first .. first+count-1;
 *   a type ModelData (everything of the model an FMU state copies) and the functions
 *
 *   void model_reset(ModelData *d);                              start values
 *   int  model_exit_init(ModelData *d, double t0, char *msg, size_t n);   validate (t0: the
 *                                                                 start time)
 *   int  model_before_get(ModelData *d, int state, double t0, char *msg, size_t n);
 *                                                                 once per get call
 *   int  model_get_real(ModelData *d, int state, unsigned vr, double *v, char *msg, size_t n);
 *   void model_get_integer(ModelData *d, unsigned vr, int *v);
 *   void model_set_real(ModelData *d, unsigned vr, double v);    (access already checked)
 *   void model_set_integer(ModelData *d, unsigned vr, int v);
 *   int  model_do_step(ModelData *d, double t, double h, char *msg, size_t n);
 *   int  model_check_restored(ModelData *d, int state, char *msg, size_t n);  1 = valid (may
 *                                                                 recompute derived data)
 *   with GLUE_HAS_ME: void model_get_states(ModelData *d, int state, double x[]),
 *   void model_set_states(ModelData *d, const double x[]),
 *   int model_derivatives(ModelData *d, int state, double dx[], char *msg, size_t n).
 *
 * `state` is the instance state (GLUE_ST_*).
 * The int results are GLUE_OK / GLUE_WARNING / GLUE_DISCARD / GLUE_ERROR (= the FMI 2 and 3
 * status codes) with msg set unless OK. model_do_step is called with a finite t, h > 0, t not
 * before the last communication point; on GLUE_OK the glue advances the time to t + h, on
 * anything else the model must have left its data unchanged (the step is not taken).
 *
 * What the glue guarantees (an FMU returns a status with a logged message and never takes its
 * host down): every entry point checks its instance pointer (NULL or freed: fmiError without
 * a call back) and its calling state against one table per FMI version (ALLOWED); a variable
 * access checks every reference (existence, type, causality, fixed parameters only before the
 * end of initialization, declared input range) before it changes anything; doStep refuses a
 * non-finite time, a step size <= 0 or a step that starts before the last communication point
 * (fmiError); FMU states are heap copies with a magic number, serialized with a tag, version,
 * size and FNV-1a checksum, and a restored state is checked (state code, times, then
 * model_check_restored) before it replaces anything; log messages always carry a category;
 * errors, discards and warnings are always logged, debug messages (logAll) only with logging
 * on. Memory comes from calloc/free (canNotUseMemoryManagementFunctions="true").
 */
#ifndef MRPQUAD_FMI_MODEL_H
#define MRPQUAD_FMI_MODEL_H

/* Instance states; the same codes in both glues, so FMU states are interchangeable. */
enum {
    GLUE_ST_INSTANTIATED = 1, GLUE_ST_INIT = 2, GLUE_ST_STEP = 4, GLUE_ST_TERMINATED = 8,
    GLUE_ST_EVENT = 16, GLUE_ST_CONTINUOUS = 32 /* the last two: FMI 2 Model Exchange */
};
#define GLUE_ST_ANY 63
#define GLUE_ST_SETUP (GLUE_ST_INSTANTIATED | GLUE_ST_INIT)

enum { GLUE_OK = 0, GLUE_WARNING = 1, GLUE_DISCARD = 2, GLUE_ERROR = 3 };
enum { GLUE_INPUT = 0, GLUE_OUTPUT = 1, GLUE_TUNABLE = 2, GLUE_FIXED = 3 };

#endif
