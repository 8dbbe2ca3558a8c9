/* The castor co-simulation component: the semantics both FMUs share, in the model's own terms.
 *
 * It knows no FMI version. A glue file maps one standard's calls onto it: castor_fmi2.c the FMI 2.0
 * C API (CastorNative.fmu, co-simulation and Model Exchange), the pythonfmu slave fmu_src/castor_fmu_slave.py
 * pythonfmu's calls (Castor.fmu, through ctypes), castor_fmi3.c the FMI 3.0 C API (CastorNative3.fmu). The
 * component holds everything else: the life cycle and each call's allowed phases (one table in
 * castor_component.c), the range and combination checks with their messages, the input jumps and
 * their impulses, the step and its Discard reasons, the lift-off log, the non-finite outputs
 * refused, and the saved state with its format (castor_state.c, independent of any FMI version).
 *
 * The calls, by what they do (each returns a CASTOR_STATUS_, the numbers of FMI's statuses):
 *   instantiate  castor_component_new, castor_component_free, castor_component_reset (back to
 *                the phase "instantiated", the catalogue's start values)
 *   set up       castor_setup_experiment: the start time, an optional stop time and tolerance
 *   initialize   castor_enter_initialization_mode, then castor_exit_initialization_mode: the
 *                parameters are checked, the model starts at the start time
 *   set, get     castor_set_real ... castor_get_boolean, by value reference (CASTOR_VR_)
 *   step         castor_do_step: from the current time over a step size; CASTOR_STATUS_DISCARD
 *                leaves the model at its last good time (phase "step failed")
 *   terminate    castor_terminate
 *   save         castor_state_size, castor_state_save: the record of docs/fmu_interface.md
 *   restore      castor_state_restore (or only castor_state_check): a refused record changes nothing
 *   continuous   castor_set_time ... castor_completed_integrator_step: Model Exchange's half, in
 *                castor_continuous.c (the section below)
 *
 * Messages reach the logger as plain text in the component's words (no format directive is
 * interpreted) and name no call: each glue prefixes the name of the call it is serving, and escapes
 * the text for its host. docs/fmu_interface.md describes the behaviour.
 */
#ifndef CASTOR_COMPONENT_H
#define CASTOR_COMPONENT_H

#include <stddef.h>
#include "castor_sim.h"

/* status: a CASTOR_STATUS_ value; category: "logStatusError" ...; message: plain text */
typedef void (*castor_logger)(void *env, int status, const char *category, const char *message);

typedef struct castor_component castor_component;

#define CASTOR_TIME_TOLERANCE_ULPS 16.0        /* doStep's time may differ from the model's by this many ulps */
#define CASTOR_STOP_TIME_TOLERANCE 1e-9        /* a step may end past a defined stop time by this much of its size */
#define CASTOR_MESSAGE_SIZE 1024

/* model: the model identifier the messages name ("CastorNative"), copied; NULL: "this model" */
CASTOR_API castor_component *castor_component_new(const char *model, castor_logger logger, void *env);
CASTOR_API void castor_component_free(castor_component *c);
CASTOR_API void castor_component_set_debug_logging(castor_component *c, int on);
CASTOR_API int castor_component_reset(castor_component *c);

/* the experiment (FMI 2.0 sets it up in a call of its own, FMI 3.0 when initialization begins) */
typedef struct {
    double start_time;              /* [s] */
    int has_stop_time;              /* 1: stop_time is given: no step may end past it */
    double stop_time;               /* [s], at or after start_time */
    int has_tolerance;              /* 1: tolerance is given: it becomes the parameter rtol */
    double tolerance;               /* within rtol's range (the catalogue's) */
} castor_experiment;

CASTOR_API int castor_setup_experiment(castor_component *c, const castor_experiment *experiment);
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

/* getting or setting String values: the model has no String variable (0 references: OK) */
CASTOR_API int castor_no_strings(castor_component *c, const unsigned *vr, size_t n);

/* the life-cycle phase (CASTOR_PHASE_) and the time of the last good step */
CASTOR_API int castor_phase(const castor_component *c);
CASTOR_API double castor_last_successful_time(const castor_component *c);

/* Saved states (castor_state.c): the serialized record of docs/fmu_interface.md, "Saved states". */
CASTOR_API size_t castor_state_size(const castor_component *c);
/* writes castor_state_size bytes; CASTOR_STATUS_ERROR (logged) when size is smaller */
CASTOR_API int castor_state_save(castor_component *c, unsigned char *bytes, size_t size);
/* restores a saved state; a refused one leaves the instance untouched (CASTOR_STATUS_ERROR, logged) */
CASTOR_API int castor_state_restore(castor_component *c, const unsigned char *bytes, size_t size);
/* validates without restoring (a glue's deserialization) */
CASTOR_API int castor_state_check(castor_component *c, const unsigned char *bytes, size_t size);

CASTOR_API unsigned castor_abi_version(void);

