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

import hashlib
import importlib
import math
import os
import pickle
import shutil
import sys
import tempfile
from functools import partial
from pathlib import Path

#: The packages whose sources an exported FMU bundles (the pickled slave's code).
PACKAGES = ("orftpc_cosim", "master", "fmu_models")


def sources_digest() -> str:
    """SHA-256 of the ``.py`` files of :data:`PACKAGES` as they are imported here: the
    export records it, and a loading FMU compares it, so that a pickled slave never meets
    other code than the one it was designed with."""
    return _digest([Path(next(iter(importlib.import_module(pkg).__path__)))
                    for pkg in PACKAGES])


def _digest(roots: list[Path]) -> str:
    """SHA-256 of the ``.py`` files below the package folders ``roots``, by relative path."""
    digest = hashlib.sha256()
    for root in roots:
        for f in sorted(root.rglob("*.py")):
            if "__pycache__" not in f.parts:
                digest.update(f.relative_to(root.parent).as_posix().encode())
                digest.update(f.read_bytes())
    return digest.hexdigest()


def stable_sources(resources: str) -> Path | None:
    """Make the packages bundled in ``resources`` importable from a per-user folder named by
    their digest (``<cache>/sources/<digest>``, the FMU cache of
    :func:`fmu_models.build.cache_dir`), copied there once, instead of from this FMU's
    unpacked resources, which an importer unpacks into a new temporary folder for every run.
    Code compiled and cached beside its sources (numba's, for the interior-point solver)
    then survives from run to run. Nothing changes where the host Python already imports
    the package, or where the FMU bundles no sources.

    Parameters
    ----------
    resources : str
        The FMU's unpacked ``resources`` folder.

    Returns
    -------
    Path or None
        The folder put first on ``sys.path``, or ``None`` when nothing changed.
    """
    bundled = [Path(resources) / pkg for pkg in PACKAGES]
    if "orftpc_cosim" in sys.modules or not all(p.is_dir() for p in bundled):
        return None
    from fmu_models.build import cache_dir

    target = cache_dir() / "sources" / _digest(bundled)
    if not target.is_dir():
        target.parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=".part-", dir=target.parent))
        for src in bundled:
            shutil.copytree(src, stage / src.name,
                            ignore=shutil.ignore_patterns("__pycache__"))
        try:
            os.rename(stage, target)  # complete or absent: never half a copy
        except OSError:  # another process copied it first
            shutil.rmtree(stage, ignore_errors=True)
    sys.path.insert(0, str(target))
    return target


class Forwarding:
    """The slave of ``resources/block.pkl`` and the state of its FMU."""

    def load(self, resources: str) -> dict:
        """Read the spec, keep the slave; returns the spec (model name, variables, ...)."""
        stable_sources(resources)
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
        parameters are the slave's attributes (tunable)."""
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
        self.inputs[name] = float(value)
        self.pending = True

    def _flush(self) -> None:
        """Hand the inputs over (one sample of a feedthrough slave) if any was set."""
        if self.pending:
            self.pending = False
            self.slave.set_inputs(dict(self.inputs))
            self.outputs = None

    def output(self, name: str):
        self._flush()
        if self.outputs is None:
            self.outputs = self.slave.get_outputs()
        return self.outputs[name]

    def start(self) -> None:
        self.slave.setup(self.time_start)
        self.outputs = None

    def advance(self, t: float, h: float) -> str | None:
        """One communication step; the reason when it is refused, else ``None``."""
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
