"""FMU components: :func:`load_fmu` reads an FMU and returns the component for its FMI
version and interface.

Layout (no module imports one that imports it back): :mod:`~master.fmu.variables` (ports,
aliases, plans), :mod:`~master.fmu.access` (typed ctypes accessors), :mod:`~master.fmu.base`
(the shared component), :mod:`~master.fmu.exchange` (Model Exchange integration),
:mod:`~master.fmu.fmi1`, :mod:`~master.fmu.fmi2` and :mod:`~master.fmu.fmi3` (the
version-specific calls).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

from fmpy import read_model_description
from fmpy.model_description import ValidationError

from master.component import Value
from master.errors import ConfigurationError, FMUError
from master.fmu.base import FMUComponent

INTERFACES = ("co-simulation", "model-exchange")


def load_fmu(name: str, path: str | os.PathLike,
             start_values: Mapping[str, Value] | None = None, *,
             interface: str | None = None, solver: str | None = None,
             rtol: float | None = None, max_step: float | None = None,
             fmu_log: bool = False) -> FMUComponent:
    """Read an FMU and return its component.

    Parameters
    ----------
    name : str
        Instance name in the system.
    path : path-like
        The ``.fmu`` file.
    start_values : mapping, optional
        Parameter and input values set before initialization, checked against the types.
    interface : {"co-simulation", "model-exchange"}, optional
        Which interface to use; default Co-Simulation where the FMU offers it, else Model
        Exchange.
    solver, rtol, max_step : optional
        Model Exchange integration (:mod:`master.fmu.exchange`): ``"cvode"`` (default) or
        ``"euler"``, CVode's relative tolerance (default 1e-5), the largest internal step.
    fmu_log : bool
        Turn the FMU's debug logging on and echo its log to stderr.

    Problems fmpy's validation finds in a readable model description do not stop the load;
    they are kept in the component's ``validation_problems``.

    Raises
    ------
    FMUError
        If the file is missing or not a readable FMU, if it offers neither Co-Simulation nor
        Model Exchange (or not the one asked for), or its FMI version is unsupported.
    ConfigurationError
        For start values the FMU does not have or of the wrong type, solver settings that do
        not apply or are invalid.
    """
    path = Path(path)
    if not path.is_file():
        raise FMUError(f"FMU file {str(path)!r} for component {name!r} does not exist")
    problems: list[str] = []
    try:
        try:
            md = read_model_description(str(path), validate=True)
        except ValidationError as e:  # readable but not schema-clean: load it, keep the problems
            problems = list(e.problems)
            md = read_model_description(str(path), validate=False)
    except Exception as e:  # noqa: BLE001 - fmpy raises several types for a corrupt archive
        raise FMUError(f"FMU file {str(path)!r} for component {name!r} cannot be read: {e}") \
            from None
    offered = [k for k, v in (("co-simulation", md.coSimulation),
                              ("model-exchange", md.modelExchange)) if v is not None]
    if interface is not None and interface not in INTERFACES:
        raise ConfigurationError(f"component {name!r}: interface {interface!r} is unknown; "
                                 f"expected one of {list(INTERFACES)}")
    chosen = interface or (offered[0] if offered else None)
    if chosen not in offered:
        extra = ["scheduled execution"] if getattr(md, "scheduledExecution", None) else []
        raise FMUError(f"FMU {path.name} for component {name!r} offers "
                       f"{' and '.join(offered + extra) or 'no interface'}; expected "
                       f"{chosen or 'co-simulation or model-exchange'}")
    if md.fmiVersion == "1.0":
        from master.fmu import fmi1 as version
        classes = (version.FMI1Slave, version.FMI1Model)
    elif md.fmiVersion.startswith("2."):
        from master.fmu import fmi2 as version
        classes = (version.FMI2Slave, version.FMI2Model)
    elif md.fmiVersion.startswith("3."):
        from master.fmu import fmi3 as version
        classes = (version.FMI3Slave, version.FMI3Model)
    else:
        raise FMUError(f"FMU {path.name} for component {name!r} is FMI {md.fmiVersion}; "
                       "expected FMI 1.0, 2.0 or 3.0")
    options = {k: v for k, v in (("solver", solver), ("rtol", rtol), ("max_step", max_step))
               if v is not None}
    if chosen == "co-simulation":
        if options:
            raise ConfigurationError(f"component {name!r}: {', '.join(options)} apply to "
                                     "Model Exchange; this FMU runs as co-simulation "
                                     "(set interface = \"model-exchange\")")
        component = classes[0](name, path, md, start_values, fmu_log=fmu_log)
    else:
        component = classes[1](name, path, md, start_values, fmu_log=fmu_log)
        component.configure(**options)
    component.validation_problems = problems
    return component


__all__ = ["INTERFACES", "FMUComponent", "load_fmu"]
