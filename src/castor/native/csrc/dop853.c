/* DOP853 (dop853.h): scipy.integrate._ivp's rk_step, DOP853._estimate_error_norm,
 * RungeKutta._step_impl's step-size control, common.select_initial_step and
 * DOP853._dense_output_impl, in the same order of operations. */
#include <float.h>
#include <math.h>
#include <string.h>
#include "castor_libm.h"
#include "dop853.h"
#include "dop853_coefficients.h"

#define DOP_SAFETY 0.9
#define DOP_MIN_FACTOR 0.2
#define DOP_MAX_FACTOR 10.0
#define DOP_ERROR_ORDER 7                         /* DOP853.error_estimator_order */
#define DOP_ERROR_EXPONENT (-1.0 / (DOP_ERROR_ORDER + 1))

#if DOP_N_STAGES_EXTENDED != CASTOR_DOP_STAGES_EXTENDED || DOP_INTERPOLATOR_POWER != CASTOR_DOP_INTERPOLATOR_POWER
#error "dop853_coefficients.h does not match dop853.h"
#endif

double castor_dop853_real_stability(void) { return DOP_REAL_STABILITY; }

double castor_dop853_rtol(double rtol) { return rtol < 100 * DBL_EPSILON ? 100 * DBL_EPSILON : rtol; }

void castor_dop853_start(castor_dop853 *d, int n, double t, const double *y, double t_bound, double rtol,
                         double atol)
{
    const double nfev = d->nfev;
    memset(d, 0, sizeof(*d));
    d->nfev = nfev;
    d->n = n;
    d->t = t;
    d->t_old = t;
    d->t_bound = t_bound;
    d->rtol = castor_dop853_rtol(rtol);
    d->atol = atol;
    memcpy(d->y, y, sizeof(double) * n);
}

static int eval(castor_dop853 *d, castor_rhs_fn fn, void *context, double t, const double *y, double *f)
{
    d->nfev += 1.0;
    return fn(context, t, y, f);
}

/* root mean square (scipy.integrate._ivp.common.norm) */
static double rms(const double *x, int n)
{
    double acc = 0.0;
    for (int i = 0; i < n; ++i) acc += x[i] * x[i];
    return sqrt(acc) / sqrt((double)n);
}

/* f at the start and scipy's select_initial_step */
static int initialize(castor_dop853 *d, castor_rhs_fn fn, void *context)
{
    const int n = d->n;
    double scale[CASTOR_MAX_STATE], a[CASTOR_MAX_STATE] = {0.0}, y1[CASTOR_MAX_STATE], f1[CASTOR_MAX_STATE];
    int code = eval(d, fn, context, d->t, d->y, d->f);
    if (code) return code;
    const double interval = fabs(d->t_bound - d->t);
    d->started = 1;
    if (interval == 0.0) {
        d->h_abs = 0.0;
        return CASTOR_STEP_OK;
    }
    for (int i = 0; i < n; ++i) scale[i] = d->atol + fabs(d->y[i]) * d->rtol;
    for (int i = 0; i < n; ++i) a[i] = d->y[i] / scale[i];
    const double d0 = rms(a, n);
    for (int i = 0; i < n; ++i) a[i] = d->f[i] / scale[i];
    const double d1 = rms(a, n);
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    h0 = fmin(h0, interval);
    for (int i = 0; i < n; ++i) y1[i] = d->y[i] + h0 * d->f[i];
    code = eval(d, fn, context, d->t + h0, y1, f1);
    if (code) return code;
    for (int i = 0; i < n; ++i) a[i] = (f1[i] - d->f[i]) / scale[i];
    const double d2 = rms(a, n) / h0;
    const double h1 = (d1 <= 1e-15 && d2 <= 1e-15) ? fmax(1e-6, h0 * 1e-3)
                                                   : pow(0.01 / fmax(d1, d2), 1.0 / (DOP_ERROR_ORDER + 1));
    d->h_abs = fmin(fmin(100 * h0, h1), interval);
    if (!isfinite(d->h_abs) || !(d->h_abs > 0.0)) return CASTOR_STEP_NONFINITE_STATE;
    return CASTOR_STEP_OK;
}

