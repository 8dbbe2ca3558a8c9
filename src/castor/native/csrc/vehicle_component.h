/* The vehicle's co-simulation component (VehicleNative.fmu): the semantics, in the model's own terms.
 *
 * It knows no FMI version: vehicle_fmi2.c maps the FMI 2.0 C API onto it (co-simulation and Model
 * Exchange), as castor_fmi2.c does for the castor's component (castor_component.h), whose shape this
 * one follows call for call. In Model Exchange the host integrates the state (X, Y, psi, u, w, r) from
 * the derivatives der(X) ... der(r); the model has no events (no event indicator, no time event). The
 * component holds the life cycle and each call's allowed phases (one table in vehicle_component.c),
 * the range checks with their messages (the variable table of vehicle_layout.h, generated from the
 * catalogue in castor.vehicle), the held wrenches and their rates, the step (vehicle_model.c) and its
 * Discard, and the saved state with its validated record (vehicle_state.c).
 *
 * The behaviour is Vehicle.fmu's (fmu_src/castor_vehicle_slave.py, its test oracle), with the castor
 * component's stricter contract where Vehicle.fmu accepts what FMI 2.0 forbids: a value out of its
 * range (a non-finite input, a parameter outside its range) is refused when it is set, a parameter
 * cannot be set after initialization, a step must start at the model's time and not end past a
 * defined stop time, and a step after a discarded one is refused (restore a state or reset).
 *
 * Messages reach the logger as plain text (no format directive is interpreted) and name no call: the
 * glue prefixes the call's name and escapes the text for its host.
 */
#ifndef VEHICLE_COMPONENT_H
#define VEHICLE_COMPONENT_H

#include <stddef.h>
#include "vehicle_layout.h"

/* status: a VEHICLE_STATUS_ value; category: "logStatusError" ...; message: plain text */
typedef void (*vehicle_logger)(void *env, int status, const char *category, const char *message);

typedef struct vehicle_component vehicle_component;

#define VEHICLE_MESSAGE_SIZE 1024
#define VEHICLE_MAX_SUBSTEPS 10000000.0     /* Runge-Kutta substeps of one doStep at most (2500 s) */

typedef struct {
    double start_time;              /* [s] */
    int has_stop_time;              /* 1: no step may end past stop_time */
    double stop_time;               /* [s], at or after start_time */
    int has_tolerance;              /* 1: tolerance is given (> 0; the fixed Runge-Kutta substeps do not use it) */
    double tolerance;
} vehicle_experiment;

/* interface: VEHICLE_CO_SIMULATION or VEHICLE_MODEL_EXCHANGE (kept by a reset) */
VEHICLE_HIDDEN vehicle_component *vehicle_component_new(const char *model, int interface, vehicle_logger logger,
                                                        void *env);
VEHICLE_HIDDEN void vehicle_component_free(vehicle_component *c);
VEHICLE_HIDDEN void vehicle_component_set_debug_logging(vehicle_component *c, int on);
VEHICLE_HIDDEN int vehicle_component_reset(vehicle_component *c);
VEHICLE_HIDDEN int vehicle_setup_experiment(vehicle_component *c, const vehicle_experiment *experiment);
VEHICLE_HIDDEN int vehicle_enter_initialization_mode(vehicle_component *c);
VEHICLE_HIDDEN int vehicle_exit_initialization_mode(vehicle_component *c);
VEHICLE_HIDDEN int vehicle_do_step(vehicle_component *c, double current_time, double step_size);
VEHICLE_HIDDEN int vehicle_terminate(vehicle_component *c);
VEHICLE_HIDDEN int vehicle_set_real(vehicle_component *c, const unsigned *vr, size_t n, const double *value);
VEHICLE_HIDDEN int vehicle_get_real(vehicle_component *c, const unsigned *vr, size_t n, double *value);
VEHICLE_HIDDEN int vehicle_set_integer(vehicle_component *c, const unsigned *vr, size_t n, const int *value);
VEHICLE_HIDDEN int vehicle_get_integer(vehicle_component *c, const unsigned *vr, size_t n, int *value);
/* Boolean and String values: the model has none (0 references: OK) */
VEHICLE_HIDDEN int vehicle_no_values(vehicle_component *c, const unsigned *vr, size_t n, const char *kind);
/* Model Exchange (the phases "event mode" and "continuous-time mode"); n: VEHICLE_N_STATE values, or 0
 * event indicators */
