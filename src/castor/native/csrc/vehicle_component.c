/* The vehicle's co-simulation component (vehicle_component.h). */
#define VEHICLE_COMPONENT_INTERNAL
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "vehicle_component.h"
#include "vehicle_model.h"

#define TIME_TOLERANCE_ULPS 16.0        /* doStep's time may differ from the model's by this many ulps */
#define STOP_TIME_TOLERANCE 1e-9        /* a step may end past a defined stop time by this much of its size */

static const char *const PHASE_NAMES[] = {"instantiated", "initialization mode", "stepping", "step failed",
                                          "terminated", "error", "event mode", "continuous-time mode"};
static const char *const CAUSALITY_NAMES[] = {"parameter", "input", "output", "local"};
static const char *const KIND_NAMES[] = {"Real", "Integer"};

/* ------------------------------------------------------------------ the life cycle */

/* Each call's allowed phases, one bit per phase: the one table of the life cycle (as the castor's) */
#define IN(phase) (1u << VEHICLE_PHASE_##phase)
#define ANY_PHASE (IN(INSTANTIATED) | IN(INITIALIZATION) | IN(STEPPING) | IN(STEP_FAILED) | IN(TERMINATED) | IN(ERROR) \
                   | IN(EVENT_MODE) | IN(CONTINUOUS_TIME_MODE))
#define MODEL_EXCHANGE (IN(EVENT_MODE) | IN(CONTINUOUS_TIME_MODE))
static const struct {
    const char *what;
    unsigned allowed;
} CALLS[VEHICLE_N_CALLS] = {
    [VEHICLE_CALL_RESET] = {"a reset", ANY_PHASE},
    [VEHICLE_CALL_SETUP] = {"setting up the experiment", IN(INSTANTIATED)},
    [VEHICLE_CALL_ENTER_INITIALIZATION] = {"entering initialization", IN(INSTANTIATED)},
    [VEHICLE_CALL_EXIT_INITIALIZATION] = {"ending initialization", IN(INITIALIZATION)},
    [VEHICLE_CALL_SET] = {"setting values", IN(INSTANTIATED) | IN(INITIALIZATION) | IN(STEPPING) | IN(STEP_FAILED)
                                            | MODEL_EXCHANGE},
    [VEHICLE_CALL_SET_PARAMETER] = {"setting a parameter", IN(INSTANTIATED) | IN(INITIALIZATION)},
    [VEHICLE_CALL_GET] = {"getting values", ANY_PHASE},
    [VEHICLE_CALL_STEP] = {"a step", IN(STEPPING)},
    [VEHICLE_CALL_TERMINATE] = {"terminating", IN(STEPPING) | IN(STEP_FAILED) | MODEL_EXCHANGE},
    [VEHICLE_CALL_SAVE] = {"saving the state", ANY_PHASE},
    [VEHICLE_CALL_RESTORE] = {"restoring a state", ANY_PHASE},
    [VEHICLE_CALL_SET_TIME] = {"setting the time", MODEL_EXCHANGE},
    [VEHICLE_CALL_SET_STATES] = {"setting the continuous states", IN(CONTINUOUS_TIME_MODE)},
    [VEHICLE_CALL_ENTER_EVENT_MODE] = {"entering event mode", MODEL_EXCHANGE},
    [VEHICLE_CALL_NEW_DISCRETE_STATES] = {"the event iteration", IN(EVENT_MODE)},
    [VEHICLE_CALL_ENTER_CONTINUOUS_TIME_MODE] = {"entering continuous-time mode", IN(EVENT_MODE)},
    [VEHICLE_CALL_COMPLETED_INTEGRATOR_STEP] = {"completing an integrator step", IN(CONTINUOUS_TIME_MODE)},
};

static const char *phases_text(unsigned mask, char *text, size_t size)
{
    size_t used = 0;
    text[0] = '\0';
    for (int phase = 0; phase <= VEHICLE_PHASE_CONTINUOUS_TIME_MODE; ++phase)
        if ((mask & (1u << phase)) && used < size)
            used += (size_t)snprintf(text + used, size - used, "%s%s", used ? ", " : "", PHASE_NAMES[phase]);
    return text;
}

