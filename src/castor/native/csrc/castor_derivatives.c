/* Derivatives of the castor component (castor_component.h, "Derivatives"): directional derivatives of
 * the outputs (and, in Model Exchange, of the state derivatives) with respect to the inputs (and the
 * continuous states), the outputs' time derivatives at the current time, and the inputs' first
 * derivatives that a co-simulation master sets (ramps of the inputs held constant over a step, which
 * castor_sim holds as held_rate).
 *
 * The derivatives are central differences of the component's own functions, in C, with one step rule:
 *
 *   along a direction d from the point x, the step is h = EPS3 min over d_i != 0 of max(1, |x_i|) / |d_i|,
 *   EPS3 = DBL_EPSILON^(1/3) (6.06e-6): no component moves by more than EPS3 of its size (or of its unit);
 *   J d = (f(x + h d) - f(x - h d)) / (2 h), two evaluations of the model per direction whatever the
 *   number of knowns and unknowns;
 *   the error is (h^2 / 6) |D^3 f[d, d, d]| (truncation) + ~ DBL_EPSILON |f| / h (rounding): both of order
 *   EPS3^2 = 3.7e-11 of the output's scale |f| per unit change of x where f varies on the scale of a unit
 *   change, the truncation larger where it varies faster (docs/fmu_interface.md, "Directional
 *   derivatives"). Where x + h d or x - h d leaves an input's range (v at 0), the
 *   one-sided second-order difference (4 f(x + h d) - f(x + 2 h d) - 3 f(x)) / (2 h), or its mirror,
 *   takes its place: two new evaluations and f(x), the current outputs, with twice the error.
 *
 * Where the model is not smooth (the freeplay band's edges, the tyre's saturation, the lift-off switch
 * of contact_ok) a difference that straddles the kink returns the mean of the one-sided slopes.
 *
 * The directional derivative is the one a master measures through set and get (castor_set_real, then
 * castor_get_real): an input set at a communication point applies at once, the velocities take the
 * mass-weighted least change onto the new constraints (castor_jump) and the outputs are those of the
 * new state; so the derivative holds that jump's dependence on the inputs, at the current state and the
 * inputs in effect (the held signal continued to the current time, with any input set since the last
 * step applied). In initialization mode the outputs are those of the initial state of the inputs
 * (castor_initial_state), and so is the derivative. In Model Exchange's continuous-time mode an input
 * is continuous (castor_continuous.c): no jump, and none in the derivative. The impulses J_A_x, J_A_y
 * belong to the last step's jumps, which setting an input does not change: their derivative is 0.
 */
#define CASTOR_COMPONENT_INTERNAL
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "castor_component.h"

#define EPS3 6.0554544523933395e-06      /* DBL_EPSILON^(1/3): the relative step of a central difference */
#define TIME_SCALE 1.0                   /* s: the time step of the output derivatives is at most EPS3 of it */

static const char *const CAUSALITY[] = {"parameter", "calculatedParameter", "input", "output"};

/* the catalogue's entry of input index i */
static const castor_variable *input_variable(int index)
{
    for (int i = 0; i < CASTOR_N_VARIABLES; ++i)
        if (CASTOR_VARIABLES[i].group == CASTOR_IN_INPUTS && CASTOR_VARIABLES[i].index == index)
            return &CASTOR_VARIABLES[i];
    return NULL;
}

/* a Real variable of the catalogue by value reference, else NULL (logged: what = "unknown", "known") */
static const castor_variable *real_variable(castor_component *c, unsigned vr, const char *what)
{
    if (vr >= CASTOR_N_VARIABLES) {
        castor_log(c, CASTOR_STATUS_ERROR, "%s valueReference %u is not a variable of %s (allowed 0 to %d)", what,
                   vr, c->model, CASTOR_N_VARIABLES - 1);
        return NULL;
    }
    const castor_variable *v = &CASTOR_VARIABLES[vr];
    if (v->kind != CASTOR_REAL) {
        castor_log(c, CASTOR_STATUS_ERROR, "%s '%s' (valueReference %u) is not a Real variable: derivatives are "
                   "of Real variables", what, v->name, vr);
        return NULL;
    }
    return v;
}

