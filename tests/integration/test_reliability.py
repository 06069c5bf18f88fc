"""Runs that are interrupted, run twice into one folder, or given code that is not a component:
real signals to real subprocesses, and the trace, meta, exit code and temp folder after."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cfmu import build_c_fmu, compiler

from master import ConfigurationError, PythonSlave, Settings, StepError, System, run
from master.cli import main as cosim
from master.trace import read_trace

#: Where a child process finds this module and the test helpers (tests/).
CHILD_PATH = os.pathsep.join([str(Path(__file__).parent), str(Path(__file__).parents[1])])


class Slow(PythonSlave):
    """y = t, sleeping 5 ms per step (so that a signal lands mid-run)."""

    def __init__(self, name):
        super().__init__(name, outputs=["y"])
        self.t = 0.0

    def get_outputs(self):
        return {"y": self.t}

    def do_step(self, t, h):
        time.sleep(0.005)
        self.t = t + h


class SlowToStop(Slow):
    """Slow, whose cleanup is interrupted by a second SIGINT (as a user pressing Ctrl-C twice
    would)."""

    def terminate(self):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.2)


class Wide(PythonSlave):
    """Forty outputs, ``y_i = i t``: a trace that grows about 1 KiB per row."""

    def __init__(self, name):
        super().__init__(name, outputs=[f"y{i}" for i in range(40)])
        self.t = 0.0

    def get_outputs(self):
        return {f"y{i}": i * self.t + 0.1 for i in range(40)}

    def do_step(self, t, h):
        self.t = t + h


class Exits(PythonSlave):
    def get_outputs(self):
        return {}

    def do_step(self, t, h):
        if t >= 0.2 - 1e-12:
            raise SystemExit(3)


def system_file(tmp_path: Path, with_fmu: bool) -> Path:
    fmu = ""
    if with_fmu:
        build_c_fmu("probe2", tmp_path, ("CoSimulation",)).rename(tmp_path / "p.fmu")
        fmu = '[components.p]\nfmu = "p.fmu"\n'
    path = tmp_path / "s.toml"
    path.write_text(f'[experiment]\nstop_time = 100.0\nstep = 0.01\n'
                    f'[components.slow]\npython = "test_reliability:Slow"\n{fmu}')
    return path


def start(system: Path, out: Path, tmp: Path, *extra) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": CHILD_PATH, "TMPDIR": str(tmp)}
    return subprocess.Popen([sys.executable, "-m", "master.cli", "run", str(system), "--out",
                             str(out), *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def wait_for_rows(csv: Path, n: int = 3, timeout: float = 30.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if csv.exists() and csv.read_text().count("\n") > n:
            return
        time.sleep(0.05)
    raise AssertionError(f"{csv} got no rows in {timeout} s")


@pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_ends_the_run_at_a_communication_point(tmp_path, sig, code):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = start(system_file(tmp_path, with_fmu=True), tmp_path / "out", tmp)
    wait_for_rows(tmp_path / "out" / "trace.csv.part")  # being written
    assert any(tmp.iterdir())  # the FMU is extracted there while it runs
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    name = signal.Signals(sig).name
    assert proc.returncode == code, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert err.startswith(f"cosim: interrupted ({name}) at t=")
    meta = json.loads((tmp_path / "out" / "trace.meta.json").read_text())
    assert meta["ended"].startswith(f"interrupted ({name}) at t=") and not meta["completed"]
    tr = read_trace(tmp_path / "out" / "trace.csv")
    assert len(tr) == meta["rows"] > 3
    assert tr["time"].diff().iloc[1:].round(12).eq(0.01).all()  # whole rows, no gap
    assert (tr["slow.y"] - tr["time"]).abs().max() < 1e-12
    assert list(tmp.iterdir()) == []  # extraction folder removed
    assert not (tmp_path / "out" / ".lock").exists()


def test_a_second_run_into_the_same_folder_is_refused_naming_the_holder(tmp_path):
    system = system_file(tmp_path, with_fmu=False)
    proc = start(system, tmp_path / "out", tmp_path)
    try:
        wait_for_rows(tmp_path / "out" / "trace.csv.part")  # being written
        second = start(system, tmp_path / "out", tmp_path, "--overwrite")
        _, err = second.communicate(timeout=60)
        assert second.returncode == 1
        assert f"is in use by pid {proc.pid}" in err and "Traceback" not in err
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)


def test_a_used_folder_is_refused_without_overwrite_and_replaced_with_it(tmp_path, capsys):
    system = tmp_path / "s.toml"
    system.write_text('[experiment]\nstop_time = 0.2\nstep = 0.1\n'
                      '[components.slow]\npython = "test_reliability:Slow"\n')
    assert cosim(["run", str(system), "--out", str(tmp_path / "out")]) == 0
    assert cosim(["run", str(system), "--out", str(tmp_path / "out")]) == 1
    assert "holds a previous run (trace.csv, trace.meta.json, trace.parquet); pass " \
           "--overwrite" in capsys.readouterr().err
    system.write_text(system.read_text().replace("0.2", "0.3"))
    assert cosim(["run", str(system), "--out", str(tmp_path / "out"), "--overwrite"]) == 0
    assert len(read_trace(tmp_path / "out" / "trace.csv")) == 4
    (tmp_path / "out" / "notes.txt").write_text("mine")
    assert cosim(["run", str(system), "--out", str(tmp_path / "out"), "--overwrite"]) == 1
    assert "holds files this command did not write (notes.txt)" in capsys.readouterr().err
    assert (tmp_path / "out" / "notes.txt").read_text() == "mine"


def test_system_exit_in_a_slave_is_a_failure_naming_it(tmp_path):
    with pytest.raises(StepError, match="component 'x' failed at t=0.2: SystemExit: 3") as e:
        run(System([Exits("x")]), Settings(stop_time=1.0, step=0.1),
            out_csv=tmp_path / "trace.csv")
    meta = json.loads((tmp_path / "trace.meta.json").read_text())
    assert meta["ended"].startswith("failed at t=0.2") and not meta["completed"]
    assert e.value.result.rows == 3


def test_python_components_must_be_component_subclasses(tmp_path):
    from master.systemfile import load_system

    path = tmp_path / "s.toml"
    path.write_text('[components.ls]\npython = "os:system"\n')
    with pytest.raises(ConfigurationError, match=r"python = 'os:system' is a "
                                                 r"builtin_function_or_method; expected a "
                                                 r"master.Component subclass"):
        load_system(path)


def test_a_streamed_trace_keeps_no_rows_unless_asked(tmp_path):
    res = run(System([Slow("s")]), Settings(stop_time=0.05, step=0.01),
              out_csv=tmp_path / "t.csv", parquet=True)
    assert res.writer.rows == [] and res.rows == 6
    assert res.trace["s.y"].round(12).tolist() == [0, 0.01, 0.02, 0.03, 0.04, 0.05]
    import pandas as pd

    pq = pd.read_parquet(tmp_path / "t.parquet")
    assert pq["s.y"].round(12).tolist() == res.trace["s.y"].round(12).tolist()
    kept = run(System([Slow("s")]), Settings(stop_time=0.05, step=0.01),
               out_csv=tmp_path / "k.csv", keep=True)
    assert len(kept.writer.rows) == 6


def test_a_failed_extraction_leaves_no_temp_folder(tmp_path, monkeypatch):
    """An archive with an absolute path entry: fmpy refuses to extract it."""
    import tempfile
    import zipfile

    from master import FMUError, load_fmu

    if compiler() is None:
        pytest.skip("no C compiler on this machine")
    good = build_c_fmu("probe2", tmp_path, ("CoSimulation",))
    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(good) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            zout.writestr(item, zin.read(item.filename))
        zout.writestr("/etc/evil", "x")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    with pytest.raises(FMUError, match="cannot be extracted"):
        run(System([load_fmu("m", bad)]), Settings(stop_time=0.1, step=0.1))
    assert list(tmp.iterdir()) == []


@pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")
def test_a_corrupt_library_with_a_relative_out_keeps_the_meta_and_no_lock(tmp_path,
                                                                          monkeypatch, capsys):
    """fmpy changes the working directory to load an FMU's library and does not change it
    back when the load fails: the run still writes its meta into the relative --out and
    leaves no lock (the master restores the directory)."""
    import zipfile

    good = build_c_fmu("probe2", tmp_path, ("CoSimulation",))
    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(bad, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            dst.writestr(info, b"not a shared library" if info.filename.endswith(".so")
                         else data)
    (tmp_path / "s.toml").write_text('[experiment]\nstop_time = 0.2\nstep = 0.1\n'
                                     '[components.p]\nfmu = "bad.fmu"\n')
    monkeypatch.chdir(tmp_path)
    assert cosim(["run", "s.toml", "--out", "o"]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "No such file" not in err
    assert Path.cwd() == tmp_path
    meta = json.loads((tmp_path / "o" / "trace.meta.json").read_text())
    assert meta["ended"].startswith("failed at t=0")
    assert not (tmp_path / "o" / ".lock").exists()


def test_a_second_ctrl_c_during_the_cleanup_still_leaves_a_complete_meta(tmp_path):
    system = tmp_path / "s.toml"
    system.write_text('[experiment]\nstop_time = 100.0\nstep = 0.01\n'
                      '[components.slow]\npython = "test_reliability:SlowToStop"\n')
    proc = start(system, tmp_path / "out", tmp_path)
    wait_for_rows(tmp_path / "out" / "trace.csv.part")  # being written
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    meta = json.loads((tmp_path / "out" / "trace.meta.json").read_text())
    assert meta["ended"].startswith("interrupted (SIGINT) at t=")
    assert meta["rows"] == len(read_trace(tmp_path / "out" / "trace.csv"))


def _file_size_limit(limit: int):
    """For the child: files may not grow beyond ``limit`` bytes, and a write past it fails
    with EFBIG instead of killing the process (as a full disk fails with ENOSPC)."""
    import resource

    def apply():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


@pytest.mark.parametrize("command", ["cosim", "orftpc-cosim"])
def test_a_trace_that_cannot_be_written_is_kept_as_a_part_and_named(tmp_path, command):
    """Files may grow to 512 KiB only (the file size limit stands in for a full disk; the plant
    FMU's largest file, 340 KiB, is extracted, the trace outgrows it): the run
    fails with one line naming the trace and the reason; the rows written so far stay under
    ``trace.csv.part``, no ``trace.csv`` or ``trace.parquet`` pretends to be a result, the
    meta says which file failed, that the run did not complete, and where the rows are."""
    if command == "cosim":
        system = tmp_path / "s.toml"
        system.write_text('[experiment]\nstop_time = 100.0\nstep = 0.01\n'
                          '[components.wide]\npython = "test_reliability:Wide"\n')
        args = [sys.executable, "-m", "master.cli", "run", str(system), "--out",
                str(tmp_path / "out")]
        folder = tmp_path / "out"
    else:
        from fmu_models import cached_fmu

        cached_fmu("QuarterCar")  # built beforehand: the limit is the trace's
        paper = (Path(__file__).parents[2] / "examples" / "paper.toml").read_text()
        (tmp_path / "long.toml").write_text(paper.replace("stop_time = 4.0", "stop_time = 40.0"))
        args = [sys.executable, "-m", "orftpc_cosim.app.cli", "run", str(tmp_path / "long.toml"),
                "--variant", "passive", "--out", str(tmp_path / "out"), "--quiet",
                "--no-figures"]
        folder = tmp_path / "out" / "variants" / "passive"
    r = subprocess.run(args, capture_output=True, text=True, timeout=300,
                       preexec_fn=_file_size_limit(512 * 1024),
                       env={**os.environ, "PYTHONPATH": CHILD_PATH, "TMPDIR": str(tmp_path)})
    err = r.stderr.strip()
    assert r.returncode == 1 and "Traceback" not in err and len(err.splitlines()) == 1, err
    assert f"{str(folder / 'trace.csv')!r} cannot be written: File too large" in err
    assert "trace.csv.part" in err
    assert not (folder / "trace.csv").exists() and not (folder / "trace.parquet").exists()
    kept = (folder / "trace.csv.part").read_text().splitlines()
    assert len(kept) > 10 and kept[0].startswith('"time"')
    meta = json.loads((folder / "trace.meta.json").read_text())
    assert meta["completed"] is False and meta["trace"] == "trace.csv.part"
    assert "cannot be written: File too large" in meta["write_error"]
    assert "cannot be written" in meta["ended"]


def test_on_a_full_disk_the_previous_result_stays_whole(tmp_path):
    """``--overwrite`` into a folder holding a finished run, and the new run's trace outgrows
    the disk (the file size limit): the previous run's files stay, unchanged, under
    ``previous/``; the failed run's rows and meta are beside them; nothing is left under a
    hidden name. The next run that succeeds replaces both."""
    system = tmp_path / "s.toml"
    system.write_text('[experiment]\nstop_time = 0.5\nstep = 0.01\n'
                      '[components.wide]\npython = "test_reliability:Wide"\n')
    out = tmp_path / "out"
    args = [sys.executable, "-m", "master.cli", "run", str(system), "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": CHILD_PATH, "TMPDIR": str(tmp_path)}
    assert subprocess.run(args, capture_output=True, env=env).returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.name != ".lock"}
    assert set(before) == {"trace.csv", "trace.parquet", "trace.meta.json"}
    system.write_text(system.read_text().replace("0.5", "100.0"))
    r = subprocess.run([*args, "--overwrite"], capture_output=True, text=True, env=env,
                       preexec_fn=_file_size_limit(512 * 1024), timeout=300)
    assert r.returncode == 1 and "cannot be written: File too large" in r.stderr, r.stderr
    kept = {p.name: p.read_bytes() for p in (out / "previous").iterdir()}
    assert kept == before
    assert sorted(p.name for p in out.iterdir()) == ["previous", "trace.csv.part",
                                                    "trace.meta.json"]
    assert not json.loads((out / "trace.meta.json").read_text())["completed"]
    system.write_text(system.read_text().replace("100.0", "0.3"))
    assert subprocess.run([*args, "--overwrite"], capture_output=True, env=env).returncode == 0
    assert sorted(p.name for p in out.iterdir()) == ["trace.csv", "trace.meta.json",
                                                    "trace.parquet"]
    assert len(read_trace(out / "trace.csv")) == 31


@pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")
def test_what_a_killed_run_left_in_the_temp_folder_the_next_run_removes(tmp_path):
    """SIGKILL leaves the run no chance to remove its unpacked FMU; the next run (of any
    system) removes the folders of processes that are gone, and keeps a live run's."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    killed = start(system_file(tmp_path, with_fmu=True), tmp_path / "out", tmp)
    wait_for_rows(tmp_path / "out" / "trace.csv.part")
    left = [p.name for p in tmp.iterdir()]
    assert left and all(n.startswith(f"fmu-{killed.pid}-") for n in left)
    killed.kill()
    killed.communicate(timeout=60)
    assert [p.name for p in tmp.iterdir()] == left  # nothing cleaned itself up
    alive = start(system_file(tmp_path, with_fmu=True), tmp_path / "live", tmp)
    try:
        wait_for_rows(tmp_path / "live" / "trace.csv.part")
        names = [p.name for p in tmp.iterdir()]
        assert names and all(n.startswith(f"fmu-{alive.pid}-") for n in names)
    finally:
        alive.send_signal(signal.SIGINT)
        alive.communicate(timeout=60)
    assert list(tmp.iterdir()) == []


@pytest.mark.parametrize("entry, prog", [("master.cli", "cosim"),
                                         ("orftpc_cosim.app.cli", "orftpc-cosim")])
def test_a_ctrl_c_before_the_handlers_is_one_line_and_130(monkeypatch, capsys, entry, prog):
    """A Ctrl-C while the arguments are parsed (before the command installs its handlers)
    ends ``main`` like any other: one line, exit 130, no traceback."""
    import argparse
    import importlib

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", interrupted)
    assert importlib.import_module(entry).main(["--help"]) == 130
    err = capsys.readouterr().err.strip()
    assert err == f"{prog}: interrupted (SIGINT); nothing was changed"


def test_what_an_overwriting_run_sets_aside_it_keeps_unless_it_succeeds(tmp_path):
    """The previous run's files (a ``.part`` and what a SIGKILLed run left under the hidden
    name among them) are moved aside: an interrupt keeps them in ``previous/``, whole; a
    success removes them."""
    from master.outdir import claimed

    out = tmp_path / "out"
    (out / ".previous-x1").mkdir(parents=True)
    (out / ".previous-x1" / "trace.csv").write_text("older")
    (out / "trace.csv.part").write_text("old")
    with pytest.raises(ConfigurationError, match=r"holds a previous run \(.previous-x1, "
                                                 r"trace.csv.part\)"):
        with claimed(out, ["trace.csv"]):
            pass
    with pytest.raises(KeyboardInterrupt):
        with claimed(out, ["trace.csv"], overwrite=True) as folder:
            entries = [p.name for p in folder.iterdir() if p.name != ".lock"]
            assert len(entries) == 1 and entries[0].startswith(".previous-")  # one folder
            (folder / "trace.csv.part").write_text("new")
            raise KeyboardInterrupt
    assert (out / "previous" / "trace.csv.part").read_text() == "old"
    assert (out / "previous" / ".previous-x1" / "trace.csv").read_text() == "older"
    assert sorted(p.name for p in out.iterdir()) == ["previous", "trace.csv.part"]
    with claimed(out, ["trace.csv"], overwrite=True) as folder:
        (folder / "trace.csv").write_text("newest")
    assert sorted(p.name for p in out.iterdir()) == ["trace.csv"]