int vehicle_call_allowed(vehicle_component *c, int call)
{
    char allowed[128];
    if (CALLS[call].allowed & (1u << c->phase)) return VEHICLE_STATUS_OK;
    vehicle_log(c, VEHICLE_STATUS_ERROR, "%s is illegal in state '%s' (allowed in: %s)", CALLS[call].what,
                PHASE_NAMES[c->phase], phases_text(CALLS[call].allowed, allowed, sizeof(allowed)));
    return VEHICLE_STATUS_ERROR;
}

int vehicle_initialized(int phase)
{
    return phase == VEHICLE_PHASE_STEPPING || phase == VEHICLE_PHASE_STEP_FAILED || phase == VEHICLE_PHASE_TERMINATED
           || phase == VEHICLE_PHASE_EVENT_MODE || phase == VEHICLE_PHASE_CONTINUOUS_TIME_MODE;
}

/* ------------------------------------------------------------------ messages */

static const char *category_of(int status)
{
    switch (status) {
    case VEHICLE_STATUS_WARNING: return "logStatusWarning";
    case VEHICLE_STATUS_DISCARD: return "logStatusDiscard";
    case VEHICLE_STATUS_ERROR: return "logStatusError";
    case VEHICLE_STATUS_FATAL: return "logStatusFatal";
    default: return "logAll";
    }
}

void vehicle_log(vehicle_component *c, int status, const char *format, ...)
{
    char message[VEHICLE_MESSAGE_SIZE];
    va_list args;
    if (c->logger == NULL || (status == VEHICLE_STATUS_OK && !c->debug_logging)) return;
    va_start(args, format);
    vsnprintf(message, sizeof(message), format, args);
    va_end(args);
    c->logger(c->env, status, category_of(status), message);
}

/* the shortest digits that read back to x, fixed for exponents -4 to 15 (".0" when whole), else
 * scientific: Python's repr, as Vehicle.fmu's messages write a value (the castor component's rule) */
const char *vehicle_repr(double x, char *text, size_t size)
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

static const char *value_text(const vehicle_variable *v, double x, char *text, size_t size)
{
    if (v->kind == VEHICLE_INTEGER && isfinite(x) && fabs(x) < 1e15 && x == floor(x)) {
        snprintf(text, size, "%.0f", x);
        return text;
    }
    return vehicle_repr(x, text, size);
}

/* ------------------------------------------------------------------ values and their ranges */

int vehicle_value_in_range(const vehicle_variable *v, double x)
{
    if (!isfinite(x)) return 0;
    if (v->has_low && x < v->low) return 0;
    if (v->has_high && x > v->high) return 0;
    if (v->kind == VEHICLE_INTEGER && x != floor(x)) return 0;
    return 1;
}

static const vehicle_variable *parameter(int index)
{
    return &VEHICLE_VARIABLES[VEHICLE_VR_m_vehicle + index];   /* the parameters come first, in order */
}

int vehicle_check_parameters(const double *par, int check_combinations, char *why, size_t size)
{
    char a[64];
    for (int i = 0; i < VEHICLE_N_PARAMETERS; ++i) {
        const vehicle_variable *v = parameter(i);
        if (!vehicle_value_in_range(v, par[i])) {
            snprintf(why, size, "parameter '%s' = %s is invalid: allowed %s", v->name,
                     value_text(v, par[i], a, sizeof(a)), isfinite(par[i]) ? v->allowed : "a finite number");
            return VEHICLE_STATUS_ERROR;
        }
    }
    if (!check_combinations) return VEHICLE_STATUS_OK;
    const double mean = vehicle_mount_x_mean(par);
    if (!(par[VEHICLE_P_x_main] < mean)) {   /* castor.vehicle.VehicleParameters' rule */
        char allowed[256];
        snprintf(allowed, sizeof(allowed), VEHICLE_X_MAIN_ALLOWED, mean);
        snprintf(why, size, "parameter 'x_main' = %s is invalid: allowed %s",
                 vehicle_repr(par[VEHICLE_P_x_main], a, sizeof(a)), allowed);
        return VEHICLE_STATUS_ERROR;
    }
    return VEHICLE_STATUS_OK;
}

/* ------------------------------------------------------------------ life cycle */

