/* One castor over time (castor_sim.h). */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "castor_sim.h"

#define CONTINUATION_TOLERANCE 1e-12   /* relative: new held inputs that continue the old signal */

size_t castor_sim_size(void) { return sizeof(castor_sim); }

void castor_sim_inputs_at(const castor_sim *S, double t, castor_inputs *u)
{
    const double *in = S->held, tau = t - S->held_t0;
    u->v = in[CASTOR_IN_v];
    u->v_dot = 0.0;
    u->y_s = in[CASTOR_IN_y_support] + (in[CASTOR_IN_vy_support] + 0.5 * in[CASTOR_IN_ay_support] * tau) * tau;
    u->vy_s = in[CASTOR_IN_vy_support] + in[CASTOR_IN_ay_support] * tau;
    u->ay_s = in[CASTOR_IN_ay_support];
    u->F_load = in[CASTOR_IN_F_load];
    u->M_steer = in[CASTOR_IN_M_steer];
}

static int rhs(void *context, double t, const double *y, double *f)
{
    const castor_sim *S = (const castor_sim *)context;
    castor_inputs u;
    castor_sim_inputs_at(S, t, &u);
    return castor_rhs(&S->model, &u, y, f) ? CASTOR_STEP_SINGULAR : CASTOR_STEP_OK;
}

/* the state components whose range is watched: delta, then psi (free camber) */
static int watched(const castor_sim *S, int *watch)
{
    int n = 0;
    watch[n++] = S->model.L.i_delta;
    if (S->model.L.i_psi >= 0) watch[n++] = S->model.L.i_psi;
    return n;
}

int castor_sim_start(castor_sim *S, const double *par, const double *in, double held_t0, double t0,
                     double t_bound)
{
    castor_inputs u;
    memset(S, 0, sizeof(*S));
    if (castor_model_init(&S->model, par)) return 1;
    S->held_t0 = held_t0;
    memcpy(S->held, in, sizeof(S->held));
    castor_sim_inputs_at(S, t0, &u);
    if (castor_initial_state(&S->model, par, &u, S->s)) return 1;
    S->t = t0;
    castor_dop853_start(&S->dop, S->model.L.n, t0, S->s, t_bound, par[CASTOR_P_rtol], par[CASTOR_P_atol]);
    return 0;
}

void castor_sim_restart(castor_sim *S, double t, const double *s, double t_bound)
{
    S->t = t;
    memcpy(S->s, s, sizeof(double) * S->model.L.n);
    castor_dop853_start(&S->dop, S->model.L.n, t, s, t_bound, S->dop.rtol, S->dop.atol);
}

void castor_sim_set_bound(castor_sim *S, double t_bound) { S->dop.t_bound = t_bound; }

static int close_to(double a, double b)
{
    return fabs(a - b) <= CONTINUATION_TOLERANCE * fmax(1.0, fabs(a));
}

int castor_sim_set_inputs(castor_sim *S, const double *in, double new_t0)
{
    castor_inputs u_old, u_new, u_continued;
    const double *old = S->held;
    castor_sim_inputs_at(S, S->t, &u_old);
    castor_sim_inputs_at(S, new_t0, &u_continued);
    if (old[CASTOR_IN_v] == in[CASTOR_IN_v] && old[CASTOR_IN_ay_support] == in[CASTOR_IN_ay_support]
        && old[CASTOR_IN_F_load] == in[CASTOR_IN_F_load] && old[CASTOR_IN_M_steer] == in[CASTOR_IN_M_steer]
        && close_to(u_continued.y_s, in[CASTOR_IN_y_support])
        && close_to(u_continued.vy_s, in[CASTOR_IN_vy_support])) {
        S->held_t0 = new_t0;         /* the same signal continued: the integrator goes on */
        memcpy(S->held, in, sizeof(S->held));
        return 0;
    }
    double s[CASTOR_MAX_STATE], impulse[2], held_t0 = S->held_t0, held[CASTOR_N_INPUTS];
    memcpy(held, S->held, sizeof(held));
    S->held_t0 = new_t0;
    memcpy(S->held, in, sizeof(S->held));
    castor_sim_inputs_at(S, S->t, &u_new);
    memcpy(s, S->s, sizeof(s));
    if (castor_jump(&S->model, &u_old, &u_new, s, impulse)) {
        S->held_t0 = held_t0;
        memcpy(S->held, held, sizeof(held));
        return -1;
    }
    memcpy(S->impulse, impulse, sizeof(impulse));
    castor_sim_restart(S, S->t, s, S->dop.t_bound);
    return 1;
}

