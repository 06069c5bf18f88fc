r"""Nonlinear quarter-car suspension as an FMI 2.0 Co-Simulation slave (pythonfmu).

The model is method.md section 1 (the source paper's eq. 37). States
``x1 = zus - z0`` (tire deflection), ``x2 = zus'``, ``x3 = zs - zus`` (suspension stroke),
``x4 = zs'``; inputs ``u`` (actuator force) and ``w = z0'`` (road velocity):

.. math::

    F_s &= k_s x_3 + N_s x_3^3 + c_s (x_4 - x_2), \qquad
    F_t = k_{us} x_1 + c_{us} (x_2 - w) \\
    \dot x_1 &= x_2 - w, \quad \dot x_2 = (F_s - F_t + u)/m_{us}, \quad
    \dot x_3 = x_4 - x_2, \quad \dot x_4 = (-F_s - u)/m_s

Inputs are held constant over a communication step (zero-order hold); inside ``do_step`` the
state is advanced by classical RK4 with sub-steps no longer than ``max_substep``.

This file is copied into the FMU with its variable tables (:mod:`fmu_models.
quarter_car_tables`, which the controller side imports too): it depends on nothing but
pythonfmu and the standard library.
"""

import json
import math
import os

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real

try:
    from fmu_models.quarter_car_tables import INPUTS, OUTPUTS, PARAMETERS, START_VALUES, STATES
except ImportError:  # inside the FMU, resources/ is the import root
    from quarter_car_tables import INPUTS, OUTPUTS, PARAMETERS, START_VALUES, STATES


class QuarterCar(Fmi2Slave):
    """Nonlinear quarter car (cubic suspension spring), outputs x1..x4, body_acc, tire_force."""

    parameters = PARAMETERS

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = "Nonlinear quarter-car suspension (ORFTPC paper, eq. 37)"
        self.author = "orftpc-cosim"
        self.Ns = 0.0
        # a scenario's parameters, written by orftpc-cosim export as the start values of
        # the model description and here, so that the FMU starts from what it declares
        starts = {}
        path = os.path.join(self.resources or "", START_VALUES)
        if self.resources and os.path.exists(path):
            with open(path) as f:
                starts = json.load(f)
        for name, default, _unit, desc in self.parameters:
            setattr(self, name, float(starts.get(name, default)))
            self.register_variable(
                Real(name, causality=Fmi2Causality.parameter,
                     variability=Fmi2Variability.fixed, description=desc)
            )
        for name, _unit, desc in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input, description=desc))
        for name, _unit, desc in STATES + OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(
                Real(name, causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                     description=desc)
            )

    def derivatives(self, x1, x2, x3, x4, u, w):
        """Right-hand side of eq. 37; returns (x1', x2', x3', x4', Ft)."""
        fs = self.ks * x3 + self.Ns * x3 ** 3 + self.cs * (x4 - x2)
        ft = self.kus * x1 + self.cus * (x2 - w)
        return x2 - w, (fs - ft + u) / self.mus, x4 - x2, (-fs - u) / self.ms, ft

    def _update_outputs(self):
        _, _, _, acc, ft = self.derivatives(self.x1, self.x2, self.x3, self.x4, self.u, self.w)
        self.body_acc = acc
        self.tire_force = ft

    def exit_initialization_mode(self):
        self._update_outputs()

    def do_step(self, current_time, step_size):
        n = max(1, math.ceil(step_size / self.max_substep - 1e-9))
        h = step_size / n
        x = (self.x1, self.x2, self.x3, self.x4)
        u, w = self.u, self.w
        f = self.derivatives
        for _ in range(n):
            k1 = f(*x, u, w)
            k2 = f(*(xi + 0.5 * h * ki for xi, ki in zip(x, k1)), u, w)
            k3 = f(*(xi + 0.5 * h * ki for xi, ki in zip(x, k2)), u, w)
            k4 = f(*(xi + h * ki for xi, ki in zip(x, k3)), u, w)
            x = tuple(
                xi + h / 6.0 * (a + 2.0 * b + 2.0 * c + d)
                for xi, a, b, c, d in zip(x, k1, k2, k3, k4)
            )
        self.x1, self.x2, self.x3, self.x4 = x
        self._update_outputs()
        return all(math.isfinite(v) for v in x)
