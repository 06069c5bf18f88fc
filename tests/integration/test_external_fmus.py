"""The master against small FMUs built here (tests/small_fmus.py): closed-form answers, fmpy's
own simulate_fmu, CSV inputs, FMI 3 arrays beside FMI 2, and FMUs that fail."""

import json
import shutil
import zipfile

import numpy as np
import pandas as pd
import pytest
from fmpy import simulate_fmu
from fmpy.util import read_csv

from master import FMUError, MasterError, Settings, System, load_fmu, run
from master.cli import main as cosim

H, N = 0.1, 10
T = np.round(np.arange(N + 1) * H, 12)


def write_system(tmp_path, fmus: dict, text: str):
    for name, path in fmus.items():
        shutil.copy(path, tmp_path / f"{name}.fmu")
    (tmp_path / "system.toml").write_text(text)
    return tmp_path / "system.toml"


def test_single_fmu_with_integer_and_boolean_outputs_reproduces_simulate_fmu(
        tmp_path, small_fmus):
    system = write_system(tmp_path, {"Clock": small_fmus["Clock"]}, f"""
[experiment]
stop_time = 1.0
step = {H}
[components.clk]
fmu = "Clock.fmu"
parameters = {{ rate = 2.0 }}
""")
    assert cosim(["run", str(system), "--out", str(tmp_path / "out")]) == 0
    ours = pd.read_csv(tmp_path / "out" / "trace.csv")
    ref = simulate_fmu(str(small_fmus["Clock"]), stop_time=1.0, output_interval=H,
                       start_values={"rate": 2.0})
    np.testing.assert_allclose(ours["clk.y"], ref["y"], rtol=1e-15)
    np.testing.assert_allclose(ours["clk.y"], 2.0 * T, rtol=1e-12)  # closed form y = rate t
    assert ours["clk.n"].tolist() == ref["n"].tolist() == list(range(N + 1))
    assert ours["clk.odd"].tolist() == [int(v) for v in ref["odd"]] == [k % 2 for k in range(11)]


def test_chain_of_two_fmus_matches_the_closed_form(tmp_path, small_fmus):
    """Jacobi: the integrator holds u_k = y(t_k) = rate t_k over [t_k, t_k+1], so
    x_N = k h sum_{j<N} rate t_j; its Integer and Boolean inputs come from the clock too."""
    system = write_system(tmp_path, {"Clock": small_fmus["Clock"],
                                     "Integrator": small_fmus["Integrator"]}, f"""
[experiment]
stop_time = 1.0
step = {H}
algorithm = "jacobi"
[components.clk]
fmu = "Clock.fmu"
parameters = {{ rate = 2.0 }}
[components.integ]
fmu = "Integrator.fmu"
parameters = {{ k = 3.0 }}
[[connections]]
from = "clk.y"
to = "integ.u"
[[connections]]
from = "clk.n"
to = "integ.m"
[[connections]]
from = "clk.odd"
to = "integ.flag"
""")
    assert cosim(["run", str(system), "--out", str(tmp_path / "out")]) == 0
    tr = pd.read_csv(tmp_path / "out" / "trace.csv")
    x = np.r_[0.0, np.cumsum(3.0 * 2.0 * T[:-1] * H)]
    np.testing.assert_allclose(tr["integ.x"], x, rtol=1e-12, atol=1e-15)
    n = np.arange(N + 1)
    assert tr["integ.msum"].tolist() == [int(v) for v in np.r_[0, np.cumsum(n[:-1])]]
    assert tr["integ.flags"].tolist() == [int(v) for v in np.r_[0, np.cumsum(n[:-1] % 2)]]


