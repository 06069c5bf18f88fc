"""orftpc-cosim export: the closed loop as FMUs and an SSP, checked against the in-process run,
against fmpy's own SSP simulator and validator, and with bad input."""

import json
import os
import pickle
import subprocess
import sys
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fmpy import read_model_description
from fmpy.ssp.simulation import simulate_ssp
from fmpy.validation import validate_fmu

from master.cli import main as cosim
from orftpc_cosim.app.cli import main as orftpc
from orftpc_cosim.app.export import export_variant, version
from orftpc_cosim.app.runner import run_scenario
from orftpc_cosim.app.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "examples" / "paper.toml"
#: The online and hybrid variants over the first 1.5 s (the bump and the first half second of
#: the fault) keep the suite short; the offline one runs the whole scenario. The hybrid one
#: ahead runs its worker thread inside the exported FMU; the preview MPC's road block outputs
#: the preview, its controller solves its compiled program inside the FMU.
CASES = {"dynamic_fault_offline": 4.0, "dynamic_fault": 1.5, "dynamic_fault_hybrid": 1.5,
         "dynamic_fault_hybrid_ahead": 1.5, "dynamic_fault_preview_mpc": 1.5}


def scenario(stop_time: float):
    scn = load_scenario(PAPER)
    return replace(scn, stop_time=stop_time)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The in-process run of each case (orftpc-cosim run)."""
    traces = {}
    for variant, stop in CASES.items():
        res = run_scenario(scenario(stop), None, PAPER.parent, progress=False, variants=[variant])
        traces[variant] = res.traces[variant]
    return traces


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    """Each case exported with FMI 2 and FMI 3."""
    out = {}
    for variant, stop in CASES.items():
        for fmi in (2, 3):
            folder = tmp_path_factory.mktemp(f"{variant}-fmi{fmi}")
            out[variant, fmi] = export_variant(scenario(stop), PAPER.parent, variant, folder,
                                               fmi=fmi, overwrite=True)
    return out


def cosim_run(system: Path, out: Path, *extra: str) -> pd.DataFrame:
    assert cosim(["run", str(system), "--out", str(out), *extra]) == 0
    return pd.read_csv(out / "trace.csv")


def worst(ref: pd.DataFrame, cand: pd.DataFrame) -> float:
    """Largest difference over every signal, relative to the signal's range (at least 1)."""
    assert list(ref.columns) == list(cand.columns) and len(ref) == len(cand)
    d = (ref - cand).abs().max() / np.maximum(1.0, ref.max() - ref.min())
    return float(d.max())


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("variant", list(CASES))
def test_the_ssp_reproduces_the_in_process_run(reference, exports, tmp_path, variant, fmi):
    trace = cosim_run(exports[variant, fmi] / "system.ssp", tmp_path / "run")
    assert len(trace) == round(CASES[variant] / 0.01) + 1
    assert worst(reference[variant], trace) <= 1e-9
    # the loop is closed: the controller acts (not a vacuous agreement of zeros)
    assert trace["controller.u"].abs().max() > 100.0


def test_fmpy_simulate_ssp_agrees_with_a_master_without_feedthrough(tmp_path):
    """fmpy's simulate_ssp (FMI 2) labels each row with the start of its step and resolves no
    direct feedthrough: its row k is our row k + 1 of ``cosim run --no-feedthrough`` (and its
    clock, summed step by step, takes one step more: 401 rows to 4 s). With feedthrough
    resolved (the in-process semantics) fmpy's loop is two steps late.

    The offline controller of the earlier defaults (examples/paper_untuned.toml): the tuned
    one's levels, a sample late in a loop without feedthrough, grow the two tools' rounding
    differences (1e-11 at 2 s) to 0.6 of a signal's range by 4 s, which no comparison to
    1e-9 survives; in-process, and through the SSP with feedthrough, the tuned one is
    compared above."""
    untuned = ROOT / "examples" / "paper_untuned.toml"
    folder = export_variant(load_scenario(untuned), untuned.parent, "dynamic_fault_offline",
                            tmp_path / "fmus", fmi=2, overwrite=True)
    plain = cosim_run(folder / "system.ssp", tmp_path / "plain", "--no-feedthrough")
    r = simulate_ssp(str(folder / "system.ssp"), stop_time=4.0, step_size=0.01)
    assert len(r) == len(plain)
    names = [c for c in plain.columns if c != "time"]
    ours = plain[names].iloc[1:].reset_index(drop=True)
    theirs = pd.DataFrame({n: r[n][:-1] for n in names})
    assert worst(ours, theirs) <= 1e-9
    resolved = cosim_run(folder / "system.ssp", tmp_path / "resolved")
    assert (theirs["controller.u"] - resolved["controller.u"].iloc[1:].to_numpy()).abs().max() \
        > 100.0


