r"""Hybrid online robust MPC (method.md 5.4): every sample a reduced problem over a library of
certified solutions, the full online problem (:mod:`~orftpc_cosim.control.online`) only every
``period`` samples, where the reduced one has no point or where its cost bound grew.

Why a combination of certified solutions is certified. A library entry is a certified
solution of the online LMIs (:mod:`~orftpc_cosim.control.lmi`) written for the state itself
rather than the unit state: ``(gamma_i, X_i, Y_i, M_{r,i}, Zhat_i, Z_{o,i}) = s^2 (...)~`` of
the scaled problem solved at a state of norm ``s`` (``Zhat`` unchanged: it is already the
unscaled input bound matrix). Without a disturbance row, the input LMI
``[Zhat, Y; Y^T, XX - M_r] >= 0``, the cost LMI and the output LMI are linear and homogeneous
in these matrices, so every combination with ``lambda_i >= 0`` satisfies them: a sum of
positive semidefinite matrices is one. They hold *by construction*; no sample checks them.
What is left depends on the state or is a bound: the input bound
``diag(sum lambda_i Zhat_i) <= 1`` and the output bound ``diag(sum lambda_i Z_{o,i}) <= 1``
(``1 + sigma`` soft), linear in ``lambda``, and the state's LMI
``[1, x^T; x, sum lambda_i M_{r,i}] >= 0`` per vertex. The reduced problem
(:mod:`~orftpc_cosim.control.reduced`) minimizes ``sum lambda_i gamma_i`` (plus the soft
outputs' penalty) over them, and every sample checks these small ones again from the entries'
data, not the solver's iterates (:func:`~orftpc_cosim.control.reduced.combination`): the bound
rows at ``lambda`` and each vertex's ``(n+1) x (n+1)`` state LMI, by its Schur complement
(``S_r = sum lambda_i M_{r,i}`` positive definite and ``x^T S_r^-1 x <= 1``), the state's
LMI of :mod:`~orftpc_cosim.control.lmi` written unscaled. The gain is the combination's,
``F = (sum lambda_i Y_i)(sum lambda_i X_i)^-1``, with the cost bound ``sum lambda_i gamma_i``.
Wan & Kothare's offline table (:mod:`~orftpc_cosim.control.offline`) is the special case
``lambda = e_i`` (scaled).

The library starts with the solutions at the offline design's states and grows with every
full solve's certified solution, up to ``size`` entries (then the entry unused for longest
leaves). A full solve runs at least every ``period`` samples, where the reduced problem has
no strictly feasible point, and where its penalized cost per ``|x|^2`` (``(gamma + rho sum
sigma) / |x|^2``, which does not shrink with the state as ``gamma`` does) exceeds ``ratio``
times the last full solve's (there the library lacks the state's direction), and where
the reduced solution relaxes an output limit (soft outputs: the full problem's least
penalized relaxation is worth its time). Its gain is then the full solve's, and the next
reduced solve starts from it alone.

Ahead (``ahead=True``): the full solves leave the sample. After sample ``k``'s gain, a
worker thread plans for sample ``k + 2`` (:data:`LEAD`), at the state extrapolated from the
last three by a parabola (:func:`extrapolated`): on its own copy of the library, as it will
stand at that sample, it solves the reduced problem there, decides as above whether a full
solve is due, runs it, and centres the reduced problem there again with the new entry.
Sample ``k + 2`` then waits for that plan (not for the one in progress for ``k + 3``),
adopts its entry and its centred combination as its warm start, and takes its gain from
its own reduced solve (in full only where that has no point: it waits for the worker, and
that solution gives the gain without joining the library). So a full solve has two sample
periods, less the samples' own time, on a second core. What the worker computes depends on
the states alone, never on when it ran (it reads the samples' data as it was when its job
was handed over), so a run ahead is the same to the last bit whether the worker kept pace
or the sample waited for it (tested).
"""

from __future__ import annotations

import copy
import time
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import NamedTuple

import numpy as np

from orftpc_cosim.control.reduced import combination, reduced_solve
from orftpc_cosim.control.solution import STATUS_CODES, Candidate, MPCSolution
from orftpc_cosim.errors import InfeasibleLMIError, SettingError

