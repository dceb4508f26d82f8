"""Stability of steady long-axis descent, equilibrium (9), under potential shaping u = -K r_mbar.

Three independent verdicts on the same equilibrium of the reduced Case 1 system x1 = (Pi~, P~,
Gamma, r_mbar, P~_mbar) (15 numbers, closed-loop Hamiltonian H = H_1 + r.K r / 2):

* :func:`theorem51_closed_form` -- the paper's inequalities, and the sharpest inequality the same
  energy-Casimir method gives (derived in docs/stability.md);
* :func:`energy_casimir` -- the certificate itself, built numerically: H_Phi = H + Phi(C1, C2, C3)
  with the first variation solved for, and the definiteness of its second variation on three
  nested subspaces;
* :func:`spectrum` -- the eigenvalues of the linearization, with a round-off-aware test of
  "on the imaginary axis" (the nonlinear verdict lives in
  :mod:`movingmass.analysis.stability.nonlinear`).

Structure used throughout (see docs/stability.md for the derivations):

* Because Lambda_1 grad C_a = 0 for every x, Lambda_1 grad H = Lambda_1 grad H_Phi; at (9) the
  first variation grad H_Phi vanishes, so the Jacobian of the closed loop is exactly
  Lambda_1(x_e) Hess H_Phi(x_e), whatever admissible Phi is chosen.
* At (9) the total momentum P~ + P~_mbar is parallel to Gamma, where the Casimir gradients are
  dependent (rank 2) and Lambda_1 drops from rank 12 to rank 10: the symplectic leaf through (9)
  is 10-dimensional and the Jacobian has 5 structural zero eigenvalues (15 - rank). The other 10
  eigenvalues are those of the linear Hamiltonian system A = Lambda_w S_w on the leaf tangent.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from movingmass.control.laws import equilibrium, theorem51
from movingmass.reference.equations import (case1_reduced_rhs, grad_hamiltonian1, poisson1, reduced_of,
                       state_to_case1)
from movingmass.params import VehicleParams

__all__ = [
    "Setting", "setting", "equilibrium_x1", "closed_loop_gradient", "closed_loop_hessian",
    "casimir_gradients", "casimir_hessians", "casimir_multipliers", "jacobian",
    "jacobian_complex_step", "jacobian_central", "Spectrum", "spectrum", "Certificate",
    "energy_casimir", "ClosedForm", "theorem51_closed_form", "gains_for", "hessian_h_phi",
    "leaf_basis",
]

EPS = np.finfo(float).eps
N = 15
_PI, _P, _G, _R, _PM = (slice(3 * i, 3 * i + 3) for i in range(5))


# ----- the setting: vehicle, gains, speed ----------------------------------------------------
@dataclasses.dataclass(frozen=True, eq=False)
class Setting:
    """A vehicle, the gains K = diag(k1, k2, k3) [N/m] and the descent speed v3^0 [m/s]."""

    params: VehicleParams
    K: np.ndarray
    speed: float

    @property
    def gamma(self) -> float:
        """gamma = mbar g / k3 [m], the mass's distance below the body origin at (9)."""
        return self.params.moving_mass * self.params.gravity / self.K[2]

    @property
    def masses(self) -> np.ndarray:
        """(m1, m2, m3) = diag of the Case 1 body/fluid mass matrix m_b I + Theta_22 [kg]."""
        return np.diag(self.params.M1)[3:6].copy()


def gains_for(params: VehicleParams, gamma: float, k12) -> np.ndarray:
    """K = (k1, k2, mbar g / gamma) [N/m] for a mass gamma [m] below the origin at (9)."""
    gamma = _check_gamma(params, gamma)
    k12 = np.asarray(k12, dtype=float)
    if k12.shape != (2,):
        raise ValueError(f"k must be two gains (k1, k2) [N/m], got {k12.tolist()!r}")
    return np.array([k12[0], k12[1], params.moving_mass * params.gravity / gamma])


