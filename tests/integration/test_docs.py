"""The documentation as a newcomer reads it: every link resolves, the README is one page,
every figure block is what the results command wrote, and every shell command runs.

A shell command is a line of a ``sh`` fenced block, or an inline code span that starts with a
program (``orftpc-cosim``, ``cosim``, ``python``) and names a file. Those that take under a
minute run here, in document order, in one scratch folder holding a copy of ``examples/``,
on the installed package; each must exit 0 and write what its ``--out``/``--ssp`` names. The
slow ones (a scenario run the docs quote, a campaign, a benchmark) must be among the commands
``docs/make_results.py`` runs; the install lines are what CI runs.
"""

from __future__ import annotations

import importlib.util
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```", re.S | re.M)
INLINE = re.compile(r"`((?:orftpc-cosim|cosim|python3?|\.venv/bin/\S+) [^`]+)`")
PROGRAMS = ("orftpc-cosim ", "cosim ", "python ", "python3 ", ".venv/bin/")
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
#: Words that mark a command as a template for the reader's own files.
PLACEHOLDERS = re.compile(r"<[^>]+>|\b(FILE|DIR|OUT)\b")


def make_results():
    spec = importlib.util.spec_from_file_location("make_results", ROOT / "docs" /
                                                  "make_results.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def commands(text: str) -> list[str]:
    """The shell commands of a document, in order (see the module docstring)."""
    found, pos = [], 0

    def inline(chunk: str) -> None:
        for m in INLINE.finditer(chunk):
            cmd = " ".join(m.group(1).split())
            if "/" in cmd or re.search(r"\.(toml|py|csv|ssp|fmu)\b", cmd):
                found.append(cmd)

    for m in FENCE.finditer(text):
        inline(text[pos:m.start()])
        if m.group(1) in ("sh", ""):
            for line in m.group(2).splitlines():
                line = line.split("  #")[0].strip()
                if line.startswith(PROGRAMS):
                    found.append(line)
        pos = m.end()
    inline(text[pos:])
    return found


def covered_elsewhere(cmd: str, results) -> str | None:
    """Why a command does not run here (its runner), or ``None`` when it must."""
    words = shlex.split(cmd)
    if "pip install" in cmd:
        return "an install (CI runs the README's)"
    if words[:2] == ["python", "docs/make_results.py"]:
        return "the results command itself"
    if words[0] == "python" and words[1] in results.BENCHMARKS:
        return "a benchmark of make_results.py --benchmarks"
    if words[0] == "python" and words[1:] in [a[-1][1:] for a in results.COMMANDS.values()]:
        return "a command of make_results.py"
    if words[:2] == ["orftpc-cosim", "run"] and words[2] in results.RUNS.values() \
            and "--variant" not in words:
        return "a run of make_results.py"
    if words[:2] == ["orftpc-cosim", "campaign"] and any(
            words[2] in a[0] for a in results.COMMANDS.values()):
        return "a campaign of make_results.py"
    if words[:2] == ["python", "-m"] and words[2] == "pytest":
        return "the test suite"
    return None


def test_every_relative_link_of_the_docs_resolves():
    broken = []
    for doc in DOCS:
        for target in LINK.findall(doc.read_text()):
            if re.match(r"[a-z]+:", target):
                continue
            path = target.split("#")[0]
            if path and not (doc.parent / path).exists():
                broken.append(f"{doc.relative_to(ROOT)}: {target}")
    assert not broken, broken


def test_the_readme_is_one_page_with_two_quick_start_commands():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    quick = text[text.index("## Quick start"):]
    quick = quick[:quick.index("\n## ", 3)]
    blocks = FENCE.findall(quick)
    assert len(blocks) == 2
    test_command = blocks[1][1].strip()
    assert test_command in (ROOT / ".ci" / "run").read_text()
    for doc in DOCS[1:]:
        assert f"({doc.relative_to(ROOT)})" in text, f"the README does not link {doc.name}"


def test_every_figure_block_of_the_docs_is_what_make_results_wrote():
    """Each ``results:NAME`` block names a run or command of docs/make_results.py and equals
    the block it wrote into docs/results.md (tests/regression/test_closed_loop.py compares the
    paper's with a fresh run)."""
    results = make_results()
    written = {m.group(2): m.group(0) for m in
               results.BLOCK.finditer((ROOT / "docs" / "results.md").read_text())}
    assert set(written) == set(results.RUNS) | set(results.COMMANDS) | set(results.DERIVED)
    for doc in DOCS:
        for m in results.BLOCK.finditer(doc.read_text()):
            assert m.group(0) == written[m.group(2)], f"{doc.name}: block {m.group(2)}"
            assert m.group(0).split("```")[1].strip(), f"{doc.name}: block {m.group(2)} is empty"


def test_the_slow_commands_are_the_results_command_s():
    results = make_results()
    for doc in DOCS:
        for cmd in commands(doc.read_text()):
            if PLACEHOLDERS.search(cmd) or covered_elsewhere(cmd, results):
                continue
            words = shlex.split(cmd)
            assert words[0] in ("orftpc-cosim", "cosim"), f"{doc.name}: {cmd!r} runs nowhere"


def _argv(words: list[str]) -> list[str]:
    if words[0] == "orftpc-cosim":
        return [sys.executable, "-m", "orftpc_cosim.app.cli", *words[1:]]
    if words[0] == "cosim":
        return [sys.executable, "-m", "master.cli", *words[1:]]
    return [sys.executable, *words[1:]]


def test_every_documented_command_runs_as_printed(tmp_path):
    """The fast commands of every document, in order, in one scratch folder: exit 0, and
    each writes what its ``--out`` or ``--ssp`` names (a command that repeats an earlier
    document's, but for ``--overwrite``, runs once)."""
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    results = make_results()
    ran, seen = [], set()
    for doc in DOCS:
        for cmd in commands(doc.read_text()):
            if PLACEHOLDERS.search(cmd) or covered_elsewhere(cmd, results):
                continue
            words = shlex.split(cmd)
            same = tuple(w for w in words if w != "--overwrite")
            if same in seen:  # another document's identical command: its output is here
                continue
            seen.add(same)
            out = subprocess.run(_argv(words), cwd=tmp_path, capture_output=True, text=True,
                                 timeout=120)
            assert out.returncode == 0, f"{doc.name}: {cmd}\n{out.stderr[-2000:]}"
            for flag in ("--out", "--ssp"):
                if flag in words:
                    assert (tmp_path / words[words.index(flag) + 1]).exists(), \
                        f"{doc.name}: {cmd} did not write {words[words.index(flag) + 1]}"
            ran.append(cmd)
    assert len(ran) >= 10, ran


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: d.name)
def test_a_document_names_only_files_that_exist(doc):
    """Paths in code spans that point into the repository (examples/, benchmarks/, docs/,
    tests/, orftpc_cosim/, master/, fmu_models/) exist."""
    missing = []
    for span in re.findall(r"`([^`\n]+)`", doc.read_text()):
        for path in re.findall(r"\b((?:examples|benchmarks|docs|tests|orftpc_cosim|master|"
                               r"fmu_models)/[\w./-]*\w)", span):
            if not (ROOT / path).exists() and "<" not in path:
                missing.append(path)
    assert not missing, missing


def test_the_deviations_block_is_each_change_against_passive_of_the_runs():
    """make_results' ``deviations`` block (method.md 7.5) from hand-made runs: each change
    ``m / m_passive - 1`` in its own run, the metrics worse than passive named."""
    from orftpc_cosim.app.pareto import TABLE2

    results = make_results()
    passive = dict(zip(TABLE2, (2.0, 1.0, 0.05, 0.02, 0.01, 0.004)))

    def variant(scale_rms: float, scale_defl: float = 0.9) -> dict:
        return {**{k: 0.9 * v for k, v in passive.items()},
                "body_acc_rms": scale_rms * passive["body_acc_rms"],
                "susp_defl_max": scale_defl * passive["susp_defl_max"]}

    run = {"passive": passive, "dynamic_fault": variant(0.5),
           "single_sensor_dynamic_fault": variant(1.1),
           "descriptor_road_unknown": variant(1.0), "descriptor_preview": variant(0.6),
           "dynamic_fault_preview_mpc": variant(0.3, 1.2)}
    runs = {"paper": run, "small_bump": run, "paper_stroke": run,
            "paper_untuned": {**run, "dynamic_fault": variant(0.6, 1.02)},
            "linear_plant": {**run, "passive": {**passive, "body_acc_rms": 0.99}}}
    text = results.deviations(runs)
    assert "sensors: stroke alone (the paper's) +10.0%, stroke and body velocity -50.0%" in text
    assert "the earlier normalization (paper_untuned) -40.0%, better than passive on 5 of 6 " \
           "(susp_defl_max +2.0%); the tuned one (paper) -50.0%, better than passive on 6 of " \
           "6" in text
    assert "Ns = 0 (linear plant, earlier defaults): passive body acc RMS -1.0%" in text
    assert "(the paper's 8.70 / 2.43)" in text
    assert "in the MPC's prediction too (dynamic_fault_preview_mpc) -70.0%, " \
           "better than passive on 5 of 6 (susp_defl_max +20.0%); body_acc_max -10.0%, " \
           "body_acc_rms -70.0%, susp_defl_max +20.0%" in text
