r"""LMI synthesis of observer gains (method.md 5.1) with cvxpy and Clarabel, and the design of
each observer's gains from its weights (:func:`design_observer`).

Discrete bounded-real lemma with a common slack ``G``, for the error system

.. math::

    e(k+1) = (A_r - L_r C) e(k) + (B_r - L_r D_v) v(k), \qquad z = C_z e,

(``D_v`` carries sensor noise into the innovation; zero when absent). Find ``P_r > 0``, ``G``,
``H_r``, ``gamma`` minimizing ``gamma`` subject to, for every vertex pair ``(r, j)``:

.. math::

    \begin{bmatrix}
    P_j - G - G^T & G A_r - H_r C & G B_r - H_r D_v & 0 \\
    * & -\lambda^2 P_r & 0 & C_z^T \\
    * & * & -\gamma I & 0 \\
    * & * & * & -\gamma I
    \end{bmatrix} \prec 0.

This is method.md 5.1's form (``-mu I`` and ``-I`` on the diagonal, ``mu = gamma^2``) with
``(P, G, H)`` divided by ``gamma`` and the congruence ``diag(I, I, I, gamma I)``: the same
set of gains, but linear in ``gamma``, whose variables are about ``gamma`` times smaller
(the descriptor observer's ``mu`` is 2.4e5 and its ``P`` 3e4 in method.md's form, against
constant blocks of size 1 and a margin of 1e-5: Clarabel ended "inaccurate" there).

and ``L_r = G^{-1} H_r``; the common ``G`` makes ``L(rho) = G^{-1} sum_r rho_r H_r`` exactly
the gain certified. ``lambda < 1`` bounds the decay rate (``lambda = 1``: none).

The least ``gamma`` has a flat optimum: its minimizers ``(P_r, G, H_r)`` form a face, and the
gains of the point a solver returns moved by up to 15% per entry with the CPU. The design is
made well-posed by :func:`~orftpc_cosim.sdp.solve_well_posed`: the point of the central path
whose gap is ``delta = OBSERVER_DELTA = 1e-2`` of its ``gamma`` is selected,

.. math::

    \min \; \frac{\gamma}{\tau} - \sum_r \log\det(P_r - \epsilon I)
    - \sum_{r,j} \log\det(-\epsilon I - \mathcal{M}_{rj}), \qquad \nu\tau = \delta\gamma,

unique (the barrier is strictly convex on the row space of the blocks' map, its null space
fixed at zero) and interior (every block holds with a margin), so rounding moves the gains
by about as much as it moves the data. ``gamma`` is within ``1 / (1 - delta)`` (1%) of the
least. Why 1e-2: the nearer the point lies to the optimum's face, the worse its barrier
Hessian is conditioned; measured between two OpenBLAS kernels on the paper scenario, the
gains moved by 1.7e-6 (1.3e-4 in the smallest entry) at ``delta = 1e-3`` and by 5e-11
(8e-10) at 1e-2, for a ``gamma`` 0.07% higher.

The descriptor observer (method.md 4.2) needs one step more. Its error's fault coordinates
``E2 e`` are never excited (``E2 T1 = 0``, ``E2 Abar = 0``), so from a zero error the state
error evolves with the open-loop ``A`` and ``e = T1 e_x`` whatever ``L`` is: the transfer
from ``v`` to ``z`` does not depend on the gain, and neither does the least ``gamma``. The
LMI of 5.1 then leaves ``L`` free on its optimum's face, and worse, its barrier is unbounded
below (a direction ``dP = dG = E2' z z' E2`` that every block allows for ever), so no point
of it can be selected: Clarabel's moved by 1.2e-4 with the CPU. Its gain is taken as the one
the criterion cannot improve on and nothing else determines, ``L = 0``: the least gain, and
deadbeat (``E2 e`` vanishes after one sample); the observer is then the model simulation that
method.md 4.2 shows it to be, ``x_hat(k+1) = A x_hat + B u (+ D w)``, ``f_hat = y_f - C
x_hat``. Its certificate is that of the state error, ``e_x(k+1) = A_r e_x + D_r v``, ``z = Cz
T1 e_x``, selected well-posed as above (:func:`descriptor_gains`); the full LMI's least
``gamma`` at ``L = 0`` equals its least over every gain (tested).

Strict inequalities are imposed with a margin: ``P_r >= eps I`` and each block ``<= -eps I``.
After solving, the certificate is re-checked with the numerical values (largest eigenvalue of
every block matrix, and of ``-P_r``) and the margin reported.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import cvxpy as cp
import numpy as np

from orftpc_cosim.errors import DimensionError, InfeasibleLMIError, SettingError
from orftpc_cosim.estimation.descriptor import descriptor_matrices
from orftpc_cosim.estimation.dynamic_fault import dynamic_fault_matrices
from orftpc_cosim.model.lpv import LPVModel, as_matrix
from orftpc_cosim.sdp import SymmetricVariable, solve_well_posed

#: Relative gap of the observers' selected point (module docstring: why 1e-2).
OBSERVER_DELTA = 1e-2

@dataclass
class ObserverDesign:
    """Result of :func:`observer_gains`.

    Attributes
    ----------
    L : list of ndarray
        Vertex gains ``L_r = G^-1 H_r``.
    gamma : float
        Certified H-infinity bound from ``v`` to ``z``.
    margin : float
        ``-max`` eigenvalue over every certificate block (> 0 means certified).
    P, G, H : ndarray
        The certificate, in method.md 5.1's variables (``-mu I`` and ``-I`` on the
        diagonal, ``mu = gamma^2``) whichever form was solved; the descriptor observer's is
        that of its state error (:func:`descriptor_gains`).
    status : str
        ``"optimal"`` for a well-posed selection; Clarabel's status for method.md's form
        (``delta=None``).
    gamma_lower : float
        A lower bound on the least ``gamma`` (``gamma`` is within ``1 / (1 - delta)`` of the
        least one).
    """

    L: list[np.ndarray]
    gamma: float
    margin: float
    P: list[np.ndarray]
    G: np.ndarray
    H: list[np.ndarray]
    status: str
    gamma_lower: float = float("nan")


class ErrorSystem(NamedTuple):
    """The error system of the module docstring: vertices ``A_r``, ``B_r``, the output the
    gain multiplies ``C``, the noise into it ``Dv``, the performance output ``Cz``, the decay
    bound ``lam``."""

    A: list
    B: list
    C: np.ndarray
    Dv: np.ndarray
    Cz: np.ndarray
    lam: float


class Certificate(NamedTuple):
    """The bounded-real LMI's variables: ``P_r``, ``G``, ``H_r``, ``gamma`` (expressions or
    arrays)."""

    P: list
    G: object
    H: list
    gamma: object


def _blocks(lib, e: ErrorSystem, v: Certificate, r: int, j: int, squared: bool = False):
    """The (r, j) certificate block, for cvxpy expressions (lib=cp) or arrays (lib=np);
    ``squared``: method.md's form, ``gamma`` standing for ``mu`` and ``-I`` last."""
    A, B, C, Dv, Cz, lam = e
    P, G, H, gamma = v
    n, nv, nz = A[r].shape[0], B[r].shape[1], Cz.shape[0]
    Z = np.zeros
    rows = [
        [P[j] - G - G.T, G @ A[r] - H[r] @ C, G @ B[r] - H[r] @ Dv, Z((n, nz))],
        [(G @ A[r] - H[r] @ C).T, -lam ** 2 * P[r], Z((n, nv)), Cz.T],
        [(G @ B[r] - H[r] @ Dv).T, Z((nv, n)), -gamma * np.eye(nv), Z((nv, nz))],
        [Z((nz, n)), Cz, Z((nz, nv)), -(1.0 if squared else gamma) * np.eye(nz)],
    ]
    return lib.bmat(rows) if lib is cp else np.block(rows)


