/* The co-simulation component (castor_component.h). */
#define CASTOR_COMPONENT_INTERNAL
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "castor_libm.h"
#include "castor_component.h"
#include "castor_rules.h"

static const char *const PHASE_NAMES[] = {"instantiated", "initialization mode", "stepping", "step failed",
                                          "terminated", "error", "event mode", "continuous-time mode"};
#define N_PHASES ((int)(sizeof(PHASE_NAMES) / sizeof(PHASE_NAMES[0])))
static const char *const CAUSALITY_NAMES[] = {"parameter", "calculatedParameter", "input", "output"};
static const char *const KIND_NAMES[] = {"Real", "Integer", "Boolean"};

/* ------------------------------------------------------------------ the life cycle */

/* Each call's allowed phases, one bit per phase (the Modelica Reference-FMUs' masks): the one
 * table of the life cycle. A glue adds its standard's own rules (handles, NULL arguments) only. */
#define IN(phase) (1u << CASTOR_PHASE_##phase)
#define ANY_PHASE (IN(INSTANTIATED) | IN(INITIALIZATION) | IN(STEPPING) | IN(STEP_FAILED) | IN(TERMINATED) | IN(ERROR) \
                   | IN(EVENT_MODE) | IN(CONTINUOUS_TIME_MODE))
#define INITIALIZED (IN(EVENT_MODE) | IN(CONTINUOUS_TIME_MODE))     /* Model Exchange's phases */
static const struct {
    const char *what;           /* the call in the component's words */
    unsigned allowed;           /* IN(phase) | ... */
} CALLS[CASTOR_N_CALLS] = {
    [CASTOR_CALL_RESET] = {"a reset", ANY_PHASE},
    [CASTOR_CALL_SETUP] = {"setting up the experiment", IN(INSTANTIATED)},
    [CASTOR_CALL_ENTER_INITIALIZATION] = {"entering initialization", IN(INSTANTIATED)},
    [CASTOR_CALL_EXIT_INITIALIZATION] = {"ending initialization", IN(INITIALIZATION)},
    [CASTOR_CALL_SET] = {"setting values", IN(INSTANTIATED) | IN(INITIALIZATION) | IN(STEPPING) | IN(STEP_FAILED)
                         | INITIALIZED},
    [CASTOR_CALL_SET_PARAMETER] = {"setting a parameter", IN(INSTANTIATED) | IN(INITIALIZATION)},
    [CASTOR_CALL_GET] = {"getting values", ANY_PHASE},
    [CASTOR_CALL_STEP] = {"a step", IN(STEPPING)},
    [CASTOR_CALL_TERMINATE] = {"terminating", IN(STEPPING) | IN(STEP_FAILED) | INITIALIZED},
    [CASTOR_CALL_SAVE] = {"saving the state", ANY_PHASE},
    [CASTOR_CALL_RESTORE] = {"restoring a state", ANY_PHASE},
    [CASTOR_CALL_DERIVATIVE] = {"a derivative", IN(INITIALIZATION) | IN(STEPPING) | IN(TERMINATED)
                                | IN(EVENT_MODE) | IN(CONTINUOUS_TIME_MODE)},
    /* the continuous-time API (castor_continuous.c); an instance of Model Exchange never steps */
    [CASTOR_CALL_SET_INTERFACE] = {"choosing the interface", IN(INSTANTIATED)},
    [CASTOR_CALL_SET_TIME] = {"setting the time", INITIALIZED},
    [CASTOR_CALL_SET_STATES] = {"setting the continuous states", IN(CONTINUOUS_TIME_MODE)},
    [CASTOR_CALL_GET_STATES] = {"getting the continuous states", INITIALIZED | IN(TERMINATED)},
    [CASTOR_CALL_GET_DERIVATIVES] = {"getting the derivatives", INITIALIZED | IN(TERMINATED)},
    [CASTOR_CALL_GET_EVENT_INDICATORS] = {"getting the event indicators", INITIALIZED | IN(TERMINATED)},
    [CASTOR_CALL_GET_NOMINALS] = {"getting the states' nominal values", ANY_PHASE},
    [CASTOR_CALL_ENTER_EVENT_MODE] = {"entering event mode", INITIALIZED},
    [CASTOR_CALL_NEW_DISCRETE_STATES] = {"the event iteration", IN(EVENT_MODE)},
    [CASTOR_CALL_ENTER_CONTINUOUS_TIME_MODE] = {"entering continuous-time mode", IN(EVENT_MODE)},
    [CASTOR_CALL_COMPLETED_INTEGRATOR_STEP] = {"completing an integrator step", IN(CONTINUOUS_TIME_MODE)},
};