/* the step h of a central difference along d from x (n components; 0 when d is 0) */
static double difference_step(const double *x, const double *d, int n)
{
    double h = INFINITY;
    for (int i = 0; i < n; ++i)
        if (d[i] != 0.0) h = fmin(h, fmax(1.0, fabs(x[i])) / fabs(d[i]));
    return isfinite(h) ? EPS3 * h : 0.0;
}

/* ------------------------------------------------------------------ outputs and state derivatives */

/* The map (states s, inputs u) -> (outputs, ds/dt) at the current instant. The knowns are the held
 * inputs in effect now and, when declared (Model Exchange's state.<slot>), the integrator state's members
 * by their slots; the unknowns the outputs and the state derivatives der(state.<slot>). */
typedef struct {
    const castor_component *c;
    int initial;                        /* 1: initialization mode: the initial state of the inputs */
    int jump;                           /* 1: an input set now jumps (castor_jump); 0: continuous-time mode */
    int n;                              /* integrator states */
    int slot_of[CASTOR_MAX_STATE];      /* the slot of each (castor_continuous_slots) */
    castor_inputs u0;                   /* the inputs in effect now */
    double x[CASTOR_N_INPUTS + CASTOR_MAX_STATE];   /* the point: the held inputs, then s */
    castor_sim probe;                   /* the sim with the perturbed inputs held from now on */
} point_map;

static void point_map_init(point_map *f, castor_component *c)
{
    const castor_sim *S = &c->sim;
    f->c = c;
    f->initial = !c->has_sim;
    f->jump = c->phase != CASTOR_PHASE_CONTINUOUS_TIME_MODE;     /* as castor_component.c's apply_inputs */
    f->n = c->has_sim ? castor_continuous_slots(c, f->slot_of) : 0;
    castor_sim_inputs_at(S, S->t, &f->u0);
    if (f->initial) memcpy(f->x, c->in, sizeof(double) * CASTOR_N_INPUTS);
    else castor_inputs_continued(&f->u0, f->x);
    memcpy(f->x + CASTOR_N_INPUTS, S->s, sizeof(double) * (size_t)f->n);
    f->probe = *S;
    f->probe.held_t0 = S->t;                    /* as castor_sim_set_inputs re-bases them */
    f->probe.held_x_support = f->u0.x_support;
}

/* out (unless NULL) and sdot (unless NULL) at the point x + h d (0, or 1 when singular) */
static int point_map_eval(point_map *f, double h, const double *d, double *out, double *sdot)
{
    const castor_sim *S = &f->c->sim;
    castor_inputs u;
    double s[CASTOR_MAX_STATE], impulse[2];
    for (int i = 0; i < CASTOR_N_INPUTS; ++i) f->probe.held[i] = f->x[i] + h * d[i];
    for (int j = 0; j < f->n; ++j) s[j] = f->x[CASTOR_N_INPUTS + j] + h * d[CASTOR_N_INPUTS + j];
    castor_sim_inputs_at(&f->probe, S->t, &u);
    if (f->initial) {
        if (castor_initial_state(&S->model, f->c->par, &u, s)) return 1;
    } else if (f->jump && castor_jump(&S->model, &f->u0, &u, s, impulse)) {
        return 1;
    }
    if (out != NULL && castor_outputs(&S->model, &u, s, out, NULL)) return 1;
    return sdot != NULL && castor_rhs(&S->model, &u, s, sdot);
}

/* 1 when the inputs of x + k h d are inside their ranges for each k of ks[n_k] */
static int inside(const point_map *f, double h, const double *d, const double *ks, int n_k)
{
    for (int i = 0; i < CASTOR_N_INPUTS; ++i) {
        if (d[i] == 0.0) continue;
        const castor_variable *v = input_variable(i);
        for (int k = 0; k < n_k; ++k)
            if (!castor_value_in_range(v, f->x[i] + ks[k] * h * d[i])) return 0;
    }
    return 1;
}

/* the slot of state.<slot> or der(state.<slot>) references, else -1 */
static int state_slot(unsigned vr, unsigned first)
{
    return vr >= first && vr < first + CASTOR_N_CONTINUOUS_STATES ? (int)(vr - first) : -1;
}