def observer_gains(A: Sequence, C, B: Sequence, Cz, Dv=None, decay: float = 1.0,
                   eps: float = 1e-5, name: str = "observer", hint: str = "",
                   delta: float | None = OBSERVER_DELTA) -> ObserverDesign:
    """Polytopic observer gains by the bounded-real LMI of the module docstring.

    Parameters
    ----------
    A : sequence of ndarray, shape (n, n)
        Error-system vertex matrices ``A_r`` (before the gain).
    C : ndarray, shape (ny, n)
        Output matrix the gain multiplies.
    B : sequence of ndarray, shape (n, nv)
        Disturbance input per vertex.
    Cz : ndarray, shape (nz, n)
        Performance output.
    Dv : ndarray, shape (ny, nv), optional
        Disturbance into the measurement (sensor noise); default zero.
    decay : float
        ``lambda`` in ``(0, 1]``: every vertex error contracts at least this fast.
    eps : float
        Margin for the strict inequalities.
    name : str
        Name of the LMI for error messages.
    hint : str
        Likely cause to state when infeasible.
    delta : float or None
        Relative suboptimality in ``gamma`` of the selected point
        (:func:`~orftpc_cosim.sdp.solve_well_posed`). ``None``: method.md's form, one
        Clarabel solve of the least ``mu``, its status recorded (a point of the optimum's
        face, which moves with the CPU: the reference the selection is compared with).

    Returns
    -------
    ObserverDesign

    Raises
    ------
    DimensionError
        If the matrices do not fit together or the vertex list is empty.
    SettingError
        For a decay rate outside ``(0, 1]``.
    InfeasibleLMIError
        If the solver finds no certificate; names the LMI, the status and the likely cause.
    """
    if len(A) == 0:
        raise DimensionError(f"{name}: the vertex list A is empty")
    n = np.asarray(A[0]).shape[0]
    A = [as_matrix(f"A[{i}]", a, n, n) for i, a in enumerate(A)]
    C = as_matrix("C", C, None, n)
    ny = C.shape[0]
    if len(B) != len(A):
        raise DimensionError(f"{name}: {len(A)} A vertices but {len(B)} B vertices")
    nv = np.atleast_2d(B[0]).shape[1]
    B = [as_matrix(f"B[{i}]", b, n, nv) for i, b in enumerate(B)]
    Cz = as_matrix("Cz", Cz, None, n)
    Dv = np.zeros((ny, nv)) if Dv is None else as_matrix("Dv", Dv, ny, nv)
    if not 0 < decay <= 1:
        raise SettingError(f"{name}: decay rate {decay} must be in (0, 1]")
    nr = len(A)
    system = ErrorSystem(A, B, C, Dv, Cz, decay)
    Psym = [SymmetricVariable(n) for _ in range(nr)]
    P = [p.expr for p in Psym]
    G = cp.Variable((n, n))
    H = [cp.Variable((n, ny)) for _ in range(nr)]
    gamma = cp.Variable()  # > 0 by the blocks
    cons = [p >> eps * np.eye(n) for p in P]
    for r in range(nr):
        for j in range(nr):
            M = _blocks(cp, system, Certificate(P, G, H, gamma), r, j, delta is None)
            cons.append(0.5 * (M + M.T) << -eps * np.eye(M.shape[0]))
    lower = float("nan")
    if delta is None:
        status = _least_mu(gamma, cons, name, hint)
    else:
        try:
            what = f"{name} LMI (bounded-real, {nr} vertices, decay {decay})"
            lower = solve_well_posed(gamma, cons, what, delta=delta).lower_bound
        except InfeasibleLMIError as exc:
            raise InfeasibleLMIError(f"{exc}. {hint}".strip()) from None
        status = "optimal"
    Pv, Gv, Hv, gv = [p.value for p in Psym], G.value, [h.value for h in H], float(gamma.value)
    worst = max(float(np.max(np.linalg.eigvalsh(-p))) for p in Pv)
    for r in range(nr):
        for j in range(nr):
            M = _blocks(np, system, Certificate(Pv, Gv, Hv, gv), r, j, delta is None)
            worst = max(worst, float(np.max(np.linalg.eigvalsh(0.5 * (M + M.T)))))
    if worst >= 0:
        raise InfeasibleLMIError(
            f"{name} LMI: at the selected point the certificate does not hold "
            f"(largest eigenvalue {worst:.3g} >= 0). {hint}".strip())
    Gi = np.linalg.inv(Gv)
    if delta is None:  # P, G, H and mu of method.md's form: gamma = sqrt(mu), same gains
        return ObserverDesign(L=[Gi @ h for h in Hv], gamma=float(np.sqrt(gv)), margin=-worst,
                              P=Pv, G=Gv, H=Hv, status=status)
    # the certificate in method.md's variables (mu = gamma^2): (gamma P, gamma G, gamma H)
    return ObserverDesign(L=[Gi @ h for h in Hv], gamma=gv, margin=-worst,
                          P=[gv * p for p in Pv], G=gv * Gv, H=[gv * h for h in Hv],
                          status=status,
                          gamma_lower=lower)


