"""A Python slave of this project as an FMI 3.0 Co-Simulation FMU (pythonfmu3); the semantics
are :mod:`fmu_models.forwarding`'s.

The package sources that the slave needs are bundled next to this file in ``resources/``; a
host Python that already imports them (the same version) uses its own.
"""

from functools import partial

from pythonfmu3 import (
    Boolean,
    Float64,
    Fmi3Causality,
    Fmi3Slave,
    Fmi3Status,
    Fmi3StepResult,
    Fmi3Variability,
)

from fmu_models.forwarding import Forwarding

CAUSALITY = {"input": Fmi3Causality.input, "output": Fmi3Causality.output,
             "parameter": Fmi3Causality.parameter}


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
        for v in spec["variables"]:
            self._register(v)

    def _register(self, v: dict) -> None:
        name, causality = v["name"], v["causality"]
        kind = Boolean if v.get("type") == "boolean" else Float64
        if causality == "input":
            getter, setter = partial(self.inputs.get, name), partial(self.set_input, name)
            variability = Fmi3Variability.continuous
        elif causality == "output":
            getter, setter = partial(self.output, name), None
            variability = Fmi3Variability.discrete if self.sample else Fmi3Variability.continuous
        else:
            getter = partial(getattr, self.slave, v["attribute"])
            setter = partial(setattr, self.slave, v["attribute"])
            variability = Fmi3Variability.tunable
        if kind is Boolean and variability is Fmi3Variability.continuous:
            variability = Fmi3Variability.discrete
        self.register_variable(kind(name, causality=CAUSALITY[causality],
                                    description=v.get("description"), getter=getter,
                                    setter=setter, variability=variability))

    def setup_experiment(self, start_time: float):
        self.time_start = self.time = start_time

    def exit_initialization_mode(self):
        self.start()

    def do_step(self, current_time: float, step_size: float):
        refused = self.advance(current_time, step_size)
        if refused:
            self.log(refused, Fmi3Status.error)
            return Fmi3StepResult(status=Fmi3Status.discard)
        self.time = current_time + step_size
        return Fmi3StepResult()