/* the phases of a mask as words: "instantiated, initialization mode" */
static const char *phases_text(unsigned mask, char *text, size_t size)
{
    size_t used = 0;
    text[0] = '\0';
    for (int phase = 0; phase < N_PHASES; ++phase)
        if ((mask & (1u << phase)) && used < size)
            used += (size_t)snprintf(text + used, size - used, "%s%s", used ? ", " : "", PHASE_NAMES[phase]);
    return text;
}

/* the phases an instance of its interface passes through (a message names only those) */
static unsigned interface_phases(const castor_component *c)
{
    return c->interface == CASTOR_INTERFACE_MODEL_EXCHANGE ? ANY_PHASE & ~(IN(STEPPING) | IN(STEP_FAILED))
                                                          : ANY_PHASE & ~INITIALIZED;
}

int castor_call_allowed(castor_component *c, int call)
{
    char allowed[256];
    if (CALLS[call].allowed & (1u << c->phase)) return CASTOR_STATUS_OK;
    const unsigned mine = CALLS[call].allowed & interface_phases(c);
    if (mine == 0)       /* the other interface's call */
        castor_log(c, CASTOR_STATUS_ERROR, "%s is illegal in an instance of %s (%s's, allowed in: %s)",
                   CALLS[call].what, c->interface == CASTOR_INTERFACE_MODEL_EXCHANGE ? "Model Exchange" : "co-simulation",
                   c->interface == CASTOR_INTERFACE_MODEL_EXCHANGE ? "co-simulation" : "Model Exchange",
                   phases_text(CALLS[call].allowed, allowed, sizeof(allowed)));
    else
        castor_log(c, CASTOR_STATUS_ERROR, "%s is illegal in state '%s' (allowed in: %s)", CALLS[call].what,
                   PHASE_NAMES[c->phase], phases_text(mine, allowed, sizeof(allowed)));
    return CASTOR_STATUS_ERROR;
}

/* ------------------------------------------------------------------ messages */

static const char *category_of(int status)
{
    switch (status) {
    case CASTOR_STATUS_WARNING: return "logStatusWarning";
    case CASTOR_STATUS_DISCARD: return "logStatusDiscard";
    case CASTOR_STATUS_ERROR: return "logStatusError";
    case CASTOR_STATUS_FATAL: return "logStatusFatal";
    default: return "logAll";
    }
}

void castor_log(castor_component *c, int status, const char *format, ...)
{
    char message[CASTOR_MESSAGE_SIZE];
    va_list args;
    if (c->logger == NULL || (status == CASTOR_STATUS_OK && !c->debug_logging)) return;
    va_start(args, format);
    vsnprintf(message, sizeof(message), format, args);
    va_end(args);
    c->logger(c->env, status, category_of(status), message);
}

/* x as Python's repr writes a float: the shortest digits that read back to x, in fixed notation for
 * exponents -4 to 15 (with ".0" when whole), else scientific */
static const char *repr(double x, char *text, size_t size)
{
    char sci[40];
    int digits = 1;
    if (isnan(x)) return "nan";
    if (isinf(x)) return x > 0 ? "inf" : "-inf";
    for (; digits < 17; ++digits) {
        snprintf(sci, sizeof(sci), "%.*e", digits - 1, x);
        if (strtod(sci, NULL) == x) break;
    }
    snprintf(sci, sizeof(sci), "%.*e", digits - 1, x);
    const int exponent = atoi(strchr(sci, 'e') + 1);
    if (exponent < -4 || exponent >= 16) {
        snprintf(text, size, "%s", sci);
        return text;
    }
    const int decimals = digits - 1 - exponent > 0 ? digits - 1 - exponent : 0;
    snprintf(text, size, "%.*f", decimals, x);
    if (!strchr(text, '.') && strlen(text) + 3 <= size) strcat(text, ".0");
    return text;
}

int castor_value_in_range(const castor_variable *v, double x)
{
    if (!isfinite(x)) return 0;
    if (v->n_choices > 0) return x >= 0.0 && x < v->n_choices && x == floor(x);   /* whatever the range */
    if (v->has_low && x < v->low) return 0;
    if (v->has_high && x > v->high) return 0;
    if (v->kind == CASTOR_INTEGER && x != floor(x)) return 0;
    if (v->kind == CASTOR_BOOLEAN && x != 0.0 && x != 1.0) return 0;
    return 1;
}

static const castor_variable *parameter(int index)
{
    for (int i = 0; i < CASTOR_N_VARIABLES; ++i)
        if (CASTOR_VARIABLES[i].group == CASTOR_IN_PARAMETERS && CASTOR_VARIABLES[i].index == index)
            return &CASTOR_VARIABLES[i];
    return NULL;
}

/* the value as set: a Boolean's 0 or 1 as false or true, an Integer's whole value without decimals, any
 * other number (a crafted record's tyre = 0.5, a Boolean's 2) as Python's repr writes it */
