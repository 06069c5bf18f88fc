r"""A primal-dual interior-point method for small semidefinite programs, warm-started: the
robust MPC's online solver (method.md 5.2).

The problem class is the MPC's in Clarabel's conic form (:mod:`~orftpc_cosim.control.compiled`)

.. math::

    \min_x c^T x \quad\text{s.t.}\quad G x + s = h, \quad
    s \in \mathcal K = \mathbb R^l_+ \times \mathbb S^{n_1}_+ \times \dots
    \times \mathbb S^{n_k}_+ ,

with its dual ``max -h^T z`` s.t. ``G^T z + c = 0``, ``z`` in the same cone: a few dozen
variables, any number of small blocks (the state, input, cost and output LMIs of every
vertex). Each PSD block is kept as a matrix (``G``'s columns become symmetric matrices ``G_v``,
``s = mat(h) - sum_v x_v G_v``) and blocks of one size are stacked, so that every operation is
one batched call over the blocks.

The method is the infeasible-start primal-dual path-following method with Nesterov-Todd
scaling and Mehrotra's predictor-corrector (Vandenberghe, "The CVXOPT linear and quadratic
cone program solvers", 2010, sections 3-5; Todd, Toh, Tutuncu 1998):

* scaling: per PSD block ``L_s L_s^T = S``, ``L_z L_z^T = Z``, ``L_z^T L_s = U Lambda V^T``,
  ``R = L_s V Lambda^{-1/2}``, so ``R^T Z R = R^{-1} S R^{-T} = Lambda`` (``W z = R^T z R``);
  ``d = sqrt(s / z)`` on the orthant. After a step, ``R`` is updated from the factorizations
  of the scaled points ``Lambda + alpha ds`` and ``Lambda + alpha dz``, which stay well
  conditioned near the central path where ``S`` and ``Z`` do not (section 4.1); ``S`` and
  ``Z`` themselves are updated by the steps (``Delta s`` from the primal equation), so that
  the residuals shrink with them;
* Newton step, for residuals ``r_x = G^T z + c`` and ``r_z = s + G x - h``:
  ``G^T dz = -r_x``, ``G dx + ds = -r_z``, ``lambda o (ds + dz) = r_s`` (scaled, ``o`` the
  symmetrized product) reduce to the normal equations ``Ghat^T Ghat dx = -r_x + Ghat^T v``
  with ``Ghat_v = R^{-1} G_v R^{-T}``. Their factor comes from a QR factorization of ``Ghat``
  (each block's weighted upper triangle), whose accuracy follows ``cond(Ghat)`` where the
  Cholesky factor of ``Ghat^T Ghat`` loses twice the digits (near the optimum that stalled
  the dual residual); it serves the predictor and the corrector, and each solve is refined
  once against the unscaled dual equation;
* predictor ``r_s = -lambda o lambda``, ``sigma = (1 - alpha_aff)^3``; corrector
  ``r_s = -lambda o lambda - ds_a o dz_a + sigma mu e``;
* step 0.99 of the way to the boundary, from the smallest eigenvalue of
  ``Lambda^{-1/2} D Lambda^{-1/2}`` per block.

Warm start: the previous solve's solution, ``s`` and ``z`` shifted into the interior by
``shift * e`` (the MPC's data change only through the state between samples, so the point
is nearly feasible and nearly optimal). Cold start: section 5.3's least-squares point.

Stopping: the primal residual below ``feas_tol`` (relative to ``max(1, |h|)``), the dual one
below ``dual_tol`` (relative to ``max(1, |c|)``) and the duality gap ``s^T z`` below
``max(gap_abs, gap_rel |c^T x|)``. Statuses: ``"solved"``; ``"infeasible"`` (a dual ray:
``h^T z < 0``, ``|G^T z| <= feas_tol (-h^T z)``); ``"stall"`` (a step below ``min_step``, a
factorization that fails, or the iteration limit). A solved status says that the iterate
meets these tolerances; whether it satisfies the LMIs is the caller's certificate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dtrtri

from orftpc_cosim.errors import DimensionError, SettingError

#: Statuses of :meth:`InteriorPoint.solve`.
IPM_STATUSES = ("solved", "infeasible", "stall")


def _t(M: np.ndarray) -> np.ndarray:
    return np.swapaxes(M, -1, -2)


def _flat(G: np.ndarray) -> np.ndarray:
    """``(nb, nv, n, n) -> (nv, nb * n * n)``."""
    return np.swapaxes(G, 0, 1).reshape(G.shape[1], -1)


def _diag(la: np.ndarray) -> np.ndarray:
    return la[:, :, None] * np.eye(la.shape[1])


def _nt_scaling(S: np.ndarray, Z: np.ndarray):
    """``R``, ``R^-1``, ``lambda`` with ``R^T Z R = R^-1 S R^-T = diag(lambda)`` (batched)."""
    Ls, Lz = np.linalg.cholesky(S), np.linalg.cholesky(Z)
    U, la, Vt = np.linalg.svd(_t(Lz) @ Ls)
    isq = 1.0 / np.sqrt(la)
    return (Ls @ _t(Vt)) * isq[:, None, :], (_t(U) @ _t(Lz)) * isq[:, :, None], la


@dataclass
class IPMResult:
    """Outcome of :meth:`InteriorPoint.solve`.

    Attributes
    ----------
    x : ndarray
        Primal solution (the last iterate when not solved).
    status : str
        One of :data:`IPM_STATUSES`.
    iterations : int
        Newton steps taken.
    gap : float
        Duality gap ``s^T z`` at the end.
    residual : float
        Largest relative primal or dual residual at the end.
    """

    x: np.ndarray
    status: str
    iterations: int
    gap: float
    residual: float


class _Group:
    """The PSD blocks of one size ``n``: their rows in ``G`` (``nb`` blocks of ``n(n+1)/2``
    rows) and the map from Clarabel's scaled upper-triangular vectors to matrices."""

    def __init__(self, n: int, rows: np.ndarray):
        self.n, self.rows = n, rows
        iu = [(i, j) for j in range(n) for i in range(j + 1)]  # column-major upper triangle
        T = np.zeros((n * n, len(iu)))
        for k, (i, j) in enumerate(iu):
            T[i * n + j, k] = T[j * n + i, k] = 1.0 if i == j else 1.0 / np.sqrt(2.0)
        self.T = T
        # the upper triangle of each block in the flattened (nb * n * n) layout, weighted so
        # that the weighted triangle's dot product is the matrices' trace product
        tri = np.array([i * n + j for j in range(n) for i in range(j + 1)])
        wts = np.array([1.0 if i == j else np.sqrt(2.0) for j in range(n) for i in range(j + 1)])
        nb = len(rows)
        self.tri = (np.arange(nb)[:, None] * n * n + tri[None, :]).ravel()
        self.wts = np.tile(wts, nb)

    def matrices(self, G: np.ndarray) -> np.ndarray:
        """``mat`` of every column of ``G``'s rows of this group: shape (nb, nv, n, n)."""
        rows = G[self.rows]  # (nb, nvec, nv)
        nb, _, nv = rows.shape
        return np.einsum("pk,bkv->bvp", self.T, rows).reshape(nb, nv, self.n, self.n)

    def matrix(self, h: np.ndarray) -> np.ndarray:
        """``mat`` of ``h``'s rows of this group: shape (nb, n, n)."""
        return (h[self.rows] @ self.T.T).reshape(len(self.rows), self.n, self.n)


