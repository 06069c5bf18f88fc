r"""The hybrid MPC's reduced problem and its dedicated solver (a barrier method, compiled).

Over a library of ``K`` certified solutions (:mod:`~orftpc_cosim.control.hybrid`): costs
``c_i`` (their ``gamma``), matrices ``M_{r,i}`` per vertex, input bounds ``U_i`` (``U_{ij} =
(Zhat_i)_{jj}``) and output bounds ``W_i`` (``W_{ij} = (Z_{o,i})_{jj}``), at the state ``x``:

.. math::

    \min_{\lambda \ge 0,\ \sigma \ge 0} c^T \lambda + \rho\, 1^T \sigma \quad \text{s.t.}\quad
    U^T \lambda \le 1, \quad W^T \lambda \le 1 + \sigma, \quad
    S_r(\lambda) = \sum_i \lambda_i M_{r,i} - x x^T \succ 0 \;\; \forall r

(``[1, x^T; x, M_r] \succeq 0`` is ``M_r - x x^T \succeq 0`` by its Schur complement; without
soft outputs ``sigma`` is absent and ``W^T lambda <= 1``). The barrier method (Boyd &
Vandenberghe 2004, 11.3) minimizes ``t f + phi`` for increasing ``t``, with
``phi = -sum log lambda - sum log sigma - sum log(1 - U lambda) - sum log(1 + sigma - W lambda)
- sum_r log det S_r``, up to the ``t`` whose duality gap bound ``m / t`` (``m`` the barrier's
degree) is half of ``tol`` times the cost at its own centre (a fixed point,
:func:`reduced_solve`). Its Hessian is diagonal plus low rank: ``1 / lambda_i^2``
(and ``1 / sigma_j^2``), one rank-one term per bound row, and per vertex
``tr(S^-1 M_i S^-1 M_k) = <B_i, B_k>`` with ``B_i = L^-1 M_i L^-T`` (``S = L L^T``): rank
``n(n+1)/2``, ``svec(L^-1 M_i L^-T) = Gamma svec(M_i)`` with ``Gamma`` one small matrix per
vertex applied to the library's packed triangles. So each Newton step is solved by the
Woodbury identity in ``O(K r^2)``, ``r = V n(n+1)/2 + nu + nz``, where a dense Hessian would
cost ``O(K^3)``; where its residual shows that Woodbury's subtraction lost the digits (the
low-rank term many orders above the diagonal), by Cholesky of the Hessian itself.

Any strictly feasible point is a certified answer (the module docstring of
:mod:`~orftpc_cosim.control.hybrid`): the solver only makes it a good one. It starts from the
best of a few directions (the previous ``lambda``, each library entry alone, their mean),
scaled into the interior; where none of them can be, it reports no point (the problem may
still have one: the hybrid MPC then solves the full problem, which is always safe).
"""

from __future__ import annotations

import numba
import numpy as np

#: Compiled once per machine and cached beside the sources (numba's cache is per file); the
#: sums reassociated so that they vectorize (the answer, a centred fixed point, does not
#: depend on their order: ``benchmarks/cpu_agreement.py``).
jit = numba.njit(cache=True, error_model="numpy", nogil=True, fastmath={"reassoc", "contract"})

_R2 = np.sqrt(2.0)
#: Below this squared Newton decrement ``-g^T step`` Newton's method is in its region of
#: quadratic convergence (the decrement ``< 0.32 < 1``: the full step stays inside the domain),
#: and takes full steps without a line search...
QUADRATIC = 1e-1
#: ... until this one: the centre at ``t`` to rounding, so that the answer is a function of
#: the data and not of the steps that reached it (whose number rounding may change).
CENTERED = 1e-20
#: A warm start's least distance to its state LMI, relative: the ray's minimizer
#: (:func:`_scaled`) lies a few 1e-4 above the containment ``q``, where Newton's method can
#: crawl along that boundary (225 steps for a test state the 1.05 q of earlier versions
#: needed 28 for; 29 with this floor). With it the Newton steps per solve on the tuned paper
#: scenario are a median 14 (13 without, 17 from 1.05 q).
RAY_FLOOR = 1e-3
#: The Newton system's relative residual above which its Woodbury solve is replaced by a
#: Cholesky factorization of the Hessian itself (:func:`_newton`).
WOODBURY = 1e-8
#: ``t`` grows by this factor per centring.
T_FACTOR = 20.0
#: The relative distance of ``t`` to its fixed point ``2 m / (tol f(t))`` at which it is
#: taken as reached (:func:`reduced_solve`).
FIXED_POINT = 1e-9


