/* Saved FMU states: a small record, written and read field by field, and validated before
 * anything of the instance changes (docs/fmu_interface.md, "Saved states").
 *
 *   header:  CASTOR-FMU-STATE (16 bytes) | format version (u32) | payload size (u32) | CRC-32 of the
 *            payload (u32, zlib's)
 *   payload: per field of CASTOR_STATE_FIELDS, in order: index (u16) | dtype (u8) | 0 (u8) |
 *            count (u32) | count values (f64, i32 or u8)
 *
 * All numbers are little-endian. The reader requires exactly the schema's fields, types and
 * counts (the integrator's arrays sized by the state size the parameters give), then bounds
 * every value by what a run produces (docs/fmu_interface.md, "Saved states", field by field):
 * enumerations and flags that agree, parameters and inputs in their catalogue ranges (and the
 * parameters' combinations once the model runs), finite and ordered times, a state within the
 * model's range, the support's travel and the impulses within what the input ranges cause, an
 * integrator as a restart leaves it or whose last step, taken again, gives its stages, state and
 * next step size, finite outputs at its time. The checksum finds accidents, not attacks: a
 * re-signed crafted blob still has to pass every check, and a state that passes them is one the
 * model could be in.
 */
#define CASTOR_COMPONENT_INTERNAL
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "castor_libm.h"
#include "castor_component.h"

#define HEADER_SIZE (CASTOR_STATE_MAGIC_SIZE + 12)
#define FIELD_HEADER_SIZE 8

static uint32_t crc32(const unsigned char *data, size_t size)
{
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < size; ++i) crc = CASTOR_CRC32_TABLE[(crc ^ data[i]) & 0xFFu] ^ (crc >> 8);
    return crc ^ 0xFFFFFFFFu;
}

static void put_u32(unsigned char *p, uint32_t x)
{
    for (int i = 0; i < 4; ++i) p[i] = (unsigned char)(x >> (8 * i));
}