static const char *value_text(const castor_variable *v, double x, char *text, size_t size)
{
    if (v->kind == CASTOR_BOOLEAN && (x == 0.0 || x == 1.0)) return x != 0.0 ? "true" : "false";
    if (v->kind == CASTOR_INTEGER && isfinite(x) && fabs(x) < 1e15 && x == floor(x)) {
        snprintf(text, size, "%.0f", x);
        return text;
    }
    return repr(x, text, size);
}

/* ------------------------------------------------------------------ parameters */

int castor_check_parameters(const double *par, const unsigned char *changed, int check_combinations, char *why,
                            size_t size)
{
    char a[64];
    for (int i = 0; i < CASTOR_N_PARAMETERS; ++i) {
        const castor_variable *v = parameter(i);
        if (!castor_value_in_range(v, par[i])) {
            snprintf(why, size, "parameter '%s' = %s is invalid: allowed %s", v->name,
                     value_text(v, par[i], a, sizeof(a)), v->allowed);
            return CASTOR_STATUS_ERROR;
        }
    }
    if (!check_combinations) return CASTOR_STATUS_OK;
    /* the combinations: castor.spec.rules, generated into castor_rules.c (castor.Parameters checks the same
     * table); the parameter named is one the master set to another value than its default */
    for (int r = 0; r < CASTOR_N_RULES; ++r)
        if (castor_rule_broken(r, par)) {
            char allowed[CASTOR_MESSAGE_SIZE];
            const int blamed = castor_rule_blamed(r, par, changed);
            const castor_variable *v = parameter(blamed);
            castor_rule_allowed(r, par, blamed, allowed, sizeof(allowed));
            snprintf(why, size, "parameter '%s' = %s is invalid: allowed %s", v->name,
                     value_text(v, par[blamed], a, sizeof(a)), allowed);
            return CASTOR_STATUS_ERROR;
        }
    return CASTOR_STATUS_OK;
}

/* principal inertias that no rigid body has: accepted (the mass matrix stays positive definite), said
 * (castor.spec.rules.WARNINGS) */
static void warn_inertias(castor_component *c)
{
    char text[CASTOR_MESSAGE_SIZE];
    for (int r = 0; r < CASTOR_N_WARNINGS; ++r)
        if (castor_warning_raised(r, c->par)) {
            castor_warning_text(r, c->par, text, sizeof(text));
            castor_log(c, CASTOR_STATUS_WARNING, "%s", text);
        }
}

/* ------------------------------------------------------------------ life cycle */

/* back to the catalogue's start values, keeping the instance's logger and name */
static void clear(castor_component *c)
{
    castor_logger logger = c->logger;
    void *env = c->env;
    const int debug = c->debug_logging, interface = c->interface, declares_states = c->declares_states;
    char model[sizeof(c->model)];
    memcpy(model, c->model, sizeof(model));
    memset(c, 0, sizeof(*c));
    c->logger = logger;
    c->env = env;
    c->debug_logging = debug;
    c->interface = interface;
    c->declares_states = declares_states;
    memcpy(c->model, model, sizeof(model));
    for (int i = 0; i < CASTOR_N_VARIABLES; ++i) {
        const castor_variable *v = &CASTOR_VARIABLES[i];
        if (v->group == CASTOR_IN_PARAMETERS) c->par[v->index] = v->start;
        if (v->group == CASTOR_IN_INPUTS) c->in[v->index] = v->start;
    }
    c->phase = CASTOR_PHASE_INSTANTIATED;
}

int castor_component_reset(castor_component *c)
{
    if (castor_call_allowed(c, CASTOR_CALL_RESET)) return CASTOR_STATUS_ERROR;
    clear(c);
    return CASTOR_STATUS_OK;
}

castor_component *castor_component_new(const char *model, castor_logger logger, void *env)
{
    castor_component *c = (castor_component *)calloc(1, sizeof(castor_component));
    if (c == NULL) return NULL;
    c->logger = logger;
    c->env = env;
    snprintf(c->model, sizeof(c->model), "%s", model != NULL && model[0] != '\0' ? model : "this model");
    clear(c);
    return c;
}

void castor_component_free(castor_component *c) { free(c); }

void castor_component_set_debug_logging(castor_component *c, int on) { c->debug_logging = on != 0; }

int castor_phase(const castor_component *c) { return c->phase; }

double castor_last_successful_time(const castor_component *c)
{
    return c->has_sim ? c->sim.t : c->start_time;
}

unsigned castor_abi_version(void) { return CASTOR_ABI_VERSION; }

/* the start time (the model starts there); a stop time, which no step may pass (castor_do_step); a
 * tolerance, which becomes the parameter rtol (its range; a value of rtol set afterwards replaces it).
 * Everything is checked before anything changes. */