/* rk_step from (t, y) with K[0] = f(t, y) over h: the stages K[1..11], the new state y_new,
 * K[12] = f(t + h, y_new), and DOP853._estimate_error_norm; 0 or the right-hand side's code */
static int rk_step(castor_dop853 *d, castor_rhs_fn fn, void *context, double t, double h, const double *y, double *K,
                   double *y_new, double *error_norm)
{
    const int n = d->n;
    const double rtol = d->rtol, atol = d->atol;
    double ys[CASTOR_MAX_STATE];
    int code;
    /* K[s] = fun(t + c_s h, y + h sum_j a_sj K[j]) */
    for (int s = 1; s < DOP_N_STAGES; ++s) {
        for (int i = 0; i < n; ++i) {
            double acc = 0.0;
            for (int j = 0; j < s; ++j) acc += K[j * n + i] * DOP_A[s][j];
            ys[i] = y[i] + acc * h;
        }
        if ((code = eval(d, fn, context, t + DOP_C[s] * h, ys, K + s * n))) return code;
    }
    for (int i = 0; i < n; ++i) {
        double acc = 0.0;
        for (int j = 0; j < DOP_N_STAGES; ++j) acc += K[j * n + i] * DOP_B[j];
        y_new[i] = y[i] + h * acc;
    }
    if ((code = eval(d, fn, context, t + h, y_new, K + DOP_N_STAGES * n))) return code;
    /* DOP853._estimate_error_norm */
    double e5 = 0.0, e3 = 0.0;
    for (int i = 0; i < n; ++i) {
        const double scale = atol + fmax(fabs(y[i]), fabs(y_new[i])) * rtol;
        double a5 = 0.0, a3 = 0.0;
        for (int j = 0; j <= DOP_N_STAGES; ++j) {
            a5 += K[j * n + i] * DOP_E5[j];
            a3 += K[j * n + i] * DOP_E3[j];
        }
        a5 /= scale;
        a3 /= scale;
        e5 += a5 * a5;
        e3 += a3 * a3;
    }
    *error_norm = 0.0;
    if (!(e5 == 0.0 && e3 == 0.0)) *error_norm = fabs(h) * e5 / sqrt((e5 + 0.01 * e3) * n);
    return CASTOR_STEP_OK;
}

/* the factor of the next step size after an accepted step of this error norm (< 1) */
static double accepted_factor(double error_norm)
{
    return error_norm == 0.0 ? DOP_MAX_FACTOR : fmin(DOP_MAX_FACTOR, DOP_SAFETY * pow(error_norm, DOP_ERROR_EXPONENT));
}

/* one accepted step from (t, y, f) */
static int step(castor_dop853 *d, castor_rhs_fn fn, void *context)
{
    const int n = d->n;
    const double t = d->t, t_bound = d->t_bound;
    const double min_step = 10.0 * fabs(nextafter(t, INFINITY) - t);
    double *K = d->K;
    double y_new[CASTOR_MAX_STATE];
    double h_abs = d->h_abs < min_step ? min_step : d->h_abs;
    int rejected = 0, code;
    for (;;) {
        if (h_abs < min_step) return CASTOR_STEP_STEP_TOO_SMALL;
        double h = h_abs, t_new = t + h;
        if (t_new - t_bound > 0) t_new = t_bound;
        h = t_new - t;
        h_abs = fabs(h);
        double error_norm;
        for (int i = 0; i < n; ++i) K[i] = d->f[i];
        if ((code = rk_step(d, fn, context, t, h, d->y, K, y_new, &error_norm))) return code;
        /* a NaN error norm is a rejection, as in scipy (error_norm < 1 is false; the step shrinks by
         * MIN_FACTOR, max(0.2, nan) in Python) until it becomes too small */
        if (error_norm < 1.0) {
            double factor = accepted_factor(error_norm);
            if (rejected) factor = fmin(1.0, factor);
            d->h_previous = h;
            for (int i = 0; i < n; ++i) {
                d->y_old[i] = d->y[i];
                d->y[i] = y_new[i];
                d->f[i] = K[DOP_N_STAGES * n + i];
            }
            d->t_old = t;
            d->t = t_new;
            d->h_abs = h_abs * factor;
            d->stepped = 1;
            d->dense_valid = 0;          /* the interpolant belongs to the previous step */
            return CASTOR_STEP_OK;
        }
        h_abs *= isnan(error_norm) ? DOP_MIN_FACTOR : fmax(DOP_MIN_FACTOR, DOP_SAFETY * pow(error_norm, DOP_ERROR_EXPONENT));
        rejected = 1;
    }
}

