"""FMUs shaped as other tools export them: C FMUs (FMI 2 and 3, Co-Simulation and Model
Exchange) with aliases, every variable type, a state event, a time event and a termination
request, compiled here from the sources in ``tests/c_fmus``."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest
from cfmu import build_c_fmu, compiler
from fmpy import simulate_fmu

from master import ConfigurationError, FMUError, PythonSlave, Settings, System, load_fmu, run
from master.cli import main as cosim
from master.trace import read_trace

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")

CS_ME, ME = ("ModelExchange", "CoSimulation"), ("ModelExchange",)


@pytest.fixture(scope="module")
def cfmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("c-fmus")
    return {(n, i): build_c_fmu(n, d, i) for n in ("probe2", "probe3") for i in (CS_ME, ME)}


def decay(t, u=1.0, k=1.0):
    """x' = u - k x, x(0) = 0."""
    return u / k * (1 - np.exp(-k * t))


def ball(t, g=9.81, e=0.7, h0=1.0):
    """Height of the bouncing ball at times t, in closed form."""
    out = np.empty_like(t)
    for i, ti in enumerate(t):
        h, v, s = h0, 0.0, 0.0
        while True:
            tau = (v + np.sqrt(v * v + 2 * g * h)) / g
            if s + tau > ti:
                dt = ti - s
                out[i] = h + v * dt - 0.5 * g * dt * dt
                break
            s += tau
            v, h = -e * (v - g * tau), 0.0
    return out


