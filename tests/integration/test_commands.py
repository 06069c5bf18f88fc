"""What the commands do with their folders, their names and their interruptions, as a newcomer
meets them: a typo writes nothing, Ctrl-C at any moment exits 130 and leaves no empty folder,
derived files never block a later run, a folder of another campaign is refused, unknown names
and missing files are one line."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from master.cli import main as cosim
from orftpc_cosim.app.cli import main as orftpc

ROOT = Path(__file__).resolve().parents[2]
#: Where a child process finds this module and the test helpers (tests/).
CHILD_PATH = os.pathsep.join([str(Path(__file__).parent), str(Path(__file__).parents[1])])


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_a_variant_typo_writes_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert orftpc(["run", str(ROOT / "examples" / "paper.toml"), "--variant", "dynamic_falt",
                   "--out", str(out)]) == 1
    captured = capsys.readouterr()
    assert "--variant 'dynamic_falt' is not in the scenario" in one_line(captured.err)
    assert "writing to" not in captured.out
    assert not out.exists()


def test_the_header_counts_the_variants_that_run(tmp_path, capsys):
    assert orftpc(["run", str(ROOT / "examples" / "paper.toml"), "--variant", "passive",
                   "--out", str(tmp_path / "out"), "--quiet", "--no-figures"]) == 0
    assert ": 1 variant(s)," in capsys.readouterr().out


def test_ctrl_c_while_the_variants_are_designed_exits_130_and_leaves_no_folder(tmp_path):
    """The interrupt arrives after the header (the folder claimed, the designs under way): it
    is not swallowed by a library's ``except Exception`` nor rewrapped as a variant's error."""
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "orftpc_cosim.app.cli", "run",
                             str(ROOT / "examples" / "paper.toml"), "--out", str(out),
                             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    header = proc.stdout.readline()
    assert "writing to" in header
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert one_line(err).startswith("orftpc-cosim: interrupted (SIGINT)")
    assert not out.exists()


def test_a_converted_trace_in_a_run_folder_does_not_block_overwrite(tmp_path, capsys):
    system = tmp_path / "s.toml"
    system.write_text('[experiment]\nstop_time = 0.2\nstep = 0.1\n'
                      '[components.slow]\npython = "test_reliability:Slow"\n')
    out = tmp_path / "out"
    assert cosim(["run", str(system), "--out", str(out)]) == 0
    assert cosim(["convert", str(out / "trace.csv"), "--to", "mat"]) == 0
    assert (out / "trace.mat").is_file()
    assert cosim(["run", str(system), "--out", str(out), "--overwrite"]) == 0
    assert not (out / "trace.mat").exists()  # the previous run's, removed with it
    capsys.readouterr()
    assert cosim(["convert", str(out / "trace.csv"), "--to", "csv"]) == 1
    assert "is the input trace" in one_line(capsys.readouterr().err)


def test_compare_names_a_missing_file_and_an_unknown_map_name(tmp_path, capsys):
    ref = tmp_path / "ref.csv"
    ref.write_text('"time","a","b"\n0,1,2\n1,1,2\n')
    assert cosim(["compare", str(tmp_path / "nosuch.csv"), str(ref)]) == 1
    assert one_line(capsys.readouterr().err) == (
        f"cosim: error: reference {str(tmp_path / 'nosuch.csv')!r} does not exist; expected "
        "a trace (CSV, Parquet) or a .mat result")
    assert cosim(["compare", str(ref), str(ref), "--map", "v=a"]) == 1
    assert "--map v=...: 'v' is not a signal of the reference" in \
        one_line(capsys.readouterr().err)
    assert cosim(["compare", str(ref), str(ref), "--map", "a=zz"]) == 1
    assert "--map a=zz: 'zz' is not a signal of the candidate" in \
        one_line(capsys.readouterr().err)
    assert cosim(["compare", str(ref), str(ref), "--map", "a=b"]) == 0
    assert "b (map)" in capsys.readouterr().out  # a known name is applied


@pytest.mark.parametrize("command, words", [
    ("run", "Run every variant of a scenario"),
    ("campaign", "Run every point of a campaign file"),
    ("campaign-report", "Print the summary table"),
    ("export", "Write one variant's closed loop as FMUs"),
    ("build-fmus", "Build QuarterCar.fmu"),
    ("table", "Print the metrics table"),
])
def test_every_subcommand_s_help_describes_itself(command, words):
    out = subprocess.run([sys.executable, "-m", "orftpc_cosim.app.cli", command, "--help"],
                         capture_output=True, text=True)
    assert out.returncode == 0
    assert " ".join(out.stdout.split()).count(words) == 1


def test_a_report_of_a_folder_without_results_says_so(tmp_path, capsys):
    assert orftpc(["campaign-report", str(tmp_path)]) == 1
    assert one_line(capsys.readouterr().err) == (
        f"orftpc-cosim: error: campaign-report: folder {str(tmp_path)!r} holds no "
        "results.parquet; expected a campaign folder (orftpc-cosim campaign FILE --out DIR "
        "writes one)")


def tiny_campaign(tmp_path: Path, amplitude: float) -> Path:
    path = tmp_path / f"c{amplitude}.toml"
    path.write_text(f'base = "{ROOT / "examples" / "paper.toml"}"\n'
                    'variants = ["passive", "descriptor_road_unknown"]\n'
                    '[set]\n"simulation.stop_time" = 0.2\n'
                    f'[[axes]]\nkey = "faults.0.amplitude"\nvalues = [{amplitude}]\n')
    return path


def test_a_folder_of_another_campaign_is_refused_without_overwrite(tmp_path, capfd):
    """And no library warning reaches the terminal from the workers (the descriptor
    observer's design is one Clarabel solve whose status is recorded instead)."""
    out = tmp_path / "out"
    first = tiny_campaign(tmp_path, 0.1)
    args = ["--out", str(out), "--quiet", "--no-figures", "--workers", "1"]
    assert orftpc(["campaign", str(first), *args]) == 0
    assert "Warning" not in capfd.readouterr().err
    assert orftpc(["campaign", str(first), *args]) == 0  # the same: resumes, nothing to do
    assert "1 done before" in capfd.readouterr().out
    second = tiny_campaign(tmp_path, 0.2)
    assert orftpc(["campaign", str(second), *args]) == 1
    assert "holds 1 point(s) of another campaign" in one_line(capfd.readouterr().err)
    assert orftpc(["campaign", str(second), *args, "--overwrite"]) == 0
    assert "0 done before" in capfd.readouterr().out
    assert len(list((out / "points").glob("*.parquet"))) == 1


def test_an_interrupted_campaign_says_that_rerunning_resumes(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "orftpc_cosim.app.cli", "campaign",
                             str(ROOT / "examples" / "robustness.toml"), "--out", str(out),
                             "--quiet", "--workers", "1"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": CHILD_PATH})
    assert "writing to" in proc.stdout.readline()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "run the same command again to resume" in one_line(err)


def test_convert_replaces_an_existing_file_only_when_asked_and_never_follows_a_link(
        tmp_path, capsys):
    trace = tmp_path / "t.csv"
    trace.write_text('"time","a"\n0,1\n1,2\n')
    notes = tmp_path / "notes.txt"
    notes.write_text("mine")
    assert cosim(["convert", str(trace), "--to", "csv", "--out", str(notes)]) == 1
    assert "exists; pass --overwrite to replace it" in one_line(capsys.readouterr().err)
    (tmp_path / "link.mat").symlink_to(notes)
    assert cosim(["convert", str(trace), "--to", "mat", "--out", str(tmp_path / "link.mat"),
                  "--overwrite"]) == 1
    assert "is a symbolic link" in one_line(capsys.readouterr().err)
    assert notes.read_text() == "mine"
    assert cosim(["convert", str(trace), "--to", "csv", "--out", str(notes),
                  "--overwrite"]) == 0
    assert notes.read_text().startswith('"time"')


def test_a_symbolic_link_as_the_lock_is_refused_and_its_target_untouched(tmp_path, capsys):
    """Reliability: ``o/.lock`` linked to a file of the user's is never opened."""
    notes = tmp_path / "notes.txt"
    notes.write_text("mine")
    out = tmp_path / "o"
    out.mkdir()
    (out / ".lock").symlink_to(notes)
    system = tmp_path / "s.toml"
    system.write_text('[experiment]\nstop_time = 0.2\nstep = 0.1\n'
                      '[components.slow]\npython = "test_reliability:Slow"\n')
    assert cosim(["run", str(system), "--out", str(out)]) == 1
    assert "holds a symbolic link .lock" in one_line(capsys.readouterr().err)
    assert notes.read_text() == "mine"


def test_convert_to_mat_leaves_string_signals_out(tmp_path, capsys):
    """A trace with a String output (pandas' string dtype) converts; the numbers stay exact."""
    from scipy.io import loadmat

    from master.trace import TraceWriter

    w = TraceWriter(["p.x", "p.s"], tmp_path / "t.csv", types=["real", "string"])
    w.append(0.0, [1.5, "hello"])
    w.append(1.0, [2.5, "world"])
    w.close({"ended": "completed"})
    assert cosim(["convert", str(tmp_path / "t.csv"), "--to", "mat"]) == 0
    data = loadmat(str(tmp_path / "t.mat"))
    assert [str(n[0]) for n in data["names"].ravel()] == ["p.x"]
    assert data["p_x"][0, 0]["data"].ravel().tolist() == [1.5, 2.5]


def _swallowing(returned: int = 0) -> int:
    """What Clarabel's solver does with a Ctrl-C that lands in it: the handler runs inside
    it, and the exception it raises is swallowed."""
    import time

    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.5)
    except BaseException:  # noqa: BLE001 - the library's, not ours
        pass
    return returned


def test_an_interrupt_a_library_swallows_is_raised_at_the_next_check():
    from master.errors import InterruptError
    from master.interrupt import check, run_guarded, signals_handled

    with signals_handled():
        _swallowing()
        with pytest.raises(InterruptError):
            check()
        check()  # raised once: forgotten
    assert run_guarded("x", _swallowing, (), "kept") == 130
