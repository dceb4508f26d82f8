"""The callback backend's hydrodynamics in scalar arithmetic: the fast twin of ``wrench``.

:mod:`movingmass.mujoco.wrench` writes every term to be read, in numpy; on 3- and 6-vectors each
numpy call costs about a microsecond of dispatch, so the readable wrench is most of the cost of
a callback step. This module evaluates the same terms for the callback (the added-inertia block
of M and the ideal-fluid, buoyancy and engine terms) with Python floats: the state is read out
once per call (``tolist``), every product is written out, and the block is kept for the last
orientation (RK4 evaluates four orientations per step, but a re-run of the passive stage at the
same state, ``mj_forward`` after a step, or finite differences in velocity reuse it). The
optional damping and lift/drag terms are taken from ``wrench`` itself (their cost is per use).

It is tested against ``wrench`` to round-off at random states (tests/test_wrench_fast.py); a
hull whose description has a field this module does not know (away from its default) is
handed to ``wrench.qfrc_free_joint`` whole (:func:`FastHull.readable` is then True), so a term
added to the readable twin first is never silently dropped here.

Notation as in ``wrench``: R = (r0 ... r8) the hull's xmat row-major (body to world), the free
joint's qvel = (v_w, Omega), c the current, v_r = R^T (v_w - c), xi_r = (Omega, v_r).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from movingmass.mujoco import wrench
from movingmass.mujoco.hydro import HydroDescription

__all__ = ["FastHull"]

# the HydroDescription fields this module evaluates (the lift/drag ones through
# wrench.lift_drag_wrench itself); any other field must be at its default
_KNOWN = {"density", "volume", "centre", "added_inertia", "damping_linear", "damping_quadratic",
          "forward_axis", "down_axis", "coefficients", "alpha_range", "beta_range", "engine"}


def _at_default(h: HydroDescription, field: dataclasses.Field) -> bool:
    if field.default is dataclasses.MISSING:
        return False
    return bool(np.array_equal(np.asarray(getattr(h, field.name)), np.asarray(field.default)))


class FastHull:
    """One hull's terms for the callback, with its numbers as Python floats.

    h: the hull's HydroDescription. The block's entries come in the order of the stored lower
    triangle of the free joint's 6x6 block of M, row by row: (0, 0), (1, 0), (1, 1), (2, 0), ...
    (``callback``'s m_index).
    """

    __slots__ = ("h", "readable", "diagonal", "differences", "theta", "t11", "t12", "t22",
                 "rho_v", "rho", "centre", "_key", "_block", "_buf")

    def __init__(self, h: HydroDescription):
        self.h = h
        self.readable = not all(f.name in _KNOWN or _at_default(h, f)
                                for f in dataclasses.fields(h))
        theta = np.asarray(h.added_inertia, dtype=float)
        # a diagonal Theta (a hull in its principal axes about its centre: the paper's) has its
        # velocity terms in closed form (12 products instead of ~70) and needs 27 of the block's 72
        self.diagonal = not np.any(theta - np.diag(np.diag(theta)))
        self.theta = tuple(theta.reshape(-1).tolist())
        a1, a2, a3, b1, b2, b3 = np.diag(theta).tolist()
        self.differences = (a2 - a3, a3 - a1, a1 - a2, b2 - b3, b3 - b1, b1 - b2)
        self.t11 = tuple(theta[i, j] for i in range(3) for j in range(i + 1))  # lower, row by row
        self.t12 = tuple(tuple(theta[i, 3:6].tolist()) for i in range(3))
        self.t22 = tuple(tuple(theta[3 + i, 3:6].tolist()) for i in range(3))
        self.rho = float(h.density)
        self.rho_v = float(h.density * h.volume)
        self.centre = tuple(float(x) for x in h.centre)
        self._key = None      # the orientation (9 floats) the cached block is for
        self._block = None    # its 21 entries, (21,) array
        t = self.t11          # diagonal Theta: the entries after A_lin,lin never change
        self._buf = np.array([0.0] * 6 + [0.0, 0.0, 0.0, t[0], 0.0, 0.0, 0.0, t[1], t[2],
                                          0.0, 0.0, 0.0, t[3], t[4], t[5]])

    def block(self, R: list) -> np.ndarray:
        """The 21 stored entries of A = J^T Theta J at orientation R (9 floats), in the order of
        M's stored lower triangle: A_lin,lin = R T22 R^T, A_ang,lin = T12 R^T, A_ang,ang = T11
        (as wrench.added_mass_block). Cached for the last R; the array is valid until the next
        call (a diagonal Theta's is one buffer, rewritten)."""
        if R == self._key:
            return self._block
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = R
        if self.diagonal:
            # R diag(B1, B2, B3) R^T = B1 I + (B2 - B1) c2 c2^T + (B3 - B1) c3 c3^T, c_k the columns
            # (r1, r4, r7), (r2, r5, r8) of R (R R^T = I); T12 = 0 and T11 are the constant tail
            b1, d2, d3 = self.t22[0][0], self.t22[1][1] - self.t22[0][0], self.t22[2][2] - self.t22[0][0]
            x1, x4, x7, y2, y5, y8 = d2 * r1, d2 * r4, d2 * r7, d3 * r2, d3 * r5, d3 * r8
            buf = self._buf
            buf[:6] = (b1 + x1 * r1 + y2 * r2, x4 * r1 + y5 * r2, b1 + x4 * r4 + y5 * r5,
                       x7 * r1 + y8 * r2, x7 * r4 + y8 * r5, b1 + x7 * r7 + y8 * r8)
            self._key, self._block = R, buf
            return buf
        else:
            # S = T22 R^T: (i, j) = row i of T22 . row j of R
            (a0, b0, c0), (a1, b1, c1), (a2, b2, c2) = self.t22
            s00, s01, s02 = a0 * r0 + b0 * r1 + c0 * r2, a0 * r3 + b0 * r4 + c0 * r5, a0 * r6 + b0 * r7 + c0 * r8
            s10, s11, s12 = a1 * r0 + b1 * r1 + c1 * r2, a1 * r3 + b1 * r4 + c1 * r5, a1 * r6 + b1 * r7 + c1 * r8
            s20, s21, s22 = a2 * r0 + b2 * r1 + c2 * r2, a2 * r3 + b2 * r4 + c2 * r5, a2 * r6 + b2 * r7 + c2 * r8
            # A_ang,lin = T12 R^T: (i, j) = row i of T12 . row j of R
            (a0, b0, c0), (a1, b1, c1), (a2, b2, c2) = self.t12
            t = self.t11
            out = [r0 * s00 + r1 * s10 + r2 * s20,                                   # R S, lower
                   r3 * s00 + r4 * s10 + r5 * s20, r3 * s01 + r4 * s11 + r5 * s21,
                   r6 * s00 + r7 * s10 + r8 * s20, r6 * s01 + r7 * s11 + r8 * s21,
                   r6 * s02 + r7 * s12 + r8 * s22,
                   a0 * r0 + b0 * r1 + c0 * r2, a0 * r3 + b0 * r4 + c0 * r5,
                   a0 * r6 + b0 * r7 + c0 * r8, t[0],
                   a1 * r0 + b1 * r1 + c1 * r2, a1 * r3 + b1 * r4 + c1 * r5,
                   a1 * r6 + b1 * r7 + c1 * r8, t[1], t[2],
                   a2 * r0 + b2 * r1 + c2 * r2, a2 * r3 + b2 * r4 + c2 * r5,
                   a2 * r6 + b2 * r7 + c2 * r8, t[3], t[4], t[5]]
        self._key, self._block = R, np.array(out)
        return self._block

    def qfrc(self, R: list, qvel: list, gravity, current, engine_volume: float = 0.0,
             engine_position=None, origin=None) -> list:
        """qfrc_passive (6 floats) on the free joint, as wrench.qfrc_free_joint with the same
        arguments (R, qvel, gravity and current as float sequences; gravity None when off).
        origin (the body origin's world position) is read only on the readable path: a water
        column (density_profile, compressibility) is one of the fields handed to wrench.py."""
        h = self.h
        if self.readable:
            return wrench.qfrc_free_joint(h, np.reshape(R, (3, 3)), np.asarray(qvel), gravity,
                                          current, engine_volume, engine_position,
                                          origin).tolist()
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = R
        vx, vy, vz = qvel[0] - current[0], qvel[1] - current[1], qvel[2] - current[2]
        o0, o1, o2 = qvel[3], qvel[4], qvel[5]
        u0 = r0 * vx + r3 * vy + r6 * vz           # v_r = R^T (v_w - c)
        u1 = r1 * vx + r4 * vy + r7 * vz
        u2 = r2 * vx + r5 * vy + r8 * vz
        if self.diagonal:
            # Theta = diag(A1, A2, A3, B1, B2, B3): the same terms in closed form, e.g.
            # tau_1 = (A2 - A3) Om_2 Om_3 + (B2 - B3) v_2 v_3, f_1 = (B2 - B1) v_2 Om_3 + (B1 - B3) v_3 Om_2
            a23, a31, a12, b23, b31, b12 = self.differences
            tau0 = a23 * o1 * o2 + b23 * u1 * u2
            tau1 = a31 * o2 * o0 + b31 * u2 * u0
            tau2 = a12 * o0 * o1 + b12 * u0 * u1
            f0 = -b12 * u1 * o2 - b31 * u2 * o1
            f1 = -b23 * u2 * o0 - b12 * u0 * o2
            f2 = -b31 * u0 * o1 - b23 * u1 * o0
        else:
            w0, w1, w2 = o1 * u2 - o2 * u1, o2 * u0 - o0 * u2, o0 * u1 - o1 * u0   # Omega x v_r
            # impulse (Pi_f, P_f) = Theta xi_r and jdot = Theta (0, Omega x v_r)
            t = self.theta
            p0, p1, p2, q0, q1, q2 = (t[k] * o0 + t[k + 1] * o1 + t[k + 2] * o2 + t[k + 3] * u0
                                      + t[k + 4] * u1 + t[k + 5] * u2 for k in range(0, 36, 6))
            j0, j1, j2, j3, j4, j5 = (t[k + 3] * w0 + t[k + 4] * w1 + t[k + 5] * w2
                                      for k in range(0, 36, 6))
            # tau = Pi_f x Omega + P_f x v_r + jdot_ang;  f = P_f x Omega + jdot_lin
            tau0 = p1 * o2 - p2 * o1 + q1 * u2 - q2 * u1 + j0
            tau1 = p2 * o0 - p0 * o2 + q2 * u0 - q0 * u2 + j1
            tau2 = p0 * o1 - p1 * o0 + q0 * u1 - q1 * u0 + j2
            f0 = q1 * o2 - q2 * o1 + j3
            f1 = q2 * o0 - q0 * o2 + j4
            f2 = q0 * o1 - q1 * o0 + j5
        if h.has_damping or h.has_lift_drag:
            om, vr = np.array((o0, o1, o2)), np.array((u0, u1, u2))
            extra = []
            if h.has_damping:
                extra.append(wrench.damping_wrench(h.damping_linear, h.damping_quadratic, om, vr))
            if h.has_lift_drag:
                extra.append(wrench.lift_drag_wrench(h, om, vr))
            for t_, f_ in extra:
                tau0, tau1, tau2 = tau0 + t_[0], tau1 + t_[1], tau2 + t_[2]
                f0, f1, f2 = f0 + f_[0], f1 + f_[1], f2 + f_[2]
        out = [r0 * f0 + r1 * f1 + r2 * f2, r3 * f0 + r4 * f1 + r5 * f2,
               r6 * f0 + r7 * f1 + r8 * f2, tau0, tau1, tau2]
        if gravity is not None:
            self._add_buoyancy(out, R, self.rho_v, gravity, self.centre)
            if engine_volume:
                self._add_buoyancy(out, R, self.rho * engine_volume, gravity, engine_position)
        return out

    @staticmethod
    def _add_buoyancy(out: list, R, displaced_mass: float, gravity, point) -> None:
        """out += (F, point x R^T F), F = -displaced_mass g (wrench.buoyancy_qfrc)."""
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = R
        F0, F1, F2 = (-displaced_mass * gravity[0], -displaced_mass * gravity[1],
                      -displaced_mass * gravity[2])
        b0 = r0 * F0 + r3 * F1 + r6 * F2           # R^T F
        b1 = r1 * F0 + r4 * F1 + r7 * F2
        b2 = r2 * F0 + r5 * F1 + r8 * F2
        c0, c1, c2 = point[0], point[1], point[2]
        out[0] += F0
        out[1] += F1
        out[2] += F2
        out[3] += c1 * b2 - c2 * b1
        out[4] += c2 * b0 - c0 * b2
        out[5] += c0 * b1 - c1 * b0
