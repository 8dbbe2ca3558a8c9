/* DOP853 (Hairer, Norsett & Wanner) as scipy.integrate.DOP853 runs it: the same stages,
 * error norm, step-size control, initial step and 7th-order dense output, with the same
 * coefficients (dop853_coefficients.h): a NaN error estimate is a rejection, as in scipy. The
 * integrator owns its state in one record,
 * castor_dop853, which FMU states save and restore field by field (castor_state.c).
 * The right-hand side is a function pointer: the integrator knows nothing of the castor.
 */
#ifndef CASTOR_DOP853_H
#define CASTOR_DOP853_H

#include "castor_layout.h"

#define CASTOR_DOP_STAGES_EXTENDED 16
#define CASTOR_DOP_INTERPOLATOR_POWER 7

/* dy/dt = f(t, y); returns 0, or a nonzero CASTOR_STEP_ code */
typedef int (*castor_rhs_fn)(void *context, double t, const double *y, double *f);

typedef struct {
    int n;                 /* state size, <= CASTOR_MAX_STATE */
    int started;           /* f and h_abs are valid (scipy: the solver exists) */
    int stepped;           /* t_old, y_old, h_previous and K describe the last step */
    int dense_valid;       /* K's dense-output stages and F are that step's interpolant */
    double t, t_old, h_abs, h_previous, t_bound, rtol, atol;
    double nfev;           /* right-hand side evaluations so far */
    double y[CASTOR_MAX_STATE], f[CASTOR_MAX_STATE], y_old[CASTOR_MAX_STATE];
    double K[CASTOR_DOP_STAGES_EXTENDED * CASTOR_MAX_STATE];   /* stage s of component i: K[s * n + i] */
    double F[CASTOR_DOP_INTERPOLATOR_POWER * CASTOR_MAX_STATE];
} castor_dop853;

/* the relative tolerance used: rtol raised to 100 machine epsilons, as scipy's validate_tol does */
CASTOR_HIDDEN double castor_dop853_rtol(double rtol);

/* h lambda below which a decaying mode of rate lambda [1/s] is stepped stably (the method's stability
 * interval on the negative real axis, 6.39, from its coefficients) */
CASTOR_HIDDEN double castor_dop853_real_stability(void);

/* A fresh integrator at (t, y) that may not step past t_bound (inf: unbounded); rtol is raised to
 * 100 machine epsilons as scipy does. It evaluates nothing until it first advances. */
CASTOR_HIDDEN void castor_dop853_start(castor_dop853 *d, int n, double t, const double *y, double t_bound, double rtol,
                         double atol);

/* Step until t reaches t_target (free steps: the last may pass it) and write the state at t_target
 * into y_out (dense output). A step that leaves |y[watch[j]]| <= max_abs past t_target is retaken to
 * end at t_target and judged there. Returns 0, or CASTOR_STEP_: STEER_RANGE + j for watch[j], or
 * another failure; at most max_steps steps. */
CASTOR_HIDDEN int castor_dop853_advance(castor_dop853 *d, castor_rhs_fn fn, void *context, double t_target, double max_steps,
                          const int *watch, int n_watch, double max_abs, double *y_out);

/* The dense output of the last step at t (valid when d->dense_valid) into y_out */
CASTOR_HIDDEN void castor_dop853_interpolate(const castor_dop853 *d, double t, double *y_out);

/* 0 when the record's last step is consistent (what a step and its dense output write): else 1 its
 * size is not its end less its start, 2 its last stage is not the derivative f, 3 the interpolant
 * is not the one of its stages. Exact comparisons: the integrator computes them so. */
CASTOR_HIDDEN int castor_dop853_inconsistency(const castor_dop853 *d);

/* The last step taken again from (t_old, y_old) over h_previous: how far the record's stages (with
 * the dense-output ones when dense_valid), y and f lie from it (relative to 1 + their size), its error
 * norm (< 1 for an accepted step) and the range of next step sizes h_abs it gives (h_previous times
 * the step-size factor, capped at 1 after a rejection). */
typedef struct {
    double gap_K, gap_y, error_norm, h_low, h_high;
} castor_dop853_replayed;

/* castor_dop853_replayed of the record's last step (needs d->stepped, rtol and atol); 0 or the
 * right-hand side's code */
CASTOR_HIDDEN int castor_dop853_replay(const castor_dop853 *d, castor_rhs_fn fn, void *context,
                                       castor_dop853_replayed *r);

#endif
