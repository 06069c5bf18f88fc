"""Closed-loop runs of the paper's scenario through the CLI (FMU plant, master, blocks)."""

import json
import math
from pathlib import Path

import pytest

from orftpc_cosim.app.cli import main

REFERENCE = Path(__file__).parent / "reference" / "paper_metrics.json"
#: Wall-clock figures: they differ from run to run, the regression leaves them out.
WALL_CLOCK = ("wall_time_s", "solve_time_median_ms", "solve_time_p95_ms",
    "solve_time_p99_ms", "solve_time_max_ms")


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    assert main(["run", "examples/paper.toml", "--out", str(out), "--quiet"]) == 0
    return out, json.loads((out / "metrics.json").read_text())["variants"]


#: Relative tolerance of the regression: what another CPU must meet (issue: results that do
#: not move with the machine). Measured between two OpenBLAS kernels of one machine
#: (Haswell against Sandybridge, benchmarks/cpu_agreement.py): at most 1.3e-10 relative on
#: every metric of every variant but the hybrid ones, 2.3e-7 (below).
REL_TOL = 1e-4
#: Variants with a tolerance of their own: none. The hybrid MPC had 1e-3: its reduced solve
#: stopped at the first centred point below its gap bound, so whether it took one centring
#: or two, a decision rounding could turn, moved its answer by up to its gap (1e-2 of the
#: cost): 7.6e-5 between the kernels, 1.8e-3 ahead on the tuned scenario. Its answer is now
#: the central point at the fixed point of the gap (orftpc_cosim.control.reduced): 2.3e-7
#: on both (benchmarks/cpu_agreement.py).
VARIANT_TOL: dict[str, float] = {}
#: Which start of the solver gave each gain (warm or cold) is the solver's path, not the
#: result: the online selection is the central point, whichever start reached it.
PATH_ONLY = ("mpc_solver_paths",)


def test_every_variant_reproduces_the_stored_reference_run(paper_run):
    """The closed-loop regression: every metric of every variant of the paper scenario equals
    the stored run (tests/regression/reference/paper_metrics.json) to ``REL_TOL`` relative
    (``VARIANT_TOL`` where one is set; integers exactly), the solver paths aside; the message
    lists every difference."""
    ref = json.loads(REFERENCE.read_text())["variants"]
    got = paper_run[1]
    differences = []
    assert sorted(got) == sorted(ref)
    for variant, metrics in ref.items():
        for key, want in metrics.items():
            have = got[variant].get(key)
            if key in PATH_ONLY:
                continue
            same = (math.isclose(have, want, rel_tol=VARIANT_TOL.get(variant, REL_TOL),
                                 abs_tol=1e-12)
                    if isinstance(want, float) and isinstance(have, float) else have == want)
            if not same:
                differences.append(f"{variant}.{key}: reference {want!r}, now {have!r}")
        extra = set(got[variant]) - set(metrics) - set(WALL_CLOCK)
        differences += [f"{variant}.{k}: not in the reference" for k in sorted(extra)]
    assert not differences, "\n".join(differences)


def test_passive_matches_method_md(paper_run):
    """method.md section 6: passive body-acceleration RMS 1.53 m/s^2, peak stroke 0.074 m."""
    m = paper_run[1]["passive"]
    assert m["body_acc_rms"] == pytest.approx(1.53, abs=0.01)
    assert m["susp_defl_max"] == pytest.approx(0.074, abs=0.001)
    assert m["stroke_violations"] > 0 and m["u_max"] == 0


def test_descriptor_observer_with_road_unknown_behaves_like_passive(paper_run):
    """method.md 4.2: x_hat is a model simulation that never sees the road."""
    m = paper_run[1]
    assert m["descriptor_road_unknown"]["body_acc_rms"] == pytest.approx(
        m["passive"]["body_acc_rms"], rel=0.02)
    assert m["descriptor_road_unknown"]["road_known"] is False


