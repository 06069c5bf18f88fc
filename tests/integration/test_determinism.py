"""A seeded scenario run twice writes byte-identical traces; an interrupted scenario run keeps
its traces and writes no metrics.json."""

import json
import os
import signal
import subprocess
import sys
import time

from orftpc_cosim.app.cli import main as orftpc

SEEDED = """
[simulation]
Ts = 0.01
stop_time = {stop}
[road]
kind = "iso8608"
road_class = "C"
speed_kmh = 50.0
seed = 7
[[faults]]
kind = "noise"
sensor = 1
std = 0.002
seed = 3
[[faults]]
kind = "bias"
sensor = 2
value = 0.05
start = 0.3
[controller]
fault_increment = [10.0, 0.001]
[[variants]]
name = "passive"
controller = "passive"
[[variants]]
name = "lqr"
controller = "lqr"
[[variants]]
name = "dynamic_fault_offline"
observer = "dynamic-fault"
mpc = "offline"
lyapunov = "common"
offline_state = [-0.025, 0.94, -0.052, 0.2]
offline_levels = 4
"""


def test_a_seeded_scenario_writes_byte_identical_traces(tmp_path):
    (tmp_path / "s.toml").write_text(SEEDED.format(stop=1.0))
    for out in ("a", "b"):
        assert orftpc(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / out),
                       "--quiet", "--no-figures"]) == 0
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("trace.csv"))
    assert len(files) == 4  # three variants and the combined trace
    for f in files:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    metrics = json.loads((tmp_path / "a" / "metrics.json").read_text())["variants"]
    assert metrics["dynamic_fault_offline"]["solve_time_median_ms"] > 0  # wall time: metrics


def test_an_interrupted_scenario_keeps_its_traces_and_writes_no_metrics(tmp_path):
    (tmp_path / "s.toml").write_text(SEEDED.format(stop=10000.0).replace(
        'name = "passive"', 'name = "first"'))
    proc = subprocess.Popen([sys.executable, "-m", "orftpc_cosim.app.cli", "run",
                             str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--quiet",
                             "--no-figures"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "TMPDIR": str(tmp_path)})
    trace = tmp_path / "o" / "variants" / "first" / "trace.csv"
    writing = trace.with_name("trace.csv.part")  # the trace under its name while written
    end = time.monotonic() + 60
    while not (writing.exists() and writing.read_text().count("\n") > 3):
        assert time.monotonic() < end and proc.poll() is None
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("orftpc-cosim: interrupted (SIGTERM) at t=")
    meta = json.loads(trace.with_suffix(".meta.json").read_text())
    assert meta["ended"].startswith("interrupted (SIGTERM)") and meta["trace"] == "trace.csv"
    assert trace.read_text().count("\n") == meta["rows"] + 1 and not writing.exists()
    assert not (tmp_path / "o" / "metrics.json").exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith("tmp")] == []