#: The reduced solver's most Newton steps per sample (its answer, the centred fixed point of
#: :func:`~orftpc_cosim.control.reduced.reduced_solve`, takes a median 14 and a 90th
#: percentile 40 on the tuned paper scenario; one that runs out has none, and the full
#: problem is solved instead).
MAX_STEPS = 300
#: Ahead, the samples from a state to the sample its plan is for (module docstring): the
#: worker's time for a full solve is this many sample periods, less the samples' own time.
LEAD = 2


def extrapolated(states: Sequence[np.ndarray], lead: int) -> np.ndarray:
    r"""The state ``lead`` samples after ``states[0]``, extrapolated from the last three
    states (the last first) by the parabola through them (a second-order hold; fewer states,
    the line through two or the state itself): Lagrange's weights at ``k + L``,

    .. math:: x_{k+L} \approx \tfrac{(L+1)(L+2)}{2} x_k - L(L+2)\, x_{k-1}
              + \tfrac{L(L+1)}{2} x_{k-2}.

    On the tuned paper scenario two samples ahead, the parabola keeps the body-acceleration
    RMS within 1.5% of the online MPC's where the line gives +2.6% (the line one sample
    ahead: +1.8%).

    Parameters
    ----------
    states : sequence of ndarray
        The last states, the last first (the first three are used).
    lead : int
        The samples ahead, ``L``.
    """
    if len(states) >= 3:
        a, b, c = (lead + 1) * (lead + 2) / 2, -lead * (lead + 2), lead * (lead + 1) / 2
        return a * states[0] + b * states[1] + c * states[2]
    if len(states) == 2:
        return states[0] + lead * (states[0] - states[1])
    return states[0]


class Library:
    """Certified solutions, unscaled (module docstring), with room for ``size``.

    Parameters
    ----------
    size : int
        The most entries.
    nx, nu, nz, vertices : int
        Dimensions: state, input, constrained outputs, Lyapunov matrices.
    """

    def __init__(self, size: int, nx: int, nu: int, nz: int, vertices: int):
        self.size, self.count = size, 0
        self.gamma = np.zeros(size)
        self.M = np.zeros((size, vertices, nx, nx))
        self.X = np.zeros((size, nx, nx))
        self.Y = np.zeros((size, nu, nx))
        self.U = np.zeros((size, nu))
        self.W = np.zeros((size, nz))
        self.used = np.zeros(size)

    def add(self, c: Candidate, s: float, now: float) -> int:
        """Add the certified candidate ``c`` of the problem scaled at state norm ``s``
        (replacing the entry unused for longest when full); its index.

        Parameters
        ----------
        c : Candidate
            A candidate that passed the certificate.
        s : float
            Its state's norm.
        now : float
            The time stamp of its use (the sample).
        """
        i = self.count if self.count < self.size else int(np.argmin(self.used))
        s2 = s * s
        self.put(i, (c.gamma * s2, np.array(c.M) * s2, c.X * s2, c.Y * s2,
                     np.diag(np.atleast_2d(c.Z)),
                     np.diag(c.Zo) * s2 if self.W.shape[1] else np.zeros(0)), now)
        return i

    def put(self, i: int, entry: tuple, now: float) -> None:
        """Write an entry at an index (the count grows to include it).

        Parameters
        ----------
        i : int
            The index, at most the count.
        entry : tuple
            As :meth:`entry` gives it.
        now : float
            The time stamp of its use (the sample).
        """
        self.gamma[i], self.M[i], self.X[i], self.Y[i], self.U[i], self.W[i] = entry
        self.used[i] = now
        self.count = max(self.count, i + 1)

    def entry(self, i: int) -> tuple:
        """An entry, copied: ``(gamma, M, X, Y, U, W)``.

        Parameters
        ----------
        i : int
            Its index.
        """
        return tuple(np.copy(a[i]) for a in (self.gamma, self.M, self.X, self.Y, self.U,
                                              self.W))


class Plan(NamedTuple):
    """What the worker decided for a sample ahead (module docstring): why a full solve ran
    (``""``: none), the index its entry took (``-1``: none joined) and the entry, and the
    reduced problem's centred combination there with its ``t`` and ``|x|^2``."""

    due: str
    index: int
    entry: tuple
    lam: np.ndarray
    t: float
    t_norm: float


