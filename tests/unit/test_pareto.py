"""The tuning report (orftpc_cosim.app.pareto) against a brute-force front and hand-made
campaigns."""

import numpy as np
import pandas as pd
import pytest

from orftpc_cosim.app.pareto import TABLE2, changes, chosen, on_front
from orftpc_cosim.errors import ScenarioError


def brute_front(values) -> list[bool]:
    """Pairwise, in plain Python: a row is on the front when no row dominates it."""
    out = []
    for a in values:
        if any(v != v for v in a):
            out.append(False)
            continue
        out.append(not any(all(b_ <= a_ for a_, b_ in zip(a, b))
                           and any(b_ < a_ for a_, b_ in zip(a, b))
                           for b in values if not any(v != v for v in b)))
    return out


@pytest.mark.parametrize("seed", range(5))
def test_the_front_is_the_brute_force_one_ties_and_nans_included(seed):
    rng = np.random.default_rng(seed)
    values = rng.integers(0, 6, size=(60, 3)).astype(float)  # many ties
    values[rng.integers(0, 60, size=3), rng.integers(0, 3, size=3)] = np.nan
    assert on_front(values).tolist() == brute_front(values.tolist())


def campaign(rows: dict) -> pd.DataFrame:
    """``results.parquet`` of points ``key`` -> {variant: six metric values}."""
    records = []
    for key, variants in rows.items():
        for variant, metrics in variants.items():
            records.append({"key": key, "variant": variant, "error": "", "axis:controller.Q":
                            float(key), **dict(zip(TABLE2, metrics))})
    return pd.DataFrame(records)


PASSIVE = (2.0, 1.0, 0.05, 0.02, 0.01, 0.004)


def test_the_changes_are_against_passive_at_the_same_point_and_the_choice_is_better_on_all():
    df = campaign({
        "1": {"passive": PASSIVE, "a": (1.8, 0.5, 0.06, 0.01, 0.009, 0.003)},  # peak defl +20%
        "2": {"passive": (4.0, 2.0, 0.1, 0.04, 0.02, 0.008),
              "a": (3.0, 1.2, 0.09, 0.03, 0.019, 0.007)},  # better on all: RMS -40%
        "3": {"passive": PASSIVE, "a": (1.9, 0.7, 0.049, 0.019, 0.0099, 0.0039)},  # -30%
    })
    ch = changes(df)
    row = ch[ch["key"] == "2"].iloc[0]
    expected = np.array([3.0 / 4.0, 1.2 / 2.0, 0.09 / 0.1, 0.03 / 0.04, 0.019 / 0.02,
                         0.007 / 0.008]) - 1
    np.testing.assert_allclose([row[f"change:{m}"] for m in TABLE2], expected, rtol=1e-12)
    assert ch.loc[chosen(ch), "key"] == "2"
    # the front over (RMS, peak deflection, peak acceleration): key 1 has the best RMS
    # (-50%) but a worse peak deflection, so 1 and 2 are on it; 3 is dominated by 2
    front = on_front(ch[["change:body_acc_rms", "change:susp_defl_max",
                         "change:body_acc_max"]].to_numpy())
    assert sorted(ch.loc[front, "key"]) == ["1", "2"]


def test_the_choice_beats_passive_by_the_margin_on_every_metric():
    """Point 1 is better on all six, but its peak deflection by 0.2% only: chosen at a margin
    of 0, not at 1%, where point 2 (RMS -30%, every metric at least -1.5%) is."""
    df = campaign({
        "1": {"passive": PASSIVE, "a": (1.8, 0.5, 0.0499, 0.01, 0.009, 0.003)},
        "2": {"passive": PASSIVE, "a": (1.97, 0.7, 0.04925, 0.019, 0.0098, 0.0039)},
    })
    ch = changes(df)
    assert ch.loc[chosen(ch, 0.0), "key"] == "1"
    assert ch.loc[chosen(ch, 0.01), "key"] == "2"
    assert chosen(ch, 0.02) is None


