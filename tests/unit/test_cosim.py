"""The generic master: ordering, validation messages, failure handling, traces."""

import numpy as np
import pytest

from master import ConfigurationError, PythonSlave, Settings, StepError, System, load_fmu, run
from master.errors import FMUError
from master.trace import read_trace


class Integrator(PythonSlave):
    """x' = k * u by forward Euler over the communication step: output x."""

    def __init__(self, name, k=1.0, x0=0.0):
        super().__init__(name, inputs=["u"], outputs=["x"])
        self.k, self.x = k, x0

    def do_step(self, t, h):
        self.x += h * self.k * self.u["u"]

    def get_outputs(self):
        return {"x": self.x}


def oscillator(algorithm, h=0.1, n=20):
    a, b = Integrator("a", k=-1.0, x0=1.0), Integrator("b", k=1.0, x0=0.0)
    s = System([a, b], [("b.x", "a.u"), ("a.x", "b.u")])
    return run(s, Settings(stop_time=n * h, step=h, algorithm=algorithm)).trace


def test_jacobi_and_gauss_seidel_match_their_closed_forms():
    """x1' = -x2, x2' = x1 with Euler steps: Jacobi is [[1,-h],[h,1]]^k, Gauss-Seidel (a then
    b) is the symplectic Euler map [[1,-h],[h,1-h^2]]^k."""
    h, n = 0.1, 20
    J = np.array([[1, -h], [h, 1]])
    G = np.array([[1, -h], [h, 1 - h * h]])
    for alg, M in (("jacobi", J), ("gauss-seidel", G)):
        tr = oscillator(alg, h, n)
        z = np.array([1.0, 0.0])
        for k in range(n + 1):
            assert tr["a.x"][k] == pytest.approx(z[0], abs=1e-12), (alg, k)
            assert tr["b.x"][k] == pytest.approx(z[1], abs=1e-12), (alg, k)
            z = M @ z
        assert tr.attrs["algorithm"] == alg
    assert not np.allclose(oscillator("jacobi")["b.x"], oscillator("gauss-seidel")["b.x"])


def test_time_grid_is_exact_multiples():
    tr = oscillator("jacobi", h=0.1, n=30)
    assert tr["time"].tolist() == [k * 0.1 for k in range(31)]


def test_every_configuration_problem_is_reported_at_once():
    a, b = Integrator("a"), Integrator("b")
    with pytest.raises(ConfigurationError) as e:
        System([a, b], [("a.x", "b.u"), ("a.x", "b.u"), ("c.x", "a.u"), ("a.y", "a.u"),
                        ("b.u", "a.u")])
    msg = str(e.value)
    assert "fed twice" in msg and "unknown component 'c'" in msg
    assert "variable 'y' of component 'a' does not exist" in msg
    assert "'u' of component 'b' is an input, expected an output" in msg
    assert len(e.value.problems) >= 4


def test_unconnected_input_is_reported():
    with pytest.raises(ConfigurationError, match="input a.u is not connected"):
        System([Integrator("a")])


def test_algebraic_loop_of_feedthrough_components_is_refused():
    class Gain(Integrator):
        feedthrough = True

    with pytest.raises(ConfigurationError, match="algebraic loop"):
        System([Gain("a"), Gain("b")], [("a.x", "b.u"), ("b.x", "a.u")])


class Exploding(PythonSlave):
    def __init__(self, name, at=0.3):
        super().__init__(name, outputs=["y"])
        self.at, self.t = at, 0.0

    def do_step(self, t, h):
        self.t = t + h

    def get_outputs(self):
        return {"y": float("nan") if self.t >= self.at - 1e-12 else self.t}


def test_nan_output_stops_the_run_and_keeps_the_trace(tmp_path):
    csv = tmp_path / "trace.csv"
    with pytest.raises(StepError, match="component 'boom' output 'y' is nan at t=0.3") as e:
        run(System([Exploding("boom")]), Settings(stop_time=1.0, step=0.1), out_csv=csv)
    on_disk = read_trace(csv)
    assert on_disk["time"].tolist() == pytest.approx([0.0, 0.1, 0.2])
    assert len(e.value.result.trace) == 3 and not e.value.result.completed
    meta = (tmp_path / "trace.meta.json").read_text()
    assert '"completed": false' in meta and "nan at t=0.3" in meta


def test_csv_follows_cross_check_conventions(tmp_path):
    csv = tmp_path / "t.csv"
    a, b = Integrator("a", k=-1.0, x0=1.0), Integrator("b")
    run(System([a, b], [("b.x", "a.u"), ("a.x", "b.u")]), Settings(stop_time=0.2, step=0.1),
        out_csv=csv)
    lines = csv.read_text().splitlines()
    assert lines[0] == '"time","a.x","b.x"'
    assert lines[1] == "0.0,1.0,0.0"
    from fmpy.util import read_csv

    data = read_csv(str(csv))
    assert data.dtype.names == ("time", "a.x", "b.x") and len(data) == 3


def test_missing_and_corrupt_fmu_files(tmp_path):
    with pytest.raises(FMUError, match="does not exist"):
        load_fmu("plant", tmp_path / "nope.fmu")
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"not a zip")
    with pytest.raises(FMUError, match="cannot be read"):
        load_fmu("plant", bad)


def test_single_fmu_reproduces_fmpy(quarter_car_fmu):
    from fmpy import simulate_fmu

    ref = simulate_fmu(str(quarter_car_fmu), stop_time=1.0, output_interval=0.01,
                       start_values={"w": 0.1, "u": 50.0})
    tr = run(System([load_fmu("p", quarter_car_fmu, {"w": 0.1, "u": 50.0})]),
             Settings(stop_time=1.0, step=0.01)).trace
    for v in ("x1", "x2", "x3", "x4", "body_acc", "tire_force"):
        np.testing.assert_allclose(tr[f"p.{v}"], ref[v], rtol=1e-12, atol=1e-15)


def test_wall_time_is_reported_per_component():
    a, b = Integrator("a"), Integrator("b")
    res = run(System([a, b], [("b.x", "a.u"), ("a.x", "b.u")]), Settings(stop_time=1, step=0.1))
    assert set(res.wall_time) == {"a", "b"} and all(t >= 0 for t in res.wall_time.values())


def test_a_feedthrough_component_feeding_itself_is_an_algebraic_loop():
    class Echo(PythonSlave):
        feedthrough = True

        def __init__(self, name):
            super().__init__(name, inputs=["u"], outputs=["y"])

        def get_outputs(self):
            return {"y": self.u["u"]}

        def do_step(self, t, h):
            pass

    with pytest.raises(ConfigurationError, match="algebraic loop: feedthrough component 'e' "
                                                 "feeds its own input"):
        System([Echo("e")], [("e.y", "e.u")])