@pytest.mark.parametrize("fmi", [2, 3])
def test_every_exported_fmu_validates_and_describes_itself(exports, fmi):
    folder = exports["dynamic_fault_offline", fmi]
    fmus = sorted(folder.glob("*.fmu"))
    assert [f.stem for f in fmus] == ["ORFTPCController", "QuarterCar", "Road", "SensorFaults"]
    for fmu in fmus:
        assert validate_fmu(str(fmu)) == [], fmu.name
        md = read_model_description(str(fmu))
        assert "paper.toml" in md.description and version() in md.description
        assert "dynamic_fault_offline" in md.description
    md = read_model_description(str(folder / "ORFTPCController.fmu"))
    assert md.fmiVersion.startswith(str(fmi))
    by_name = {v.name: v for v in md.modelVariables}
    assert by_name["u"].unit == "N" and by_name["xhat[3]"].unit == "m"
    assert by_name["y_f[2]"].unit == "m/s" and by_name["y_f[1]"].causality == "input"
    assert all(v.description for v in md.modelVariables if v.causality != "independent")
    assert by_name["u_limit"].causality == "parameter"
    assert "numpy and scipy" in md.description
    # the outputs declare their direct feedthrough, which the master reads
    assert all({d.name for d in out.dependencies} == {"y_f[1]", "y_f[2]"} for out in md.outputs)
    road = read_model_description(str(folder / "Road.fmu"))
    assert all(out.dependencies == [] for out in road.outputs)
    plant = read_model_description(str(folder / "QuarterCar.fmu"))
    assert {v.name: v.start for v in plant.modelVariables}["Ns"] == "200000.0"


def test_the_online_controller_says_it_needs_clarabel_and_numba(exports):
    md = read_model_description(str(exports["dynamic_fault", 2] / "ORFTPCController.fmu"))
    assert md.description.endswith("numpy, scipy, clarabel and numba")  # the scenario's ipm


def test_the_host_needs_numba_with_the_online_and_hybrid_mpc():
    """Numba for the online MPC's compiled certificate, whatever its solver, and the hybrid's
    reduced solver; not for the offline table nor the preview MPC."""
    from dataclasses import replace

    from orftpc_cosim.app.export import host_needs
    from orftpc_cosim.control.settings import ORFTPCSettings

    online = ORFTPCSettings(mpc="online", solver="clarabel")
    assert host_needs(online) == "numpy, scipy, clarabel and numba"
    assert host_needs(replace(online, solver="ipm")) == "numpy, scipy, clarabel and numba"
    assert host_needs(ORFTPCSettings(mpc="online")) == host_needs(replace(online, solver="ipm"))
    assert host_needs(replace(online, mpc="offline", solver="ipm")) == "numpy and scipy"
    assert host_needs(replace(online, mpc="hybrid")) == "numpy, scipy, clarabel and numba"
    assert host_needs(replace(online, mpc="preview")) == "numpy, scipy and clarabel"
    assert host_needs(None) == "numpy and scipy"


def test_the_tunable_parameters_act(exports, tmp_path):
    """u_limit saturates u, enabled = false turns it off (start values through cosim)."""
    folder = exports["dynamic_fault_offline", 2]
    text = (folder / "system.toml").read_text().replace('fmu = "', f'fmu = "{folder}/').replace(
        'ORFTPCController.fmu"', 'ORFTPCController.fmu"\nparameters = { u_limit = 300.0 }')
    (tmp_path / "limited.toml").write_text(text)
    limited = cosim_run(tmp_path / "limited.toml", tmp_path / "limited")
    assert limited["controller.u"].abs().max() == pytest.approx(300.0)
    (tmp_path / "off.toml").write_text(text.replace("u_limit = 300.0", "enabled = false"))
    off = cosim_run(tmp_path / "off.toml", tmp_path / "off")
    assert off["controller.u"].abs().max() == 0.0
    assert off["controller.xhat[3]"].abs().max() > 1e-3  # the observer keeps running


