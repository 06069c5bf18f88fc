r"""The observer interface: one verb per sample.

At sample ``k`` the controller hands the observer the measurement ``y_f(k)`` and what it
applied at ``k - 1`` (``u``, and ``w`` when the road is known); :meth:`Observer.make_step`
moves the estimate from ``k - 1`` to ``k`` with those and returns the estimate of sample ``k``
together with its scheduling weights. Everything is in the coordinates of the observer's
:class:`~orftpc_cosim.model.lpv.LPVModel` (the controller block converts units).

Gains may be scheduled: ``L(rho) = sum_r rho_r L_r``, with ``rho`` the weights of the
estimated state (the measured stroke is faulty).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from orftpc_cosim.errors import DimensionError
from orftpc_cosim.model.lpv import LPVModel, as_matrix


@dataclass
class Estimate:
    """The estimate of one sample.

    Attributes
    ----------
    x : ndarray, shape (nx,)
        State estimate ``x_hat(k)``.
    f : ndarray, shape (ny,)
        Sensor-fault estimate ``f_hat(k)``.
    rho : ndarray, shape (n_vertices,)
        Scheduling weights of ``x_hat(k)``.
    """

    x: np.ndarray
    f: np.ndarray
    rho: np.ndarray


class Observer(ABC):
    """A state and sensor-fault observer on an LPV model.

    Parameters
    ----------
    model : LPVModel
        Discrete model (``nx`` states, ``ny`` outputs).
    gains : sequence of ndarray, shape (nx + ny, ny)
        ``L_r`` per vertex (one for all vertices is repeated).
    preview : bool
        Whether the road input ``w`` is known to the observer (method.md 4.3).

    Raises
    ------
    DimensionError
        For gains of the wrong shape or number.
    """

    def __init__(self, model: LPVModel, gains: Sequence, preview: bool = False):
        n = model.nx + model.ny
        gains = list(gains)
        if len(gains) == 1:
            gains = gains * model.n_vertices
        if len(gains) != model.n_vertices:
            raise DimensionError(f"observer has {len(gains)} gains for {model.n_vertices} "
                                 "vertices; expected one per vertex (or one for all)")
        self.model = model
        self.L = [as_matrix(f"L[{i}]", g, n, model.ny) for i, g in enumerate(gains)]
        self.preview = preview
        self._last: tuple[np.ndarray, np.ndarray] | None = None  # y_f and rho of k - 1

    @abstractmethod
    def make_step(self, y_f, u=None, w=None) -> Estimate:
        """Advance with the previous sample's ``u`` (and ``w`` with preview), then estimate
        sample ``k`` from ``y_f(k)``; each observer writes its equations in one place.

        Parameters
        ----------
        y_f : array_like, shape (ny,)
            Measurement of this sample.
        u : array_like, shape (nu,), optional
            Input applied over the previous sample; ignored at the first sample.
        w : array_like, shape (nw,), optional
            Road input of the previous sample (used with ``preview``).
        """
