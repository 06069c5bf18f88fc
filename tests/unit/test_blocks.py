"""Fault and road blocks: each output equals its formula."""

import math

import numpy as np
import pytest
from scipy.signal import welch

from orftpc_cosim.blocks.faults import (
    Bias,
    Drift,
    Dropout,
    FaultBlock,
    Gain,
    Noise,
    Sinusoid,
    Stuck,
)
from orftpc_cosim.blocks.roads import ISO8608, Bump, PaperFormula, RoadBlock


def out_at(block, t, y):
    block.time = t
    block.set_inputs({f"y_true[{i + 1}]": v for i, v in enumerate(y)})
    return block.get_outputs()


@pytest.mark.parametrize("t", [0.0, 0.99, 1.0, 1.7, 3.3])
def test_each_fault_kind_equals_its_formula(t):
    y = [0.02, -0.3]
    cases = [
        (Bias(1, start=1.0, value=0.1), lambda: y[0] + 0.1),
        (Drift(1, start=1.0, rate=0.05), lambda: y[0] + 0.05 * (t - 1.0)),
        (Sinusoid(1, start=1.0, amplitude=0.35, omega=0.5, offset=0.4),
         lambda: y[0] + 0.35 * (math.cos(0.5 * t) + 0.4)),
        (Gain(1, start=1.0, factor=0.5), lambda: 0.5 * y[0]),
        (Stuck(1, start=1.0, value=0.07), lambda: 0.07),
        (Dropout(1, start=1.0, period=1.0, duration=0.5),
         lambda: 0.0 if math.fmod(t - 1.0, 1.0) < 0.5 else y[0]),
    ]
    for fault, formula in cases:
        o = out_at(FaultBlock("f", 2, [fault]), t, y)
        expected = formula() if t >= 1.0 else y[0]
        assert o["y_f[1]"] == pytest.approx(expected, abs=1e-15), fault.kind
        assert o["y_f[2]"] == y[1]
        assert o["f[1]"] == pytest.approx(expected - y[0], abs=1e-15)


def test_faults_compose_in_order_and_respect_windows():
    b = FaultBlock("f", 1, [Gain(1, factor=2.0), Bias(1, value=1.0, stop=2.0)])
    assert out_at(b, 1.0, [3.0])["y_f[1]"] == 7.0
    assert out_at(b, 2.0, [3.0])["y_f[1]"] == 6.0


def test_noise_is_seeded_and_drawn_once_per_time():
    def series(seed):
        b = FaultBlock("f", 1, [Noise(1, std=0.1, seed=seed)])
        vals = []
        for k in range(200):
            vals.append(out_at(b, k * 0.01, [0.0])["y_f[1]"])
            assert out_at(b, k * 0.01, [0.0])["y_f[1]"] == vals[-1]
        return np.array(vals)

    a, b = series(3), series(3)
    assert np.array_equal(a, b)
    expected = 0.1 * np.random.default_rng(3).standard_normal(200)
    np.testing.assert_allclose(a, expected)


def test_stuck_without_value_holds_the_value_at_start():
    b = FaultBlock("f", 1, [Stuck(1, start=1.0)])
    assert out_at(b, 0.5, [1.0])["y_f[1]"] == 1.0
    assert out_at(b, 1.0, [2.0])["y_f[1]"] == 2.0
    assert out_at(b, 1.5, [5.0])["y_f[1]"] == 2.0


def test_bad_faults_are_listed():
    with pytest.raises(ValueError, match="sensor 3 is out of range.*needs a 'value'"):
        FaultBlock("f", 2, [Bias(3, value=1.0), Bias(1)])


def test_bump_formula_and_step_average_velocity():
    bump = Bump(0.1, 5.0, 12.5, 0.5)
    t = 0.5 + 0.1
    assert bump.z0(t) == pytest.approx(0.05 * (1 - math.cos(2 * math.pi * 12.5 * 0.1 / 5)))
    assert bump.z0(0.4) == 0.0 and bump.z0(0.5 + 0.4 + 1e-9) == 0.0
    road = RoadBlock("r", bump, 0.01)
    z = 0.0
    for k in range(120):
        road.time = k * 0.01
        z += road.get_outputs()["w"] * 0.01
        assert z == pytest.approx(bump.z0((k + 1) * 0.01), abs=1e-12)


def test_paper_formula_is_the_printed_sequence():
    r = PaperFormula(Ts=0.01)
    for k in (0, 1, 7, 50):
        assert r.w(k * 0.01) == pytest.approx(0.05 * math.cos(math.pi * k) *
                                              math.sin(0.26 * math.pi * k))


def test_iso8608_psd_matches_the_class_in_its_band():
    """Welch PSD of the generated spatial profile against Gd(n) of ISO 8608 class C."""
    road = ISO8608("C", speed=10.0, seed=1, n_min=0.05, n_max=2.0, n_waves=600)
    dx = 0.05
    x = np.arange(0, 4000, dx)
    z = np.array([road.z0(xi / road.V) for xi in x])
    f, pxx = welch(z, fs=1 / dx, nperseg=4096)
    band = (f > 0.1) & (f < 1.5)
    ratio = pxx[band] / ISO8608.psd("C", f[band])
    assert 0.6 < np.median(ratio) < 1.5
    with pytest.raises(ValueError, match="class 'Z'"):
        ISO8608("Z")