static int fail(castor_sim *S, int code, const castor_dop853 *reached, const castor_dop853 *backup,
                double t_target, double max_steps)
{
    int watch[2];
    const int n_watch = watched(S, watch);
    S->failure = code;
    S->failure_t = reached->t;
    S->failure_from = S->t;
    S->failure_to = t_target;
    S->failure_max_steps = max_steps;
    S->failure_value = NAN;
    if (code >= CASTOR_STEP_STEER_RANGE && code < CASTOR_STEP_STEER_RANGE + n_watch)
        S->failure_value = reached->y[watch[code - CASTOR_STEP_STEER_RANGE]];
    S->dop = *backup;                 /* the sim stays at its last good time and state */
    return code;
}

int castor_sim_advance(castor_sim *S, double t_target, double max_steps, double *out)
{
    int watch[2];
    const int n_watch = watched(S, watch);
    double y[CASTOR_MAX_STATE];
    if (!(t_target >= S->t)) return fail(S, CASTOR_STEP_BEYOND_BOUND, &S->dop, &S->dop, t_target, max_steps);
    const castor_dop853 backup = S->dop;
    int code = CASTOR_STEP_OK;
    if (t_target == S->t) memcpy(y, S->s, sizeof(double) * S->model.L.n);     /* nothing to integrate */
    else code = castor_dop853_advance(&S->dop, rhs, S, t_target, max_steps, watch, n_watch, CASTOR_MAX_ANGLE, y);
    if (code) return fail(S, code, &S->dop, &backup, t_target, max_steps);
    if (out) {
        castor_inputs u;
        castor_sim_inputs_at(S, t_target, &u);
        if (castor_outputs(&S->model, &u, y, out, NULL)) return fail(S, CASTOR_STEP_SINGULAR, &S->dop, &backup,
                                                                     t_target, max_steps);
        for (int i = 0; i < CASTOR_N_OUTPUTS; ++i)
            if (!isfinite(out[i])) {
                memcpy(S->failure_out, out, sizeof(S->failure_out));
                return fail(S, CASTOR_STEP_NONFINITE_OUTPUT, &S->dop, &backup, t_target, max_steps);
            }
    }
    memcpy(S->s, y, sizeof(double) * S->model.L.n);
    S->t = t_target;
    return CASTOR_STEP_OK;
}

int castor_sim_advance_many(castor_sim *S, const double *times, int n_times, double *states, int *done)
{
    const int n = S->model.L.n;
    for (int k = 0; k < n_times; ++k) {
        const int code = castor_sim_advance(S, times[k], 1e18, NULL);
        if (code) {
            *done = k;
            return code;
        }
        memcpy(states + (long)k * n, S->s, sizeof(double) * n);
    }
    *done = n_times;
    return CASTOR_STEP_OK;
}

int castor_sim_outputs(const castor_sim *S, double *out, double *full)
{
    castor_inputs u;
    castor_sim_inputs_at(S, S->t, &u);
    return castor_outputs(&S->model, &u, S->s, out, full) ? CASTOR_STEP_SINGULAR : CASTOR_STEP_OK;
}