def test_no_tuning_better_on_all_six_is_none():
    df = campaign({"1": {"passive": PASSIVE, "a": (1.8, 0.5, 0.06, 0.01, 0.009, 0.003)}})
    assert chosen(changes(df)) is None


def test_a_campaign_without_passive_or_a_metric_is_named():
    df = campaign({"1": {"a": PASSIVE}})
    with pytest.raises(ScenarioError, match="no 'passive' variant"):
        changes(df)
    df = campaign({"1": {"passive": PASSIVE, "a": PASSIVE}}).drop(columns="tire_defl_rms")
    with pytest.raises(ScenarioError, match="lacks tire_defl_rms"):
        changes(df)


def test_failed_points_are_left_out():
    df = campaign({"1": {"passive": PASSIVE, "a": PASSIVE}, "2": {"passive": PASSIVE,
                                                                   "a": PASSIVE}})
    df.loc[(df["key"] == "2") & (df["variant"] == "a"), "error"] = "boom"
    assert changes(df)["key"].tolist() == ["1"]


def test_the_report_says_how_many_points_failed(tmp_path):
    from orftpc_cosim.app.pareto import pareto_report

    df = campaign({"1": {"passive": PASSIVE, "a": (1.8, 0.5, 0.04, 0.01, 0.009, 0.003)},
                   "2": {"passive": PASSIVE, "a": PASSIVE}})
    df.loc[df["key"] == "2", "error"] = "boom"
    df.to_parquet(tmp_path / "results.parquet")
    text = pareto_report(tmp_path, draw=False)
    assert text.startswith("Pareto front of 1 of 1 rows") and "1 point(s) failed" in text
    assert "chosen (better than passive by at least 1% on all six, the largest RMS " \
           "reduction): a at controller.Q = 1.0: body acc max -10.0%  body acc RMS -50.0%" in text
    with pytest.raises(ScenarioError, match=r"--margin must be a percentage in \[0, 100\), "
                                            "got -1"):
        pareto_report(tmp_path, draw=False, margin=-1.0)


def test_the_held_out_report_counts_the_points_that_beat_passive_and_their_median(tmp_path):
    """Three points, one variant: body acc RMS changes -50%, -40%, +10% (two of three beat
    passive, median -40%); peak deflection +20%, -10%, -2% (two of three, median -2%); a
    failed point is left out and said."""
    from orftpc_cosim.app.pareto import held_out_report

    df = campaign({
        "1": {"passive": PASSIVE, "a": (1.8, 0.5, 0.06, 0.01, 0.009, 0.003)},
        "2": {"passive": PASSIVE, "a": (1.9, 0.6, 0.045, 0.03, 0.011, 0.005)},
        "3": {"passive": PASSIVE, "a": (2.2, 1.1, 0.049, 0.019, 0.0099, 0.0039)},
        "4": {"passive": PASSIVE, "a": PASSIVE},
    })
    df.loc[df["key"] == "4", "error"] = "failed: boom"
    df.to_parquet(tmp_path / "results.parquet")
    text = held_out_report(tmp_path)
    row = next(line for line in text.splitlines() if line.startswith("a "))
    cells = row.split()[1:]
    assert cells[0] == "3"  # points that ran
    pairs = list(zip(cells[1::2], cells[2::2]))
    assert pairs[0] == ("67%", "-5%")     # body acc max: -10%, -5%, +10%
    assert pairs[1] == ("67%", "-40%")    # body acc RMS
    assert pairs[2] == ("67%", "-2%")     # deflection max: +20%, -10%, -2%
    assert pairs[3] == ("67%", "-5%")     # deflection RMS: -50%, +50%, -5%
    assert "1 point(s) failed" in text


def test_the_held_out_report_names_a_folder_without_results(tmp_path):
    from orftpc_cosim.app.pareto import held_out_report

    with pytest.raises(ScenarioError, match="holds no results.parquet"):
        held_out_report(tmp_path)