static void clear(vehicle_component *c)
{
    vehicle_logger logger = c->logger;
    void *env = c->env;
    const int debug = c->debug_logging, interface = c->interface;
    char model[sizeof(c->model)];
    memcpy(model, c->model, sizeof(model));
    memset(c, 0, sizeof(*c));
    c->logger = logger;
    c->env = env;
    c->debug_logging = debug;
    c->interface = interface;
    memcpy(c->model, model, sizeof(model));
    for (int i = 0; i < VEHICLE_N_VARIABLES; ++i) {
        const vehicle_variable *v = &VEHICLE_VARIABLES[i];
        if (v->causality == VEHICLE_PARAMETER) c->par[v->index] = v->start;
        if (v->causality == VEHICLE_INPUT) c->in[v->index] = v->start;
    }
    c->phase = VEHICLE_PHASE_INSTANTIATED;
}

vehicle_component *vehicle_component_new(const char *model, int interface, vehicle_logger logger, void *env)
{
    vehicle_component *c = (vehicle_component *)calloc(1, sizeof(vehicle_component));
    if (c == NULL) return NULL;
    c->interface = interface == VEHICLE_MODEL_EXCHANGE ? VEHICLE_MODEL_EXCHANGE : VEHICLE_CO_SIMULATION;
    c->logger = logger;
    c->env = env;
    snprintf(c->model, sizeof(c->model), "%s", model != NULL && model[0] != '\0' ? model : "this model");
    clear(c);
    return c;
}

void vehicle_component_free(vehicle_component *c) { free(c); }

void vehicle_component_set_debug_logging(vehicle_component *c, int on) { c->debug_logging = on != 0; }

int vehicle_component_reset(vehicle_component *c)
{
    if (vehicle_call_allowed(c, VEHICLE_CALL_RESET)) return VEHICLE_STATUS_ERROR;
    clear(c);
    return VEHICLE_STATUS_OK;
}

int vehicle_phase(const vehicle_component *c) { return c->phase; }

int vehicle_interface(const vehicle_component *c) { return c->interface; }

double vehicle_last_successful_time(const vehicle_component *c)
{
    return vehicle_initialized(c->phase) ? c->t : c->start_time;
}

int vehicle_setup_experiment(vehicle_component *c, const vehicle_experiment *e)
{
    char a[40], b[40];
    if (vehicle_call_allowed(c, VEHICLE_CALL_SETUP)) return VEHICLE_STATUS_ERROR;
    if (e == NULL) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "no experiment given (NULL)");
        return VEHICLE_STATUS_ERROR;
    }
    if (!isfinite(e->start_time)) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "start time = %s s is invalid: allowed a finite time",
                    vehicle_repr(e->start_time, a, sizeof(a)));
        return VEHICLE_STATUS_ERROR;
    }
    if (e->has_stop_time && !(e->stop_time >= e->start_time)) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "stop time = %s s is invalid: allowed a time at or after the start "
                    "time %s s", vehicle_repr(e->stop_time, a, sizeof(a)), vehicle_repr(e->start_time, b, sizeof(b)));
        return VEHICLE_STATUS_ERROR;
    }
    if (e->has_tolerance && !(e->tolerance > 0.0 && isfinite(e->tolerance))) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "tolerance = %s is invalid: allowed a finite number > 0 (the vehicle's "
                    "fixed Runge-Kutta substeps do not use it)", vehicle_repr(e->tolerance, a, sizeof(a)));
        return VEHICLE_STATUS_ERROR;
    }
    c->start_time = e->start_time;
    c->t = e->start_time;
    c->experiment = *e;
    c->out_valid = 0;
    return VEHICLE_STATUS_OK;
}

int vehicle_enter_initialization_mode(vehicle_component *c)
{
    if (vehicle_call_allowed(c, VEHICLE_CALL_ENTER_INITIALIZATION)) return VEHICLE_STATUS_ERROR;
    c->phase = VEHICLE_PHASE_INITIALIZATION;
    return VEHICLE_STATUS_OK;
}

