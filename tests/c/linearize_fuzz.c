/* The batched linearization's C API (castor_linearize.h) as a careless or hostile caller drives it, for
 * the ASan/UBSan build of tests/test_sanitizers.py: every configuration the catalogue allows (rigid and
 * elastic support, free and rigid camber, the tyre) at seeded random operating points, in range and far
 * outside it (NaN, inf, 1e300), at random and non-finite reduced states, and the refused arguments (NULL
 * pointers, n < 0, sets out of range, a bad step); castor_check_parameters_many on corrupted parameter
 * sets. It checks what the header promises: a refused call writes nothing and returns -1, a failed point
 * is NaN, a good one finite. Prints "FAIL ..." lines and a "summary" line. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "castor_linearize.h"
#include "castor_rules.h"

#define N_POINTS 64

static long failures, calls, points_ok, points_failed, refused;

static void fail(const char *what)
{
    ++failures;
    printf("FAIL %s\n", what);
}

static unsigned long long rng_state = 88172645463325252ULL;

static double uniform(void)      /* xorshift64: [0, 1) */
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (double)(rng_state >> 11) / 9007199254740992.0;
}

static double hostile(double typical)
{
    const double pick = uniform();
    if (pick < 0.05) return NAN;
    if (pick < 0.10) return INFINITY;
    if (pick < 0.15) return -1e300;
    if (pick < 0.20) return 0.0;
    return typical * (2.0 * uniform() - 0.5);
}

static void defaults(double *par)
{
    for (int i = 0; i < CASTOR_N_VARIABLES; ++i)
        if (CASTOR_VARIABLES[i].group == CASTOR_IN_PARAMETERS) par[CASTOR_VARIABLES[i].index] = CASTOR_VARIABLES[i].start;
}

