"""The designed ORFTPC controller over arrays (orftpc_cosim.control.orftpc): one step against
the method's equations written out by hand, the tunables, the observer-less mode."""

import numpy as np
import pytest

from orftpc_cosim.app.runner import sensor_matrix
from orftpc_cosim.control.orftpc import ORFTPC, design_controller
from orftpc_cosim.control.settings import ORFTPCSettings
from orftpc_cosim.model.lpv import quarter_car_lpv
from orftpc_cosim.model.quarter_car import QuarterCarParameters

SENSORS = ["x3", "x4"]


def physical_model():
    return quarter_car_lpv(QuarterCarParameters(), 0.01, 0.2, sensor_matrix(SENSORS))


@pytest.fixture(scope="module")
def offline() -> ORFTPC:
    """Dynamic-fault observer and the offline MPC: its gain is a table lookup, so a sample
    can be computed by hand."""
    return design_controller(physical_model(), ORFTPCSettings(
        mpc="offline", offline_state=[0.05, 1.0, 0.1, 1.0], offline_levels=6))


def by_hand(c: ORFTPC, ys, applied=lambda un: un):
    """Per sample ``(x_hat_n, f_hat_n, u_n)`` by method.md 4.4 and 5.3 written out: ``y_n =
    Sy^-1 y``; the filtered estimate ``eta(k|k) = eta(k|k-1) + A_a(rho)^-1 L(rho) (y_n - C_a
    eta(k|k-1))`` with ``rho`` of the prediction; the prediction ``eta(k+1|k) = A_a eta(k|k-1)
    + B_a u_n + L (y_n - C_a eta(k|k-1))`` with ``rho`` of the estimate and the input the
    plant was given, ``applied(u_n)``; ``u_n = clip(F x_hat, -1, 1)`` of the offline table."""
    m, obs = c.model, c.observer
    L, Aa, Ba, Ca = obs.L, obs.aug["A"], obs.aug["B"], obs.aug["C"]

    def at(rho, mats):
        return sum(r * M for r, M in zip(rho, mats))

    nx, pred, out, last = m.nx, np.zeros(m.nx + m.ny), [], None
    for y in ys:
        yn = np.linalg.solve(m.Sy, y)
        if last is not None:  # the estimate, the control and the measurement of k - 1
            est, un, yn_prev = last
            rho = m.weights(est[:nx])
            pred = at(rho, Aa) @ pred + at(rho, Ba) @ applied(un) + \
                at(rho, L) @ (yn_prev - Ca @ pred)
        rho = m.weights(pred[:nx])
        est = pred + np.linalg.solve(at(rho, Aa), at(rho, L) @ (yn - Ca @ pred))
        F, _ = c.mpc.gain(est[:nx])
        un = np.clip(F @ est[:nx], -1.0, 1.0)
        out.append((est[:nx], est[nx:], un))
        last = (est, un, yn)
    return out


YS = [np.array([0.012, -0.08]), np.array([0.010, -0.05]), np.array([0.004, 0.02])]


def test_samples_equal_the_method_written_out(offline):
    """Three samples of ``step`` against :func:`by_hand`: ``u = umax u_n``, the diagnostics
    the estimate in SI units and its scheduling."""
    c = design_controller(physical_model(), offline.settings)  # a fresh copy of the design
    m = c.model
    for y, (x, f, un) in zip(YS, by_hand(c, YS)):
        u, d = c.step(y)
        np.testing.assert_allclose(u, c.settings.umax * un, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(d.x_hat, m.Sx @ x, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(d.f_hat, m.Sy @ f, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(d.rho, m.weights(x), rtol=1e-12)
        assert d.status == "optimal" and d.path == ""


def test_the_limit_and_the_switch_act_on_u_and_on_what_the_observer_is_told(offline):
    """``u_limit`` saturates ``u`` and the observer advances with the saturated input;
    ``enabled = False`` gives ``u = 0`` and the observer advances with 0 (:func:`by_hand`
    with those inputs)."""
    ys = [3 * y for y in YS]
    umax = offline.settings.umax
    for limit, enabled in ((100.0, True), (umax, False)):
        c = design_controller(physical_model(), offline.settings)
        c.u_limit, c.enabled = limit, enabled
        cut = limit / umax if enabled else 0.0
        hand = by_hand(c, ys, lambda un, cut=cut: np.clip(un, -cut, cut))
        saturated = 0
        for y, (x, _, un) in zip(ys, hand):
            u, d = c.step(y)
            np.testing.assert_allclose(u, umax * np.clip(un, -cut, cut), rtol=1e-12,
                                       atol=1e-9)
            np.testing.assert_allclose(d.x_hat, c.model.Sx @ x, rtol=1e-12, atol=1e-15)
            saturated += bool(np.any(np.abs(un) > cut))
        assert saturated >= 2  # the limit is what made the difference
def test_without_an_observer_the_mpc_sees_the_measured_state():
    """``observer = "true-state"``: ``y`` is the state; ``x_hat`` equals it, ``f_hat`` is zero,
    and the online MPC's gain is certified at it."""
    c = design_controller(physical_model(), ORFTPCSettings(observer="true-state"))
    x = np.array([0.01, 0.2, 0.03, -0.1])
    u, d = c.step(x)
    np.testing.assert_allclose(d.x_hat, x, rtol=1e-14)
    assert np.all(d.f_hat == 0) and d.status == "optimal" and np.isfinite(d.gamma)
    assert abs(u[0]) <= c.settings.umax


def test_one_sample_runs_in_seven_files_each_entered_from_above():
    """The route of one sample of the default online MPC (``solver = "ipm"``), from the
    slave's ``set_inputs`` to ``u``, traced: the package's code it runs lies in seven files
    (the slave, the controller, the observer, the model's scheduling, the MPC, the LMIs and
    their certificate, the solver), and no file is entered from a file it called (no
    back-and-forth up the call chain)."""
    import os
    import sys

    from orftpc_cosim.blocks.controller import ORFTPCController

    root = os.path.dirname(os.path.dirname(sys.modules["orftpc_cosim"].__file__))
    c = design_controller(physical_model(), ORFTPCSettings(solver="ipm"))
    slave = ORFTPCController("controller", c)
    inputs = [{"y_f[1]": 0.01 * k, "y_f[2]": 0.1 - 0.02 * k} for k in range(4)]
    for values in inputs[:3]:
        slave.set_inputs(values)
    files, back = set(), []

    def profile(frame, event, arg):
        if event != "call":
            return
        chain, f = [], frame
        while f is not None:  # the package's files on the stack, the callee's first
            name = os.path.relpath(f.f_code.co_filename, root)
            if name.startswith("orftpc_cosim") and (not chain or chain[-1] != name):
                chain.append(name)
            f = f.f_back
        if chain:
            files.add(chain[0])
            if chain[0] in chain[2:]:
                back.append(chain)

    sys.setprofile(profile)
    try:
        slave.set_inputs(inputs[3])
    finally:
        sys.setprofile(None)
    assert sorted(files) == sorted([
        "orftpc_cosim/blocks/controller.py", "orftpc_cosim/control/orftpc.py",
        "orftpc_cosim/estimation/dynamic_fault.py", "orftpc_cosim/model/lpv.py",
        "orftpc_cosim/control/online.py", "orftpc_cosim/control/lmi.py",
        "orftpc_cosim/control/ipm.py"])
    assert not back
    assert slave.diagnostics[-1].path == "ipm"