int castor_setup_experiment(castor_component *c, const castor_experiment *e)
{
    char a[40], b[40];
    const castor_variable *rtol = parameter(CASTOR_P_rtol);
    if (castor_call_allowed(c, CASTOR_CALL_SETUP)) return CASTOR_STATUS_ERROR;
    if (e == NULL) {
        castor_log(c, CASTOR_STATUS_ERROR, "no experiment given (NULL)");
        return CASTOR_STATUS_ERROR;
    }
    if (!isfinite(e->start_time)) {
        castor_log(c, CASTOR_STATUS_ERROR, "start time = %s s is invalid: allowed a finite time",
                   repr(e->start_time, a, sizeof(a)));
        return CASTOR_STATUS_ERROR;
    }
    if (e->has_stop_time && !(e->stop_time >= e->start_time)) {
        castor_log(c, CASTOR_STATUS_ERROR, "stop time = %s s is invalid: allowed a time at or after the start "
                   "time %s s", repr(e->stop_time, a, sizeof(a)), repr(e->start_time, b, sizeof(b)));
        return CASTOR_STATUS_ERROR;
    }
    if (e->has_tolerance && !castor_value_in_range(rtol, e->tolerance)) {
        castor_log(c, CASTOR_STATUS_ERROR, "tolerance = %s is invalid: allowed %g <= tolerance <= %g (it sets the "
                   "integrator's relative tolerance, the parameter rtol, whose range this is)",
                   repr(e->tolerance, a, sizeof(a)), rtol->low, rtol->high);
        return CASTOR_STATUS_ERROR;
    }
    c->start_time = e->start_time;
    c->experiment = *e;
    if (e->has_tolerance) {
        c->par[CASTOR_P_rtol] = e->tolerance;
        c->changed[CASTOR_P_rtol] = 1;
    }
    c->out_valid = 0;
    return CASTOR_STATUS_OK;
}

int castor_enter_initialization_mode(castor_component *c)
{
    if (castor_call_allowed(c, CASTOR_CALL_ENTER_INITIALIZATION)) return CASTOR_STATUS_ERROR;
    c->phase = CASTOR_PHASE_INITIALIZATION;
    return CASTOR_STATUS_OK;
}

/* the sim at the start of these settings (validated); CASTOR_STATUS_ERROR with the reason logged */
static int start_sim(castor_component *c, const char *what)
{
    char why[CASTOR_MESSAGE_SIZE];
    if (castor_check_parameters(c->par, c->changed, 1, why, sizeof(why))) {
        castor_log(c, CASTOR_STATUS_ERROR, "%s%s", what, why);
        return CASTOR_STATUS_ERROR;
    }
    if (castor_sim_start(&c->sim, c->par, c->in, c->start_time, c->start_time, INFINITY)) {
        castor_log(c, CASTOR_STATUS_ERROR, "%sthe initial state of these parameters and inputs is singular "
                   "(the constraints leave no consistent velocities)", what);
        return CASTOR_STATUS_ERROR;
    }
    memcpy(c->sim.held_rate, c->rate, sizeof(c->rate));    /* the input derivatives set so far ramp from the start */
    return CASTOR_STATUS_OK;
}

int castor_exit_initialization_mode(castor_component *c)
{
    if (castor_call_allowed(c, CASTOR_CALL_EXIT_INITIALIZATION)) return CASTOR_STATUS_ERROR;
    if (start_sim(c, "")) {
        c->phase = CASTOR_PHASE_ERROR;
        c->out_valid = 0;
        return CASTOR_STATUS_ERROR;
    }
    warn_inertias(c);
    if (c->interface != CASTOR_INTERFACE_MODEL_EXCHANGE) {   /* friction so stiff that steps fall far below the default communication step: said once, here */
        char stiff[CASTOR_MESSAGE_SIZE];
        if (castor_sim_friction_warning(&c->sim, CASTOR_DEFAULT_STEP_SIZE, stiff, sizeof(stiff)))
            castor_log(c, CASTOR_STATUS_WARNING, "%s", stiff);
    }
    c->has_sim = 1;
    /* Model Exchange starts at its initial event (castor_continuous.c) */
    c->phase = c->interface == CASTOR_INTERFACE_MODEL_EXCHANGE ? CASTOR_PHASE_EVENT_MODE : CASTOR_PHASE_STEPPING;
    c->states_jumped = 0;
    memcpy(c->last_inputs, c->in, sizeof(c->in));
    memset(c->inputs_set, 0, sizeof(c->inputs_set));
    c->out_valid = 0;                   /* computed (and checked) when first read */
    castor_log(c, CASTOR_STATUS_OK, "initialized at t = %.9g s with %d integrator states", c->sim.t,
               c->sim.model.L.n);
    return CASTOR_STATUS_OK;
}

int castor_terminate(castor_component *c)
{
    if (castor_call_allowed(c, CASTOR_CALL_TERMINATE)) return CASTOR_STATUS_ERROR;
    c->phase = CASTOR_PHASE_TERMINATED;
    return CASTOR_STATUS_OK;
}