/* the interpolant F (7 x n) of the last step from its 16 stages (DOP853._dense_output_impl) */
static void interpolant(const castor_dop853 *d, double *F)
{
    const int n = d->n;
    const double h = d->h_previous;
    const double *K = d->K;
    for (int i = 0; i < n; ++i) {
        const double dy = d->y[i] - d->y_old[i], f_old = K[i];
        F[0 * n + i] = dy;
        F[1 * n + i] = h * f_old - dy;
        F[2 * n + i] = 2 * dy - h * (d->f[i] + f_old);
        for (int r = 0; r < 4; ++r) {
            double acc = 0.0;
            for (int j = 0; j < DOP_N_STAGES_EXTENDED; ++j) acc += DOP_D[r][j] * K[j * n + i];
            F[(3 + r) * n + i] = h * acc;
        }
    }
}

/* DOP853._dense_output_impl: the three extra stages and the interpolant F */
static int dense(castor_dop853 *d, castor_rhs_fn fn, void *context)
{
    const int n = d->n;
    const double h = d->h_previous, t_old = d->t_old;
    double *K = d->K, ys[CASTOR_MAX_STATE] = {0.0};
    int code;
    for (int s = DOP_N_STAGES + 1; s < DOP_N_STAGES_EXTENDED; ++s) {
        for (int i = 0; i < n; ++i) {
            double acc = 0.0;
            for (int j = 0; j < s; ++j) acc += K[j * n + i] * DOP_A[s][j];
            ys[i] = d->y_old[i] + acc * h;
        }
        if ((code = eval(d, fn, context, t_old + DOP_C[s] * h, ys, K + s * n))) return code;
    }
    interpolant(d, d->F);
    d->dense_valid = 1;
    return CASTOR_STEP_OK;
}