class HybridMPC:
    r"""The hybrid MPC (module docstring) around a full online MPC.

    Parameters
    ----------
    full : RobustMPC
        The full online MPC (its solver, its soft or hard outputs; no disturbance row).
    states : array_like, shape (N, nx)
        The states whose full solutions start the library (normalized coordinates), e.g. the
        offline design's :func:`~orftpc_cosim.control.offline.geometric_states`.
    period : int
        A full solve at least every ``period`` samples.
    ratio : float
        A full solve where the reduced problem's penalized cost per ``|x|^2`` exceeds
        ``ratio`` times the last full solve's (module docstring).
    size : int
        The library's most entries.
    tol : float
        The reduced solver's relative duality gap (its answer's gap bound is half of it,
        :func:`~orftpc_cosim.control.reduced.reduced_solve`).
    iterations : int
        With the full MPC's ``solver="ipm"``: a full solve asked for by the period, the ratio
        or a relaxation runs ``iterations`` interior-point steps per sample, beside the
        reduced solve that gives the sample's gain, and its solution joins the library when
        it ends (stopped on the central path: the same solution however the steps are
        divided); ``0``, or another solver: within the sample that asks. A sample without
        a reduced point always solves in full at once.
    ahead : bool
        Decide and run the full solves :data:`LEAD` samples ahead on a worker thread, at
        the extrapolated state (module docstring); not with ``iterations``.

    Raises
    ------
    SettingError
        For a disturbance row, ``period < 1``, ``ratio < 1``, ``size`` below the number of
        states, ``tol`` outside ``(0, 1)``, ``iterations < 0``, ``ahead`` with
        ``iterations``.
    InfeasibleLMIError
        When no state gives a certified solution.
    """

    def __init__(self, full, states: Sequence, period: int = 100, ratio: float = 1.1,
                 size: int = 48, tol: float = 1e-2, iterations: int = 0, ahead: bool = False):
        states = np.atleast_2d(np.asarray(states, float))
        if full.p.mu_d is not None:
            raise SettingError("hybrid MPC: a disturbance row is not homogeneous in the "
                               "LMIs' matrices, so combinations of solutions are not "
                               "certified; expected disturbance_weight absent")
        if int(period) != period or period < 1:
            raise SettingError(f"hybrid period = {period!r}; expected an integer >= 1")
        if not ratio >= 1:
            raise SettingError(f"hybrid ratio = {ratio!r}; expected a number >= 1")
        if int(size) != size or size < len(states):
            raise SettingError(f"hybrid size = {size!r}; expected an integer >= the "
                               f"{len(states)} design states")
        if not 0 < tol < 1:
            raise SettingError(f"hybrid tol = {tol!r}; expected a number in (0, 1)")
        if int(iterations) != iterations or iterations < 0:
            raise SettingError(f"hybrid iterations = {iterations!r}; expected an integer >= 0")
        if ahead and iterations:
            raise SettingError(f"hybrid ahead with iterations = {iterations!r}; expected "
                               "iterations = 0 (the full solves run ahead, or in parts)")
        #: Interior-point steps per sample of a full solve in progress (0, or a full MPC
        #: without the compiled ipm: each full solve within the sample that asks for it).
        self.iterations = int(iterations) if full.fast and full.solver == "ipm" else 0
        #: The full solve in progress: its state, norm and the ipm's job (or ``None``).
        self.job: tuple | None = None
        self.full, self.period, self.ratio, self.tol = full, int(period), float(ratio), tol
        p = full.p
        self.nx, self.umax, self.min_norm = p.nx, p.umax, full.min_norm
        self.soft = bool(p.nz and p.soft)
        self.rho = p.slack_weight
        self.library = Library(int(size), p.nx, p.nu, p.nz, 1 if p.common else len(p.A))
        for x in states:  # the full online solve: any certified solution will do
            if full.solve(x).certified:
                self.library.add(*full.candidate, 0.0)
        if not self.library.count:
            raise InfeasibleLMIError("hybrid MPC: no design state has a certified solution")
        full.counts, full.paths = dict.fromkeys(full.counts, 0), dict.fromkeys(full.paths, 0)
        #: The combination (``lambda``) of the last reduced solve, its next warm start.
        self.lam = np.zeros(0)
        #: The last reduced answer's ``t`` and ``|x|^2``: the next warm start's ``t``, scaled
        #: by ``|x|^-2`` (the problem is homogeneous of degree two in ``x``).
        self.t, self.t_norm = 0.0, 1.0
        # compiled now (or loaded), not in a sample: the reduced solve and the per-sample
        # checks (which its answer at the outermost design state may not reach)
        self._reduce(states[0], np.zeros(0))
        self._certified(states[0], np.eye(self.library.count)[0])
        self.F = np.zeros((p.nu, p.nx))
        self.gamma, self.full_cost = float("nan"), float("inf")
        self.counts = dict.fromkeys(STATUS_CODES, 0)
        self.paths = {"reduced": 0, **full.paths}
        self.clipped, self.sample, self.last_full = 0, 0, -self.period
        #: Why each full solve ran (or, in parts, started): its period, no certified reduced
        #: point, the ratio, a relaxed output limit (ahead: counted at the sample it ran
        #: for).
        self.triggers = {"period": 0, "infeasible": 0, "ratio": 0, "relaxed": 0}
        self.ahead = False
        #: The worker looking ahead (started at the first sample); the plans for the
        #: samples ahead, in order, as ``(sample, Future or Plan or None)``; the last
        #: samples' states, the last first (three at most).
        self._worker: ThreadPoolExecutor | None = None
        self._plans: list[tuple[int, Future | Plan | None]] = []
        self._previous: list[np.ndarray] = []
        #: Ahead: the worker's own copy (its library as it will stand at the sample it
        #: plans for, its warm starts, its last full solve), sharing the full MPC.
        self._shadow: HybridMPC | None = None
        if ahead:
            shadow = copy.copy(self)
            shadow.library = copy.deepcopy(self.library)
            shadow._plans = []
            self._shadow, self.ahead = shadow, True

    def __getstate__(self) -> dict:
        """A copy without the worker thread (a copy starts its own), after its jobs."""
        self.wait()
        return {**self.__dict__, "_worker": None}

    def wait(self) -> None:
        """Wait for the worker's jobs, if any (an error raised here); their plans are kept
        for the samples they are for."""
        self._plans = [(k, plan.result() if isinstance(plan, Future) else plan)
                       for k, plan in self._plans]

    def _adopt_plans(self) -> None:
        """Wait for the plans up to this sample and adopt them in order: the trigger counted,
        the entry put where the worker put it, its combination the next warm start."""
        while self._plans and self._plans[0][0] <= self.sample:
            _, plan = self._plans.pop(0)
            if isinstance(plan, Future):
                plan = plan.result()
            if plan is None:
                continue
            self.triggers[plan.due] += 1
            if plan.index >= 0:
                self.library.put(plan.index, plan.entry, self.sample)
                self.lam, self.t, self.t_norm = plan.lam, plan.t, plan.t_norm

    def _due(self, got: tuple | None, sample: int) -> str:
        """Why a full solve is due at ``sample`` where the reduced solve gave ``got`` (as
        :meth:`_certified`): ``""`` where none is."""
        return ("infeasible" if got is None
                else "period" if sample - self.last_full >= self.period
                else "ratio" if got[3] > self.ratio * self.full_cost
                else "relaxed" if got[2] > 0 else "")

    def _plan(self, x: np.ndarray, sample: int, used: np.ndarray) -> Plan | None:
        """The worker's job for ``sample`` at its extrapolated state ``x`` (module
        docstring), on :attr:`_shadow`, with the library's use stamps ``used`` as they were
        when the job was handed over: the reduced solve, the full solve where one is due
        (as :meth:`_full`) and the reduced solve again with its entry; ``None`` where
        ``x`` is below the MPC's least norm or no full solve is due."""
        sh = self._shadow
        np.maximum(sh.library.used, used, out=sh.library.used)
        if np.linalg.norm(x) < self.min_norm:
            return None
        k = sh.library.count
        lam, got, _ = sh._reduce(x, sh.lam if sh.lam.shape[0] == k else np.zeros(0))
        if got is not None:
            sh.lam = lam
        due = sh._due(got, sample)
        if not due:
            return None
        _, new, i = sh._full(x, sample)
        if new is None:
            return Plan(due, -1, (), sh.lam, sh.t, sh.t_norm)
        lam, got, _ = sh._reduce(x, sh.lam)
        if got is not None:
            sh.lam = lam
        return Plan(due, i, sh.library.entry(i), sh.lam, sh.t, sh.t_norm)

    def _certified(self, x: np.ndarray, lam: np.ndarray) -> tuple | None:
        """Where the per-sample checks of ``lam`` hold
        (:func:`~orftpc_cosim.control.reduced.combination`): the gain, the cost bound, the
        output excess [output units] and the penalized cost per ``|x|^2`` (``gamma +
        rho sum sigma``, ``sigma_j = (W^T lam - 1)_j^+``, what the ratio compares); else
        ``None``."""
        lib, k = self.library, self.library.count
        ok, Fn, gamma, out = combination(lam, lib.gamma[:k], lib.M[:k], lib.X[:k], lib.Y[:k],
                                         lib.U[:k], lib.W[:k], x, self.soft)
        if not ok:
            return None
        over = np.maximum(out - 1.0, 0.0)
        excess = float(np.max((np.sqrt(1.0 + over) - 1.0) * self.full.p.zmax)) \
            if out.size else 0.0
        return Fn, gamma, excess, (gamma + self.rho * over.sum()) / (x @ x)

    def _reduce(self, x: np.ndarray, warm: np.ndarray) -> tuple:
        """The reduced solve at ``x`` from ``warm``: its point, certified (as
        :meth:`_certified`) or ``None``, and its Newton steps."""
        lib, k = self.library, self.library.count
        wt = self.t * self.t_norm / (x @ x) if warm.shape[0] == k and self.t > 0 else 0.0
        lam, _, found, steps, t = reduced_solve(x, lib.gamma[:k], lib.M[:k], lib.U[:k],
                                                lib.W[:k], self.rho, self.soft, warm, self.tol,
                                                MAX_STEPS, wt)
        if found:
            self.t, self.t_norm = t, x @ x
        return lam, self._certified(x, lam) if found else None, steps

    def _full(self, x: np.ndarray, sample: int) -> tuple:
        """The full online solve at ``x`` for ``sample``; where certified its solution joins
        the library and the next reduced solve starts from it, blended with a tenth of the
        last combination (alone, every other weight at the start's floor, that start lies
        far from the central path: 119 Newton steps at the 90th percentile against 45; the
        answer is the same, :func:`~orftpc_cosim.control.reduced.reduced_solve`). The
        solution, its gain as :meth:`_certified` (or ``None``) and its entry's index (or
        ``-1``)."""
        sol = self.full.solve(x)
        self.last_full = sample
        got, i = None, -1
        if sol.certified:
            k, before = self.library.count, self.lam
            i = self._adopt(*self.full.candidate, sample)
            self.lam = np.eye(self.library.count)[i]
            if before.shape[0] == k:
                rest = self._carried(before, k, i)
                if rest.sum() > 0:
                    self.lam = 0.9 * self.lam + 0.1 * rest / rest.sum()
            got = self._gain(sol)
        return sol, got, i

    def _gain(self, sol: MPCSolution) -> tuple:
        """A certified full solution's normalized gain, cost bound and output excess."""
        return np.linalg.solve(np.diag(self.umax), sol.F), sol.gamma, sol.slack

    def _carried(self, lam: np.ndarray, k: int, i: int) -> np.ndarray:
        """``lam`` (over the ``k`` entries before an addition) on the library after it, the
        added entry ``i`` at weight 0 (where it replaced one, that one's weight is gone)."""
        out = np.zeros(self.library.count)
        out[:k] = lam
        out[i] = 0.0
        return out

    def _adopt(self, c: Candidate, s: float, sample: int) -> int:
        """Add a full solve's certified candidate to the library at ``sample``; its index."""
        i = self.library.add(c, s, sample)
        sigma = 0.0 if c.sigma is None else float(np.maximum(c.sigma, 0.0).sum())
        self.full_cost = c.gamma + self.rho * sigma  # per |x|^2: the scaled problem's
        return i

    def _begin(self, x: np.ndarray, warm: bool = True) -> None:
        """Start the full solve at ``x`` in parts (warm-started where the ipm can)."""
        ipm = self.full.solvers["ipm"]
        self.last_full = self.sample
        self.job = (x, ipm.begin(self.full.parameters(x), warm=warm and ipm.can_warm))

    def _advance(self) -> tuple[int, float]:
        """:attr:`iterations` more steps of the full solve in progress; where it ends, its
        certified solution joins the library (the warm start's failure starts it cold, the
        cold one's ends it). Its steps and time."""
        t0 = time.perf_counter()
        x, job = self.job
        before = job[0].iterations
        c, job = self.full.solvers["ipm"].advance(job, self.iterations)
        steps = job[0].iterations - before
        self.job = (x, job)
        if c is None:
            return steps, time.perf_counter() - t0
        self.job = None
        sc = float(np.linalg.norm(x))
        if self.full.certified_gain(c, x / sc, sc) is not None:
            k = self.library.count
            i = self._adopt(c, sc, self.sample)
            if self.lam.shape[0] == k:  # the warm start keeps its weights, the new one's 0
                self.lam = self._carried(self.lam, k, i)
        elif job[1]:
            self._begin(x, warm=False)
        return steps, time.perf_counter() - t0

    def solve(self, x) -> MPCSolution:
        """The control at state ``x`` (as :meth:`RobustMPC.solve
        <orftpc_cosim.control.online.RobustMPC.solve>`; path ``"reduced"`` where the
        reduced problem gave the gain, else the full solve's; ``iterations`` the reduced
        solver's Newton steps plus the full solve's iterations; :attr:`triggers` counts why
        each full solve ran).

        Parameters
        ----------
        x : array_like
            State (normalized).
        """
        t0 = time.perf_counter()
        # contiguous: a strided state would compile another specialization in the sample
        x = np.ascontiguousarray(x, dtype=float).reshape(self.nx)
        status, certified, excess, path, iters, solver_time = "skipped", False, 0.0, "", 0, 0.0
        self.sample += 1
        self._adopt_plans()
        if np.linalg.norm(x) >= self.min_norm:
            lib, k = self.library, self.library.count
            lam, got, iters = self._reduce(x, self.lam if self.lam.shape[0] == k
                                           else np.zeros(0))
            if got is not None:
                self.lam = lam
                lib.used[:k][lam > 1e-6 * lam.max()] = self.sample
                status, path, excess = "optimal", "reduced", got[2]
            if self.ahead:  # the worker decided for this sample, but where it has no point
                due = "" if got is not None else "infeasible"
            else:
                due = self._due(got, self.sample)
            sliced = self.iterations and due != "infeasible"
            if due and not (sliced and self.job is not None):
                self.triggers[due] += 1
                if sliced:
                    self._begin(x)
                else:
                    if self.ahead:  # the worker's full MPC free; this gain only, no entry
                        self.wait()
                        sol = self.full.solve(x)
                        new = self._gain(sol) if sol.certified else None
                    else:
                        sol, new, _ = self._full(x, self.sample)
                    iters, solver_time = iters + sol.iterations, sol.solver_time
                    if new is not None:
                        got, status, path, excess = new, sol.status, sol.path, sol.slack
                    elif got is None:
                        status = sol.status
            if self.job is not None and (sliced or not due):
                steps, spent = self._advance()
                iters, solver_time = iters + steps, solver_time + spent
            if got is not None:
                certified = True
                self.F = np.diag(self.umax) @ got[0]
                self.gamma = got[1]
        self.counts[status] += 1
        if path:
            self.paths[path] += 1
        raw = self.F @ x
        u = np.clip(raw, -self.umax, self.umax)
        clipped = bool(np.any(u != raw))
        self.clipped += clipped
        if self.ahead:
            self._previous = [x.copy(), *self._previous[:2]]  # not the caller's array
            ahead = extrapolated(self._previous, LEAD)
            if self._worker is None:
                self._worker = ThreadPoolExecutor(1, thread_name_prefix="hybrid-ahead")
            self._plans.append((self.sample + LEAD, self._worker.submit(
                self._plan, ahead, self.sample + LEAD, self.library.used.copy())))
        return MPCSolution(u=u, F=self.F.copy(), gamma=self.gamma, status=status,
                           solve_time=time.perf_counter() - t0, solver_time=solver_time,
                           iterations=iters, certified=certified, slack=excess, path=path,
                           clipped=clipped)