/* ------------------------------------------------------------------ inputs and outputs */

/* 1 when an input was set since the integrator took the inputs */
static int inputs_pending(const castor_component *c)
{
    for (int i = 0; i < CASTOR_N_INPUTS; ++i)
        if (c->inputs_set[i]) return 1;
    return 0;
}

/* The held inputs switch, at the current time, to the values set and, for every input not set since
 * the integrator took them, the held signal continued (docs/fmu_interface.md, Communication steps):
 * setting one input never changes another's held value, and the support's motion carries on from
 * where it is. A continued signal does not restart the integrator; a jump is an impulse. */
static int apply_inputs(castor_component *c)
{
    castor_inputs u;
    double held[CASTOR_N_INPUTS];
    char a[40];
    castor_sim_inputs_at(&c->sim, c->sim.t, &u);
    castor_inputs_continued(&u, held);
    for (int i = 0; i < CASTOR_N_VARIABLES; ++i) {
        const castor_variable *v = &CASTOR_VARIABLES[i];
        if (v->group != CASTOR_IN_INPUTS) continue;
        if (c->inputs_set[v->index]) {
            held[v->index] = c->in[v->index];
        } else if (!castor_value_in_range(v, held[v->index])) {     /* the held motion or a ramp carried it out */
            castor_log(c, CASTOR_STATUS_ERROR, "the %s held since t = %.9g s reaches %s = %s at "
                       "t = %.9g s, outside its range (allowed %s): set %s anew",
                       c->sim.held_rate[v->index] != 0.0 ? "ramp (input derivative)" : "support's motion",
                       c->sim.held_t0, v->name, repr(held[v->index], a, sizeof(a)), c->sim.t, v->allowed, v->name);
            return CASTOR_STATUS_ERROR;
        }
    }
    /* in Model Exchange's continuous-time mode the inputs are continuous: the held signal re-based, no impulse */
    int code = 0;
    if (c->phase == CASTOR_PHASE_CONTINUOUS_TIME_MODE) castor_continuous_rebase(c, held);
    else code = castor_sim_set_inputs_ramped(&c->sim, held, c->rate, c->sim.t);
    if (code < 0) {
        castor_log(c, CASTOR_STATUS_ERROR, "the input change at t = %.9g s leaves singular constraints: refused",
                   c->sim.t);
        memcpy(c->in, c->last_inputs, sizeof(c->in));
        memcpy(c->rate, c->sim.held_rate, sizeof(c->rate));
        memset(c->inputs_set, 0, sizeof(c->inputs_set));
        return CASTOR_STATUS_ERROR;
    }
    if (code == 1) {    /* co-simulation: the next step's impulse; Model Exchange: this event's */
        double *J = c->interface == CASTOR_INTERFACE_MODEL_EXCHANGE ? c->impulse : c->pending_impulse;
        J[0] += c->sim.impulse[0];
        J[1] += c->sim.impulse[1];
        c->states_jumped = 1;
    }
    memcpy(c->last_inputs, c->in, sizeof(c->in));
    memset(c->inputs_set, 0, sizeof(c->inputs_set));
    c->out_valid = 0;
    return CASTOR_STATUS_OK;
}

int castor_apply_pending_inputs(castor_component *c)
{
    return inputs_pending(c) && !c->failed ? apply_inputs(c) : CASTOR_STATUS_OK;
}

/* 1 when every output in out[] is finite; else 0, logged as an error naming the first (getting values
 * never reports OK with a NaN or an infinity) */
static int outputs_finite(castor_component *c, const char *what)
{
    for (int i = 0; i < CASTOR_N_OUTPUTS; ++i)
        if (!isfinite(c->out[i])) {
            castor_log(c, CASTOR_STATUS_ERROR, "%s: output '%s' is not finite at t = %.9g s", what, castor_output_name(i),
                       c->has_sim ? c->sim.t : c->start_time);
            return 0;
        }
    return 1;
}

/* out[] consistent with the parameters, inputs and state (an input set since the last step applies
 * now: direct feedthrough, as doStep would apply it) */
static int fresh_outputs(castor_component *c)
{
    if (!c->has_sim) {       /* before or in initialization mode: the initial state of these settings */
        if (!c->out_valid) {
            if (start_sim(c, "outputs before initialization: ")) return CASTOR_STATUS_ERROR;
            if (castor_sim_outputs(&c->sim, c->out, NULL)) {
                castor_log(c, CASTOR_STATUS_ERROR, "the initial outputs of these parameters are singular");
                return CASTOR_STATUS_ERROR;
            }
            if (!outputs_finite(c, "the initial outputs of these parameters")) return CASTOR_STATUS_ERROR;
            c->out_valid = 1;
        }
        return CASTOR_STATUS_OK;
    }
    if (inputs_pending(c) && !c->failed && apply_inputs(c)) return CASTOR_STATUS_ERROR;
    if (!c->out_valid) {
        if (castor_sim_outputs(&c->sim, c->out, NULL)) {
            castor_log(c, CASTOR_STATUS_ERROR, "the outputs at t = %.9g s are singular", c->sim.t);
            return CASTOR_STATUS_ERROR;
        }
        if (!outputs_finite(c, "the outputs at the current time")) return CASTOR_STATUS_ERROR;
        c->out_valid = 1;
    }
    return CASTOR_STATUS_OK;
}