def descriptor_gains(model: LPVModel, Bd: Sequence, Cz, hint: str = "") -> ObserverDesign:
    r"""The descriptor observer's gains ``L_r = 0`` and their certificate (module docstring):
    the bounded-real LMI of the state error ``e_x(k+1) = A_r e_x + Bd_r v``, ``z = Cz T1
    e_x`` (``e = T1 e_x`` for every gain), selected by :func:`~orftpc_cosim.sdp.
    solve_well_posed` at ``OBSERVER_DELTA``.

    Parameters
    ----------
    model : LPVModel
        The plant model, its ``C`` the sensors.
    Bd : sequence of ndarray, shape (nx, nv)
        Disturbance input per vertex (the road, weighted).
    Cz : ndarray, shape (nz, nx + ny)
        Performance output on the augmented error ``e``.
    hint : str
        Likely cause to state when infeasible.
    """
    nx, ny = model.nx, model.ny
    T1 = descriptor_matrices(model.C)["T1"]
    state = observer_gains(list(model.A), np.zeros((ny, nx)), Bd, np.asarray(Cz) @ T1,
                           name="descriptor observer", hint=hint)
    return ObserverDesign(L=[np.zeros((nx + ny, ny)) for _ in model.A], gamma=state.gamma,
                          margin=state.margin, P=state.P, G=state.G, H=state.H,
                          status=state.status, gamma_lower=state.gamma_lower)


