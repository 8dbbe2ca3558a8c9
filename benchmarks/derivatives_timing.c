/* The cost of the component's derivatives (castor_derivatives.c) against one right-hand side, in C
 * (benchmarks/bench_derivatives.py compiles it with the component library's sources and runs it).
 *
 *   derivatives_timing CASE CALLS
 *
 * CASE: rigid | tyre | yawing. Each figure is the median over 7 rounds of CALLS calls, in ns per call,
 * printed as one JSON object: castor_rhs and castor_outputs at the state 20 ms into a co-simulation,
 * castor_directional_derivative there (co-simulation: all outputs along one input, along all eleven at
 * once; Model Exchange in continuous-time mode: all state derivatives along one state, and the outputs
 * too), castor_get_output_derivatives of all outputs (the Real ones: contact_ok is Boolean). */
#define _POSIX_C_SOURCE 199309L   /* clock_gettime */
#define CASTOR_COMPONENT_INTERNAL
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "castor_component.h"

#define ROUNDS 7

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e9 * (double)ts.tv_sec + (double)ts.tv_nsec;
}

static int by_value(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

typedef struct {
    castor_component *c;
    int kind;                   /* what is timed */
    unsigned unknown[CASTOR_N_OUTPUTS + CASTOR_N_CONTINUOUS_STATES], known[CASTOR_N_INPUTS];
    size_t n_unknown, n_known;
    double seed[CASTOR_N_INPUTS], out[CASTOR_N_OUTPUTS + CASTOR_N_CONTINUOUS_STATES];
    int order[CASTOR_N_OUTPUTS];
} job;

enum { RHS, OUTPUTS, DIRECTIONAL, OUTPUT_DERIVATIVES };

static volatile double sink;

static int once(job *j)
{
    castor_sim *S = &j->c->sim;
    castor_inputs u;
    switch (j->kind) {
    case RHS:
        castor_sim_inputs_at(S, S->t, &u);
        return castor_rhs(&S->model, &u, S->s, j->out);
    case OUTPUTS:
        castor_sim_inputs_at(S, S->t, &u);
        return castor_outputs(&S->model, &u, S->s, j->out, NULL);
    case DIRECTIONAL:
        return castor_directional_derivative(j->c, j->unknown, j->n_unknown, j->known, j->n_known, j->seed, j->out);
    default:
        return castor_get_output_derivatives(j->c, j->unknown, j->n_unknown, j->order, j->out);
    }
}

/* the median ns per call over ROUNDS rounds of n calls */
static double timed(job *j, long n)
{
    double rounds[ROUNDS];
    if (once(j)) {
        fprintf(stderr, "derivatives_timing: the call %d failed\n", j->kind);
        exit(1);
    }
    for (int r = 0; r < ROUNDS; ++r) {
        const double t0 = now_ns();
        for (long k = 0; k < n; ++k) {
            once(j);
            sink = j->out[0];
        }
        rounds[r] = (now_ns() - t0) / (double)n;
    }
    qsort(rounds, ROUNDS, sizeof(double), by_value);
    return rounds[ROUNDS / 2];
}

static castor_component *instance(const char *which, int model_exchange)
{
    castor_component *c = castor_component_new("timing", NULL, NULL);
    const castor_experiment e = {0.0, 0, 0.0, 0, 0.0};
    const unsigned tyre = CASTOR_VR_tyre, rigid = CASTOR_VR_rigid_lateral;
    const unsigned yaw[] = {CASTOR_VR_r_support, CASTOR_VR_rd_support, CASTOR_VR_ay_support};
    const double yaw_values[] = {0.5, 0.2, 20.0};
    const int one = 1, zero = 0;
    castor_event_info info;
    if (c == NULL) exit(1);
    if (model_exchange) castor_component_set_interface(c, CASTOR_INTERFACE_MODEL_EXCHANGE, 1);
    castor_setup_experiment(c, &e);
    castor_enter_initialization_mode(c);
    if (strcmp(which, "tyre") == 0) {
        castor_set_integer(c, &tyre, 1, &one);
        castor_set_boolean(c, &rigid, 1, &zero);
    } else if (strcmp(which, "yawing") == 0) {
        castor_set_real(c, yaw, 3, yaw_values);
    }
    if (castor_exit_initialization_mode(c)) exit(1);
    if (model_exchange) {
        castor_new_discrete_states(c, &info);
        castor_enter_continuous_time_mode(c);
    } else {
        for (int k = 0; k < 20; ++k) castor_do_step(c, 1e-3 * k, 1e-3);
    }
    return c;
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: derivatives_timing rigid|tyre|yawing CALLS\n");
        return 2;
    }
    const long n = atol(argv[2]);
    job j;
    memset(&j, 0, sizeof(j));
    j.c = instance(argv[1], 0);
    for (int i = 0; i < CASTOR_N_VARIABLES; ++i) {
        if (CASTOR_VARIABLES[i].group == CASTOR_IN_OUTPUTS && CASTOR_VARIABLES[i].kind == CASTOR_REAL) {
            j.order[j.n_unknown] = 1;
            j.unknown[j.n_unknown++] = (unsigned)i;
        }
        if (CASTOR_VARIABLES[i].group == CASTOR_IN_INPUTS) {
            j.seed[j.n_known] = 1.0 / (1.0 + (double)j.n_known);
            j.known[j.n_known++] = (unsigned)i;
        }
    }
    const size_t n_outputs = j.n_unknown, n_inputs = j.n_known;
    j.kind = RHS;
    const double rhs = timed(&j, n);
    j.kind = OUTPUTS;
    const double outputs = timed(&j, n);
    j.kind = DIRECTIONAL;
    j.known[0] = CASTOR_VR_v;
    j.n_known = 1;
    const double cs_one = timed(&j, n);
    j.n_known = n_inputs;
    for (int i = 0, k = 0; i < CASTOR_N_VARIABLES; ++i)
        if (CASTOR_VARIABLES[i].group == CASTOR_IN_INPUTS) j.known[k++] = (unsigned)i;
    const double cs_all = timed(&j, n);
    j.kind = OUTPUT_DERIVATIVES;
    j.n_unknown = n_outputs;
    const double output_rates = timed(&j, n);
    const int n_state = j.c->sim.model.L.n;
    castor_component_free(j.c);
    /* Model Exchange: der(state.<slot>) along state.delta, then with the outputs */
    j.c = instance(argv[1], 1);
    j.kind = DIRECTIONAL;
    j.n_unknown = 0;
    for (int k = 0; k < CASTOR_N_CONTINUOUS_STATES; ++k) j.unknown[j.n_unknown++] = CASTOR_VR_FIRST_DERIVATIVE + k;
    j.known[0] = CASTOR_VR_FIRST_STATE + CASTOR_X_delta;
    j.n_known = 1;
    j.seed[0] = 1.0;
    const double me_states = timed(&j, n);
    for (int i = 0; i < CASTOR_N_VARIABLES; ++i)
        if (CASTOR_VARIABLES[i].group == CASTOR_IN_OUTPUTS && CASTOR_VARIABLES[i].kind == CASTOR_REAL)
            j.unknown[j.n_unknown++] = (unsigned)i;
    const double me_all = timed(&j, n);
    castor_component_free(j.c);
    printf("{\"case\": \"%s\", \"n_state\": %d, \"rhs_ns\": %.1f, \"outputs_ns\": %.1f, \"cs_one_input_ns\": %.1f, "
           "\"cs_all_inputs_ns\": %.1f, \"output_derivatives_ns\": %.1f, \"me_states_ns\": %.1f, "
           "\"me_states_and_outputs_ns\": %.1f}\n", argv[1], n_state, rhs, outputs, cs_one, cs_all, output_rates,
           me_states, me_all);
    return 0;
}
