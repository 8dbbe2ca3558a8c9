/* VehicleNative.fmu's saved states: a fixed record (vehicle_layout.h), written and read field by
 * field, and validated before anything of the instance changes.
 *
 *   header:  VEHICLE-FMUSTATE (16 bytes) | format version (u32) | payload size (u32) | CRC-32 of the
 *            payload (u32, zlib's)
 *   payload: phase (i32) | start_time | parameters | inputs | time | state (X, Y, psi, u, w, r) | since
 *            (f64 each) | failed (u8)
 *
 * All numbers little-endian. The reader requires exactly this size, magic and version and a matching
 * checksum, then bounds every value by what a run produces: a phase of the life cycle (of the
 * instance's interface, co-simulation or Model Exchange) and a failed flag that agrees with it,
 * parameters in their catalogue ranges (and the x_main rule once the model runs), finite inputs,
 * finite and ordered times (the model at or after its start, the inputs' clock within the time
 * run), a state that is zero before initialization and afterwards has a positive
 * forward speed, and finite outputs at it. The checksum finds accidents; a re-signed crafted record
 * still passes every check or is refused.
 */
#define VEHICLE_COMPONENT_INTERNAL
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include "vehicle_component.h"

#define HEADER_SIZE (VEHICLE_STATE_MAGIC_SIZE + 12)
#define SINCE_TOLERANCE 1e-9           /* relative: the inputs' clock sums the step sizes the time adds up */

static uint32_t crc32(const unsigned char *data, size_t size)
{
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < size; ++i) {
        crc ^= data[i];
        for (int k = 0; k < 8; ++k) crc = (crc & 1u) ? (crc >> 1) ^ 0xEDB88320u : crc >> 1;
    }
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

static unsigned char *put_f64(unsigned char *p, const double *x, int count)
{
    for (int k = 0; k < count; ++k) {
        uint64_t bits;
        memcpy(&bits, &x[k], 8);
        for (int i = 0; i < 8; ++i) *p++ = (unsigned char)(bits >> (8 * i));
    }
    return p;
}

static const unsigned char *get_f64(const unsigned char *p, double *x, int count)
{
    for (int k = 0; k < count; ++k) {
        uint64_t bits = 0;
        for (int i = 0; i < 8; ++i) bits |= (uint64_t)p[i] << (8 * i);
        memcpy(&x[k], &bits, 8);
        p += 8;
    }
    return p;
}

size_t vehicle_state_size(const vehicle_component *c)
{
    (void)c;
    return VEHICLE_STATE_SIZE;
}

int vehicle_state_save(vehicle_component *c, unsigned char *bytes, size_t size)
{
    if (vehicle_call_allowed(c, VEHICLE_CALL_SAVE)) return VEHICLE_STATUS_ERROR;
    if (bytes == NULL || size < VEHICLE_STATE_SIZE) {
        vehicle_log(c, VEHICLE_STATUS_ERROR, "the buffer holds %lu bytes, the state needs %lu",
                    (unsigned long)(bytes == NULL ? 0 : size), (unsigned long)VEHICLE_STATE_SIZE);
        return VEHICLE_STATUS_ERROR;
    }
    unsigned char *p = bytes + HEADER_SIZE;
    put_u32(p, (uint32_t)c->phase);
    p = put_f64(p + 4, &c->start_time, 1);
    p = put_f64(p, c->par, VEHICLE_N_PARAMETERS);
    p = put_f64(p, c->in, VEHICLE_N_INPUTS);
    p = put_f64(p, &c->t, 1);
    p = put_f64(p, c->x, VEHICLE_N_STATE);
    p = put_f64(p, &c->since, 1);
    *p++ = (unsigned char)(c->failed != 0);
    if ((size_t)(p - bytes) != VEHICLE_STATE_SIZE) {      /* the writer disagrees with its layout: a bug */
        vehicle_log(c, VEHICLE_STATUS_ERROR, "the state writer wrote %lu bytes, its layout has %lu",
                    (unsigned long)(p - bytes), (unsigned long)VEHICLE_STATE_SIZE);
        return VEHICLE_STATUS_ERROR;
    }
    memcpy(bytes, VEHICLE_STATE_MAGIC, VEHICLE_STATE_MAGIC_SIZE);
    put_u32(bytes + VEHICLE_STATE_MAGIC_SIZE, VEHICLE_STATE_FORMAT_VERSION);
    put_u32(bytes + VEHICLE_STATE_MAGIC_SIZE + 4, VEHICLE_STATE_PAYLOAD_SIZE);
    put_u32(bytes + VEHICLE_STATE_MAGIC_SIZE + 8, crc32(bytes + HEADER_SIZE, VEHICLE_STATE_PAYLOAD_SIZE));
    return VEHICLE_STATUS_OK;
}

