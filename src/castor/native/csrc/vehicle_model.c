/* The planar vehicle's equations (vehicle_model.h): castor.vehicle's, term for term. */
#include <math.h>
#include "castor_libm.h"
#include "vehicle_model.h"

#define PI 3.141592653589793     /* Python's math.pi */

double vehicle_turn_moment(const double *par, double t)
{
    const double s = (t - par[VEHICLE_P_t_turn]) / par[VEHICLE_P_T_turn];
    if (!(0.0 < s && s < 1.0)) return 0.0;
    const double a = 2.0 * PI * s;
    return par[VEHICLE_P_M_turn] * sin(a) * 0.5 * (1.0 - cos(a));
}

double vehicle_mount_x_mean(const double *par)
{
    const int n = (int)par[VEHICLE_P_n_castors];
    double sum = par[VEHICLE_P_x_mount_1];
    if (n == 2) sum = sum + par[VEHICLE_P_x_mount_2];
    return sum / n;
}

void vehicle_static_loads(const double *par, double loads[2])
{
    const double x_main = par[VEHICLE_P_x_main];
    const int n = (int)par[VEHICLE_P_n_castors];
    const double total = x_main < 0 ? par[VEHICLE_P_m_vehicle] * par[VEHICLE_P_g] * (-x_main)
                                      / (vehicle_mount_x_mean(par) - x_main) : 0.0;
    const double share = total / n;
    loads[0] = share;
    loads[1] = n == 2 ? share : 0.0;
}

/* (F_x, F_y, M_z): the body-frame force and the yaw moment about the centre of mass */
static void forces(const double *par, const double *x, double t, const vehicle_wrenches *wr, double M_brake,
                   double F_thrust, double f[3])
{
    const double u = x[VEHICLE_X_u], w = x[VEHICLE_X_w], r = x[VEHICLE_X_r];
    const double x_main = par[VEHICLE_P_x_main];
    const double alpha = (w + r * x_main) / fmax(u, VEHICLE_U_MIN);
    const double F_main = -par[VEHICLE_P_C_main] * alpha;
    double Fx = F_thrust + par[VEHICLE_P_k_speed] * (par[VEHICLE_P_v_0] - u);
    double Fy = F_main;
    double Mz = M_brake + vehicle_turn_moment(par, t) + x_main * F_main;
    const double mounts[2][2] = {{par[VEHICLE_P_x_mount_1], par[VEHICLE_P_y_mount_1]},
                                 {par[VEHICLE_P_x_mount_2], par[VEHICLE_P_y_mount_2]}};
    for (int k = 0; k < 2; ++k) {
        Fx += wr->w[k][0];
        Fy += wr->w[k][1];
        Mz += wr->w[k][2] + mounts[k][0] * wr->w[k][1] - mounts[k][1] * wr->w[k][0];
    }
    f[0] = Fx;
    f[1] = Fy;
    f[2] = Mz;
}

void vehicle_accelerations(const double *par, const double *x, double t, const vehicle_wrenches *w, double M_brake,
                           double F_thrust, double acc[3])
{
    double f[3];
    forces(par, x, t, w, M_brake, F_thrust, f);
    const double u = x[VEHICLE_X_u], v = x[VEHICLE_X_w], r = x[VEHICLE_X_r];
    acc[0] = f[0] / par[VEHICLE_P_m_vehicle] + r * v;
    acc[1] = f[1] / par[VEHICLE_P_m_vehicle] - r * u;
    acc[2] = f[2] / par[VEHICLE_P_I_vehicle];
}