class _Point:
    """``x``, the orthant's ``s, z``, the PSD blocks ``S``, ``Z`` (stacked per
    block size) and their scaling ``R``, ``R^-1``, ``lambda``. ``S`` and ``Z`` are updated by
    the steps themselves, so that the residuals shrink with the steps; the scaling by the
    scaled points (``S = R Lambda R^T``, ``Z = R^-T Lambda R^-1`` up to rounding)."""

    def __init__(self, x, sl, zl, S: list, Z: list):
        self.x, self.sl, self.zl = x, sl, zl
        self.S, self.Z = S, Z
        self.R, self.Ri, self.lam = [], [], []
        for Sk, Zk in zip(S, Z):
            r, ri, la = _nt_scaling(Sk, Zk)
            self.R.append(r)
            self.Ri.append(ri)
            self.lam.append(la)


class InteriorPoint:
    """The method of the module docstring for a fixed objective and cone, the constraint data
    given per solve.

    Parameters
    ----------
    c : ndarray, shape (nv,)
        Objective.
    nonneg : int
        Number of leading nonnegative rows.
    psd : sequence of int
        The PSD blocks' sizes, in the order of their rows after the nonnegative ones.
    feas_tol : float
        Relative primal residual at which to stop (the LMIs' accuracy: the certificate
        needs it).
    dual_tol : float
        Relative dual residual at which to stop: with ``gap_rel`` it bounds how far ``c^T x``
        may lie above the optimum, relatively; the normal equations lose accuracy near the
        optimum, and no more is needed.
    gap_rel, gap_abs : float
        Duality gap at which to stop: ``max(gap_abs, gap_rel |c^T x|)``.
    max_iter : int
        Iteration limit (then ``"stall"``).
    shift : float
        Interior shift of a warm start.
    min_step : float
        A shorter step ends the solve as ``"stall"``.

    Raises
    ------
    DimensionError
        For an empty or non-vector ``c``.
    SettingError
        For a negative ``nonneg`` or a PSD size below 1.
    """

    def __init__(self, c: np.ndarray, nonneg: int, psd, feas_tol: float = 1e-8,
                 dual_tol: float = 1e-6, gap_rel: float = 1e-7, gap_abs: float = 1e-12,
                 max_iter: int = 80, shift: float = 1e-2, min_step: float = 1e-8):
        self.c = np.asarray(c, float)
        if self.c.ndim != 1 or not self.c.size:
            raise DimensionError(f"c must be a nonempty vector; got shape {self.c.shape}")
        if isinstance(nonneg, bool) or not isinstance(nonneg, int | np.integer) or nonneg < 0:
            raise SettingError(f"nonneg must be an integer >= 0; got {nonneg!r}")
        bad = [n for n in psd if isinstance(n, bool) or not isinstance(n, int | np.integer)
               or n < 1]
        if bad:
            raise SettingError(f"psd block sizes must be integers >= 1; got {bad}")
        self.nl = int(nonneg)
        offset, by_size = self.nl, {}
        for n in psd:
            nvec = n * (n + 1) // 2
            by_size.setdefault(n, []).append(np.arange(offset, offset + nvec))
            offset += nvec
        self.m = offset
        self.groups = [_Group(n, np.array(r)) for n, r in sorted(by_size.items())]
        self.nu = self.nl + sum(g.n * len(g.rows) for g in self.groups)  # cone degree
        self.feas_tol, self.dual_tol = feas_tol, dual_tol
        self.gap_rel, self.gap_abs = gap_rel, gap_abs
        self.max_iter, self.shift, self.min_step = max_iter, shift, min_step
        self.warm: tuple | None = None

    # ----- operators on the cone's product space -----------------------------------------
    def _G(self, x):
        return self.Gl @ x, [(x @ G).reshape(H.shape) for G, H in zip(self.Gm, self.Hs)]

    def _Gt(self, zl, Z) -> np.ndarray:
        return self.Gl.T @ zl + sum(G @ Zk.ravel() for G, Zk in zip(self.Gm, Z))

    @staticmethod
    def _dot(al, A, bl, B) -> float:
        return float(al @ bl + sum(np.sum(a * b) for a, b in zip(A, B)))

    # ----- starting points ----------------------------------------------------------------
    def _shifted(self, vl, V, t: float | None):
        """``v + a e`` with ``a`` the least that puts it inside the cone (``t`` given: by
        ``t``)."""
        vl, V = vl.copy(), [0.5 * (B + _t(B)) for B in V]
        if t is None:
            low = min([float(np.min(vl, initial=np.inf))]
                      + [float(np.min(np.linalg.eigvalsh(B)[:, 0])) for B in V])
            t = 1.0 - low if low <= 0 else 0.0
        vl += t
        for B in V:
            B += t * np.eye(B.shape[-1])
        return vl, V

    def _cold(self) -> _Point:
        """Section 7.2: ``x`` minimizes ``|G x - h|``, ``s = h - G x``, ``z`` is the least-norm
        solution of ``G^T z + c = 0``; each shifted into the cone."""
        K = self._stacked(self.Gl, self.Gs)
        Q, Rq = np.linalg.qr(K)
        hvec = np.concatenate([self.hl] + [H.reshape(-1) for H in self.Hs])
        x = np.linalg.solve(Rq, Q.T @ hvec)
        sl, S = self._split(hvec - K @ x)
        zl, Z = self._split(-Q @ np.linalg.solve(Rq.T, self.c))
        sl, S = self._shifted(sl, S, None)
        zl, Z = self._shifted(zl, Z, None)
        return _Point(x, sl, zl, S, Z)

    def _warm_start(self) -> _Point:
        x, sl, zl, S, Z = self.warm
        t = self.shift
        sl, S = self._shifted(sl, S, t)
        zl, Z = self._shifted(zl, Z, t)
        return _Point(x.copy(), sl, zl, S, Z)

    def _split(self, vec):
        vl, blocks, k = vec[:self.nl].copy(), [], self.nl
        for g in self.groups:
            nb, n = len(g.rows), g.n
            blocks.append(vec[k:k + nb * n * n].reshape(nb, n, n))
            k += nb * n * n
        return vl, blocks

    @staticmethod
    def _stacked(Gl, Gs) -> np.ndarray:
        """The operator ``x -> (G_l x, vec(sum_v x_v G_v) per block)`` as one matrix."""
        return np.concatenate([Gl] + [np.swapaxes(G.reshape(G.shape[0], G.shape[1], -1), 0, 1)
                                      .reshape(G.shape[1], -1).T for G in Gs])

    # ----- one solve ----------------------------------------------------------------------
    def solve(self, G: np.ndarray, h: np.ndarray, warm: bool = True) -> IPMResult:
        """Solve for dense ``G`` (m, nv) and ``h`` (m,) in Clarabel's layout (the orthant's
        rows, then each PSD block's scaled upper-triangular vector, column-major), from the
        previous solve's solution when ``warm`` and there is one.

        Parameters
        ----------
        G, h : ndarray
            Constraint data.
        warm : bool
            Start from the previous solution.
        """
        G, h = np.asarray(G, float), np.asarray(h, float)
        if G.shape != (self.m, self.c.size) or h.shape != (self.m,):
            raise DimensionError(f"G must have shape {(self.m, self.c.size)} and h "
                                 f"{(self.m,)} for this cone; got {G.shape} and {h.shape}")
        self.Gl, self.hl = G[:self.nl], h[:self.nl]
        self.Gs = [g.matrices(G) for g in self.groups]
        # the same as (nv, nb * n * n) matrices: G x and G^T z are one product each
        self.Gm = [np.ascontiguousarray(_flat(Gk)) for Gk in self.Gs]
        self.Hs = [g.matrix(h) for g in self.groups]
        try:
            p = self._warm_start() if warm and self.warm is not None else self._cold()
        except np.linalg.LinAlgError:
            return IPMResult(np.zeros_like(self.c), "stall", 0, np.inf, np.inf)
        c = self.c
        nh = max(1.0, float(np.sqrt(self._dot(self.hl, self.Hs, self.hl, self.Hs))))
        nc = max(1.0, float(np.linalg.norm(c)))
        status, k, gap, res = "stall", 0, np.inf, np.inf
        best = (np.inf, None)  # (merit, point): the end game can lose what it had reached
        for k in range(self.max_iter + 1):
            Gxl, GxS = self._G(p.x)
            Gz = self._Gt(p.zl, p.Z)
            rx = Gz + c
            rzl = p.sl + Gxl - self.hl
            rzs = [Sk + Gk - H for Sk, Gk, H in zip(p.S, GxS, self.Hs)]
            gap = float(p.sl @ p.zl + sum(np.sum(la * la) for la in p.lam))
            pres = float(np.sqrt(self._dot(rzl, rzs, rzl, rzs))) / nh
            dres = float(np.linalg.norm(rx)) / nc
            res = max(pres, dres)
            merit = max(pres / self.feas_tol, dres / self.dual_tol,
                        gap / max(self.gap_abs, self.gap_rel * abs(float(c @ p.x))))
            if merit <= 1.0:
                status = "solved"
                break
            if merit < best[0]:
                best = (merit, (p.x.copy(), p.sl.copy(), p.zl.copy(), [a.copy() for a in p.S],
                                [a.copy() for a in p.Z], gap, res))
            hz = self._dot(self.hl, self.Hs, p.zl, p.Z)
            if hz < 0 and np.linalg.norm(Gz) <= self.feas_tol * -hz:
                status = "infeasible"
                break
            if k == self.max_iter:
                break
            try:
                alpha = self._step(p, rx, rzl, rzs, gap)
            except np.linalg.LinAlgError:  # an iterate at the cone's boundary
                break
            if alpha < self.min_step:
                break
        point = (p.x.copy(), p.sl.copy(), p.zl.copy(), [Sk.copy() for Sk in p.S],
                 [Zk.copy() for Zk in p.Z], gap, res)
        if status == "stall" and best[1] is not None:
            point = best[1]  # the best iterate (it meets the tolerances only when solved)
        self.warm = point[:5] if status == "solved" else None
        return IPMResult(point[0], status, k, point[5], point[6])

    def _step(self, p: _Point, rx, rzl, rzs, gap) -> float:
        """One predictor-corrector step, in place; returns the step length."""
        d = np.sqrt(p.sl / p.zl)  # orthant scaling
        laml = np.sqrt(p.sl * p.zl)
        lam = p.lam
        mu = gap / self.nu
        Ghl = self.Gl / d[:, None]
        Ghm = [_flat(Ri[:, None] @ G @ _t(Ri)[:, None]) for Ri, G in zip(p.Ri, self.Gs)]
        # the normal equations' factor R^T R = Ghat^T Ghat from a QR factorization of Ghat
        # (each block's weighted upper triangle): its accuracy follows cond(Ghat), not
        # cond(Ghat)^2
        K = np.concatenate([Ghl] + [(G[:, g.tri] * g.wts).T for G, g in zip(Ghm, self.groups)])
        Rq = np.linalg.qr(K, mode="r")
        Rinv, info = dtrtri(Rq)
        if info:
            raise np.linalg.LinAlgError("singular normal equations")

        def hsolve(r):
            return Rinv @ (Rinv.T @ r)

        bzl, bzs = -rzl / d, [-(Ri @ r @ _t(Ri)) for Ri, r in zip(p.Ri, rzs)]  # W^-T (-r_z)

        def direction(ql, qs):
            """``G^T dz = -r_x``, ``G dx + ds = -r_z``, ``ds + dz = q`` (scaled): ``dx``, and the
            scaled ``ds``, ``dz``; refined once against the unscaled dual equation."""
            vl, V = bzl - ql, [b - q for b, q in zip(bzs, qs)]
            dx = hsolve(-rx + Ghl.T @ vl + sum(G @ B.ravel() for G, B in zip(Ghm, V)))
            for refine in (True, False):
                dzl = Ghl @ dx - vl
                dzs = [(dx @ G).reshape(B.shape) - B for G, B in zip(Ghm, V)]
                if not refine:
                    break
                e = self._Gt(dzl / d, [_t(Ri) @ B @ Ri for Ri, B in zip(p.Ri, dzs)]) + rx
                dx = dx - hsolve(e)
            return dx, ql - dzl, dzl, [q - z for q, z in zip(qs, dzs)], dzs

        def max_step(dsl, dzl, dss, dzs):
            """The largest step ``<= 1`` that keeps ``lambda + alpha d`` in the cone."""
            a = 1.0
            for dv in (dsl, dzl):
                neg = dv < 0
                if np.any(neg):
                    a = min(a, float(np.min(-laml[neg] / dv[neg])))
            for la, ds, dz in zip(lam, dss, dzs):
                isq = 1.0 / np.sqrt(la)
                both = np.concatenate([ds, dz]) * np.tile(isq[:, :, None] * isq[:, None, :],
                                                          (2, 1, 1))
                low = float(np.min(np.linalg.eigvalsh(both)[:, 0]))
                if low < 0:
                    a = min(a, -1.0 / low)
            return a

        # predictor: lambda o (ds + dz) = -lambda o lambda  =>  ds + dz = -lambda
        _, dsla, dzla, dssa, dzsa = direction(-laml, [-_diag(la) for la in lam])
        sigma = (1.0 - min(1.0, max_step(dsla, dzla, dssa, dzsa))) ** 3
        # corrector: r_s = -lambda o lambda - ds_a o dz_a + sigma mu e
        ql = (-laml * laml - dsla * dzla + sigma * mu) / laml
        qs = []
        for la, ds, dz in zip(lam, dssa, dzsa):
            rs = -0.5 * (ds @ dz + dz @ ds) + _diag(sigma * mu - la * la)
            qs.append(2.0 * rs / (la[:, :, None] + la[:, None, :]))
        dx, dsl, dzl, dss, dzs = direction(ql, qs)
        alpha = min(1.0, 0.99 * max_step(dsl, dzl, dss, dzs))
        # the slacks' step from the primal equation itself, Delta s = -r_z - G dx (it equals
        # W^T ds up to rounding, which grows with cond(R) near the optimum), so that the
        # primal residual shrinks by exactly 1 - alpha
        Gdl, GdS = self._G(dx)
        p.x = p.x + alpha * dx
        p.sl = p.sl - alpha * (rzl + Gdl)
        p.zl = p.zl + alpha * dzl / d
        for k, (la, ds, dz) in enumerate(zip(lam, dss, dzs)):
            ds, dz = 0.5 * (ds + _t(ds)), 0.5 * (dz + _t(dz))
            p.S[k] = p.S[k] - alpha * (rzs[k] + GdS[k])
            p.Z[k] = p.Z[k] + alpha * (_t(p.Ri[k]) @ dz @ p.Ri[k])
            Rt, Rit, p.lam[k] = _nt_scaling(_diag(la) + alpha * ds, _diag(la) + alpha * dz)
            p.R[k] = p.R[k] @ Rt
            p.Ri[k] = Rit @ p.Ri[k]
        return alpha