int main(void)
{
    /* the configurations: rigid, elastic support, rigid camber, the tyre (all the catalogue allows) */
    double par[8 * CASTOR_N_PARAMETERS];
    int n_sets = 0;
    for (int rigid = 0; rigid < 2; ++rigid)
        for (int camber = 0; camber < 2; ++camber)
            for (int tyre = 0; tyre < 2; ++tyre) {
                double *p = par + (size_t)n_sets * CASTOR_N_PARAMETERS;
                defaults(p);
                p[CASTOR_P_rigid_lateral] = rigid;
                p[CASTOR_P_rigid_camber] = camber;
                p[CASTOR_P_tyre] = tyre;
                p[CASTOR_P_alpha_sat] = 0.1;
                if (!castor_rule_broken(0, p)) ++n_sets;
            }
    char why[512];
    if (castor_check_parameters_many(par, n_sets, NULL, why, sizeof(why)) != 0) fail("the configurations are valid");

    int set_of[N_POINTS], n_r[N_POINTS];
    unsigned char linear[N_POINTS], failed[N_POINTS];
    castor_inputs U[N_POINTS];
    double r_in[N_POINTS * CASTOR_LIN_MAX], r[N_POINTS * CASTOR_LIN_MAX], f[N_POINTS * CASTOR_LIN_MAX],
        J[N_POINTS * CASTOR_LIN_MAX * CASTOR_LIN_MAX];
    for (int round = 0; round < 200; ++round) {
        const int in_range = round % 2 == 0;
        memset(U, 0, sizeof(U));
        for (int k = 0; k < N_POINTS; ++k) {
            set_of[k] = (int)(uniform() * n_sets);
            linear[k] = uniform() < 0.5;
            U[k].v = in_range ? 1.0 + 60.0 * uniform() : hostile(60.0);
            U[k].F_load = in_range ? 100.0 * uniform() : hostile(1e4);
            U[k].r_support = in_range ? 0.2 * uniform() : hostile(5.0);
            U[k].ay_support = U[k].r_support * U[k].v;
            U[k].delta_command = in_range ? 0.05 * uniform() : hostile(1.0);
            for (int i = 0; i < CASTOR_LIN_MAX; ++i)
                r_in[k * CASTOR_LIN_MAX + i] = in_range ? 1e-3 * (uniform() - 0.5) : hostile(1.0);
        }
        const int at_r = round % 4 >= 2;
        for (int i = 0; i < N_POINTS * CASTOR_LIN_MAX; ++i) f[i] = NAN;
        const int with_f = round % 5 != 4;
        const int n_failed = castor_linearize_many(par, n_sets, set_of, U, linear, at_r ? r_in : NULL, N_POINTS,
                                                   1e-6, n_r, r, with_f ? f : NULL, round % 3 ? J : NULL, failed);
        ++calls;
        if (n_failed < 0 || n_failed > N_POINTS) { fail("castor_linearize_many returns a count"); continue; }
        int counted = 0;
        for (int k = 0; k < N_POINTS; ++k) {
            if (n_r[k] < 1 || n_r[k] > CASTOR_LIN_MAX) fail("n_r in [1, CASTOR_LIN_MAX]");
            if (failed[k]) {
                ++counted;
                ++points_failed;
                if (!isnan(f[k * CASTOR_LIN_MAX])) fail("a failed point's f is NaN");
            } else {
                ++points_ok;
                if (in_range && !at_r && with_f)
                    for (int i = 0; i < n_r[k]; ++i)
                        if (!isfinite(f[k * CASTOR_LIN_MAX + i])) fail("an in-range point's f is finite");
                for (int i = n_r[k]; i < CASTOR_LIN_MAX; ++i)
                    if (!isnan(f[k * CASTOR_LIN_MAX + i])) fail("f is NaN beyond n_r");
            }
        }
        if (counted != n_failed) fail("the count is the failed points'");
    }

    /* refused arguments: -1, nothing written */
    const double sentinel = 12345.0;
    for (int i = 0; i < N_POINTS * CASTOR_LIN_MAX; ++i) f[i] = sentinel;
    int bad_set[N_POINTS];
    memcpy(bad_set, set_of, sizeof(bad_set));
    bad_set[N_POINTS - 1] = n_sets;
    const double steps[] = {0.0, -1e-6, NAN, INFINITY};
    int codes[12], nc = 0;
    codes[nc++] = castor_linearize_many(NULL, n_sets, set_of, U, linear, NULL, N_POINTS, 1e-6, n_r, r, f, J, failed);
    codes[nc++] = castor_linearize_many(par, 0, set_of, U, linear, NULL, N_POINTS, 1e-6, n_r, r, f, J, failed);
    codes[nc++] = castor_linearize_many(par, n_sets, set_of, U, linear, NULL, -1, 1e-6, n_r, r, f, J, failed);
    codes[nc++] = castor_linearize_many(par, n_sets, bad_set, U, linear, NULL, N_POINTS, 1e-6, n_r, r, f, J, failed);
    codes[nc++] = castor_linearize_many(par, n_sets, set_of, NULL, linear, NULL, N_POINTS, 1e-6, n_r, r, f, J, failed);
    codes[nc++] = castor_linearize_many(par, n_sets, set_of, U, linear, NULL, N_POINTS, 1e-6, n_r, NULL, f, J, failed);
    for (int i = 0; i < 4; ++i)
        codes[nc++] = castor_linearize_many(par, n_sets, set_of, U, linear, NULL, N_POINTS, steps[i], n_r, r, f, J,
                                            failed);
    for (int i = 0; i < nc; ++i) {
        ++refused;
        if (codes[i] != -1) fail("a bad argument is refused with -1");
    }
    for (int i = 0; i < N_POINTS * CASTOR_LIN_MAX; ++i)
        if (f[i] != sentinel) { fail("a refused call writes nothing"); break; }
    if (castor_linearize_many(par, n_sets, set_of, U, linear, NULL, 0, 1e-6, n_r, r, f, J, failed) != 0)
        fail("no points: nothing failed");
    if (castor_reduced_size_many(NULL, 1, n_r) != -1 || castor_reduced_size_many(par, -1, n_r) != -1)
        fail("castor_reduced_size_many refuses NULL and n < 0");
    if (castor_reduced_size_many(par, n_sets, n_r) != 0) fail("castor_reduced_size_many of valid sets");
    for (int k = 0; k < n_sets; ++k)
        if (n_r[k] < 3 || n_r[k] > 7) fail("a configuration's reduced state has 3 to 7 components");

    /* corrupted parameter sets: each refused, with a message in the buffer, NUL-terminated */
    for (int round = 0; round < 2000; ++round) {
        double p[CASTOR_N_PARAMETERS];
        defaults(p);
        const int i = (int)(uniform() * CASTOR_N_PARAMETERS);
        p[i] = hostile(1e12);
        char small[24];
        const size_t size = round % 5 == 0 ? sizeof(small) : sizeof(why);
        char *text = size == sizeof(small) ? small : why;
        const int code = castor_check_parameters_many(p, 1, NULL, text, size);
        ++calls;
        if (code < 0 || code > 1) fail("castor_check_parameters_many returns 0 or 1 for one set");
        if (code == 1 && (strlen(text) >= size || strncmp(text, "parameter '", size < 12 ? size - 1 : 11) != 0))
            fail("a refusal's message names the parameter");
    }
    if (castor_check_parameters_many(NULL, 1, NULL, why, sizeof(why)) != -1
        || castor_check_parameters_many(par, 1, NULL, why, 0) != -1)
        fail("castor_check_parameters_many refuses NULL and size 0");

    printf("summary failures=%ld fatal=0 calls=%ld points_ok=%ld points_failed=%ld refused=%ld\n", failures, calls,
           points_ok, points_failed, refused);
    return failures != 0;
}