def _check_gamma(params: VehicleParams, gamma) -> float:
    try:
        g = float(gamma)
    except (TypeError, ValueError):
        raise ValueError(f"gamma must be a number [m], got {gamma!r}") from None
    a3 = float(params.semi_axes[2])
    if not np.isfinite(g) or g <= 0:
        raise ValueError(f"gamma must be positive (the mass below the body origin) [m], got {g!r}")
    if g >= a3:
        raise ValueError(f"gamma must be inside the hull (< semi-axis a3 = {a3:g} m), got {g!r}")
    return g


def setting(params: VehicleParams, K, speed: float) -> Setting:
    """Validate and bundle (params, K, speed); ValueError names the bad field.

    Requires the paper's Section 5 setting (diagonal M_1, m1 = m2; checked by
    :func:`movingmass.control.laws.theorem51`), positive finite gains, a finite speed and the mass
    inside the hull at (9).
    """
    if not isinstance(params, VehicleParams):
        raise ValueError(f"params must be a VehicleParams, got {type(params).__name__}")
    k = np.asarray(K, dtype=float)
    if k.shape != (3,) or not np.all(np.isfinite(k)):
        raise ValueError(f"controller.K must be three finite gains [N/m], got {K!r}")
    if np.any(k <= 0):
        raise ValueError(f"controller.K must be positive (k_i > 0) [N/m], got {k.tolist()!r}")
    try:
        v = float(speed)
    except (TypeError, ValueError):
        raise ValueError(f"speed must be a number [m/s], got {speed!r}") from None
    if not np.isfinite(v):
        raise ValueError(f"speed must be finite [m/s], got {speed!r}")
    # Froude number v^2 / (g a_max) <= 1e8: the kinetic (m v^2) and potential (mbar g gamma)
    # terms share one Hessian, and the verdicts were measured to agree with the closed forms up
    # to 1.4e9 and to fail (spectrum "stable", closed form unstable) at 1.2e10; 1e8 keeps a
    # 10x margin and is far past any speed of an incompressible flow (27 km/s, Section 5 hull).
    v_max = 1e4 * float(np.sqrt(params.gravity * params.semi_axes.max()))
    if abs(v) > v_max:
        raise ValueError(f"speed must be at most {v_max:.4g} m/s in magnitude (Froude number "
                         f"v^2 / (g a_max) <= 1e8), got {speed!r}")
    theorem51(params, k, v)  # raises if the Section 5 assumptions fail
    s = Setting(params, k, v)
    _check_gamma(params, s.gamma)
    return s


# ----- equilibrium, gradient and Hessian of the closed-loop energy ---------------------------
def equilibrium_x1(s: Setting) -> np.ndarray:
    """x1 at equilibrium (9), shape (15,), from movingmass.control.laws.equilibrium (not retyped)."""
    arrays = s.params.arrays()
    return reduced_of(state_to_case1(equilibrium(s.params, s.K, s.speed), arrays))


def closed_loop_gradient(s: Setting, x1: np.ndarray) -> np.ndarray:
    """grad (H_1 + r.K r / 2) at x1 (15,)."""
    g = grad_hamiltonian1(x1, s.params.arrays())
    g = np.array(g, dtype=np.result_type(g, x1))
    g[_R] += s.K * x1[_R]
    return g


def closed_loop_hessian(s: Setting) -> np.ndarray:
    """Hess (H_1 + V) (15, 15), constant: H_1 is quadratic in the momenta and bilinear in (Gamma, r).

    Kinetic part M_1^-1 on (Pi~, P~, P~_mbar); potential -mbar g r.Gamma gives -mbar g I between
    Gamma and r; V gives K on r.
    """
    p = s.params
    h = np.zeros((N, N))
    idx = np.r_[0:6, 12:15]
    h[np.ix_(idx, idx)] = np.linalg.inv(p.M1)
    mg = p.moving_mass * p.gravity
    h[_G, _R] = h[_R, _G] = -mg * np.eye(3)
    h[_R, _R] += np.diag(s.K)
    return h


def casimir_gradients(x1: np.ndarray) -> np.ndarray:
    """Rows grad C1, grad C2, grad C3 at x1, shape (3, 15)."""
    total = x1[_P] + x1[_PM]
    gam = x1[_G]
    out = np.zeros((3, N))
    out[0, _P] = out[0, _PM] = total
    out[1, _P] = out[1, _PM] = gam
    out[1, _G] = total
    out[2, _G] = gam
    return out