int castor_sim_outputs_many(const castor_sim *S, const double *times, const double *states, int n_times,
                            double *out, double *full)
{
    castor_inputs u;
    const int n = S->model.L.n;
    for (int k = 0; k < n_times; ++k) {
        castor_sim_inputs_at(S, times[k], &u);
        if (castor_outputs(&S->model, &u, states + (long)n * k, out + (long)CASTOR_N_OUTPUTS * k,
                           full ? full + (long)CASTOR_N_FULL * k : NULL))
            return 1 + k;
    }
    return 0;
}

double castor_sim_time(const castor_sim *S) { return S->t; }

int castor_sim_state(const castor_sim *S, double *s)
{
    memcpy(s, S->s, sizeof(double) * S->model.L.n);
    return S->model.L.n;
}

double castor_sim_nfev(const castor_sim *S) { return S->dop.nfev; }

double castor_sim_solver_time(const castor_sim *S) { return S->dop.t; }

void castor_sim_impulse(const castor_sim *S, double *impulse) { memcpy(impulse, S->impulse, sizeof(S->impulse)); }

const char *castor_output_name(int index)
{
    for (int i = 0; i < CASTOR_N_VARIABLES; ++i)
        if (CASTOR_VARIABLES[i].group == CASTOR_IN_OUTPUTS && CASTOR_VARIABLES[i].index == index)
            return CASTOR_VARIABLES[i].name;
    return "?";
}

int castor_sim_message(const castor_sim *S, int code, char *text, size_t size)
{
    if (size == 0) return 0;
    text[0] = '\0';
    switch (code) {
    case CASTOR_STEP_STEER_RANGE:
    case CASTOR_STEP_CAMBER_RANGE: {
        const char *name = code == CASTOR_STEP_STEER_RANGE ? "delta" : "psi";
        return snprintf(text, size, "%s = %.4g rad at t = %.6g s left the model's range (|%s| <= %g rad): "
                        "the castor diverged", name, S->failure_value, S->failure_t, name, CASTOR_MAX_ANGLE);
    }
    case CASTOR_STEP_TOO_MANY_STEPS:
        return snprintf(text, size, "the integrator needed more than %.0f steps between t = %.9g s and %.9g s "
                        "(reached %.9g s): the castor is too stiff or too fast for this communication step; "
                        "use shorter steps or other parameters", S->failure_max_steps, S->failure_from,
                        S->failure_to, S->failure_t);
    case CASTOR_STEP_NONFINITE_OUTPUT: {
        int used = snprintf(text, size, "non-finite outputs at t = %.9g s (", S->failure_to);
        int first = 1;
        for (int i = 0; i < CASTOR_N_OUTPUTS && used >= 0 && (size_t)used < size; ++i) {
            if (isfinite(S->failure_out[i])) continue;
            used += snprintf(text + used, size - (size_t)used, "%s%s", first ? "" : ", ",
                             castor_output_name(i));
            first = 0;
        }
        if (used >= 0 && (size_t)used < size)
            used += snprintf(text + used, size - (size_t)used, "): the castor diverged");
        return used;
    }
    case CASTOR_STEP_SINGULAR:
        return snprintf(text, size, "integration failed near t = %.6g s: singular mass matrix or constraints",
                        S->failure_t);
    case CASTOR_STEP_NONFINITE_STATE:
        return snprintf(text, size, "integration failed near t = %.6g s: state became non-finite", S->failure_t);
    case CASTOR_STEP_STEP_TOO_SMALL:
        return snprintf(text, size, "integration failed near t = %.6g s: step size became too small",
                        S->failure_t);
    case CASTOR_STEP_BEYOND_BOUND:
        return snprintf(text, size, "cannot integrate from t = %.9g s to %.9g s: the target lies outside the "
                        "integrator's interval", S->failure_from, S->failure_to);
    default:
        return snprintf(text, size, "integration failed near t = %.6g s (status %d)", S->failure_t, code);
    }
}
