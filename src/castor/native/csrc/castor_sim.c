/* One castor over time (castor_sim.h). */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "castor_libm.h"
#include "castor_sim.h"

#define CONTINUATION_TOLERANCE 1e-12   /* relative: new held inputs that continue the old signal */

size_t castor_sim_size(void) { return sizeof(castor_sim); }

/* Gauss-Legendre, 8 nodes on [-1, 1] (castor.spec.inputs) */
static const double GL_NODES[8] = {-0.9602898564975362, -0.7966664774136267, -0.525532409916329,
                                   -0.18343464249564978, 0.18343464249564978, 0.525532409916329,
                                   0.7966664774136267, 0.9602898564975362};
static const double GL_WEIGHTS[8] = {0.10122853629037706, 0.22238103445337443, 0.3137066458778869,
                                     0.36268378337836166, 0.36268378337836166, 0.3137066458778869,
                                     0.22238103445337443, 0.10122853629037706};
#define TRAVEL_PANEL_ANGLE 1.0
#define TRAVEL_MAX_PANELS 100000.0

/* castor.spec.inputs.support_travel: the support point's ground-frame displacement over tau */
static void support_travel(double tau, double psi0, double r0, double rd, double u0, double du, double w0,
                           double dw, double *dx, double *dy)
{
    if (r0 == 0.0 && rd == 0.0) {
        const double c = cos(psi0), s = sin(psi0);
        const double U = (u0 + 0.5 * du * tau) * tau, W = (w0 + 0.5 * dw * tau) * tau;
        *dx = c * U - s * W;
        *dy = s * U + c * W;
        return;
    }
    const double span = (fabs(r0) + fabs(rd) * fabs(tau)) * fabs(tau);
    const int n = (int)fmin(TRAVEL_MAX_PANELS, fmax(1.0, ceil(span / TRAVEL_PANEL_ANGLE)));
    const double h = tau / n;
    double sx = 0.0, sy = 0.0;
    for (int k = 0; k < n; ++k) {
        const double a = k * h;
        for (int i = 0; i < 8; ++i) {
            const double t = a + 0.5 * h * (1.0 + GL_NODES[i]);
            const double psi = psi0 + (r0 + 0.5 * rd * t) * t;
            const double c = cos(psi), s = sin(psi), u = u0 + du * t, w = w0 + dw * t;
            sx += GL_WEIGHTS[i] * (c * u - s * w);
            sy += GL_WEIGHTS[i] * (s * u + c * w);
        }
    }
    *dx = 0.5 * h * sx;
    *dy = 0.5 * h * sy;
}

