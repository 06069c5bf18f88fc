r"""The virtual observer (eq. 7): an offline reference, not realizable.

.. math::

    \hat\eta(k+1) = T_1 \bar A \hat\eta + T_1 B u + T_1 D w + T_2 y_f(k+1)
    + L (y_f(k) - E_2 \hat\eta)

It needs the *next* measurement ``y_f(k+1)``, so it cannot be an
:class:`~orftpc_cosim.estimation.base.Observer`: tests use it to check that the real
descriptor observer reproduces it (method.md 4.2).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from orftpc_cosim.estimation.descriptor import descriptor_matrices
from orftpc_cosim.model.lpv import LPVModel, as_matrix, scheduled


class VirtualObserver:
    """Eq. 7 of the paper (module docstring).

    Parameters
    ----------
    model : LPVModel
        Discrete model.
    gains : sequence of ndarray, shape (nx+ny, ny)
        ``L_r`` per vertex.
    preview : bool
        Whether ``w`` is known (add ``T1 D w``).
    eta0 : array_like, optional
        Initial augmented estimate.
    """

    def __init__(self, model: LPVModel, gains: Sequence, preview: bool = False, eta0=None):
        n = model.nx + model.ny
        self.model, self.preview = model, preview
        self.L = [as_matrix(f"L[{i}]", g, n, model.ny) for i, g in enumerate(gains)]
        self.dm = descriptor_matrices(model.C)
        self.eta = np.zeros(n) if eta0 is None else np.asarray(eta0, float).copy()

    def advance(self, u, y_f, y_f_next, w, rho) -> np.ndarray:
        """``eta_hat(k) -> eta_hat(k+1)`` (needs ``y_f(k+1)``); returns the new estimate.

        Parameters
        ----------
        u, y_f, y_f_next, w : array_like
            Input, measurements at ``k`` and ``k + 1``, road input.
        rho : array_like
            Scheduling weights.
        """
        A, B, D = self.model.at(rho)
        T1, T2, E2 = self.dm["T1"], self.dm["T2"], self.dm["E2"]
        Abar = np.hstack([A, np.zeros((self.model.nx, self.model.ny))])
        nxt = T1 @ Abar @ self.eta + T1 @ B @ np.atleast_1d(u) + T2 @ np.atleast_1d(y_f_next)
        nxt += scheduled(rho, self.L) @ (np.atleast_1d(y_f) - E2 @ self.eta)
        if self.preview:
            nxt += T1 @ D @ np.atleast_1d(w)
        self.eta = nxt
        return nxt
