// Added inertia of a rigid ellipsoid in an ideal fluid (Lamb, Hydrodynamics, arts. 114-115, 373).
// The C twin of src/movingmass/added_inertia.py; the two agree to ~1e-13 relative.
//
// 6x6 matrices are row-major, ordered (Omega, v): blocks [[T11, T12], [T21, T22]] acting on the
// body twist (angular, linear) at a frame's origin, in that frame's axes.

#ifndef MOVINGMASS_MJPLUGIN_ELLIPSOID_H_
#define MOVINGMASS_MJPLUGIN_ELLIPSOID_H_

#ifdef __cplusplus
extern "C" {
#endif

// Carlson's symmetric elliptic integral R_D(x, y, z), x, y >= 0 (at most one zero), z > 0.
double mmh_carlson_rd(double x, double y, double z);

// Lamb's alpha_i (Tuckerman's kappa_i) of semi-axes a (3,) [m]; dimensionless, they sum to 2.
void mmh_ellipsoid_kappas(const double a[3], double kappa[3]);

// K_jk = a1 a2 a3 int_0^inf dl / ((a_j^2+l)(a_k^2+l) Delta(l)) [1/m^2], Delta = sqrt(prod(a_i^2+l)),
// by double-exponential quadrature (relative accuracy ~1e-15).
double mmh_pair_integral(const double a[3], int j, int k);

// Added inertia (36, row-major) [kg m^2 | kg m | kg] of the ellipsoid about its centre in its
// principal axes; density [kg/m^3].
void mmh_ellipsoid_added_inertia(const double a[3], double density, double theta[36]);

// Express theta_e (about frame E's origin, E axes) in frame B: centre (3,) = E's origin in B [m],
// rot (9, row-major) takes E coordinates to B coordinates. Theta_B = T^T Theta_E T with
// T = [[R^T, 0], [-R^T hat(c), R^T]], symmetrized. theta_b may not alias theta_e.
void mmh_shift_added_inertia(const double theta_e[36], const double centre[3],
                             const double rot[9], double theta_b[36]);

// Smallest eigenvalue of a symmetric 6x6 matrix (36, row-major), by cyclic Jacobi rotations.
double mmh_min_eigenvalue6(const double sym[36]);

#ifdef __cplusplus
}
#endif

#endif  // MOVINGMASS_MJPLUGIN_ELLIPSOID_H_
