"""Where an exported block FMU imports the package from: its bundled sources, copied once per
machine to a folder named by their digest (:func:`stable_sources`), and the digest a loading
FMU compares with the one it was exported with (:func:`sources_digest`).

Standard library only (and :func:`fmu_models.build.cache_dir`), run before anything of the
package is imported: the block scripts
(``block.py``, ``block3.py``) call :func:`stable_sources` first, from the copy of this file an
FMU carries at the root of its ``resources/`` (``orftpc_sources.py``).
"""

import hashlib
import importlib
import os
import shutil
import sys
import tempfile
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
    from fmu_models.build import cache_dir  # the FMUs' cache (fmu_models imports no further)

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