/* the record read into `s` (a copy of the instance, which is not touched); 0, or 1 with why[size] */
static int read_record(const vehicle_component *c, const unsigned char *bytes, size_t size, vehicle_component *s,
                       char *why, size_t why_size)
{
    char a[40];
    if (bytes == NULL || size != VEHICLE_STATE_SIZE) {
        snprintf(why, why_size, "it has %lu bytes, a state of this FMU %lu", (unsigned long)(bytes ? size : 0),
                 (unsigned long)VEHICLE_STATE_SIZE);
        return 1;
    }
    if (memcmp(bytes, VEHICLE_STATE_MAGIC, VEHICLE_STATE_MAGIC_SIZE) != 0) {
        snprintf(why, why_size, "it does not start with " VEHICLE_STATE_MAGIC " (not a state of this FMU)");
        return 1;
    }
    if (get_u32(bytes + VEHICLE_STATE_MAGIC_SIZE) != VEHICLE_STATE_FORMAT_VERSION
        || get_u32(bytes + VEHICLE_STATE_MAGIC_SIZE + 4) != VEHICLE_STATE_PAYLOAD_SIZE) {
        snprintf(why, why_size, "its format version %u is not this build's %u (or its payload size differs)",
                 (unsigned)get_u32(bytes + VEHICLE_STATE_MAGIC_SIZE), (unsigned)VEHICLE_STATE_FORMAT_VERSION);
        return 1;
    }
    if (get_u32(bytes + VEHICLE_STATE_MAGIC_SIZE + 8) != crc32(bytes + HEADER_SIZE, VEHICLE_STATE_PAYLOAD_SIZE)) {
        snprintf(why, why_size, "its checksum does not match its payload (a damaged record)");
        return 1;
    }
    memcpy(s, c, sizeof(*s));
    const unsigned char *p = bytes + HEADER_SIZE;
    const uint32_t phase = get_u32(p);
    p = get_f64(p + 4, &s->start_time, 1);
    p = get_f64(p, s->par, VEHICLE_N_PARAMETERS);
    p = get_f64(p, s->in, VEHICLE_N_INPUTS);
    p = get_f64(p, &s->t, 1);
    p = get_f64(p, s->x, VEHICLE_N_STATE);
    p = get_f64(p, &s->since, 1);
    const unsigned char failed = *p;
    if (phase > VEHICLE_PHASE_CONTINUOUS_TIME_MODE) {
        snprintf(why, why_size, "phase %u is not one of the life cycle's (0 to %d)", (unsigned)phase,
                 VEHICLE_PHASE_CONTINUOUS_TIME_MODE);
        return 1;
    }
    s->phase = (int)phase;
    /* a co-simulation instance steps, a Model Exchange one has its event and continuous-time modes */
    const int model_exchange = s->phase == VEHICLE_PHASE_EVENT_MODE || s->phase == VEHICLE_PHASE_CONTINUOUS_TIME_MODE;
    const int co_simulation = s->phase == VEHICLE_PHASE_STEPPING || s->phase == VEHICLE_PHASE_STEP_FAILED;
    if ((model_exchange && c->interface != VEHICLE_MODEL_EXCHANGE)
        || (co_simulation && c->interface != VEHICLE_CO_SIMULATION)) {
        snprintf(why, why_size, "its phase %d belongs to the other interface (this instance is %s)", s->phase,
                 c->interface == VEHICLE_MODEL_EXCHANGE ? "Model Exchange" : "co-simulation");
        return 1;
    }
    /* a discarded step sets the flag (phase "step failed"), which terminating keeps and only a reset clears */
    const int agrees = failed == 0 ? s->phase != VEHICLE_PHASE_STEP_FAILED
                     : failed == 1 && (s->phase == VEHICLE_PHASE_STEP_FAILED || s->phase == VEHICLE_PHASE_TERMINATED);
    if (!agrees) {
        snprintf(why, why_size, "its failed flag %u does not agree with its phase %d", (unsigned)failed, s->phase);
        return 1;
    }
    s->failed = failed;
    if (!isfinite(s->start_time)) {
        snprintf(why, why_size, "start_time = %s s is not finite", vehicle_repr(s->start_time, a, sizeof(a)));
        return 1;
    }
    const int running = vehicle_initialized(s->phase);
    if (vehicle_check_parameters(s->par, running, why, why_size)) return 1;
    for (int i = 0; i < VEHICLE_N_INPUTS; ++i)
        if (!isfinite(s->in[i])) {
            snprintf(why, why_size, "input '%s' = %s: allowed a finite number",
                     VEHICLE_VARIABLES[VEHICLE_VR_M_brake + i].name, vehicle_repr(s->in[i], a, sizeof(a)));
            return 1;
        }
    if (!(isfinite(s->t) && s->t >= s->start_time) || (!running && s->t != s->start_time)) {
        snprintf(why, why_size, "time = %s s is invalid: allowed a finite time at or after the start time, and the "
                 "start time itself before initialization", vehicle_repr(s->t, a, sizeof(a)));
        return 1;
    }
    for (int i = 0; i < VEHICLE_N_STATE; ++i)
        if (!isfinite(s->x[i]) || (!running && s->x[i] != 0.0)) {
            snprintf(why, why_size, "state '%s' = %s is invalid: allowed a finite number (0 before initialization)",
                     VEHICLE_VARIABLES[VEHICLE_VR_X + i].name, vehicle_repr(s->x[i], a, sizeof(a)));
            return 1;
        }
    if (running && !(s->x[VEHICLE_X_u] > 0.0)) {
        snprintf(why, why_size, "the forward speed u = %s m/s is outside the model's range (allowed > 0)",
                 vehicle_repr(s->x[VEHICLE_X_u], a, sizeof(a)));
        return 1;
    }
    const double run = s->t - s->start_time;
    if (!(s->since >= 0.0 && s->since <= run + SINCE_TOLERANCE * fmax(1.0, fabs(s->t)))) {
        snprintf(why, why_size, "since = %s s is invalid: allowed 0 to the time run (%.9g s)",
                 vehicle_repr(s->since, a, sizeof(a)), run);
        return 1;
    }
    if (running) {
        double out[VEHICLE_N_OUT_BUFFER];
        if (vehicle_outputs(s->par, s->in, s->t, s->x, s->since, out, why, why_size)) return 1;
    }
    s->out_valid = 0;
    return 0;
}

static int refused(vehicle_component *c, const char *why)
{
    vehicle_log(c, VEHICLE_STATUS_ERROR, "the FMU state is refused: %s (the instance is unchanged)", why);
    return VEHICLE_STATUS_ERROR;
}

int vehicle_state_check(vehicle_component *c, const unsigned char *bytes, size_t size)
{
    char why[VEHICLE_MESSAGE_SIZE];
    vehicle_component s;
    if (read_record(c, bytes, size, &s, why, sizeof(why))) return refused(c, why);
    return VEHICLE_STATUS_OK;
}

int vehicle_state_restore(vehicle_component *c, const unsigned char *bytes, size_t size)
{
    char why[VEHICLE_MESSAGE_SIZE];
    vehicle_component s;
    if (vehicle_call_allowed(c, VEHICLE_CALL_RESTORE)) return VEHICLE_STATUS_ERROR;
    if (read_record(c, bytes, size, &s, why, sizeof(why))) return refused(c, why);
    memcpy(c, &s, sizeof(*c));       /* the instance's logger, name and experiment came with the copy */
    return VEHICLE_STATUS_OK;
}