int vehicle_exit_initialization_mode(vehicle_component *c)
{
    char why[VEHICLE_MESSAGE_SIZE];
    if (vehicle_call_allowed(c, VEHICLE_CALL_EXIT_INITIALIZATION)) return VEHICLE_STATUS_ERROR;
    if (vehicle_check_parameters(c->par, 1, why, sizeof(why))) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "%s", why);
        c->phase = VEHICLE_PHASE_ERROR;
        c->out_valid = 0;
        return VEHICLE_STATUS_ERROR;
    }
    memset(c->x, 0, sizeof(c->x));
    c->x[VEHICLE_X_u] = c->par[VEHICLE_P_v_0];
    c->t = c->start_time;
    c->phase = c->interface == VEHICLE_MODEL_EXCHANGE ? VEHICLE_PHASE_EVENT_MODE : VEHICLE_PHASE_STEPPING;
    c->out_valid = 0;
    vehicle_log(c, VEHICLE_STATUS_OK, "initialized at t = %.9g s", c->t);
    return VEHICLE_STATUS_OK;
}

int vehicle_terminate(vehicle_component *c)
{
    if (vehicle_call_allowed(c, VEHICLE_CALL_TERMINATE)) return VEHICLE_STATUS_ERROR;
    c->phase = VEHICLE_PHASE_TERMINATED;
    return VEHICLE_STATUS_OK;
}

/* ------------------------------------------------------------------ outputs */

/* the wrenches at `since` after the inputs were set, and their rates */
static void wrenches_at(const double *in, double since, vehicle_wrenches *now, vehicle_wrenches *rates)
{
    static const int base[2] = {VEHICLE_IN_Fx_1, VEHICLE_IN_Fx_2};
    for (int k = 0; k < 2; ++k)
        for (int i = 0; i < 3; ++i) {       /* Fx, Fy, Mz, then dFx, dFy, dMz: the catalogue's order */
            rates->w[k][i] = in[base[k] + 3 + i];
            now->w[k][i] = in[base[k] + i] + rates->w[k][i] * since;
        }
}

int vehicle_outputs(const double *par, const double *in, double t, const double *x, double since, double *out,
                    char *why, size_t size)
{
    vehicle_wrenches now, rates;
    double acc[3], loads[2], motion[6];
    const int n_buffer = VEHICLE_N_OUT_BUFFER;
    static const int first[2] = {VEHICLE_OUT_v_1, VEHICLE_OUT_v_2};
    wrenches_at(in, since, &now, &rates);
    vehicle_accelerations(par, x, t, &now, in[VEHICLE_IN_M_brake], in[VEHICLE_IN_F_thrust], acc);
    for (int i = 0; i < VEHICLE_N_STATE; ++i) out[VEHICLE_OUT_X + i] = x[i];     /* X ... r: the state's order */
    out[VEHICLE_OUT_rd] = acc[2];
    vehicle_static_loads(par, loads);
    for (int k = 0; k < 2; ++k) {
        vehicle_mount_motion(par, x, acc, k + 1, motion);
        for (int i = 0; i < 6; ++i) out[first[k] + i] = motion[i];   /* v, vy, ax, ay, x, y: MOUNT_NAMES */
        out[first[k] + 6] = loads[k];
    }
    vehicle_derivatives(par, x, t, &now, in[VEHICLE_IN_M_brake], in[VEHICLE_IN_F_thrust], out + VEHICLE_N_OUTPUTS);
    for (int i = 0; i < n_buffer; ++i)
        if (!isfinite(out[i])) {
            snprintf(why, size, "output '%s' is not finite at t = %.9g s",
                     VEHICLE_VARIABLES[VEHICLE_VR_X + i].name, t);
            return VEHICLE_STATUS_ERROR;
        }
    return VEHICLE_STATUS_OK;
}

/* out[] of the current parameters, inputs and state (before initialization: the initial state of these
 * parameters at the start time, the parameters checked first) */
