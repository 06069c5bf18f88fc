"""Build the C FMUs of ``tests/c_fmus`` with the system C compiler.

Each model is a C source and a model description written for the tests, not by this project's
FMU tooling: ``probe1`` (FMI 1.0), ``probe2`` (FMI 2.0) and ``probe3`` (FMI 3.0) carry
aliases (FMI 1.0's negated ones among them), every variable type of their FMI version, a
state event, a time event and a termination request. The build
compiles against the FMI headers fmpy ships (``fmpy/c-code``); FMI functions a model does not
implement are weak stubs returning ``fmiError``, so fmpy finds every symbol it looks up.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy

HERE = Path(__file__).parent / "c_fmus"
HEADERS = Path(fmpy.__file__).parent / "c-code"


def compiler() -> str | None:
    """The system C compiler, ``None`` where there is none."""
    return shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")


def _stubs(version: int, ident: str) -> str:
    header = (HEADERS / f"fmi{version}Functions.h").read_text()
    if version == 1:  # FMI 1.0 prefixes every function with the model identifier
        names = [f"{ident}_fmi{n}" for n in re.findall(r"\bfmi1(\w+)TYPE\b", header)]
    else:
        names = re.findall(rf"^#define (fmi{version}[A-Z]\w+)\s+fmi{version}FullName", header,
                           re.M)
    # weak: the model's own definitions win at link time
    return "".join(f"__attribute__((weak)) int {n}(void) {{ return 3; }}\n" for n in names)


def build_c_fmu(name: str, dest: Path, interfaces: tuple[str, ...] = ("ModelExchange",
                                                                     "CoSimulation")) -> Path:
    """Compile ``c_fmus/<name>.c`` and zip it with its model description into ``dest``.

    ``interfaces`` chooses which of Model Exchange and Co-Simulation the model description
    offers (the binary implements both; an FMI 1.0 description offers one). Returns the
    ``.fmu`` path.
    """
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler")
    ident = name[0].upper() + name[1:]
    version = int(name[-1])
    source = (HERE / f"{name}.c").read_text()
    work = Path(dest) / f"{name}-{'-'.join(i[0] for i in interfaces)}"
    shutil.rmtree(work, ignore_errors=True)
    platform = fmpy.platform if version < 3 else fmpy.platform_tuple
    (work / "binaries" / platform).mkdir(parents=True)
    (work / "sources").mkdir()
    (work / "sources" / f"{name}.c").write_text(source)
    (work / "sources" / "stubs.c").write_text(_stubs(version, ident))
    extra = ' canHandleVariableCommunicationStepSize="true"'
    if version == 3:
        extra += ' providesIntermediateUpdate="false"'
    elements = "\n  ".join(f'<{i} modelIdentifier="{ident}"'
                           f'{extra if i == "CoSimulation" else ""}/>' for i in interfaces)
    if version == 1:  # Co-Simulation is an Implementation element; Model Exchange is none
        elements = ('<Implementation><CoSimulation_StandAlone><Capabilities '
                    'canHandleVariableCommunicationStepSize="true" canHandleEvents="true"/>'
                    '</CoSimulation_StandAlone></Implementation>'
                    if interfaces == ("CoSimulation",) else "")
    xml = (HERE / f"{name}.xml").read_text().replace("@INTERFACES@", elements)
    (work / "modelDescription.xml").write_text(xml)
    lib = work / "binaries" / platform / f"{ident}{fmpy.sharedLibraryExtension}"
    subprocess.run([cc, "-shared", "-fPIC", "-O2", f"-I{HEADERS}", str(work / "sources" /
                    f"{name}.c"), str(work / "sources" / "stubs.c"), "-o", str(lib), "-lm"],
                   check=True, capture_output=True, text=True)
    fmu = Path(dest) / f"{ident}-{'-'.join(i[0] for i in interfaces)}.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        for f in sorted(work.rglob("*")):
            if f.is_file():
                z.write(f, f.relative_to(work).as_posix())
    return fmu