def test_a_design_is_made_once_per_process_and_copied_for_each_use():
    """A campaign's points share their controller's design: equal inputs build once, each
    caller gets its own copy; other inputs build again."""
    from orftpc_cosim.control.orftpc import designed

    calls = []

    def build(a, scale=1.0):
        calls.append(a)
        return {"gain": np.asarray(a) * scale}

    first = designed(build, np.array([1.0, 2.0]), scale=2.0)
    again = designed(build, np.array([1.0, 2.0]), scale=2.0)
    other = designed(build, np.array([1.0, 2.5]), scale=2.0)
    assert len(calls) == 2
    np.testing.assert_array_equal(first["gain"], again["gain"])
    assert first is not again and first["gain"] is not again["gain"]
    assert other["gain"][1] == 5.0


class _Recording:
    """A stand-in for a designed ORFTPC: records what ``step`` is given and returns fixed
    diagnostics, so that the slave's port mapping is tested alone."""

    def __init__(self, observer=True, mpc="online"):
        from types import SimpleNamespace

        from orftpc_cosim.control.settings import ORFTPCSettings

        self.model = SimpleNamespace(nx=4, ny=2, n_vertices=2)
        self.settings = ORFTPCSettings(mpc=mpc, preview_horizon=4)
        self.observer = object() if observer else None
        self.u_limit, self.enabled = 1500.0, True
        self.calls = []

    def step(self, y, w=None):
        from orftpc_cosim.control.orftpc import Diagnostics

        self.calls.append((np.array(y), w))
        d = Diagnostics(status="inaccurate", gamma=float("nan"), rho=np.array([0.25, 0.75]),
                        x_hat=np.array([1.0, 2.0, 3.0, 4.0]), f_hat=np.array([5.0, 6.0]),
                        slack=0.5, path="ipm-cold", clipped=True, solve_time=1e-3)
        return np.array([42.0]), d


def test_the_controller_slave_maps_ports_to_the_controllers_arrays():
    """``ORFTPCController``: the measurements reach ``step`` in sensor order whatever order the
    master sets them in, ``w`` only with preview (and the road ahead, in order, with the
    preview MPC); the outputs are the diagnostics by name (status and path as their trace
    codes, gamma 0 until one is certified); the tunables reach the controller; the
    observer-less slave reads ``x[i]``."""
    from orftpc_cosim.blocks.controller import ORFTPCController
    from orftpc_cosim.control.solution import SOLVE_PATHS, STATUS_CODES

    c = _Recording()
    slave = ORFTPCController("controller", c, preview=True, constrained=True,
                             solver_path=True)
    assert list(slave.inputs) == ["y_f[1]", "y_f[2]", "w"]
    slave.set_inputs({"w": 0.3, "y_f[2]": -2.0, "y_f[1]": 7.0})
    (y, w), = c.calls
    np.testing.assert_array_equal(y, [7.0, -2.0])
    assert w == [0.3]
    out = slave.get_outputs()
    assert out == {"u": 42.0, "mpc_status": float(STATUS_CODES["inaccurate"]), "gamma": 0.0,
                   "rho[1]": 0.25, "rho[2]": 0.75, "xhat[1]": 1.0, "xhat[2]": 2.0,
                   "xhat[3]": 3.0, "xhat[4]": 4.0, "fhat[1]": 5.0, "fhat[2]": 6.0,
                   "output_slack": 0.5, "mpc_solver": float(SOLVE_PATHS["ipm-cold"])}
    assert slave.outputs["output_slack"].unit == "m" and len(slave.diagnostics) == 1
    slave.u_limit, slave.enabled = 300, 0
    assert (c.u_limit, c.enabled) == (300.0, False)
    plain = ORFTPCController("controller", _Recording(observer=False))
    assert list(plain.inputs) == ["x[1]", "x[2]", "x[3]", "x[4]"]
    assert "output_slack" not in plain.outputs and "mpc_solver" not in plain.outputs
    plain.set_inputs({f"x[{i}]": float(i) for i in (4, 3, 2, 1)})
    (y, w), = plain.controller.calls
    np.testing.assert_array_equal(y, [1.0, 2.0, 3.0, 4.0])
    assert w is None
    ahead = ORFTPCController("controller", _Recording(mpc="preview"), preview=True)
    assert list(ahead.inputs) == ["y_f[1]", "y_f[2]", "w", "w_ahead[1]", "w_ahead[2]",
                                  "w_ahead[3]"]
    ahead.set_inputs({"w_ahead[3]": 4.0, "w": 1.0, "w_ahead[1]": 2.0, "w_ahead[2]": 3.0,
                      "y_f[1]": 0.0, "y_f[2]": 0.0})
    (_, w), = ahead.controller.calls
    assert w == [1.0, 2.0, 3.0, 4.0]
