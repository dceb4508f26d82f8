"""The largest stable fixed step of a scenario: its fastest modes against RK4's stability region.

The rule (docs/reliability.md, "The step"): linearize the full equations of motion (1)-(2),
controller included, at the scenario's initial state (in the water's frame when there is a
current), by central differences of :func:`movingmass.reference.equations.case1_rhs`; take the
eigenvalues lambda of the (20, 20) Jacobian; mirror a growing mode into the left half-plane
(Re lambda -> -|Re lambda|: a step that cannot resolve a decay cannot resolve a growth of the
same rate either); the step h is stable when every h lambda lies in RK4's region |R(z)| <= 1,
R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24. Along the ray of each lambda the region ends at a radius
rho(arg lambda) (2.785 on the negative real axis, 2 sqrt(2) = 2.828 on the imaginary axis), so
the largest stable step is min over lambda of rho / |lambda|.

The fixed-step models are MuJoCo's RK4 at the scenario's dt; the reference (DOP853, adaptive)
samples at dt. A dt beyond the limit makes MuJoCo blow up (damping 1e12 N s/m: after ~300
steps) or part from the reference; refusing it when the scenario is read also answers hopeless
inputs (gains of 1e20, velocities of 1e20 m/s) at once, instead of after the reference's
evaluation budget.
"""

from __future__ import annotations

import numpy as np

from movingmass.reference.equations import STATE_SIZE, case1_rhs, state_to_case1
from movingmass.state import State

__all__ = ["rk4_radius", "linearization", "largest_stable_step"]

# Central differences: a relative step of 1e-6 (of |y_i|, at least 1) keeps the truncation error
# (~1e-12 relative) and the round-off (eps / 1e-6 ~ 2e-10 relative) far below the factor the
# rule is judged at; the slowest modes (< 1e-6 of the fastest) do not limit the step anyway.
_REL_STEP = 1e-6
# Eigenvalues below this fraction of the largest are round-off of the zero modes (position,
# attitude about gravity, the engine volume) and limit nothing.
_NEGLIGIBLE = 1e-9


def _rk4_growth(z: np.ndarray) -> np.ndarray:
    return np.abs(1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24)


def rk4_radius(direction: np.ndarray) -> np.ndarray:
    """rho (...): the distance from 0 along each unit ``direction`` (complex, Re <= 0) at which
    RK4's stability region |R(z)| <= 1 first ends (grid of 300 points on (0, 3], then 50
    bisections: to ~1e-15 of rho; in the closed left half-plane the region's edge is crossed
    once along each ray, at rho in [2.70, 2.83])."""
    d = np.asarray(direction, dtype=complex)
    s = np.linspace(0.0, 3.0, 301)[1:]
    bad = _rk4_growth(s * d[..., None]) > 1.0 + 1e-12
    first = np.where(bad.any(-1), bad.argmax(-1), s.size - 1)
    hi = s[first]
    lo = np.where(first > 0, s[np.maximum(first - 1, 0)], 0.0)
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        out = _rk4_growth(mid * d) > 1.0 + 1e-12
        hi = np.where(out, mid, hi)
        lo = np.where(out, lo, mid)
    return lo


def linearization(params, state: State, control) -> np.ndarray:
    """The Jacobian (20, 20) of case1_rhs at ``state`` (full Case 1 state, t = 0), by central
    differences; params: unbatched DynamicsArrays; control: u(t, State) (batched States)."""
    y0 = state_to_case1(state, params)
    h = _REL_STEP * np.maximum(np.abs(y0), 1.0)
    eye = np.diag(h)
    with np.errstate(all="ignore"):
        f = case1_rhs(0.0, np.concatenate([y0 + eye, y0 - eye]), params, control)
        return (f[:STATE_SIZE] - f[STATE_SIZE:]).T / (2.0 * h)


def largest_stable_step(params, state: State, control) -> tuple[float, complex]:
    """(h_max [s], lambda [1/s]): the largest RK4 step for which h lambda lies in RK4's stability
    region for every eigenvalue of the linearization at ``state``, and the eigenvalue that sets it
    (inf and 0 if none does). (nan, nan) if the linearization is not finite (the state is beyond
    what double precision can differentiate)."""
    jac = linearization(params, state, control)
    if not np.all(np.isfinite(jac)):
        return float("nan"), complex("nan")
    lam = np.linalg.eigvals(jac)
    size = np.abs(lam)
    keep = size > _NEGLIGIBLE * size.max() if size.max() > 0 else np.zeros(lam.shape, bool)
    if not keep.any():
        return float("inf"), 0j
    lam, size = lam[keep], size[keep]
    mirrored = -np.abs(lam.real) + 1j * lam.imag
    steps = rk4_radius(mirrored / size) / size
    k = int(np.argmin(steps))
    return float(steps[k]), complex(lam[k])
