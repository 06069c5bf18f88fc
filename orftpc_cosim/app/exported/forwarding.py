"""The FMI-version-independent half of the block FMUs (``block.py`` for FMI 2, ``block3.py``
for FMI 3): a designed :class:`master.component.PythonSlave`, loaded from the FMU's
``resources/block.pkl``, driven with the master's semantics (``master.component``):

* inputs set by the importer are collected and handed over in one ``set_inputs`` before the
  next output is read or the next step is taken, so a feedthrough slave (a sampled controller)
  samples once per communication point, from the inputs of that point;
* ``doStep(t, h)`` calls ``do_step(t, h)``; with a sample period ``Ts`` the step must be a
  multiple ``n Ts`` of it (else it is refused with a log message), and the slave samples
  ``n - 1`` more times inside it, the inputs held.
"""

import importlib
import math
import os
import pickle
from functools import partial

from orftpc_cosim.app.exported.sources import sources_digest


class Forwarding:
    """The slave of ``resources/block.pkl`` and the state of its FMU."""

    def load(self, resources: str) -> dict:
        """Read the spec, keep the slave; returns the spec (model name, variables, ...).

        Parameters
        ----------
        resources : str
            The FMU's unpacked ``resources`` folder (``block.pkl`` in it).
        """
        here = sources_digest()
        with open(os.path.join(resources, "block.pkl"), "rb") as f:
            spec = pickle.load(f)
        if spec["sources"] != here:
            where = next(iter(importlib.import_module("orftpc_cosim").__path__))
            raise RuntimeError(
                f"this FMU was exported by orftpc-cosim {spec['version']} (sources "
                f"{spec['sources'][:12]}), but this Python imports other sources of it "
                f"({where}, {here[:12]}); export again with this installation, or load the "
                "FMU in a Python without orftpc-cosim (it uses the sources it bundles)")
        self.slave = spec["slave"]
        self.sample = spec["sample"]
        self.inputs = {v["name"]: float(v.get("start", 0.0))
                       for v in spec["variables"] if v["causality"] == "input"}
        self.pending = False  # the first sample is taken when the inputs are first set
        self.outputs = None
        self.time_start = 0.0
        return spec

    def variables(self, spec: dict):
        """Each variable of the spec as ``(name, boolean, causality, variability, getter,
        setter, description)``, causality and variability by their FMI names (the same in FMI
        2 and 3): inputs are stored, outputs read from the slave (sampled ones discrete),
        parameters are the slave's attributes (tunable).

        Parameters
        ----------
        spec : dict
            The spec :meth:`load` returned.
        """
        for v in spec["variables"]:
            name, causality = v["name"], v["causality"]
            if causality == "input":
                getter, setter = partial(self.inputs.get, name), partial(self.set_input, name)
                variability = "continuous"
            elif causality == "output":
                getter, setter = partial(self.output, name), None
                variability = "discrete" if self.sample else "continuous"
            else:
                getter = partial(getattr, self.slave, v["attribute"])
                setter = partial(setattr, self.slave, v["attribute"])
                variability = "tunable"
            boolean = v.get("type") == "boolean"
            if boolean and variability == "continuous":  # only reals are continuous
                variability = "discrete"
            yield name, boolean, causality, variability, getter, setter, v.get("description")

    def set_input(self, name: str, value) -> None:
        """Store an input the importer set; it reaches the slave before the next output is
        read or the next step taken.

        Parameters
        ----------
        name : str
            The input.
        value : float
            Its value.
        """
        self.inputs[name] = float(value)
        self.pending = True

    def _flush(self) -> None:
        """Hand the inputs over (one sample of a feedthrough slave) if any was set."""
        if self.pending:
            self.pending = False
            self.slave.set_inputs(dict(self.inputs))
            self.outputs = None

    def output(self, name: str):
        """The slave's output ``name`` after the inputs set so far reached it.

        Parameters
        ----------
        name : str
            The output.
        """
        self._flush()
        if self.outputs is None:
            self.outputs = self.slave.get_outputs()
        return self.outputs[name]

    def start(self) -> None:
        """Set the slave up at the experiment's start time (leaving initialization)."""
        self.slave.setup(self.time_start)
        self.outputs = None

    def advance(self, t: float, h: float) -> str | None:
        """One communication step; the reason when it is refused, else ``None``.

        Parameters
        ----------
        t : float
            Its start time [s].
        h : float
            Its length [s]: with a sample period, a whole multiple of it.
        """
        self._flush()
        n = 1
        if self.sample:
            n = round(h / self.sample)
            if n < 1 or not math.isclose(n * self.sample, h, rel_tol=1e-9):
                return (f"communication step {h!r} s is not a multiple of the sample period "
                        f"Ts = {self.sample!r} s; expected k * {self.sample!r} s")
        dt = h / n
        for i in range(n):
            if i:  # a sample inside the communication step: the inputs are held
                self.slave.set_inputs(dict(self.inputs))
            self.slave.do_step(t + i * dt, dt)
        self.outputs = None
        return None