static int fresh_outputs(vehicle_component *c)
{
    char why[VEHICLE_MESSAGE_SIZE];
    if (c->out_valid) return VEHICLE_STATUS_OK;
    if (vehicle_initialized(c->phase)) {
        if (vehicle_outputs(c->par, c->in, c->t, c->x, c->since, c->out, why, sizeof(why))) {
            vehicle_log(c, VEHICLE_STATUS_ERROR, "%s", why);
            return VEHICLE_STATUS_ERROR;
        }
    } else {
        double x0[VEHICLE_N_STATE] = {0.0};
        x0[VEHICLE_X_u] = c->par[VEHICLE_P_v_0];
        if (vehicle_check_parameters(c->par, 1, why, sizeof(why))
            || vehicle_outputs(c->par, c->in, c->start_time, x0, c->since, c->out, why, sizeof(why))) {
            vehicle_log(c, VEHICLE_STATUS_ERROR, "outputs before initialization: %s", why);
            return VEHICLE_STATUS_ERROR;
        }
    }
    c->out_valid = 1;
    return VEHICLE_STATUS_OK;
}

/* ------------------------------------------------------------------ set and get */

static const vehicle_variable *lookup(vehicle_component *c, unsigned vr, int kind)
{
    if (vr >= VEHICLE_N_VARIABLES) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "valueReference %u is not a variable of %s (allowed 0 to %d)", vr,
                    c->model, VEHICLE_N_VARIABLES - 1);
        return NULL;
    }
    const vehicle_variable *v = &VEHICLE_VARIABLES[vr];
    if (v->kind != kind) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "variable '%s' (valueReference %u) is not of type %s", v->name, vr,
                    KIND_NAMES[kind]);
        return NULL;
    }
    return v;
}

/* all values are checked before any is set (a refused call changes nothing) */
static int set_values(vehicle_component *c, int kind, const unsigned *vr, size_t n, const double *value)
{
    char a[64], b[128];
    if (vehicle_call_allowed(c, VEHICLE_CALL_SET)) return VEHICLE_STATUS_ERROR;
    if (n > 0 && (vr == NULL || value == NULL)) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "NULL value reference or value array for %lu values", (unsigned long)n);
        return VEHICLE_STATUS_ERROR;
    }
    for (size_t i = 0; i < n; ++i) {
        const vehicle_variable *v = lookup(c, vr[i], kind);
        if (v == NULL) return VEHICLE_STATUS_ERROR;
        if (v->causality == VEHICLE_OUTPUT || v->causality == VEHICLE_LOCAL) {
            vehicle_log(c, VEHICLE_STATUS_ERROR, "variable '%s' is %s: it cannot be set", v->name,
                        v->causality == VEHICLE_OUTPUT ? "an output" : "a derivative");
            return VEHICLE_STATUS_ERROR;
        }
        if (v->causality == VEHICLE_PARAMETER && !(CALLS[VEHICLE_CALL_SET_PARAMETER].allowed & (1u << c->phase))) {
            vehicle_log(c, VEHICLE_STATUS_ERROR, "parameter '%s' is fixed: it can be set only before initialization "
                        "ends (in: %s), not in state '%s'", v->name,
                        phases_text(CALLS[VEHICLE_CALL_SET_PARAMETER].allowed, b, sizeof(b)), PHASE_NAMES[c->phase]);
            return VEHICLE_STATUS_ERROR;
        }
        if (!vehicle_value_in_range(v, value[i])) {
            vehicle_log(c, VEHICLE_STATUS_ERROR, "%s '%s' = %s is invalid: allowed %s", CAUSALITY_NAMES[v->causality],
                        v->name, value_text(v, value[i], a, sizeof(a)),
                        isfinite(value[i]) ? v->allowed : "a finite number");
            return VEHICLE_STATUS_ERROR;
        }
    }
    for (size_t i = 0; i < n; ++i) {
        const vehicle_variable *v = &VEHICLE_VARIABLES[vr[i]];
        if (v->causality == VEHICLE_PARAMETER) {
            c->par[v->index] = value[i];
        } else {
            c->in[v->index] = value[i];
            c->since = 0.0;          /* the wrenches' held signal starts again from the values set */
        }
        c->out_valid = 0;
    }
    return VEHICLE_STATUS_OK;
}