int castor_dop853_inconsistency(const castor_dop853 *d)
{
    const int n = d->n;
    if (!d->stepped) return 0;
    if (d->h_previous != d->t - d->t_old) return 1;          /* a step's size is its end less its start */
    if (memcmp(d->K + DOP_N_STAGES * n, d->f, sizeof(double) * (size_t)n) != 0) return 2;   /* K[12] = f */
    if (d->dense_valid) {
        double F[CASTOR_DOP_INTERPOLATOR_POWER * CASTOR_MAX_STATE];
        interpolant(d, F);
        if (memcmp(F, d->F, sizeof(double) * (size_t)(CASTOR_DOP_INTERPOLATOR_POWER * n)) != 0) return 3;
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

int castor_dop853_replay(const castor_dop853 *d, castor_rhs_fn fn, void *context, castor_dop853_replayed *r)
{
    const int n = d->n;
    castor_dop853 e = *d;
    double error_norm;
    int code;
    if ((code = eval(&e, fn, context, d->t_old, d->y_old, e.K))) return code;      /* K[0] = f(t_old, y_old) */
    if ((code = rk_step(&e, fn, context, d->t_old, d->h_previous, d->y_old, e.K, e.y, &error_norm))) return code;
    memcpy(e.f, e.K + DOP_N_STAGES * n, sizeof(double) * (size_t)n);
    if (d->dense_valid && (code = dense(&e, fn, context))) return code;
    const int stages = d->dense_valid ? DOP_N_STAGES_EXTENDED : DOP_N_STAGES + 1;
    r->gap_K = relative_gap(e.K, d->K, stages * n);
    r->gap_y = fmax(relative_gap(e.y, d->y, n), relative_gap(e.f, d->f, n));
    r->error_norm = error_norm;
    const double factor = accepted_factor(error_norm);
    r->h_low = fabs(d->h_previous) * fmin(1.0, factor);     /* after a rejection on the way, or not */
    r->h_high = fabs(d->h_previous) * factor;
    return CASTOR_STEP_OK;
}

/* Dop853DenseOutput._call_impl: Horner-like in x and (1 - x) over the reversed F */
static void interpolate(const castor_dop853 *d, double t, double *y_out)
{
    const int n = d->n;
    const double x = (t - d->t_old) / d->h_previous;
    for (int i = 0; i < n; ++i) {
        double acc = 0.0;
        for (int k = 0; k < DOP_INTERPOLATOR_POWER; ++k) {
            acc += d->F[(DOP_INTERPOLATOR_POWER - 1 - k) * n + i];
            acc *= (k % 2 == 0) ? x : 1.0 - x;
        }
        y_out[i] = acc + d->y_old[i];
    }
}

void castor_dop853_interpolate(const castor_dop853 *d, double t, double *y_out) { interpolate(d, t, y_out); }

/* 0, or STEER_RANGE + j for the first watched component of y out of range, or NONFINITE_STATE */
static int judge(const double *y, int n, const int *watch, int n_watch, double max_abs)
{
    for (int i = 0; i < n; ++i)
        if (!isfinite(y[i])) return CASTOR_STEP_NONFINITE_STATE;
    for (int j = 0; j < n_watch; ++j)
        if (fabs(y[watch[j]]) > max_abs) return CASTOR_STEP_STEER_RANGE + j;
    return CASTOR_STEP_OK;
}

int castor_dop853_advance(castor_dop853 *d, castor_rhs_fn fn, void *context, double t_target, double max_steps,
                          const int *watch, int n_watch, double max_abs, double *y_out)
{
    int code;
    if (t_target > d->t_bound) return CASTOR_STEP_BEYOND_BOUND;
    if (!d->started && (code = initialize(d, fn, context))) return code;
    double steps = 0.0;
    int retried = 0;
    while (d->t < t_target) {
        if (steps >= max_steps) return CASTOR_STEP_TOO_MANY_STEPS;
        if ((code = step(d, fn, context))) return code;
        steps += 1.0;
        int bad = judge(d->y, d->n, watch, n_watch, max_abs);
        if (bad && !retried && d->t > t_target && d->t_old < t_target) {
            /* the step went past the target and left the range there: take it again from its start,
             * bounded by the target (steps rejected on the way included), and judge the state there:
             * a valid state is never refused for a step that only overshot */
            const double bound = d->t_bound;
            memcpy(d->y, d->y_old, sizeof(double) * d->n);
            memcpy(d->f, d->K, sizeof(double) * d->n);
            d->t = d->t_old;
            d->h_abs = fabs(d->h_previous);
            d->t_bound = t_target;
            retried = 1;
            code = CASTOR_STEP_OK;
            while (!code && d->t < t_target && !(bad = judge(d->y, d->n, watch, n_watch, max_abs))) {
                if (steps >= max_steps) code = CASTOR_STEP_TOO_MANY_STEPS;
                else code = step(d, fn, context);
                steps += 1.0;
            }
            d->t_bound = bound;
            if (code) return code;
            bad = judge(d->y, d->n, watch, n_watch, max_abs);
        }
        if (bad) return bad;
        if (d->t >= d->t_bound) break;
    }
    if (d->t == t_target) {
        memcpy(y_out, d->y, sizeof(double) * d->n);
        return CASTOR_STEP_OK;
    }
    if (!d->stepped || t_target < d->t_old) return CASTOR_STEP_BEYOND_BOUND;   /* nothing to interpolate */
    if (!d->dense_valid && (code = dense(d, fn, context))) return code;
    interpolate(d, t_target, y_out);
    return judge(y_out, d->n, watch, n_watch, max_abs);    /* the state handed out is judged too */
}
