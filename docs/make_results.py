"""Regenerate every figure the docs quote from the commands that print it.

    python docs/make_results.py [--benchmarks]

Runs each scenario of :data:`RUNS` with ``orftpc-cosim run`` and each command of
:data:`COMMANDS` (a campaign and its report, a script), and writes ``docs/results.md`` (the
package versions and the CPU it ran on, then each run's Table 2 comparison and MPC statuses,
each command's output), and rewrites every block of README.md and ``docs/`` marked
``<!-- results:NAME -->`` ... ``<!-- /results:NAME -->`` with what that run printed.
``--benchmarks`` adds the output of the benchmarks the docs cite (machine-dependent: wall
times; ``cpu_agreement.py`` compares two OpenBLAS kernels of this machine).
tests/regression/test_closed_loop.py checks that the README's block equals a fresh run of the paper
scenario to the precision shown, within the reproducibility tolerance (1e-4 relative).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import platform
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Name -> scenario: the runs whose tables the docs quote.
RUNS = {"paper": "examples/paper.toml", "small_bump": "examples/paper_small_bump.toml",
        "paper_stroke": "examples/paper_stroke.toml",
        "offline_states": "examples/offline_states.toml",
        "equal_weights": "examples/equal_weights.toml",
        "linear_plant": "examples/linear_plant.toml",
        "acc_cost": "examples/acc_cost.toml"}
#: Run -> the figures of it the docs show (copied to ``docs/figures/``).
FIGURES = {"paper": ("passive_vs_active.png",)}
#: Name -> the commands whose last one prints what the docs quote (``{tmp}``: a scratch
#: folder; ``orftpc-cosim`` and ``python`` run in this interpreter).
COMMANDS = {
    "stroke_bound": [["python", "examples/stroke_bound.py", "examples/paper.toml"]],
    "soft_penalty": [["python", "examples/soft_penalty.py", "examples/paper_stroke.toml"]],
    "robustness": [["orftpc-cosim", "campaign", "examples/robustness.toml", "--out",
                    "{tmp}/robustness", "--quiet", "--no-figures"],
                   ["orftpc-cosim", "campaign-report", "{tmp}/robustness", "--no-figures"]],
    "tuning": [["orftpc-cosim", "campaign", "examples/tuning.toml", "--out", "{tmp}/tuning",
                "--quiet", "--no-figures"],
               ["orftpc-cosim", "campaign-report", "{tmp}/tuning", "--pareto", "--no-figures"]],
    "validation": [["orftpc-cosim", "campaign", "examples/validation.toml", "--out",
                    "{tmp}/validation", "--quiet", "--no-figures"],
                   ["orftpc-cosim", "campaign-report", "{tmp}/validation", "--held-out"]],
    # the FMPy example of docs/export.md, run as printed beside the export it steps
    "fmpy_example": [["orftpc-cosim", "export", "examples/paper.toml", "--variant",
                      "dynamic_fault_offline", "--out", "{tmp}/fmus"],
                     ["python-block", "docs/export.md"]],
}
BENCHMARKS = ("benchmarks/cpu_agreement.py", "benchmarks/mpc_timing.py",
              "benchmarks/master_vs_fmpy.py", "benchmarks/trace_memory.py",
              "benchmarks/campaign_scaling.py", "benchmarks/exported_start.py",
              "benchmarks/ipm_kernels.py")
PACKAGES = ("numpy", "scipy", "cvxpy", "clarabel", "numba", "fmpy", "pandas")
BLOCK = re.compile(r"(<!-- results:(\w+) -->\n).*?(<!-- /results:\2 -->)", re.S)


def environment() -> str:
    """Python, the packages' versions and the CPU, one line each."""
    cpu = platform.processor() or platform.machine()
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in
                   Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    versions = ", ".join(f"{p} {importlib.metadata.version(p)}" for p in PACKAGES)
    return f"Python {platform.python_version()}; {versions}\nCPU: {cpu}"


