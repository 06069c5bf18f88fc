r"""The discrete LQR gain, the state-feedback baseline's (and the MPC's unconstrained limit).

.. math::

    K = (R + B^T P B)^{-1} B^T P A, \qquad
    P = A^T P A - A^T P B (R + B^T P B)^{-1} B^T P A + Q
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are


def lqr_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``K`` of the module docstring (``u = -K x``), from scipy's discrete Riccati solver.

    Parameters
    ----------
    A : ndarray, shape (nx, nx)
        State matrix.
    B : ndarray, shape (nx, nu)
        Input matrix.
    Q : ndarray, shape (nx, nx)
        State weight.
    R : ndarray, shape (nu, nu)
        Input weight.
    """
    P = solve_discrete_are(A, B, Q, R)
    return np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
