"""FMI 1.0 FMUs (Co-Simulation and Model Exchange), written in C for the tests (``probe1``),
against closed forms, fmpy's own simulation of the same FMUs, and mixed with FMI 2 and 3 FMUs
in one system."""

import json
import shutil
import zipfile

import fmpy
import numpy as np
import pytest
from cfmu import build_c_fmu, compiler

from master.cli import main as cosim
from master.trace import read_trace

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")
H = 0.1
T = np.round(np.arange(11) * H, 12)


@pytest.fixture(scope="module")
def probes(tmp_path_factory):
    d = tmp_path_factory.mktemp("fmi1")
    return {"cs": build_c_fmu("probe1", d, ("CoSimulation",)),
            "me": build_c_fmu("probe1", d, ("ModelExchange",)),
            "fmi2": build_c_fmu("probe2", d, ("CoSimulation",)),
            "fmi3": build_c_fmu("probe3", d, ("CoSimulation",))}


def run(tmp_path, text: str, *extra: str):
    (tmp_path / "s.toml").write_text(text)
    rc = cosim(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), *extra])
    return rc, tmp_path / "out"


SYSTEM = """
[experiment]
stop_time = 1.0
step = 0.1
[components.p]
fmu = "{fmu}"
parameters = {{ u_neg = -2.0, k = 1.5, n_in = 3, b_in = true, s_in = "d\u00e9j\u00e0 vu" }}
"""


