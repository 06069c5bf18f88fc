"""The closed loop of one variant for other toolchains: every block an FMU, the loop an SSP.

``export_variant`` designs the variant's blocks exactly as ``orftpc-cosim run`` does
(:func:`~orftpc_cosim.app.runner.build_systems`) and writes them to a folder::

    Road.fmu  QuarterCar.fmu  SensorFaults.fmu  ORFTPCController.fmu  system.toml  system.ssp

The road, fault and controller slaves are pickled, designed, into the resources of a generic
pythonfmu (FMI 2) or pythonfmu3 (FMI 3) Co-Simulation FMU (:mod:`orftpc_cosim.app.exported`)
with the sources of this package beside them: the FMU only loads them. The plant FMU is the
scenario's, its parameters written as start values. The model descriptions are completed
(units, descriptions, the source scenario and the package version, ``InitialUnknowns``, and
``dependencies`` that declare the fault block and the controller direct feedthrough) so that
a master that honours them, ``cosim run``, reproduces ``orftpc-cosim run`` exactly.
"""

from __future__ import annotations

import json
import pickle
import shutil
import tempfile
import tomllib
import xml.etree.ElementTree as ET
import zipfile
from importlib import metadata
from pathlib import Path

from fmu_models import cached_fmu
from fmu_models.quarter_car_tables import START_VALUES
from master.outdir import claimed
from master.ssp_export import export_ssp
from orftpc_cosim.app.exported.sources import PACKAGES, sources_digest
from orftpc_cosim.app.runner import build_systems
from orftpc_cosim.app.scenario import BUILTIN_PLANTS, Scenario
from orftpc_cosim.control.solution import SOLVE_PATHS, STATUS_CODES
from orftpc_cosim.errors import ScenarioError
from orftpc_cosim.model.quarter_car import STATE_NAMES, STATE_UNITS

ROOT = Path(__file__).resolve().parents[2]
#: Component -> FMU file stem (the plant keeps its own: QuarterCar for the shipped one).
FMU_NAMES = {"road": "Road", "fault": "SensorFaults", "controller": "ORFTPCController"}
#: What an export writes (the patterns ``--overwrite`` may replace).
OUTPUTS = ["*.fmu", "system.toml", "system.ssp"]


def version() -> str:
    """The installed orftpc-cosim version."""
    try:
        return metadata.version("orftpc-cosim")
    except metadata.PackageNotFoundError:
        return "unknown"


def _variables(name: str, slave, sensors: list[str]) -> list[dict]:
    """The FMU variables of slave ``name``: causality, description, unit (and for parameters
    the slave attribute they tune)."""
    sensor_units = [STATE_UNITS.get(s, "") for s in sensors]

    def indexed(port: str) -> int:
        return int(port[port.index("[") + 1:-1]) - 1

    def describe(port: str, causality: str) -> tuple[str, str]:
        base = port.split("[")[0]
        if base == "w_ahead":
            return (f"road velocity z0' to hold over the step {indexed(port) + 1} steps after "
                    "the coming one (preview)", "m/s")
        if name == "road":
            return {"w": ("road velocity z0' held over the coming step", "m/s"),
                    "z0": ("road height", "m")}[port]
        if name == "fault":
            j = indexed(port)
            what = {"y_true": "true measurement", "y_f": "faulty measurement",
                    "f": "injected fault y_f - y_true"}[base]
            return f"{what} of sensor {j + 1} ({sensors[j]})", sensor_units[j]
        table = {
            "u": ("actuator force", "N"),
            "mpc_status": ("MPC status code: " + ", ".join(
                f"{code} {name}" for name, code in STATUS_CODES.items()), "1"),
            "mpc_solver": ("the solve that gave the gain: 0 none, " + ", ".join(
                f"{code} {name}" for name, code in SOLVE_PATHS.items()), "1"),
            "gamma": ("cost bound of the gain used (0 before the first certified solve)", "1"),
            "output_slack": ("how far the certified stroke bound lies beyond its limit", "m"),
            "w": ("road velocity (preview)", "m/s"),
        }
        if base in table and "[" not in port:
            return table[base]
        i = indexed(port)
        if base == "rho":
            return f"scheduling weight of vertex {i + 1}", "1"
        if base in ("xhat", "x"):
            what = "estimated state" if base == "xhat" else "true state"
            return f"{what} {STATE_NAMES[i]}", STATE_UNITS[STATE_NAMES[i]]
        if base in ("fhat", "y_f"):
            what = "estimated fault" if base == "fhat" else "measured output"
            return f"{what} of sensor {i + 1} ({sensors[i]})", sensor_units[i]
        return port, ""

    out = []
    for causality, ports in (("input", slave.inputs), ("output", slave.outputs)):
        for port in ports:
            desc, unit = describe(port, causality)
            out.append(dict(name=port, causality=causality, description=desc, unit=unit))
    for attr, (desc, unit, kind) in getattr(slave, "tunables", {}).items():
        out.append(dict(name=attr, causality="parameter", attribute=attr, description=desc,
                        unit=unit, type=kind))
    return out


