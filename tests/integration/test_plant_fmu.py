"""The plant FMU: validation, parameters, and accuracy against a tight scipy solution."""

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from master import Settings, System, load_fmu, run
from orftpc_cosim.blocks.roads import Bump, RoadBlock


def rhs(t, x, u, w, p):
    """method.md section 1, written here independently of the FMU source."""
    x1, x2, x3, x4 = x
    fs = p["ks"] * x3 + p["Ns"] * x3 ** 3 + p["cs"] * (x4 - x2)
    ft = p["kus"] * x1 + p["cus"] * (x2 - w)
    return [x2 - w, (fs - ft + u) / p["mus"], x4 - x2, (-fs - u) / p["ms"]]


P = dict(ms=973.0, mus=114.0, ks=42720.0, cs=1095.0, kus=101115.0, cus=14.6, Ns=2e5)


def test_fmu_validates_without_problems(quarter_car_fmu, linear_quarter_car_fmu):
    for fmu in (quarter_car_fmu, linear_quarter_car_fmu):
        assert validate_fmu(str(fmu)) == []
        md = read_model_description(str(fmu))
        assert md.coSimulation.needsExecutionTool is False


def test_fmu_interface_and_units(quarter_car_fmu):
    md = read_model_description(str(quarter_car_fmu))
    by = {v.name: v for v in md.modelVariables}
    assert {n for n, v in by.items() if v.causality == "input"} == {"u", "w"}
    assert {n for n, v in by.items() if v.causality == "output"} == {
        "x1", "x2", "x3", "x4", "body_acc", "tire_force"}
    assert {"ms", "mus", "ks", "cs", "kus", "cus", "Ns"} <= {
        n for n, v in by.items() if v.causality == "parameter"}
    assert by["ms"].unit == "kg" and by["u"].unit == "N" and float(by["kus"].start) == 101115.0


def test_bump_response_matches_scipy_to_1e6(quarter_car_fmu):
    """Over a bump with a ZOH road velocity (as the master feeds it), the FMU's RK4 sub-stepping
    agrees with a tight-tolerance solve_ivp to better than 1e-6 relative."""
    h, T = 0.01, 1.5
    bump = Bump(0.1, 5.0, 12.5, 0.2)
    road = RoadBlock("road", bump, h)
    plant = load_fmu("plant", quarter_car_fmu, {"Ns": P["Ns"]})
    res = run(System([road, plant], [("road.w", "plant.w")]), Settings(stop_time=T, step=h))
    tr = res.trace
    x = np.zeros(4)
    ref = [x.copy()]
    n = round(T / h)
    for k in range(n):
        w = road.velocity(k * h)
        sol = solve_ivp(rhs, (k * h, (k + 1) * h), x, args=(0.0, w, P), method="DOP853",
                        rtol=1e-12, atol=1e-14)
        x = sol.y[:, -1]
        ref.append(x.copy())
    ref = np.array(ref)
    for i in range(4):
        got = tr[f"plant.x{i + 1}"].to_numpy()
        scale = np.max(np.abs(ref[:, i]))
        assert np.max(np.abs(got - ref[:, i])) / scale < 1e-6, f"x{i + 1}"
    acc = tr["plant.body_acc"].to_numpy()
    ref_acc = np.array([rhs(0, xx, 0.0, road.velocity(k * h), P)[3] for k, xx in enumerate(ref)])
    # body_acc at t_k is reported with the input held over the step that ended at t_k
    assert np.max(np.abs(acc[1:] - np.array([rhs(0, xx, 0.0, road.velocity((k) * h), P)[3]
                                             for k, xx in enumerate(ref[1:])]))) < 1e-4
    assert np.max(np.abs(ref_acc)) > 1.0


def test_parameters_are_settable_per_run(quarter_car_fmu, linear_quarter_car_fmu):
    """Ns = 0 on the nonlinear FMU reproduces the linear FMU; a stiffer ks changes the answer."""
    def final(fmu, start):
        plant = load_fmu("plant", fmu, {"w": 0.2, **start})
        return run(System([plant]), Settings(stop_time=0.5, step=0.01)).trace.iloc[-1]

    lin = final(linear_quarter_car_fmu, {})
    zero = final(quarter_car_fmu, {"Ns": 0.0})
    cubic = final(quarter_car_fmu, {})
    assert np.allclose(lin.to_numpy(), zero.to_numpy(), rtol=1e-12, atol=1e-15)
    assert abs(cubic["plant.x3"] - zero["plant.x3"]) > 1e-6
    with pytest.raises(ValueError, match="no variable 'Nss'"):
        load_fmu("plant", quarter_car_fmu, {"Nss": 1.0})


def test_the_model_and_the_fmu_share_their_parameter_defaults(quarter_car_fmu):
    """The defaults are written once (the FMU source); the controller's model reads them."""
    from dataclasses import asdict

    from fmpy import read_model_description

    from orftpc_cosim.model.quarter_car import QuarterCarParameters

    starts = {v.name: float(v.start) for v in read_model_description(
        str(quarter_car_fmu)).modelVariables if v.causality == "parameter"}
    for name, value in asdict(QuarterCarParameters()).items():
        assert starts[name] == value, name


def test_the_fmus_run_on_their_own_sources(quarter_car_fmu, linear_quarter_car_fmu):
    """In a process where the project's packages cannot be imported, each shipped FMU runs on
    the sources it bundles (its model and its variable tables) and gives the same body
    velocity as in this process."""
    import subprocess
    import sys

    from fmpy import simulate_fmu

    script = ("import sys\n"
              "sys.modules['fmu_models'] = sys.modules['orftpc_cosim'] = None\n"
              "from fmpy import simulate_fmu\n"
              "for f in sys.argv[1:]:\n"
              "    r = simulate_fmu(f, stop_time=0.1, output_interval=0.01, "
              "start_values={'u': 100.0})\n"
              "    print(repr(float(r['x4'][-1])))\n")
    fmus = [str(quarter_car_fmu), str(linear_quarter_car_fmu)]
    out = subprocess.run([sys.executable, "-c", script, *fmus], capture_output=True,
                         text=True, check=True).stdout.split()
    here = [float(simulate_fmu(f, stop_time=0.1, output_interval=0.01,
                               start_values={"u": 100.0})["x4"][-1]) for f in fmus]
    assert [float(v) for v in out] == here and here[0] != 0.0
