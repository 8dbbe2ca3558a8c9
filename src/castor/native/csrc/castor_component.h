/* The castor as an FMI 2.0 co-simulation component: the semantics both FMUs share.
 *
 * Castor.fmu (pythonfmu: its slave maps pythonfmu's calls onto these through ctypes) and
 * CastorNative.fmu (castor_fmi2.c maps the FMI 2.0 C API onto them) behave identically
 * because they run this code: the FMI state machine, the range and combination checks
 * with their messages, the input jumps and their impulses, the step and its Discard
 * reasons, the lift-off log, the non-finite outputs refused, and the saved state with
 * its format (castor_state.c). Every call returns an fmi2Status value (CASTOR_STATUS_)
 * and reports why through the logger, with the message as plain text (no format
 * directives are interpreted; the FMI layers escape it for their hosts).
 * docs/fmu_interface.md describes the behaviour.
 */
#ifndef CASTOR_COMPONENT_H
#define CASTOR_COMPONENT_H

#include <stddef.h>
#include "castor_sim.h"

/* status: a CASTOR_STATUS_ value; category: "logStatusError" ...; message: plain text */
typedef void (*castor_logger)(void *env, int status, const char *category, const char *message);

typedef struct castor_component castor_component;

#define CASTOR_TIME_TOLERANCE_ULPS 16.0        /* doStep's time may differ from the model's by this many ulps */
#define CASTOR_MESSAGE_SIZE 1024

CASTOR_API castor_component *castor_component_new(castor_logger logger, void *env);
CASTOR_API void castor_component_free(castor_component *c);
CASTOR_API void castor_component_set_debug_logging(castor_component *c, int on);
CASTOR_API int castor_component_reset(castor_component *c);

CASTOR_API int castor_setup_experiment(castor_component *c, int tolerance_defined, double tolerance,
                                       double start_time, int stop_time_defined, double stop_time);
CASTOR_API int castor_enter_initialization_mode(castor_component *c);
CASTOR_API int castor_exit_initialization_mode(castor_component *c);
CASTOR_API int castor_do_step(castor_component *c, double current_time, double step_size);
CASTOR_API int castor_terminate(castor_component *c);

CASTOR_API int castor_set_real(castor_component *c, const unsigned *vr, size_t n, const double *value);
CASTOR_API int castor_get_real(castor_component *c, const unsigned *vr, size_t n, double *value);
CASTOR_API int castor_set_integer(castor_component *c, const unsigned *vr, size_t n, const int *value);
CASTOR_API int castor_get_integer(castor_component *c, const unsigned *vr, size_t n, int *value);
CASTOR_API int castor_set_boolean(castor_component *c, const unsigned *vr, size_t n, const int *value);
CASTOR_API int castor_get_boolean(castor_component *c, const unsigned *vr, size_t n, int *value);

/* fmi2GetString / fmi2SetString: this FMU has no String variable (0 references: OK) */
CASTOR_API int castor_no_strings(castor_component *c, const char *call, const unsigned *vr, size_t n);

/* the FMI state (CASTOR_FMI_) and the time of the last good step */
CASTOR_API int castor_fmi_state(const castor_component *c);
CASTOR_API double castor_last_successful_time(const castor_component *c);

/* Saved states (castor_state.c): the serialized record of docs/fmu_interface.md, "Saved states". */
CASTOR_API size_t castor_state_size(const castor_component *c);
/* writes castor_state_size bytes; CASTOR_STATUS_ERROR (logged) when size is smaller */
CASTOR_API int castor_state_save(castor_component *c, unsigned char *bytes, size_t size, const char *call);
/* restores a saved state; a refused one leaves the instance untouched (CASTOR_STATUS_ERROR, logged) */
CASTOR_API int castor_state_restore(castor_component *c, const unsigned char *bytes, size_t size,
                                    const char *call);
/* validates without restoring (fmi2DeSerializeFMUstate) */
CASTOR_API int castor_state_check(castor_component *c, const unsigned char *bytes, size_t size, const char *call);

CASTOR_API unsigned castor_abi_version(void);

#ifdef CASTOR_COMPONENT_INTERNAL
/* shared by castor_component.c and castor_state.c */
struct castor_component {
    castor_logger logger;
    void *env;
    int debug_logging;
    /* the saved state (castor.native.schema.STATE_FIELDS) */
    int fmi_state;
    double start_time;
    double par[CASTOR_N_PARAMETERS];
    unsigned char changed[CASTOR_N_PARAMETERS];
    double in[CASTOR_N_INPUTS];
    double last_inputs[CASTOR_N_INPUTS];           /* in[] when the integrator last took them */
    unsigned char inputs_set[CASTOR_N_INPUTS];     /* 1: set since then (applies at the current time) */
    int failed, lifted_off;
    double impulse[2], pending_impulse[2];
    int has_sim;                        /* the sim runs (after fmi2ExitInitializationMode) */
    castor_sim sim;
    /* derived, not saved */
    int out_valid;                      /* out[] holds the outputs of the current state and inputs */
    double out[CASTOR_N_OUTPUTS];
};

CASTOR_HIDDEN void castor_log(castor_component *c, int status, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
/* 0, or CASTOR_STATUS_ERROR with the reason (naming the parameter to blame) in why[size] */
CASTOR_HIDDEN int castor_check_parameters(const double *par, const unsigned char *changed, int check_combinations,
                            char *why, size_t size);
CASTOR_HIDDEN int castor_value_in_range(const castor_variable *var, double value);
#endif

#endif