static uint32_t get_u32(const unsigned char *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

/* ------------------------------------------------------------------ writing */

typedef struct {
    unsigned char *p;     /* NULL: only count the size */
    size_t at;
    int field;            /* the field being written */
    int wrong;            /* a writer of another dtype than the schema's was used (a bug) */
} writer;

static void put(writer *w, const void *data, size_t size)
{
    if (w->p) memcpy(w->p + w->at, data, size);
    w->at += size;
}

static void begin(writer *w, int field, uint32_t count)
{
    unsigned char h[FIELD_HEADER_SIZE] = {(unsigned char)field, (unsigned char)(field >> 8),
                                          (unsigned char)CASTOR_STATE_FIELDS[field].dtype, 0};
    put_u32(h + 4, count);
    w->field = field;
    put(w, h, sizeof(h));
}

static void put_f64(writer *w, const double *x, int count)
{
    if (CASTOR_STATE_FIELDS[w->field].dtype != CASTOR_F64) w->wrong = 1;
    for (int k = 0; k < count; ++k) {
        uint64_t bits;
        unsigned char b[8];
        memcpy(&bits, &x[k], 8);
        for (int i = 0; i < 8; ++i) b[i] = (unsigned char)(bits >> (8 * i));
        put(w, b, 8);
    }
}

static void put_i32(writer *w, int x)
{
    unsigned char b[4];
    if (CASTOR_STATE_FIELDS[w->field].dtype != CASTOR_I32) w->wrong = 1;
    put_u32(b, (uint32_t)x);
    put(w, b, 4);
}

static void put_u8(writer *w, const unsigned char *x, int count)
{
    if (CASTOR_STATE_FIELDS[w->field].dtype != CASTOR_U8) w->wrong = 1;
    put(w, x, (size_t)count);
}

static void put_flag(writer *w, int flag)
{
    const unsigned char b = flag != 0;
    put_u8(w, &b, 1);
}

static int state_n(const castor_component *c) { return c->has_sim ? c->sim.model.L.n : 0; }

static uint32_t field_count(int field, int n)
{
    const castor_state_field *f = &CASTOR_STATE_FIELDS[field];
    return f->count ? (uint32_t)f->count : (uint32_t)(f->per_state * n);
}

static void write_payload(writer *w, const castor_component *c)
{
    const int n = state_n(c);
    const castor_dop853 *d = &c->sim.dop;
    static const double zero = 0.0, no_rates[CASTOR_N_INPUTS] = {0.0};
    const int sim = c->has_sim;
    for (int i = 0; i < CASTOR_N_STATE_FIELDS; ++i) {
        begin(w, i, field_count(i, n));
        switch (i) {
        case CASTOR_FIELD_phase: put_i32(w, c->phase); break;
        case CASTOR_FIELD_start_time: put_f64(w, &c->start_time, 1); break;
        case CASTOR_FIELD_parameters: put_f64(w, c->par, CASTOR_N_PARAMETERS); break;
        case CASTOR_FIELD_changed: put_u8(w, c->changed, CASTOR_N_PARAMETERS); break;
        case CASTOR_FIELD_inputs: put_f64(w, c->in, CASTOR_N_INPUTS); break;
        case CASTOR_FIELD_last_inputs: put_f64(w, c->last_inputs, CASTOR_N_INPUTS); break;
        case CASTOR_FIELD_inputs_set: put_u8(w, c->inputs_set, CASTOR_N_INPUTS); break;
        case CASTOR_FIELD_input_rates: put_f64(w, c->rate, CASTOR_N_INPUTS); break;
        case CASTOR_FIELD_failed: put_flag(w, c->failed); break;
        case CASTOR_FIELD_lifted_off: put_flag(w, c->lifted_off); break;
        case CASTOR_FIELD_impulse: put_f64(w, c->impulse, 2); break;
        case CASTOR_FIELD_pending_impulse: put_f64(w, c->pending_impulse, 2); break;
        case CASTOR_FIELD_n_state: put_i32(w, n); break;
        case CASTOR_FIELD_time: put_f64(w, sim ? &c->sim.t : &zero, 1); break;
        case CASTOR_FIELD_state: put_f64(w, c->sim.s, n); break;
        case CASTOR_FIELD_held_t0: put_f64(w, sim ? &c->sim.held_t0 : &zero, 1); break;
        case CASTOR_FIELD_held_inputs: put_f64(w, sim ? c->sim.held : c->in, CASTOR_N_INPUTS); break;
        case CASTOR_FIELD_held_x_support: put_f64(w, sim ? &c->sim.held_x_support : &zero, 1); break;
        case CASTOR_FIELD_held_rates: put_f64(w, sim ? c->sim.held_rate : no_rates, CASTOR_N_INPUTS); break;
        case CASTOR_FIELD_n_rhs: put_f64(w, sim ? &d->nfev : &zero, 1); break;
        case CASTOR_FIELD_solver_started: put_flag(w, sim && d->started); break;
        case CASTOR_FIELD_solver_stepped: put_flag(w, sim && d->stepped); break;
        case CASTOR_FIELD_dense_valid: put_flag(w, sim && d->dense_valid); break;
        case CASTOR_FIELD_solver_t: put_f64(w, sim ? &d->t : &zero, 1); break;
        case CASTOR_FIELD_solver_t_old: put_f64(w, sim ? &d->t_old : &zero, 1); break;
        case CASTOR_FIELD_h_abs: put_f64(w, sim ? &d->h_abs : &zero, 1); break;
        case CASTOR_FIELD_h_previous: put_f64(w, sim ? &d->h_previous : &zero, 1); break;
        case CASTOR_FIELD_t_bound: put_f64(w, sim ? &d->t_bound : &zero, 1); break;
        case CASTOR_FIELD_y: put_f64(w, d->y, n); break;
        case CASTOR_FIELD_f: put_f64(w, d->f, n); break;
        case CASTOR_FIELD_y_old: put_f64(w, d->y_old, n); break;
        case CASTOR_FIELD_K: put_f64(w, d->K, CASTOR_DOP_STAGES_EXTENDED * n); break;
        case CASTOR_FIELD_F: put_f64(w, d->F, CASTOR_DOP_INTERPOLATOR_POWER * n); break;
        default: w->wrong = 1;
        }
    }
}

size_t castor_state_size(const castor_component *c)
{
    writer w = {NULL, 0, 0, 0};
    write_payload(&w, c);
    return HEADER_SIZE + w.at;
}

int castor_state_save(castor_component *c, unsigned char *bytes, size_t size)
{
    if (castor_call_allowed(c, CASTOR_CALL_SAVE)) return CASTOR_STATUS_ERROR;
    const size_t needed = castor_state_size(c);
    if (bytes == NULL || size < needed) {
        castor_log(c, CASTOR_STATUS_ERROR, "the buffer holds %lu bytes, the state needs %lu",
                   (unsigned long)(bytes == NULL ? 0 : size), (unsigned long)needed);
        return CASTOR_STATUS_ERROR;
    }
    writer w = {bytes + HEADER_SIZE, 0, 0, 0};
    write_payload(&w, c);
    if (w.wrong) {
        castor_log(c, CASTOR_STATUS_ERROR, "the state writer disagrees with its schema (field %d)",
                   w.field);
        return CASTOR_STATUS_ERROR;
    }
    memcpy(bytes, CASTOR_STATE_MAGIC, CASTOR_STATE_MAGIC_SIZE);
    put_u32(bytes + CASTOR_STATE_MAGIC_SIZE, CASTOR_STATE_FORMAT_VERSION);
    put_u32(bytes + CASTOR_STATE_MAGIC_SIZE + 4, (uint32_t)w.at);
    put_u32(bytes + CASTOR_STATE_MAGIC_SIZE + 8, crc32(bytes + HEADER_SIZE, w.at));
    return CASTOR_STATUS_OK;
}

/* ------------------------------------------------------------------ reading */

typedef struct {
    const unsigned char *p;
    size_t size, at;
    char *why;            /* the reason of a refusal */
    size_t why_size;
} reader;

static const char *const DTYPE_NAMES[] = {"f64", "i32", "u8"};
static const size_t DTYPE_SIZES[] = {8, 4, 1};

/* the next field's header, which must be field `field` with `count` values; 0 or 1 (refused) */
static int expect(reader *r, int field, uint32_t count)
{
    const castor_state_field *f = &CASTOR_STATE_FIELDS[field];
    if (r->size - r->at < FIELD_HEADER_SIZE) {
        snprintf(r->why, r->why_size, "the record ends before field '%s'", f->name);
        return 1;
    }
    const unsigned char *h = r->p + r->at;
    const unsigned index = (unsigned)h[0] | (unsigned)h[1] << 8, dtype = h[2];
    const uint32_t got = get_u32(h + 4);
    if (index != (unsigned)field || dtype != (unsigned)f->dtype || h[3] != 0 || got != count) {
        snprintf(r->why, r->why_size, "field %d is not '%s' of %s[%u] (it declares field %u, type %u, %u values)",
                 field, f->name, DTYPE_NAMES[f->dtype], (unsigned)count, index, dtype, (unsigned)got);
        return 1;
    }
    r->at += FIELD_HEADER_SIZE;
    if ((r->size - r->at) / DTYPE_SIZES[f->dtype] < count) {
        snprintf(r->why, r->why_size, "the record ends inside field '%s'", f->name);
        return 1;
    }
    return 0;
}

static int get_f64(reader *r, int field, double *x, int count)
{
    if (expect(r, field, (uint32_t)count)) return 1;
    for (int k = 0; k < count; ++k) {
        uint64_t bits = 0;
        for (int i = 0; i < 8; ++i) bits |= (uint64_t)r->p[r->at + i] << (8 * i);
        memcpy(&x[k], &bits, 8);
        r->at += 8;
    }
    return 0;
}

static int get_i32(reader *r, int field, int *x)
{
    if (expect(r, field, 1)) return 1;
    *x = (int)get_u32(r->p + r->at);
    r->at += 4;
    return 0;
}

static int get_u8(reader *r, int field, unsigned char *x, int count)
{
    if (expect(r, field, (uint32_t)count)) return 1;
    memcpy(x, r->p + r->at, (size_t)count);
    r->at += (size_t)count;
    for (int k = 0; k < count; ++k)
        if (x[k] > 1) {
            snprintf(r->why, r->why_size, "field '%s' holds %u where only 0 or 1 is allowed",
                     CASTOR_STATE_FIELDS[field].name, (unsigned)x[k]);
            return 1;
        }
    return 0;
}

static int get_flag(reader *r, int field, int *flag)
{
    unsigned char b;
    if (get_u8(r, field, &b, 1)) return 1;
    *flag = b;
    return 0;
}

static int refuse(reader *r, const char *reason)
{
    snprintf(r->why, r->why_size, "%s", reason);
    return 1;
}

static int inputs_valid(reader *r, const double *in, const char *field)
{
    for (int i = 0; i < CASTOR_N_VARIABLES; ++i) {
        const castor_variable *v = &CASTOR_VARIABLES[i];
        if (v->group == CASTOR_IN_INPUTS && !castor_value_in_range(v, in[v->index])) {
            snprintf(r->why, r->why_size, "field '%s' holds input '%s' outside its range", field, v->name);
            return 0;
        }
    }
    return 1;
}

/* field `name` holds only finite numbers; else 1 with the reason */
static int finite_field(reader *r, const char *name, const double *x, int count)
{
    for (int k = 0; k < count; ++k)
        if (!isfinite(x[k])) {
            snprintf(r->why, r->why_size, "field '%s' holds a non-finite value at [%d]", name, k);
            return 1;
        }
    return 0;
}

/* the largest difference between a and b relative to their size */
static double relative_gap(const double *a, const double *b, int n)
{
    double gap = 0.0;
    for (int i = 0; i < n; ++i) gap = fmax(gap, fabs(a[i] - b[i]) / (1.0 + fmax(fabs(a[i]), fabs(b[i]))));
    return gap;
}

/* the catalogue's variable of group `group` and index `index` */
static const castor_variable *variable(int group, int index)
{
    for (int i = 0; i < CASTOR_N_VARIABLES; ++i)
        if (CASTOR_VARIABLES[i].group == group && CASTOR_VARIABLES[i].index == index) return &CASTOR_VARIABLES[i];
    return NULL;
}

/* 1 when the rates are finite and 0 for every input of the support's motion (only the inputs held
 * constant ramp, castor_set_input_derivatives); else 0 with the reason */
static int rates_valid(reader *r, const double *rate, const char *field)
{
    static const int is_motion[CASTOR_N_INPUTS] = CASTOR_INPUT_IS_MOTION;
    if (finite_field(r, field, rate, CASTOR_N_INPUTS)) return 0;
    for (int i = 0; i < CASTOR_N_INPUTS; ++i)
        if (is_motion[i] && rate[i] != 0.0) {
            snprintf(r->why, r->why_size, "field '%s' holds a rate for input '%s' of the support's motion (allowed "
                     "0: the motion's rates are inputs of their own)", field, variable(CASTOR_IN_INPUTS, i)->name);
            return 0;
        }
    return 1;
}

/* the largest |value| an input's range allows */
static double input_bound(int index)
{
    const castor_variable *v = variable(CASTOR_IN_INPUTS, index);
    return fmax(fabs(v->low), fabs(v->high));
}

static int all_zero(const double *x, int count)
{
    for (int k = 0; k < count; ++k)
        if (x[k] != 0.0) return 0;
    return 1;
}

/* The held inputs' reach over T [s] since the start: V the largest support speed the input ranges
 * allow, |(v, vy_support)|, and A the largest change of its velocity per second the held inputs give
 * (castor_sim_inputs_at: ax_support + r_support vy_support forward, ay_support - r_support v sideways).
 * Each step restarts the held signal from values set in their ranges, so the speed stays below
 * V + A T and the support point travels at most V T + A T^2 / 2. */
static void support_reach(double T, double *speed, double *travel)
{
    const double v = input_bound(CASTOR_IN_v), vy = input_bound(CASTOR_IN_vy_support);
    const double r = input_bound(CASTOR_IN_r_support);
    const double a_f = input_bound(CASTOR_IN_ax_support) + r * vy, a_s = input_bound(CASTOR_IN_ay_support) + r * v;
    const double V = hypot(v, vy), A = hypot(a_f, a_s);
    *speed = V + A * T;
    *travel = V * T + 0.5 * A * T * T;
}

#define GRID_STEPS 26         /* the steer samples of the impulse bound (every 0.1 rad) */
#define GRID_CAMBER_STEPS 8   /* the camber's, when free (every 0.325 rad: the inertia varies little with it) */
#define GRID_MARGIN 2.0        /* for the impulse per unit jump between the samples */

/* the impulses [N s] of unit jumps at the configuration of s: gains[0] = |J| per m/s of the support
 * velocity's forward plus lateral jumps (|J_f| + |J_s|), gains[1] = |J| per rad/s of yaw rate; 1 when the
 * constraints there are singular (no jump is possible) */
static int jump_gains(const castor_sim *S, const double *s, double *gains)
{
    castor_inputs u, w;
    double x[CASTOR_MAX_STATE], J[2];
    castor_sim_inputs_at(S, S->t, &u);
    gains[0] = gains[1] = 0.0;
    for (int k = 0; k < 3; ++k) {
        w = u;
        if (k == 0) w.v += 1.0;
        else if (k == 1) w.vy_support += 1.0;
        else w.r_support += 1.0;
        memcpy(x, s, sizeof(x));
        if (castor_jump(&S->model, &u, &w, x, J)) return 1;
        gains[k == 2] += hypot(J[0], J[1]);
    }
    return 0;
}

/* The largest impulse of the castor on the support [N s] that input jumps within the catalogue's
 * ranges can cause by the record's time (docs/fmu_interface.md, "Saved states"). At a configuration a
 * jump's impulse (castor_jump: the multipliers of the mass-weighted projection) is linear in the jump of
 * the support point's velocity and of the support's yaw rate: |J| <= g_v |dv| + g_r |dr| with g the
 * impulses of unit jumps. The velocity before a jump is at most V + A T (support_reach), after it at
 * most V: |dv| <= 2 (V + A T); the yaw rate likewise |dr| <= 2 (r_max + rd_max T), doubled again for
 * a heading jump, which turns the yaw terms of the kept momentum. Several jumps at one time add up to
 * the jump from the first inputs to the last (the projection is linear there). The impulse held from
 * the last step's start was made at an earlier configuration: g is the largest over the steer range
 * (and the camber's, when free) sampled on a grid, and at the record's own, times GRID_MARGIN. */
static double impulse_bound(const castor_sim *S, double T)
{
    const castor_partition *L = &S->model.L;
    double speed, travel, g[2], x[CASTOR_MAX_STATE], g_v = 0.0, g_r = 0.0;
    support_reach(T, &speed, &travel);
    const double dv = 2.0 * speed;
    const double dr = 4.0 * (input_bound(CASTOR_IN_r_support) + input_bound(CASTOR_IN_rd_support) * T);
    if (!jump_gains(S, S->s, g)) {
        g_v = g[0];
        g_r = g[1];
    }
    for (int a = 0; a <= GRID_STEPS; ++a)
        for (int b = 0; b <= (L->i_psi >= 0 ? GRID_CAMBER_STEPS : 0); ++b) {
            memcpy(x, S->s, sizeof(x));
            x[L->i_delta] = CASTOR_MAX_ANGLE * (2.0 * a / GRID_STEPS - 1.0);
            if (L->i_psi >= 0) x[L->i_psi] = CASTOR_MAX_ANGLE * (2.0 * b / GRID_CAMBER_STEPS - 1.0);
            if (jump_gains(S, x, g)) continue;
            g_v = fmax(g_v, g[0]);
            g_r = fmax(g_r, g[1]);
        }
    return GRID_MARGIN * (g_v * dv + g_r * dr);
}

/* how far the solver's recorded stages may lie from its last step taken again (other platforms'
 * libm round the right-hand side differently in the last bits; held inputs that continue the signal
 * agree to 1e-12); and the slack on its error norm and next step size */
#define REPLAY_AGREEMENT 1e-9
#define REPLAY_SLACK 1e-6

/* how far a saved state may lie from the solver's own (the same computation on another platform's
 * libm differs in the last bits; a crafted one by far more) */
#define STATE_AGREEMENT 1e-9

/* decode and validate into *c (a scratch copy); 0, or 1 with the reason in r->why. Every refusal
 * names the fields it found wrong or in disagreement. */
static int read_state(reader *r, castor_component *c)
{
    int n = 0, started = 0, stepped = 0, dense_valid = 0;
    double t = 0.0, held_t0 = 0.0, held_x_support = 0.0, nfev = 0.0, d_t = 0.0, t_old = 0.0, h_abs = 0.0, h_previous = 0.0,
           t_bound = 0.0;
    castor_dop853 *d = &c->sim.dop;
    if (get_i32(r, CASTOR_FIELD_phase, &c->phase)) return 1;
    if (c->phase < CASTOR_PHASE_INSTANTIATED || c->phase > CASTOR_PHASE_CONTINUOUS_TIME_MODE) {
        snprintf(r->why, r->why_size, "field 'phase' = %d is not a phase of the component (allowed %d to %d)",
                 c->phase, CASTOR_PHASE_INSTANTIATED, CASTOR_PHASE_CONTINUOUS_TIME_MODE);
        return 1;
    }
    if (get_f64(r, CASTOR_FIELD_start_time, &c->start_time, 1)) return 1;
    if (!isfinite(c->start_time)) return refuse(r, "field 'start_time' is not finite");
    if (get_f64(r, CASTOR_FIELD_parameters, c->par, CASTOR_N_PARAMETERS)) return 1;
    if (get_u8(r, CASTOR_FIELD_changed, c->changed, CASTOR_N_PARAMETERS)) return 1;
    c->has_sim = c->phase == CASTOR_PHASE_STEPPING || c->phase == CASTOR_PHASE_STEP_FAILED
                 || c->phase == CASTOR_PHASE_TERMINATED || c->phase == CASTOR_PHASE_EVENT_MODE
                 || c->phase == CASTOR_PHASE_CONTINUOUS_TIME_MODE;
    {
        char why[CASTOR_MESSAGE_SIZE];
        if (castor_check_parameters(c->par, c->changed, c->has_sim, why, sizeof(why))) {
            snprintf(r->why, r->why_size, "field 'parameters' holds %s", why);
            return 1;
        }
    }
    for (int i = 0; i < CASTOR_N_PARAMETERS; ++i) {
        const castor_variable *v = variable(CASTOR_IN_PARAMETERS, i);
        if (!c->changed[i] && c->par[i] != v->start) {     /* only setting a value changes it, and marks it */
            snprintf(r->why, r->why_size, "field 'changed' says parameter '%s' was never set, but field "
                     "'parameters' holds %.17g for it, not its start value %.17g", v->name, c->par[i], v->start);
            return 1;
        }
    }
    if (get_f64(r, CASTOR_FIELD_inputs, c->in, CASTOR_N_INPUTS) || !inputs_valid(r, c->in, "inputs")) return 1;
    if (get_f64(r, CASTOR_FIELD_last_inputs, c->last_inputs, CASTOR_N_INPUTS)) return 1;
    if (c->has_sim && !inputs_valid(r, c->last_inputs, "last_inputs")) return 1;
    if (!c->has_sim && finite_field(r, "last_inputs", c->last_inputs, CASTOR_N_INPUTS)) return 1;
    if (get_u8(r, CASTOR_FIELD_inputs_set, c->inputs_set, CASTOR_N_INPUTS)
        || get_f64(r, CASTOR_FIELD_input_rates, c->rate, CASTOR_N_INPUTS) || !rates_valid(r, c->rate, "input_rates")
        || get_flag(r, CASTOR_FIELD_failed, &c->failed) || get_flag(r, CASTOR_FIELD_lifted_off, &c->lifted_off))
        return 1;
    if ((c->phase == CASTOR_PHASE_STEP_FAILED && !c->failed)
        || (c->phase != CASTOR_PHASE_STEP_FAILED && c->phase != CASTOR_PHASE_TERMINATED && c->has_sim && c->failed)) {
        snprintf(r->why, r->why_size, "fields 'phase' = %d and 'failed' = %d disagree", c->phase, c->failed);
        return 1;
    }
    if (get_f64(r, CASTOR_FIELD_impulse, c->impulse, 2) || finite_field(r, "impulse", c->impulse, 2)
        || get_f64(r, CASTOR_FIELD_pending_impulse, c->pending_impulse, 2)
        || finite_field(r, "pending_impulse", c->pending_impulse, 2))
        return 1;
    if (get_i32(r, CASTOR_FIELD_n_state, &n)) return 1;
    if (c->has_sim) {
        if (castor_model_init(&c->sim.model, c->par))
            return refuse(r, "field 'parameters' leaves no coordinate partition");
        if (n != c->sim.model.L.n) {
            snprintf(r->why, r->why_size, "field 'n_state' = %d, but field 'parameters' gives %d integrator states",
                     n, c->sim.model.L.n);
            return 1;
        }
    } else if (n != 0) {
        snprintf(r->why, r->why_size, "field 'n_state' = %d must be 0 with field 'phase' = %d (before "
                 "initialization ends)", n, c->phase);
        return 1;
    }
    if (get_f64(r, CASTOR_FIELD_time, &t, 1) || get_f64(r, CASTOR_FIELD_state, c->sim.s, n)
        || get_f64(r, CASTOR_FIELD_held_t0, &held_t0, 1)
        || get_f64(r, CASTOR_FIELD_held_inputs, c->sim.held, CASTOR_N_INPUTS)
        || get_f64(r, CASTOR_FIELD_held_x_support, &held_x_support, 1)
        || get_f64(r, CASTOR_FIELD_held_rates, c->sim.held_rate, CASTOR_N_INPUTS)
        || get_f64(r, CASTOR_FIELD_n_rhs, &nfev, 1) || get_flag(r, CASTOR_FIELD_solver_started, &started)
        || get_flag(r, CASTOR_FIELD_solver_stepped, &stepped) || get_flag(r, CASTOR_FIELD_dense_valid, &dense_valid)
        || get_f64(r, CASTOR_FIELD_solver_t, &d_t, 1) || get_f64(r, CASTOR_FIELD_solver_t_old, &t_old, 1)
        || get_f64(r, CASTOR_FIELD_h_abs, &h_abs, 1) || get_f64(r, CASTOR_FIELD_h_previous, &h_previous, 1)
        || get_f64(r, CASTOR_FIELD_t_bound, &t_bound, 1) || get_f64(r, CASTOR_FIELD_y, d->y, n)
        || get_f64(r, CASTOR_FIELD_f, d->f, n) || get_f64(r, CASTOR_FIELD_y_old, d->y_old, n)
        || get_f64(r, CASTOR_FIELD_K, d->K, CASTOR_DOP_STAGES_EXTENDED * n)
        || get_f64(r, CASTOR_FIELD_F, d->F, CASTOR_DOP_INTERPOLATOR_POWER * n))
        return 1;
    if (r->at != r->size) {
        snprintf(r->why, r->why_size, "%lu bytes follow the last field '%s'", (unsigned long)(r->size - r->at),
                 CASTOR_STATE_FIELDS[CASTOR_N_STATE_FIELDS - 1].name);
        return 1;
    }
    if (!inputs_valid(r, c->sim.held, "held_inputs") || !rates_valid(r, c->sim.held_rate, "held_rates")) return 1;
    if (!c->has_sim) {
        /* before initialization ends the sim does not exist: its fields hold what the writer writes, and
         * nothing has stepped, failed, jumped or taken inputs yet (a reset clears them too) */
        if (c->failed || c->lifted_off) {
            snprintf(r->why, r->why_size, "fields 'failed' = %d and 'lifted_off' = %d must be 0 with field "
                     "'phase' = %d (before initialization ends)", c->failed, c->lifted_off, c->phase);
            return 1;
        }
        if (!all_zero(c->impulse, 2) || !all_zero(c->pending_impulse, 2))
            return refuse(r, "fields 'impulse' and 'pending_impulse' must be 0 before initialization ends (no "
                             "input jump has happened)");
        if (!all_zero(c->sim.held_rate, CASTOR_N_INPUTS))
            return refuse(r, "field 'held_rates' must be 0 before initialization ends (nothing is held yet)");
        if (!all_zero(c->last_inputs, CASTOR_N_INPUTS))
            return refuse(r, "field 'last_inputs' must be 0 before initialization ends (the integrator has taken "
                             "no inputs yet)");
        const double scalars[] = {t, held_t0, held_x_support, nfev, d_t, t_old, h_abs, h_previous, t_bound};
        static const char *const names[] = {"time", "held_t0", "held_x_support", "n_rhs", "solver_t", "solver_t_old",
                                            "h_abs", "h_previous", "t_bound"};
        for (size_t k = 0; k < sizeof(scalars) / sizeof(scalars[0]); ++k)
            if (scalars[k] != 0.0) {
                snprintf(r->why, r->why_size, "field '%s' must be 0 with field 'phase' = %d (before "
                         "initialization ends)", names[k], c->phase);
                return 1;
            }
        if (started || stepped || dense_valid) {
            snprintf(r->why, r->why_size, "fields 'solver_started', 'solver_stepped' and 'dense_valid' must be 0 with "
                     "field 'phase' = %d (before initialization ends)", c->phase);
            return 1;
        }
        for (int i = 0; i < CASTOR_N_INPUTS; ++i)
            if (c->inputs_set[i]) {
                snprintf(r->why, r->why_size, "field 'inputs_set' must be 0 with field 'phase' = %d (before "
                         "initialization ends: the integrator starts from field 'inputs')", c->phase);
                return 1;
            }
        return 0;
    }
    /* the model's state */
    if (!isfinite(t)) return refuse(r, "field 'time' is not finite");
    if (!isfinite(held_t0)) return refuse(r, "field 'held_t0' is not finite");
    if (!(c->start_time <= held_t0 && held_t0 <= t)) {
        snprintf(r->why, r->why_size, "fields 'start_time' = %.17g, 'held_t0' = %.17g and 'time' = %.17g are not "
                 "ordered (start_time <= held_t0 <= time)", c->start_time, held_t0, t);
        return 1;
    }
    if (!isfinite(held_x_support)) return refuse(r, "field 'held_x_support' is not finite");
    if (finite_field(r, "state", c->sim.s, n)) return 1;
    if (fabs(c->sim.s[c->sim.model.L.i_delta]) > CASTOR_MAX_ANGLE
        || (c->sim.model.L.i_psi >= 0 && fabs(c->sim.s[c->sim.model.L.i_psi]) > CASTOR_MAX_ANGLE)) {
        snprintf(r->why, r->why_size, "field 'state' lies outside the model's range (|delta|, |psi| <= %g rad)",
                 CASTOR_MAX_ANGLE);
        return 1;
    }
    if (!(nfev >= 0.0 && nfev <= 0x1p53 && nfev == floor(nfev)))
        return refuse(r, "field 'n_rhs' is invalid (allowed a whole number 0 <= n_rhs <= 2^53)");
    {   /* the support point travels from x = 0 at the start (support_reach) */
        double speed, travel;
        support_reach(held_t0 - c->start_time, &speed, &travel);
        if (!(fabs(held_x_support) <= travel * (1.0 + REPLAY_SLACK))) {
            snprintf(r->why, r->why_size, "field 'held_x_support' = %.17g m lies farther than the support can travel "
                     "from x = 0 between fields 'start_time' and 'held_t0' within its input ranges (%.6g m)",
                     held_x_support, travel);
            return 1;
        }
    }
    /* the integrator: finite, ordered, able to continue */
    if (!isfinite(d_t)) return refuse(r, "field 'solver_t' is not finite");
    if (!isfinite(t_old)) return refuse(r, "field 'solver_t_old' is not finite");
    if (!isfinite(h_abs) || h_abs < 0.0) return refuse(r, "field 'h_abs' is not a finite size >= 0");
    if (!isfinite(h_previous)) return refuse(r, "field 'h_previous' is not finite");
    if (!(t_bound == INFINITY)) {
        snprintf(r->why, r->why_size, "field 't_bound' = %.17g must be inf (the component's integrator steps "
                 "without a bound)", t_bound);
        return 1;
    }
    if (!(t <= d_t && t_old <= d_t)) {
        snprintf(r->why, r->why_size, "fields 'time' = %.17g, 'solver_t_old' = %.17g and 'solver_t' = %.17g are "
                 "not ordered (time, solver_t_old <= solver_t)", t, t_old, d_t);
        return 1;
    }
    if (dense_valid && !stepped) return refuse(r, "field 'dense_valid' = 1 needs field 'solver_stepped' = 1");
    if (stepped && !started) return refuse(r, "field 'solver_stepped' = 1 needs field 'solver_started' = 1");
    if (started && !stepped)
        return refuse(r, "field 'solver_started' = 1 needs field 'solver_stepped' = 1 (the integrator's first step "
                         "follows its start in the same step call)");
    if (!started) {   /* castor_dop853_start's record: at the model's state, nothing else set */
        if (!(d_t == t && t_old == t && h_abs == 0.0 && h_previous == 0.0))
            return refuse(r, "fields 'solver_t', 'solver_t_old', 'h_abs' and 'h_previous' of an integrator not "
                             "started (field 'solver_started' = 0) must be field 'time', field 'time', 0 and 0");
        if (memcmp(d->y, c->sim.s, sizeof(double) * (size_t)n) != 0)
            return refuse(r, "field 'y' of an integrator not started (field 'solver_started' = 0) must be field "
                             "'state'");
        if (!all_zero(d->f, n) || !all_zero(d->y_old, n) || !all_zero(d->K, CASTOR_DOP_STAGES_EXTENDED * n)
            || !all_zero(d->F, CASTOR_DOP_INTERPOLATOR_POWER * n))
            return refuse(r, "fields 'f', 'y_old', 'K' and 'F' of an integrator not started (field "
                             "'solver_started' = 0) must be 0");
    } else if (!(nfev >= 14.0 + (dense_valid ? 3.0 : 0.0))) {
        return refuse(r, "field 'n_rhs' is fewer than a started integrator's evaluations (2 to start, 12 per step, "
                         "3 for its dense output)");
    }
    if (!all_zero(c->pending_impulse, 2) && started)
        return refuse(r, "field 'pending_impulse' is not 0, but field 'solver_started' = 1 (an input jump restarts "
                         "the integrator)");
    if (d_t > t && !(stepped && dense_valid && t_old <= t))
        return refuse(r, "field 'solver_t' lies after field 'time', but fields 'solver_stepped', 'dense_valid' and "
                         "'solver_t_old' give no step whose dense output covers it");
    if (finite_field(r, "y", d->y, n) || finite_field(r, "f", d->f, n) || finite_field(r, "y_old", d->y_old, n)
        || finite_field(r, "K", d->K, CASTOR_DOP_STAGES_EXTENDED * n)
        || finite_field(r, "F", d->F, CASTOR_DOP_INTERPOLATOR_POWER * n))
        return 1;
    if (stepped) {     /* every accepted step begins and ends in the model's range (castor_dop853_advance) */
        const int i_psi = c->sim.model.L.i_psi, i_delta = c->sim.model.L.i_delta;
        if (fabs(d->y_old[i_delta]) > CASTOR_MAX_ANGLE || fabs(d->y[i_delta]) > CASTOR_MAX_ANGLE
            || (i_psi >= 0 && (fabs(d->y_old[i_psi]) > CASTOR_MAX_ANGLE || fabs(d->y[i_psi]) > CASTOR_MAX_ANGLE))) {
            snprintf(r->why, r->why_size, "fields 'y_old' and 'y' lie outside the model's range (|delta|, |psi| <= "
                     "%g rad)", CASTOR_MAX_ANGLE);
            return 1;
        }
    }
    c->sim.t = t;
    c->sim.held_t0 = held_t0;
    c->sim.held_x_support = held_x_support;
    d->n = n;
    d->started = started;
    d->stepped = stepped;
    d->dense_valid = dense_valid;
    d->t = d_t;
    d->t_old = t_old;
    d->h_abs = h_abs;
    d->h_previous = h_previous;
    d->t_bound = t_bound;
    d->nfev = nfev;
    d->rtol = castor_dop853_rtol(c->par[CASTOR_P_rtol]);     /* the tolerances from the parameters */
    d->atol = c->par[CASTOR_P_atol];
    switch (castor_dop853_inconsistency(d)) {    /* the solver's last step as a step writes it */
    case 1: return refuse(r, "field 'h_previous' is not field 'solver_t' less field 'solver_t_old'");
    case 2: return refuse(r, "the last stage of field 'K' is not field 'f'");
    case 3: return refuse(r, "field 'F' is not the interpolant of fields 'K', 'y', 'y_old', 'f' and 'h_previous'");
    default: break;
    }
    {   /* the inputs not set since the integrator took them are as they were then; the integrator holds those
         * that stay constant over a step as they were taken (the support's motion it holds continued) */
        static const int is_motion[CASTOR_N_INPUTS] = CASTOR_INPUT_IS_MOTION;
        for (int i = 0; i < CASTOR_N_INPUTS; ++i) {
            if (!c->inputs_set[i] && memcmp(&c->in[i], &c->last_inputs[i], sizeof(double)) != 0)
                return refuse(r, "field 'inputs' differs from field 'last_inputs' in an input that field "
                                 "'inputs_set' does not mark as set");
            if (!is_motion[i] && c->sim.held_rate[i] == 0.0
                && memcmp(&c->sim.held[i], &c->last_inputs[i], sizeof(double)) != 0)
                return refuse(r, "field 'held_inputs' is not field 'last_inputs' in an input held constant without "
                                 "a ramp (the integrator holds the inputs last taken)");
        }
    }
    {   /* the model's state is the solver's at that time: its state, or its dense output */
        double y[CASTOR_MAX_STATE];
        if (d_t == t) memcpy(y, d->y, sizeof(double) * (size_t)n);
        else castor_dop853_interpolate(d, t, y);
        const double gap = relative_gap(y, c->sim.s, n);
        if (!(gap <= STATE_AGREEMENT)) {
            snprintf(r->why, r->why_size, "field 'state' is not the solver's state at field 'time' (fields '%s'%s): "
                     "relative difference %.3g", d_t == t ? "y" : "F", d_t == t ? "" : ", 'y_old', 'solver_t_old', "
                     "'h_previous'", gap);
            return 1;
        }
    }
    if (stepped) {     /* the last step is the one these parameters and held inputs take from y_old */
        castor_dop853_replayed again;
        if (castor_sim_replay(&c->sim, &again))
            return refuse(r, "the last step from fields 'y_old', 'solver_t_old' over 'h_previous' cannot be taken "
                             "again with fields 'parameters', 'held_inputs' and 'held_rates' (singular constraints)");
        if (!(again.gap_K <= REPLAY_AGREEMENT && again.gap_y <= REPLAY_AGREEMENT)) {
            snprintf(r->why, r->why_size, "fields 'K', 'y' and 'f' are not the last step taken again from fields "
                     "'y_old', 'solver_t_old' over 'h_previous' with fields 'parameters', 'held_inputs', "
                     "'held_rates', 'held_t0' and 'held_x_support' (relative difference %.3g in the stages, %.3g in y and f)", again.gap_K,
                     again.gap_y);
            return 1;
        }
        if (!(again.error_norm < 1.0 + REPLAY_SLACK)) {
            snprintf(r->why, r->why_size, "the last step from fields 'y_old', 'solver_t_old' over 'h_previous' has "
                     "error norm %.6g: the integrator rejects it (accepted below 1)", again.error_norm);
            return 1;
        }
        if (!(h_abs >= again.h_low * (1.0 - REPLAY_SLACK) && h_abs <= again.h_high * (1.0 + REPLAY_SLACK))) {
            snprintf(r->why, r->why_size, "field 'h_abs' = %.17g s is not the next step size of the last step "
                     "(fields 'h_previous' = %.17g s, error norm %.6g: allowed %.17g to %.17g s)", h_abs, h_previous,
                     again.error_norm, again.h_low, again.h_high);
            return 1;
        }
    }
    if (!all_zero(c->impulse, 2) || !all_zero(c->pending_impulse, 2)) {
        const double bound = impulse_bound(&c->sim, t - c->start_time);
        for (int k = 0; k < 2; ++k) {
            const double *J = k == 0 ? c->impulse : c->pending_impulse;
            if (!(hypot(J[0], J[1]) <= bound)) {
                snprintf(r->why, r->why_size, "field '%s' = (%.6g, %.6g) N s is larger than input jumps within the "
                         "catalogue's ranges can cause by field 'time' (|J| <= %.6g N s)",
                         k == 0 ? "impulse" : "pending_impulse", J[0], J[1], bound);
                return 1;
            }
        }
    }
    {   /* a state the model can report: finite outputs there */
        double out[CASTOR_N_OUTPUTS];
        if (castor_sim_outputs(&c->sim, out, NULL) != CASTOR_STEP_OK)
            return refuse(r, "fields 'state', 'time', 'held_t0', 'held_inputs' and 'held_rates' give singular "
                             "constraints");
        for (int i = 0; i < CASTOR_N_OUTPUTS; ++i)
            if (!isfinite(out[i]))
                return refuse(r, "fields 'state', 'time', 'held_t0', 'held_inputs' and 'held_rates' give "
                                 "non-finite outputs");
    }
    return 0;
}

/* the header and checksum, then the fields into *scratch; CASTOR_STATUS_OK or ERROR (logged) */
static int decode(castor_component *c, const unsigned char *bytes, size_t size, castor_component *scratch)
{
    char why[CASTOR_MESSAGE_SIZE] = "";
    if (bytes == NULL || size < HEADER_SIZE || memcmp(bytes, CASTOR_STATE_MAGIC, CASTOR_STATE_MAGIC_SIZE) != 0) {
        castor_log(c, CASTOR_STATUS_ERROR, "the %lu bytes are not a serialized Castor FMU state (no %s header%s)",
                   (unsigned long)(bytes == NULL ? 0 : size), CASTOR_STATE_MAGIC,
                   bytes != NULL && size < HEADER_SIZE ? "; truncated" : "");
        return CASTOR_STATUS_ERROR;
    }
    const uint32_t version = get_u32(bytes + CASTOR_STATE_MAGIC_SIZE);
    const uint32_t payload = get_u32(bytes + CASTOR_STATE_MAGIC_SIZE + 4);
    if (version != CASTOR_STATE_FORMAT_VERSION) {
        castor_log(c, CASTOR_STATUS_ERROR, "the serialized state has format version %u; this FMU reads "
                   "version %u", (unsigned)version, (unsigned)CASTOR_STATE_FORMAT_VERSION);
        return CASTOR_STATUS_ERROR;
    }
    if (payload != size - HEADER_SIZE) {
        castor_log(c, CASTOR_STATUS_ERROR, "the serialized state is truncated or padded (%lu bytes, its "
                   "header says %lu)", (unsigned long)size, (unsigned long)payload + HEADER_SIZE);
        return CASTOR_STATUS_ERROR;
    }
    if (crc32(bytes + HEADER_SIZE, payload) != get_u32(bytes + CASTOR_STATE_MAGIC_SIZE + 8)) {
        castor_log(c, CASTOR_STATUS_ERROR, "the serialized state is corrupted (checksum mismatch)");
        return CASTOR_STATUS_ERROR;
    }
    reader r = {bytes + HEADER_SIZE, payload, 0, why, sizeof(why)};
    memset(scratch, 0, sizeof(*scratch));
    if (read_state(&r, scratch) || castor_continuous_phase_refused(c, scratch->phase, why, sizeof(why))) {
        castor_log(c, CASTOR_STATUS_ERROR, "the saved state is refused: %s", why);
        return CASTOR_STATUS_ERROR;
    }
    return CASTOR_STATUS_OK;
}

int castor_state_check(castor_component *c, const unsigned char *bytes, size_t size)
{
    if (castor_call_allowed(c, CASTOR_CALL_RESTORE)) return CASTOR_STATUS_ERROR;
    castor_component *scratch = castor_component_new(NULL, NULL, NULL);
    if (scratch == NULL) {
        castor_log(c, CASTOR_STATUS_ERROR, "out of memory");
        return CASTOR_STATUS_ERROR;
    }
    const int status = decode(c, bytes, size, scratch);
    castor_component_free(scratch);
    return status;
}

int castor_state_restore(castor_component *c, const unsigned char *bytes, size_t size)
{
    if (castor_call_allowed(c, CASTOR_CALL_RESTORE)) return CASTOR_STATUS_ERROR;
    castor_component *scratch = castor_component_new(NULL, NULL, NULL);
    if (scratch == NULL) {
        castor_log(c, CASTOR_STATUS_ERROR, "out of memory");
        return CASTOR_STATUS_ERROR;
    }
    const int status = decode(c, bytes, size, scratch);
    if (status == CASTOR_STATUS_OK) {
        scratch->logger = c->logger;
        scratch->env = c->env;
        scratch->debug_logging = c->debug_logging;
        memcpy(scratch->model, c->model, sizeof(scratch->model));
        scratch->experiment = c->experiment;
        scratch->interface = c->interface;
        scratch->declares_states = c->declares_states;
        scratch->states_jumped = 0;
        scratch->out_valid = 0;
        *c = *scratch;
    }
    castor_component_free(scratch);
    return status;
}
