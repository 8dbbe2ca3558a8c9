/* The continuous-time API of the castor component: Model Exchange's half (castor_component.h).
 *
 * The host integrates the continuous states; the component evaluates the model at the time and
 * states the host sets. It knows no FMI version: castor_fmi2.c maps FMI 2.0's Model Exchange calls
 * onto it, an FMI 3.0 glue maps its own. docs/fmu_interface.md ("Model Exchange") describes it for
 * a host.
 *
 * The states. The integrator state s of the C model (castor_model.h) holds the independent
 * coordinates and velocities of the coordinate partition, 3 to 9 values by the parameters. The
 * host sees a fixed vector x of CASTOR_N_CONTINUOUS_STATES slots (castor.spec.continuous, CASTOR_X_
 * in castor_layout.h): x, y, delta, psi, theta, v_lateral, delta_dot, psi_dot, y_tyre. A configuration
 * fills some of them (castor_continuous_slots: slot_of[j] is the slot of s[j]); the others are inactive:
 * they read 0, their derivative is 0, and a value set into them is ignored. The dependent coordinates
 * and velocities are recomputed from s at every evaluation (castor_full_state), so no constraint drifts.
 * The slots' variables are state.<slot> (value reference CASTOR_VR_FIRST_STATE + slot) and their
 * derivatives der(state.<slot>) (CASTOR_VR_FIRST_DERIVATIVE + slot): castor_get_real reads them in
 * either interface once castor_component_set_interface declared them.
 *
 * The inputs hold as in co-simulation (castor_sim.h): an input not set since carries on as the
 * catalogue's hold says (the support's motion evolves), so a host that sets nothing still drives a
 * yawing support consistently. Setting inputs in continuous-time mode re-bases the held signal at
 * the current time without an impulse (inputs are continuous there, as FMI requires); in event mode
 * an input that jumps projects the velocities by the impulse law of castor_jump, the states jump
 * (castor_event_info.values_changed) and J_A_x, J_A_y give the event's impulse.
 *
 * The calls and their phases (the table of castor_component.c):
 *   castor_component_set_interface  instantiated: CASTOR_INTERFACE_MODEL_EXCHANGE makes
 *                       castor_exit_initialization_mode enter event mode instead of stepping
 *   castor_set_time     event or continuous-time mode: the model's time [s]
 *   castor_set_continuous_states    continuous-time mode: x[nx] (finite)
 *   castor_get_continuous_states, castor_get_derivatives, castor_get_event_indicators
 *                       event or continuous-time mode, terminated; derivatives and indicators at the
 *                       current time, states and inputs (an input set since is applied first)
 *   castor_get_nominal_states       any phase: the slots' nominal values (static)
 *   castor_enter_event_mode         event or continuous-time mode
 *   castor_new_discrete_states      event mode: the event iteration; the model has no discrete state, so
 *                       one call ends it (new_discrete_states_needed = 0), values_changed says whether
 *                       an input's impulse moved the states; no time event is ever scheduled
 *   castor_enter_continuous_time_mode   event mode
 *   castor_completed_integrator_step    continuous-time mode: never asks for an event; a state
 *                       outside the model's range (|delta|, |psi| > CASTOR_MAX_ANGLE) is an error
 *
 * The event indicators (CASTOR_Z_, castor.spec.continuous.EVENT_INDICATORS) change sign where a term of
 * the right-hand side is not smooth: the freeplay band's edges, the normal force's zero (lift-off,
 * logged at the event as co-simulation logs it at a step), the tyre's saturation angle, and the
 * tread damping's speed floor max(|V|, 0.1 m/s) and |V|. The friction law tanh is smooth: no indicator.
 * An indicator of a term this configuration lacks is 1.
 *
 * For a derivatives' helper: castor_continuous_slots gives the slot of each member of s; the model and
 * its held inputs are the component's sim (castor_sim_inputs_at at the current time, castor_rhs).
 */
#define CASTOR_COMPONENT_INTERNAL
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "castor_component.h"

/* ------------------------------------------------------------------ the slots */