int castor_current_outputs(castor_component *c) { return fresh_outputs(c); }

static const castor_variable *lookup(castor_component *c, unsigned vr, int kind)
{
    if (vr >= CASTOR_N_VARIABLES) {
        castor_log(c, CASTOR_STATUS_ERROR, "valueReference %u is not a variable of %s (allowed 0 to %d)", vr, c->model,
                   (c->declares_states ? CASTOR_VR_END_OF_STATES : CASTOR_N_VARIABLES) - 1);
        return NULL;
    }
    const castor_variable *v = &CASTOR_VARIABLES[vr];
    if (v->kind != kind) {
        castor_log(c, CASTOR_STATUS_ERROR, "variable '%s' (valueReference %u) is not of type %s", v->name, vr,
                   KIND_NAMES[kind]);
        return NULL;
    }
    return v;
}

/* setting values: all are checked before any is set (a refused call changes nothing) */
static int set_values(castor_component *c, int kind, const unsigned *vr, size_t n, const double *value)
{
    char a[64], b[128];
    if (castor_call_allowed(c, CASTOR_CALL_SET)) return CASTOR_STATUS_ERROR;
    if (n > 0 && (vr == NULL || value == NULL)) {
        castor_log(c, CASTOR_STATUS_ERROR, "NULL value reference or value array for %lu values", (unsigned long)n);
        return CASTOR_STATUS_ERROR;
    }
    for (size_t i = 0; i < n; ++i) {
        if (castor_is_state_reference(c, vr[i])) {
            castor_log(c, CASTOR_STATUS_ERROR, "variable '%s' (valueReference %u) is a continuous state's: it cannot be "
                       "set (Model Exchange sets the continuous states together)",
                       vr[i] < CASTOR_VR_FIRST_DERIVATIVE ? CASTOR_STATE_SLOTS[vr[i] - CASTOR_VR_FIRST_STATE].name
                       : CASTOR_STATE_SLOTS[vr[i] - CASTOR_VR_FIRST_DERIVATIVE].derivative_name, vr[i]);
            return CASTOR_STATUS_ERROR;
        }
        const castor_variable *v = lookup(c, vr[i], kind);
        if (v == NULL) return CASTOR_STATUS_ERROR;
        if (v->causality == CASTOR_OUTPUT || v->causality == CASTOR_CALCULATED) {
            castor_log(c, CASTOR_STATUS_ERROR, "variable '%s' is an %s: it cannot be set", v->name,
                       CAUSALITY_NAMES[v->causality]);
            return CASTOR_STATUS_ERROR;
        }
        if (v->causality == CASTOR_PARAMETER && !(CALLS[CASTOR_CALL_SET_PARAMETER].allowed & (1u << c->phase))) {
            castor_log(c, CASTOR_STATUS_ERROR, "parameter '%s' is fixed: it can be set only before initialization "
                       "ends (in: %s), not in state '%s'", v->name,
                       phases_text(CALLS[CASTOR_CALL_SET_PARAMETER].allowed, b, sizeof(b)), PHASE_NAMES[c->phase]);
            return CASTOR_STATUS_ERROR;
        }
        if (!castor_value_in_range(v, value[i])) {
            castor_log(c, CASTOR_STATUS_ERROR, "%s '%s' = %s is invalid: allowed %s", CAUSALITY_NAMES[v->causality],
                       v->name, value_text(v, value[i], a, sizeof(a)), v->allowed);
            return CASTOR_STATUS_ERROR;
        }
    }
    for (size_t i = 0; i < n; ++i) {
        const castor_variable *v = &CASTOR_VARIABLES[vr[i]];
        if (v->causality == CASTOR_PARAMETER) {
            c->par[v->index] = value[i];
            c->changed[v->index] = 1;
        } else {
            c->in[v->index] = value[i];
            if (c->has_sim) c->inputs_set[v->index] = 1;     /* before, the sim starts from in[] */
        }
    }
    if (n > 0) c->out_valid = c->out_valid && c->has_sim && !inputs_pending(c);
    return CASTOR_STATUS_OK;
}

