"""A Python slave of this project as an FMI 3.0 Co-Simulation FMU (pythonfmu3); the semantics
are :mod:`orftpc_cosim.app.exported.forwarding`'s.

The package sources that the slave needs are bundled next to this file in ``resources/``; a
host Python that already imports them (the same version) uses its own.
"""

import os

from pythonfmu3 import (
    Boolean,
    Float64,
    Fmi3Causality,
    Fmi3Slave,
    Fmi3Status,
    Fmi3StepResult,
    Fmi3Variability,
)

try:  # inside the FMU: a module at the root of resources/, importable before the package
    from orftpc_sources import stable_sources
except ImportError:
    from orftpc_cosim.app.exported.sources import stable_sources

# the package from one folder per machine (numba's cache lives beside its sources), before
# anything of it is imported
stable_sources(os.path.dirname(os.path.abspath(__file__)))

from orftpc_cosim.app.exported.forwarding import Forwarding  # noqa: E402


class Block(Fmi3Slave, Forwarding):
    """The slave of ``resources/block.pkl`` behind the FMI 3 Co-Simulation interface."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        spec = self.load(self.resources)
        self.modelName = spec["model_name"]
        self.description = spec["description"]
        self.author = "orftpc-cosim " + spec["version"]
        self.time = 0.0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        for name, boolean, causality, variability, get, put, doc in self.variables(spec):
            kind = Boolean if boolean else Float64
            self.register_variable(kind(name, causality=getattr(Fmi3Causality, causality),
                                        variability=getattr(Fmi3Variability, variability),
                                        description=doc, getter=get, setter=put))

    def setup_experiment(self, start_time: float):
        """Keep the start time (the slave is set up when initialization ends).

        Parameters
        ----------
        start_time : float
            The experiment's start [s].
        """
        self.time_start = self.time = start_time

    def terminate(self):
        """End the slave's run (a worker it runs between samples ends with it)."""
        self.slave.terminate()

    def exit_initialization_mode(self):
        """Set the slave up at the start time."""
        self.start()

    def do_step(self, current_time: float, step_size: float):
        refused = self.advance(current_time, step_size)
        if refused:
            self.log(refused, Fmi3Status.error)
            return Fmi3StepResult(status=Fmi3Status.discard)
        self.time = current_time + step_size
        return Fmi3StepResult()