int castor_continuous_slots(const castor_component *c, int *slot_of)
{
    if (!c->has_sim) return 0;
    const castor_partition *L = &c->sim.model.L;
    int n = 0;
    for (int j = 0; j < L->npos; ++j)
        for (int k = 0; k < CASTOR_N_CONTINUOUS_STATES; ++k)
            if (CASTOR_STATE_SLOTS[k].order == CASTOR_SLOT_POSITION && CASTOR_STATE_SLOTS[k].coordinate == L->pos[j])
                slot_of[n++] = k;
    for (int j = 0; j < L->nind; ++j)
        for (int k = 0; k < CASTOR_N_CONTINUOUS_STATES; ++k)
            if (CASTOR_STATE_SLOTS[k].order == CASTOR_SLOT_VELOCITY && CASTOR_STATE_SLOTS[k].coordinate == L->ind[j])
                slot_of[n++] = k;
    if (L->tyre)
        for (int k = 0; k < CASTOR_N_CONTINUOUS_STATES; ++k)
            if (CASTOR_STATE_SLOTS[k].order == CASTOR_SLOT_TYRE) slot_of[n++] = k;
    return n;
}

int castor_is_state_reference(const castor_component *c, unsigned vr)
{
    return c->declares_states && vr >= CASTOR_VR_FIRST_STATE && vr < CASTOR_VR_END_OF_STATES;
}

/* the slots of s; CASTOR_STATUS_ERROR (logged) when they do not fill s (a table out of step with the model) */
static int slots(castor_component *c, int *slot_of)
{
    const int n = castor_continuous_slots(c, slot_of);
    if (n != c->sim.model.L.n) {
        castor_log(c, CASTOR_STATUS_ERROR, "the continuous-state slots cover %d of the %d integrator states", n,
                   c->sim.model.L.n);
        return -1;
    }
    return n;
}

static int count_is(castor_component *c, size_t given, size_t wanted, const char *what, const void *array)
{
    if (given != wanted) {
        castor_log(c, CASTOR_STATUS_ERROR, "%lu %s given: %s has %lu", (unsigned long)given, what, c->model,
                   (unsigned long)wanted);
        return 0;
    }
    if (array == NULL && given > 0) {
        castor_log(c, CASTOR_STATUS_ERROR, "NULL array for %lu %s", (unsigned long)given, what);
        return 0;
    }
    return 1;
}

/* the integrator's record kept at the model's time and state (the saved state's "integrator not
 * started" record: the host integrates, the component's own integrator never steps) */
static void keep_record(castor_component *c)
{
    castor_sim_restart(&c->sim, c->sim.t, c->sim.s, INFINITY);
    c->out_valid = 0;
}

/* the inputs at the current time, an input set since applied first; OK or ERROR (logged) */
static int current_inputs(castor_component *c, castor_inputs *u)
{
    if (castor_apply_pending_inputs(c)) return CASTOR_STATUS_ERROR;
    castor_sim_inputs_at(&c->sim, c->sim.t, u);
    return CASTOR_STATUS_OK;
}

int castor_continuous_values(castor_component *c, double *x, double *dx)
{
    int slot_of[CASTOR_MAX_STATE];
    double sdot[CASTOR_MAX_STATE];
    castor_inputs u;
    if (current_inputs(c, &u)) return CASTOR_STATUS_ERROR;
    const int n = slots(c, slot_of);
    if (n < 0) return CASTOR_STATUS_ERROR;
    if (castor_rhs(&c->sim.model, &u, c->sim.s, sdot)) {
        castor_log(c, CASTOR_STATUS_ERROR, "the derivatives at t = %.9g s are singular (mass matrix or constraints)",
                   c->sim.t);
        return CASTOR_STATUS_ERROR;
    }
    for (int k = 0; k < CASTOR_N_CONTINUOUS_STATES; ++k) x[k] = dx[k] = 0.0;
    for (int j = 0; j < n; ++j) {
        x[slot_of[j]] = c->sim.s[j];
        dx[slot_of[j]] = sdot[j];
    }
    return CASTOR_STATUS_OK;
}

void castor_continuous_rebase(castor_component *c, const double *in)
{
    castor_sim *S = &c->sim;
    castor_inputs u;
    castor_sim_inputs_at(S, S->t, &u);
    S->held_x_support = u.x_support;     /* the support point's x carries on (it is not an input) */
    S->held_t0 = S->t;
    memcpy(S->held, in, sizeof(S->held));
}