/* getting values: value[i] of each reference; outputs computed once per call */
static int get_values(castor_component *c, int kind, const unsigned *vr, size_t n, double *value)
{
    if (castor_call_allowed(c, CASTOR_CALL_GET)) return CASTOR_STATUS_ERROR;
    if (n > 0 && (vr == NULL || value == NULL)) {
        castor_log(c, CASTOR_STATUS_ERROR, "NULL value reference or value array for %lu values", (unsigned long)n);
        return CASTOR_STATUS_ERROR;
    }
    int outputs_needed = 0, states_needed = 0;
    double x[CASTOR_N_CONTINUOUS_STATES] = {0.0}, dx[CASTOR_N_CONTINUOUS_STATES] = {0.0};   /* set: gcc -O3 misses that states_needed guards them */
    for (size_t i = 0; i < n; ++i) {
        if (castor_is_state_reference(c, vr[i]) && kind == CASTOR_REAL) {
            states_needed = 1;
            continue;
        }
        const castor_variable *v = lookup(c, vr[i], kind);
        if (v == NULL) return CASTOR_STATUS_ERROR;
        outputs_needed |= v->group == CASTOR_IN_OUTPUTS;
    }
    if (outputs_needed && fresh_outputs(c)) return CASTOR_STATUS_ERROR;
    if (states_needed) {     /* before initialization ends: the initial state of these settings */
        if (!c->has_sim && start_sim(c, "the continuous states before initialization: ")) return CASTOR_STATUS_ERROR;
        if (castor_continuous_values(c, x, dx)) return CASTOR_STATUS_ERROR;
    }
    for (size_t i = 0; i < n; ++i) {
        if (castor_is_state_reference(c, vr[i])) {
            value[i] = vr[i] < CASTOR_VR_FIRST_DERIVATIVE ? x[vr[i] - CASTOR_VR_FIRST_STATE]
                                                         : dx[vr[i] - CASTOR_VR_FIRST_DERIVATIVE];
            continue;
        }
        const castor_variable *v = &CASTOR_VARIABLES[vr[i]];
        switch (v->group) {
        case CASTOR_IN_PARAMETERS: value[i] = c->par[v->index]; break;
        case CASTOR_IN_INPUTS: value[i] = c->in[v->index]; break;
        case CASTOR_IN_OUTPUTS: value[i] = c->out[v->index]; break;
        case CASTOR_IN_IMPULSES: value[i] = c->impulse[v->index]; break;
        default: value[i] = castor_offset(c->par);     /* the calculated parameter, eq. 1 */
        }
    }
    return CASTOR_STATUS_OK;
}

int castor_set_real(castor_component *c, const unsigned *vr, size_t n, const double *value)
{
    return set_values(c, CASTOR_REAL, vr, n, value);
}

int castor_get_real(castor_component *c, const unsigned *vr, size_t n, double *value)
{
    return get_values(c, CASTOR_REAL, vr, n, value);
}

/* Integer and Boolean values pass through double (exact for every int) */
static int set_whole(castor_component *c, int kind, const unsigned *vr, size_t n, const int *value)
{
    if (n > 0 && value == NULL) return set_values(c, kind, vr, n, NULL);
    double local[8] = {0.0}, *x = n <= 8 ? local : (double *)calloc(n, sizeof(double));
    if (x == NULL) {
        castor_log(c, CASTOR_STATUS_ERROR, "out of memory for %lu values", (unsigned long)n);
        return CASTOR_STATUS_ERROR;
    }
    for (size_t i = 0; i < n; ++i) x[i] = kind == CASTOR_BOOLEAN ? (value[i] != 0) : (double)value[i];
    const int status = set_values(c, kind, vr, n, x);
    if (x != local) free(x);
    return status;
}

static int get_whole(castor_component *c, int kind, const unsigned *vr, size_t n, int *value)
{
    if (n > 0 && value == NULL) return get_values(c, kind, vr, n, NULL);
    double local[8] = {0.0}, *x = n <= 8 ? local : (double *)calloc(n, sizeof(double));
    if (x == NULL) {
        castor_log(c, CASTOR_STATUS_ERROR, "out of memory for %lu values", (unsigned long)n);
        return CASTOR_STATUS_ERROR;
    }
    const int status = get_values(c, kind, vr, n, x);
    if (status == CASTOR_STATUS_OK)
        for (size_t i = 0; i < n; ++i) value[i] = kind == CASTOR_BOOLEAN ? x[i] > 0.5 : (int)x[i];
    if (x != local) free(x);
    return status;
}

int castor_set_integer(castor_component *c, const unsigned *vr, size_t n, const int *value)
{
    return set_whole(c, CASTOR_INTEGER, vr, n, value);
}

int castor_get_integer(castor_component *c, const unsigned *vr, size_t n, int *value)
{
    return get_whole(c, CASTOR_INTEGER, vr, n, value);
}

