"""Linear quarter-car suspension (``Ns = 0``, no cubic spring) with the same interface as
:mod:`quarter_car`: the same inputs, outputs and parameters but ``Ns``.

Inside the FMU this file sits beside ``quarter_car.py`` in ``resources/``.
"""

try:
    from fmu_models.quarter_car import PARAMETERS, QuarterCar
except ImportError:  # inside the FMU, resources/ is the import root
    from quarter_car import PARAMETERS, QuarterCar


class LinearQuarterCar(QuarterCar):
    """Linear quarter car: ``Fs = ks*x3 + cs*(x4 - x2)``."""

    parameters = tuple(p for p in PARAMETERS if p[0] != "Ns")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = "Linear quarter-car suspension (Ns = 0)"
