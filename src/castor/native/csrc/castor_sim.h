/* One castor integrated over time with held inputs: the model, its integrator and the inputs
 * of the current communication step (castor.spec.inputs.PiecewiseInputs). The FMU's doStep
 * and castor.Simulator's compiled path are calls of this object.
 *
 * Held inputs: in[] in catalogue order, from held_t0 on (castor.spec.inputs.PiecewiseInputs):
 * the inputs of the catalogue's hold "constant" constant (F_load, M_steer), or ramped at held_rate (the
 * input derivatives a master set); the heading psi_support + r_support tau + rd_support tau^2 / 2,
 * tau = t - held_t0; the support-frame velocity components v and vy_support changing linearly at
 * the rates (ax_support + r_support vy_support) and (ay_support - r_support v); the support point
 * travelling from (held_x_support, y_support) by the integral of its velocity (support_travel).
 * Without yaw and forward acceleration: v constant, the support point's y at y_support + vy_support tau
 * + ay_support tau^2 / 2.
 */
#ifndef CASTOR_SIM_H
#define CASTOR_SIM_H

#include "castor_model.h"
#include "dop853.h"

typedef struct {
    castor_model model;
    double t;                          /* the model's time [s] */
    double s[CASTOR_MAX_STATE];        /* the integrator state at t */
    double held_t0;
    double held[CASTOR_N_INPUTS];
    double held_x_support;                   /* the support point's ground-frame x at held_t0 [m] */
    double held_rate[CASTOR_N_INPUTS];  /* the inputs held constant ramp at these rates from held_t0 on [1/s];
                                         * 0 for the support's motion (castor_inputs_ramp) */
    double impulse[2];                 /* the castor's impulse on the support at the last jump [N s] */
    castor_dop853 dop;
    /* the last failure, for its message (castor_sim_message) */
    int failure;
    double failure_t, failure_from, failure_to, failure_value, failure_max_steps;
    double failure_out[CASTOR_N_OUTPUTS];
} castor_sim;

CASTOR_API size_t castor_sim_size(void);
/* Start at t0 from the consistent initial state of par (validated beforehand) with inputs in[]
 * held from held_t0 on; returns 0, or 1 when the configuration or the initial constraints are
 * singular. */
CASTOR_API int castor_sim_start(castor_sim *S, const double *par, const double *in, double held_t0, double t0,
                                double t_bound);
/* The inputs in[] held from held_t0 on, switched to at the current time. Returns 0 when they
 * continue the held ones (the integrator goes on), 1 when they jump (the velocities are projected,
 * impulse[] is set and the integrator restarts), or -1 when the projection is singular (nothing
 * changed). */
CASTOR_API int castor_sim_set_inputs(castor_sim *S, const double *in, double held_t0);
/* castor_sim_set_inputs with the held inputs' rates rate[CASTOR_N_INPUTS] (castor_inputs_ramp) from held_t0
 * on: inputs that continue the held ones with other rates restart the integrator without a jump (0) */
CASTOR_HIDDEN int castor_sim_set_inputs_ramped(castor_sim *S, const double *in, const double *rate, double held_t0);
/* Integrate to t_target [s] (>= t) in at most max_steps integrator steps; out (unless NULL) receives
 * the outputs there. Returns 0 or a CASTOR_STEP_ code; on failure the sim stays at its last good
 * time and state. */
CASTOR_API int castor_sim_advance(castor_sim *S, double t_target, double max_steps, double *out);
/* The states (n_times x n) at increasing times >= t; *done: how many were written. */
CASTOR_API int castor_sim_advance_many(castor_sim *S, const double *times, int n_times, double *states,
                                       int *done);
/* The outputs at the current time (and, unless NULL, q, qd, qdd and the constraint forces) */
CASTOR_API int castor_sim_outputs(const castor_sim *S, double *out, double *full);
/* The outputs (n_times x CASTOR_N_OUTPUTS) and, unless NULL, full (n_times x CASTOR_N_FULL) of the
 * states (n_times x n) at their times with the held inputs; 0, or 1 + the index of a failure. */
CASTOR_API int castor_sim_outputs_many(const castor_sim *S, const double *times, const double *states,
                                       int n_times, double *out, double *full);
/* The held inputs at time t [s] */
CASTOR_API void castor_sim_inputs_at(const castor_sim *S, double t, castor_inputs *u);
/* Restart the integrator afresh at (t, s) that may not step past t_bound */
CASTOR_API void castor_sim_restart(castor_sim *S, double t, const double *s, double t_bound);
/* Let the integrator step up to t_bound [s] from now on (>= its time) */
CASTOR_API void castor_sim_set_bound(castor_sim *S, double t_bound);
/* The integrator's last step taken again with the held inputs (castor_dop853_replay) */
CASTOR_HIDDEN int castor_sim_replay(const castor_sim *S, castor_dop853_replayed *r);
/* 1 and the warning in text when the steer friction is so stiff that the explicit integrator needs more
 * than 100 steps per communication step of `step` [s] at the current state (the ratio, the limit and
 * the remedy); else 0 and "" */
CASTOR_API int castor_sim_friction_warning(const castor_sim *S, double step, char *text, size_t size);
CASTOR_API double castor_sim_time(const castor_sim *S);
CASTOR_API int castor_sim_state(const castor_sim *S, double *s);
CASTOR_API double castor_sim_nfev(const castor_sim *S);
CASTOR_API double castor_sim_solver_time(const castor_sim *S);
CASTOR_API void castor_sim_impulse(const castor_sim *S, double *impulse);
/* The name of output index (CASTOR_OUT_), "?" for none */
CASTOR_HIDDEN const char *castor_output_name(int index);
/* The message of the last failure (code) into text[size]: what failed, where and why. */
CASTOR_API int castor_sim_message(const castor_sim *S, int code, char *text, size_t size);

#endif
