"""Robustness campaigns: the same rows on the process pool and on a Dask cluster, equal to
single runs of the same points; resumed after a real signal; bad campaign files."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from orftpc_cosim.app.campaign import load_campaign, point_scenario, run_campaign
from orftpc_cosim.app.cli import main as orftpc
from orftpc_cosim.app.runner import run_scenario
from orftpc_cosim.app.scenario import parse_scenario

ROOT = Path(__file__).resolve().parents[2]

BASE = """
[simulation]
Ts = 0.01
stop_time = {stop}
[road]
kind = "bump"
[[faults]]
kind = "sinusoid"
sensor = 1
amplitude = 0.35
omega = 0.5
offset = 0.4
start = 0.3
[controller]
fault_increment = [10.0, 0.001]
[[variants]]
name = "passive"
controller = "passive"
[[variants]]
name = "offline"
observer = "dynamic-fault"
mpc = "offline"
lyapunov = "common"
offline_state = [-0.025, 0.94, -0.052, 0.2]
offline_levels = 3
"""

CAMPAIGN = """
base = "base.toml"
variants = ["passive", "offline"]
[[axes]]
key = "faults.0.amplitude"
values = [0.1, 0.35]
[[axes]]
key = "plant.parameters.ms"
range = { start = 900.0, stop = 1100.0, num = 3 }
"""

WALL = ("wall_time_s", "solve_time_median_ms", "solve_time_p95_ms",
    "solve_time_p99_ms", "solve_time_max_ms")  # wall clock


def write(tmp: Path, stop: float = 1.0, campaign: str = CAMPAIGN) -> Path:
    (tmp / "base.toml").write_text(BASE.format(stop=stop))
    (tmp / "c.toml").write_text(campaign)
    return tmp / "c.toml"


def comparable(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=list(WALL)).sort_values(["key", "variant"]).reset_index(drop=True)


@pytest.fixture(scope="module")
def pool_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("campaign")
    c = load_campaign(write(tmp))
    return c, run_campaign(c, tmp / "pool", workers=2, progress=False)


def test_every_point_and_variant_has_a_row_equal_to_a_single_run(pool_run, tmp_path):
    campaign, df = pool_run
    assert len(df) == 6 * 2 and (df["error"] == "").all()
    assert set(df["axis:plant.parameters.ms"]) == {900.0, 1000.0, 1100.0}
    for point in campaign.points[:3]:  # single runs of the same points
        scn = parse_scenario(point_scenario(campaign, point))
        single = run_scenario(scn, None, campaign.base_dir, progress=False,
                              variants=campaign.variants).metrics
        rows = df[(df["axis:faults.0.amplitude"] == point["faults.0.amplitude"])
                  & (df["axis:plant.parameters.ms"] == point["plant.parameters.ms"])]
        for _, row in rows.iterrows():
            m = single[row["variant"]]
            for key in ("body_acc_rms", "body_acc_max", "susp_defl_max", "tire_defl_rms",
                        "u_max", "stroke_violations"):
                assert row[key] == m[key], (point, row["variant"], key)
            if row["variant"] == "offline":
                assert row["mpc_optimal"] == m["mpc_status_counts"]["optimal"]


def test_a_dask_cluster_gives_the_same_rows(pool_run, tmp_path):
    distributed = pytest.importorskip("distributed")
    campaign, df = pool_run
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        dask_df = run_campaign(campaign, tmp_path / "dask", scheduler=cluster.scheduler_address,
                               progress=False)
    # dask's workers run BLAS on one thread: other rounding, so the rows agree to the
    # tolerance the results hold on any machine (the regression's), not bit for bit
    pd.testing.assert_frame_equal(comparable(dask_df), comparable(df), rtol=1e-4)


def test_the_report_summarizes_and_draws(pool_run, capsys):
    campaign, df = pool_run
    folder = Path(campaign.source).parent / "pool"
    assert orftpc(["campaign-report", str(folder)]) == 0
    text = capsys.readouterr().out
    line = next(r for r in text.splitlines() if r.startswith("offline"))
    assert line.split()[1:3] == ["6", "0"]
    red = df[df["variant"] == "offline"]["body_acc_rms"].to_numpy() / \
        df[df["variant"] == "passive"]["body_acc_rms"].to_numpy() - 1
    assert f"{100 * pd.Series(red).median():+.0f}%" in line
    for name in ("heatmap.png", "distribution.png", "reduction_vs_faults.0.amplitude.png"):
        assert (folder / name).stat().st_size > 1000


def test_a_campaign_over_tables_reports_and_draws_them(tmp_path, capsys):
    """Axes whose values are tables (roads, faults: examples/validation.toml's) come back
    from Parquet as dicts with the other tables' keys absent; the campaign's report groups
    and draws them by their values (it stopped with pandas' "unhashable type: 'dict'")."""
    campaign = """
base = "base.toml"
variants = ["passive", "offline"]
combine = "zip"
[[axes]]
key = "road"
values = [{ kind = "bump", amplitude = 0.05, length = 2.0, speed_kmh = 30.0 },
          { kind = "iso8608", road_class = "B", speed_kmh = 60.0, seed = 2 }]
[[axes]]
key = "faults.0"
values = [{ kind = "bias", sensor = 1, value = 0.02, start = 0.3 },
          { kind = "stuck", sensor = 1, start = 0.3 }]
"""
    c = write(tmp_path, stop=0.3, campaign=campaign)
    assert orftpc(["campaign", str(c), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "2 points, 0 failed" in text and next(
        r for r in text.splitlines() if r.startswith("offline")).split()[1:3] == ["2", "0"]
    for name in ("reduction_vs_road.png", "reduction_vs_faults.0.png", "heatmap.png"):
        assert (tmp_path / "out" / name).stat().st_size > 1000
    from orftpc_cosim.app.report import _tick

    assert _tick({"kind": "bump", "amplitude": 0.05, "road_class": None}) == "bump 0.05"


def test_the_pareto_report_lists_the_front_and_the_choice(pool_run, capsys):
    """Every front row is printed with its axes and its six changes (the RMS change equal to
    the one computed here from the rows), the choice (or none) is said, the figure drawn."""
    campaign, df = pool_run
    folder = Path(campaign.source).parent / "pool"
    assert orftpc(["campaign-report", str(folder), "--pareto"]) == 0
    text = capsys.readouterr().out
    rows = [r for r in text.splitlines() if r.startswith("  offline at ")]
    n = int(text.split("Pareto front of ")[1].split()[0])
    assert len(rows) == n >= 1
    first = rows[0]
    ok = df.set_index(["key", "variant"])["body_acc_rms"]
    changes = {k: ok[k, "offline"] / ok[k, "passive"] - 1 for k in set(df["key"])}
    assert f"body acc RMS {100 * min(changes.values()):+.1f}%" in first  # sorted by it
    assert "faults.0.amplitude = " in first and "plant.parameters.ms = " in first
    assert "chosen (better than passive by at least 1% on all six" in text
    assert (folder / "pareto.png").stat().st_size > 1000


def test_a_killed_campaign_resumes_without_running_a_point_twice(tmp_path):
    path = write(tmp_path, stop=3.0, campaign=CAMPAIGN.replace("num = 3", "num = 4"))
    cmd = [sys.executable, "-m", "orftpc_cosim.app.cli", "campaign", str(path), "--out",
           str(tmp_path / "out"), "--workers", "2", "--quiet", "--no-figures"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = tmp_path / "out" / "runs.log"
    end = time.monotonic() + 120
    while not (log.exists() and len(log.read_text().split()) >= 2):
        assert time.monotonic() < end and proc.poll() is None, proc.communicate()
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and "Traceback" not in err
    first = log.read_text().split()
    assert 2 <= len(first) < 8
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"{len(set(first))} done before" in done.stdout
    runs = log.read_text().split()
    assert len(runs) == len(set(runs)) == 8  # every point once, none twice
    df = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert df["key"].nunique() == 8 and len(df) == 16


@pytest.mark.parametrize("campaign, message", [
    (CAMPAIGN.replace("plant.parameters.ms", "plant.parameters.bogus"),
     "unknown key plant.parameters.bogus"),
    (CAMPAIGN.replace("values = [0.1, 0.35]", "values = []"), "values = [] is empty"),
    (CAMPAIGN + 'combine = "zip"\n', "needs exactly one of 'values' and 'range'; got "
                                     "['combine', 'key', 'range']"),  # TOML: in the last axis
    ('combine = "zip"\n' + CAMPAIGN, "zipped axes have different lengths: faults.0.amplitude "
                                     "has 2, plant.parameters.ms has 3"),
    (CAMPAIGN.replace("faults.0.amplitude", "faults.3.amplitude"), "faults.3"),
    (CAMPAIGN.replace('["passive", "offline"]', '["passive", "nope"]'), "'nope'"),
    (CAMPAIGN.replace('base = "base.toml"', 'base = "missing.toml"'), "missing.toml"),
    (CAMPAIGN.replace("values = [0.1, 0.35]", 'values = ["big", 0.35]'), "amplitude"),
    (CAMPAIGN + "what = 1\n", "'what'"),
    (CAMPAIGN.replace("num = 3", "num = 0"), "range"),
    (CAMPAIGN.replace("values = [0.1, 0.35]", "values = [0.1, 0.35, 0.1]"),
     "values repeat (0.1); expected each value once"),
    (CAMPAIGN.replace("stop = 1100.0", "stop = 900.0"), "repeats a value"),
    (CAMPAIGN.replace("faults.0.amplitude", "variants.0.name").replace(
        "[0.1, 0.35]", '["a", "b"]'), "(variants.0.name) renames a variant"),
    (CAMPAIGN.replace('key = "faults.0.amplitude"\n', ""), "axes[0] needs a 'key'"),
    (CAMPAIGN.replace("num = 3", "num = 20000"), "the axes make 40000 points; the limit is "
                                                 "10000 (--max-points raises it)"),
])
def test_bad_campaign_files_get_one_clear_message(tmp_path, capsys, campaign, message):
    path = write(tmp_path, campaign=campaign)
    assert orftpc(["campaign", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_a_base_scenario_that_is_no_toml_is_named(tmp_path, capsys):
    path = write(tmp_path)
    (tmp_path / "base.toml").write_text("[simulation\n")
    assert orftpc(["campaign", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert f"base scenario {str(tmp_path / 'base.toml')!r} is not a valid TOML file" in err
    assert len(err.strip().splitlines()) == 1


def test_an_unreachable_scheduler_is_one_clear_line(tmp_path, capsys):
    pytest.importorskip("distributed")
    path = write(tmp_path)
    assert orftpc(["campaign", str(path), "--out", str(tmp_path / "out"), "--quiet",
                   "--scheduler", "tcp://127.0.0.1:9"]) == 1
    err = capsys.readouterr().err
    assert "--scheduler 'tcp://127.0.0.1:9' cannot be reached" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_the_axes_are_named_in_words_with_the_scenario_s_units():
    """The figures' labels: a fault's amplitude in its sensor's unit, a plant parameter in the
    FMU's, a road setting in words; an unknown key stays the key."""
    from orftpc_cosim.app.axis_names import axis_label

    campaign = load_campaign(ROOT / "examples" / "robustness.toml")
    assert [axis_label(k, campaign.base) for k, _ in campaign.axes] == [
        "fault 1 (sinusoid on x3) amplitude [m]", "ISO 8608 road class",
        "sprung (body) mass ms [kg]"]
    assert axis_label("variants.1.umax", campaign.base) == "actuator limit umax [N]"
    assert axis_label("road.unheard_of", campaign.base) == "road.unheard_of"


CRASHING_CAR = '''"""A quarter car that dies with SIGSEGV in its first step when ms = 999 kg."""
import os
import signal

try:
    from fmu_models.quarter_car import QuarterCar
except ImportError:  # inside the FMU, resources/ is the import root
    from quarter_car import QuarterCar


class CrashingCar(QuarterCar):
    def do_step(self, current_time, step_size):
        if self.ms == 999.0:
            os.kill(os.getpid(), signal.SIGSEGV)
        return super().do_step(current_time, step_size)
'''


def test_a_point_whose_fmu_kills_its_process_costs_that_point_alone(tmp_path):
    """Reliability: a plant FMU that segfaults at one point breaks the pool; that point is
    recorded as failed with its signal, the others finish, the campaign exits 0; and its
    workers watch the parent: killed with SIGKILL, it leaves no worker behind."""
    from pythonfmu.builder import FmuBuilder

    script = tmp_path / "crashing_car.py"
    script.write_text(CRASHING_CAR)
    fmu = FmuBuilder.build_FMU(script, dest=tmp_path, needsExecutionTool=False,
                               project_files=[ROOT / "fmu_models" / "quarter_car.py"])
    (tmp_path / "base.toml").write_text(BASE.format(stop=0.2).replace(
        "[road]", f'[plant]\nfmu = "{Path(fmu).name}"\n[road]'))
    (tmp_path / "c.toml").write_text('base = "base.toml"\nvariants = ["passive"]\n'
                                     '[[axes]]\nkey = "plant.parameters.ms"\n'
                                     'values = [973.0, 999.0, 1100.0]\n')
    out = subprocess.run([sys.executable, "-m", "orftpc_cosim.app.cli", "campaign",
                          str(tmp_path / "c.toml"), "--out", str(tmp_path / "out"),
                          "--workers", "2", "--quiet", "--no-figures"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    df = pd.read_parquet(tmp_path / "out" / "results.parquet").set_index(
        "axis:plant.parameters.ms")
    assert df.loc[999.0, "error"] == "WorkerDied: the point's process died (signal SIGSEGV)"
    assert (df.loc[[973.0, 1100.0], "error"] == "").all()
    assert df.loc[[973.0, 1100.0], "body_acc_rms"].notna().all()
    # the parent killed outright: its workers end themselves
    proc = subprocess.Popen([sys.executable, "-m", "orftpc_cosim.app.cli", "campaign",
                             str(ROOT / "examples" / "robustness.toml"), "--out",
                             str(tmp_path / "big"), "--workers", "2", "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert "writing to" in proc.stdout.readline()
    time.sleep(3)  # the workers are up and running points
    children = _children(proc.pid)
    assert children
    proc.kill()
    proc.wait()
    end = time.monotonic() + 20
    while any(_alive(c) for c in children) and time.monotonic() < end:
        time.sleep(0.2)
    assert not [c for c in children if _alive(c)]


def _children(pid: int) -> list[int]:
    """Every process below ``pid`` (from /proc)."""
    below, frontier = [], [pid]
    while frontier:
        parent = frontier.pop()
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                fields = stat.read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == parent:
                below.append(int(stat.parent.name))
                frontier.append(int(stat.parent.name))
    return below


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_a_failed_point_keeps_every_problem_in_its_one_line(tmp_path):
    """A point where two variants cannot be designed (an observer decay rate no gain
    reaches) fails alone, and its row's error names both on one line (it kept the first
    line only, "2 problems:", and lost what they were)."""
    (tmp_path / "base.toml").write_text(BASE.format(stop=0.2) + (
        '[[variants]]\nname = "online"\nobserver = "dynamic-fault"\n'))
    (tmp_path / "c.toml").write_text(
        'base = "base.toml"\nvariants = ["passive", "offline", "online"]\n'
        '[[axes]]\nkey = "controller.decay"\nvalues = [1.0, 0.01]\n')
    df = run_campaign(load_campaign(tmp_path / "c.toml"), tmp_path / "out", workers=1,
                      progress=False).set_index("axis:controller.decay")
    error = df.loc[0.01, "error"].iloc[0]
    assert "\n" not in error and "2 problems" in error, error
    assert "variant 'offline'" in error and "variant 'online'" in error, error
    assert (df.loc[1.0, "error"] == "").all()
