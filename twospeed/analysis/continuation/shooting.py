"""Newton shooting for periodic orbits: the multiple-shooting system, its correctors and tangents, Floquet multipliers.
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from typing import Any

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import splu

from .problem import PeriodicProblem, ShootingError
from .results import OrbitPoint
from .settings import ContinuationSettings

__all__ = ["DENSE_SOLVE_MAX", "PATTERN_CORRELATION", "floquet_multipliers", "doubled_pattern", "ShootingSystem",
           "solve_orbit"]

DENSE_SOLVE_MAX = 200
"""Largest bordered shooting system (unknowns) solved dense; larger ones are solved sparse."""


PATTERN_CORRELATION = 0.9
"""Mean cosine between the critical direction's segment pieces d segments apart below minus which the orbit's
d-segment pattern counts as doubling (:func:`doubled_pattern`)."""


def floquet_multipliers(monodromy: np.ndarray) -> np.ndarray:
    """Eigenvalues of the monodromy matrix, largest modulus first."""
    mu = np.linalg.eigvals(monodromy)
    return mu[np.argsort(-np.abs(mu), kind="stable")]


def doubled_pattern(direction: np.ndarray, segments: int, dim: int) -> int | None:
    """The smallest d (segments) after which the pieces of a critical direction (scaled unknowns of
    :meth:`ShootingSystem.critical_direction`) change sign, with segments/d even; None if there is none.

    Then the orbit's d-segment pattern doubles: its multiplier over d segments (mesh periods) passes -1, and the
    whole period's, its (segments/d)-th power, passes +1 - a pitchfork of the period map without a fold.
    """
    pieces = direction[:segments * dim].reshape(segments, dim)
    unit = pieces / np.maximum(np.linalg.norm(pieces, axis=1, keepdims=True), 1e-300)
    for d in range(1, segments):
        if segments % d or (segments // d) % 2:
            continue
        if float(np.mean(np.sum(unit * np.roll(unit, -d, axis=0), axis=1))) < -PATTERN_CORRELATION:
            return d
    return None


class ShootingSystem:
    """Newton correctors and tangents of the multiple-shooting system in scaled coordinates (one per problem).

    Unknowns z = (u_0, ..., u_{m-1}, lam) with u_k = y_k / scale the start of segment k; residual
    G_k = P_k(y_k) - y_{k+1} (y_m = y_0), so for m = 1 it is single shooting's P(y) - y. The monodromy
    matrix is the product of the segment Jacobians.
    """

    def __init__(self, problem: PeriodicProblem, settings: ContinuationSettings):
        self.pb = problem
        self.s = settings
        self.sigma = np.asarray(problem.scale(), dtype=float)
        self.dim = problem.dim
        self.segments = int(problem.segments)
        self.size = self.segments * self.dim
        self.lam_scale = float(problem.parameter_scale)
        self.evaluations = 0
        # sparsity pattern of the bordered system: J_k blocks, -I on the cyclic superdiagonal, border
        n, m = self.dim, self.segments
        k, i, j = np.meshgrid(np.arange(m), np.arange(n), np.arange(n), indexing="ij")
        diag = np.arange(self.size)
        shifted = (diag + n) % self.size
        last = np.full(self.size + 1, self.size)
        self._rows = np.concatenate([(k * n + i).ravel(), diag, diag, last])
        self._cols = np.concatenate([(k * n + j).ravel(), shifted, np.full(self.size, self.size),
                                     np.arange(self.size + 1)])
        self._dense = self.size + 1 <= DENSE_SOLVE_MAX
        self._flat = self._rows * (self.size + 1) + self._cols

    # scaled residual and its derivatives
    def residual(self, u: np.ndarray, lam: float, key: Hashable, jacobian: bool):
        """G(u, lam) (size,) and, if asked, the scaled segment Jacobians (segments, dim, dim)."""
        ys = u.reshape(self.segments, self.dim) * self.sigma
        ends, jacs = self.pb.evaluate_segments(ys, lam, key, jacobian)
        self.evaluations += 1
        g = ((ends - np.roll(ys, -1, axis=0)) / self.sigma).ravel()
        if jacs is not None:
            jacs = jacs * self.sigma[None, None, :] / self.sigma[None, :, None]
        return g, jacs

    def residual_lam(self, u: np.ndarray, lam: float, key: Hashable, g0: np.ndarray) -> np.ndarray:
        d = 1e-7 * max(self.lam_scale, abs(lam))
        g1, _ = self.residual(u, lam + d, key, False)
        return (g1 - g0) / d

    def bordered(self, blocks: np.ndarray, g_lam: np.ndarray, row: np.ndarray) -> np.ndarray | sparse.csc_matrix:
        """[dG/du, dG/dlam; row]: J_k on the block diagonal, -I on the cyclic superdiagonal.

        Dense up to DENSE_SOLVE_MAX unknowns (LAPACK is faster there), sparse above (long subharmonics).
        """
        data = np.concatenate([blocks.ravel(), np.full(self.size, -1.0), g_lam, row])
        if self._dense:
            # bincount sums duplicates: with one segment, J and -I share the diagonal
            a = np.bincount(self._flat, weights=data, minlength=(self.size + 1) ** 2)
            return a.reshape(self.size + 1, self.size + 1)
        return sparse.csc_matrix((data, (self._rows, self._cols)), shape=(self.size + 1, self.size + 1))

    @staticmethod
    def solve(a: np.ndarray | sparse.csc_matrix, b: np.ndarray) -> np.ndarray:
        if isinstance(a, np.ndarray):
            return np.linalg.solve(a, b)
        try:
            return splu(a).solve(b)
        except RuntimeError as exc:  # SuperLU: "Factor is exactly singular"
            raise np.linalg.LinAlgError(str(exc)) from exc

    def monodromy(self, blocks: np.ndarray) -> np.ndarray:
        """The scaled monodromy matrix J_{m-1} ... J_0."""
        out = blocks[0]
        for b in blocks[1:]:
            out = b @ out
        return out

    def critical_direction(self, at: OrbitPoint, target: complex) -> tuple[np.ndarray, complex]:
        """The unit direction (scaled unknowns, no parameter part) of the monodromy's eigenvector whose multiplier
        is nearest target, carried along the segments; and that multiplier."""
        mu, vecs = np.linalg.eig(at.monodromy)
        i = int(np.argmin(np.abs(mu - target)))
        z0 = self.z_of(at)
        _, jacs = self.residual(z0[:-1], at.lam, at.key, True)
        pieces = [np.real(vecs[:, i]) / self.sigma]
        for k in range(self.segments - 1):
            pieces.append(jacs[k] @ pieces[-1])
        t = np.concatenate([np.ravel(pieces), [0.0]])
        return t / self.norm(t), complex(mu[i])

    def weights(self) -> np.ndarray:
        w = np.full(self.size + 1, 1.0 / self.size)
        w[-1] = 1.0 / self.lam_scale**2
        return w

    def norm(self, t: np.ndarray) -> float:
        return float(np.sqrt(np.sum(self.weights() * t * t)))

    def z_of(self, pt: OrbitPoint) -> np.ndarray:
        """The point's scaled unknowns; segment starts integrated from pt.y when the point has none (or has
        another problem's, e.g. a period doubling's parent orbit)."""
        if pt.states is None:
            pt.states = self.pb.segment_starts(pt.y, pt.lam, pt.key)
        states = pt.states if pt.states.shape[0] == self.segments else self.pb.segment_starts(pt.y, pt.lam, pt.key)
        return np.concatenate([(states / self.sigma).ravel(), [pt.lam]])

    def starts(self, y: np.ndarray, lam: float, key: Hashable) -> np.ndarray:
        """Scaled segment starts of the trajectory through y."""
        return (self.pb.segment_starts(y, lam, key) / self.sigma).ravel()

    def _damped_newton(self, z0: np.ndarray, evaluate, solve) -> tuple[np.ndarray, Any, int, float]:
        """Newton from z0 with step halving; returns (z, payload, iterations, residual) of the best iterate.

        ``evaluate(z) -> (residual, payload)``, ``solve(z, payload) -> Newton step``. Steps that raise the
        residual are halved (up to 4 times): the map is only piecewise smooth (contact and clutch switching
        at the stage points), and a full step can overshoot a kink. Near a grazing orbit those kinks are
        dense in the unstable direction and Newton converges only linearly, so the iteration stops when the
        residual has not dropped by ``settings.stagnation_ratio`` for three iterations (or at max_newton).
        """
        z = np.array(z0, dtype=float)
        res, payload = evaluate(z)
        best = (res, z, payload)
        since = 0
        it = 0
        while math.isfinite(res) and res >= self.s.newton_tol and it < self.s.max_newton:
            it += 1
            try:
                step = solve(z, payload)
            except np.linalg.LinAlgError:
                break
            alpha = 1.0
            for _ in range(5):
                z_try = z - alpha * step
                try:
                    res_try, payload_try = evaluate(z_try)
                except ShootingError:
                    res_try = math.inf
                if res_try < res or alpha < 0.1:
                    break
                alpha *= 0.5
            if not math.isfinite(res_try):
                res = res_try
                break
            z, res, payload = z_try, res_try, payload_try
            since = 0 if res < self.s.stagnation_ratio * best[0] else since + 1
            if res < best[0]:
                best = (res, z, payload)
            if since >= 3:
                break  # stagnating (a corner of the map, or no orbit nearby)
        return best[1], best[2], it, best[0]

    def _accept(self, res: float) -> bool:
        return math.isfinite(res) and res < self.s.corner_tol

    def newton_fixed(self, u: np.ndarray, lam: float, key: Hashable):
        """Natural-parameter Newton at fixed lam; returns (u, scaled segment Jacobians, iterations, residual)."""

        def evaluate(u_):
            g_, jacs_ = self.residual(u_, lam, key, True)
            return float(np.max(np.abs(g_))), (g_, jacs_)

        fix_lam = np.zeros(self.size + 1)
        fix_lam[-1] = 1.0

        def step(u_, pl):
            a = self.bordered(pl[1], np.zeros(self.size), fix_lam)
            return self.solve(a, np.concatenate([pl[0], [0.0]]))[:-1]

        u, (g, jacs), it, res = self._damped_newton(u, evaluate, step)
        if self._accept(res):
            return u, jacs, it, res
        raise ShootingError(
            f"Newton did not converge at {self.pb.parameter} = {lam:.8g}: max |P(y) - y|/scale = {res:.3g} "
            f"after {it} iterations (tolerance {self.s.newton_tol:g})",
            parameter=float(lam), iterations=it, residual=res)

    def corrector(self, u_p: np.ndarray, lam_p: float, t: np.ndarray, key: Hashable):
        """Pseudo-arclength Newton from the predictor; returns (u, lam, Jacobians, G_lam, iterations, residual)."""
        row = self.weights() * t
        z_p = np.concatenate([u_p, [lam_p]])
        n = self.size

        def evaluate(z_):
            g_, jacs_ = self.residual(z_[:n], z_[n], key, True)
            con_ = float(row @ (z_ - z_p))
            return max(float(np.max(np.abs(g_))), abs(con_)), (g_, jacs_, con_)

        g_lam_first: list[np.ndarray] = []

        def solve(z_, pl):
            # dG/dlam (a finite difference) is taken at the first iterate only: a chord in that one column
            g_, jacs_, con_ = pl
            if not g_lam_first:
                g_lam_first.append(self.residual_lam(z_[:n], z_[n], key, g_))
            a = self.bordered(jacs_, g_lam_first[0], row)
            return self.solve(a, np.concatenate([g_, [con_]]))

        z, (g, jacs, _), it, res = self._damped_newton(z_p, evaluate, solve)
        if self._accept(res):
            return z[:n], z[n], jacs, self.residual_lam(z[:n], z[n], key, g), it, res
        raise ShootingError(
            f"pseudo-arclength corrector did not converge near {self.pb.parameter} = {lam_p:.8g}: "
            f"max |P(y) - y|/scale = {res:.3g} after {it} iterations",
            parameter=float(lam_p), iterations=it, residual=res)

    def tangent(self, blocks: np.ndarray, g_lam: np.ndarray, t_prev: np.ndarray | None,
                sign: float = 1.0) -> np.ndarray:
        """Unit tangent of the branch (null vector of [dG/du, dG/dlam]), oriented along t_prev or by sign."""
        row = np.zeros(self.size + 1)
        if t_prev is None:
            row[-1] = 1.0
        else:
            row = self.weights() * t_prev
        a = self.bordered(blocks, g_lam, row)
        rhs = np.zeros(self.size + 1)
        rhs[-1] = 1.0
        try:
            t = self.solve(a, rhs)
        except np.linalg.LinAlgError:
            t = np.linalg.lstsq(a if isinstance(a, np.ndarray) else a.toarray(), rhs, rcond=None)[0]
        t = t / self.norm(t)
        return sign * t if t_prev is None else t

    def tangent_at(self, z: np.ndarray, key: Hashable, t_prev: np.ndarray | None, sign: float = 1.0) -> np.ndarray:
        """The tangent at the scaled point z (two evaluations)."""
        g, jacs = self.residual(z[:-1], z[-1], key, True)
        return self.tangent(jacs, self.residual_lam(z[:-1], z[-1], key, g), t_prev, sign)

    def point(self, u, lam, blocks, key, it, res, tangent=None, metrics=True) -> OrbitPoint:
        states = u.reshape(self.segments, self.dim) * self.sigma
        mono = self.monodromy(blocks)
        jac_y = mono * self.sigma[:, None] / self.sigma[None, :]
        pt = OrbitPoint(lam=float(lam), y=states[0].copy(), multipliers=floquet_multipliers(jac_y),
                        tangent_lam=float(tangent[-1]) if tangent is not None else math.nan, key=key,
                        newton_iterations=it, residual=res, monodromy=jac_y, tangent=tangent,
                        smooth=bool(res < self.s.newton_tol), states=states)
        if metrics:
            pt.metrics = self.pb.metrics(pt.y, lam, key)
        return pt

    def correct_point(self, z_p: np.ndarray, t: np.ndarray, t_orient: np.ndarray | None = None,
                      key: Hashable | None = None):
        """Corrector on the step grid of the predictor's parameter (or on ``key``'s grid).

        The point keeps that grid even when the converged parameter lies just across a change of the step
        count n: re-correcting there can ping-pong between two grids on strongly unstable orbits.
        """
        key = self.pb.grid_key(z_p[-1]) if key is None else key
        u, lam, jacs, g_lam, it, res = self.corrector(z_p[:-1], z_p[-1], t, key)
        tan = self.tangent(jacs, g_lam, t if t_orient is None else t_orient)
        return self.point(u, lam, jacs, key, it, res, tangent=tan, metrics=False)

    def fixed_point(self, u: np.ndarray, lam: float, key: Hashable, t_orient: np.ndarray | None = None,
                    metrics: bool = True) -> OrbitPoint:
        """The orbit at fixed lam by Newton from the scaled starts u (with its tangent when t_orient is given)."""
        u, jacs, it, res = self.newton_fixed(u, lam, key)
        tan = None
        if t_orient is not None:
            g, _ = self.residual(u, lam, key, False)
            tan = self.tangent(jacs, self.residual_lam(u, lam, key, g), t_orient)
        return self.point(u, lam, jacs, key, it, res, tangent=tan, metrics=metrics)


def solve_orbit(problem: PeriodicProblem, y0: np.ndarray, lam: float, *, settings: ContinuationSettings | None = None,
                transient_periods: int = 0, metrics: bool = True) -> OrbitPoint:
    """The periodic orbit at fixed parameter lam by Newton shooting from y0 (after optional transient periods)."""
    settings = ContinuationSettings() if settings is None else settings
    solver = ShootingSystem(problem, settings)
    key = problem.grid_key(lam)
    y = np.array(y0, dtype=float)
    for _ in range(transient_periods):
        y, _ = problem.evaluate(y, lam, key, False)
    return solver.fixed_point(solver.starts(y, lam, key), lam, key, metrics=metrics)