int castor_set_boolean(castor_component *c, const unsigned *vr, size_t n, const int *value)
{
    return set_whole(c, CASTOR_BOOLEAN, vr, n, value);
}

int castor_get_boolean(castor_component *c, const unsigned *vr, size_t n, int *value)
{
    return get_whole(c, CASTOR_BOOLEAN, vr, n, value);
}

int castor_no_strings(castor_component *c, const unsigned *vr, size_t n)
{
    if (n == 0) return CASTOR_STATUS_OK;
    castor_log(c, CASTOR_STATUS_ERROR, "valueReference %u is not a String variable (%s has none)",
               vr != NULL ? vr[0] : 0u, c->model);
    return CASTOR_STATUS_ERROR;
}

/* ------------------------------------------------------------------ the step */

static int discard(castor_component *c, double t)
{
    char why[CASTOR_MESSAGE_SIZE];
    castor_sim_message(&c->sim, c->sim.failure, why, sizeof(why));
    c->failed = 1;
    c->phase = CASTOR_PHASE_STEP_FAILED;
    c->out_valid = 0;
    castor_log(c, CASTOR_STATUS_DISCARD, "step from t = %.9g s failed: %s (the model stays at t = %.9g s; "
               "restore an FMU state or reset it)", t, why, c->sim.t);
    return CASTOR_STATUS_DISCARD;
}

int castor_do_step(castor_component *c, double current_time, double step_size)
{
    char a[40], b[40], d[40];
    if (castor_call_allowed(c, CASTOR_CALL_STEP)) return CASTOR_STATUS_ERROR;
    const double t = c->sim.t;
    const double tolerance = CASTOR_TIME_TOLERANCE_ULPS * DBL_EPSILON * fmax(fabs(t), fabs(current_time));
    if (!(fabs(current_time - t) <= tolerance)) {
        castor_log(c, CASTOR_STATUS_ERROR, "the step's start time = %.17g s, but the model is at t = %.17g s "
                   "(allowed within %.3g s; a master goes back only by restoring a saved state)",
                   current_time, t, tolerance);
        return CASTOR_STATUS_ERROR;
    }
    if (!(step_size > 0.0 && isfinite(step_size)) || !(current_time + step_size > t)) {
        castor_log(c, CASTOR_STATUS_ERROR, "step size = %s s at t = %s s is invalid: allowed > 0 and large enough "
                   "to advance the model's time", repr(step_size, a, sizeof(a)),
                   repr(current_time, b, sizeof(b)));
        return CASTOR_STATUS_ERROR;
    }
    /* a defined stop time: no step ends past it (a time summed step by step may pass it by rounding) */
    const double stop = c->experiment.stop_time;
    if (c->experiment.has_stop_time
        && current_time + step_size > stop + fmax(CASTOR_STOP_TIME_TOLERANCE * step_size, tolerance)) {
        castor_log(c, CASTOR_STATUS_ERROR, "the step from t = %s s over %s s ends past the experiment's stopTime = "
                   "%s s: allowed steps that end at or before it", repr(current_time, a, sizeof(a)),
                   repr(step_size, b, sizeof(b)), repr(stop, d, sizeof(d)));
        return CASTOR_STATUS_ERROR;
    }
    /* the inputs set since the last step, the others continued; the held signal starts again at t (the
     * support's motion re-based, a continued signal goes on without restarting the integrator) */
    if (apply_inputs(c)) return CASTOR_STATUS_ERROR;
    if (c->pending_impulse[0] != 0.0 || c->pending_impulse[1] != 0.0 || c->impulse[0] != 0.0
        || c->impulse[1] != 0.0) {
        memcpy(c->impulse, c->pending_impulse, sizeof(c->impulse));
        c->pending_impulse[0] = c->pending_impulse[1] = 0.0;
    }
    /* the integrator steps freely (its steps span several communication points); a step that
     * overshoots and leaves the range past the point is retaken to end at it */
    if (castor_sim_advance(&c->sim, current_time + step_size, CASTOR_MAX_STEPS_PER_DO_STEP, c->out))
        return discard(c, current_time);
    c->out_valid = 1;
    const int lifted = c->out[CASTOR_OUT_contact_ok] < 0.5;
    if (lifted != c->lifted_off) {      /* the transitions only, not every step */
        c->lifted_off = lifted;
        if (lifted)
            castor_log(c, CASTOR_STATUS_WARNING, "t = %.9g s: normal force %.4g N < 0, the wheel would lift off "
                       "(the model keeps a bilateral contact; logged once until contact is regained)", c->sim.t,
                       c->out[CASTOR_OUT_F_normal]);
        else
            castor_log(c, CASTOR_STATUS_WARNING, "t = %.9g s: normal force %.4g N >= 0 again, contact regained",
                       c->sim.t, c->out[CASTOR_OUT_F_normal]);
    }
    return CASTOR_STATUS_OK;
}
