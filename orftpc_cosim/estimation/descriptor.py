r"""The augmented descriptor form and the real descriptor observer (method.md 3 and 4.2).

Augmented descriptor form (paper eqs. 3-6): ``eta = [x; f_s]`` and

.. math::

    E_1 = [I\;0], \quad E_2 = [C\;I], \quad T_1 = \begin{bmatrix} I \\ -C \end{bmatrix}, \quad
    T_2 = \begin{bmatrix} 0 \\ I \end{bmatrix}, \quad T_1 E_1 + T_2 E_2 = I, \quad
    \bar A = [A\;0].

.. note::

   With an arbitrary memoryless fault on every sensor, ``y_f`` carries no information about
   ``x``: in coordinates ``[e_x; E2 e]`` the error of this observer is block-triangular with
   ``e_x(k+1) = A e_x(k)`` whatever ``L`` is (method.md 4.2). With the road unknown its
   ``x_hat`` is a simulation of the model driven by ``u`` alone, and a controller fed
   ``x_hat`` behaves like the passive suspension.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from orftpc_cosim.estimation.base import Estimate, Observer
from orftpc_cosim.model.lpv import LPVModel, scheduled


def descriptor_matrices(C: np.ndarray) -> dict[str, np.ndarray]:
    """``E1, E2, T1, T2`` of the module docstring for output matrix ``C`` (ny x nx).

    Parameters
    ----------
    C : ndarray, shape (ny, nx)
        Measured outputs.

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


class DescriptorObserver(Observer):
    r"""Real descriptor observer (eq. 9 with the printed typos fixed, method.md 4.2).

    .. math::

        V(k+1) &= \mathcal A V(k) + \mathcal B u(k) + \mathcal L y_f(k) \;[+ T_1 D w(k)] \\
        \hat\eta(k) &= V(k) + T_2 y_f(k), \quad
        \mathcal A = T_1 \bar A - L E_2, \; \mathcal B = T_1 B, \; \mathcal L = L + \mathcal A T_2

    Parameters
    ----------
    model, gains, preview
        As :class:`~orftpc_cosim.estimation.base.Observer`.
    V0 : array_like, optional
        Initial ``V(0)`` (length ``nx + ny``).
    """

    def __init__(self, model: LPVModel, gains: Sequence, preview: bool = False, V0=None):
        super().__init__(model, gains, preview)
        n = model.nx + model.ny
        self.dm = descriptor_matrices(model.C)
        self.V = np.zeros(n) if V0 is None else np.asarray(V0, float).copy()

    def make_step(self, y_f, u=None, w=None) -> Estimate:
        """``V(k)`` from sample ``k - 1`` (``rho`` of its estimate), then ``eta(k) = V(k) +
        T2 y_f(k)``: the class docstring's equations."""
        m, nx = self.model, self.model.nx
        y_f = np.atleast_1d(np.asarray(y_f, float))
        if self._last is not None:
            y_prev, rho = self._last
            A, B, D = m.at(rho)
            T1, T2, E2 = self.dm["T1"], self.dm["T2"], self.dm["E2"]
            L = scheduled(rho, self.L)
            Acal = T1 @ np.hstack([A, np.zeros((nx, m.ny))]) - L @ E2
            Lcal = L + Acal @ T2
            V = Acal @ self.V + T1 @ B @ np.atleast_1d(u) + Lcal @ y_prev
            if self.preview:
                V += T1 @ D @ np.atleast_1d(0.0 if w is None else w)
            self.V = V
        eta = self.V + self.dm["T2"] @ y_f
        x, f = eta[:nx], eta[nx:]
        rho = m.weights(x)
        self._last = (y_f, rho)
        return Estimate(x, f, rho)