int castor_continuous_phase_refused(const castor_component *c, int phase, char *why, size_t size)
{
    const int model_exchange = phase == CASTOR_PHASE_EVENT_MODE || phase == CASTOR_PHASE_CONTINUOUS_TIME_MODE;
    const int co_simulation = phase == CASTOR_PHASE_STEPPING || phase == CASTOR_PHASE_STEP_FAILED;
    if (model_exchange && c->interface != CASTOR_INTERFACE_MODEL_EXCHANGE) {
        snprintf(why, size, "field 'phase' = %d is Model Exchange's, and this instance co-simulates", phase);
        return 1;
    }
    if (co_simulation && c->interface == CASTOR_INTERFACE_MODEL_EXCHANGE) {
        snprintf(why, size, "field 'phase' = %d is co-simulation's, and this instance serves Model Exchange", phase);
        return 1;
    }
    return 0;
}

/* ------------------------------------------------------------------ the calls */

int castor_component_set_interface(castor_component *c, int interface, int declares_states)
{
    if (castor_call_allowed(c, CASTOR_CALL_SET_INTERFACE)) return CASTOR_STATUS_ERROR;
    if (interface != CASTOR_INTERFACE_CO_SIMULATION && interface != CASTOR_INTERFACE_MODEL_EXCHANGE) {
        castor_log(c, CASTOR_STATUS_ERROR, "interface = %d is invalid: allowed %d (co-simulation) or %d (Model "
                   "Exchange)", interface, CASTOR_INTERFACE_CO_SIMULATION, CASTOR_INTERFACE_MODEL_EXCHANGE);
        return CASTOR_STATUS_ERROR;
    }
    c->interface = interface;
    c->declares_states = declares_states != 0;
    return CASTOR_STATUS_OK;
}

int castor_set_time(castor_component *c, double time)
{
    if (castor_call_allowed(c, CASTOR_CALL_SET_TIME)) return CASTOR_STATUS_ERROR;
    if (!isfinite(time) || time < c->start_time) {
        castor_log(c, CASTOR_STATUS_ERROR, "time = %.17g s is invalid: allowed a finite time at or after the "
                   "experiment's start time %.17g s", time, c->start_time);
        return CASTOR_STATUS_ERROR;
    }
    c->sim.t = time;
    if (time < c->sim.held_t0) {     /* a solver's retry before the held signal's start: the signal re-based */
        castor_inputs u;
        double held[CASTOR_N_INPUTS];
        castor_sim_inputs_at(&c->sim, time, &u);
        castor_inputs_continued(&u, held);
        castor_continuous_rebase(c, held);
    }
    keep_record(c);
    return CASTOR_STATUS_OK;
}

int castor_set_continuous_states(castor_component *c, const double *x, size_t nx)
{
    int slot_of[CASTOR_MAX_STATE];
    if (castor_call_allowed(c, CASTOR_CALL_SET_STATES)) return CASTOR_STATUS_ERROR;
    if (!count_is(c, nx, CASTOR_N_CONTINUOUS_STATES, "continuous states", x)) return CASTOR_STATUS_ERROR;
    const int n = slots(c, slot_of);
    if (n < 0) return CASTOR_STATUS_ERROR;
    for (int j = 0; j < n; ++j)     /* all checked before any is set */
        if (!isfinite(x[slot_of[j]])) {
            castor_log(c, CASTOR_STATUS_ERROR, "continuous state '%s' = %g is invalid: allowed a finite value",
                       CASTOR_STATE_SLOTS[slot_of[j]].name, x[slot_of[j]]);
            return CASTOR_STATUS_ERROR;
        }
    for (int j = 0; j < n; ++j) c->sim.s[j] = x[slot_of[j]];
    keep_record(c);
    return CASTOR_STATUS_OK;
}

int castor_get_continuous_states(castor_component *c, double *x, size_t nx)
{
    int slot_of[CASTOR_MAX_STATE];
    if (castor_call_allowed(c, CASTOR_CALL_GET_STATES)) return CASTOR_STATUS_ERROR;
    if (!count_is(c, nx, CASTOR_N_CONTINUOUS_STATES, "continuous states", x)) return CASTOR_STATUS_ERROR;
    if (castor_apply_pending_inputs(c)) return CASTOR_STATUS_ERROR;    /* a jump moves the states */
    const int n = slots(c, slot_of);
    if (n < 0) return CASTOR_STATUS_ERROR;
    for (int k = 0; k < CASTOR_N_CONTINUOUS_STATES; ++k) x[k] = 0.0;
    for (int j = 0; j < n; ++j) x[slot_of[j]] = c->sim.s[j];
    return CASTOR_STATUS_OK;
}

