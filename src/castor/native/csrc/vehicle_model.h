/* The planar vehicle of VehicleNative.fmu: its equations in C (docs/cosimulation.md, section 1).
 *
 * The implementation of castor.vehicle's equations, which are its declared test oracle (Vehicle.fmu,
 * pythonfmu, runs them; tests/test_vehicle_native.py compares the two FMUs). Every expression keeps
 * the Python's order of operations, so that both round alike. Parameters are par[VEHICLE_N_PARAMETERS]
 * (vehicle_layout.h, generated from the catalogue), the state x[VEHICLE_N_STATE] = (X, Y, psi, u, w, r).
 */
#ifndef VEHICLE_MODEL_H
#define VEHICLE_MODEL_H

#include "vehicle_layout.h"

/* a castor's wrench on the vehicle at its mount: (Fx, Fy, Mz) [N, N, N m], body frame */
typedef struct { double w[2][3]; } vehicle_wrenches;   /* w[k - 1]: castor k's */

/* the S-turn program's yaw moment [N m] at time t [s] */
VEHICLE_HIDDEN double vehicle_turn_moment(const double *par, double t);
/* the castors' mean mount x [m] (the first n_castors) */
VEHICLE_HIDDEN double vehicle_mount_x_mean(const double *par);
/* the static vertical load [N] on each castor */
VEHICLE_HIDDEN void vehicle_static_loads(const double *par, double loads[2]);
/* (du/dt, dw/dt, dr/dt) under the wrenches */
VEHICLE_HIDDEN void vehicle_accelerations(const double *par, const double *x, double t, const vehicle_wrenches *w,
                                          double M_brake, double F_thrust, double acc[3]);
/* d/dt of the state */
VEHICLE_HIDDEN void vehicle_derivatives(const double *par, const double *x, double t, const vehicle_wrenches *w,
                                        double M_brake, double F_thrust, double dx[VEHICLE_N_STATE]);
/* mount k's (1 or 2) motion: v, vy, ax, ay, x, y (castor.vehicle.MOUNT_NAMES) */
VEHICLE_HIDDEN void vehicle_mount_motion(const double *par, const double *x, const double acc[3], int k,
                                         double motion[6]);
/* the substeps of a communication step of h [s] (castor.vehicle.substeps) */
VEHICLE_HIDDEN int vehicle_substeps(double h);
/* x after h [s] from t, by n_sub classical Runge-Kutta steps, the wrenches changing at `rates` */
VEHICLE_HIDDEN void vehicle_rk4_step(const double *par, double *x, double t, double h, const vehicle_wrenches *w,
                                     const vehicle_wrenches *rates, double M_brake, double F_thrust, int n_sub);

#endif