def test_dynamic_fault_observer_cuts_body_acceleration_by_30_percent(paper_run):
    out, m = paper_run
    dfo, passive = m["dynamic_fault"], m["passive"]
    assert dfo["road_known"] is False and dfo["true_state"] is False
    assert dfo["body_acc_rms"] <= 0.70 * passive["body_acc_rms"], (
        f"body_acc_rms {dfo['body_acc_rms']:.3f} vs passive {passive['body_acc_rms']:.3f}")
    assert dfo["u_max"] <= 1500.0 + 1e-9
    import pandas as pd

    tr = pd.read_csv(out / "variants" / "dynamic_fault" / "trace.csv")
    assert tr["controller.u"].abs().max() <= 1500.0 + 1e-9
    # optimal, skipped, inaccurate, and no certified solution: infeasible, stall, uncertified
    assert set(tr["controller.mpc_status"].unique()) <= {0.0, 1.0, 2.0, 3.0, 5.0, 6.0}
    for key in ("controller.gamma", "controller.rho[1]", "controller.xhat[3]",
                "controller.fhat[1]"):
        assert key in tr.columns


def test_offline_mode_cuts_body_acceleration_by_30_percent_with_the_road_unknown(paper_run):
    """method.md 5.3, the real-time mode: every sample inside the offline levels but a few
    (the soft stroke limit of the tuning shrinks the levels: 6 of 401 samples beyond the
    outermost, its gain used there)."""
    out, m = paper_run
    off, passive = m["dynamic_fault_offline"], m["passive"]
    assert off["mpc"] == "offline" and off["road_known"] is False
    assert off["body_acc_rms"] <= 0.70 * passive["body_acc_rms"]
    import pandas as pd

    tr = pd.read_csv(out / "variants" / "dynamic_fault_offline" / "trace.csv")
    assert tr["controller.u"].abs().max() <= 1500.0 + 1e-9
    status = tr["controller.mpc_status"]
    assert set(status.unique()) <= {0.0, 4.0} and (status == 4.0).sum() <= 0.02 * len(tr)
    assert off["mpc_status_counts"]["outside"] == (status == 4.0).sum()


def test_outputs_are_written(paper_run):
    out, m = paper_run
    assert set(m) == set(json.loads(REFERENCE.read_text())["variants"])
    for name in ("trace.csv", "metrics.json", "control.png", "passive_vs_active.png",
                 "states.png", "fault.png"):
        assert (out / name).stat().st_size > 0
    for v in m.values():
        for key in ("body_acc_max", "body_acc_rms", "susp_defl_max", "susp_defl_rms",
                    "tire_defl_max", "tire_defl_rms", "u_max", "stroke_violations"):
            assert math.isfinite(v[key])


def _numbers_agree(doc: str, fresh: str, rel: float) -> bool:
    """A printed number equals a fresh one to the precision shown (half a unit of its last
    digit) within the relative tolerance ``rel``."""
    a, b = (float(t.rstrip("%")) for t in (doc, fresh))
    digits = doc.rstrip("%").split("e")[0]
    unit = 10.0 ** -(len(digits.split(".")[1]) if "." in digits else 0)
    if "e" in doc:
        unit *= 10.0 ** int(doc.split("e")[1])
    return abs(a - b) <= 0.5 * unit + rel * abs(b) + 1e-12


@pytest.mark.parametrize("doc", ["README.md", "docs/results.md"])
def test_the_docs_print_what_the_paper_run_prints(paper_run, doc):
    """The block ``results:paper`` of the docs (written by docs/make_results.py) equals what
    this fresh run prints, number by number, to the precision shown, within the
    regression's tolerance."""
    import importlib.util

    root = Path(__file__).parents[2]
    spec = importlib.util.spec_from_file_location("make_results", root / "docs" /
                                                  "make_results.py")
    make_results = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_results)
    BLOCK, printed = make_results.BLOCK, make_results.printed
    text = (root / doc).read_text()
    blocks = {m.group(2): m.group(0) for m in BLOCK.finditer(text)}
    shown = blocks["paper"].split("```")[1].strip().splitlines()
    fresh = printed(paper_run[1]).splitlines()
    assert len(shown) == len(fresh), f"{doc}: {len(shown)} lines, the run prints {len(fresh)}"
    for a, b in zip(shown, fresh):
        ta, tb = a.replace("{", " ").replace("}", " ").replace(",", " ").split(), \
            b.replace("{", " ").replace("}", " ").replace(",", " ").split()
        assert len(ta) == len(tb), f"{doc}: {a!r} against {b!r}"
        for x, y in zip(ta, tb):
            try:
                float(y.rstrip("%"))
            except ValueError:
                assert x == y, f"{doc}: {a!r} against {b!r}"
                continue
            assert _numbers_agree(x, y, REL_TOL), f"{doc}: {x} where the run prints {y}, in {b!r}"


