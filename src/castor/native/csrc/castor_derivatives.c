/* Derivatives of the castor component (castor_component.h, "Derivatives"): directional derivatives of
 * the outputs with respect to the inputs, and the outputs' time derivatives at the current time.
 *
 * Both are central differences of the component's own functions, in C, with one step rule:
 *
 *   along a direction d from the point x, the step is h = EPS3 min over d_i != 0 of max(1, |x_i|) / |d_i|,
 *   EPS3 = DBL_EPSILON^(1/3) (6.06e-6): no component moves by more than EPS3 of its size (or of its unit);
 *   J d = (f(x + h d) - f(x - h d)) / (2 h), two evaluations of the model per direction whatever the
 *   number of knowns and unknowns;
 *   the error is (h^2 / 6) |f'''[d, d, d]| (truncation) + ~ DBL_EPSILON |f| / h (rounding), both of order
 *   EPS3^2 = 3.7e-11 relative to the output's scale |f| per unit change of x (docs/fmu_interface.md,
 *   "Directional derivatives"). Where x + h d or x - h d leaves an input's range (v at 0), the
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
 * (castor_initial_state), and so is the derivative. The impulses J_A_x, J_A_y belong to the last
 * step's jumps, which setting an input does not change: their derivative is 0.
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

/* ------------------------------------------------------------------ outputs with respect to inputs */

/* the outputs as a function of the inputs at the current instant */
typedef struct {
    const castor_component *c;
    int initial;                        /* 1: initialization mode: the initial state of the inputs */
    castor_inputs u0;                   /* the inputs in effect now */
    double x[CASTOR_N_INPUTS];          /* the held inputs in effect now */
    castor_sim probe;                   /* the sim with the perturbed inputs held from now on */
} input_map;

static void input_map_init(input_map *f, const castor_component *c, int initial)
{
    const castor_sim *S = &c->sim;
    f->c = c;
    f->initial = initial;
    castor_sim_inputs_at(S, S->t, &f->u0);
    if (initial) memcpy(f->x, c->in, sizeof(f->x));
    else castor_inputs_continued(&f->u0, f->x);
    f->probe = *S;
    f->probe.held_t0 = S->t;                    /* as castor_sim_set_inputs re-bases them */
    f->probe.held_x_support = f->u0.x_support;
}

/* out = the outputs after the inputs x + h d are set now (0, or 1 when singular) */
static int input_map_eval(input_map *f, double h, const double *d, double *out)
{
    const castor_sim *S = &f->c->sim;
    castor_inputs u;
    double s[CASTOR_MAX_STATE], impulse[2];
    for (int i = 0; i < CASTOR_N_INPUTS; ++i) f->probe.held[i] = f->x[i] + h * d[i];
    castor_sim_inputs_at(&f->probe, S->t, &u);
    if (f->initial) {
        if (castor_initial_state(&S->model, f->c->par, &u, s)) return 1;
    } else {
        memcpy(s, S->s, sizeof(s));
        if (castor_jump(&S->model, &f->u0, &u, s, impulse)) return 1;
    }
    return castor_outputs(&S->model, &u, s, out, NULL);
}

/* 1 when x + k h d is inside every input's range for each k of ks[n_k] */
static int inside(const input_map *f, double h, const double *d, const double *ks, int n_k)
{
    for (int i = 0; i < CASTOR_N_INPUTS; ++i) {
        if (d[i] == 0.0) continue;
        const castor_variable *v = input_variable(i);
        for (int k = 0; k < n_k; ++k)
            if (!castor_value_in_range(v, f->x[i] + ks[k] * h * d[i])) return 0;
    }
    return 1;
}

