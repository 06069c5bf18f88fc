"""cosim run / compare, and swapping the plant behind the controller's port names."""

import shutil

import numpy as np
import pandas as pd
import pytest
from fmpy import simulate_fmu

from master.cli import main as cosim
from orftpc_cosim.app.runner import run_scenario
from orftpc_cosim.app.scenario import parse_scenario


def test_cosim_run_single_fmu_reproduces_fmpy(tmp_path, quarter_car_fmu):
    shutil.copy(quarter_car_fmu, tmp_path / "plant.fmu")
    (tmp_path / "system.toml").write_text(
        '[experiment]\nstop_time = 1.0\nstep = 0.01\n[components.plant]\nfmu = "plant.fmu"\n'
        'parameters = { w = 0.1, Ns = 1e5 }\n')
    assert cosim(["run", str(tmp_path / "system.toml"), "--out", str(tmp_path / "out")]) == 0
    tr = pd.read_csv(tmp_path / "out" / "trace.csv")
    ref = simulate_fmu(str(quarter_car_fmu), stop_time=1.0, output_interval=0.01,
                       start_values={"w": 0.1, "Ns": 1e5})
    np.testing.assert_allclose(tr["plant.x3"], ref["x3"], rtol=1e-12, atol=1e-16)
    assert (tmp_path / "out" / "trace.parquet").exists()


def test_compare_passes_identical_and_fails_perturbed(tmp_path, capsys):
    t = np.linspace(0, 1, 101)
    ref = pd.DataFrame({"time": t, "a": np.sin(6 * t), "b": t})
    ref.to_csv(tmp_path / "ref.csv", index=False)
    ref.to_csv(tmp_path / "same.csv", index=False)
    bad = ref.copy()
    bad.loc[50, "a"] += 0.5
    bad = bad.drop(columns="b")
    bad.to_csv(tmp_path / "bad.csv", index=False)
    assert cosim(["compare", str(tmp_path / "ref.csv"), str(tmp_path / "same.csv")]) == 0
    assert cosim(["compare", str(tmp_path / "ref.csv"), str(tmp_path / "bad.csv")]) == 1
    out = capsys.readouterr().out
    assert "FAIL" in out and "missing in the candidate" in out
    late = ref.assign(time=t + 5)
    late.to_csv(tmp_path / "late.csv", index=False)
    assert cosim(["compare", str(tmp_path / "ref.csv"), str(tmp_path / "late.csv")]) == 1
    assert "do not overlap" in capsys.readouterr().out


def test_cosim_reports_bad_system_without_traceback(tmp_path, capsys):
    (tmp_path / "s.toml").write_text('[components.p]\nfmu = "none.fmu"\n[[connections]]\n'
                                     'from = "p.y"\nto = "q.u"\n')
    assert cosim(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "none.fmu" in err and "Traceback" not in err


def test_plant_swap_through_port_mapping(tmp_path, quarter_car_fmu, linear_quarter_car_fmu):
    """Each FMU is addressed by path with mapped ports; the same controller runs against either
    plant, and with Ns = 0 on the nonlinear one both give the same trace."""
    x3 = {}
    for plant, fmu, params in (("nonlinear", quarter_car_fmu, {"Ns": 0.0}),
                               ("linear", linear_quarter_car_fmu, {})):
        shutil.copy(fmu, tmp_path / f"{plant}.fmu")
        scn = parse_scenario({
            "simulation": {"Ts": 0.01, "stop_time": 1.5},
            "plant": {"fmu": f"{plant}.fmu", "parameters": params,
                      "ports": {"u": "u", "w": "w", "x3": "x3"}},
            "variants": [{"name": "lqr", "controller": "lqr"}]})
        tr = run_scenario(scn, None, tmp_path).traces["lqr"]
        assert tr["controller.u"].abs().max() > 10
        x3[plant] = tr["plant.x3"].to_numpy()
    np.testing.assert_allclose(x3["nonlinear"], x3["linear"], atol=1e-12)


def test_port_mapping_to_a_missing_variable_is_named(tmp_path, quarter_car_fmu):
    shutil.copy(quarter_car_fmu, tmp_path / "p.fmu")
    scn = parse_scenario({"plant": {"fmu": "p.fmu", "ports": {"u": "F_act"}},
                          "variants": [{"name": "p", "controller": "passive"}]})
    from orftpc_cosim.errors import ScenarioError

    with pytest.raises(ScenarioError, match=r"plant.ports.u = 'F_act' is not a variable of "
                                            r"the plant p.fmu; expected a real input \(the "
                                            r"plant's: u, w\)"):
        run_scenario(scn, None, tmp_path)


def test_linear_plant_example_runs_the_controller_unchanged(tmp_path):
    """examples/linear_plant.toml: the same ORFTPC settings against the linear plant FMU."""
    import json

    from orftpc_cosim.app.cli import main as orftpc

    out = tmp_path / "linear"
    assert orftpc(["run", "examples/linear_plant.toml", "--out", str(out), "--quiet",
                   "--no-figures", "--variant", "passive", "--variant",
                   "dynamic_fault_offline"]) == 0
    m = json.loads((out / "metrics.json").read_text())["variants"]
    assert m["dynamic_fault_offline"]["body_acc_rms"] <= 0.7 * m["passive"]["body_acc_rms"]
    assert m["dynamic_fault_offline"]["u_max"] <= 1500.0 + 1e-9
    meta = json.loads((out / "variants" / "passive" / "trace.meta.json").read_text())
    assert "LinearQuarterCar" in json.dumps(meta)
