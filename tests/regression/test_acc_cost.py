"""The body acceleration in the MPC's cost (examples/acc_cost.toml, method.md 5.2): closed-loop
runs of the paper's scenario, the road unknown, against passive and the paper's Q, R."""

import json

import pytest

from orftpc_cosim.app.cli import main


@pytest.fixture(scope="module")
def acc_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("acc_cost")
    args = ["run", "examples/acc_cost.toml", "--out", str(out), "--quiet", "--no-figures"]
    for v in ("passive", "dynamic_fault", "dynamic_fault_acc_cost"):
        args += ["--variant", v]
    assert main(args) == 0
    return json.loads((out / "metrics.json").read_text())["variants"]


def test_the_acceleration_cost_cuts_its_rms_by_more_than_half(acc_run):
    """With ``acc_weight = 1e5`` every sample is certified and the body-acceleration RMS falls
    below half of passive's, well below the paper's Q, R (-43%); peak and RMS of the tire
    deflection fall too. The peak stroke rises above passive's: with the road unknown no
    tried weight brought it below (docs/method.md 7.5)."""
    p, q, a = (acc_run[k] for k in ("passive", "dynamic_fault", "dynamic_fault_acc_cost"))
    assert a["mpc_status_counts"]["optimal"] + a["mpc_status_counts"]["skipped"] == 401
    assert a["body_acc_rms"] < 0.5 * p["body_acc_rms"] < q["body_acc_rms"]
    assert a["body_acc_max"] < q["body_acc_max"] < p["body_acc_max"]
    for key in ("tire_defl_max", "tire_defl_rms", "susp_defl_rms"):
        assert a[key] < p[key]
    assert a["susp_defl_max"] > p["susp_defl_max"]