/* the index j in s of slot k, or -1 for an inactive slot */
static int member_of(const point_map *f, int slot)
{
    for (int j = 0; j < f->n; ++j)
        if (f->slot_of[j] == slot) return j;
    return -1;
}

/* a known (input or declared state) or unknown (output or declared state derivative); 0 when refused (logged) */
static int check_reference(castor_component *c, unsigned vr, int known)
{
    const char *what = known ? "known" : "unknown";
    if (castor_is_state_reference(c, vr)) {
        const int is_state = state_slot(vr, CASTOR_VR_FIRST_STATE) >= 0;
        if (is_state != known) {
            castor_log(c, CASTOR_STATUS_ERROR, "%s valueReference %u is a continuous state's %s: the knowns of a "
                       "directional derivative are inputs and states, the unknowns outputs and state derivatives",
                       what, vr, is_state ? "value" : "derivative");
            return 0;
        }
        if (!c->has_sim) {
            castor_log(c, CASTOR_STATUS_ERROR, "%s valueReference %u is a continuous state's: the states exist once "
                       "initialization ends", what, vr);
            return 0;
        }
        return 1;
    }
    const castor_variable *v = real_variable(c, vr, what);
    if (v == NULL) return 0;
    if (v->causality != (known ? CASTOR_INPUT : CASTOR_OUTPUT)) {
        castor_log(c, CASTOR_STATUS_ERROR, "%s '%s' (valueReference %u) is a%s %s: the %ss of a directional "
                   "derivative are %s", what, v->name, vr,
                   v->causality == CASTOR_INPUT || v->causality == CASTOR_OUTPUT ? "n" : "", CAUSALITY[v->causality],
                   what, known ? "inputs (and the continuous states)" : "outputs (and the state derivatives)");
        return 0;
    }
    return 1;
}

