/* The co-simulation component (castor_component.h). */
#define CASTOR_COMPONENT_INTERNAL
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "castor_component.h"

static const char *const STATE_NAMES[] = {"instantiated", "initialization mode", "slave initialized",
                                          "step failed", "terminated", "error"};
static const char *const CAUSALITY_NAMES[] = {"parameter", "calculatedParameter", "input", "output"};
static const char *const KIND_NAMES[] = {"Real", "Integer", "Boolean"};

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

/* castor.physics.variables.range_text: '0 < m_arm <= 1e+05 kg' */
static const char *range_text(const castor_variable *v, char *text, size_t size)
{
    char low[64] = "", high[64] = "", unit[32] = "";
    if (strcmp(v->unit, "1") != 0 && strcmp(v->unit, "-") != 0) {
        snprintf(unit, sizeof(unit), " %s", v->unit);
        for (char *p = unit; *p; ++p)
            if (*p == '.') *p = ' ';
    }
    if (v->has_low) snprintf(low, sizeof(low), "%g <= ", v->low);
    if (v->has_high) snprintf(high, sizeof(high), " <= %g", v->high);
    if (!v->has_low && !v->has_high) snprintf(text, size, "a finite number");
    else snprintf(text, size, "%s%s%s%s", low, v->name, high, unit);
    return text;
}

