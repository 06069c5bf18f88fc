r"""State and sensor-fault observers (method.md section 4), in the coordinates of an LPV model.

Augmented descriptor form (paper eqs. 3-6): ``eta = [x; f_s]`` and

.. math::

    E_1 = [I\;0], \quad E_2 = [C\;I], \quad T_1 = \begin{bmatrix} I \\ -C \end{bmatrix}, \quad
    T_2 = \begin{bmatrix} 0 \\ I \end{bmatrix}, \quad T_1 E_1 + T_2 E_2 = I, \quad
    \bar A = [A\;0].

Every observer offers ``estimate(y_f) -> (x_hat, f_hat)`` for the current sample and
``update(u, y_f, w, rho)`` to move to the next one; gains may be scheduled,
``L(rho) = sum_r rho_r L_r``.

.. note::

   With an arbitrary memoryless fault on every sensor, ``y_f`` carries no information about
   ``x``: in coordinates ``[e_x; E2 e]`` the error of the descriptor observer is
   block-triangular with ``e_x(k+1) = A e_x(k)`` whatever ``L`` is (method.md 4.2). With the
   road unknown its ``x_hat`` is a simulation of the model driven by ``u`` alone, and a
   controller fed ``x_hat`` behaves like the passive suspension. The dynamic-fault observer
   (4.4) models ``f(k+1) = f(k) + d_f(k)`` and does see the state.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from orftpc_cosim.errors import DimensionError
from orftpc_cosim.model.lpv import LPVModel, as_matrix


def descriptor_matrices(C: np.ndarray) -> dict[str, np.ndarray]:
    """``E1, E2, T1, T2`` of the module docstring for output matrix ``C`` (ny x nx).

    Raises
    ------
    AssertionError
        Never for a valid ``C``: ``T1 E1 + T2 E2 = I`` is checked.
    """
    ny, nx = C.shape
    E1 = np.hstack([np.eye(nx), np.zeros((nx, ny))])
    E2 = np.hstack([C, np.eye(ny)])
    T1 = np.vstack([np.eye(nx), -C])
    T2 = np.vstack([np.zeros((nx, ny)), np.eye(ny)])
    identity = T1 @ E1 + T2 @ E2
    if not np.allclose(identity, np.eye(nx + ny), atol=1e-12):  # pragma: no cover - algebra
        raise AssertionError("T1 E1 + T2 E2 != I")
    return {"E1": E1, "E2": E2, "T1": T1, "T2": T2}


def _gains(model_rows: int, ny: int, gains: Sequence, n_vertices: int) -> list[np.ndarray]:
    gains = list(gains)
    if len(gains) == 1:
        gains = gains * n_vertices
    if len(gains) != n_vertices:
        raise DimensionError(f"observer has {len(gains)} gains for {n_vertices} vertices; "
                             "expected one per vertex (or one for all)")
    return [as_matrix(f"L[{i}]", g, model_rows, ny) for i, g in enumerate(gains)]


class _Observer:
    """Shared bookkeeping: the model, scheduled gains, the latest estimate."""

    def __init__(self, model: LPVModel, gains: Sequence, rows: int, preview: bool):
        self.model = model
        self.L = _gains(rows, model.ny, gains, model.n_vertices)
        self.preview = preview

    def gain(self, rho: Sequence[float]) -> np.ndarray:
        """Scheduled gain ``L(rho) = sum_r rho_r L_r``."""
        return sum(r * g for r, g in zip(rho, self.L))


class VirtualObserver(_Observer):
    r"""Offline reference (eq. 7): needs the future measurement ``y_f(k+1)``.

    .. math::

        \hat\eta(k+1) = T_1 \bar A \hat\eta + T_1 B u + T_1 D w + T_2 y_f(k+1)
        + L (y_f(k) - E_2 \hat\eta)

    Parameters
    ----------
    model : LPVModel
        Discrete model (``nx`` states, ``ny`` outputs).
    gains : sequence of ndarray, shape (nx+ny, ny)
        ``L_r`` per vertex.
    preview : bool
        Whether ``w`` is known (add ``T1 D w``).
    eta0 : array_like, optional
        Initial augmented estimate.
    """

    def __init__(self, model: LPVModel, gains: Sequence, preview: bool = False, eta0=None):
        n = model.nx + model.ny
        super().__init__(model, gains, n, preview)
        self.dm = descriptor_matrices(model.C)
        self.eta = np.zeros(n) if eta0 is None else np.asarray(eta0, float).copy()

    def step(self, u, y_f, y_f_next, w, rho) -> np.ndarray:
        """Advance one sample and return ``eta_hat(k+1)``."""
        A, B, D = self.model.at(rho)
        T1, T2, E2 = self.dm["T1"], self.dm["T2"], self.dm["E2"]
        Abar = np.hstack([A, np.zeros((self.model.nx, self.model.ny))])
        nxt = T1 @ Abar @ self.eta + T1 @ B @ np.atleast_1d(u) + T2 @ np.atleast_1d(y_f_next)
        nxt += self.gain(rho) @ (np.atleast_1d(y_f) - E2 @ self.eta)
        if self.preview:
            nxt += T1 @ D @ np.atleast_1d(w)
        self.eta = nxt
        return nxt


class DescriptorObserver(_Observer):
    r"""Real descriptor observer (eq. 9 with the printed typos fixed, method.md 4.2).

    .. math::

        V(k+1) &= \mathcal A V(k) + \mathcal B u(k) + \mathcal L y_f(k) \;[+ T_1 D w(k)] \\
        \hat\eta(k) &= V(k) + T_2 y_f(k), \quad
        \mathcal A = T_1 \bar A - L E_2, \; \mathcal B = T_1 B, \; \mathcal L = L + \mathcal A T_2

    Parameters
    ----------
    model, gains, preview
        As :class:`VirtualObserver`.
    V0 : array_like, optional
        Initial ``V(0)`` (length ``nx + ny``).
    """

    def __init__(self, model: LPVModel, gains: Sequence, preview: bool = False, V0=None):
        n = model.nx + model.ny
        super().__init__(model, gains, n, preview)
        self.dm = descriptor_matrices(model.C)
        self.V = np.zeros(n) if V0 is None else np.asarray(V0, float).copy()

    def estimate(self, y_f) -> tuple[np.ndarray, np.ndarray]:
        """``(x_hat(k), f_hat(k))`` from ``eta_hat = V + T2 y_f``."""
        eta = self.V + self.dm["T2"] @ np.atleast_1d(y_f)
        return eta[: self.model.nx], eta[self.model.nx:]

    def update(self, u, y_f, w, rho) -> None:
        """``V(k) -> V(k+1)``."""
        A, B, D = self.model.at(rho)
        T1, T2, E2 = self.dm["T1"], self.dm["T2"], self.dm["E2"]
        Abar = np.hstack([A, np.zeros((self.model.nx, self.model.ny))])
        Acal = T1 @ Abar - self.gain(rho) @ E2
        Lcal = self.gain(rho) + Acal @ T2
        V = Acal @ self.V + T1 @ B @ np.atleast_1d(u) + Lcal @ np.atleast_1d(y_f)
        if self.preview:
            V += T1 @ D @ np.atleast_1d(w)
        self.V = V


def dynamic_fault_matrices(model: LPVModel) -> dict[str, list[np.ndarray] | np.ndarray]:
    r"""Augmented matrices of the dynamic-fault model (method.md 4.4).

    .. math::

        A_a = \begin{bmatrix} A & 0 \\ 0 & I \end{bmatrix}, \quad
        B_a = \begin{bmatrix} B \\ 0 \end{bmatrix}, \quad
        D_a = \begin{bmatrix} D & 0 \\ 0 & I \end{bmatrix}, \quad C_a = [C\;I]

    with disturbance ``[w; d_f]``.
    """
    nx, ny, nw = model.nx, model.ny, model.D[0].shape[1]
    Aa = [np.block([[a, np.zeros((nx, ny))], [np.zeros((ny, nx)), np.eye(ny)]]) for a in model.A]
    Ba = [np.vstack([b, np.zeros((ny, model.nu))]) for b in model.B]
    Da = [np.block([[d, np.zeros((nx, ny))], [np.zeros((ny, nw)), np.eye(ny)]]) for d in model.D]
    return {"A": Aa, "B": Ba, "D": Da, "C": np.hstack([model.C, np.eye(ny)])}


class DynamicFaultObserver(_Observer):
    r"""Observer of state and fault with the fault modelled as a random walk (method.md 4.4).

    .. math::

        \hat\eta(k+1) = A_a(\rho) \hat\eta(k) + B_a u(k) + L(\rho) (y_f(k) - C_a \hat\eta(k))
        \;[+ D w(k)]

    ``estimate`` returns the filtered ``eta_hat(k|k)`` of the current sample.

    Parameters
    ----------
    model, gains, preview
        As :class:`VirtualObserver`; ``gains`` have shape ``(nx + ny, ny)``.
    eta0 : array_like, optional
        Initial augmented estimate.
    """

    def __init__(self, model: LPVModel, gains: Sequence, preview: bool = False, eta0=None):
        n = model.nx + model.ny
        super().__init__(model, gains, n, preview)
        self.aug = dynamic_fault_matrices(model)
        self.eta = np.zeros(n) if eta0 is None else np.asarray(eta0, float).copy()

    def estimate(self, y_f) -> tuple[np.ndarray, np.ndarray]:
        r"""``(x_hat(k), f_hat(k))`` from the filtered estimate of the current sample.

        .. math::

            \hat\eta(k|k) = \hat\eta(k|k-1) + A_a(\rho)^{-1} L(\rho)
            (y_f(k) - C_a \hat\eta(k|k-1))

        Since ``L = A_a M`` with ``M = A_a^{-1} L``, the prediction update is
        ``eta(k+1|k) = A_a eta(k|k) + B_a u``: the same error dynamics the LMI certifies,
        without the one-sample delay of the prediction.
        """
        rho = self.model.weights(self.eta[: self.model.nx])
        Aa = sum(r * a for r, a in zip(rho, self.aug["A"]))
        innovation = np.atleast_1d(y_f) - self.aug["C"] @ self.eta
        eta = self.eta + np.linalg.solve(Aa, self.gain(rho) @ innovation)
        return eta[: self.model.nx], eta[self.model.nx:]

    def update(self, u, y_f, w, rho) -> None:
        """``eta_hat(k) -> eta_hat(k+1)``."""
        Aa = sum(r * a for r, a in zip(rho, self.aug["A"]))
        Ba = sum(r * b for r, b in zip(rho, self.aug["B"]))
        innovation = np.atleast_1d(y_f) - self.aug["C"] @ self.eta
        eta = Aa @ self.eta + Ba @ np.atleast_1d(u) + self.gain(rho) @ innovation
        if self.preview:
            D = sum(r * d for r, d in zip(rho, self.model.D))
            eta[: self.model.nx] += D @ np.atleast_1d(w)
        self.eta = eta