def test_the_hybrid_mpc_is_within_two_percent_of_the_online_mpc(paper_run):
    """Issue #23: the hybrid MPC (method.md 5.4) keeps the online MPC's body-acceleration
    RMS within 2% while most samples solve only the reduced problem."""
    m = paper_run[1]
    hybrid, online = m["dynamic_fault_hybrid"], m["dynamic_fault"]
    assert hybrid["body_acc_rms"] == pytest.approx(online["body_acc_rms"], rel=0.02)
    assert hybrid["u_max"] <= 1500.0 + 1e-9
    paths = hybrid["mpc_solver_paths"]
    # the soft stroke limit's relaxations ask for full solves too: 21% of the samples
    assert paths["reduced"] >= 0.75 * sum(paths.values())


def test_the_hybrid_mpc_ahead_gives_every_gain_by_the_reduced_problem(paper_run):
    """Issue #23, ``hybrid_ahead``: the full solves leave the samples (each sample's gain the
    reduced problem's) at a body-acceleration RMS within the issue's 2% of the online MPC's
    (+1.5% measured on the tuned scenario)."""
    m = paper_run[1]
    ahead, online = m["dynamic_fault_hybrid_ahead"], m["dynamic_fault"]
    assert ahead["body_acc_rms"] == pytest.approx(online["body_acc_rms"], rel=0.02)
    paths = ahead["mpc_solver_paths"]
    assert paths["reduced"] >= 0.98 * sum(paths.values())


def test_the_tuned_default_beats_passive_on_all_six_table2_metrics(paper_run):
    """Issue #24 item 2, in the paper scenario with the road unknown: the validated tuning
    (examples/tuning.toml's choice) cuts body-acceleration RMS by at least 46% against
    passive and every Table 2 metric by at least 1% (the choice's margin)."""
    from orftpc_cosim.app.pareto import TABLE2

    m = paper_run[1]
    change = {k: m["dynamic_fault"][k] / m["passive"][k] - 1.0 for k in TABLE2}
    assert change["body_acc_rms"] <= -0.46, change
    assert all(c <= -0.01 for c in change.values()), change


def test_the_road_previewed_in_the_mpc_cuts_body_acceleration_by_60_percent(paper_run):
    """Issue #24 item 3 (method.md 5.5): with the road known 0.5 s ahead in the MPC's
    prediction, at least -60% body-acceleration RMS against passive, every Table 2 metric
    below passive's, the input within its bound and no sample without a solution; and
    above the clairvoyant least on the linear vertex (examples/stroke_bound.py's 0.3375 m/s^2
    against passive's 1.511: no causal controller beats it by more than the nonlinear spring
    and the sampling could explain)."""
    from orftpc_cosim.app.pareto import TABLE2

    m = paper_run[1]
    preview = m["dynamic_fault_preview_mpc"]
    change = {k: preview[k] / m["passive"][k] - 1.0 for k in TABLE2}
    assert change["body_acc_rms"] <= -0.60, change
    assert all(c < 0 for c in change.values()), change
    assert preview["road_known"] and preview["mpc"] == "preview"
    assert preview["mpc_status_counts"]["optimal"] == 401 and preview["u_max"] <= 1500.0
    assert change["body_acc_rms"] > 0.3375 / 1.511 - 1 - 0.05