int castor_directional_derivative(castor_component *c, const unsigned *unknown, size_t n_unknown,
                                  const unsigned *known, size_t n_known, const double *seed, double *sensitivity)
{
    double d[CASTOR_N_INPUTS + CASTOR_MAX_STATE] = {0.0}, plus[CASTOR_N_OUTPUTS], minus[CASTOR_N_OUTPUTS],
        J[CASTOR_N_OUTPUTS] = {0.0}, sdot_plus[CASTOR_MAX_STATE], sdot_minus[CASTOR_MAX_STATE],
        Jdot[CASTOR_MAX_STATE] = {0.0}, sdot0[CASTOR_MAX_STATE];
    int want_outputs = 0, want_derivatives = 0;
    if (castor_call_allowed(c, CASTOR_CALL_DERIVATIVE)) return CASTOR_STATUS_ERROR;
    if ((n_unknown > 0 && (unknown == NULL || sensitivity == NULL)) || (n_known > 0 && (known == NULL || seed == NULL))) {
        castor_log(c, CASTOR_STATUS_ERROR, "NULL value reference, seed or sensitivity array (%lu unknowns, %lu knowns)",
                   (unsigned long)n_unknown, (unsigned long)n_known);
        return CASTOR_STATUS_ERROR;
    }
    for (size_t k = 0; k < n_unknown; ++k) {
        if (!check_reference(c, unknown[k], 0)) return CASTOR_STATUS_ERROR;
        if (castor_is_state_reference(c, unknown[k])) want_derivatives = 1;
        else want_outputs |= CASTOR_VARIABLES[unknown[k]].group == CASTOR_IN_OUTPUTS;
    }
    for (size_t j = 0; j < n_known; ++j) {
        if (!check_reference(c, known[j], 1)) return CASTOR_STATUS_ERROR;
        if (!isfinite(seed[j])) {
            castor_log(c, CASTOR_STATUS_ERROR, "the seed of known valueReference %u%s%s%s is %g: allowed a finite "
                       "number", known[j], known[j] < CASTOR_N_VARIABLES ? " ('" : "",
                       known[j] < CASTOR_N_VARIABLES ? CASTOR_VARIABLES[known[j]].name : "",
                       known[j] < CASTOR_N_VARIABLES ? "')" : "", seed[j]);
            return CASTOR_STATUS_ERROR;
        }
    }
    /* the current state and inputs, as castor_get_real sees them (an input set since the step applied) */
    if (castor_current_outputs(c)) return CASTOR_STATUS_ERROR;
    point_map f;
    point_map_init(&f, c);
    for (size_t j = 0; j < n_known; ++j) {      /* a known named twice adds its seeds; an inactive slot none */
        if (castor_is_state_reference(c, known[j])) {
            const int member = member_of(&f, state_slot(known[j], CASTOR_VR_FIRST_STATE));
            if (member >= 0) d[CASTOR_N_INPUTS + member] += seed[j];
        } else {
            d[CASTOR_VARIABLES[known[j]].index] += seed[j];
        }
    }
    const double h = difference_step(f.x, d, CASTOR_N_INPUTS + f.n);
    if (h != 0.0 && (want_outputs || want_derivatives)) {
        static const double CENTRAL[] = {-1.0, 1.0}, FORWARD[] = {1.0, 2.0}, BACKWARD[] = {-1.0, -2.0};
        const double *ks = inside(&f, h, d, CENTRAL, 2) ? CENTRAL : inside(&f, h, d, FORWARD, 2) ? FORWARD
                           : inside(&f, h, d, BACKWARD, 2) ? BACKWARD : NULL;
        if (ks == NULL) {
            castor_log(c, CASTOR_STATUS_ERROR, "the inputs cannot move by the difference step %g along this seed "
                       "without leaving their ranges", h);
            return CASTOR_STATUS_ERROR;
        }
        double *o1 = want_outputs ? (ks == CENTRAL ? minus : plus) : NULL, *o2 = want_outputs ? (ks == CENTRAL ? plus : minus) : NULL;
        double *r1 = want_derivatives ? (ks == CENTRAL ? sdot_minus : sdot_plus) : NULL,
               *r2 = want_derivatives ? (ks == CENTRAL ? sdot_plus : sdot_minus) : NULL;
        if (point_map_eval(&f, ks[0] * h, d, o1, r1) || point_map_eval(&f, ks[1] * h, d, o2, r2)
            || (ks != CENTRAL && want_derivatives && point_map_eval(&f, 0.0, d, NULL, sdot0))) {
            castor_log(c, CASTOR_STATUS_ERROR, "the model near t = %.9g s is singular for knowns moved by %g along "
                       "the seed", c->sim.t, h);
            return CASTOR_STATUS_ERROR;
        }
        /* central: (f(h) - f(-h)) / 2h; one-sided (minus holds f(2h) or f(-2h)): +-(4 f(+-h) - f(+-2h) - 3 f(0)) / 2h */
        for (int i = 0; want_outputs && i < CASTOR_N_OUTPUTS; ++i)
            J[i] = ks == CENTRAL ? (plus[i] - minus[i]) / (2.0 * h)
                                 : ks[0] * (4.0 * plus[i] - minus[i] - 3.0 * c->out[i]) / (2.0 * h);
        for (int j = 0; want_derivatives && j < f.n; ++j)
            Jdot[j] = ks == CENTRAL ? (sdot_plus[j] - sdot_minus[j]) / (2.0 * h)
                                    : ks[0] * (4.0 * sdot_plus[j] - sdot_minus[j] - 3.0 * sdot0[j]) / (2.0 * h);
    }
    for (size_t k = 0; k < n_unknown; ++k) {
        if (castor_is_state_reference(c, unknown[k])) {
            const int member = member_of(&f, state_slot(unknown[k], CASTOR_VR_FIRST_DERIVATIVE));
            sensitivity[k] = member >= 0 ? Jdot[member] : 0.0;       /* an inactive slot's derivative is 0 */
        } else {
            const castor_variable *v = &CASTOR_VARIABLES[unknown[k]];
            sensitivity[k] = v->group == CASTOR_IN_OUTPUTS ? J[v->index] : 0.0;   /* the impulses: 0 */
        }
        if (!isfinite(sensitivity[k])) {
            castor_log(c, CASTOR_STATUS_ERROR, "the derivative of unknown valueReference %u is not finite at "
                       "t = %.9g s", unknown[k], c->sim.t);
            return CASTOR_STATUS_ERROR;
        }
    }
    return CASTOR_STATUS_OK;
}