/* Derivatives (castor_derivatives.c; docs/fmu_interface.md, "Directional derivatives"), allowed in
 * initialization mode, stepping, terminated, event and continuous-time mode. Central differences of the
 * component's own functions, two evaluations of the model per call (per direction) whatever the number
 * of knowns and unknowns, error (h^2 / 6) |D^3 f| (the third derivative along the seed) plus a rounding
 * of order DBL_EPSILON^(2/3) of the output's scale (h: DBL_EPSILON^(1/3) of the knowns' size).
 *
 * castor_directional_derivative: sensitivity[k] = sum_j d unknown[k] / d known[j] * seed[j] (k < n_unknown)
 *   unknown: outputs (Real; the impulses J_A_x, J_A_y give 0) and, when declared, the state derivatives
 *   der(state.<slot>) (CASTOR_VR_FIRST_DERIVATIVE + slot); known: inputs and, when declared, the continuous
 *   states state.<slot> (CASTOR_VR_FIRST_STATE + slot; after initialization); a value reference named twice
 *   adds its seeds; an inactive slot has zero derivatives; seed: finite. The derivative of what
 *   castor_get_real (castor_get_derivatives) returns after castor_set_real (castor_set_continuous_states)
 *   of the knowns moved along the seed, at the current time, state and inputs in effect: an input set
 *   outside continuous-time mode applies at once (the velocities' least change, castor_jump), so the
 *   derivative holds that jump's dependence; in continuous-time mode an input is continuous (no jump); in
 *   initialization mode the outputs are those of the initial state. Nothing is set: the state and the
 *   inputs stay as they were. CASTOR_STATUS_ERROR, logged naming the variable, for an unknown value
 *   reference, an unknown that is no output (or state derivative), a known that is no input (or state),
 *   a non-finite seed. The FMI 2.0 and 3.0 glues pass their arguments straight through. */
CASTOR_API int castor_directional_derivative(castor_component *c, const unsigned *unknown, size_t n_unknown,
                                             const unsigned *known, size_t n_known, const double *seed,
                                             double *sensitivity);
/* castor_get_output_derivatives: value[k] = d out(vr[k]) / dt at the current time (after a step: at its
 * end) along the model's trajectory with the held inputs (of their ramps and the support's motion);
 * order[k] must be 1; vr: continuous outputs (not the impulses). */
CASTOR_API int castor_get_output_derivatives(castor_component *c, const unsigned *vr, size_t n, const int *order,
                                             double *value);
/* castor_set_input_derivatives: from the current time on, input vr[k] ramps at value[k] per second (order[k]
 * must be 1) until its derivative is set again; its value starts from the one set at this time, else from
 * its held value here (which it then takes as set). Co-simulation only, in the phases that set inputs; vr:
 * the inputs held constant over a step (the catalogue's hold "constant": F_load, M_steer, delta_command),
 * the support's motion having its own rates as inputs; value: finite. */
CASTOR_API int castor_set_input_derivatives(castor_component *c, const unsigned *vr, size_t n, const int *order,
                                            const double *value);
/* ------------------------------------------------------------------ the continuous-time API
 * Model Exchange's half of the component (castor_continuous.c, whose opening comment describes it):
 * the host integrates the continuous states, the component gives their derivatives, the event
 * indicators and the event iteration. The states are the slots of castor.spec.continuous
 * (CASTOR_X_, CASTOR_N_CONTINUOUS_STATES of them; the inactive ones read 0), the indicators its
 * CASTOR_Z_ (CASTOR_N_EVENT_INDICATORS). Each nx / nz must be that number. */

/* the interface (CASTOR_INTERFACE_) and whether the state variables state.<slot> and der(state.<slot>)
 * (value references CASTOR_VR_FIRST_STATE to CASTOR_VR_END_OF_STATES - 1) are declared to the host; in the
 * phase "instantiated" only; a reset keeps both; default: co-simulation, not declared */
CASTOR_API int castor_component_set_interface(castor_component *c, int interface, int declares_states);
CASTOR_API int castor_set_time(castor_component *c, double time);
CASTOR_API int castor_set_continuous_states(castor_component *c, const double *x, size_t nx);
CASTOR_API int castor_get_continuous_states(castor_component *c, double *x, size_t nx);
CASTOR_API int castor_get_derivatives(castor_component *c, double *dx, size_t nx);
CASTOR_API int castor_get_event_indicators(castor_component *c, double *z, size_t nz);
CASTOR_API int castor_get_nominal_states(castor_component *c, double *nominal, size_t nx);
CASTOR_API int castor_enter_event_mode(castor_component *c);

/* what the event iteration tells the host (FMI's event info, in the component's words) */
typedef struct {
    int new_discrete_states_needed;     /* 1: iterate again */
    int terminate_simulation;
    int nominals_changed;               /* the nominal values of the states changed */
    int values_changed;                 /* the states jumped (an input's impulse): read them again */
    int next_event_time_defined;
    double next_event_time;             /* [s] */
} castor_event_info;

CASTOR_API int castor_new_discrete_states(castor_component *c, castor_event_info *info);
CASTOR_API int castor_enter_continuous_time_mode(castor_component *c);
CASTOR_API int castor_completed_integrator_step(castor_component *c, int *enter_event_mode,
                                                int *terminate_simulation);
