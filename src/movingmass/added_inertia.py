"""Added inertia (virtual mass) of a rigid ellipsoid in an ideal fluid.

Lamb, *Hydrodynamics* (6th ed., 1932), arts. 114-115 and 373; the same coefficients appear in
MuJoCo's ellipsoid fluid model (Tuckerman's kappa integrals). The paper orders 6-vectors as
(angular, linear), so the 6x6 matrices here are blocks [[Theta_11, Theta_12], [Theta_21,
Theta_22]] acting on the twist (Omega, v) at the body frame origin, in body axes.
"""

from __future__ import annotations

import numpy as np

from movingmass._linalg import hat

__all__ = ["ellipsoid_kappas", "ellipsoid_added_inertia", "shift_added_inertia"]


def _check_semi_axes(semi_axes) -> np.ndarray:
    try:
        a = np.asarray(semi_axes, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"semi_axes must be three positive finite lengths [m], got {semi_axes!r}") from None
    if a.shape != (3,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"semi_axes must be three positive finite lengths [m], got {semi_axes!r}")
    return a


def ellipsoid_kappas(semi_axes) -> np.ndarray:
    """Lamb's alpha_i (Tuckerman's kappa_i), shape (3,), dimensionless; they sum to 2.

    alpha_i = a1 a2 a3 * int_0^inf dl / ((a_i^2 + l) sqrt((a1^2+l)(a2^2+l)(a3^2+l)))
            = (2/3) a1 a2 a3 R_D(a_j^2, a_k^2, a_i^2),
    with Carlson's symmetric integral R_D, exact to round-off for every shape (sphere: 2/3).
    """
    from scipy import special   # here, not at import: `import movingmass` does not need scipy

    a = _check_semi_axes(semi_axes)
    s = a * a
    vol = a.prod()
    return np.array([2.0 / 3.0 * vol * special.elliprd(s[(i + 1) % 3], s[(i + 2) % 3], s[i])
                     for i in range(3)])


def _pair_integral(a: np.ndarray, j: int, k: int) -> float:
    """K_jk = a1 a2 a3 int_0^inf dl / ((a_j^2+l)(a_k^2+l) Delta(l)), by quadrature.

    alpha_k - alpha_j = (a_j^2 - a_k^2) K_jk; computing K directly avoids the 0/0 of Lamb's
    rotational formula when two semi-axes are (nearly) equal.
    """
    from scipy import integrate   # here, not at import (as in ellipsoid_kappas)

    s = a * a

    def f(u):  # l = u / (1 - u) maps [0, inf) to [0, 1)
        l = u / (1.0 - u)
        delta = np.sqrt((s[0] + l) * (s[1] + l) * (s[2] + l))
        return a.prod() / ((s[j] + l) * (s[k] + l) * delta) / (1.0 - u) ** 2

    val, _ = integrate.quad(f, 0.0, 1.0, epsabs=0.0, epsrel=1e-13, limit=200)
    return val


def ellipsoid_added_inertia(semi_axes, density: float) -> np.ndarray:
    """6x6 added inertia Theta^f [kg m^2 | kg m | kg] of an ellipsoid about its centre.

    Principal axes = body axes, ordering (Omega, v). Diagonal:
    translational  Theta_22,i = rho V alpha_i / (2 - alpha_i);
    rotational     Theta_11,i = (rho V / 5) (a_j^2 - a_k^2)^2 K_jk / (2 - (a_j^2 + a_k^2) K_jk),
    which is Lamb's (a_j^2-a_k^2)^2 (alpha_k-alpha_j) / (2(a_j^2-a_k^2) + (a_j^2+a_k^2)(alpha_j-alpha_k))
    written without the cancellation; it is exactly 0 about an axis of revolution.
    """
    a = _check_semi_axes(semi_axes)
    rho = float(density)
    if not np.isfinite(rho) or rho <= 0:
        raise ValueError(f"density must be positive and finite [kg/m^3], got {density!r}")
    mass = rho * 4.0 / 3.0 * np.pi * a.prod()
    alpha = ellipsoid_kappas(a)
    theta = np.zeros((6, 6))
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        theta[3 + i, 3 + i] = mass * alpha[i] / (2.0 - alpha[i])
        d = a[j] ** 2 - a[k] ** 2
        if d != 0.0:
            kk = _pair_integral(a, j, k)
            theta[i, i] = mass / 5.0 * d * d * kk / (2.0 - (a[j] ** 2 + a[k] ** 2) * kk)
    return theta


def shift_added_inertia(theta, centre=(0.0, 0.0, 0.0), rotation=None) -> np.ndarray:
    """Express a 6x6 added inertia given in a frame E in the body frame B.

    theta: (6, 6) about E's origin in E's axes. centre: (3,) position of E's origin in B [m].
    rotation: (3, 3) matrix taking E-axis coordinates to B-axis coordinates (identity if None).
    The twist transforms as Omega_E = R^T Omega_B, v_E = R^T (v_B + Omega_B x c), so
    Theta_B = T^T Theta_E T with T = [[R^T, 0], [-R^T hat(c), R^T]]; an offset c creates the
    Theta_12 coupling.
    """
    th = np.asarray(theta, dtype=float)
    c = np.asarray(centre, dtype=float)
    r = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    if th.shape != (6, 6) or c.shape != (3,) or r.shape != (3, 3):
        raise ValueError("shift_added_inertia: theta must be (6, 6), centre (3,), rotation (3, 3)")
    if not np.allclose(r.T @ r, np.eye(3), atol=1e-12) or np.linalg.det(r) <= 0:
        raise ValueError("shift_added_inertia: rotation must be a proper rotation matrix")
    t = np.zeros((6, 6))
    t[:3, :3] = r.T
    t[3:, :3] = -r.T @ hat(c)
    t[3:, 3:] = r.T
    out = t.T @ th @ t
    return 0.5 * (out + out.T)