def _patch(xml_text: bytes, variables: list[dict], feedthrough: bool, description: str,
           version_: str) -> bytes:
    """Units, ``UnitDefinitions``, descriptions, ``InitialUnknowns`` and the outputs'
    ``dependencies`` (every input for a feedthrough slave, none otherwise)."""
    root = ET.fromstring(xml_text)
    root.set("description", description)
    root.set("version", version_)
    fmi3 = root.get("fmiVersion", "").startswith("3")
    by_name = {v["name"]: v for v in variables}
    mv = root.find("ModelVariables")
    svs = list(mv)
    units = []
    inputs, outputs = [], []
    for index, sv in enumerate(svs, start=1):
        v = by_name.get(sv.get("name"))
        if v is None:
            continue
        ref = sv.get("valueReference") if fmi3 else str(index)
        (inputs if v["causality"] == "input" else outputs if v["causality"] == "output"
         else []).append(ref)
        typed = sv if fmi3 else next(iter(sv))
        if v.get("unit") and typed.tag in ("Real", "Float64"):
            typed.set("unit", v["unit"])
            if v["unit"] not in units:
                units.append(v["unit"])
    if units and root.find("UnitDefinitions") is None:
        defs = ET.Element("UnitDefinitions")
        for unit in units:
            ET.SubElement(defs, "Unit", name=unit)
        root.insert(list(root).index(root.find("CoSimulation")) + 1, defs)
    structure = root.find("ModelStructure")
    deps = " ".join(inputs) if feedthrough else ""
    if fmi3:
        for el in structure.findall("Output") + structure.findall("InitialUnknown"):
            el.set("dependencies", deps)
    else:
        outs = structure.find("Outputs")
        for el in (outs if outs is not None else []):
            el.set("dependencies", deps)
        if structure.find("InitialUnknowns") is None and outputs:
            init = ET.Element("InitialUnknowns")
            for ref in outputs:
                ET.SubElement(init, "Unknown", index=ref, dependencies=deps)
            structure.insert(list(structure).index(outs) + 1 if outs is not None else 0, init)
    ET.indent(root, space="\t")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def _rewrite(fmu: Path, target: Path, patch, extra: dict[str, str] | None = None) -> None:
    """Copy ``fmu`` to ``target`` with its ``modelDescription.xml`` passed through ``patch``
    and the ``extra`` files (archive name -> text) added."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = patch(data)
            dst.writestr(item, data)
        for name, text in (extra or {}).items():
            dst.writestr(name, text)


def host_needs(settings) -> str:
    """What the Python that runs a block FMU must have: numpy and scipy; clarabel and numba
    for an online or hybrid MPC (which carries its compiled program, no cvxpy; numba for the
    certificate, the interior-point solver and the hybrid MPC's reduced solver); clarabel
    for the preview MPC (its compiled program too, solved by Clarabel, no certificate).

    Parameters
    ----------
    settings : ORFTPCSettings or None
        The controller's settings; ``None`` for a block without (the faults, the road).
    """
    mpc = getattr(settings, "mpc", "")
    if mpc not in ("online", "hybrid", "preview"):
        return "numpy and scipy"
    if mpc == "preview":
        return "numpy, scipy and clarabel"
    return "numpy, scipy, clarabel and numba"


def _block_fmu(name: str, slave, sensors: list[str], sample: float | None, out: Path, *,
               fmi: int = 2, about: str = "") -> Path:
    """Build the block FMU of slave ``name`` into ``out``."""
    model = FMU_NAMES[name]
    variables = _variables(name, slave, sensors)
    needs = host_needs(getattr(getattr(slave, "controller", None), "settings", None))
    spec = dict(model_name=model, description=f"{about}: {name}; runs in the host's Python, "
                f"which needs {needs}", version=version(), sources=sources_digest(),
                slave=slave, sample=sample, variables=variables)
    script = Path(__file__).parent / "exported" / ("block.py" if fmi == 2 else "block3.py")
    with tempfile.TemporaryDirectory(prefix="orftpc_export_") as tmp:
        stage = Path(tmp) / "stage"
        stage.mkdir()
        module = f"orftpc_block{fmi}_{model.lower()}"
        shutil.copy(script, stage / f"{module}.py")
        (stage / "block.pkl").write_bytes(pickle.dumps(spec))
        shutil.copy(Path(__file__).parent / "exported" / "sources.py",
                    stage / "orftpc_sources.py")
        files = [stage / "block.pkl", stage / "orftpc_sources.py"]
        for pkg in PACKAGES:
            shutil.copytree(ROOT / pkg, stage / pkg,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
            files.append(stage / pkg)
        if fmi == 2:
            from pythonfmu.builder import FmuBuilder
        else:
            from pythonfmu3.builder import FmuBuilder
        built = FmuBuilder.build_FMU(stage / f"{module}.py", dest=Path(tmp) / "built",
                                     project_files=files, needsExecutionTool=False)
        target = out / f"{model}.fmu"
        feedthrough = bool(getattr(slave, "feedthrough", False)) and bool(slave.inputs)
        _rewrite(Path(built), target, lambda x: _patch(x, variables, feedthrough,
                                                       spec["description"], spec["version"]))
    return target


def _plant_fmu(scn: Scenario, base: Path, about: str, out: Path) -> Path:
    """The scenario's plant FMU. The shipped plants get the scenario's parameters as their
    start values: in the model description and in ``resources/start_values.json``, which
    they read, so that they start from what they declare. Another plant is copied as it is
    (its parameters go to ``system.toml`` and the SSP's bindings)."""
    ref = scn.plant_path(base)
    target = out / f"{Path(ref).stem}.fmu"
    if ref not in BUILTIN_PLANTS:
        shutil.copy(ref, target)
        return target
    starts = {k: float(v) for k, v in scn.parameters.items()}

    def patch(xml_text: bytes) -> bytes:
        root = ET.fromstring(xml_text)
        root.set("description", f"{about}: plant ({root.get('description') or ''})")
        for sv in root.find("ModelVariables"):
            if sv.get("name") in starts:
                sv.find("Real").set("start", repr(starts[sv.get("name")]))
        return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")

    _rewrite(cached_fmu(ref), target, patch,
             {f"resources/{START_VALUES}": json.dumps(starts, indent=1)})
    return target


def _toml(value) -> str:
    """A TOML literal of a start value (bool, int, float or str)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return json.dumps(value) if isinstance(value, str) else repr(value)


def _system_file(scn: Scenario, system, files: dict[str, str], out: Path) -> Path:
    """``system.toml``: the four FMUs (``files``: component -> file name), their connections
    (scalar) and the experiment."""
    lines = ["[experiment]", "start_time = 0.0", f"stop_time = {scn.stop_time!r}",
             f"step = {scn.Ts!r}", f'algorithm = "{scn.algorithm}"', ""]
    for name in system.components:
        lines += [f"[components.{name}]", f'fmu = "{files[name]}"']
        if name == "plant" and scn.parameters:
            values = ", ".join(f"{json.dumps(k)} = {_toml(v)}" for k, v in scn.parameters.items())
            lines.append(f"parameters = {{ {values} }}")
        lines.append("")
    for c in system.connections:
        lines += ["[[connections]]", f'from = "{c.source.component}.{c.source.variable}"',
                  f'to = "{c.target.component}.{c.target.variable}"', ""]
    path = out / "system.toml"
    path.write_text("\n".join(lines))
    tomllib.loads(path.read_text())
    return path


def export_variant(scn: Scenario, base: Path, variant: str, out: str | Path, fmi: int = 2,
                   overwrite: bool = False) -> Path:
    """Write the FMUs, ``system.toml`` and ``system.ssp`` of ``variant`` into ``out``.

    Parameters
    ----------
    scn : Scenario
        The scenario.
    base : Path
        Folder that relative plant paths are resolved against.
    variant : str
        The variant's name.
    out : str or Path
        Output folder (refused when it holds a previous export, unless ``overwrite``).
    fmi : int
        2 (pythonfmu) or 3 (pythonfmu3).
    overwrite : bool
        Replace a previous export.

    Raises
    ------
    ScenarioError
        For an unknown variant or one whose design fails (named), or ``fmi`` not 2 or 3.
    ConfigurationError
        For an output folder that holds a previous export (without ``overwrite``) or other
        files.
    """
    if fmi not in (2, 3):
        raise ScenarioError([f"--fmi {fmi} is not supported; expected 2 or 3"], scn.source)
    system = build_systems(scn, base, [variant])[variant]
    v = next(x for x in scn.variants if x.name == variant)
    about = (f"orftpc-cosim {version()} export of scenario {Path(scn.source).name}, "
             f"variant {variant}")
    with claimed(out, OUTPUTS, overwrite=overwrite) as folder:
        files = {}
        for name, comp in system.components.items():
            if name == "plant":
                files[name] = _plant_fmu(scn, base, about, folder).name
            else:
                sample = scn.Ts if name == "controller" else None
                files[name] = _block_fmu(name, comp, v.sensors, sample, folder, fmi=fmi,
                                         about=about).name
        system_file = _system_file(scn, system, files, folder)
        export_ssp(system_file, folder / "system.ssp")
    return folder