def test_fmu_inputs_from_a_cross_check_csv(tmp_path, small_fmus):
    """The `_in.csv` layout: reals interpolated, integers and booleans held, a repeated time
    marking a step change (as fmpy's own input handling reads it); checked against the closed
    form and against simulate_fmu."""
    (tmp_path / "Integrator_in.csv").write_text(
        '"time","u","m","flag"\n0.0,0.0,2,0\n0.5,1.0,2,0\n0.5,1.0,5,1\n1.0,2.0,5,1\n')
    system = write_system(tmp_path, {"Integrator": small_fmus["Integrator"]}, f"""
[experiment]
stop_time = 1.0
step = {H}
[components.inputs]
csv = "Integrator_in.csv"
[components.integ]
fmu = "Integrator.fmu"
[[connections]]
from = "inputs.u"
to = "integ.u"
[[connections]]
from = "inputs.m"
to = "integ.m"
[[connections]]
from = "inputs.flag"
to = "integ.flag"
""")
    assert cosim(["run", str(system), "--out", str(tmp_path / "out")]) == 0
    tr = pd.read_csv(tmp_path / "out" / "trace.csv")
    u = 2.0 * T  # the CSV is u = 2 t throughout
    m = np.where(T < 0.5, 2, 5)
    flag = (T >= 0.5).astype(int)
    np.testing.assert_allclose(tr["integ.x"], np.r_[0.0, np.cumsum(u[:-1] * H)], rtol=1e-12)
    assert tr["integ.msum"].tolist() == [int(v) for v in np.r_[0, np.cumsum(m[:-1])]]
    assert tr["integ.flags"].tolist() == [int(v) for v in np.r_[0, np.cumsum(flag[:-1])]]
    ref = simulate_fmu(str(small_fmus["Integrator"]), stop_time=1.0, output_interval=H,
                       input=read_csv(str(tmp_path / "Integrator_in.csv")))
    np.testing.assert_allclose(tr["integ.x"], ref["x"], rtol=1e-12)
    assert tr["integ.msum"].tolist() == ref["msum"].tolist()
    assert tr["integ.flags"].tolist() == ref["flags"].tolist()


