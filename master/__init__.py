"""A generic co-simulation master: FMI 2/3 Co-Simulation FMUs and Python slaves, stepped
together with a fixed communication step (Jacobi or Gauss-Seidel).

It knows nothing about any particular domain.
"""

from master.component import Component, Port, PythonSlave
from master.cosim import Result, Settings, run
from master.errors import ConfigurationError, FMUError, MasterError, StepError
from master.fmu import load_fmu
from master.system import System

__all__ = ["Component", "ConfigurationError", "FMUError", "MasterError", "Port", "PythonSlave",
           "Result", "Settings", "StepError", "System", "load_fmu", "run"]
