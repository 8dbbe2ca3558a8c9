/* The reduced dynamics of many gears at many operating points, and their Jacobians, in one call
 * (castor.physics.batched; the scalar path is castor.physics.linearization).
 *
 * The reduced state r is the integrator state s (castor_model.h) without the cyclic x and theta:
 * the kept positions (y on an elastic support, delta, psi unless rigid_camber), then every
 * independent velocity and, with the elastic tyre, y_tyre (docs/model.md, "Linearization"). x and
 * theta come from the straight-rolling state the point starts from.
 */
#ifndef CASTOR_LINEARIZE_H
#define CASTOR_LINEARIZE_H

#include <stddef.h>
#include "castor_model.h"

/* the largest reduced state (CASTOR_MAX_STATE, castor.spec.schema.MAX_STATE, less x and theta): the
 * stride of the outputs */
#define CASTOR_LIN_MAX (CASTOR_MAX_STATE - 2)

/* At n points: point k is the parameter set par[set_of[k]] (rows of CASTOR_N_PARAMETERS, catalogue
 * order, validated beforehand: castor_check_parameters_many; its initial conditions are replaced by
 * 0, and with linear_tyre[k] nonzero its alpha_sat too: straight running, where the saturating tyre
 * has the linear one's slope) with the inputs U[k]. Each point starts from the consistent
 * straight-rolling state of those inputs (castor_initial_state); r is its reduced state, or r_in[k]
 * unless r_in is NULL. Writes the reduced state's size n_r[k], r_out[k] (the r evaluated at) and,
 * unless NULL, f_out[k] = dr/dt there and the Jacobian J_out[k] (row major,
 * J[i][j] = d f_i / d r_j) by central differences of step ``step`` (truncation error O(step^2)), each
 * with the stride CASTOR_LIN_MAX (J: its square); failed[k] 1 where the configuration has no
 * coordinate partition or the mass matrix or the constraints are singular (its outputs NaN), else 0.
 * Returns the number of failed points, or -1 for a NULL pointer, n < 0, n_sets < 1, a set_of[k]
 * outside [0, n_sets) or a step that is not a finite number > 0 (then nothing is written). */
CASTOR_API int castor_linearize_many(const double *par, int n_sets, const int *set_of, const castor_inputs *U,
                                     const unsigned char *linear_tyre, const double *r_in, int n, double step,
                                     int *n_r, double *r_out, double *f_out, double *J_out, unsigned char *failed);

/* The reduced state's size n_r[k] of each of n parameter sets (0 where castor_model_init fails);
 * 0, or -1 for a NULL pointer or n < 0. */
CASTOR_API int castor_reduced_size_many(const double *par, int n, int *n_r);

/* castor_check_parameters (the catalogue's ranges and castor.spec.rules, castor_component.h) of n
 * parameter sets (rows of CASTOR_N_PARAMETERS), the parameters changed[i] (NULL: any) blamed first for a
 * rule: 0 when all pass, else 1 + the index of the first set that fails, with its message in why[size]
 * ("parameter 'name' = value is invalid: allowed ...", castor.ParameterError's words); -1 for a NULL
 * pointer, n < 0 or size 0. */
CASTOR_API int castor_check_parameters_many(const double *par, int n, const unsigned char *changed, char *why,
                                            size_t size);

#endif