CHECK = """
import pickle, sys, zipfile
for name in sys.argv[2:]:
    sys.modules[name] = None  # importing it raises ImportError
with zipfile.ZipFile(sys.argv[1]) as z:
    spec = pickle.loads(z.read("resources/block.pkl"))
slave = spec["slave"]
slave.set_inputs({"y_f[1]": 0.01, "y_f[2]": 0.02})
print(slave.get_outputs()["u"])
"""


def test_the_controllers_load_with_what_their_model_description_names(exports):
    """The designed controllers unpickle and sample with what the host needs
    (:func:`host_needs`) and nothing else of the package's: the offline one with cvxpy,
    clarabel, pandas and fmpy unimportable, the online (ipm) and hybrid ones with cvxpy, pandas
    and fmpy unimportable, the preview one with cvxpy, numba, pandas and fmpy unimportable;
    with numba blocked too, the online one fails naming numba, and the preview one without
    clarabel fails naming clarabel."""
    def sample(variant: str, *blocked: str) -> subprocess.CompletedProcess:
        fmu = exports[variant, 2] / "ORFTPCController.fmu"
        return subprocess.run([sys.executable, "-c", CHECK, str(fmu), *blocked],
                              capture_output=True, text=True, cwd=ROOT)

    for variant, blocked in (("dynamic_fault_offline", ("cvxpy", "clarabel", "pandas", "fmpy")),
                             ("dynamic_fault", ("cvxpy", "pandas", "fmpy")),
                             ("dynamic_fault_hybrid", ("cvxpy", "pandas", "fmpy")),
                             ("dynamic_fault_preview_mpc",
                              ("cvxpy", "numba", "pandas", "fmpy"))):
        r = sample(variant, *blocked)
        assert r.returncode == 0, r.stderr
        assert abs(float(r.stdout)) > 0.0
    r = sample("dynamic_fault", "cvxpy", "numba")
    assert r.returncode != 0 and "numba" in r.stderr.splitlines()[-1]
    r = sample("dynamic_fault_preview_mpc", "clarabel")
    assert r.returncode != 0 and "clarabel" in r.stderr.splitlines()[-1]


def test_the_fmu_bundles_the_package_sources(exports):
    with zipfile.ZipFile(exports["dynamic_fault_offline", 3] / "SensorFaults.fmu") as z:
        names = z.namelist()
        spec = pickle.loads(z.read("resources/block.pkl"))
    for module in ("orftpc_cosim/blocks/faults.py", "master/component.py",
                   "orftpc_cosim/app/exported/forwarding.py"):
        assert f"resources/{module}" in names
    assert spec["sample"] is None and spec["model_name"] == "SensorFaults"