def casimir_hessians() -> np.ndarray:
    """Hess C1, Hess C2, Hess C3, shape (3, 15, 15) (constant: the Casimirs are quadratic)."""
    e = np.eye(3)
    out = np.zeros((3, N, N))
    for a, b in ((_P, _P), (_P, _PM), (_PM, _P), (_PM, _PM)):
        out[0, a, b] = e
    for a, b in ((_G, _P), (_P, _G), (_G, _PM), (_PM, _G)):
        out[1, a, b] = e
    out[2, _G, _G] = e
    return out


def casimir_multipliers(s: Setting, phi1: float = 0.0):
    """(Phi_1, Phi_2, Phi_3) = dPhi/dC_a at (9) making the first variation of H_Phi vanish.

    The gradients of C1, C2, C3 are dependent at (9) (rank 2), so one multiplier is free: phi1
    is given and (Phi_2, Phi_3) solve grad H + sum Phi_a grad C_a = 0 by least squares.
    Returns (phi (3,), residual): residual = |grad H_Phi| / (|grad H| + sum |Phi_a| |grad C_a|),
    the cancellation relative to the size of the terms cancelling: round-off if (9) is a
    critical point of some H_Phi (it is: that is what makes (9) an equilibrium).
    """
    x = equilibrium_x1(s)
    gh = closed_loop_gradient(s, x)
    dc = casimir_gradients(x)
    rhs = -(gh + phi1 * dc[0])
    sol, *_ = np.linalg.lstsq(dc[1:].T, rhs, rcond=None)
    phi = np.array([phi1, sol[0], sol[1]])
    size = np.linalg.norm(gh) + np.abs(phi) @ np.linalg.norm(dc, axis=1)
    residual = np.linalg.norm(gh + phi @ dc) / size
    return phi, float(residual)


def hessian_h_phi(s: Setting, phi: np.ndarray) -> np.ndarray:
    """Second variation of H_Phi at (9): Hess H + sum_a Phi_a Hess C_a (15, 15).

    The Phi'' terms (grad C_a)(grad C_b)^T are omitted: they vanish on the tangent spaces tested
    here and are annihilated by Lambda_1(x_e) in the Jacobian.
    """
    return closed_loop_hessian(s) + np.tensordot(phi, casimir_hessians(), axes=1)


# ----- the linearization -------------------------------------------------------------------
def jacobian(s: Setting) -> np.ndarray:
    """Analytic Jacobian (15, 15) of the closed loop at (9): Lambda_1(x_e) Hess H_Phi(x_e)."""
    phi, _ = casimir_multipliers(s)
    return poisson1(equilibrium_x1(s)) @ hessian_h_phi(s, phi)


def _closed_loop_rhs(s: Setting, x: np.ndarray) -> np.ndarray:
    arrays = s.params.arrays()
    u = -s.K * x[..., _R]
    return case1_reduced_rhs(x, arrays, u)[0]


def jacobian_complex_step(s: Setting, h: float = 1e-30) -> np.ndarray:
    """Jacobian of case1_reduced_rhs with u = -K r by the complex step (exact to round-off).

    f(x + i h e_j) = f(x) + i h J e_j + O(h^2): Im/h has no subtractive cancellation, so any
    tiny h works; the vector field is analytic (products, cross products, a constant matrix).
    """
    x = equilibrium_x1(s)
    dx = x[None, :] + 1j * h * np.eye(N)
    return (_closed_loop_rhs(s, dx).imag / h).T


def jacobian_central(s: Setting, rel_step: float | None = None) -> np.ndarray:
    """Jacobian by central differences, per-column step h_j = rel_step * max(|x_j|, scale_j).

    Truncation error ~ h^2 |f'''| / 6, round-off ~ eps |f| / h; the balance gives
    h ~ eps^(1/3) (the default), total error ~ eps^(2/3) relative.
    """
    x = equilibrium_x1(s)
    rel = EPS ** (1 / 3) if rel_step is None else rel_step
    scale = np.repeat([np.abs(x[b]).max() or 1.0 for b in (_PI, _P, _G, _R, _PM)], 3)
    scale = np.where(scale == 0, np.abs(x).max(), scale)
    h = rel * np.maximum(np.abs(x), scale)
    cols = []
    for j in range(N):
        e = np.zeros(N)
        e[j] = h[j]
        cols.append((_closed_loop_rhs(s, x + e) - _closed_loop_rhs(s, x - e)) / (2 * h[j]))
    return np.array(cols).T


