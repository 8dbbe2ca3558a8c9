/* The castor's constrained dynamics in C: the model of docs/model.md.
 *
 * Coordinates q = [x, y, z, delta, psi, theta]. The integrator state s holds the
 * independent coordinates of the coordinate partition (castor_partition): the
 * positions x, (y: elastic support), delta, (psi: free camber), theta; the free
 * velocities (yd: tyre on an elastic support), deltad, (psid); y_tyre (tyre).
 * The remaining coordinates are projected onto the constraint manifold at every
 * evaluation. The accelerations come from the Udwadia-Kalaba equation in its
 * full-rank form. The expressions are generated (castor_terms.h); the numpy
 * implementation in castor.oracle is the test oracle of this one.
 */
#ifndef CASTOR_MODEL_H
#define CASTOR_MODEL_H

#include <stddef.h>
#include "castor_layout.h"

/* The C API is exported only from the library that Python loads (built with CASTOR_EXPORT_API);
 * in an FMU's binary it stays internal, so that two libraries in one process never bind to each
 * other's functions. */
#if defined(CASTOR_EXPORT_API) && defined(_WIN32)
#define CASTOR_API __declspec(dllexport)
#elif defined(CASTOR_EXPORT_API) && defined(__GNUC__)
#define CASTOR_API __attribute__((visibility("default")))
#elif defined(__GNUC__) && !defined(_WIN32)
#define CASTOR_API __attribute__((visibility("hidden")))
#else
#define CASTOR_API
#endif

#define CASTOR_NQ 6                /* generalized coordinates */
#define CASTOR_MAX_ROWS 6          /* constraint rows */
#define CASTOR_TYRE_V_MIN 0.1      /* m/s: the tread damping's speed floor (castor.oracle.tyre.V_MIN) */

/* the indices of q, CASTOR_QX ... CASTOR_QTHETA, are generated in castor_layout.h (castor.spec.schema.COORDINATES) */

/* castor_outputs' second buffer (CASTOR_FULL_ in castor_layout.h): q, qd, qdd and the constraint forces,
 * 0 where a row does not apply */

/* castor_inputs, the inputs at one instant, is generated in castor_layout.h (from the catalogue) */

/* the coordinate partition of a configuration (castor.oracle.manifold.Manifold) */
typedef struct {
    int rigid, tyre, rigid_camber;
    int quasi;          /* 1: the first independent velocity is e_s . v_A (tyre on an elastic support) */
    int k;              /* constraint rows: contact rows, xd = v, (y = y_s), (psid = 0) */
    int nc;             /* contact rows that are constraints: 3, or 2 with the tyre */
    int npos, nind, n;  /* positions, independent velocities, state size */
    int pos[5], ind[3];
    int i_delta, i_psi; /* their indices in s; i_psi = -1 with a rigid camber */
} castor_partition;

typedef struct {
    int tyre_model;                          /* CASTOR_TYRE_: the tyre law of castor_model.c's switch */
    double p[CASTOR_N_TERMS_PARAMETERS];     /* parameters of the generated terms */
    double K_camber, sigma, K_lateral, K_steer, freeplay, M_friction, friction_rate;
    double sigma_tyre, a_contact, C_F_alpha, C_M_alpha, kappa_tyre, alpha_sat;
    castor_partition L;
} castor_model;

/* The model of the parameters par[CASTOR_N_PARAMETERS] (catalogue order; they are validated
 * beforehand). Returns 0, or 1 when the configuration leaves no coordinate partition or names
 * no tyre model. */
CASTOR_API int castor_model_init(castor_model *m, const double *par);
CASTOR_API int castor_model_state_size(const castor_model *m);
/* the wheel offset d [m] from the trail (eq. 1: t = R tan(rake) - d / cos(rake)) */
CASTOR_HIDDEN double castor_offset(const double *par);
CASTOR_API size_t castor_model_size(void);

/* ds/dt at the state s; 0, or 1 for a singular mass matrix or constraints (as all below) */
CASTOR_API int castor_rhs(const castor_model *m, const castor_inputs *u, const double *s, double *sdot);
/* (q, qd) on the constraint manifold */
CASTOR_API int castor_full_state(const castor_model *m, const castor_inputs *u, const double *s, double *q,
                                 double *qd);
/* out[CASTOR_N_OUTPUTS] (contact_ok as 1.0 / 0.0) and, unless NULL, full[CASTOR_N_FULL] */
CASTOR_API int castor_outputs(const castor_model *m, const castor_inputs *u, const double *s, double *out,
                              double *full);
/* castor_outputs at n_times states S (n_times x n) with inputs U; 0, or 1 + the index of a failure */
CASTOR_API int castor_outputs_many(const castor_model *m, const castor_inputs *U, const double *S, int n_times,
                                   double *out, double *full);
/* The consistent initial state of par's initial conditions (docs/model.md section 4) */
CASTOR_API int castor_initial_state(const castor_model *m, const double *par, const castor_inputs *u, double *s);
/* An input jump at a state s (in place): velocities projected by the mass-weighted least change onto
 * the new constraints (the momentum M qd + B r_s kept less the constraints' impulses when the yaw rate
 * jumps); impulse[2]: the castor's impulse on the support along ground x and y [N s]. */
CASTOR_API int castor_jump(const castor_model *m, const castor_inputs *u_old, const castor_inputs *u_new,
                           double *s, double *impulse);

/* The arguments of the right-hand side's non-smooth terms at the state s (Model Exchange's event
 * indicators, castor_continuous.c): where each switches is said in castor.spec.continuous. */
typedef struct {
    double steer_deflection;    /* delta - delta_command [rad]: the freeplay band is |.| <= freeplay / 2 */
    double F_normal;            /* the ground's normal force [N]: < 0 would lift the wheel off */
    double alpha;               /* the elastic tyre's slip angle atan(y_tyre / sigma_tyre) [rad] (0: rigid) */
    double rolling_speed;       /* the elastic tyre's rolling speed V [m/s] (0: rigid) */
} castor_switch_values;

CASTOR_HIDDEN int castor_switches(const castor_model *m, const castor_inputs *u, const double *s,
                                  castor_switch_values *w);

#endif