static int get_values(vehicle_component *c, int kind, const unsigned *vr, size_t n, double *value)
{
    if (vehicle_call_allowed(c, VEHICLE_CALL_GET)) return VEHICLE_STATUS_ERROR;
    if (n > 0 && (vr == NULL || value == NULL)) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "NULL value reference or value array for %lu values", (unsigned long)n);
        return VEHICLE_STATUS_ERROR;
    }
    int outputs_needed = 0;
    for (size_t i = 0; i < n; ++i) {
        const vehicle_variable *v = lookup(c, vr[i], kind);
        if (v == NULL) return VEHICLE_STATUS_ERROR;
        outputs_needed |= v->causality == VEHICLE_OUTPUT || v->causality == VEHICLE_LOCAL;
    }
    if (outputs_needed && fresh_outputs(c)) return VEHICLE_STATUS_ERROR;
    for (size_t i = 0; i < n; ++i) {
        const vehicle_variable *v = &VEHICLE_VARIABLES[vr[i]];
        value[i] = v->causality == VEHICLE_PARAMETER ? c->par[v->index]
                 : v->causality == VEHICLE_INPUT ? c->in[v->index] : c->out[v->index];
    }
    return VEHICLE_STATUS_OK;
}

int vehicle_set_real(vehicle_component *c, const unsigned *vr, size_t n, const double *value)
{
    return set_values(c, VEHICLE_REAL, vr, n, value);
}

int vehicle_get_real(vehicle_component *c, const unsigned *vr, size_t n, double *value)
{
    return get_values(c, VEHICLE_REAL, vr, n, value);
}

/* Integer values pass through double (exact for every int) */
int vehicle_set_integer(vehicle_component *c, const unsigned *vr, size_t n, const int *value)
{
    if (n > 0 && value == NULL) return set_values(c, VEHICLE_INTEGER, vr, n, NULL);
    double local[8] = {0.0}, *x = n <= 8 ? local : (double *)calloc(n, sizeof(double));
    if (x == NULL) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "out of memory for %lu values", (unsigned long)n);
        return VEHICLE_STATUS_ERROR;
    }
    for (size_t i = 0; i < n; ++i) x[i] = (double)value[i];
    const int status = set_values(c, VEHICLE_INTEGER, vr, n, x);
    if (x != local) free(x);
    return status;
}

int vehicle_get_integer(vehicle_component *c, const unsigned *vr, size_t n, int *value)
{
    if (n > 0 && value == NULL) return get_values(c, VEHICLE_INTEGER, vr, n, NULL);
    double local[8] = {0.0}, *x = n <= 8 ? local : (double *)calloc(n, sizeof(double));
    if (x == NULL) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "out of memory for %lu values", (unsigned long)n);
        return VEHICLE_STATUS_ERROR;
    }
    const int status = get_values(c, VEHICLE_INTEGER, vr, n, x);
    if (status == VEHICLE_STATUS_OK)
        for (size_t i = 0; i < n; ++i) value[i] = (int)x[i];
    if (x != local) free(x);
    return status;
}

int vehicle_no_values(vehicle_component *c, const unsigned *vr, size_t n, const char *kind)
{
    if (n == 0) return VEHICLE_STATUS_OK;
    vehicle_log(c, VEHICLE_STATUS_ERROR, "valueReference %u is not a %s variable (%s has none)",
                vr != NULL ? vr[0] : 0u, kind, c->model);
    return VEHICLE_STATUS_ERROR;
}

/* ------------------------------------------------------------------ the step */