# ----- spectral classification -------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Spectrum:
    """Eigenvalues at (9) and their classification.

    eigenvalues: (15,) of the full Jacobian [1/s]; structural_zeros: 15 - rank Lambda_1(x_e);
    leaf_eigenvalues: (rank,) of A = Lambda_w S_w on the leaf tangent (the nonzero spectrum);
    tolerances: (rank,) per-eigenvalue bound on |Re lambda| due to round-off; max_real: the
    largest Re of leaf_eigenvalues; margin: max(|Re lambda| - tol) (<= 0: all on the axis);
    symmetry_defect: max distance of -lambda to the computed spectrum (Hamiltonian symmetry,
    a measured round-off level); stable: every leaf eigenvalue on the imaginary axis.
    """

    eigenvalues: np.ndarray
    structural_zeros: int
    leaf_eigenvalues: np.ndarray
    tolerances: np.ndarray
    max_real: float
    margin: float
    symmetry_defect: float
    stable: bool


def _rank(mat: np.ndarray) -> tuple[int, np.ndarray]:
    """Numerical rank (LAPACK's convention: sigma > n eps sigma_max) and the left singular vectors."""
    u, sv, _ = np.linalg.svd(mat)
    return int(np.sum(sv > max(mat.shape) * EPS * sv[0])), u


def leaf_basis(s: Setting) -> np.ndarray:
    """Orthonormal basis (15, r) of range Lambda_1(x_e): the tangent of the symplectic leaf."""
    r, u = _rank(poisson1(equilibrium_x1(s)))
    return u[:, :r]


def spectrum(s: Setting) -> Spectrum:
    """Eigenvalues of the closed-loop linearization at (9), classified against round-off.

    The Jacobian maps R^15 into W = range Lambda_1(x_e) (dim r = 10), so in a basis adapted to W
    it is block triangular [[A, *], [0, 0]]: 15 - r structural zeros (perturbations of the
    Casimirs) and the spectrum of A = B^T J B (B an orthonormal basis of W). A = Lambda_w S_w is
    a linear Hamiltonian system, so its spectrum is symmetric about both axes and an eigenvalue
    leaves the imaginary axis only by colliding with another one.

    "On the axis": a computed eigenvalue of a matrix perturbed by backward error E moves by at
    most kappa_j |E| to first order (kappa_j = |y_j| |x_j| / |y_j^H x_j|, left/right
    eigenvectors); LAPACK's QR gives |E| <= c n eps |A| (c: a modest constant, 10 here). An
    eigenvalue with |Re lambda_j| <= tol_j = 10 n eps |A|_2 kappa_j cannot be told from the axis.
    At a collision kappa_j is large, tol_j too: such cases count as on the axis (marginal).
    """
    x = equilibrium_x1(s)
    jac = jacobian(s)
    lam_full = np.linalg.eigvals(jac)
    r, u = _rank(poisson1(x))
    b = u[:, :r]
    a = b.T @ jac @ b
    import scipy.linalg   # here: the command line's parser imports this module for every command

    lam, vl, vr = scipy.linalg.eig(a, left=True, right=True)
    kappa = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0) / np.maximum(
        np.abs(np.sum(vl.conj() * vr, axis=0)), np.finfo(float).tiny)
    tol = 10 * r * EPS * np.linalg.norm(a, 2) * kappa
    margin = float(np.max(np.abs(lam.real) - tol))
    defect = float(max(np.min(np.abs(lam + li)) for li in lam))
    return Spectrum(eigenvalues=lam_full, structural_zeros=N - r, leaf_eigenvalues=lam,
                    tolerances=tol, max_real=float(lam.real.max()), margin=margin,
                    symmetry_defect=defect, stable=bool(margin <= 0))


