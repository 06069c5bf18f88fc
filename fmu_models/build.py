"""Build the shipped plant FMUs with pythonfmu and complete their model description.

pythonfmu writes no ``InitialUnknowns`` and no units; :func:`patch_model_description` adds both,
so that the FMU passes ``fmpy validate`` with no problem reported. The FMU is built without the
external-tool requirement (``needsExecutionTool="false"``) so that other importers accept it.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: FMU model name -> (script, extra project files inside resources/)
FMU_SOURCES: dict[str, tuple[str, tuple[str, ...]]] = {
    "QuarterCar": ("quarter_car.py", ("quarter_car_tables.py",)),
    "LinearQuarterCar": ("linear_quarter_car.py", ("quarter_car.py", "quarter_car_tables.py")),
}


def _units() -> dict[str, str]:
    """Variable name -> unit, from :mod:`fmu_models.quarter_car_tables`."""
    from fmu_models import quarter_car_tables as qc

    units = {p[0]: p[2] for p in qc.PARAMETERS}
    for table in (qc.STATES, qc.OUTPUTS, qc.INPUTS):
        units.update({v[0]: v[1] for v in table})
    return units


def patch_model_description(xml_text: bytes, units: dict[str, str]) -> bytes:
    """Add ``ModelStructure/InitialUnknowns``, ``UnitDefinitions`` and ``unit`` attributes.

    Parameters
    ----------
    xml_text : bytes
        The ``modelDescription.xml`` pythonfmu wrote.
    units : dict
        Variable name -> unit string.

    Returns
    -------
    bytes
        The completed model description.
    """
    root = ET.fromstring(xml_text)
    variables = root.find("ModelVariables").findall("ScalarVariable")
    used = []
    for sv in variables:
        unit = units.get(sv.get("name"))
        real = sv.find("Real")
        if unit and real is not None:
            real.set("unit", unit)
            if unit not in used:
                used.append(unit)
    if used and root.find("UnitDefinitions") is None:
        unit_defs = ET.Element("UnitDefinitions")
        for unit in used:
            ET.SubElement(unit_defs, "Unit", name=unit)
        position = list(root).index(root.find("CoSimulation")) + 1
        root.insert(position, unit_defs)
    structure = root.find("ModelStructure")
    if structure.find("InitialUnknowns") is None:
        initial = ET.SubElement(structure, "InitialUnknowns")
        for index, sv in enumerate(variables, start=1):
            if sv.get("causality") == "output" and sv.get("initial") != "exact":
                ET.SubElement(initial, "Unknown", index=str(index))
        if len(initial) == 0:
            structure.remove(initial)
    ET.indent(root, space="\t")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def build_fmu(name: str, out_dir: str | os.PathLike) -> Path:
    """Build the shipped FMU ``name`` into ``out_dir`` and return the path of the ``.fmu``.

    Parameters
    ----------
    name : str
        One of :data:`FMU_SOURCES` (``"QuarterCar"``, ``"LinearQuarterCar"``).
    out_dir : path-like
        Folder to write ``<name>.fmu`` into (created if missing).

    Raises
    ------
    KeyError
        If ``name`` is not a shipped FMU.
    """
    if name not in FMU_SOURCES:
        raise KeyError(f"FMU {name!r} is not shipped; expected one of {sorted(FMU_SOURCES)}")
    script, extra = FMU_SOURCES[name]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{name}.fmu"
    from pythonfmu.builder import FmuBuilder

    with tempfile.TemporaryDirectory(prefix="orftpc_fmu_") as tmp:
        built = FmuBuilder.build_FMU(
            HERE / script, dest=tmp, project_files=[HERE / f for f in extra],
            needsExecutionTool=False,
        )
        patched = Path(tmp) / "patched.fmu"
        units = _units()
        with zipfile.ZipFile(built) as src, zipfile.ZipFile(patched, "w",
                                                           zipfile.ZIP_DEFLATED) as dst:
            for item in src.infolist():
                data = src.read(item.filename)
                if item.filename == "modelDescription.xml":
                    data = patch_model_description(data, units)
                dst.writestr(item, data)
        shutil.move(patched, target)
    return target


def _source_digest(name: str) -> str:
    script, extra = FMU_SOURCES[name]
    import pythonfmu  # here, not at import: the cache's folder is read without pythonfmu

    digest = hashlib.sha256(pythonfmu.__version__.encode())
    for file in (script, *extra, "build.py"):
        digest.update((HERE / file).read_bytes())
    return digest.hexdigest()[:16]


def cache_dir() -> Path:
    """The FMU cache: ``$ORFTPC_COSIM_CACHE``, else ``$XDG_CACHE_HOME/orftpc-cosim``."""
    root = os.environ.get("ORFTPC_COSIM_CACHE")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(xdg) / "orftpc-cosim"


def cached_fmu(name: str) -> Path:
    """Path of the shipped FMU ``name``, built into the cache on first use.

    The cache key is a hash of the FMU's sources and the pythonfmu version, so editing a source
    rebuilds the FMU on its next use.

    Raises
    ------
    OSError
        When the FMU cannot be built or stored (a full disk): naming the FMU and the folder.
    """
    folder = cache_dir() / f"{name}-{_source_digest(name)}"
    path = folder / f"{name}.fmu"
    if not path.exists():
        try:
            with tempfile.TemporaryDirectory(prefix="orftpc_fmu_build_") as tmp:
                built = build_fmu(name, tmp)
                folder.mkdir(parents=True, exist_ok=True)
                shutil.move(built, path)  # atomic within one file system, near enough elsewhere
        except OSError as e:
            raise OSError(e.errno, f"the {name} FMU cannot be built into {str(folder)!r}: "
                                   f"{e.strerror or e}") from None
    return path