int castor_get_derivatives(castor_component *c, double *dx, size_t nx)
{
    int slot_of[CASTOR_MAX_STATE];
    double sdot[CASTOR_MAX_STATE];
    castor_inputs u;
    if (castor_call_allowed(c, CASTOR_CALL_GET_DERIVATIVES)) return CASTOR_STATUS_ERROR;
    if (!count_is(c, nx, CASTOR_N_CONTINUOUS_STATES, "derivatives", dx)) return CASTOR_STATUS_ERROR;
    if (current_inputs(c, &u)) return CASTOR_STATUS_ERROR;
    const int n = slots(c, slot_of);
    if (n < 0) return CASTOR_STATUS_ERROR;
    if (castor_rhs(&c->sim.model, &u, c->sim.s, sdot)) {     /* a solver may retry a smaller step */
        castor_log(c, CASTOR_STATUS_DISCARD, "the derivatives at t = %.9g s are singular (mass matrix or "
                   "constraints): the state lies outside the model's domain", c->sim.t);
        return CASTOR_STATUS_DISCARD;
    }
    for (int k = 0; k < CASTOR_N_CONTINUOUS_STATES; ++k) dx[k] = 0.0;
    for (int j = 0; j < n; ++j) dx[slot_of[j]] = sdot[j];
    return CASTOR_STATUS_OK;
}

/* the indicators at the current time and state into z[CASTOR_N_EVENT_INDICATORS]; *F_normal the normal
 * force [N]; OK, or DISCARD (logged) when the state is singular */
static int indicators(castor_component *c, double *z, double *F_normal)
{
    const castor_model *m = &c->sim.model;
    castor_switch_values w;
    castor_inputs u;
    if (current_inputs(c, &u)) return CASTOR_STATUS_ERROR;
    if (castor_switches(m, &u, c->sim.s, &w)) {
        castor_log(c, CASTOR_STATUS_DISCARD, "the event indicators at t = %.9g s are singular (mass matrix or "
                   "constraints)", c->sim.t);
        return CASTOR_STATUS_DISCARD;
    }
    for (int k = 0; k < CASTOR_N_EVENT_INDICATORS; ++k) z[k] = 1.0;      /* a term this configuration lacks */
    if (m->K_steer != 0.0 && m->freeplay > 0.0) {
        z[CASTOR_Z_freeplay_upper] = w.steer_deflection - 0.5 * m->freeplay;
        z[CASTOR_Z_freeplay_lower] = w.steer_deflection + 0.5 * m->freeplay;
    }
    z[CASTOR_Z_normal_force] = w.F_normal;
    if (m->tyre_model == CASTOR_TYRE_ELASTIC) {
        if (m->alpha_sat > 0.0) {
            z[CASTOR_Z_saturation_upper] = w.alpha - m->alpha_sat;
            z[CASTOR_Z_saturation_lower] = w.alpha + m->alpha_sat;
        }
        z[CASTOR_Z_damping_floor_upper] = w.rolling_speed - CASTOR_TYRE_V_MIN;
        z[CASTOR_Z_damping_floor_lower] = w.rolling_speed + CASTOR_TYRE_V_MIN;
        z[CASTOR_Z_rolling_reversal] = w.rolling_speed;
    }
    *F_normal = w.F_normal;
    return CASTOR_STATUS_OK;
}

int castor_get_event_indicators(castor_component *c, double *z, size_t nz)
{
    double F_normal;
    if (castor_call_allowed(c, CASTOR_CALL_GET_EVENT_INDICATORS)) return CASTOR_STATUS_ERROR;
    if (!count_is(c, nz, CASTOR_N_EVENT_INDICATORS, "event indicators", z)) return CASTOR_STATUS_ERROR;
    return indicators(c, z, &F_normal);
}

int castor_get_nominal_states(castor_component *c, double *nominal, size_t nx)
{
    if (castor_call_allowed(c, CASTOR_CALL_GET_NOMINALS)) return CASTOR_STATUS_ERROR;
    if (!count_is(c, nx, CASTOR_N_CONTINUOUS_STATES, "nominal values", nominal)) return CASTOR_STATUS_ERROR;
    for (int k = 0; k < CASTOR_N_CONTINUOUS_STATES; ++k) nominal[k] = CASTOR_STATE_SLOTS[k].nominal;
    return CASTOR_STATUS_OK;
}

