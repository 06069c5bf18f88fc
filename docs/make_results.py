"""Regenerate every figure the docs quote from the commands that print it.

    python docs/make_results.py [--benchmarks]

Runs each scenario of :data:`RUNS` with ``orftpc-cosim run`` and each command of
:data:`COMMANDS` (a campaign and its report, a script), and writes ``docs/results.md`` (the
package versions and the CPU it ran on, then each run's Table 2 comparison and MPC statuses,
each command's output, each block :data:`DERIVED` computes from the runs' metrics), and
rewrites every block of README.md and ``docs/`` marked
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
RUNS = {"paper": "examples/paper.toml", "paper_untuned": "examples/paper_untuned.toml",
        "small_bump": "examples/paper_small_bump.toml",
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
              "benchmarks/ipm_kernels.py", "benchmarks/certificate.py")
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


def deviations(runs: dict[str, dict]) -> str:
    """The measured effect of each deviation from the paper (method.md 7.5), from the runs:
    each a change ``m / m_passive - 1`` against passive in the same run, or a value."""

    def change(run: str, variant: str, metric: str = "body_acc_rms") -> str:
        m = runs[run]
        return f"{100 * (m[variant][metric] / m['passive'][metric] - 1):+.1f}%"

    def six(run: str, variant: str) -> str:
        worse = [k for k in TABLE2 if runs[run][variant][k] >= runs[run]["passive"][k]]
        return f"better than passive on {len(TABLE2) - len(worse)} of 6" + (
            f" ({', '.join(f'{k} {change(run, variant, k)}' for k in worse)})" if worse else "")

    from orftpc_cosim.app.metrics import PAPER_TABLE2
    from orftpc_cosim.app.pareto import TABLE2

    p, u = runs["paper"]["passive"], runs["paper_untuned"]["passive"]
    paper_max, paper_rms = PAPER_TABLE2["body_acc"][0]
    lin = runs["linear_plant"]["passive"]
    lines = [
        "body-acceleration RMS against passive in the same run unless named",
        "sensors: stroke alone (the paper's) "
        f"{change('paper', 'single_sensor_dynamic_fault')}, stroke and body velocity "
        f"{change('paper', 'dynamic_fault')}",
        f"observer: descriptor, road unknown {change('paper', 'descriptor_road_unknown')}; "
        f"descriptor with road preview {change('paper', 'descriptor_preview')}; dynamic-fault "
        f"{change('paper', 'dynamic_fault')}",
        f"road: passive body acc max / RMS {p['body_acc_max']:.2f} / {p['body_acc_rms']:.2f} "
        f"m/s2 (the paper's {paper_max:.2f} / {paper_rms:.2f}); on the 5.4 cm bump (earlier "
        "defaults) "
        f"{change('small_bump', 'dynamic_fault')}",
        f"Ns = 0 (linear plant, earlier defaults): passive body acc RMS "
        f"{100 * (lin['body_acc_rms'] / u['body_acc_rms'] - 1):+.1f}%, dynamic_fault "
        f"{change('linear_plant', 'dynamic_fault')} against "
        f"{change('paper_untuned', 'dynamic_fault')} on the nonlinear plant",
        "Q, R in normalized units: the earlier normalization (paper_untuned) "
        f"{change('paper_untuned', 'dynamic_fault')}, {six('paper_untuned', 'dynamic_fault')}; "
        f"the tuned one (paper) {change('paper', 'dynamic_fault')}, "
        f"{six('paper', 'dynamic_fault')}",
        "stroke limit: none (paper_untuned) peak deflection "
        f"{change('paper_untuned', 'dynamic_fault', 'susp_defl_max')}; 0.04 m soft with the "
        f"earlier normalization (paper_stroke) {change('paper_stroke', 'dynamic_fault')}, "
        f"peak deflection {change('paper_stroke', 'dynamic_fault', 'susp_defl_max')}; 0.045 m "
        f"soft, tuned (paper) {change('paper', 'dynamic_fault')}, peak deflection "
        f"{change('paper', 'dynamic_fault', 'susp_defl_max')}",
        "road known (paper): to the observer only (descriptor_preview) "
        f"{change('paper', 'descriptor_preview')}; in the MPC's prediction too "
        f"(dynamic_fault_preview_mpc) {change('paper', 'dynamic_fault_preview_mpc')}, "
        f"{six('paper', 'dynamic_fault_preview_mpc')}; "
        + ", ".join(f"{k} {change('paper', 'dynamic_fault_preview_mpc', k)}" for k in TABLE2),
    ]
    return "\n".join(lines)


#: Name -> a function of the metrics of the :data:`RUNS` (a run's name -> its metrics by
#: variant) whose text is a block.
DERIVED = {"deviations": deviations}


def fill(text: str, blocks: dict[str, str]) -> str:
    """``text`` with each marked block replaced by the fenced output of its run."""
    return BLOCK.sub(lambda m: f"{m.group(1)}```\n{blocks[m.group(2)]}\n```\n{m.group(3)}"
                     if m.group(2) in blocks else m.group(0), text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--benchmarks", action="store_true",
                    help="also run the benchmarks the docs cite (several minutes)")
    args = ap.parse_args()
    blocks, metrics = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, scenario in RUNS.items():
            metrics[name] = run(scenario, Path(tmp) / name, FIGURES.get(name, ()))
            blocks[name] = printed(metrics[name])
            print(f"ran {scenario}")
        for name, function in DERIVED.items():
            blocks[name] = function(metrics)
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
    for name, function in DERIVED.items():
        sections += [f"## `{function.__name__}` of the runs above", "",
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