def _least_mu(mu: cp.Variable, cons: list, name: str, hint: str) -> str:
    """One Clarabel solve of ``min mu`` (method.md's form); its status, counted by the
    caller, never a warning."""
    prob = cp.Problem(cp.Minimize(mu), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the status is returned and reported
        try:
            prob.solve(solver=cp.CLARABEL)
        except cp.SolverError as e:
            raise InfeasibleLMIError(f"{name} LMI: the solver failed ({e}). {hint}".strip()) \
                from None
    if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or mu.value is None:
        raise InfeasibleLMIError(f"{name} LMI has no solution: solver status "
                                 f"{prob.status!r}. {hint}".strip())
    return prob.status


def common_lyapunov_exists(A: Sequence, eps: float = 1e-7) -> bool:
    r"""Whether a common ``P > 0`` with ``A_r^T P A_r - P < 0`` exists (quadratic stability).

    The descriptor observer's state error evolves with the open-loop ``A`` (method.md 4.2), so
    its LMI can only be feasible when this holds.

    Parameters
    ----------
    A : sequence of ndarray
        Vertex matrices.
    eps : float
        Margin of the strict inequality.
    """
    n = np.asarray(A[0]).shape[0]
    P = cp.Variable((n, n), symmetric=True)
    cons = [P >> np.eye(n)]
    for a in A:
        a = np.asarray(a, float)
        M = a.T @ P @ a - P
        cons.append(0.5 * (M + M.T) << -eps * np.eye(n))
    prob = cp.Problem(cp.Minimize(0), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a feasibility test: its answer is the status
        prob.solve(solver=cp.CLARABEL)
    return prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)


@dataclass
class ObserverWeights:
    """The weights of the observer LMI (normalized units), exposed as settings because the
    certificates do not cover the interconnection with the nonlinear plant (method.md 4.4).

    Attributes
    ----------
    road : float
        Weight on the road velocity ``w``.
    fault_increment : float or list of float
        Weight on the fault increment ``d_f``, one for all sensors or one per sensor: how
        fast a sensor's fault may move.
    noise : float
        Weight on sensor noise.
    decay : float
        Decay-rate bound ``lambda`` in ``(0, 1]``.
    fault_error : float
        Weight of the fault-estimate error in the performance output (0: state error only).
    """

    road: float = 1.0
    fault_increment: float | list = 1.0
    noise: float = 0.1
    decay: float = 1.0
    fault_error: float = 0.0


def design_observer(model: LPVModel, observer: str, weights: ObserverWeights) -> ObserverDesign:
    """Observer gains by the LMI of the module docstring, for ``observer`` ``"descriptor"``
    (method.md 4.2) or ``"dynamic-fault"`` (4.4), on the (normalized) model.

    Parameters
    ----------
    model : LPVModel
        The plant model, its ``C`` the sensors.
    observer : {"descriptor", "dynamic-fault"}
        Which observer the gains are for.
    weights : ObserverWeights
        Disturbance and performance weights.

    Raises
    ------
    SettingError
        For a ``fault_increment`` list of the wrong length.
    InfeasibleLMIError
        With the likely cause (for the descriptor observer: an open-loop polytope that is not
        quadratically stable, method.md 4.2).
    """
    nx, ny = model.nx, model.ny
    Cz_state = np.hstack([np.eye(nx), np.zeros((nx, ny))])
    Cz_fault = weights.fault_error * np.hstack([np.zeros((ny, nx)), np.eye(ny)])
    Cz = np.vstack([Cz_state, Cz_fault]) if weights.fault_error > 0 else Cz_state
    if observer == "descriptor":
        stable = common_lyapunov_exists(model.A)
        hint = ("" if stable else "Likely cause: the open-loop polytope is not quadratically "
                "stable, and the descriptor observer's state error evolves with the open-loop A "
                "(method.md 4.2); lower Ns or beta.")
        return descriptor_gains(model, [weights.road * d for d in model.D], Cz, hint)
    aug = dynamic_fault_matrices(model)
    nw = model.D[0].shape[1]
    inc = np.atleast_1d(np.asarray(weights.fault_increment, float))
    if inc.size not in (1, ny):
        raise SettingError(f"controller fault_increment has {inc.size} entries for {ny} "
                           f"sensors; expected one or {ny}")
    inc = np.broadcast_to(inc, (ny,))
    W = np.diag([weights.road] * nw + list(inc))
    Bd = [np.hstack([d @ W, np.zeros((nx + ny, ny))]) for d in aug["D"]]
    Dv = np.hstack([np.zeros((ny, nw + ny)), weights.noise * np.eye(ny)])
    return observer_gains(aug["A"], aug["C"], Bd, Cz, Dv=Dv, decay=weights.decay,
                          name="dynamic-fault observer",
                          hint="Likely cause: weights or decay rate too demanding; try a "
                               "larger decay (closer to 1) or smaller fault_increment.")
