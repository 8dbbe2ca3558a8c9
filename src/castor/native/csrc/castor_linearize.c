/* The reduced dynamics of many operating points and their Jacobians (castor_linearize.h): the same
 * steps as castor.physics.linearization's _Reduced over the same right-hand side (castor_rhs), so that
 * the batch's matrices are the scalar path's, point by point.
 */
#include <math.h>
#include <string.h>
#include "castor_linearize.h"
#define CASTOR_COMPONENT_INTERNAL       /* castor_check_parameters */
#include "castor_component.h"

/* a point's model and straight-rolling state: rebuilt only when the parameter set or the flags change */
typedef struct {
    int set, straight;             /* what the model was built from (set -1: none yet) */
    int ok;                        /* castor_model_init succeeded */
    double par[CASTOR_N_PARAMETERS];
    castor_model m;
} point_model;

static void load_model(point_model *pm, const double *par, int set, int straight)
{
    if (pm->set == set && pm->straight == straight) return;
    pm->set = set;
    pm->straight = straight;
    memcpy(pm->par, par + (size_t)set * CASTOR_N_PARAMETERS, sizeof(pm->par));
    /* about straight rolling at rest relative to the support (castor.physics.linearization._Reduced) */
    pm->par[CASTOR_P_delta_0] = 0.0;
    pm->par[CASTOR_P_psi_0] = 0.0;
    pm->par[CASTOR_P_delta_dot_0] = 0.0;
    pm->par[CASTOR_P_y_0] = 0.0;
    pm->par[CASTOR_P_y_tyre_0] = 0.0;
    if (straight) pm->par[CASTOR_P_alpha_sat] = 0.0;    /* the saturating tyre's slope at alpha = 0 is the linear one's */
    pm->ok = castor_model_init(&pm->m, pm->par) == 0 && pm->m.L.n - 2 <= CASTOR_LIN_MAX;
}

/* the indices in s of r's components: the positions but x (the first) and theta (the last), then the rest */
static int reduced_indices(const castor_partition *L, int *keep)
{
    int nr = 0;
    for (int j = 1; j < L->npos - 1; ++j) keep[nr++] = j;
    for (int j = L->npos; j < L->n; ++j) keep[nr++] = j;
    return nr;
}

/* f(r): the reduced part of ds/dt at s0 with r in place; 1 if the right-hand side fails */
static int reduced_rhs(const castor_model *m, const castor_inputs *u, const double *s0, const int *keep, int nr,
                       const double *r, double *f)
{
    double s[CASTOR_MAX_STATE], sdot[CASTOR_MAX_STATE];
    memcpy(s, s0, sizeof(double) * (size_t)m->L.n);
    for (int i = 0; i < nr; ++i) s[keep[i]] = r[i];
    if (castor_rhs(m, u, s, sdot)) return 1;
    for (int i = 0; i < nr; ++i) f[i] = sdot[keep[i]];
    return 0;
}

static void fill_nan(double *x, size_t count)
{
    for (size_t i = 0; i < count; ++i) x[i] = NAN;
}

int castor_linearize_many(const double *par, int n_sets, const int *set_of, const castor_inputs *U,
                          const unsigned char *linear_tyre, const double *r_in, int n, double step, int *n_r,
                          double *r_out, double *f_out, double *J_out, unsigned char *failed)
{
    if (!par || !set_of || !U || !linear_tyre || !n_r || !r_out || !failed || n < 0 || n_sets < 1
        || !(isfinite(step) && step > 0.0))
        return -1;
    for (int k = 0; k < n; ++k)
        if (set_of[k] < 0 || set_of[k] >= n_sets) return -1;
    point_model pm;
    pm.set = -1;
    pm.straight = -1;
    int n_failed = 0;
    for (int k = 0; k < n; ++k) {
        const size_t at = (size_t)k * CASTOR_LIN_MAX;
        double *r = r_out + at, *f = f_out ? f_out + at : NULL, *J = J_out ? J_out + at * CASTOR_LIN_MAX : NULL;
        fill_nan(r, CASTOR_LIN_MAX);
        if (f) fill_nan(f, CASTOR_LIN_MAX);
        if (J) fill_nan(J, (size_t)CASTOR_LIN_MAX * CASTOR_LIN_MAX);
        n_r[k] = 0;
        failed[k] = 1;
        load_model(&pm, par, set_of[k], linear_tyre[k] != 0);
        if (!pm.ok) {
            ++n_failed;
            continue;
        }
        const castor_model *m = &pm.m;
        const castor_inputs *u = U + k;
        double s0[CASTOR_MAX_STATE], rk[CASTOR_LIN_MAX], fk[CASTOR_LIN_MAX], fp[CASTOR_LIN_MAX],
            fm[CASTOR_LIN_MAX];
        int keep[CASTOR_LIN_MAX];
        const int nr = reduced_indices(&m->L, keep);
        n_r[k] = nr;
        int bad = castor_initial_state(m, pm.par, u, s0);
        for (int i = 0; i < nr; ++i) rk[i] = r_in ? r_in[at + i] : s0[keep[i]];
        if (f) bad = bad || reduced_rhs(m, u, s0, keep, nr, rk, fk);
        for (int j = 0; J && !bad && j < nr; ++j) {      /* central differences, as _Reduced.jacobian */
            double rp[CASTOR_LIN_MAX], rm[CASTOR_LIN_MAX];
            for (int i = 0; i < nr; ++i) {              /* r +/- step e_j, as numpy adds the vector e_j */
                const double e = i == j ? step : 0.0;
                rp[i] = rk[i] + e;
                rm[i] = rk[i] - e;
            }
            bad = reduced_rhs(m, u, s0, keep, nr, rp, fp) || reduced_rhs(m, u, s0, keep, nr, rm, fm);
            for (int i = 0; !bad && i < nr; ++i) J[i * CASTOR_LIN_MAX + j] = (fp[i] - fm[i]) / (2 * step);
        }
        if (bad) {
            if (J) fill_nan(J, (size_t)CASTOR_LIN_MAX * CASTOR_LIN_MAX);
            ++n_failed;
            continue;
        }
        memcpy(r, rk, sizeof(double) * (size_t)nr);
        if (f) memcpy(f, fk, sizeof(double) * (size_t)nr);
        failed[k] = 0;
    }
    return n_failed;
}

int castor_reduced_size_many(const double *par, int n, int *n_r)
{
    if (!par || !n_r || n < 0) return -1;
    point_model pm;
    for (int k = 0; k < n; ++k) {
        pm.set = -1;
        pm.straight = -1;
        load_model(&pm, par, k, 0);
        int keep[CASTOR_LIN_MAX];
        n_r[k] = pm.ok ? reduced_indices(&pm.m.L, keep) : 0;
    }
    return 0;
}

int castor_check_parameters_many(const double *par, int n, const unsigned char *changed, char *why, size_t size)
{
    if (!par || !why || n < 0 || size == 0) return -1;
    why[0] = '\0';
    for (int k = 0; k < n; ++k)
        if (castor_check_parameters(par + (size_t)k * CASTOR_N_PARAMETERS, changed, 1, why, size)
            != CASTOR_STATUS_OK)
            return 1 + k;
    return 0;
}