int vehicle_do_step(vehicle_component *c, double current_time, double step_size)
{
    char a[40], b[40], d[40];
    if (vehicle_call_allowed(c, VEHICLE_CALL_STEP)) return VEHICLE_STATUS_ERROR;
    const double t = c->t;
    const double tolerance = TIME_TOLERANCE_ULPS * DBL_EPSILON * fmax(fabs(t), fabs(current_time));
    if (!(fabs(current_time - t) <= tolerance)) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "the step's start time = %.17g s, but the model is at t = %.17g s "
                    "(allowed within %.3g s; a master goes back only by restoring a saved state)",
                    current_time, t, tolerance);
        return VEHICLE_STATUS_ERROR;
    }
    if (!(step_size > 0.0 && isfinite(step_size)) || !(current_time + step_size > t)
        || !(step_size / VEHICLE_SUBSTEP <= VEHICLE_MAX_SUBSTEPS)) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "step size = %s s at t = %s s is invalid: allowed > 0, large enough "
                    "to advance the model's time, and <= %g s", vehicle_repr(step_size, a, sizeof(a)),
                    vehicle_repr(current_time, b, sizeof(b)), VEHICLE_MAX_SUBSTEPS * VEHICLE_SUBSTEP);
        return VEHICLE_STATUS_ERROR;
    }
    const double stop = c->experiment.stop_time;
    if (c->experiment.has_stop_time
        && current_time + step_size > stop + fmax(STOP_TIME_TOLERANCE * step_size, tolerance)) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "the step from t = %s s over %s s ends past the experiment's stopTime = "
                    "%s s: allowed steps that end at or before it", vehicle_repr(current_time, a, sizeof(a)),
                    vehicle_repr(step_size, b, sizeof(b)), vehicle_repr(stop, d, sizeof(d)));
        return VEHICLE_STATUS_ERROR;
    }
    vehicle_wrenches now, rates;
    double x[VEHICLE_N_STATE];
    wrenches_at(c->in, c->since, &now, &rates);
    memcpy(x, c->x, sizeof(x));
    /* from current_time, as Vehicle.fmu (equal to the model's time within the tolerance above) */
    vehicle_rk4_step(c->par, x, current_time, step_size, &now, &rates, c->in[VEHICLE_IN_M_brake],
                     c->in[VEHICLE_IN_F_thrust], vehicle_substeps(step_size));
    int finite = 1;
    for (int i = 0; i < VEHICLE_N_STATE; ++i) finite = finite && isfinite(x[i]);
    if (!finite || !(x[VEHICLE_X_u] > 0.0)) {
        c->failed = 1;
        c->phase = VEHICLE_PHASE_STEP_FAILED;
        c->out_valid = 0;
        vehicle_log(c, VEHICLE_STATUS_DISCARD, "the vehicle's state left its range in the step from t = %.9g s "
                    "(forward speed %.4g m/s; allowed > 0): the model stays at t = %.9g s; restore an FMU state "
                    "or reset it", current_time, x[VEHICLE_X_u], c->t);
        return VEHICLE_STATUS_DISCARD;
    }
    memcpy(c->x, x, sizeof(x));
    c->t = current_time + step_size;
    c->since += step_size;
    c->out_valid = 0;
    return VEHICLE_STATUS_OK;
}

/* ------------------------------------------------------------------ Model Exchange */

/* n values at p: VEHICLE_STATUS_OK, or an error naming what was expected */
static int array_ok(vehicle_component *c, const void *p, size_t n, size_t expected, const char *what)
{
    if (n != expected) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "%lu %s is invalid: allowed %lu", (unsigned long)n, what,
                    (unsigned long)expected);
        return VEHICLE_STATUS_ERROR;
    }
    if (n > 0 && p == NULL) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "NULL array for %lu %s", (unsigned long)n, what);
        return VEHICLE_STATUS_ERROR;
    }
    return VEHICLE_STATUS_OK;
}

/* the time: the wrenches' held signal runs on with it (as over a step) */
int vehicle_set_time(vehicle_component *c, double t)
{
    char a[40], b[40];
    if (vehicle_call_allowed(c, VEHICLE_CALL_SET_TIME)) return VEHICLE_STATUS_ERROR;
    if (!(isfinite(t) && t >= c->start_time)) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "time = %s s is invalid: allowed a finite time at or after the start "
                    "time %s s", vehicle_repr(t, a, sizeof(a)), vehicle_repr(c->start_time, b, sizeof(b)));
        return VEHICLE_STATUS_ERROR;
    }
    c->since = fmax(0.0, c->since + (t - c->t));
    c->t = t;
    c->out_valid = 0;
    return VEHICLE_STATUS_OK;
}

int vehicle_set_states(vehicle_component *c, const double *x, size_t n)
{
    char a[40];
    if (vehicle_call_allowed(c, VEHICLE_CALL_SET_STATES)
        || array_ok(c, x, n, VEHICLE_N_STATE, "continuous states")) return VEHICLE_STATUS_ERROR;
    for (size_t i = 0; i < n; ++i)
        if (!isfinite(x[i])) {
            vehicle_log(c, VEHICLE_STATUS_ERROR, "state '%s' = %s is invalid: allowed a finite number",
                        VEHICLE_VARIABLES[VEHICLE_VR_X + i].name, vehicle_repr(x[i], a, sizeof(a)));
            return VEHICLE_STATUS_ERROR;
        }
    memcpy(c->x, x, sizeof(c->x));
    c->out_valid = 0;
    return VEHICLE_STATUS_OK;
}

