"""Scenario validation and the CLIs' handling of user errors."""

import pytest

from orftpc_cosim.app.cli import main
from orftpc_cosim.app.scenario import load_scenario, parse_scenario
from orftpc_cosim.errors import ScenarioError


def test_paper_scenario_parses():
    scn = load_scenario("examples/paper.toml")
    assert scn.Ts == 0.01 and scn.sensors == ["x3", "x4"]
    assert [v.name for v in scn.variants][0] == "passive"
    by_name = {v.name: v for v in scn.variants}
    assert by_name["single_sensor_dynamic_fault"].sensors == ["x3"]
    off = by_name["dynamic_fault_offline"].settings
    assert off.mpc == "offline" and off.offline_levels == 20 and len(off.offline_state) == 4


def test_the_paper_scenario_uses_the_validated_tuning_and_the_old_defaults_stay_reachable():
    """examples/paper.toml's dynamic_fault and dynamic_fault_preview_mpc are
    examples/paper_untuned.toml's dynamic_fault_tuned and dynamic_fault_preview_mpc_tuned (the
    tuning examples/validation.toml validates), setting for setting;
    paper_untuned.toml's dynamic_fault keeps the earlier defaults (method.md 7.2's
    normalization, no stroke limit) and every variant of paper.toml is in it."""
    from dataclasses import asdict

    from orftpc_cosim.model.lpv import QUARTER_CAR_SX

    paper = {v.name: v for v in load_scenario("examples/paper.toml").variants}
    untuned = {v.name: v for v in load_scenario("examples/paper_untuned.toml").variants}
    assert asdict(paper["dynamic_fault"].settings) == asdict(
        untuned["dynamic_fault_tuned"].settings)
    assert asdict(paper["dynamic_fault_preview_mpc"].settings) == asdict(
        untuned["dynamic_fault_preview_mpc_tuned"].settings)
    assert paper["dynamic_fault"].settings.stroke_limit == 0.045
    old = untuned["dynamic_fault"].settings
    assert old.stroke_limit is None and old.state_scale == list(QUARTER_CAR_SX)
    assert set(paper) <= set(untuned)


def test_unknown_keys_and_wrong_types_are_all_reported():
    with pytest.raises(ScenarioError) as e:
        parse_scenario({"simulation": {"Ts": "fast", "stopp": 1.0},
                        "road": {"kind": "bump", "hight": 0.1},
                        "variants": [{"name": "a", "controller": "pid"}]})
    msg = str(e.value)
    assert "simulation.Ts has the wrong type; expected float, got str" in msg
    assert "unknown key simulation.stopp" in msg and "unknown key road.hight" in msg
    assert "controller 'pid' is unknown" in msg


def test_cli_user_error_exits_1_without_traceback(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[plant]\nfmu = "missing.fmu"\n[[variants]]\nname = "p"\n'
                   'controller = "passive"\n')
    assert main(["run", str(bad), "--out", str(tmp_path / "o"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "missing.fmu" in err and "does not exist" in err and "Traceback" not in err
    assert main(["run", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")]) == 1
    bad.write_text("[simulation]\nTs = 0.01\nwhat = 1\n")
    assert main(["run", str(bad), "--out", str(tmp_path / "o")]) == 1
    assert "unknown key simulation.what" in capsys.readouterr().err


def test_build_fmus_command(tmp_path):
    assert main(["build-fmus", "--out", str(tmp_path), "--fmu", "QuarterCar"]) == 0
    assert (tmp_path / "QuarterCar.fmu").stat().st_size > 0
