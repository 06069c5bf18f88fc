r"""The dynamic-fault observer (method.md 4.4): the fault as a random walk, the fault-tolerant
option that works with the road unknown.

``f_s(k+1) = f_s(k) + d_f(k)`` gives the augmented model

.. math::

    A_a = \begin{bmatrix} A & 0 \\ 0 & I \end{bmatrix}, \quad
    B_a = \begin{bmatrix} B \\ 0 \end{bmatrix}, \quad
    D_a = \begin{bmatrix} D & 0 \\ 0 & I \end{bmatrix}, \quad C_a = [C\;I]

with disturbance ``[w; d_f]``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from orftpc_cosim.estimation.base import Estimate, Observer
from orftpc_cosim.model.lpv import LPVModel, scheduled


def dynamic_fault_matrices(model: LPVModel) -> dict[str, list[np.ndarray] | np.ndarray]:
    """Augmented matrices ``A``, ``B``, ``D`` (per vertex) and ``C`` of the module docstring.

    Parameters
    ----------
    model : LPVModel
        The plant model.
    """
    nx, ny, nw = model.nx, model.ny, model.D[0].shape[1]
    Aa = [np.block([[a, np.zeros((nx, ny))], [np.zeros((ny, nx)), np.eye(ny)]]) for a in model.A]
    Ba = [np.vstack([b, np.zeros((ny, model.nu))]) for b in model.B]
    Da = [np.block([[d, np.zeros((nx, ny))], [np.zeros((ny, nw)), np.eye(ny)]]) for d in model.D]
    return {"A": Aa, "B": Ba, "D": Da, "C": np.hstack([model.C, np.eye(ny)])}


class DynamicFaultObserver(Observer):
    r"""Observer of state and fault with the fault modelled as a random walk.

    .. math::

        \hat\eta(k+1|k) = A_a(\rho) \hat\eta(k|k) + B_a u(k) \;[+ D w(k)], \qquad
        \hat\eta(k|k) = \hat\eta(k|k-1) + A_a(\rho)^{-1} L(\rho)
        (y_f(k) - C_a \hat\eta(k|k-1))

    The estimate is the filtered ``eta_hat(k|k)``. Since ``L = A_a M`` with
    ``M = A_a^{-1} L``, the prediction is the error dynamics the LMI certifies
    (``eta(k+1|k) = A_a eta(k|k-1) + B_a u + L (y_f - C_a eta(k|k-1))``), without the
    one-sample delay of the prediction.

    Parameters
    ----------
    model, gains, preview
        As :class:`~orftpc_cosim.estimation.base.Observer`.
    eta0 : array_like, optional
        Initial augmented estimate.
    """

    def __init__(self, model: LPVModel, gains: Sequence, preview: bool = False, eta0=None):
        super().__init__(model, gains, preview)
        n = model.nx + model.ny
        self.aug = dynamic_fault_matrices(model)
        self.eta = np.zeros(n) if eta0 is None else np.asarray(eta0, float).copy()

    def make_step(self, y_f, u=None, w=None) -> Estimate:
        """The prediction ``eta(k|k-1)`` from sample ``k - 1`` (``rho`` of its estimate),
        then the filtered estimate ``eta(k|k)`` (``rho`` of the prediction): the class
        docstring's equations."""
        m, aug, nx = self.model, self.aug, self.model.nx
        y_f = np.atleast_1d(np.asarray(y_f, float))
        if self._last is not None:
            y_prev, rho = self._last
            innovation = y_prev - aug["C"] @ self.eta
            eta = scheduled(rho, aug["A"]) @ self.eta + scheduled(rho, aug["B"]) @ \
                np.atleast_1d(u) + scheduled(rho, self.L) @ innovation
            if self.preview:
                eta[:nx] += scheduled(rho, m.D) @ np.atleast_1d(0.0 if w is None else w)
            self.eta = eta
        rho = m.weights(self.eta[:nx])
        innovation = y_f - aug["C"] @ self.eta
        eta = self.eta + np.linalg.solve(scheduled(rho, aug["A"]),
                                         scheduled(rho, self.L) @ innovation)
        x, f = eta[:nx], eta[nx:]
        rho = m.weights(x)
        self._last = (y_f, rho)
        return Estimate(x, f, rho)