# ----- the energy-Casimir certificate ------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Certificate:
    """Definiteness of the second variation of H_Phi at (9) on nested subspaces.

    Each number is the smallest eigenvalue of the restricted form in scaled coordinates,
    relative to the largest entry (see :func:`_restricted`): > 0 means positive definite.

    first_variation: |grad H_Phi| at (9) with the paper's Phi, relative to the terms that
      cancel (see casimir_multipliers): round-off.
    paper: on ker dC (dim 13) with the paper's Phi (Phi_1 = 0: Phi linear in C2, C3);
      > 0 reproduces Theorem 5.1.
    level_set: on the tangent of the Casimir level set through (9) (dim 11), the best any
      smooth Phi(C1, C2, C3) can do: the Phi_1-dependent part of the second variation is a
      PSD form whose kernel within ker dC is exactly this tangent.
    leaf: on the symplectic leaf tangent range Lambda_1(x_e) (dim 10): > 0 proves linear
      stability (a positive-definite quadratic energy for A).
    lyapunov: on the whole of R^15 for an explicit Phi, found when level_set > 0: Phi_1 = phi[0]
      (raised until ker dC is definite, Finsler's lemma) plus Phi'' = phi_second * I in scaled
      Casimir coordinates (for the two directions dC spans); > 0 makes H_Phi a Lyapunov function
      (a strict minimum of a conserved quantity), i.e. nonlinear stability. nan when none found.
    phi: (Phi_1, Phi_2, Phi_3) used for `lyapunov` (the paper's when none found).
    dims: (13, 11, 10) as computed, a structural check.
    """

    first_variation: float
    paper: float
    level_set: float
    leaf: float
    lyapunov: float
    phi: tuple
    phi_second: float
    dims: tuple

    @property
    def paper_stable(self) -> bool:
        return bool(self.paper > 0)

    @property
    def sharp_stable(self) -> bool:
        return bool(self.level_set > 0)


def _null_space(rows: np.ndarray) -> np.ndarray:
    u, sv, vt = np.linalg.svd(rows)
    r = int(np.sum(sv > max(rows.shape) * EPS * sv[0]))
    return vt[r:].T


def _coordinate_scale(s: Setting) -> np.ndarray:
    """Typical size of each coordinate of x1: momenta from the speed, Gamma 1, r the hull length."""
    p = s.params
    mom = max(abs(s.speed), 1e-3 * float(np.sqrt(p.gravity * p.semi_axes.max()))) * p.displaced_mass
    ang = mom * float(p.semi_axes.max())
    length = float(p.semi_axes.max())
    mbar_mom = mom * p.moving_mass / p.displaced_mass
    return np.repeat([ang, mom, 1.0, length, mbar_mom], 3)


# Search grids for the explicit Lyapunov function: Phi_1 in units of 1/m (m the displaced mass,
# so Phi_1 |dP_tot|^2 is comparable with the kinetic energy |dP|^2 / m) and Phi'' relative to
# the largest entry of the scaled Hessian; decades cover everything short of the boundary itself.
_PHI1_GRID = np.r_[0.0, 10.0 ** np.arange(-2, 13)]
_PHI2ND_GRID = 10.0 ** np.arange(-3, 13)


def energy_casimir(s: Setting) -> Certificate:
    """Build H_Phi = H + Phi(C1, C2, C3) at (9) and test its second variation (see Certificate).

    All forms are compared in scaled coordinates xi = x / scale; each basis is orthonormal there.
    """
    x = equilibrium_x1(s)
    scale = _coordinate_scale(s)
    phi, residual = casimir_multipliers(s, 0.0)
    hess = hessian_h_phi(s, phi)
    dc = casimir_gradients(x) * scale  # in scaled coordinates
    z = _null_space(dc)
    # The PSD form whose kernel (within ker dC) is the level-set tangent: |d(P_tot - c Gamma)|^2,
    # with c = Gamma.P_tot / |Gamma|^2 at (9) (level set: P_tot = c Gamma, Cauchy-Schwarz equality).
    total = x[_P] + x[_PM]
    c = float(total @ x[_G] / (x[_G] @ x[_G]))
    lin = np.zeros((3, N))
    lin[:, _P] = lin[:, _PM] = np.eye(3)
    lin[:, _G] = -c * np.eye(3)
    t = _null_space(np.vstack([dc, lin * scale]))
    w = np.linalg.qr(leaf_basis(s) / scale[:, None])[0]  # the leaf tangent in scaled coordinates
    level = _restricted(hess, t, scale)
    lyap, phi_used, second = float("nan"), phi, float("nan")
    if level > 0:
        lyap, phi_used, second = _lyapunov(s, z, dc, scale)
    return Certificate(first_variation=residual, paper=_restricted(hess, z, scale),
                       level_set=level, leaf=_restricted(hess, w, scale), lyapunov=lyap,
                       phi=tuple(float(v) for v in phi_used), phi_second=second,
                       dims=(z.shape[1], t.shape[1], w.shape[1]))


