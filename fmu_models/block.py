"""A Python slave of this project as an FMI 2.0 Co-Simulation FMU (pythonfmu).

The FMU's ``resources/block.pkl`` holds the slave (a :class:`master.component.PythonSlave`,
designed at export: nothing is designed here) and the table of its variables; this class
forwards the FMI calls to it with the master's semantics (``master.component``):

* inputs set by ``fmi2SetReal`` are collected and handed over in one ``set_inputs`` before the
  next output is read or the next step is taken, so a feedthrough slave (a sampled controller)
  samples once per communication point, from the inputs of that point;
* ``fmi2DoStep(t, h)`` calls ``do_step(t, h)``; with a sample period ``Ts`` the step must be a
  multiple ``n Ts`` of it (else the step is discarded with a log message), and the slave
  samples ``n - 1`` more times inside it, the inputs held.

The package sources that the slave needs are bundled next to this file in ``resources/``; a
host Python that already imports them (the same version) uses its own.
"""

import math
import os
import pickle
from functools import partial

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

CAUSALITY = {"input": Fmi2Causality.input, "output": Fmi2Causality.output,
             "parameter": Fmi2Causality.parameter}


class Block(Fmi2Slave):
    """The slave of ``resources/block.pkl`` behind the FMI 2 Co-Simulation interface."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        with open(os.path.join(self.resources, "block.pkl"), "rb") as f:
            spec = pickle.load(f)
        self.modelName = spec["model_name"]
        self.description = spec["description"]
        self.author = "orftpc-cosim " + spec["version"]
        self.slave = spec["slave"]
        self.sample = spec["sample"]
        self.inputs = {v["name"]: float(v.get("start", 0.0))
                       for v in spec["variables"] if v["causality"] == "input"}
        self.pending = False  # the first sample is taken when the inputs are first set
        self.outputs = None
        self.time_start = 0.0
        for v in spec["variables"]:
            self._register(v)

    def _register(self, v: dict) -> None:
        name, causality = v["name"], v["causality"]
        kind = Boolean if v.get("type") == "boolean" else Real
        if causality == "input":
            getter, setter = partial(self.inputs.get, name), partial(self._set, name)
            variability = Fmi2Variability.continuous
        elif causality == "output":
            getter, setter = partial(self._output, name), None
            variability = (Fmi2Variability.discrete if self.sample or v.get("discrete")
                           else Fmi2Variability.continuous)
        else:
            getter = partial(getattr, self.slave, v["attribute"])
            setter = partial(setattr, self.slave, v["attribute"])
            variability = Fmi2Variability.tunable
        self.register_variable(kind(name, causality=CAUSALITY[causality],
                                    description=v.get("description"), getter=getter,
                                    setter=setter, variability=variability))

    def _set(self, name: str, value) -> None:
        self.inputs[name] = float(value)
        self.pending = True

    def _flush(self) -> None:
        """Hand the inputs over (one sample of a feedthrough slave) if any was set."""
        if self.pending:
            self.pending = False
            self.slave.set_inputs(dict(self.inputs))
            self.outputs = None

    def _output(self, name: str) -> float:
        self._flush()
        if self.outputs is None:
            self.outputs = self.slave.get_outputs()
        return self.outputs[name]

    def exit_initialization_mode(self):
        self.slave.setup(self.time_start)
        self.outputs = None

    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None):
        self.time_start = start_time

    def do_step(self, current_time: float, step_size: float) -> bool:
        self._flush()
        n = 1
        if self.sample:
            n = round(step_size / self.sample)
            if n < 1 or not math.isclose(n * self.sample, step_size, rel_tol=1e-9):
                self.log(f"communication step {step_size!r} s is not a multiple of the sample "
                         f"period Ts = {self.sample!r} s; expected k * {self.sample!r}",
                         Fmi2Status.error)
                return False
        h = step_size / n
        for i in range(n):
            if i:  # a sample inside the communication step: the inputs are held
                self.slave.set_inputs(dict(self.inputs))
            self.slave.do_step(current_time + i * h, h)
        self.outputs = None
        return True