int vehicle_get_states(vehicle_component *c, double *x, size_t n)
{
    if (vehicle_call_allowed(c, VEHICLE_CALL_GET) || array_ok(c, x, n, VEHICLE_N_STATE, "continuous states"))
        return VEHICLE_STATUS_ERROR;
    if (vehicle_initialized(c->phase)) {
        memcpy(x, c->x, sizeof(c->x));
    } else {        /* the initial state of these parameters */
        memset(x, 0, n * sizeof(double));
        x[VEHICLE_X_u] = c->par[VEHICLE_P_v_0];
    }
    return VEHICLE_STATUS_OK;
}

/* der(X) ... der(r) at the current time, state and inputs; the forward speed must be in the model's range */
int vehicle_get_derivatives(vehicle_component *c, double *dx, size_t n)
{
    char a[40];
    if (vehicle_call_allowed(c, VEHICLE_CALL_GET) || array_ok(c, dx, n, VEHICLE_N_STATE, "derivatives"))
        return VEHICLE_STATUS_ERROR;
    if (vehicle_initialized(c->phase) && !(c->x[VEHICLE_X_u] > 0.0)) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "the forward speed u = %s m/s at t = %.9g s is outside the model's "
                    "range (allowed > 0)", vehicle_repr(c->x[VEHICLE_X_u], a, sizeof(a)), c->t);
        return VEHICLE_STATUS_ERROR;
    }
    if (fresh_outputs(c)) return VEHICLE_STATUS_ERROR;
    memcpy(dx, c->out + VEHICLE_N_OUTPUTS, n * sizeof(double));
    return VEHICLE_STATUS_OK;
}

int vehicle_get_nominals(vehicle_component *c, double *x, size_t n)
{
    if (vehicle_call_allowed(c, VEHICLE_CALL_GET) || array_ok(c, x, n, VEHICLE_N_STATE, "nominal values"))
        return VEHICLE_STATUS_ERROR;
    for (size_t i = 0; i < n; ++i) x[i] = 1.0;
    return VEHICLE_STATUS_OK;
}

int vehicle_get_event_indicators(vehicle_component *c, double *z, size_t n)
{
    if (vehicle_call_allowed(c, VEHICLE_CALL_GET) || array_ok(c, z, n, 0, "event indicators (the vehicle is smooth)"))
        return VEHICLE_STATUS_ERROR;
    return VEHICLE_STATUS_OK;
}

int vehicle_enter_event_mode(vehicle_component *c)
{
    if (vehicle_call_allowed(c, VEHICLE_CALL_ENTER_EVENT_MODE)) return VEHICLE_STATUS_ERROR;
    c->phase = VEHICLE_PHASE_EVENT_MODE;
    return VEHICLE_STATUS_OK;
}

/* no discrete state, no time event: the iteration ends at once */
int vehicle_new_discrete_states(vehicle_component *c)
{
    return vehicle_call_allowed(c, VEHICLE_CALL_NEW_DISCRETE_STATES);
}

int vehicle_enter_continuous_time_mode(vehicle_component *c)
{
    if (vehicle_call_allowed(c, VEHICLE_CALL_ENTER_CONTINUOUS_TIME_MODE)) return VEHICLE_STATUS_ERROR;
    c->phase = VEHICLE_PHASE_CONTINUOUS_TIME_MODE;
    return VEHICLE_STATUS_OK;
}

/* the state the host's integrator reached must be in the model's range (as a co-simulation step's) */
int vehicle_completed_integrator_step(vehicle_component *c)
{
    char a[40];
    if (vehicle_call_allowed(c, VEHICLE_CALL_COMPLETED_INTEGRATOR_STEP)) return VEHICLE_STATUS_ERROR;
    if (!(c->x[VEHICLE_X_u] > 0.0)) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "the vehicle's state left its range at t = %.9g s (forward speed %s "
                    "m/s; allowed > 0)", c->t, vehicle_repr(c->x[VEHICLE_X_u], a, sizeof(a)));
        return VEHICLE_STATUS_ERROR;
    }
    return VEHICLE_STATUS_OK;
}