void vehicle_derivatives(const double *par, const double *x, double t, const vehicle_wrenches *w, double M_brake,
                         double F_thrust, double dx[VEHICLE_N_STATE])
{
    double acc[3];
    const double psi = x[VEHICLE_X_psi], u = x[VEHICLE_X_u], v = x[VEHICLE_X_w];
    vehicle_accelerations(par, x, t, w, M_brake, F_thrust, acc);
    const double c = cos(psi), s = sin(psi);
    dx[VEHICLE_X_X] = u * c - v * s;
    dx[VEHICLE_X_Y] = u * s + v * c;
    dx[VEHICLE_X_psi] = x[VEHICLE_X_r];
    dx[VEHICLE_X_u] = acc[0];
    dx[VEHICLE_X_w] = acc[1];
    dx[VEHICLE_X_r] = acc[2];
}

void vehicle_mount_motion(const double *par, const double *x, const double acc[3], int k, double m[6])
{
    const double X = x[VEHICLE_X_X], Y = x[VEHICLE_X_Y], psi = x[VEHICLE_X_psi];
    const double u = x[VEHICLE_X_u], w = x[VEHICLE_X_w], r = x[VEHICLE_X_r];
    const double du = acc[0], dw = acc[1], dr = acc[2];
    const double x_k = k == 1 ? par[VEHICLE_P_x_mount_1] : par[VEHICLE_P_x_mount_2];
    const double y_k = k == 1 ? par[VEHICLE_P_y_mount_1] : par[VEHICLE_P_y_mount_2];
    const double c = cos(psi), s = sin(psi);
    m[0] = u - r * y_k;
    m[1] = w + r * x_k;
    m[2] = du - r * w - dr * y_k - r * r * x_k;
    m[3] = dw + r * u + dr * x_k - r * r * y_k;
    m[4] = X + c * x_k - s * y_k;
    m[5] = Y + s * x_k + c * y_k;
}

int vehicle_substeps(double h)
{
    const double n = ceil(h / VEHICLE_SUBSTEP - 1e-9);
    return n > 1.0 ? (int)n : 1;      /* the caller bounds h (at most VEHICLE_MAX_SUBSTEPS substeps) */
}

/* the derivatives at t + tau with the wrenches continued linearly over tau */
static void f_at(const double *par, const double *y, double t, double tau, const vehicle_wrenches *w,
                 const vehicle_wrenches *rates, double M_brake, double F_thrust, double dx[VEHICLE_N_STATE])
{
    vehicle_wrenches held;
    for (int k = 0; k < 2; ++k)
        for (int i = 0; i < 3; ++i) held.w[k][i] = w->w[k][i] + rates->w[k][i] * tau;
    vehicle_derivatives(par, y, t + tau, &held, M_brake, F_thrust, dx);
}

void vehicle_rk4_step(const double *par, double *x, double t, double h, const vehicle_wrenches *w,
                      const vehicle_wrenches *rates, double M_brake, double F_thrust, int n_sub)
{
    const double dt = h / n_sub;
    double k1[VEHICLE_N_STATE], k2[VEHICLE_N_STATE], k3[VEHICLE_N_STATE], k4[VEHICLE_N_STATE], y[VEHICLE_N_STATE];
    for (int i = 0; i < n_sub; ++i) {
        const double tau = i * dt;
        f_at(par, x, t, tau, w, rates, M_brake, F_thrust, k1);
        for (int j = 0; j < VEHICLE_N_STATE; ++j) y[j] = x[j] + 0.5 * dt * k1[j];
        f_at(par, y, t, tau + 0.5 * dt, w, rates, M_brake, F_thrust, k2);
        for (int j = 0; j < VEHICLE_N_STATE; ++j) y[j] = x[j] + 0.5 * dt * k2[j];
        f_at(par, y, t, tau + 0.5 * dt, w, rates, M_brake, F_thrust, k3);
        for (int j = 0; j < VEHICLE_N_STATE; ++j) y[j] = x[j] + dt * k3[j];
        f_at(par, y, t, tau + dt, w, rates, M_brake, F_thrust, k4);
        for (int j = 0; j < VEHICLE_N_STATE; ++j)
            x[j] = x[j] + dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    }
}