VEHICLE_HIDDEN int vehicle_set_time(vehicle_component *c, double t);
VEHICLE_HIDDEN int vehicle_set_states(vehicle_component *c, const double *x, size_t n);
VEHICLE_HIDDEN int vehicle_get_states(vehicle_component *c, double *x, size_t n);
VEHICLE_HIDDEN int vehicle_get_derivatives(vehicle_component *c, double *dx, size_t n);
VEHICLE_HIDDEN int vehicle_get_nominals(vehicle_component *c, double *x, size_t n);
VEHICLE_HIDDEN int vehicle_get_event_indicators(vehicle_component *c, double *z, size_t n);
VEHICLE_HIDDEN int vehicle_enter_event_mode(vehicle_component *c);
VEHICLE_HIDDEN int vehicle_new_discrete_states(vehicle_component *c);
VEHICLE_HIDDEN int vehicle_enter_continuous_time_mode(vehicle_component *c);
VEHICLE_HIDDEN int vehicle_completed_integrator_step(vehicle_component *c);
VEHICLE_HIDDEN int vehicle_interface(const vehicle_component *c);
VEHICLE_HIDDEN int vehicle_phase(const vehicle_component *c);
VEHICLE_HIDDEN double vehicle_last_successful_time(const vehicle_component *c);

/* Saved states (vehicle_state.c): the record of vehicle_layout.h, VEHICLE_STATE_SIZE bytes */
VEHICLE_HIDDEN size_t vehicle_state_size(const vehicle_component *c);
VEHICLE_HIDDEN int vehicle_state_save(vehicle_component *c, unsigned char *bytes, size_t size);
/* a refused record leaves the instance untouched (VEHICLE_STATUS_ERROR, logged) */
VEHICLE_HIDDEN int vehicle_state_restore(vehicle_component *c, const unsigned char *bytes, size_t size);
VEHICLE_HIDDEN int vehicle_state_check(vehicle_component *c, const unsigned char *bytes, size_t size);

#ifdef VEHICLE_COMPONENT_INTERNAL
struct vehicle_component {
    vehicle_logger logger;
    void *env;
    int debug_logging;
    char model[64];
    int interface;                  /* VEHICLE_CO_SIMULATION or VEHICLE_MODEL_EXCHANGE */
    /* the saved state (vehicle_layout.h's VEHICLE_STATE fields) */
    int phase;
    double start_time;
    double par[VEHICLE_N_PARAMETERS];
    double in[VEHICLE_N_INPUTS];
    double t;                       /* [s] the model's time */
    double x[VEHICLE_N_STATE];      /* (X, Y, psi, u, w, r); zeros before initialization */
    double since;                   /* [s] since an input was last set: the wrenches' held signal runs on */
    int failed;
    /* not saved */
    vehicle_experiment experiment;
    int out_valid;
    double out[VEHICLE_N_OUT_BUFFER];     /* the outputs, then the derivatives */
};

enum {
    VEHICLE_CALL_RESET, VEHICLE_CALL_SETUP, VEHICLE_CALL_ENTER_INITIALIZATION, VEHICLE_CALL_EXIT_INITIALIZATION,
    VEHICLE_CALL_SET, VEHICLE_CALL_SET_PARAMETER, VEHICLE_CALL_GET, VEHICLE_CALL_STEP, VEHICLE_CALL_TERMINATE,
    VEHICLE_CALL_SAVE, VEHICLE_CALL_RESTORE, VEHICLE_CALL_SET_TIME, VEHICLE_CALL_SET_STATES,
    VEHICLE_CALL_ENTER_EVENT_MODE, VEHICLE_CALL_NEW_DISCRETE_STATES, VEHICLE_CALL_ENTER_CONTINUOUS_TIME_MODE,
    VEHICLE_CALL_COMPLETED_INTEGRATOR_STEP, VEHICLE_N_CALLS
};
VEHICLE_HIDDEN int vehicle_call_allowed(vehicle_component *c, int call);
VEHICLE_HIDDEN void vehicle_log(vehicle_component *c, int status, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
/* x as Python's repr writes a float */
VEHICLE_HIDDEN const char *vehicle_repr(double x, char *text, size_t size);
/* 1 when the model runs (after initialization): the state x and time t are the model's */
VEHICLE_HIDDEN int vehicle_initialized(int phase);
/* 0, or VEHICLE_STATUS_ERROR with the reason (naming the parameter) in why[size]; combinations too when asked */
VEHICLE_HIDDEN int vehicle_check_parameters(const double *par, int check_combinations, char *why, size_t size);
VEHICLE_HIDDEN int vehicle_value_in_range(const vehicle_variable *v, double value);
/* the outputs and the derivatives of (par, in, t, x, since) in out[VEHICLE_N_OUT_BUFFER]; 0, or
 * VEHICLE_STATUS_ERROR with the first non-finite one's name in why[size] */
VEHICLE_HIDDEN int vehicle_outputs(const double *par, const double *in, double t, const double *x, double since,
                                   double *out, char *why, size_t size);
#endif

#endif