def _lyapunov(s: Setting, z: np.ndarray, dc: np.ndarray, scale: np.ndarray):
    """An explicit Phi making Hess H_Phi positive definite on all of R^15, or nan if none on the grids."""
    for phi1 in _PHI1_GRID / s.params.displaced_mass:
        phi, _ = casimir_multipliers(s, phi1)
        hess = hessian_h_phi(s, phi)
        if _restricted(hess, z, scale) <= 0:
            continue
        d = np.diag(scale)
        hs = d @ hess @ d
        top = np.abs(hs).max()
        gram = dc.T @ dc / np.abs(dc.T @ dc).max()
        for second in _PHI2ND_GRID:
            val = _restricted(hess + second * top * (d_inv := np.diag(1 / scale)) @ gram @ d_inv,
                              np.eye(N), scale)
            if val > 0:
                return val, phi, float(second)
    return float("nan"), casimir_multipliers(s, 0.0)[0], float("nan")


def _restricted(hess: np.ndarray, basis_scaled: np.ndarray, scale: np.ndarray) -> float:
    """Smallest eigenvalue of the form D H D on an orthonormal basis of scaled coordinates.

    The state mixes units (momenta, a unit vector, metres); definiteness does not depend on
    the scaling D = diag(typical size of each coordinate), but the size of the eigenvalue does:
    in scaled coordinates and divided by max |D H D| it is a unit-free number comparable with eps.
    """
    d = np.diag(scale)
    hs = d @ hess @ d
    q = basis_scaled.T @ hs @ basis_scaled
    q = 0.5 * (q + q.T)
    return float(np.linalg.eigvalsh(q)[0] / np.abs(hs).max())


# ----- closed forms ------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class ClosedForm:
    """Theorem 5.1 as printed and the sharp energy-Casimir condition, in closed form.

    gamma_crit [m], k_crit (2,) [N/m] (inf where no gain suffices), stable: the paper's.
    gamma_crit_sharp, k_crit_sharp, sharp_stable: the same method with the best Phi:
      (m_i + mbar)(mbar g gamma - (mbar g)^2 / k_i) > (m_i - m_3)(m_3 + mbar) v^2,
    i.e. the paper's bound with (m_i - m_3) v^2 scaled by rho_i = (m_3 + mbar) / (m_i + mbar).
    """

    gamma: float
    gamma_crit: float
    k_crit: tuple
    stable: bool
    gamma_crit_sharp: float
    k_crit_sharp: tuple
    sharp_stable: bool


def theorem51_closed_form(s: Setting) -> ClosedForm:
    """Evaluate both closed forms (the paper's via movingmass.control.laws.theorem51)."""
    th = theorem51(s.params, s.K, s.speed)
    m = s.masses
    mbar = s.params.moving_mass
    mg = mbar * s.params.gravity
    rho = (m[2] + mbar) / (m[:2] + mbar)
    excess = (m[:2] - m[2]) * rho * s.speed ** 2  # (m_i - m_3) rho_i v^2 [J]
    gamma_crit_sharp = float(excess[0] / mg)
    denom = mg * s.gamma - excess
    k_sharp = tuple(float(mg ** 2 / d) if d > 0 else float("inf") for d in denom)
    sharp = bool(s.gamma > gamma_crit_sharp and all(s.K[i] > k_sharp[i] for i in range(2)))
    return ClosedForm(gamma=th.gamma, gamma_crit=th.gamma_crit, k_crit=th.k_crit, stable=th.stable,
                      gamma_crit_sharp=gamma_crit_sharp, k_crit_sharp=k_sharp, sharp_stable=sharp)