# ----- bad input ----------------------------------------------------------------------------
def test_unknown_variant_is_named(tmp_path, capsys):
    assert orftpc(["export", str(PAPER), "--variant", "nope", "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'nope'" in err and "dynamic_fault" in err
    assert "Traceback" not in err


def test_a_variant_whose_design_fails_is_named(tmp_path, capsys):
    text = PAPER.read_text() + """
[[variants]]
name = "impossible"
observer = "dynamic-fault"
mpc = "offline"
lyapunov = "common"
offline_state = [-0.025, 0.94, -0.052, 0.2]
stroke_limit = 0.001
output_form = "hard"
"""
    scn = tmp_path / "impossible.toml"
    scn.write_text(text)
    assert orftpc(["export", str(scn), "--variant", "impossible", "--out",
                   str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "variant 'impossible'" in err and "level 1" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").glob("*.fmu"))


def test_an_existing_export_is_refused_without_overwrite(exports, capsys):
    folder = exports["dynamic_fault_offline", 2]
    args = ["export", str(PAPER), "--variant", "dynamic_fault_offline", "--out", str(folder)]
    assert orftpc(args) == 1
    err = capsys.readouterr().err
    assert "--overwrite" in err and str(folder) in err


@pytest.mark.parametrize("fmi", [2, 3])
def test_a_step_that_is_not_a_multiple_of_ts_is_refused_by_the_fmu(exports, tmp_path, capsys,
                                                                   fmi):
    folder = exports["dynamic_fault_offline", fmi]
    rc = cosim(["run", str(folder / "system.ssp"), "--out", str(tmp_path / "r"),
                "--step", "0.015", "--stop-time", "0.3"])
    assert rc == 1
    err = capsys.readouterr().err
    assert "not a multiple of the sample period Ts = 0.01" in err and "controller" in err
    meta = json.loads((tmp_path / "r" / "trace.meta.json").read_text())
    assert meta["ended"].startswith("failed at t=0")


def test_a_step_of_several_samples_samples_inside_it(exports, tmp_path):
    """h = 2 Ts: the controller samples twice per step (the second from held inputs)."""
    folder = exports["dynamic_fault_offline", 2]
    trace = cosim_run(folder / "system.ssp", tmp_path / "r", "--step", "0.02")
    assert len(trace) == 201 and trace["controller.u"].abs().max() > 100.0


def test_the_readme_example_steps_the_fmus_by_hand(exports, tmp_path, monkeypatch):
    """The FMPy example of docs/export.md, run as printed, in a folder holding the export as
    fmus/: it prints what the doc says, and leaves no extracted FMU in the temp folder."""
    section = (ROOT / "docs" / "export.md").read_text()
    code = section[section.index("```python") + len("```python"):]
    code = code[:code.index("```")]
    printed = section[section.index("<!-- results:fmpy_example -->"):]
    printed = printed.split("```")[1].strip()
    # the example uses the whole-scenario offline export (4 s; it runs only 3 s of it)
    (tmp_path / "fmus").symlink_to(exports["dynamic_fault_offline", 2])
    monkeypatch.chdir(tmp_path)
    temp = tmp_path / "temp"
    temp.mkdir()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "TMPDIR": str(temp)})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == printed
    assert not list(temp.iterdir())


def test_another_plant_keeps_its_own_name_and_parameters(tmp_path):
    """examples/linear_plant.toml (the shipped linear plant, a parameter set in the scenario):
    the plant FMU keeps its name, its start values carry the scenario's parameters, and the
    exported loop reproduces the in-process run."""
    text = (ROOT / "examples" / "linear_plant.toml").read_text()
    assert "[plant]" in text
    text = text.replace("[plant]", "[plant]\nparameters = { ms = 1100.0 }", 1)
    src = tmp_path / "linear.toml"
    src.write_text(text)
    scn = replace(load_scenario(src), stop_time=1.0)
    folder = export_variant(scn, ROOT / "examples", "dynamic_fault_offline", tmp_path / "out")
    assert sorted(f.name for f in folder.glob("*.fmu")) == [
        "LinearQuarterCar.fmu", "ORFTPCController.fmu", "Road.fmu", "SensorFaults.fmu"]
    fmu = str(folder / "LinearQuarterCar.fmu")
    md = read_model_description(fmu)
    assert {v.name: v.start for v in md.modelVariables}["ms"] == "1100.0"
    # the FMU starts from what it declares (fmpy sets no start value here)
    from fmpy import extract, instantiate_fmu
    plant = instantiate_fmu(extract(fmu), md)
    plant.setupExperiment(startTime=0.0)
    plant.enterInitializationMode()
    plant.exitInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    assert plant.getReal([vr["ms"], vr["mus"]]) == [1100.0, 114.0]
    plant.terminate()
    plant.freeInstance()
    ref = run_scenario(scn, None, ROOT / "examples", progress=False,
                       variants=["dynamic_fault_offline"]).traces["dynamic_fault_offline"]
    assert worst(ref, cosim_run(folder / "system.ssp", tmp_path / "run")) <= 1e-9


def test_an_fmu_exported_from_other_sources_says_so(exports, tmp_path, capsys):
    """The pickled slave is tied to the code it was designed with: an FMU whose recorded
    sources differ from the ones the host imports refuses to instantiate, naming both."""
    folder = tmp_path / "stale"
    folder.mkdir()
    for f in exports["dynamic_fault_offline", 2].glob("*.fmu"):
        target = folder / f.name
        with zipfile.ZipFile(f) as src, zipfile.ZipFile(target, "w") as dst:
            for item in src.infolist():
                data = src.read(item.filename)
                if item.filename == "resources/block.pkl":
                    spec = pickle.loads(data)
                    spec["sources"] = "0" * 64
                    data = pickle.dumps(spec)
                dst.writestr(item, data)
    (folder / "system.toml").write_text(
        (exports["dynamic_fault_offline", 2] / "system.toml").read_text())
    rc = cosim(["run", str(folder / "system.toml"), "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert rc == 1 and "export again" in err and "000000000000" in err


INSTANTIATE = """
import sys
from fmpy import extract, instantiate_fmu, read_model_description
fmu = sys.argv[1]
inst = instantiate_fmu(extract(fmu), read_model_description(fmu))
print(next(iter(sys.modules["orftpc_cosim"].__path__)))
inst.terminate()
"""  # no freeInstance: pythonfmu's unload can abort the process (PythonFMU issue 228)


def test_an_exported_controller_imports_its_sources_from_one_folder_per_machine(exports,
                                                                              tmp_path):
    """An exported controller in two fresh processes outside the checkout: both import the
    sources the FMU bundles from the same per-user folder named by their digest, not from the
    new temporary folder each process unpacks the FMU to; numba caches compiled code beside
    its sources, so an ipm controller compiles once per machine (benchmarks/exported_start.py
    times it). The offline controller keeps this test short: what it checks is where the
    sources come from."""
    fmu = str(exports["dynamic_fault_offline", 2] / "ORFTPCController.fmu")
    env = {**os.environ, "ORFTPC_COSIM_CACHE": str(tmp_path / "cache")}
    env.pop("PYTHONPATH", None)
    where = []
    for _ in range(2):
        out = subprocess.run([sys.executable, "-c", INSTANTIATE, fmu], capture_output=True,
                             text=True, cwd=tmp_path, env=env)
        assert out.returncode == 0, out.stderr
        where.append(out.stdout.strip().splitlines()[-1])
    assert where[0] == where[1]
    assert Path(where[0]).is_relative_to(tmp_path / "cache" / "sources")
    assert sorted(p.name for p in Path(where[0]).parent.iterdir()) == [
        "fmu_models", "master", "orftpc_cosim"]


def test_an_exported_ipm_controller_compiles_once_per_machine(exports, tmp_path):
    """``cosim run`` of the exported SSP of the online controller (``solver = "ipm"``), twice,
    each a fresh process unpacking the FMUs anew, with a fresh FMU cache: the first run
    compiles the solver into numba's cache beside the sources the FMU copied to the cache
    (by their digest); the second compiles nothing (the cache's files are the same, none
    rewritten) and writes the same trace. How long each start takes is
    benchmarks/exported_start.py's to measure."""
    folder = exports["dynamic_fault", 2]
    env = {**os.environ, "ORFTPC_COSIM_CACHE": str(tmp_path / "cache")}
    env.pop("PYTHONPATH", None)

    def run(out: str) -> dict[Path, int]:
        r = subprocess.run([sys.executable, "-m", "master.cli", "run",
                            str(folder / "system.ssp"), "--out", str(tmp_path / out)],
                           capture_output=True, text=True, cwd=tmp_path, env=env)
        assert r.returncode == 0, r.stderr
        return {p: p.stat().st_mtime_ns for p in (tmp_path / "cache").rglob("*.nb[ic]")}

    first = run("one")
    kernels = [p for p in first if p.name.startswith("ipm.")]
    assert kernels and all(p.is_relative_to(tmp_path / "cache" / "sources") for p in kernels)
    assert run("two") == first
    assert (tmp_path / "two" / "trace.csv").read_bytes() == \
        (tmp_path / "one" / "trace.csv").read_bytes()