void castor_sim_inputs_at(const castor_sim *S, double t, castor_inputs *u)
{
    const double *in = S->held, tau = t - S->held_t0;
    const double r0 = in[CASTOR_IN_r_support], rd = in[CASTOR_IN_rd_support];
    const double du = in[CASTOR_IN_ax_support] + r0 * in[CASTOR_IN_vy_support];
    const double dw = in[CASTOR_IN_ay_support] - r0 * in[CASTOR_IN_v];
    double dx, dy;
    castor_inputs_held(in, u);          /* the inputs held constant (generated from the catalogue) */
    castor_inputs_ramp(S->held_rate, tau, u);       /* their ramps (0 unless input derivatives are set) */
    /* the support's motion (the catalogue's inputs of hold "motion") */
    support_travel(tau, in[CASTOR_IN_psi_support], r0, rd, in[CASTOR_IN_v], du, in[CASTOR_IN_vy_support], dw,
                   &dx, &dy);
    u->v = in[CASTOR_IN_v] + du * tau;
    u->v_dot = du;
    u->y_support = in[CASTOR_IN_y_support] + dy;
    u->vy_support = in[CASTOR_IN_vy_support] + dw * tau;
    u->vy_support_dot = dw;
    u->x_support = S->held_x_support + dx;
    u->psi_support = in[CASTOR_IN_psi_support] + (r0 + 0.5 * rd * tau) * tau;
    u->r_support = r0 + rd * tau;
    u->rd_support = rd;
    u->ax_support = du - u->r_support * u->vy_support;    /* the acceleration along the support's axes now */
    u->ay_support = dw + u->r_support * u->v;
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

int castor_sim_set_inputs(castor_sim *S, const double *in, double new_t0)
{
    double rate[CASTOR_N_INPUTS];
    memcpy(rate, S->held_rate, sizeof(rate));
    return castor_sim_set_inputs_ramped(S, in, rate, new_t0);
}

int castor_sim_set_inputs_ramped(castor_sim *S, const double *in, const double *rate, double new_t0)
{
    castor_inputs u_old, u_new, u_continued, u_fresh;
    castor_sim_inputs_at(S, S->t, &u_old);
    castor_sim_inputs_at(S, new_t0, &u_continued);
    double s[CASTOR_MAX_STATE], impulse[2], held_t0 = S->held_t0, held[CASTOR_N_INPUTS], held_x_support = S->held_x_support;
    double held_rate[CASTOR_N_INPUTS];
    memcpy(held, S->held, sizeof(held));
    memcpy(held_rate, S->held_rate, sizeof(held_rate));
    S->held_t0 = new_t0;             /* the support point's x carries on (it is not an input) */
    S->held_x_support = u_continued.x_support;
    memcpy(S->held, in, sizeof(S->held));
    memcpy(S->held_rate, rate, sizeof(S->held_rate));
    castor_sim_inputs_at(S, new_t0, &u_fresh);
    /* the new held inputs continue the old ones when the instantaneous inputs they give at the switch
     * equal the old ones' there (PiecewiseInputs.continues): the right-hand side stays continuous and
     * the integrator goes on; with other rates its right-hand side bends there, so it restarts */
    if (castor_inputs_continue(&u_continued, &u_fresh, CONTINUATION_TOLERANCE)) {
        if (memcmp(held_rate, S->held_rate, sizeof(held_rate)) != 0) castor_sim_restart(S, S->t, S->s, S->dop.t_bound);
        return 0;
    }
    castor_sim_inputs_at(S, S->t, &u_new);
    memcpy(s, S->s, sizeof(s));
    if (castor_jump(&S->model, &u_old, &u_new, s, impulse)) {
        S->held_t0 = held_t0;
        S->held_x_support = held_x_support;
        memcpy(S->held, held, sizeof(held));
        memcpy(S->held_rate, held_rate, sizeof(held_rate));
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

int castor_sim_replay(const castor_sim *S, castor_dop853_replayed *r)
{
    return castor_dop853_replay(&S->dop, rhs, (void *)S, r);     /* rhs reads S only */
}

/* steps of the explicit integrator per communication step above which stiff friction is said */
#define FRICTION_STEPS_SAID 100.0

int castor_sim_friction_warning(const castor_sim *S, double step, char *text, size_t size)
{
    /* The friction moment -M_friction tanh(delta_dot / friction_rate) (castor_model.c) has the slope
     * M_friction / friction_rate at delta_dot = 0 (its steepest). Through the steer acceleration per
     * N m of moment about the steer axis, k = 1 / I_steer (castor_rhs with M_steer, which adds to the
     * same generalized force, raised by 1 N m: the accelerations are linear in it), it gives the
     * decaying mode lambda = k M_friction / friction_rate [1/s]; the explicit integrator is stable
     * only with steps h <= DOP_REAL_STABILITY / lambda (castor_dop853_real_stability). */
    const castor_model *m = &S->model;
    double f0[CASTOR_MAX_STATE], f1[CASTOR_MAX_STATE], s1[CASTOR_MAX_STATE], q[CASTOR_NQ], qd0[CASTOR_NQ],
        qd1[CASTOR_NQ];
    castor_inputs u;
    if (size > 0) text[0] = '\0';
    if (m->M_friction == 0.0 || !(step > 0.0)) return 0;
    castor_sim_inputs_at(S, S->t, &u);
    if (castor_rhs(m, &u, S->s, f0)) return 0;
    u.M_steer += 1.0;
    if (castor_rhs(m, &u, S->s, f1)) return 0;
    u.M_steer -= 1.0;
    for (int i = 0; i < m->L.n; ++i) s1[i] = S->s[i] + (f1[i] - f0[i]);    /* the velocities' change per N m */
    if (castor_full_state(m, &u, S->s, q, qd0) || castor_full_state(m, &u, s1, q, qd1)) return 0;
    const double k = qd1[CASTOR_QDELTA] - qd0[CASTOR_QDELTA];           /* rad/s2 per N m: 1 / I_steer */
    const double lambda = fabs(k) * m->M_friction / m->friction_rate;
    const double h = castor_dop853_real_stability() / lambda, steps = step / h;
    if (!(steps > FRICTION_STEPS_SAID)) return 0;
    const double h_wanted = step / FRICTION_STEPS_SAID;
    const double rate = m->M_friction * fabs(k) * h_wanted / castor_dop853_real_stability();
    const double moment = castor_dop853_real_stability() * m->friction_rate / (fabs(k) * h_wanted);
    const castor_variable *rate_var = NULL;
    for (int i = 0; i < CASTOR_N_VARIABLES; ++i)
        if (CASTOR_VARIABLES[i].group == CASTOR_IN_PARAMETERS && CASTOR_VARIABLES[i].index == CASTOR_P_friction_rate)
            rate_var = &CASTOR_VARIABLES[i];
    char raise[96] = "";
    if (rate_var != NULL && rate <= rate_var->high)
        snprintf(raise, sizeof(raise), ", or raise friction_rate to %.3g rad/s or more (a wider regularization)",
                 rate);
    return snprintf(text, size, "M_friction = %g N m over friction_rate = %g rad/s makes the steer stiff: on the "
                    "steer inertia (%.3g kg m2 here) its slope is a mode decaying at %.3g 1/s, which the explicit "
                    "integrator steps stably only below %.3g s: %.0f integrator steps per %g s, %.0f times the %g "
                    "above which this is said (an FMU's communication step may take at most %.0f, then it is "
                    "discarded). Lower "
                    "M_friction to %.3g N m or less%s",
                    m->M_friction, m->friction_rate, 1.0 / fabs(k), lambda, h, steps, step, steps / FRICTION_STEPS_SAID,
                    FRICTION_STEPS_SAID, CASTOR_MAX_STEPS_PER_DO_STEP, moment, raise) > 0;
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