@pytest.mark.parametrize("kind", ["cs", "me"])
def test_every_type_alias_and_start_value_against_closed_forms_and_fmpy(tmp_path, probes,
                                                                      capsys, kind):
    """``u`` set through its negated alias (``u_neg = -2``): ``x = u/k (1 - e^{-k t})``, its
    alias ``y = x`` and its negated alias ``y_neg = -x``; the discrete laws ``n_out = 2 n_in``,
    ``b_out = !b_in``, ``s_out = s_in``; the ball falls from 1 m; and the trace equals fmpy's
    simulation of the same FMU (which reads a negated alias as a plain one: ``y_neg`` aside),
    exactly for co-simulation, to CVode's tolerance (1e-10 here) for model exchange. The
    meta records each column's type."""
    text = SYSTEM.format(fmu=probes[kind]) + ("rtol = 1e-10\n" if kind == "me" else "")
    rc, out = run(tmp_path, text)
    assert rc == 0, capsys.readouterr().err
    tr = read_trace(out / "trace.csv")
    x = 2.0 / 1.5 * (1.0 - np.exp(-1.5 * T))
    tol = dict(rtol=1e-12, atol=1e-15) if kind == "cs" else dict(rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(tr["p.x"], x, **tol)
    assert (tr["p.y"] == tr["p.x"]).all() and (tr["p.y_neg"] == -tr["p.x"]).all()
    assert (tr["p.n_out"] == 6).all() and not tr["p.b_out"].any()
    assert (tr["p.s_out"] == "d\u00e9j\u00e0 vu").all()
    fall = T <= 0.4  # before the first bounce (at 0.4515 s)
    np.testing.assert_allclose(tr["p.h"][fall], 1.0 - 0.5 * 9.81 * T[fall] ** 2, **tol)
    ref = fmpy.simulate_fmu(str(probes[kind]), stop_time=1.0, output_interval=H,
                            start_values={"u": 2.0, "k": 1.5, "n_in": 3, "b_in": True},
                            fmi_type="CoSimulation" if kind == "cs" else "ModelExchange",
                            relative_tolerance=1e-10, record_events=False)
    for name in ("x", "h", "v", "n_out", "bounces", "b_out"):
        np.testing.assert_allclose(tr[f"p.{name}"].astype(float),
                                   ref[name].astype(float), **tol)
    assert tr["p.bounces"].iloc[-1] == 1
    columns = json.loads((out / "trace.meta.json").read_text())["columns"]
    assert [columns[f"p.{n}"] for n in ("x", "n_out", "b_out", "s_out")] == \
        ["real", "integer", "boolean", "string"]


@pytest.mark.parametrize("kind", ["cs", "me"])
def test_the_fmu_ends_the_simulation_itself(tmp_path, probes, capsys, kind):
    """``t_term = 0.25``: co-simulation returns ``fmiDiscard`` with its last successful time,
    model exchange terminates at its time event; either way the run ends there (exit 0, the
    meta saying who ended it and when, the trace up to it)."""
    text = SYSTEM.format(fmu=probes[kind]).replace("k = 1.5", "k = 1.5, t_term = 0.25")
    rc, out = run(tmp_path, text)
    assert rc == 0, capsys.readouterr().err
    meta = json.loads((out / "trace.meta.json").read_text())
    assert meta["ended"] == "terminated by FMU p at t=0.25" and not meta["completed"]
    assert read_trace(out / "trace.csv")["time"].iloc[-1] == pytest.approx(0.25, abs=1e-12)


def test_fmi_1_2_and_3_in_one_system(tmp_path, probes, capsys):
    """An integer, a boolean, a string and a real through an FMI 1.0, an FMI 2.0 and an FMI
    3.0 FMU, each applying its law: n 3 -> 6 -> 12 -> 12, b true -> false -> true -> false,
    the string whole, the FMI 1.0 negated alias ``-x`` driving the FMI 2 ``u``."""
    text = f"""
[experiment]
stop_time = 0.5
step = 0.1
algorithm = "gauss-seidel"
[components.one]
fmu = "{probes["cs"]}"
parameters = {{ u = 2.0, n_in = 3, b_in = true, s_in = "\u00fcber" }}
[components.two]
fmu = "{probes["fmi2"]}"
[components.three]
fmu = "{probes["fmi3"]}"
[[connections]]
from = ["one.n_out", "one.b_out", "one.s_out", "one.y_neg"]
to = ["two.n_in", "two.b_in", "two.s_in", "two.u"]
[[connections]]
from = ["two.n_out", "two.b_out", "two.s_out"]
to = ["three.int32_in", "three.b_in", "three.s_in"]
"""
    rc, out = run(tmp_path, text)
    assert rc == 0, capsys.readouterr().err
    tr = read_trace(out / "trace.csv").iloc[1:]
    assert (tr["two.n_out"] == 12).all() and (tr["three.int32_out"] == 12).all()
    assert tr["two.b_out"].all() and not tr["three.b_out"].any()
    assert (tr["three.s_out"] == "\u00fcber").all()
    # two's x' = u - k x with u = -x1(t), k = 1: below zero, and above -x1
    assert (tr["two.x"] < 0).all() and (tr["two.x"] > -tr["one.x"]).all()


def test_an_fmi1_fmu_without_a_binary_for_this_platform_is_one_line(tmp_path, probes,
                                                                    capsys):
    bare = tmp_path / "bare.fmu"
    with zipfile.ZipFile(probes["cs"]) as src, zipfile.ZipFile(bare, "w") as dst:
        for item in src.infolist():
            if not item.filename.startswith("binaries/"):
                dst.writestr(item, src.read(item))
    rc, _ = run(tmp_path, SYSTEM.format(fmu=bare))
    err = capsys.readouterr().err
    assert rc == 1 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert "bare.fmu" in err and fmpy.platform in err


def test_a_guid_from_another_build_is_refused_naming_both(tmp_path, probes, capsys):
    other = tmp_path / "other.fmu"
    shutil.copy(probes["cs"], other)
    with zipfile.ZipFile(probes["cs"]) as src, zipfile.ZipFile(other, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b"0b0e20000001", b"0b0e2000beef")
            dst.writestr(item, data)
    rc, _ = run(tmp_path, SYSTEM.format(fmu=other))
    err = capsys.readouterr().err
    assert rc == 1 and "{5d1c0b6e-2f11-4c4e-9d1a-0b0e2000beef}" in err
    assert "{5d1c0b6e-2f11-4c4e-9d1a-0b0e20000001}" in err and "Traceback" not in err