/* the slot (CASTOR_X_) of each member of the integrator state s into slot_of[CASTOR_MAX_STATE]; returns
 * s's size n, 0 before initialization ends (castor_sim.h's model, castor_rhs, give ds/dt) */
CASTOR_API int castor_continuous_slots(const castor_component *c, int *slot_of);

#ifdef CASTOR_COMPONENT_INTERNAL
/* shared by castor_component.c and castor_state.c */
struct castor_component {
    castor_logger logger;
    void *env;
    int debug_logging;
    char model[64];                     /* the model identifier, for messages */
    /* the saved state (castor.spec.schema.STATE_FIELDS) */
    int phase;
    double start_time;
    double par[CASTOR_N_PARAMETERS];
    unsigned char changed[CASTOR_N_PARAMETERS];
    double in[CASTOR_N_INPUTS];
    double last_inputs[CASTOR_N_INPUTS];           /* in[] when the integrator last took them */
    unsigned char inputs_set[CASTOR_N_INPUTS];     /* 1: set since then (applies at the current time) */
    double rate[CASTOR_N_INPUTS];       /* the input derivatives as set (order 1) [1/s]; 0 for the motion's */
    int failed, lifted_off;
    double impulse[2], pending_impulse[2];
    int has_sim;                        /* the sim runs (after initialization) */
    castor_sim sim;
    /* the experiment as set up (not saved: a restored state keeps the instance's) */
    castor_experiment experiment;
    /* derived, not saved */
    int out_valid;                      /* out[] holds the outputs of the current state and inputs */
    double out[CASTOR_N_OUTPUTS];
    /* the interface (set once, kept by a reset; not saved: a restored state must fit it) */
    int interface;                      /* CASTOR_INTERFACE_ */
    int declares_states;                /* 1: the state variables' value references are the host's */
    int states_jumped;                  /* Model Exchange: an input's impulse changed the states in this event */
};

/* the calls of the life cycle's table (castor_component.c: each one's allowed phases) */
enum {
    CASTOR_CALL_RESET, CASTOR_CALL_SETUP, CASTOR_CALL_ENTER_INITIALIZATION, CASTOR_CALL_EXIT_INITIALIZATION,
    CASTOR_CALL_SET, CASTOR_CALL_SET_PARAMETER, CASTOR_CALL_GET, CASTOR_CALL_STEP, CASTOR_CALL_TERMINATE,
    CASTOR_CALL_SAVE, CASTOR_CALL_RESTORE,
    /* the continuous-time API (castor_continuous.c) */
    CASTOR_CALL_SET_INTERFACE, CASTOR_CALL_SET_TIME, CASTOR_CALL_SET_STATES, CASTOR_CALL_GET_STATES,
    CASTOR_CALL_GET_DERIVATIVES, CASTOR_CALL_GET_EVENT_INDICATORS, CASTOR_CALL_GET_NOMINALS,
    CASTOR_CALL_ENTER_EVENT_MODE, CASTOR_CALL_NEW_DISCRETE_STATES, CASTOR_CALL_ENTER_CONTINUOUS_TIME_MODE,
    CASTOR_CALL_COMPLETED_INTEGRATOR_STEP,
    /* the derivatives (castor_derivatives.c) */
    CASTOR_CALL_DERIVATIVE, CASTOR_N_CALLS
};
/* CASTOR_STATUS_OK when the call is allowed in the current phase, else CASTOR_STATUS_ERROR (logged) */
CASTOR_HIDDEN int castor_call_allowed(castor_component *c, int call);
CASTOR_HIDDEN void castor_log(castor_component *c, int status, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
/* 0, or CASTOR_STATUS_ERROR with the reason (naming the parameter to blame) in why[size] */
CASTOR_HIDDEN int castor_check_parameters(const double *par, const unsigned char *changed, int check_combinations,
                            char *why, size_t size);
CASTOR_HIDDEN int castor_value_in_range(const castor_variable *var, double value);
/* out[] consistent with the parameters, inputs and state, as getting outputs makes it (an input set
 * since the last step applied now); CASTOR_STATUS_ERROR logged */
CASTOR_HIDDEN int castor_current_outputs(castor_component *c);
/* castor_component.c for castor_continuous.c: the inputs set since the integrator took them applied now
 * (in continuous-time mode they continue, else a jump is an impulse); OK or ERROR (logged) */
CASTOR_HIDDEN int castor_apply_pending_inputs(castor_component *c);
/* castor_continuous.c for castor_component.c and castor_state.c */
CASTOR_HIDDEN int castor_is_state_reference(const castor_component *c, unsigned vr);
/* the slots' values x and derivatives dx[CASTOR_N_CONTINUOUS_STATES] of the current sim; OK or ERROR (logged) */
CASTOR_HIDDEN int castor_continuous_values(castor_component *c, double *x, double *dx);
/* the held inputs in[] switched to at the current time as a continued signal (no impulse) */
CASTOR_HIDDEN void castor_continuous_rebase(castor_component *c, const double *in);
/* 0 when a saved state's phase fits the instance's interface, else 1 and the reason in why[size] */
CASTOR_HIDDEN int castor_continuous_phase_refused(const castor_component *c, int phase, char *why, size_t size);
#endif

#endif