@jit
def _cholesky(S: np.ndarray) -> tuple[np.ndarray, bool]:
    """``L`` with ``L L^T = S`` and whether ``S`` is positive definite."""
    n = S.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        d = S[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return L, False
        L[j, j] = np.sqrt(d)
        for i in range(j + 1, n):
            v = S[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / L[j, j]
    return L, True


@jit
def _lower_solve(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``L^-1 B`` for lower-triangular ``L``."""
    n, p = B.shape
    out = np.empty((n, p))
    for c in range(p):
        for i in range(n):
            v = B[i, c]
            for k in range(i):
                v -= L[i, k] * out[k, c]
            out[i, c] = v / L[i, i]
    return out


@jit
def _cho_solve(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``(L L^T)^-1 B`` for lower-triangular ``L``."""
    n, p = B.shape
    Y = _lower_solve(L, B)
    out = np.empty((n, p))
    for c in range(p):
        for i in range(n - 1, -1, -1):
            acc = Y[i, c]
            for k in range(i + 1, n):
                acc -= L[k, i] * out[k, c]
            out[i, c] = acc / L[i, i]
    return out


@jit
def _stacked(lam: np.ndarray, Mp: np.ndarray, r: int, xx: np.ndarray) -> np.ndarray:
    """``S_r = sum_i lam_i M[i, r] - x x^T`` from the packed triangles (:func:`_packed`)."""
    n = xx.shape[0]
    S = np.empty((n, n))
    k = 0
    for a in range(n):
        for b in range(a, n):
            acc = -xx[a, b]
            row = Mp[r, k]
            for i in range(lam.shape[0]):
                acc += lam[i] * row[i]
            S[a, b] = S[b, a] = acc
            k += 1
    return S


@jit
def _inside(lam, sig, Mp, U, W, xx, soft) -> bool:
    """Whether ``(lam, sig)`` lies in the barrier's domain (where :func:`_potential` is
    finite), without its logarithms."""
    for i in range(lam.shape[0]):
        if not lam[i] > 0.0:
            return False
    for j in range(U.shape[0]):
        if not 1.0 - U[j] @ lam > 0.0:
            return False
    for j in range(W.shape[0]):
        s = 1.0 - W[j] @ lam
        if soft:
            if not sig[j] > 0.0:
                return False
            s += sig[j]
        if not s > 0.0:
            return False
    for r in range(Mp.shape[0]):
        if not _cholesky(_stacked(lam, Mp, r, xx))[1]:
            return False
    return True


@jit
def _potential(lam, sig, c, Mp, U, W, xx, rho, t, soft) -> float:
    """``t f + phi`` at ``(lam, sig)``; ``inf`` outside the interior."""
    val = 0.0
    for i in range(lam.shape[0]):
        if not lam[i] > 0.0:
            return np.inf
        val += t * c[i] * lam[i] - np.log(lam[i])
    for j in range(U.shape[0]):
        s = 1.0 - U[j] @ lam
        if not s > 0.0:
            return np.inf
        val -= np.log(s)
    for j in range(W.shape[0]):
        s = 1.0 - W[j] @ lam
        if soft:
            if not sig[j] > 0.0:
                return np.inf
            s += sig[j]
            val += t * rho * sig[j] - np.log(sig[j])
        if not s > 0.0:
            return np.inf
        val -= np.log(s)
    for r in range(Mp.shape[0]):
        L, ok = _cholesky(_stacked(lam, Mp, r, xx))
        if not ok:
            return np.inf
        for k in range(L.shape[0]):
            val -= 2.0 * np.log(L[k, k])
    return val


@jit
def _newton(lam, sig, c, Mp, U, W, xx, rho, t, soft):
    """The Newton step of ``t f + phi`` (``-H^-1 g``), the decrement ``g^T H^-1 g`` and the
    central path's slope ``df/dt = -e^T H^-1 e`` (``e`` the cost's gradient: the centring
    condition ``t e + grad phi = 0`` gives ``d lambda / dt = -H^-1 e``, ``H`` the barrier's
    Hessian), at ``(lam, sig)``; ``Mp`` the library's packed ``M`` (:func:`_packed`)."""
    K, nz, V, n = lam.shape[0], W.shape[0], Mp.shape[0], xx.shape[0]
    ns = nz if soft else 0
    N, tri = K + ns, n * (n + 1) // 2
    r = V * tri + U.shape[0] + nz
    g, Di = np.empty(N), np.empty(N)  # the gradient; the diagonal's inverse
    Qt = np.zeros((r, N))  # the low-rank term's factor, transposed: Hessian D + Qt^T Qt
    for i in range(K):
        g[i] = t * c[i] - 1.0 / lam[i]
        Di[i] = lam[i] * lam[i]
    for j in range(ns):
        g[K + j] = t * rho - 1.0 / sig[j]
        Di[K + j] = sig[j] * sig[j]
    col = 0
    for j in range(U.shape[0]):
        s = 1.0
        for i in range(K):
            s -= U[j, i] * lam[i]
        for i in range(K):
            q = U[j, i] / s
            g[i] += q
            Qt[col, i] = q
        col += 1
    for j in range(nz):
        s = 1.0 + (sig[j] if soft else 0.0)
        for i in range(K):
            s -= W[j, i] * lam[i]
        for i in range(K):
            q = W[j, i] / s
            g[i] += q
            Qt[col, i] = q
        if soft:
            g[K + j] -= 1.0 / s
            Qt[col, K + j] = -1.0 / s
        col += 1
    Li, Gam = np.empty((n, n)), np.empty((tri, tri))
    for v in range(V):
        L, _ = _cholesky(_stacked(lam, Mp, v, xx))
        for j in range(n):  # Li = L^-1, lower triangular
            Li[j, j] = 1.0 / L[j, j]
            for p in range(j):
                Li[p, j] = 0.0
            for p in range(j + 1, n):
                acc = 0.0
                for k in range(j, p):
                    acc -= L[p, k] * Li[k, j]
                Li[p, j] = acc / L[p, p]
        # Gam: svec(L^-1 M L^-T) = Gam mu(M), mu the packed upper triangle of M
        ko = 0
        for p in range(n):
            for q in range(p, n):
                so = 1.0 if p == q else _R2
                ki = 0
                for a in range(n):
                    for b in range(a, n):
                        e = Li[p, a] * Li[q, a] if a == b else (Li[p, a] * Li[q, b]
                                                                 + Li[p, b] * Li[q, a])
                        Gam[ko, ki] = so * e
                        ki += 1
                ko += 1
        Mv = Mp[v]
        ko = 0
        for p in range(n):
            for q in range(p, n):
                row = Qt[col + ko]
                for ki in range(tri):
                    ga = Gam[ko, ki]
                    if ga != 0.0:
                        mrow = Mv[ki]
                        for i in range(K):
                            row[i] += ga * mrow[i]
                if p == q:
                    for i in range(K):
                        g[i] -= row[i]
                ko += 1
        col += tri
    # H^-1 v = D^-1 v - D^-1 Q (I + Q^T D^-1 Q)^-1 Q^T D^-1 v (Q = Qt^T), for v = g and for
    # the cost's gradient e (c and rho): the step -H^-1 g and the slope -e^T H^-1 e
    e = np.empty(N)
    e[:K] = c
    e[K:] = rho
    y, ye = g * Di, e * Di
    Zt = Qt * Di  # Q^T D^-1, row by row
    C = np.empty((r, r))  # I + Q^T D^-1 Q, lower triangle: positive definite
    w = np.empty((r, 2))  # Q^T D^-1 g and Q^T D^-1 e
    for a in range(r):
        acc, acce = 0.0, 0.0
        for i in range(N):
            acc += Qt[a, i] * y[i]
            acce += Qt[a, i] * ye[i]
        w[a, 0], w[a, 1] = acc, acce
        for b in range(a + 1):
            acc = 0.0
            for i in range(N):
                acc += Zt[a, i] * Qt[b, i]
            C[a, b] = acc
        C[a, a] += 1.0
    w = _cho_solve(_cholesky(C)[0], w)
    for a in range(r):
        wa, we = w[a, 0], w[a, 1]
        for i in range(N):
            y[i] -= Zt[a, i] * wa
            ye[i] -= Zt[a, i] * we
    if _residual(Qt, Di, y, g) > WOODBURY * np.sqrt(g @ g):
        # Woodbury cancels where the low-rank term outweighs the diagonal: the Hessian
        # itself, Jacobi-scaled, by Cholesky
        y, ye = _dense_solve(Qt, Di, g, e)
    dec, slope = 0.0, 0.0
    for i in range(N):
        dec += g[i] * y[i]
        slope -= e[i] * ye[i]
    return -y, dec, slope


@jit
def _residual(Qt, Di, y, g) -> float:
    """``|H y - g|`` for ``H = diag(1 / Di) + Qt^T Qt``."""
    r, N = Qt.shape
    p = np.zeros(r)
    for a in range(r):
        for i in range(N):
            p[a] += Qt[a, i] * y[i]
    out = 0.0
    for i in range(N):
        acc = y[i] / Di[i] - g[i]
        for a in range(r):
            acc += Qt[a, i] * p[a]
        out += acc * acc
    return np.sqrt(out)


@jit
def _dense_solve(Qt, Di, g, e):
    """``H^-1 g`` and ``H^-1 e`` for ``H = diag(1 / Di) + Qt^T Qt``, by Cholesky of ``H``
    scaled to a unit diagonal."""
    r, N = Qt.shape
    H = np.empty((N, N))
    for i in range(N):
        for k in range(i + 1):
            acc = 0.0
            for a in range(r):
                acc += Qt[a, i] * Qt[a, k]
            H[i, k] = acc
        H[i, i] += 1.0 / Di[i]
    sc = np.empty(N)
    for i in range(N):
        sc[i] = 1.0 / np.sqrt(H[i, i])
    for i in range(N):
        for k in range(i + 1):
            H[i, k] *= sc[i] * sc[k]
    rhs = np.empty((N, 2))
    rhs[:, 0], rhs[:, 1] = g * sc, e * sc
    out = _cho_solve(_cholesky(H)[0], rhs)
    return out[:, 0] * sc, out[:, 1] * sc


@jit
def _packed(M):
    """The upper triangles of the ``M_{r,i}``, ``(V, n(n+1)/2, K)``: per vertex and entry of
    the triangle (row by row), the library's values."""
    K, V, n = M.shape[0], M.shape[1], M.shape[2]
    Mp = np.empty((V, n * (n + 1) // 2, K))
    for v in range(V):
        k = 0
        for a in range(n):
            for b in range(a, n):
                for i in range(K):
                    Mp[v, k, i] = M[i, v, a, b]
                k += 1
    return Mp


@jit
def _bound_rows(d, U, W, soft) -> np.ndarray:
    """The bound rows at ``d``: ``U^T d`` (and ``W^T d`` when the outputs are hard)."""
    h = np.empty(U.shape[0] + (0 if soft else W.shape[0]))
    for j in range(U.shape[0]):
        h[j] = U[j] @ d
    if not soft:
        for j in range(W.shape[0]):
            h[U.shape[0] + j] = W[j] @ d
    return h


@jit
def _containment(d, M, x) -> np.ndarray:
    """``x^T M_r(d)^-1 x`` per vertex (``inf`` where ``M_r(d)`` is not positive definite)."""
    n = x.shape[0]
    q = np.empty(M.shape[1])
    for r in range(M.shape[1]):
        S = np.zeros((n, n))
        for i in range(d.shape[0]):
            S += d[i] * M[i, r]
        L, ok = _cholesky(S)
        if not ok:
            q[:] = np.inf
            return q
        col = np.empty((n, 1))
        col[:, 0] = x
        q[r] = np.sum(_lower_solve(L, col) ** 2)
    return q


@jit
def _ray(f, q, h, K, n, t) -> float:
    r"""The ``alpha`` in ``(max q, 1 / max h)`` that minimizes ``t f + phi`` along a ray
    ``alpha d`` (``sigma`` aside; ``f = c^T d``, ``q_r`` the containments and ``h_j`` the bound
    rows of ``d``, ``K`` entries, ``n`` states): ``log det(alpha M_r(d) - x x^T) = n log alpha
    + log(1 - q_r / alpha) + const``, so the derivative ``t f - (K + V n) / alpha + sum_j h_j /
    (1 - alpha h_j) - sum_r q_r / (alpha (alpha - q_r))`` increases with ``alpha`` from
    ``-inf`` to ``+inf`` over the interval; its zero by bisection in ``log alpha``."""
    lo, hi = q.max(), 1.0 / max(h.max() if h.size else 0.0, 1e-300)
    deg = K + q.size * n
    for _ in range(200):
        a = np.sqrt(lo * hi)
        if not (lo < a < hi) or hi - lo <= 1e-12 * hi:
            break
        der = t * f - deg / a
        for j in range(h.size):
            der += h[j] / (1.0 - a * h[j])
        for r in range(q.size):
            der -= q[r] / (a * (a - q[r]))
        if der > 0.0:
            hi = a
        else:
            lo = a
    return np.sqrt(lo * hi)


@jit
def _scaled(d, x, c, M, U, W, soft, warm, t):
    """``alpha d`` strictly feasible, ``alpha`` in ``(q, 1 / h)`` (``q`` the largest
    containment of ``d``, ``h`` its largest bound row): the geometric mean ``sqrt(q / h)``;
    for a warm start the least of it and ``1.05 q`` (the previous point rescaled to the new
    state, just inside its state LMI, where the optimum's lies), or at ``t > 0`` (its first
    centring's ``t`` known) the minimizer of ``t f + phi`` along the ray (:func:`_ray`: the
    start nearest that centre in its direction), but at least ``(1 +`` :data:`RAY_FLOOR`
    ``) q`` or the geometric mean where that is less; and ``q h`` (``>= 1``: no
    ``alpha``)."""
    q, h = _containment(d, M, x), _bound_rows(d, U, W, soft)
    qm, hm = q.max(), (h.max() if h.size else 0.0)
    if not qm * hm < 1.0:
        return d, qm * hm
    a = np.sqrt(qm / max(hm, 1e-300))
    if warm and t > 0.0:
        ray = _ray(c @ d, q, h, d.shape[0], x.shape[0], t)
        return max(ray, min((1.0 + RAY_FLOOR) * qm, a)) * d, qm * hm
    return (min(1.05 * qm, a) if warm else a) * d, qm * hm


@jit
def _central_slack(lam, W, rho, t) -> np.ndarray:
    """The soft outputs' ``sigma`` that minimizes ``t f + phi`` at ``lam``: per row, with
    ``a = 1 - W_j lam``, ``t rho = 1 / sigma + 1 / (sigma + a)``, the root of ``t rho
    sigma^2 + (t rho a - 2) sigma - a = 0`` with ``sigma > max(0, -a)``."""
    sig = np.empty(W.shape[0])
    tr = t * rho
    for j in range(W.shape[0]):
        a = 1.0 - W[j] @ lam
        sig[j] = ((2.0 - tr * a) + np.sqrt(tr * tr * a * a + 4.0)) / (2.0 * tr)
    return sig


@jit
def _start(x, c, M, U, W, rho, soft, warm, t):
    """A strictly feasible ``(lam, sig)``, whether one was found and whether it is the warm
    start: the previous ``lambda`` (or blended with the mean) where :func:`_scaled` makes it
    feasible (along its ray to the centre at ``t`` where ``t > 0``), else of the directions
    ``d`` (each entry alone, their mean) the one with the least ``q h``; ``sigma`` at its
    centre given ``lam`` for such a warm start (:func:`_central_slack`), else just above the
    least slack."""
    K = M.shape[0]
    sig = np.ones(W.shape[0])
    lam, found, is_warm = np.ones(K) / K, False, False
    if warm.shape[0] == K and np.all(warm >= 0.0) and warm.sum() > 0.0:
        d = np.maximum(warm / warm.sum(), 1e-9)
        for mix in (0.0, 0.1, 0.5):  # the previous point, then blended with the mean
            lam, qh = _scaled((1.0 - mix) * d + mix / K, x, c, M, U, W, soft, True,
                              t if mix == 0.0 else 0.0)
            if qh < 1.0:
                found = is_warm = True
                break
    if not found:  # weights ~ 1 / c first: where t c_i lambda_i ~ 1, as on the central path
        inv = 1.0 / np.maximum(c, 1e-300)
        lam, qh = _scaled(inv / inv.sum(), x, c, M, U, W, soft, False, 0.0)
        found = qh < 1.0
    if not found:
        best = np.inf
        for cand in range(K + 1):
            d = np.full(K, 1e-3 / K)  # strictly inside lambda > 0
            if cand < K:
                d[cand] += 1.0
            else:
                d[:] += 1.0 / K
            a, qh = _scaled(d, x, c, M, U, W, soft, False, 0.0)
            if qh < best:
                best, lam = qh, a
        found = best < 1.0
    if soft and is_warm and t > 0.0:
        sig = _central_slack(lam, W, rho, t)
    elif soft:  # just above the least slack, adding 1e-3 of the cost's rho sigma
        for j in range(W.shape[0]):
            sig[j] = max(W[j] @ lam - 1.0, 0.0) + 1e-3 * (c @ lam) / (rho * W.shape[0])
    return lam, sig, found, is_warm


@jit
def _center(lam, sig, c, Mp, U, W, xx, rho, t, soft, steps, max_steps):
    """Newton's method on ``t f + phi`` from ``(lam, sig)``: damped steps ``1 / (1 +
    lambda)`` (``lambda^2`` the decrement; Nesterov and Nemirovski's step for a
    self-concordant function, which lowers it by at least ``lambda - log(1 + lambda)``),
    backtracked to stay inside and decrease it, and full steps once the squared decrement is
    below :data:`QUADRATIC`, until it is below :data:`CENTERED` (or stops halving:
    rounding's floor) or ``max_steps`` steps in all, or a decrement below ``-CENTERED`` (an
    indefinite Hessian: not centred). Returns the point, the steps, whether it is centred and
    the central path's slope ``df/dt`` there (:func:`_newton`)."""
    K, ns = lam.shape[0], (W.shape[0] if soft else 0)
    last = np.inf
    while steps < max_steps:
        step, dec, slope = _newton(lam, sig, c, Mp, U, W, xx, rho, t, soft)
        steps += 1
        if not dec >= -CENTERED:  # a Hessian that rounding left indefinite (or not finite)
            break
        if not dec > CENTERED or dec > 0.5 * last:  # centred, or at rounding's floor
            return lam, sig, steps, True, slope
        if dec < QUADRATIC:
            last = dec
            nl, nsig = lam + step[:K], (sig + step[K:] if soft else sig)
            if _inside(nl, nsig, Mp, U, W, xx, soft):
                lam, sig = nl, nsig
                continue
        a = 1.0 / (1.0 + np.sqrt(dec)) if dec >= QUADRATIC else 1.0
        for i in range(K):
            if step[i] < 0.0:
                a = min(a, -0.99 * lam[i] / step[i])
        for j in range(ns):
            if step[K + j] < 0.0:
                a = min(a, -0.99 * sig[j] / step[K + j])
        phi0 = _potential(lam, sig, c, Mp, U, W, xx, rho, t, soft)
        while a > 1e-12:
            nl, nsig = lam + a * step[:K], (sig + a * step[K:] if soft else sig)
            if _potential(nl, nsig, c, Mp, U, W, xx, rho, t, soft) <= phi0 - 0.01 * a * dec:
                lam, sig = nl, nsig
                break
            a *= 0.5
        if a <= 1e-12:
            break
    return lam, sig, steps, False, 0.0


@jit
def reduced_solve(x, c, M, U, W, rho, soft, warm, tol, max_steps, warm_t=0.0):
    """Solve the reduced problem (module docstring) at state ``x``: its answer is the central
    point ``lambda(t)`` at the fixed point ``t = 2 m / (tol f(lambda(t)))`` (``m`` the
    barrier's degree, ``f`` the cost; the duality gap bound ``m / t`` is then half of
    ``tol f``). On the central path ``0 <= -df/dt <= m / t^2``, so the map
    ``t -> 2 m / (tol f(t))`` contracts by ``tol / 2`` there: the fixed point is unique, a
    function of the data alone, and reached to :data:`FIXED_POINT` in a few centrings.
    (Stopping at the first centred point whose gap bound is below ``tol f`` instead made
    the answer depend on whether one or two centrings were needed, a decision rounding
    could turn: the answer moved by ``tol`` of the cost between two OpenBLAS kernels.)
    From a warm start it centres first at ``warm_t`` where given, else at
    ``t = 2 m / (tol f_0)`` (``f_0`` the start's cost); from a cold one it follows the
    barrier method's path from ``t = m / f_0``, each centring at ``t`` times
    :data:`T_FACTOR` or at the next estimate of the fixed point where that is less: the
    fixed point of the model ``f(t) = alpha + beta / t`` with the centre's ``f`` and slope
    ``df/dt`` (:func:`_newton`; on the central path the cost exceeds the dual objective by
    exactly ``m / t``, so the model is nearly exact at large ``t``), ``beta = -t^2 df/dt``,
    ``t = (2 m - tol beta) / (tol alpha)``, where it lies within ``tol |g(t) - t|`` of the
    plain map's ``g(t) = 2 m / (tol f)``, as the fixed point does (``|t^* - g(t)| <= (tol /
    2) |t^* - t|`` by the contraction), else ``g(t)``. From a warm start the first centring
    starts on the previous ``lambda``'s ray at its potential's minimum (:func:`_scaled`).
    With both, a median 14 Newton steps per solve on the tuned paper scenario (19 with the
    secant through two centres and the start at ``1.05 q``); the same fixed point.

    Parameters
    ----------
    x : ndarray, shape (n,)
        The state.
    c : ndarray, shape (K,)
        The entries' costs.
    M : ndarray, shape (K, V, n, n)
        Their ``M_r``.
    U, W : ndarray, shapes (K, nu), (K, nz)
        Their input and output bounds (module docstring).
    rho : float
        The soft outputs' penalty.
    soft : bool
        Soft output bounds.
    warm : ndarray
        The previous ``lambda`` (length ``K``; any other length: none).
    tol : float
        Relative duality-gap bound.
    max_steps : int
        The most Newton steps.
    warm_t : float
        Where ``> 0``, the first centring's ``t`` of a warm start (the caller's estimate of
        the fixed point; it changes the steps, not the answer).

    Returns
    -------
    lam, sig : ndarray
        The point (strictly feasible when ``found``).
    found : bool
        Whether the answer was reached: a strictly feasible start, every centring centred
        and the fixed point within ``max_steps`` Newton steps (else the caller has no
        answer: the last point, strictly feasible where a start was found, is not one).
    steps : int
        Newton steps taken.
    t : float
        The last centring's ``t`` (the fixed point where ``found``).
    """
    U, W = np.ascontiguousarray(U.T), np.ascontiguousarray(W.T)  # rows per bound
    xx = np.outer(x, x)
    lam, sig, found, is_warm = _start(x, c, M, U, W, rho, soft, warm, warm_t)
    if not found:
        return lam, sig, False, 0, 0.0
    K, V, n = c.shape[0], M.shape[1], x.shape[0]
    Mp = _packed(M)
    ns = W.shape[0] if soft else 0
    m = K + ns + U.shape[0] + W.shape[0] + V * n
    f = max(c @ lam + (rho * sig.sum() if soft else 0.0), 1e-300)
    t = (warm_t if warm_t > 0.0 else m / (0.5 * tol * f)) if is_warm else m / f
    steps = 0
    while steps < max_steps:
        lam, sig, steps, centred, slope = _center(lam, sig, c, Mp, U, W, xx, rho, t, soft,
                                                  steps, max_steps)
        if not centred:
            break
        f = max(c @ lam + (rho * sig.sum() if soft else 0.0), 1e-300)
        target = m / (0.5 * tol * f)
        if abs(target - t) <= FIXED_POINT * t:
            return lam, sig, True, steps, t
        # the fixed point of the model f = alpha + beta / t with f and df/dt of this centre
        beta = -slope * t * t
        alpha = f - beta / t
        model = (2.0 * m - tol * beta) / (tol * alpha) if alpha > 0.0 else 0.0
        if abs(model - target) <= tol * abs(target - t):  # where the fixed point lies
            target = model
        t = min(t * T_FACTOR, target)
    return lam, sig, False, steps, t


@jit
def combination(lam, c, M, X, Y, U, W, x, soft):
    """The per-sample check of a combination ``lam`` of library entries
    (:mod:`~orftpc_cosim.control.hybrid`), from the entries' data alone (not the solver's
    iterates): ``lam >= 0``, the input bounds ``U^T lam <= 1`` (and the output bounds
    ``W^T lam <= 1`` when hard), and each vertex's state LMI ``[1, x^T; x, S_r] >= 0``,
    ``S_r = sum_i lam_i M_{r,i}``, by its Schur complement: ``S_r`` positive definite (a
    Cholesky factor) and ``|L_r^-1 x|^2 <= 1``. With them, the gain
    ``F = (sum lam_i Y_i)(sum lam_i X_i)^-1``, the cost bound ``c^T lam`` and the output
    bounds ``W^T lam``.

    Parameters
    ----------
    lam : ndarray, shape (K,)
        The combination.
    c, M, U, W : ndarray
        As :func:`reduced_solve`.
    X, Y : ndarray, shapes (K, n, n), (K, nu, n)
        The entries' ``X`` and ``Y``.
    x : ndarray, shape (n,)
        The state.
    soft : bool
        Soft output bounds (not checked: the slack relaxes them).

    Returns
    -------
    ok : bool
        Whether every check holds.
    F : ndarray, shape (nu, n)
        The gain (zeros where not ``ok``).
    gamma : float
        ``c^T lam``.
    out : ndarray, shape (nz,)
        ``W^T lam``.
    """
    K, n = lam.shape[0], x.shape[0]
    F = np.zeros((Y.shape[1], n))
    out = W.T @ lam
    gamma = c @ lam
    if not np.all(lam >= 0.0) or np.any(U.T @ lam > 1.0) or (not soft and np.any(out > 1.0)):
        return False, F, gamma, out
    col = np.empty((n, 1))
    col[:, 0] = x
    for r in range(M.shape[1]):
        S = np.zeros((n, n))
        for i in range(K):
            S += lam[i] * M[i, r]
        L, pd = _cholesky(S)
        if not pd or np.sum(_lower_solve(L, col) ** 2) > 1.0:
            return False, F, gamma, out
    Xl, Yl = np.zeros((n, n)), np.zeros((Y.shape[1], n))
    for i in range(K):
        Xl += lam[i] * X[i]
        Yl += lam[i] * Y[i]
    if not np.all(np.isfinite(Xl)) or abs(np.linalg.det(Xl)) == 0.0:
        return False, F, gamma, out
    F = np.linalg.solve(Xl.T, Yl.T).T.copy()
    return True, F, gamma, out