def run(scenario: str, out: Path, figures: tuple[str, ...] = ()) -> dict:
    """``orftpc-cosim run`` of ``scenario``: its metrics by variant; the ``figures`` it draws
    are copied to ``docs/figures/``."""
    subprocess.run([sys.executable, "-m", "orftpc_cosim.app.cli", "run", str(ROOT / scenario),
                    "--out", str(out), "--quiet"] + ([] if figures else ["--no-figures"]),
                   check=True, stdout=subprocess.DEVNULL)
    for name in figures:
        (ROOT / "docs" / "figures").mkdir(exist_ok=True)
        shutil.copyfile(out / name, ROOT / "docs" / "figures" / name)
    return json.loads((out / "metrics.json").read_text())["variants"]


def python_block(doc: str) -> str:
    """The first ``python`` fenced block of ``doc`` (a path below the repository)."""
    text = (ROOT / doc).read_text()
    code = text[text.index("```python") + len("```python"):]
    return code[:code.index("```")]


def command(argv: list[str], tmp: str) -> str:
    """Run one documented command from the repository's root (``python-block DOC``: the
    document's Python example, in the scratch folder); its standard output."""
    if argv[0] == "python-block":
        return subprocess.run([sys.executable, "-c", python_block(argv[1])], check=True,
                              capture_output=True, text=True, cwd=tmp).stdout.rstrip()
    exe = {"python": [sys.executable], "orftpc-cosim": [sys.executable, "-m",
                                                        "orftpc_cosim.app.cli"]}
    args = exe[argv[0]] + [a.replace("{tmp}", tmp) for a in argv[1:]]
    return subprocess.run(args, check=True, capture_output=True, text=True,
                          cwd=ROOT).stdout.rstrip()


def printed(metrics: dict) -> str:
    """What ``orftpc-cosim run`` prints of a run: the Table 2 comparison, then each MPC
    variant's statuses (wall times left out: they belong to the benchmarks)."""
    from orftpc_cosim.app.metrics import table2

    lines = [table2(metrics)]
    lines += [f"{name}: MPC {m['mpc_status_counts']}" for name, m in metrics.items()
              if "mpc_status_counts" in m]
    return "\n".join(lines)


def fill(text: str, blocks: dict[str, str]) -> str:
    """``text`` with each marked block replaced by the fenced output of its run."""
    return BLOCK.sub(lambda m: f"{m.group(1)}```\n{blocks[m.group(2)]}\n```\n{m.group(3)}"
                     if m.group(2) in blocks else m.group(0), text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--benchmarks", action="store_true",
                    help="also run the benchmarks the docs cite (several minutes)")
    args = ap.parse_args()
    blocks = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, scenario in RUNS.items():
            blocks[name] = printed(run(scenario, Path(tmp) / name, FIGURES.get(name, ())))
            print(f"ran {scenario}")
        for name, argvs in COMMANDS.items():
            for argv in argvs:
                blocks[name] = command(argv, tmp)
            print(f"ran {' '.join(argvs[-1])}")
    sections = ["# Results", "",
                "Written by `python docs/make_results.py`; do not edit by hand.", "",
                "```", environment(), "```", ""]
    for name, scenario in RUNS.items():
        sections += [f"## `orftpc-cosim run {scenario}`", "",
                     f"<!-- results:{name} -->", "<!-- /results:" + name + " -->", ""]
    for name, argvs in COMMANDS.items():
        shown = "; ".join(" ".join(a).replace("{tmp}", "DIR") for a in argvs)
        sections += [f"## `{shown}`", "",
                     f"<!-- results:{name} -->", "<!-- /results:" + name + " -->", ""]
    if args.benchmarks:
        for script in BENCHMARKS:
            out = subprocess.run([sys.executable, str(ROOT / script)], check=True,
                                 capture_output=True, text=True).stdout
            sections += [f"## `python {script}` (machine-dependent)", "", "```", out.rstrip(),
                         "```", ""]
    (ROOT / "docs" / "results.md").write_text(fill("\n".join(sections), blocks))
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = doc.read_text()
        new = fill(text, blocks)
        if new != text:
            doc.write_text(new)
            print(f"updated {doc.relative_to(ROOT)}")
    print("wrote docs/results.md")


if __name__ == "__main__":
    main()
