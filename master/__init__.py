"""A generic co-simulation master: FMI 2/3 Co-Simulation FMUs and Python slaves, stepped
together with a fixed communication step (Jacobi or Gauss-Seidel).

It knows nothing about any particular domain.

Names are imported on first use, so that a Python slave loaded inside an FMU imports
only :mod:`master.component` (no fmpy, no pandas).
"""

from __future__ import annotations

from master.lazy import lazy_exports

#: Public name -> the module that defines it (imported on first use, PEP 562).
_WHERE = {
    "Component": "master.component",
    "ConfigurationError": "master.errors",
    "FMUError": "master.errors",
    "MasterError": "master.errors",
    "Port": "master.component",
    "PythonSlave": "master.component",
    "Result": "master.cosim",
    "Settings": "master.cosim",
    "StepError": "master.errors",
    "System": "master.system",
    "load_fmu": "master.fmu",
    "run": "master.cosim",
}

__all__ = sorted(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