int castor_directional_derivative(castor_component *c, const unsigned *unknown, size_t n_unknown,
                                  const unsigned *known, size_t n_known, const double *seed, double *sensitivity)
{
    double d[CASTOR_N_INPUTS] = {0.0}, plus[CASTOR_N_OUTPUTS], minus[CASTOR_N_OUTPUTS], J[CASTOR_N_OUTPUTS];
    if (castor_call_allowed(c, CASTOR_CALL_DERIVATIVE)) return CASTOR_STATUS_ERROR;
    if ((n_unknown > 0 && (unknown == NULL || sensitivity == NULL)) || (n_known > 0 && (known == NULL || seed == NULL))) {
        castor_log(c, CASTOR_STATUS_ERROR, "NULL value reference, seed or sensitivity array (%lu unknowns, %lu knowns)",
                   (unsigned long)n_unknown, (unsigned long)n_known);
        return CASTOR_STATUS_ERROR;
    }
    for (size_t k = 0; k < n_unknown; ++k) {
        const castor_variable *v = real_variable(c, unknown[k], "unknown");
        if (v == NULL) return CASTOR_STATUS_ERROR;
        if (v->causality != CASTOR_OUTPUT) {
            castor_log(c, CASTOR_STATUS_ERROR, "unknown '%s' (valueReference %u) is a%s %s: the unknowns of a "
                       "directional derivative are outputs", v->name, unknown[k],
                       v->causality == CASTOR_INPUT ? "n" : "", CAUSALITY[v->causality]);
            return CASTOR_STATUS_ERROR;
        }
    }
    for (size_t j = 0; j < n_known; ++j) {
        const castor_variable *v = real_variable(c, known[j], "known");
        if (v == NULL) return CASTOR_STATUS_ERROR;
        if (v->causality != CASTOR_INPUT) {
            castor_log(c, CASTOR_STATUS_ERROR, "known '%s' (valueReference %u) is a%s %s: the knowns of a "
                       "directional derivative are inputs", v->name, known[j],
                       v->causality == CASTOR_OUTPUT ? "n" : "", CAUSALITY[v->causality]);
            return CASTOR_STATUS_ERROR;
        }
        if (!isfinite(seed[j])) {
            castor_log(c, CASTOR_STATUS_ERROR, "the seed of known '%s' is %g: allowed a finite number", v->name,
                       seed[j]);
            return CASTOR_STATUS_ERROR;
        }
        d[v->index] += seed[j];        /* a known named twice adds its seeds */
    }
    /* the current state and inputs, as castor_get_real sees them (an input set since the step applied) */
    if (castor_current_outputs(c)) return CASTOR_STATUS_ERROR;
    input_map f;
    input_map_init(&f, c, !c->has_sim);
    const double h = difference_step(f.x, d, CASTOR_N_INPUTS);
    if (h == 0.0) {
        memset(J, 0, sizeof(J));
    } else {
        static const double CENTRAL[] = {-1.0, 1.0}, FORWARD[] = {1.0, 2.0}, BACKWARD[] = {-1.0, -2.0};
        const double *ks = inside(&f, h, d, CENTRAL, 2) ? CENTRAL : inside(&f, h, d, FORWARD, 2) ? FORWARD
                           : inside(&f, h, d, BACKWARD, 2) ? BACKWARD : NULL;
        if (ks == NULL) {
            castor_log(c, CASTOR_STATUS_ERROR, "the inputs cannot move by the difference step %g along this seed "
                       "without leaving their ranges", h);
            return CASTOR_STATUS_ERROR;
        }
        if (input_map_eval(&f, ks[0] * h, d, ks == CENTRAL ? minus : plus)
            || input_map_eval(&f, ks[1] * h, d, ks == CENTRAL ? plus : minus)) {
            castor_log(c, CASTOR_STATUS_ERROR, "the outputs near t = %.9g s are singular for inputs moved by %g "
                       "along the seed", c->sim.t, h);
            return CASTOR_STATUS_ERROR;
        }
        for (int i = 0; i < CASTOR_N_OUTPUTS; ++i) {
            if (ks == CENTRAL) J[i] = (plus[i] - minus[i]) / (2.0 * h);
            else J[i] = ks[0] * (4.0 * plus[i] - minus[i] - 3.0 * c->out[i]) / (2.0 * h);   /* minus: at 2h */
        }
    }
    for (size_t k = 0; k < n_unknown; ++k) {
        const castor_variable *v = &CASTOR_VARIABLES[unknown[k]];
        sensitivity[k] = v->group == CASTOR_IN_OUTPUTS ? J[v->index] : 0.0;   /* the impulses: 0 */
        if (!isfinite(sensitivity[k])) {
            castor_log(c, CASTOR_STATUS_ERROR, "the derivative of '%s' is not finite at t = %.9g s", v->name,
                       c->sim.t);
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