int castor_enter_event_mode(castor_component *c)
{
    if (castor_call_allowed(c, CASTOR_CALL_ENTER_EVENT_MODE)) return CASTOR_STATUS_ERROR;
    /* inputs set in continuous-time mode take effect before the event, continuously */
    if (c->phase == CASTOR_PHASE_CONTINUOUS_TIME_MODE && castor_apply_pending_inputs(c)) return CASTOR_STATUS_ERROR;
    c->phase = CASTOR_PHASE_EVENT_MODE;
    c->impulse[0] = c->impulse[1] = 0.0;        /* J_A_x, J_A_y: this event's impulse */
    c->states_jumped = 0;
    return CASTOR_STATUS_OK;
}

/* the lift-off's transitions, logged as co-simulation logs them at a step */
static void log_contact(castor_component *c, double F_normal)
{
    const int lifted = !(F_normal >= 0.0);
    if (lifted == c->lifted_off) return;
    c->lifted_off = lifted;
    if (lifted)
        castor_log(c, CASTOR_STATUS_WARNING, "t = %.9g s: normal force %.4g N < 0, the wheel would lift off "
                   "(the model keeps a bilateral contact; logged once until contact is regained)", c->sim.t, F_normal);
    else
        castor_log(c, CASTOR_STATUS_WARNING, "t = %.9g s: normal force %.4g N >= 0 again, contact regained",
                   c->sim.t, F_normal);
}

int castor_new_discrete_states(castor_component *c, castor_event_info *info)
{
    double z[CASTOR_N_EVENT_INDICATORS], F_normal;
    if (castor_call_allowed(c, CASTOR_CALL_NEW_DISCRETE_STATES)) return CASTOR_STATUS_ERROR;
    if (info == NULL) {
        castor_log(c, CASTOR_STATUS_ERROR, "the event info is NULL");
        return CASTOR_STATUS_ERROR;
    }
    const int status = indicators(c, z, &F_normal);     /* applies the inputs set in this event */
    if (status != CASTOR_STATUS_OK) return status;
    log_contact(c, F_normal);
    memset(info, 0, sizeof(*info));
    info->values_changed = c->states_jumped;
    c->states_jumped = 0;
    return CASTOR_STATUS_OK;
}

int castor_enter_continuous_time_mode(castor_component *c)
{
    if (castor_call_allowed(c, CASTOR_CALL_ENTER_CONTINUOUS_TIME_MODE)) return CASTOR_STATUS_ERROR;
    if (castor_apply_pending_inputs(c)) return CASTOR_STATUS_ERROR;
    c->phase = CASTOR_PHASE_CONTINUOUS_TIME_MODE;
    return CASTOR_STATUS_OK;
}

int castor_completed_integrator_step(castor_component *c, int *enter_event_mode, int *terminate_simulation)
{
    if (castor_call_allowed(c, CASTOR_CALL_COMPLETED_INTEGRATOR_STEP)) return CASTOR_STATUS_ERROR;
    if (enter_event_mode == NULL || terminate_simulation == NULL) {
        castor_log(c, CASTOR_STATUS_ERROR, "enterEventMode or terminateSimulation is NULL");
        return CASTOR_STATUS_ERROR;
    }
    *enter_event_mode = 0;
    *terminate_simulation = 0;
    const castor_partition *L = &c->sim.model.L;
    const int watched[2] = {L->i_delta, L->i_psi};
    for (int k = 0; k < 2; ++k)      /* the range co-simulation's integrator watches (castor_sim.c) */
        if (watched[k] >= 0 && !(fabs(c->sim.s[watched[k]]) <= CASTOR_MAX_ANGLE)) {
            const char *name = k == 0 ? "delta" : "psi";
            castor_log(c, CASTOR_STATUS_ERROR, "%s = %.4g rad at t = %.9g s left the model's range (|%s| <= %g "
                       "rad): the castor diverged", name, c->sim.s[watched[k]], c->sim.t, name, CASTOR_MAX_ANGLE);
            return CASTOR_STATUS_ERROR;
        }
    return CASTOR_STATUS_OK;
}