@pytest.mark.parametrize("csv, message", [
    ('"t","u","m"\n0,1,1\n1,2,2\n', "no 'time' first column"),
    ('"time","u","m"\n0,1,1.5\n1,2,2\n',
     "column 'm' of 'inputs' feeds an input of type integer but has the value '1.5'"),
])
def test_bad_input_csv_is_named(tmp_path, small_fmus, capsys, csv, message):
    (tmp_path / "in.csv").write_text(csv)
    system = write_system(tmp_path, {"Integrator": small_fmus["Integrator"]}, """
[components.inputs]
csv = "in.csv"
[components.integ]
fmu = "Integrator.fmu"
[[connections]]
from = "inputs.m"
to = "integ.m"
""")
    assert cosim(["run", str(system), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_fmi3_arrays_integers_and_booleans_beside_fmi2(small_fmus):
    """Array3 (FMI 3) integrates three array elements fed from two FMI 2 clocks; its Int32
    and Boolean outputs drive the FMI 2 integrator's Integer and Boolean inputs."""
    if "Array3" not in small_fmus:
        pytest.skip("pythonfmu3 is not installed")
    a = load_fmu("a", small_fmus["Clock"], {"rate": 1.0})
    b = load_fmu("b", small_fmus["Clock"], {"rate": 2.0})
    arr = load_fmu("arr", small_fmus["Array3"], {"k": 0.5})
    integ = load_fmu("integ", small_fmus["Integrator"])
    res = run(System([a, b, arr, integ],
                     [("a.y", "arr.u[1]"), ("b.y", "arr.u[2]"), ("a.y", "arr.u[3]"),
                      ("arr.count", "integ.m"), ("arr.big", "integ.flag")]),
              Settings(stop_time=1.0, step=H))
    tr = res.trace
    x1 = np.r_[0.0, np.cumsum(0.5 * T[:-1] * H)]
    np.testing.assert_allclose(tr["arr.x[1]"], x1, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(tr["arr.x[2]"], 2 * x1, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(tr["arr.x[3]"], x1, rtol=1e-12, atol=1e-15)
    n = np.arange(N + 1)
    assert tr["arr.count"].tolist() == list(n)
    assert tr["integ.msum"].tolist() == [int(v) for v in np.r_[0, np.cumsum(n[:-1])]]
    big = x1 > 0.5
    assert tr["integ.flags"].tolist() == [int(v) for v in np.r_[0, np.cumsum(big[:-1])]]
    assert arr.outputs["big"].type == "boolean" and arr.outputs["count"].type == "integer"


def test_a_discard_with_terminated_ends_the_run_where_the_fmu_says(tmp_path, small_fmus,
                                                                   capsys):
    """pythonfmu answers a refused doStep with fmi2Discard and fmi2Terminated = true: by the
    standard the FMU ended the simulation, at fmi2LastSuccessfulTime."""
    system = write_system(tmp_path, {"Faulty": small_fmus["Faulty"]}, f"""
[experiment]
stop_time = 1.0
step = {H}
[components.f]
fmu = "Faulty.fmu"
parameters = {{ t_fail = 0.5 }}
""")
    assert cosim(["run", str(system), "--out", str(tmp_path / "out")]) == 0
    assert "terminated by FMU f at t=" in capsys.readouterr().out
    meta = json.loads((tmp_path / "out" / "trace.meta.json").read_text())
    assert meta["completed"] is False and meta["ended"].startswith("terminated by FMU f")
    tr = pd.read_csv(tmp_path / "out" / "trace.csv")
    np.testing.assert_allclose(tr["f.y"][:6], T[:6])


def test_every_fmu_is_freed_after_a_failure(small_fmus):
    from master import PythonSlave

    class Breaks(PythonSlave):
        def get_outputs(self):
            return {}

        def do_step(self, t, h):
            if t >= 0.3 - 1e-12:
                raise RuntimeError("slave broke")

    f = load_fmu("f", small_fmus["Faulty"])
    clk = load_fmu("clk", small_fmus["Clock"])
    with pytest.raises(MasterError, match="component 'b' failed at t=0.3: RuntimeError: "
                                          "slave broke") as e:
        run(System([f, clk, Breaks("b")], []), Settings(stop_time=1.0, step=H))
    assert len(e.value.result.trace) == 4
    for c in (f, clk):
        assert c._slave is None and c._unzipdir is None
    f = load_fmu("f", small_fmus["Faulty"], {"t_fail": 0.3})
    res = run(System([f], []), Settings(stop_time=1.0, step=H))
    assert res.ended == "terminated by FMU f at t=0.3" and f._slave is None


def test_an_fmu_with_only_scheduled_execution_is_refused(tmp_path, small_fmus):
    """A built FMI 3 FMU with its CoSimulation element turned into Scheduled Execution."""
    if "Array3" not in small_fmus:
        pytest.skip("pythonfmu3 is not installed")
    src, dst = small_fmus["Array3"], tmp_path / "Array3SE.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                start = text.index("<CoSimulation")
                close = text.find("</CoSimulation>")
                end = close + len("</CoSimulation>") if close >= 0 else text.index(">", start) + 1
                text = text[:start] + '<ScheduledExecution modelIdentifier="Array3"/>' + text[end:]
                data = text.encode()
            zout.writestr(item, data)
    with pytest.raises(FMUError, match="offers scheduled execution; expected co-simulation or "
                                       "model-exchange"):
        load_fmu("x", dst)


def test_command_line_overrides_the_experiment(tmp_path, small_fmus):
    system = write_system(tmp_path, {"Clock": small_fmus["Clock"]}, f"""
[experiment]
stop_time = 1.0
step = {H}
[components.clk]
fmu = "Clock.fmu"
""")
    assert cosim(["run", str(system), "--out", str(tmp_path / "out"), "--stop-time", "0.5",
                  "--step", "0.05", "--algorithm", "gauss-seidel"]) == 0
    tr = pd.read_csv(tmp_path / "out" / "trace.csv")
    np.testing.assert_allclose(tr["time"], np.arange(11) * 0.05, atol=1e-12)
    np.testing.assert_allclose(tr["clk.y"], tr["time"], atol=1e-12)
    meta = json.loads((tmp_path / "out" / "trace.meta.json").read_text())
    assert meta["algorithm"] == "gauss-seidel" and meta["step"] == 0.05
