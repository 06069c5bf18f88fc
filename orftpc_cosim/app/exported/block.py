"""A Python slave of this project as an FMI 2.0 Co-Simulation FMU (pythonfmu); the semantics
are :mod:`orftpc_cosim.app.exported.forwarding`'s.

The package sources that the slave needs are bundled next to this file in ``resources/``; a
host Python that already imports them (the same version) uses its own.
"""

import os

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

try:  # inside the FMU: a module at the root of resources/, importable before the package
    from orftpc_sources import stable_sources
except ImportError:
    from orftpc_cosim.app.exported.sources import stable_sources

# the package from one folder per machine (numba's cache lives beside its sources), before
# anything of it is imported
stable_sources(os.path.dirname(os.path.abspath(__file__)))

from orftpc_cosim.app.exported.forwarding import Forwarding  # noqa: E402


class Block(Fmi2Slave, Forwarding):
    """The slave of ``resources/block.pkl`` behind the FMI 2 Co-Simulation interface."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        spec = self.load(self.resources)
        self.modelName = spec["model_name"]
        self.description = spec["description"]
        self.author = "orftpc-cosim " + spec["version"]
        for name, boolean, causality, variability, get, put, doc in self.variables(spec):
            kind = Boolean if boolean else Real
            self.register_variable(kind(name, causality=getattr(Fmi2Causality, causality),
                                        variability=getattr(Fmi2Variability, variability),
                                        description=doc, getter=get, setter=put))

    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None):
        """Keep the start time (the slave is set up when initialization ends).

        Parameters
        ----------
        start_time : float
            The experiment's start [s].
        stop_time, tolerance : float, optional
            Unused: the slave's step is the importer's.
        """
        self.time_start = start_time

    def terminate(self):
        """End the slave's run (a worker it runs between samples ends with it)."""
        self.slave.terminate()

    def exit_initialization_mode(self):
        """Set the slave up at the start time."""
        self.start()

    def do_step(self, current_time: float, step_size: float) -> bool:
        refused = self.advance(current_time, step_size)
        if refused:
            self.log(refused, Fmi2Status.error)
        return refused is None