int castor_value_in_range(const castor_variable *v, double x)
{
    if (!isfinite(x)) return 0;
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

static const char *value_text(const castor_variable *v, double x, char *text, size_t size)
{
    if (v->kind == CASTOR_BOOLEAN) return x != 0.0 ? "true" : "false";
    if (v->kind == CASTOR_INTEGER && isfinite(x) && fabs(x) < 1e15) {
        snprintf(text, size, "%.0f", x);
        return text;
    }
    return repr(x, text, size);
}

/* ------------------------------------------------------------------ parameters */

static double hinge_height(const double *par)
{
    const double rake = par[CASTOR_P_rake];
    return par[CASTOR_P_h_arm] * cos(rake) - castor_offset(par) * sin(rake) + par[CASTOR_P_R_wheel];
}

int castor_check_parameters(const double *par, const unsigned char *changed, int check_combinations, char *why,
                            size_t size)
{
    char a[64], b[192];      /* b: range_text's parts (63 + 63 + 31 characters) and the name */
    for (int i = 0; i < CASTOR_N_PARAMETERS; ++i) {
        const castor_variable *v = parameter(i);
        if (!castor_value_in_range(v, par[i])) {
            snprintf(why, size, "parameter '%s' = %s is invalid: allowed %s", v->name,
                     value_text(v, par[i], a, sizeof(a)), range_text(v, b, sizeof(b)));
            return CASTOR_STATUS_ERROR;
        }
    }
    if (!check_combinations) return CASTOR_STATUS_OK;
    if (par[CASTOR_P_rigid_camber] != 0.0 && par[CASTOR_P_tyre] == 0.0 && par[CASTOR_P_rigid_lateral] != 0.0) {
        snprintf(why, size, "parameter 'rigid_camber' = true is invalid: allowed false with a rigid wheel "
                 "(tyre = 0) on a rigid lateral support: the castor would have no velocity degree of freedom "
                 "left; set tyre = 1 or rigid_lateral = false");
        return CASTOR_STATUS_ERROR;
    }
    if (par[CASTOR_P_rigid_camber] != 0.0 && par[CASTOR_P_psi_0] != 0.0) {
        snprintf(why, size, "parameter 'psi_0' = %s is invalid: allowed 0 with rigid_camber (the camber is "
                 "locked at psi = 0)", repr(par[CASTOR_P_psi_0], a, sizeof(a)));
        return CASTOR_STATUS_ERROR;
    }
    const double height = hinge_height(par);
    if (!(height > 0.0)) {
        /* blame a geometry parameter the master set to another value than its default (not the
         * default h_arm), as castor.Parameters does */
        static const int geometry[] = {CASTOR_P_h_arm, CASTOR_P_trail, CASTOR_P_rake, CASTOR_P_R_wheel};
        const int n_geometry = (int)(sizeof(geometry) / sizeof(geometry[0]));
        int blamed = CASTOR_P_h_arm;
        for (int j = 0; j < n_geometry; ++j)
            if ((changed == NULL || changed[geometry[j]]) && par[geometry[j]] != parameter(geometry[j])->start) {
                blamed = geometry[j];
                break;
            }
        const double d = castor_offset(par);
        char others[160] = "";
        size_t used = 0;
        for (int j = 0; j < n_geometry; ++j) {
            if (geometry[j] == blamed) continue;
            used += (size_t)snprintf(others + used, sizeof(others) - used, "%s%s = %g", used ? ", " : "",
                                     parameter(geometry[j])->name, par[geometry[j]]);
        }
        snprintf(why, size, "parameter '%s' = %s is invalid: allowed a value that keeps the hinge above the "
                 "ground: h_arm cos(rake) - d sin(rake) + R_wheel > 0 (here %.4g m with %s and the offset "
                 "d = %.4g m)", parameter(blamed)->name, repr(par[blamed], a, sizeof(a)), height, others, d);
        return CASTOR_STATUS_ERROR;
    }
    return CASTOR_STATUS_OK;
}

/* principal inertias that no rigid body has: accepted (the mass matrix stays positive definite), said */
static void warn_inertias(castor_component *c)
{
    static const int bodies[2][3] = {{CASTOR_P_I_arm_x, CASTOR_P_I_arm_y, CASTOR_P_I_arm_z},
                                     {CASTOR_P_I_wheel_x, CASTOR_P_I_wheel_y, CASTOR_P_I_wheel_z}};
    for (int b = 0; b < 2; ++b) {
        const double *p = c->par;
        const double sum = p[bodies[b][0]] + p[bodies[b][1]] + p[bodies[b][2]];
        for (int i = 0; i < 3; ++i) {
            const double others = sum - p[bodies[b][i]];
            if (p[bodies[b][i]] > others * (1.0 + 1e-12))
                castor_log(c, CASTOR_STATUS_WARNING, "%s = %g, %s = %g, %s = %g [kg m2]: %s exceeds the sum of "
                           "the other two (%g), so no rigid body has these principal inertias (triangle "
                           "inequality); accepted, the mass matrix stays positive definite",
                           parameter(bodies[b][0])->name, p[bodies[b][0]], parameter(bodies[b][1])->name,
                           p[bodies[b][1]], parameter(bodies[b][2])->name, p[bodies[b][2]],
                           parameter(bodies[b][i])->name, others);
        }
    }
}

/* ------------------------------------------------------------------ life cycle */

int castor_component_reset(castor_component *c)
{
    castor_logger logger = c->logger;
    void *env = c->env;
    const int debug = c->debug_logging;
    memset(c, 0, sizeof(*c));
    c->logger = logger;
    c->env = env;
    c->debug_logging = debug;
    for (int i = 0; i < CASTOR_N_VARIABLES; ++i) {
        const castor_variable *v = &CASTOR_VARIABLES[i];
        if (v->group == CASTOR_IN_PARAMETERS) c->par[v->index] = v->start;
        if (v->group == CASTOR_IN_INPUTS) c->in[v->index] = v->start;
    }
    c->fmi_state = CASTOR_FMI_INSTANTIATED;
    return CASTOR_STATUS_OK;
}

castor_component *castor_component_new(castor_logger logger, void *env)
{
    castor_component *c = (castor_component *)calloc(1, sizeof(castor_component));
    if (c == NULL) return NULL;
    c->logger = logger;
    c->env = env;
    castor_component_reset(c);
    return c;
}

void castor_component_free(castor_component *c) { free(c); }

void castor_component_set_debug_logging(castor_component *c, int on) { c->debug_logging = on != 0; }

int castor_fmi_state(const castor_component *c) { return c->fmi_state; }

double castor_last_successful_time(const castor_component *c)
{
    return c->has_sim ? c->sim.t : c->start_time;
}

unsigned castor_abi_version(void) { return CASTOR_ABI_VERSION; }

static int refuse_call(castor_component *c, const char *call, const char *allowed)
{
    castor_log(c, CASTOR_STATUS_ERROR, "%s is illegal in state '%s' (allowed in: %s)", call,
               STATE_NAMES[c->fmi_state], allowed);
    return CASTOR_STATUS_ERROR;
}

int castor_setup_experiment(castor_component *c, int tolerance_defined, double tolerance, double start_time,
                            int stop_time_defined, double stop_time)
{
    char a[40];
    (void)tolerance_defined; (void)tolerance; (void)stop_time_defined; (void)stop_time;
    if (c->fmi_state != CASTOR_FMI_INSTANTIATED) return refuse_call(c, "fmi2SetupExperiment", "instantiated");
    if (!isfinite(start_time)) {
        castor_log(c, CASTOR_STATUS_ERROR, "fmi2SetupExperiment: startTime = %s is invalid: allowed a finite time",
                   repr(start_time, a, sizeof(a)));
        return CASTOR_STATUS_ERROR;
    }
    c->start_time = start_time;
    c->out_valid = 0;
    return CASTOR_STATUS_OK;
}

int castor_enter_initialization_mode(castor_component *c)
{
    if (c->fmi_state != CASTOR_FMI_INSTANTIATED) return refuse_call(c, "fmi2EnterInitializationMode", "instantiated");
    c->fmi_state = CASTOR_FMI_INITIALIZATION;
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
    return CASTOR_STATUS_OK;
}

int castor_exit_initialization_mode(castor_component *c)
{
    if (c->fmi_state != CASTOR_FMI_INITIALIZATION)
        return refuse_call(c, "fmi2ExitInitializationMode", "initialization mode");
    if (start_sim(c, "")) {
        c->fmi_state = CASTOR_FMI_ERROR;
        c->out_valid = 0;
        return CASTOR_STATUS_ERROR;
    }
    warn_inertias(c);
    c->has_sim = 1;
    c->fmi_state = CASTOR_FMI_STEPPING;
    memcpy(c->last_inputs, c->in, sizeof(c->in));
    memset(c->inputs_set, 0, sizeof(c->inputs_set));
    c->out_valid = 0;                   /* computed (and checked) when first read */
    castor_log(c, CASTOR_STATUS_OK, "initialized at t = %.9g s with %d integrator states", c->sim.t,
               c->sim.model.L.n);
    return CASTOR_STATUS_OK;
}

int castor_terminate(castor_component *c)
{
    if (c->fmi_state != CASTOR_FMI_STEPPING && c->fmi_state != CASTOR_FMI_STEP_FAILED)
        return refuse_call(c, "fmi2Terminate", "slave initialized, step failed");
    c->fmi_state = CASTOR_FMI_TERMINATED;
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
    char a[40], b[192];
    castor_sim_inputs_at(&c->sim, c->sim.t, &u);
    castor_inputs_continued(&u, held);
    for (int i = 0; i < CASTOR_N_VARIABLES; ++i) {
        const castor_variable *v = &CASTOR_VARIABLES[i];
        if (v->group != CASTOR_IN_INPUTS) continue;
        if (c->inputs_set[v->index]) {
            held[v->index] = c->in[v->index];
        } else if (!castor_value_in_range(v, held[v->index])) {     /* the held motion carried it out */
            castor_log(c, CASTOR_STATUS_ERROR, "the support's motion held since t = %.9g s reaches %s = %s at "
                       "t = %.9g s, outside its range (allowed %s): set %s anew", c->sim.held_t0, v->name,
                       repr(held[v->index], a, sizeof(a)), c->sim.t, range_text(v, b, sizeof(b)), v->name);
            return CASTOR_STATUS_ERROR;
        }
    }
    const int code = castor_sim_set_inputs(&c->sim, held, c->sim.t);
    if (code < 0) {
        castor_log(c, CASTOR_STATUS_ERROR, "the input change at t = %.9g s leaves singular constraints: refused",
                   c->sim.t);
        memcpy(c->in, c->last_inputs, sizeof(c->in));
        memset(c->inputs_set, 0, sizeof(c->inputs_set));
        return CASTOR_STATUS_ERROR;
    }
    if (code == 1) {
        c->pending_impulse[0] += c->sim.impulse[0];
        c->pending_impulse[1] += c->sim.impulse[1];
    }
    memcpy(c->last_inputs, c->in, sizeof(c->in));
    memset(c->inputs_set, 0, sizeof(c->inputs_set));
    c->out_valid = 0;
    return CASTOR_STATUS_OK;
}

/* 1 when every output in out[] is finite; else 0, logged as an error naming the first (fmi2GetReal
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

static const castor_variable *lookup(castor_component *c, const char *call, unsigned vr, int kind)
{
    if (vr >= CASTOR_N_VARIABLES) {
        castor_log(c, CASTOR_STATUS_ERROR, "%s: valueReference %u is not a variable of Castor.fmu (allowed 0 to %d)",
                   call, vr, CASTOR_N_VARIABLES - 1);
        return NULL;
    }
    const castor_variable *v = &CASTOR_VARIABLES[vr];
    if (v->kind != kind) {
        castor_log(c, CASTOR_STATUS_ERROR, "%s: variable '%s' (valueReference %u) is not of type %s", call, v->name,
                   vr, KIND_NAMES[kind]);
        return NULL;
    }
    return v;
}

/* fmi2Set*: all values are checked before any is set (a refused call changes nothing) */
static int set_values(castor_component *c, const char *call, int kind, const unsigned *vr, size_t n,
                      const double *value)
{
    char a[64], b[192];      /* b: range_text's parts (63 + 63 + 31 characters) and the name */
    if (c->fmi_state == CASTOR_FMI_TERMINATED || c->fmi_state == CASTOR_FMI_ERROR) {
        castor_log(c, CASTOR_STATUS_ERROR, "%s is illegal in state '%s'", call, STATE_NAMES[c->fmi_state]);
        return CASTOR_STATUS_ERROR;
    }
    if (n > 0 && (vr == NULL || value == NULL)) {
        castor_log(c, CASTOR_STATUS_ERROR, "%s: NULL value reference or value array for %lu values", call,
                   (unsigned long)n);
        return CASTOR_STATUS_ERROR;
    }
    for (size_t i = 0; i < n; ++i) {
        const castor_variable *v = lookup(c, call, vr[i], kind);
        if (v == NULL) return CASTOR_STATUS_ERROR;
        if (v->causality == CASTOR_OUTPUT || v->causality == CASTOR_CALCULATED) {
            castor_log(c, CASTOR_STATUS_ERROR, "%s: variable '%s' is an %s: it cannot be set", call, v->name,
                       CAUSALITY_NAMES[v->causality]);
            return CASTOR_STATUS_ERROR;
        }
        if (v->causality == CASTOR_PARAMETER && c->fmi_state != CASTOR_FMI_INSTANTIATED
            && c->fmi_state != CASTOR_FMI_INITIALIZATION) {
            castor_log(c, CASTOR_STATUS_ERROR, "%s: parameter '%s' is fixed: it can be set only before "
                       "fmi2ExitInitializationMode, not in state '%s'", call, v->name, STATE_NAMES[c->fmi_state]);
            return CASTOR_STATUS_ERROR;
        }
        if (!castor_value_in_range(v, value[i])) {
            castor_log(c, CASTOR_STATUS_ERROR, "%s: %s '%s' = %s is invalid: allowed %s", call,
                       CAUSALITY_NAMES[v->causality], v->name, value_text(v, value[i], a, sizeof(a)),
                       range_text(v, b, sizeof(b)));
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

/* fmi2Get*: value[i] of each reference; outputs computed once per call */
static int get_values(castor_component *c, const char *call, int kind, const unsigned *vr, size_t n, double *value)
{
    if (n > 0 && (vr == NULL || value == NULL)) {
        castor_log(c, CASTOR_STATUS_ERROR, "%s: NULL value reference or value array for %lu values", call,
                   (unsigned long)n);
        return CASTOR_STATUS_ERROR;
    }
    int outputs_needed = 0;
    for (size_t i = 0; i < n; ++i) {
        const castor_variable *v = lookup(c, call, vr[i], kind);
        if (v == NULL) return CASTOR_STATUS_ERROR;
        outputs_needed |= v->group == CASTOR_IN_OUTPUTS;
    }
    if (outputs_needed && fresh_outputs(c)) return CASTOR_STATUS_ERROR;
    for (size_t i = 0; i < n; ++i) {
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
    return set_values(c, "fmi2SetReal", CASTOR_REAL, vr, n, value);
}

int castor_get_real(castor_component *c, const unsigned *vr, size_t n, double *value)
{
    return get_values(c, "fmi2GetReal", CASTOR_REAL, vr, n, value);
}

/* Integer and Boolean values pass through double (exact for every int) */
static int set_whole(castor_component *c, const char *call, int kind, const unsigned *vr, size_t n, const int *value)
{
    if (n > 0 && value == NULL) return set_values(c, call, kind, vr, n, NULL);
    double local[8] = {0.0}, *x = n <= 8 ? local : (double *)calloc(n, sizeof(double));
    if (x == NULL) {
        castor_log(c, CASTOR_STATUS_ERROR, "%s: out of memory for %lu values", call, (unsigned long)n);
        return CASTOR_STATUS_ERROR;
    }
    for (size_t i = 0; i < n; ++i) x[i] = kind == CASTOR_BOOLEAN ? (value[i] != 0) : (double)value[i];
    const int status = set_values(c, call, kind, vr, n, x);
    if (x != local) free(x);
    return status;
}

static int get_whole(castor_component *c, const char *call, int kind, const unsigned *vr, size_t n, int *value)
{
    if (n > 0 && value == NULL) return get_values(c, call, kind, vr, n, NULL);
    double local[8] = {0.0}, *x = n <= 8 ? local : (double *)calloc(n, sizeof(double));
    if (x == NULL) {
        castor_log(c, CASTOR_STATUS_ERROR, "%s: out of memory for %lu values", call, (unsigned long)n);
        return CASTOR_STATUS_ERROR;
    }
    const int status = get_values(c, call, kind, vr, n, x);
    if (status == CASTOR_STATUS_OK)
        for (size_t i = 0; i < n; ++i) value[i] = kind == CASTOR_BOOLEAN ? x[i] > 0.5 : (int)x[i];
    if (x != local) free(x);
    return status;
}

int castor_set_integer(castor_component *c, const unsigned *vr, size_t n, const int *value)
{
    return set_whole(c, "fmi2SetInteger", CASTOR_INTEGER, vr, n, value);
}

int castor_get_integer(castor_component *c, const unsigned *vr, size_t n, int *value)
{
    return get_whole(c, "fmi2GetInteger", CASTOR_INTEGER, vr, n, value);
}

int castor_set_boolean(castor_component *c, const unsigned *vr, size_t n, const int *value)
{
    return set_whole(c, "fmi2SetBoolean", CASTOR_BOOLEAN, vr, n, value);
}

int castor_get_boolean(castor_component *c, const unsigned *vr, size_t n, int *value)
{
    return get_whole(c, "fmi2GetBoolean", CASTOR_BOOLEAN, vr, n, value);
}

int castor_no_strings(castor_component *c, const char *call, const unsigned *vr, size_t n)
{
    if (n == 0) return CASTOR_STATUS_OK;
    castor_log(c, CASTOR_STATUS_ERROR, "%s: valueReference %u is not a String variable (this FMU has none)", call,
               vr != NULL ? vr[0] : 0u);
    return CASTOR_STATUS_ERROR;
}

/* ------------------------------------------------------------------ the step */

static int discard(castor_component *c, double t)
{
    char why[CASTOR_MESSAGE_SIZE];
    castor_sim_message(&c->sim, c->sim.failure, why, sizeof(why));
    c->failed = 1;
    c->fmi_state = CASTOR_FMI_STEP_FAILED;
    c->out_valid = 0;
    castor_log(c, CASTOR_STATUS_DISCARD, "step from t = %.9g s failed: %s (the model stays at t = %.9g s; "
               "restore an FMU state or reset it)", t, why, c->sim.t);
    return CASTOR_STATUS_DISCARD;
}

int castor_do_step(castor_component *c, double current_time, double step_size)
{
    char a[40], b[40];
    if (c->fmi_state != CASTOR_FMI_STEPPING) return refuse_call(c, "fmi2DoStep", "slave initialized");
    const double t = c->sim.t;
    const double tolerance = CASTOR_TIME_TOLERANCE_ULPS * DBL_EPSILON * fmax(fabs(t), fabs(current_time));
    if (!(fabs(current_time - t) <= tolerance)) {
        castor_log(c, CASTOR_STATUS_ERROR, "fmi2DoStep: currentCommunicationPoint = %.17g s, but the model is at "
                   "t = %.17g s (allowed within %.3g s; a master goes back only with fmi2SetFMUstate)",
                   current_time, t, tolerance);
        return CASTOR_STATUS_ERROR;
    }
    if (!(step_size > 0.0 && isfinite(step_size)) || !(current_time + step_size > t)) {
        castor_log(c, CASTOR_STATUS_ERROR, "fmi2DoStep: communicationStepSize = %s at t = %s s is invalid: allowed "
                   "> 0 and large enough to advance the model's time", repr(step_size, a, sizeof(a)),
                   repr(current_time, b, sizeof(b)));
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