@pytest.mark.parametrize("probe", ["probe2", "probe3"])
def test_aliases_each_get_their_value_in_closed_form(cfmus, probe):
    fmu = load_fmu("m", cfmus[probe, CS_ME], {"u": 1.0, "k": 2.0})
    alias = "x_copy" if probe == "probe2" else "x_alias"
    record = ["m.x", f"m.{alias}", "m.h", "m.v"]
    if probe == "probe2":
        record += ["m.x_local", "m.bounces", "m.bounce_count", "m.k_alias"]
    res = run(System([fmu]), Settings(stop_time=2.0, step=0.01, record=record))
    t = res.trace["time"].to_numpy()
    np.testing.assert_allclose(res.trace["m.x"], decay(t, 1.0, 2.0), rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(res.trace["m.x"], res.trace[f"m.{alias}"])
    np.testing.assert_allclose(res.trace["m.h"], ball(t), atol=1e-9)
    if probe == "probe2":
        np.testing.assert_array_equal(res.trace["m.x"], res.trace["m.x_local"])
        np.testing.assert_array_equal(res.trace["m.bounces"], res.trace["m.bounce_count"])
        assert res.trace["m.bounces"].iloc[-1] == 4 and set(res.trace["m.k_alias"]) == {2.0}


def test_each_value_reference_is_read_once_per_call(cfmus):
    """Probe3's getters refuse a wrong nValues, as the standard requires; x and x_alias share
    one value reference, arr[1..3] are one array variable."""
    fmu = load_fmu("m", cfmus["probe3", CS_ME], {"u": 1.0})
    res = run(System([fmu]), Settings(stop_time=0.5, step=0.1))
    x = res.trace["m.x"].to_numpy()
    for i in (1, 2, 3):
        np.testing.assert_allclose(res.trace[f"m.arr[{i}]"], i * x, rtol=1e-15)
    np.testing.assert_array_equal(res.trace["m.x_alias"], x)


@pytest.mark.parametrize("probe", ["probe2", "probe3"])
def test_two_aliases_given_start_values_or_connections_are_refused(cfmus, probe):
    with pytest.raises(ConfigurationError, match=r"start values 'k' and 'k_alias' of FMU m "
                                                 r"\(Probe.*\) are aliases of one variable"):
        load_fmu("m", cfmus[probe, CS_ME], {"k": 1.0, "k_alias": 2.0})
    if probe == "probe2":
        src = load_fmu("src", cfmus[probe, CS_ME])
        dst = load_fmu("dst", cfmus[probe, CS_ME])
        with pytest.raises(ConfigurationError, match=r"inputs dst.u and dst.u_alias are aliases "
                                                     r"of one variable"):
            System([src, dst], [("src.x", "dst.u"), ("src.h", "dst.u_alias")])


def test_start_values_of_the_wrong_type_are_refused_before_the_run(cfmus):
    with pytest.raises(ConfigurationError) as e:
        load_fmu("m", cfmus["probe3", CS_ME], {"k": "abc", "int8_in": 300, "b_in": 1,
                                               "s_in": 5, "uint64_in": -1, "bin_in": "zz"})
    text = str(e.value)
    for expected in ["variable 'k' expects a number (Float64); got str 'abc'",
                     "variable 'int8_in' expects an integer in [-128, 127] (Int8); got int 300",
                     "variable 'b_in' expects true or false (Boolean); got int 1",
                     "variable 's_in' expects a string (String); got int 5",
                     "variable 'uint64_in' expects an integer in [0, 18446744073709551615]",
                     "variable 'bin_in' expects a hex string (Binary); got str 'zz'"]:
        assert expected in text


def test_every_type_end_to_end_from_csv_to_trace_and_parquet(tmp_path, cfmus):
    """Extreme 64-bit integers, a quoted string with a comma, a binary and an enumeration fed
    from an input CSV come back unchanged: in the trace CSV, read exactly, and in Parquet."""
    shutil.copy(cfmus["probe3", CS_ME], tmp_path / "p3.fmu")
    ints = ["int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64"]
    lo = [-128, 0, -32768, 0, -2**31, 0, -9223372036854775808, 0]
    hi = [127, 255, 32767, 65535, 2**31 - 1, 2**32 - 1, 9223372036854775807,
          18446744073709551615]
    header = ["time"] + [f"{t}_in" for t in ints] + ["s_in", "bin_in", "b_in", "mode_in",
                                                     "f32_in"]
    rows = [[0.0, *lo, '"a ""quoted"", comma"', "00ff", "0", "1", "0.5"],
            [0.5, *hi, "plain", "deadbeef", "1", "3", "1.25"]]
    (tmp_path / "in.csv").write_text(",".join(header) + "\n" + "\n".join(
        ",".join(str(v) for v in r) for r in rows) + "\n")
    conns = "\n".join(f'[[connections]]\nfrom = "in.{c}"\nto = "p.{c}"' for c in header[1:])
    (tmp_path / "s.toml").write_text(f"""
[experiment]
stop_time = 1.0
step = 0.5
[components.in]
csv = "in.csv"
[components.p]
fmu = "p3.fmu"
{conns}
""")
    assert cosim(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")]) == 0
    text = (tmp_path / "out" / "trace.csv").read_text()
    assert "18446744073709551615" in text and "-9223372036854775808" in text
    assert '"a ""quoted"", comma"' in text
    for df in (read_trace(tmp_path / "out" / "trace.csv"),
               pd.read_parquet(tmp_path / "out" / "trace.parquet")):
        # the FMU's outputs after a step echo the inputs held over it
        for t, values in zip(ints, zip(lo, hi)):
            assert df[f"in.{t}_in"].tolist()[:2] == list(values)
            assert df[f"p.{t}_out"].tolist()[1:] == list(values)
        assert df["p.uint64_out"].iloc[-1] == 18446744073709551615
        assert df["p.s_out"].tolist() == ["hello", 'a "quoted", comma', "plain"]
        assert list(df["p.bin_out"]) == [b"", b"\x00\xff", b"\xde\xad\xbe\xef"]
        assert df["p.b_out"].tolist() == [True, True, False]
        assert df["p.mode_out"].tolist() == [1, 1, 3]
        np.testing.assert_allclose(df["p.f32_out"], [0.0, 1.0, 2.5])


def test_a_connection_between_incompatible_types_is_refused_naming_both_ends(cfmus):
    a, b = load_fmu("a", cfmus["probe3", CS_ME]), load_fmu("b", cfmus["probe3", CS_ME])
    with pytest.raises(ConfigurationError, match=r"connection a.s_out -> b.u joins an output "
                                                 r"of type string to an input of type real"):
        System([a, b], [("a.s_out", "b.u")])


@pytest.mark.parametrize("probe", ["probe2", "probe3"])
@pytest.mark.parametrize("iface", ["co-simulation", "model-exchange"])
def test_termination_requested_by_the_fmu_ends_the_run_cleanly(tmp_path, cfmus, capsys, probe,
                                                               iface):
    shutil.copy(cfmus[probe, CS_ME], tmp_path / "p.fmu")
    (tmp_path / "s.toml").write_text(f"""
[experiment]
stop_time = 2.0
step = 0.1
[components.plant]
fmu = "p.fmu"
interface = "{iface}"
parameters = {{ t_term = 0.95, u = 1.0 }}
""")
    assert cosim(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")]) == 0
    assert "terminated by FMU plant at t=0.95" in capsys.readouterr().out
    meta = json.loads((tmp_path / "out" / "trace.meta.json").read_text())
    assert meta["ended"] == "terminated by FMU plant at t=0.95" and not meta["completed"]
    assert meta["error"] is None
    tr = read_trace(tmp_path / "out" / "trace.csv")
    np.testing.assert_allclose(tr["time"].iloc[-2:], [0.9, 0.95], atol=1e-12)
    rtol = 1e-12 if iface == "co-simulation" else 1e-4
    np.testing.assert_allclose(tr["plant.x"].iloc[-1], decay(0.95), rtol=rtol)


def test_a_python_slave_can_end_the_run():
    class Stopper(PythonSlave):
        def __init__(self, name):
            super().__init__(name, outputs=["y"])

        def get_outputs(self):
            return {"y": 1.0}

        def do_step(self, t, h):
            return t + h / 2 if t >= 0.3 - 1e-12 else None

    res = run(System([Stopper("s")]), Settings(stop_time=1.0, step=0.1))
    assert res.ended == "terminated by component s at t=0.35"
    np.testing.assert_allclose(res.trace["time"], [0, 0.1, 0.2, 0.3, 0.35], atol=1e-12)


@pytest.mark.parametrize("probe", ["probe2", "probe3"])
def test_model_exchange_matches_fmpy_simulate_fmu(cfmus, probe):
    """ME-only FMU: CVode within each communication step, the bounce (state event) handled
    inside the step; fmpy's own ME simulation on the same grid and solver settings."""
    path = cfmus[probe, ME]
    fmu = load_fmu("m", path, {"u": 1.0}, max_step=2.0 / 50, rtol=1e-5)
    assert fmu.interface == "ModelExchange"
    res = run(System([fmu]), Settings(stop_time=2.0, step=0.01))
    ref = simulate_fmu(str(path), stop_time=2.0, output_interval=0.01, record_events=False,
                       fmi_type="ModelExchange", start_values={"u": 1.0},
                       output=["x", "h", "v", "bounces"])
    np.testing.assert_allclose(res.trace["time"], ref["time"], atol=1e-12)
    for v in ("x", "h", "v"):
        np.testing.assert_allclose(res.trace[f"m.{v}"], ref[v], rtol=0, atol=1e-6)
    assert res.trace["m.bounces"].tolist() == ref["bounces"].tolist()
    assert res.trace["m.bounces"].iloc[-1] == 4
    t = res.trace["time"].to_numpy()
    np.testing.assert_allclose(res.trace["m.h"], ball(t), atol=2e-3)  # CVode at rtol 1e-5


def test_model_exchange_with_the_fixed_step_euler_solver(cfmus):
    fmu = load_fmu("m", cfmus["probe2", ME], {"u": 1.0}, solver="euler", max_step=1e-4)
    res = run(System([fmu]), Settings(stop_time=1.0, step=0.01))
    t = res.trace["time"].to_numpy()
    np.testing.assert_allclose(res.trace["m.x"], decay(t), atol=1e-4)  # first order, h = 1e-4
    assert res.trace["m.bounces"].iloc[-1] == 1


def test_model_exchange_discrete_inputs_change_at_events(cfmus):
    """n_out = 2 n_in, b_out = !b_in: discrete inputs set in Event Mode at communication
    points, continuous integration unaffected."""

    class Counter(PythonSlave):
        def __init__(self, name):
            super().__init__(name, outputs=["n", "b"])
            self.k = 0
            self.outputs["n"] = self.outputs["n"].__class__("n", "integer")
            self.outputs["b"] = self.outputs["b"].__class__("b", "boolean")

        def get_outputs(self):
            return {"n": self.k, "b": self.k % 2 == 1}

        def do_step(self, t, h):
            self.k += 1

    fmu = load_fmu("m", cfmus["probe2", ME], {"u": 1.0})
    res = run(System([Counter("c"), fmu], [("c.n", "m.n_in"), ("c.b", "m.b_in")]),
              Settings(stop_time=0.5, step=0.1, algorithm="gauss-seidel"))
    assert res.trace["m.n_out"].tolist() == [0, 2, 4, 6, 8, 10]
    assert res.trace["m.b_out"].tolist() == [True, False, True, False, True, False]
    # CVode (rtol 1e-5) restarted at every event
    np.testing.assert_allclose(res.trace["m.x"], decay(res.trace["time"].to_numpy()), atol=3e-5)


def test_an_fmu_offering_both_uses_co_simulation_unless_told(cfmus):
    assert load_fmu("m", cfmus["probe2", CS_ME]).interface == "CoSimulation"
    assert load_fmu("m", cfmus["probe2", CS_ME],
                    interface="model-exchange").interface == "ModelExchange"
    with pytest.raises(ConfigurationError, match="solver apply to Model Exchange"):
        load_fmu("m", cfmus["probe2", CS_ME], solver="cvode")
    with pytest.raises(FMUError, match="offers model-exchange; expected co-simulation"):
        load_fmu("m", cfmus["probe2", ME], interface="co-simulation")
    with pytest.raises(ConfigurationError, match="solver 'rk45' is unknown"):
        load_fmu("m", cfmus["probe2", ME], solver="rk45")


@pytest.mark.parametrize("probe", ["probe2", "probe3"])
def test_a_failure_ends_with_the_fmus_own_log_lines(tmp_path, cfmus, capsys, probe):
    """k = -1 is of the right type, so only the FMU can refuse it, and it logs why."""
    shutil.copy(cfmus[probe, CS_ME], tmp_path / "p.fmu")
    (tmp_path / "s.toml").write_text('[experiment]\nstop_time = 1.0\nstep = 0.1\n'
                                     '[components.p]\nfmu = "p.fmu"\n'
                                     'parameters = { k = -1.0 }\n')
    assert cosim(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "FMU p (p.fmu)" in err and "failed with status 3 (error) at t=0" in err
    assert "FMU log: [ERROR] k = -1 is invalid; expected k >= 0" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    meta = json.loads((tmp_path / "out" / "trace.meta.json").read_text())
    assert meta["ended"].startswith("failed at t=0")


def test_fmu_log_shows_every_line(tmp_path, cfmus, capsys):
    shutil.copy(cfmus["probe2", CS_ME], tmp_path / "p.fmu")
    (tmp_path / "s.toml").write_text('[experiment]\nstop_time = 0.2\nstep = 0.1\n'
                                     '[components.p]\nfmu = "p.fmu"\n'
                                     'parameters = { t_term = 0.1 }\n')
    assert cosim(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                  "--fmu-log"]) == 0
    err = capsys.readouterr().err
    assert "p: [OK] instantiated (CoSimulation)" in err
    assert "p: [WARNING] t_term = 0.1 reached: ending the simulation" in err


def test_every_type_survives_the_ssp_round_trip(tmp_path, cfmus, capsys):
    """String, Binary, 64-bit and Boolean start values bound in the SSP, and String, Binary
    and UInt64 connections: the run from the archive writes the same trace as the TOML."""
    shutil.copy(cfmus["probe3", CS_ME], tmp_path / "p3.fmu")
    (tmp_path / "s.toml").write_text("""
[experiment]
stop_time = 0.3
step = 0.1
[components.a]
fmu = "p3.fmu"
[components.a.parameters]
s_in = 'hi, "there"'
bin_in = "00ff10"
uint64_in = 18446744073709551615
int64_in = -9223372036854775808
b_in = true
mode_in = 2
k = 0.5
[components.b]
fmu = "p3.fmu"
[[connections]]
from = "a.s_out"
to = "b.s_in"
[[connections]]
from = "a.bin_out"
to = "b.bin_in"
[[connections]]
from = "a.uint64_out"
to = "b.uint64_in"
""")
    assert cosim(["export", str(tmp_path / "s.toml"), "--ssp", str(tmp_path / "s.ssp")]) == 0
    assert cosim(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "toml")]) == 0
    assert cosim(["run", str(tmp_path / "s.ssp"), "--out", str(tmp_path / "ssp")]) == 0
    a = (tmp_path / "toml" / "trace.csv").read_bytes()
    assert a == (tmp_path / "ssp" / "trace.csv").read_bytes()
    tr = read_trace(tmp_path / "ssp" / "trace.csv")
    assert tr["b.s_out"].iloc[-1] == 'hi, "there"' and tr["b.bin_out"].iloc[-1] == b"\0\xff\x10"
    assert tr["b.uint64_out"].iloc[-1] == 18446744073709551615
    assert tr["a.int64_out"].iloc[-1] == -9223372036854775808
    assert tr["a.mode_out"].iloc[-1] == 2 and not tr["a.b_out"].iloc[-1]


def test_ssp_export_refuses_a_binding_of_the_wrong_type(tmp_path, cfmus, capsys):
    shutil.copy(cfmus["probe3", CS_ME], tmp_path / "p3.fmu")
    (tmp_path / "s.toml").write_text('[components.a]\nfmu = "p3.fmu"\n'
                                     'parameters = { int8_in = 2.5, nope = 1 }\n')
    assert cosim(["export", str(tmp_path / "s.toml"), "--ssp", str(tmp_path / "s.ssp")]) == 1
    err = capsys.readouterr().err
    assert "variable 'int8_in' expects an integer (Int8); got float 2.5" in err
    assert "has no variable 'nope'" in err and not (tmp_path / "s.ssp").exists()


@pytest.mark.parametrize("probe", ["probe2", "probe3"])
def test_an_enumeration_takes_its_item_names(cfmus, probe):
    fmu = load_fmu("m", cfmus[probe, CS_ME], {"mode_in": "fast"})
    assert fmu.start_values["mode_in"] == 3
    res = run(System([fmu]), Settings(stop_time=0.1, step=0.1))
    assert res.trace["m.mode_out"].tolist() == [3, 3]
    with pytest.raises(ConfigurationError, match=r"variable 'mode_in' expects one of the items "
                                                 r"\['fast', 'off', 'slow'\] or an integer; "
                                                 r"got str 'medium'"):
        load_fmu("m", cfmus[probe, CS_ME], {"mode_in": "medium"})


@pytest.mark.parametrize("probe, key", [("probe2", "guid"), ("probe3", "instantiationToken")])
@pytest.mark.parametrize("interface", [CS_ME, ME])
def test_a_model_description_of_another_build_is_refused_naming_both_tokens(
        tmp_path, cfmus, capsys, probe, key, interface):
    """The probes compile their token in and never compare it (a careless exporter): an FMU
    whose model description carries another GUID runs nothing, and ``cosim run`` says both in
    one line; the FMU as built runs."""
    import re
    import zipfile

    built = cfmus[probe, interface]
    with zipfile.ZipFile(built) as z:
        xml = z.read("modelDescription.xml").decode()
    mine = re.search(rf'{key}="([^"]+)"', xml).group(1)
    other = "{00000000-1111-2222-3333-444444444444}"
    bad = tmp_path / "other.fmu"
    with zipfile.ZipFile(built) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = xml.replace(mine, other).encode()
            dst.writestr(item, data)
    system = tmp_path / "s.toml"
    for fmu, ok in ((built, True), (bad, False)):
        system.write_text(f'[experiment]\nstop_time = 0.1\nstep = 0.01\n'
                          f'[components.m]\nfmu = "{fmu}"\n')
        rc = cosim(["run", str(system), "--out", str(tmp_path / f"out-{ok}")])
        err = capsys.readouterr().err.strip()
        assert (rc == 0) == ok, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert other in err and mine in err and key in err