/* ------------------------------------------------------------------ the outputs' time derivatives */

int castor_get_output_derivatives(castor_component *c, const unsigned *vr, size_t n, const int *order,
                                  double *value)
{
    const castor_sim *S = &c->sim;
    double plus[CASTOR_N_OUTPUTS], minus[CASTOR_N_OUTPUTS], sdot[CASTOR_MAX_STATE], s[CASTOR_MAX_STATE];
    if (castor_call_allowed(c, CASTOR_CALL_DERIVATIVE)) return CASTOR_STATUS_ERROR;
    if (n > 0 && (vr == NULL || order == NULL || value == NULL)) {
        castor_log(c, CASTOR_STATUS_ERROR, "NULL value reference, order or value array for %lu values",
                   (unsigned long)n);
        return CASTOR_STATUS_ERROR;
    }
    for (size_t k = 0; k < n; ++k) {
        const castor_variable *v = real_variable(c, vr[k], "output");
        if (v == NULL) return CASTOR_STATUS_ERROR;
        if (v->group != CASTOR_IN_OUTPUTS) {
            castor_log(c, CASTOR_STATUS_ERROR, "'%s' (valueReference %u) is %s: output derivatives are of the "
                       "continuous outputs", v->name, vr[k], v->group == CASTOR_IN_IMPULSES
                       ? "the impulse of a step's input jumps, not a continuous output" : "not an output");
            return CASTOR_STATUS_ERROR;
        }
        if (order[k] != 1) {
            castor_log(c, CASTOR_STATUS_ERROR, "order %d of output '%s' is not provided: allowed 1 (%s's "
                       "maxOutputDerivativeOrder)", order[k], v->name, c->model);
            return CASTOR_STATUS_ERROR;
        }
    }
    if (n == 0) return CASTOR_STATUS_OK;
    if (castor_current_outputs(c)) return CASTOR_STATUS_ERROR;
    /* d/dt out(s(t), u(t)) as a central difference in time along the tangent (s + tau sdot, u(t + tau)):
     * the states' second-order term, alike on both sides, cancels */
    castor_inputs u;
    const int n_s = S->model.L.n;
    castor_sim_inputs_at(S, S->t, &u);
    if (castor_rhs(&S->model, &u, S->s, sdot)) {
        castor_log(c, CASTOR_STATUS_ERROR, "the state derivatives at t = %.9g s are singular", S->t);
        return CASTOR_STATUS_ERROR;
    }
    double tau = difference_step(S->s, sdot, n_s);
    if (tau == 0.0 || tau > EPS3 * TIME_SCALE) tau = EPS3 * TIME_SCALE;     /* at rest: the inputs' course */
    for (int side = -1; side <= 1; side += 2) {
        for (int i = 0; i < n_s; ++i) s[i] = S->s[i] + side * tau * sdot[i];
        castor_sim_inputs_at(S, S->t + side * tau, &u);
        if (castor_outputs(&S->model, &u, s, side < 0 ? minus : plus, NULL)) {
            castor_log(c, CASTOR_STATUS_ERROR, "the outputs near t = %.9g s are singular", S->t);
            return CASTOR_STATUS_ERROR;
        }
    }
    for (size_t k = 0; k < n; ++k) {
        const castor_variable *v = &CASTOR_VARIABLES[vr[k]];
        value[k] = (plus[v->index] - minus[v->index]) / (2.0 * tau);
        if (!isfinite(value[k])) {
            castor_log(c, CASTOR_STATUS_ERROR, "the time derivative of '%s' is not finite at t = %.9g s", v->name,
                       S->t);
            return CASTOR_STATUS_ERROR;
        }
    }
    return CASTOR_STATUS_OK;
}

/* ------------------------------------------------------------------ the inputs' derivatives */

