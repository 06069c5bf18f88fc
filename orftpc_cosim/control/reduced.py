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
``n(n+1)/2``. So each Newton step is solved by the Woodbury identity in ``O(K r^2)``,
``r = V n(n+1)/2 + nu + nz``, where a dense Hessian would cost ``O(K^3)``.

Any strictly feasible point is a certified answer (the module docstring of
:mod:`~orftpc_cosim.control.hybrid`): the solver only makes it a good one. It starts from the
best of a few directions (the previous ``lambda``, each library entry alone, their mean),
scaled into the interior; where none of them can be, it reports no point (the problem may
still have one: the hybrid MPC then solves the full problem, which is always safe).
"""

from __future__ import annotations

import numba
import numpy as np

#: Compiled once per machine and cached beside the sources (numba's cache is per file).
jit = numba.njit(cache=True, error_model="numpy", nogil=True)

_R2 = np.sqrt(2.0)
#: Below this squared Newton decrement ``-g^T step`` Newton's method is in its region of
#: quadratic convergence (the decrement ``< 0.32 < 1``: the full step stays inside the domain),
#: and takes full steps without a line search...
QUADRATIC = 1e-1
#: ... until this one: the centre at ``t`` to rounding, so that the answer is a function of
#: the data and not of the steps that reached it (whose number rounding may change).
CENTERED = 1e-20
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
def _stacked(lam: np.ndarray, M: np.ndarray, r: int, xx: np.ndarray) -> np.ndarray:
    """``S_r = sum_i lam_i M[i, r] - x x^T``."""
    n = xx.shape[0]
    S = -xx.copy()
    for i in range(lam.shape[0]):  # in place: no temporary per entry
        a = lam[i]
        if a != 0.0:
            for p in range(n):
                for q in range(n):
                    S[p, q] += a * M[i, r, p, q]
    return S


@jit
def _potential(lam, sig, c, M, U, W, xx, rho, t, soft) -> float:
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
    for r in range(M.shape[1]):
        L, ok = _cholesky(_stacked(lam, M, r, xx))
        if not ok:
            return np.inf
        for k in range(L.shape[0]):
            val -= 2.0 * np.log(L[k, k])
    return val


@jit
def _newton(lam, sig, c, M, U, W, xx, rho, t, soft):
    """The Newton step of ``t f + phi`` and the decrement ``-g^T step``."""
    K, nz, V, n = lam.shape[0], W.shape[0], M.shape[1], xx.shape[0]
    ns = nz if soft else 0
    N, tri = K + ns, n * (n + 1) // 2
    r = V * tri + U.shape[0] + nz
    g, D, Q = np.zeros(N), np.zeros(N), np.zeros((N, r))
    for i in range(K):
        g[i] = t * c[i] - 1.0 / lam[i]
        D[i] = 1.0 / (lam[i] * lam[i])
    for j in range(ns):
        g[K + j] = t * rho - 1.0 / sig[j]
        D[K + j] = 1.0 / (sig[j] * sig[j])
    col = 0
    for j in range(U.shape[0]):
        s = 1.0 - U[j] @ lam
        for i in range(K):
            g[i] += U[j, i] / s
            Q[i, col] = U[j, i] / s
        col += 1
    for j in range(nz):
        s = 1.0 - W[j] @ lam + (sig[j] if soft else 0.0)
        for i in range(K):
            g[i] += W[j, i] / s
            Q[i, col] = W[j, i] / s
        if soft:
            g[K + j] -= 1.0 / s
            Q[K + j, col] = -1.0 / s
        col += 1
    for v in range(V):
        L, _ = _cholesky(_stacked(lam, M, v, xx))
        Li = _lower_solve(L, np.eye(n))
        T = np.empty((n, n))
        for i in range(K):
            Mi = M[i, v]
            for p in range(n):  # T = L^-1 M_i
                for q in range(n):
                    acc = 0.0
                    for k in range(p + 1):
                        acc += Li[p, k] * Mi[k, q]
                    T[p, q] = acc
            k = col
            for p in range(n):  # B = T L^-T, its upper triangle (symmetric)
                for q in range(p, n):
                    acc = 0.0
                    for j in range(q + 1):
                        acc += T[p, j] * Li[q, j]
                    if q == p:
                        g[i] -= acc
                        Q[i, k] = acc
                    else:
                        Q[i, k] = _R2 * acc
                    k += 1
        col += tri
    # (D + Q Q^T)^-1 g = D^-1 g - D^-1 Q (I + Q^T D^-1 Q)^-1 Q^T D^-1 g
    y = g / D
    Z = Q / D.reshape(-1, 1)
    C = np.eye(r) + Q.T @ Z  # positive definite: its Cholesky factor solves it
    Lc, _ = _cholesky(C)
    rhs = np.empty((r, 1))
    rhs[:, 0] = Q.T @ y
    v = _lower_solve(Lc, rhs)[:, 0]
    w = np.empty(r)
    for i in range(r - 1, -1, -1):  # L^T w = v
        acc = v[i]
        for k in range(i + 1, r):
            acc -= Lc[k, i] * w[k]
        w[i] = acc / Lc[i, i]
    step = -(y - Z @ w)
    return step, -(g @ step)


@jit
def _bound_rows(d, U, W, soft) -> float:
    """The largest bound row at ``d`` (the input rows; the output rows too when hard)."""
    h = 0.0
    for j in range(U.shape[0]):
        h = max(h, U[j] @ d)
    if not soft:
        for j in range(W.shape[0]):
            h = max(h, W[j] @ d)
    return h


@jit
def _containment(d, M, x) -> float:
    """``max_r x^T M_r(d)^-1 x`` (``inf`` where an ``M_r(d)`` is not positive definite)."""
    q = 0.0
    for r in range(M.shape[1]):
        S = np.zeros((x.shape[0], x.shape[0]))
        for i in range(d.shape[0]):
            S += d[i] * M[i, r]
        L, ok = _cholesky(S)
        if not ok:
            return np.inf
        col = np.empty((x.shape[0], 1))
        col[:, 0] = x
        z = _lower_solve(L, col)
        q = max(q, float(np.sum(z * z)))
    return q


@jit
def _scaled(d, x, M, U, W, soft, warm):
    """``alpha d`` strictly feasible, ``alpha`` in ``(q, 1 / h)`` (``q`` the containment of
    ``d``, ``h`` its largest bound row): the geometric mean ``sqrt(q / h)``, or for a warm
    start the least of it and ``1.05 q`` (the previous point rescaled to the new state, just
    inside its state LMI, where the optimum's lies); and ``q h`` (``>= 1``: no ``alpha``)."""
    q, h = _containment(d, M, x), _bound_rows(d, U, W, soft)
    if not q * h < 1.0:
        return d, q * h
    lo, hi = q, 1.0 / max(h, 1e-300)
    a = np.sqrt(lo * hi)
    if warm:
        a = min(1.05 * lo, a)
    return a * d, q * h


@jit
def _start(x, c, M, U, W, rho, soft, warm):
    """A strictly feasible ``(lam, sig)``, whether one was found and whether it is the warm
    start: the previous ``lambda`` (or blended with the mean) where :func:`_scaled` makes it
    feasible, else of the directions ``d`` (each entry alone, their mean) the one with the
    least ``q h``; ``sigma`` just above the least slack."""
    K = M.shape[0]
    sig = np.ones(W.shape[0])
    lam, found, is_warm = np.ones(K) / K, False, False
    if warm.shape[0] == K and np.all(warm >= 0.0) and warm.sum() > 0.0:
        d = np.maximum(warm / warm.sum(), 1e-9)
        for mix in (0.0, 0.1, 0.5):  # the previous point, then blended with the mean
            lam, qh = _scaled((1.0 - mix) * d + mix / K, x, M, U, W, soft, True)
            if qh < 1.0:
                found = is_warm = True
                break
    if not found:  # weights ~ 1 / c first: where t c_i lambda_i ~ 1, as on the central path
        inv = 1.0 / np.maximum(c, 1e-300)
        lam, qh = _scaled(inv / inv.sum(), x, M, U, W, soft, False)
        found = qh < 1.0
    if not found:
        best = np.inf
        for cand in range(K + 1):
            d = np.full(K, 1e-3 / K)  # strictly inside lambda > 0
            if cand < K:
                d[cand] += 1.0
            else:
                d[:] += 1.0 / K
            a, qh = _scaled(d, x, M, U, W, soft, False)
            if qh < best:
                best, lam = qh, a
        found = best < 1.0
    if soft:  # just above the least slack, adding 1e-3 of the cost's rho sigma
        for j in range(W.shape[0]):
            sig[j] = max(W[j] @ lam - 1.0, 0.0) + 1e-3 * (c @ lam) / (rho * W.shape[0])
    return lam, sig, found, is_warm


@jit
def _center(lam, sig, c, M, U, W, xx, rho, t, soft, steps, max_steps):
    """Newton's method on ``t f + phi`` from ``(lam, sig)``: damped steps ``1 / (1 +
    lambda)`` (``lambda^2`` the decrement; Nesterov and Nemirovski's step for a
    self-concordant function, which lowers it by at least ``lambda - log(1 + lambda)``),
    backtracked to stay inside and decrease it, and full steps once the squared decrement is
    below :data:`QUADRATIC`, until it is below :data:`CENTERED` (or stops halving:
    rounding's floor) or ``max_steps`` steps in all. Returns the point, the steps and
    whether it is centred."""
    K, ns = lam.shape[0], (W.shape[0] if soft else 0)
    last = np.inf
    while steps < max_steps:
        step, dec = _newton(lam, sig, c, M, U, W, xx, rho, t, soft)
        steps += 1
        if not dec > CENTERED or dec > 0.5 * last:  # centred, or at rounding's floor
            return lam, sig, steps, True
        if dec < QUADRATIC:
            last = dec
            nl, nsig = lam + step[:K], (sig + step[K:] if soft else sig)
            if np.isfinite(_potential(nl, nsig, c, M, U, W, xx, rho, t, soft)):
                lam, sig = nl, nsig
                continue
        a = 1.0 / (1.0 + np.sqrt(dec)) if dec >= QUADRATIC else 1.0
        for i in range(K):
            if step[i] < 0.0:
                a = min(a, -0.99 * lam[i] / step[i])
        for j in range(ns):
            if step[K + j] < 0.0:
                a = min(a, -0.99 * sig[j] / step[K + j])
        phi0 = _potential(lam, sig, c, M, U, W, xx, rho, t, soft)
        while a > 1e-12:
            nl, nsig = lam + a * step[:K], (sig + a * step[K:] if soft else sig)
            if _potential(nl, nsig, c, M, U, W, xx, rho, t, soft) <= phi0 - 0.01 * a * dec:
                lam, sig = nl, nsig
                break
            a *= 0.5
        if a <= 1e-12:
            break
    return lam, sig, steps, False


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
    :data:`T_FACTOR` or at the next estimate of the fixed point where that is less: after
    one centred point ``g(t) = 2 m / (tol f)``; after two, ``(t_0, f_0)`` and ``(t_1, f_1)``,
    the secant step of the model ``f(t) = alpha + beta / t`` through them (on the central
    path the cost exceeds the dual objective by exactly ``m / t``, so the model is nearly
    exact at large ``t``), ``t = (2 m - tol beta) / (tol alpha)``, where it lies within
    ``tol |g(t) - t|`` of ``g(t)``, as the fixed point does (``|t^* - g(t)| <= (tol / 2)
    |t^* - t|`` by the contraction), else ``g(t)``: one centring fewer in most solves
    (median 23 -> 19 Newton steps on the tuned paper scenario), the same fixed point.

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
    lam, sig, found, is_warm = _start(x, c, M, U, W, rho, soft, warm)
    if not found:
        return lam, sig, False, 0, 0.0
    K, V, n = c.shape[0], M.shape[1], x.shape[0]
    ns = W.shape[0] if soft else 0
    m = K + ns + U.shape[0] + W.shape[0] + V * n
    f = max(c @ lam + (rho * sig.sum() if soft else 0.0), 1e-300)
    t = (warm_t if warm_t > 0.0 else m / (0.5 * tol * f)) if is_warm else m / f
    steps, t_last, f_last = 0, 0.0, 0.0
    while steps < max_steps:
        lam, sig, steps, centred = _center(lam, sig, c, M, U, W, xx, rho, t, soft, steps,
                                           max_steps)
        if not centred:
            break
        f = max(c @ lam + (rho * sig.sum() if soft else 0.0), 1e-300)
        target = m / (0.5 * tol * f)
        if abs(target - t) <= FIXED_POINT * t:
            return lam, sig, True, steps, t
        if t_last > 0.0 and t != t_last:  # the secant step of f = alpha + beta / t
            beta = (f_last - f) / (1.0 / t_last - 1.0 / t)
            alpha = f - beta / t
            secant = (2.0 * m - tol * beta) / (tol * alpha) if alpha > 0.0 else 0.0
            if abs(secant - target) <= tol * abs(target - t):  # where the fixed point lies
                target = secant
        t_last, f_last = t, f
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