/* "F_load, M_steer, delta_command": the inputs held constant over a step, which alone take derivatives */
static const char *rampable_text(char *text, size_t size)
{
    static const int is_motion[CASTOR_N_INPUTS] = CASTOR_INPUT_IS_MOTION;
    size_t used = 0;
    text[0] = '\0';
    for (int i = 0; i < CASTOR_N_INPUTS && used < size; ++i)
        if (!is_motion[i])
            used += (size_t)snprintf(text + used, size - used, "%s%s", used ? ", " : "", input_variable(i)->name);
    return text;
}

int castor_set_input_derivatives(castor_component *c, const unsigned *vr, size_t n, const int *order,
                                 const double *value)
{
    static const int is_motion[CASTOR_N_INPUTS] = CASTOR_INPUT_IS_MOTION;
    char names[256];
    double held[CASTOR_N_INPUTS];
    if (castor_call_allowed(c, CASTOR_CALL_SET)) return CASTOR_STATUS_ERROR;
    if (c->interface == CASTOR_INTERFACE_MODEL_EXCHANGE) {
        castor_log(c, CASTOR_STATUS_ERROR, "input derivatives are co-simulation's: in Model Exchange the host "
                   "sets the inputs at every instant");
        return CASTOR_STATUS_ERROR;
    }
    if (n > 0 && (vr == NULL || order == NULL || value == NULL)) {
        castor_log(c, CASTOR_STATUS_ERROR, "NULL value reference, order or value array for %lu values",
                   (unsigned long)n);
        return CASTOR_STATUS_ERROR;
    }
    for (size_t k = 0; k < n; ++k) {       /* all checked before any is set (a refused call changes nothing) */
        const castor_variable *v = real_variable(c, vr[k], "input");
        if (v == NULL) return CASTOR_STATUS_ERROR;
        if (v->causality != CASTOR_INPUT) {
            castor_log(c, CASTOR_STATUS_ERROR, "'%s' (valueReference %u) is a%s %s: derivatives are set for inputs",
                       v->name, vr[k], v->causality == CASTOR_OUTPUT ? "n" : "", CAUSALITY[v->causality]);
            return CASTOR_STATUS_ERROR;
        }
        if (is_motion[v->index]) {
            castor_log(c, CASTOR_STATUS_ERROR, "input '%s' is part of the support's planar motion, which its own "
                       "inputs continue over a step (the rates r_support, rd_support, ax_support, ay_support; "
                       "docs/fmu_interface.md, Communication steps): derivatives are taken by the inputs held "
                       "constant (%s)", v->name, rampable_text(names, sizeof(names)));
            return CASTOR_STATUS_ERROR;
        }
        if (order[k] != 1) {
            castor_log(c, CASTOR_STATUS_ERROR, "order %d of input '%s' is not provided: allowed 1 (the input "
                       "then changes linearly over the step)", order[k], v->name);
            return CASTOR_STATUS_ERROR;
        }
        if (!isfinite(value[k])) {
            castor_log(c, CASTOR_STATUS_ERROR, "the derivative of input '%s' is %g: allowed a finite rate [%s/s]",
                       v->name, value[k], v->unit);
            return CASTOR_STATUS_ERROR;
        }
    }
    if (c->has_sim) {         /* the held values here, from which an input not set since the step ramps on */
        castor_inputs u;
        castor_sim_inputs_at(&c->sim, c->sim.t, &u);
        castor_inputs_continued(&u, held);
        for (size_t k = 0; k < n; ++k) {
            const castor_variable *v = &CASTOR_VARIABLES[vr[k]];
            if (!c->inputs_set[v->index] && !castor_value_in_range(v, held[v->index])) {
                castor_log(c, CASTOR_STATUS_ERROR, "the ramp held since t = %.9g s reaches %s = %g at t = %.9g s, "
                           "outside its range (allowed %s): set %s anew", c->sim.held_t0, v->name, held[v->index],
                           c->sim.t, v->allowed, v->name);
                return CASTOR_STATUS_ERROR;
            }
        }
    }
    for (size_t k = 0; k < n; ++k) {
        const int i = CASTOR_VARIABLES[vr[k]].index;
        if (c->has_sim) {
            if (!c->inputs_set[i]) c->in[i] = held[i];
            c->inputs_set[i] = 1;
        }
        c->rate[i] = value[k];
    }
    if (n > 0) c->out_valid = 0;
    return CASTOR_STATUS_OK;
}
