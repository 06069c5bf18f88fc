"""Robustness campaigns: one scenario run per point of a sweep, on a process pool or a Dask
cluster, resumable.

A campaign file names a base scenario, fixed overrides, the sweep axes and the variants:

.. code-block:: toml

    base = "paper.toml"                 # scenario file, relative to this file
    variants = ["passive", "dynamic_fault_offline"]
    combine = "product"                 # or "zip" (axes of equal length, element by element)
    [set]                               # fixed overrides, dotted keys of the scenario
    "road.kind" = "iso8608"
    [[axes]]
    key = "faults.0.amplitude"          # list entries by index
    values = [0.2, 0.35, 0.5]
    [[axes]]
    key = "plant.parameters.ms"
    range = { start = 778.4, stop = 1167.6, num = 3 }   # evenly spaced, both ends included

Every point is validated as a scenario before anything runs (one message for every bad
point). A point's key is a hash of its full scenario and variants; its rows are written to
``DIR/points/<key>.parquet`` as soon as it finishes, and ``DIR/results.parquet`` gathers
them, so a campaign that is stopped and run again runs only the points that are missing.
The same :func:`run_point` runs on either engine: a local process pool or ``dask.distributed``.
"""

from __future__ import annotations

import copy
import hashlib
import json
import multiprocessing
import os
import signal
import sys
import threading
import time
import tomllib
import warnings
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path

import numpy as np
import pandas as pd

from master.trace import part as part_of
from master.trace import write_text
from orftpc_cosim.app.scenario import BUILTIN_PLANTS, parse_scenario
from orftpc_cosim.errors import OrftpcError, ScenarioError

COMBINE = ("product", "zip")


#: The most points a campaign may have unless the command says otherwise (``--max-points``):
#: each is validated as a scenario before anything runs.
MAX_POINTS = 10_000

@dataclass
class Campaign:
    """A parsed campaign (module docstring).

    Attributes
    ----------
    base : dict
        The base scenario, as parsed TOML, with the ``set`` overrides applied.
    base_dir : Path
        Folder the scenario's relative paths are resolved against.
    axes : list of (str, list)
        Dotted key and values of each axis.
    combine : str
        ``"product"`` or ``"zip"``.
    variants : list of str
        Variants run at every point.
    source : str
        The campaign file.
    """

    base: dict
    base_dir: Path
    axes: list[tuple[str, list]]
    combine: str
    variants: list[str]
    source: str = "campaign"
    points: list[dict] = field(default_factory=list)
    """Every point: axis key -> value."""


def set_key(data: dict, key: str, value) -> None:
    """Set the dotted ``key`` (list entries by index) in nested ``data``, creating missing
    tables on the way.

    Parameters
    ----------
    data : dict
        A scenario as parsed TOML.
    key : str
        ``"section.sub.name"``; a number selects a list entry (``"faults.0.amplitude"``).
    value : object
        The value to set.

    Raises
    ------
    ScenarioError
        If the path crosses a value that is not a table or a list, or a list index does not
        exist.
    """
    parts = key.split(".")
    node = data
    for i, part in enumerate(parts[:-1]):
        where = ".".join(parts[:i + 1])
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ScenarioError(f"axis key {key!r}: {where} is not an entry of a list of "
                                    f"{len(node)}")
            node = node[int(part)]
        elif isinstance(node, dict):
            node = node.setdefault(part, {})
        else:
            raise ScenarioError(f"axis key {key!r}: {'.'.join(parts[:i])} is a value, not a "
                                "table")
    last = parts[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise ScenarioError(f"axis key {key!r}: no entry {last} in a list of {len(node)}")
        node[int(last)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ScenarioError(f"axis key {key!r}: {'.'.join(parts[:-1])} is a value, not a table")


def _axis_values(axis: dict, i: int) -> list:
    where = f"axes[{i}]"
    if not isinstance(axis, dict) or "key" not in axis or not isinstance(axis["key"], str) \
            or not axis["key"]:
        raise ScenarioError(f"{where} needs a 'key' (a dotted scenario key)")
    if set(axis) - {"key", "values", "range"} or ("values" in axis) == ("range" in axis):
        raise ScenarioError(f"{where} ({axis['key']}) needs exactly one of 'values' and "
                            f"'range'; got {sorted(axis)}")
    if "values" in axis:
        values = axis["values"]
        if not isinstance(values, list) or not values:
            raise ScenarioError(f"{where} ({axis['key']}): values = {values!r} is empty; "
                                "expected a non-empty list")
        repeated = sorted({json.dumps(v) for v in values if values.count(v) > 1})
        if repeated:
            raise ScenarioError(f"{where} ({axis['key']}): values repeat "
                                f"({', '.join(repeated)}); expected each value once")
        return values
    r = axis["range"]
    ok = isinstance(r, dict) and set(r) == {"start", "stop", "num"} and all(
        isinstance(r[k], int | float) and not isinstance(r[k], bool) for k in r) \
        and isinstance(r["num"], int) and r["num"] >= 1
    if not ok:
        raise ScenarioError(f"{where} ({axis['key']}): range = {r!r} is invalid; expected "
                            "{ start = a, stop = b, num = n >= 1 }")
    values = [float(v) for v in np.linspace(r["start"], r["stop"], r["num"])]
    if len(set(values)) < len(values):
        raise ScenarioError(f"{where} ({axis['key']}): range = {r!r} repeats a value "
                            "(start = stop with num > 1); expected distinct values")
    return values


def _renames_a_variant(key: str) -> bool:
    parts = key.split(".")
    return len(parts) == 3 and parts[0] == "variants" and parts[2] == "name"


def load_campaign(path: str | os.PathLike, max_points: int = MAX_POINTS) -> Campaign:
    """Read a campaign file and validate every point as a scenario.

    Parameters
    ----------
    path : path-like
        The campaign TOML.
    max_points : int
        The most points it may have (validated before any is built).

    Raises
    ------
    ScenarioError
        Listing every problem: the file's keys, a base scenario that is no TOML (named), an
        axis with an unknown key (named), an empty axis or one that repeats a value, an axis
        or a ``set`` key that renames a variant, zipped axes of different lengths, unknown
        variants, more points than ``max_points``, every invalid point.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"campaign file {str(path)!r} does not exist", str(path))
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ScenarioError(f"not a valid TOML file: {e}", str(path)) from None
    except RecursionError:
        raise ScenarioError("arrays or tables nested too deeply to read; expected a "
                            "campaign", str(path)) from None
    problems = [f"unknown key {k!r}; expected base, variants, combine, set, axes"
                for k in data if k not in ("base", "variants", "combine", "set", "axes")]
    base_file = data.get("base")
    if not isinstance(base_file, str):
        raise ScenarioError(problems + [f"base = {base_file!r}; expected the scenario file"],
                            str(path))
    base_path = path.parent / base_file
    if not base_path.is_file():
        raise ScenarioError(problems + [f"base scenario {str(base_path)!r} does not exist"],
                            str(path))
    try:
        base = tomllib.loads(base_path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError) as e:
        raise ScenarioError(problems + [f"base scenario {str(base_path)!r} is not a valid TOML "
                                        f"file: {e or 'nested too deeply'}"], str(path)) \
            from None
    fixed = data.get("set", {})
    if not isinstance(fixed, dict):
        problems.append(f"set = {fixed!r}; expected a table of dotted keys")
        fixed = {}
    for key, value in fixed.items():
        try:
            set_key(base, key, value)
        except ScenarioError as e:
            problems += e.problems
    combine = data.get("combine", "product")
    if combine not in COMBINE:
        problems.append(f"combine = {combine!r} is unknown; expected one of {list(COMBINE)}")
    axes = []
    raw_axes = data.get("axes", [])
    if not isinstance(raw_axes, list) or not raw_axes:
        problems.append("axes is empty; expected one or more [[axes]] tables")
        raw_axes = []
    for i, axis in enumerate(raw_axes):
        try:
            values = _axis_values(axis, i)
        except ScenarioError as e:
            problems += e.problems
            continue
        if _renames_a_variant(axis["key"]):
            problems.append(f"axes[{i}] ({axis['key']}) renames a variant; expected a setting "
                            "(the variants a campaign runs are its 'variants' list)")
            continue
        axes.append((axis["key"], values))
    problems += [f"set: {k!r} renames a variant; expected a setting" for k in fixed
                 if _renames_a_variant(k)]
    if combine == "zip" and len({len(v) for _, v in axes}) > 1:
        problems.append("zipped axes have different lengths: " + ", ".join(
            f"{k} has {len(v)}" for k, v in axes) + "; expected equal lengths")
    variants = data.get("variants")
    known = [v.get("name") for v in base.get("variants", []) if isinstance(v, dict)]
    if not isinstance(variants, list) or not variants or not all(isinstance(v, str)
                                                                 for v in variants):
        problems.append(f"variants = {variants!r}; expected a non-empty list of the base "
                        f"scenario's variants {known}")
        variants = []
    problems += [f"variant {v!r} is not in the base scenario; expected one of {known}"
                 for v in variants if v not in known]
    if problems:
        raise ScenarioError(problems, str(path))
    count = (int(np.prod([len(v) for _, v in axes], dtype=float)) if combine == "product"
             else len(axes[0][1]))
    if count > max_points:
        raise ScenarioError(f"the axes make {count} points; the limit is {max_points} "
                            "(--max-points raises it)", str(path))
    campaign = Campaign(base, base_path.parent, axes, combine, variants, str(path))
    keys = [k for k, _ in axes]
    combos = product(*(v for _, v in axes)) if combine == "product" else zip(*(v for _, v in axes))
    campaign.points = [dict(zip(keys, c)) for c in combos]
    for point in campaign.points:  # every point is a valid scenario, before anything runs
        try:
            parse_scenario(point_scenario(campaign, point), f"point {point}")
        except ScenarioError as e:
            problems += e.problems
    if problems:
        raise ScenarioError(sorted(set(problems), key=problems.index), str(path))
    return campaign


def point_scenario(campaign: Campaign, point: dict) -> dict:
    """The scenario (as parsed TOML) of one point: the base with the point's values set.

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    point : dict
        Axis key -> value.
    """
    data = copy.deepcopy(campaign.base)
    for key, value in point.items():
        set_key(data, key, value)
    return data


def point_key(data: dict, variants: list[str]) -> str:
    """The hash of a point's full settings: its scenario and variants.

    Parameters
    ----------
    data : dict
        The point's scenario.
    variants : list of str
        The variants run.
    """
    text = json.dumps({"scenario": data, "variants": variants}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass
class Task:
    """One point to run (picklable: it crosses to a worker process or a Dask worker).

    Attributes
    ----------
    key : str
        :func:`point_key`.
    point : dict
        Axis key -> value.
    scenario : dict
        The point's scenario.
    base_dir : str
        Folder for the scenario's relative paths.
    variants : list of str
        Variants to run.
    out : str
        The campaign folder.
    traces : bool
        Keep the point's traces (``DIR/traces/<key>/``).
    """

    key: str
    point: dict
    scenario: dict
    base_dir: str
    variants: list[str]
    out: str
    traces: bool = False


def run_point(task: Task) -> list[dict]:
    """Run one point's scenario and return its rows (one per variant), also written to
    ``DIR/points/<key>.parquet``. A failure is a row with its ``error``: a failed point never
    stops a campaign. The same function runs on every engine.

    Parameters
    ----------
    task : Task
        The point.
    """
    from orftpc_cosim.app.runner import run_scenario

    warnings.filterwarnings("ignore", message="Solution may be inaccurate")  # counted
    t0 = time.perf_counter()
    rows = []
    base = {"key": task.key, **{f"axis:{k}": v for k, v in task.point.items()}}
    try:
        scn = parse_scenario(task.scenario, f"point {task.key}")
        out = Path(task.out) / "traces" / task.key if task.traces else None
        res = run_scenario(scn, out, Path(task.base_dir), progress=False,
                           variants=task.variants)
        wall = time.perf_counter() - t0
        for name in task.variants:
            rows.append({**base, "variant": name, **_flat(res.metrics[name]),
                         "wall_time_s": wall, "error": ""})
    except (OrftpcError, ValueError, RuntimeError, ArithmeticError) as e:
        # one line for the table, every problem kept ("2 problems: - ... - ...")
        error = " ".join(line.strip() for line in f"{type(e).__name__}: {e}".splitlines())
        rows = _failed(task, error, time.perf_counter() - t0)
    _store(task, rows)
    with open(Path(task.out) / "runs.log", "a") as log:  # one line per completed run
        log.write(f"{task.key}\n")
    return rows


def _failed(task: Task, error: str, wall: float) -> list[dict]:
    """A failed point's rows: one per variant, with its error."""
    return [{"key": task.key, **{f"axis:{k}": v for k, v in task.point.items()},
             "variant": name, "wall_time_s": wall, "error": error} for name in task.variants]


def _store(task: Task, rows: list[dict]) -> None:
    """``DIR/points/<key>.parquet``, written beside and renamed into place."""
    points = Path(task.out) / "points"
    points.mkdir(parents=True, exist_ok=True)
    tmp = points / f".{task.key}.{os.getpid()}.parquet"
    pd.DataFrame(rows).to_parquet(tmp, index=False)
    tmp.replace(points / f"{task.key}.parquet")


def _flat(metrics: dict) -> dict:
    """Metrics as flat columns: MPC counts as ``mpc_<status>``; wall-clock dicts and lists
    left out (the wall time of the point is its own column)."""
    out = {}
    for k, v in metrics.items():
        if k == "mpc_status_counts":
            out.update({f"mpc_{s}": int(n) for s, n in v.items()})
        elif isinstance(v, bool | int | float | str) and k != "wall_time_s":
            out[k] = v
    return out


def tasks_of(campaign: Campaign, out: Path, traces: bool = False) -> list[Task]:
    """A task for every point.

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    out : Path
        The campaign folder.
    traces : bool
        Keep every point's traces.
    """
    tasks = []
    for point in campaign.points:
        data = point_scenario(campaign, point)
        tasks.append(Task(point_key(data, campaign.variants), point, data,
                          str(campaign.base_dir), campaign.variants, str(out), traces))
    return tasks


def done_keys(out: Path) -> set[str]:
    """Keys of the points whose rows are on disk.

    Parameters
    ----------
    out : Path
        The campaign folder.
    """
    folder = out / "points"
    return {p.stem for p in folder.glob("*.parquet") if not p.name.startswith(".")} \
        if folder.is_dir() else set()


def gather(out: Path, keys: list[str]) -> pd.DataFrame:
    """``results.parquet`` from the points' files (the campaign's keys, in its order).

    Parameters
    ----------
    out : Path
        The campaign folder.
    keys : list of str
        The campaign's point keys.
    """
    frames = [pd.read_parquet(out / "points" / f"{k}.parquet") for k in keys
              if (out / "points" / f"{k}.parquet").exists()]
    df = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    tmp = part_of(out / "results.parquet")
    df.to_parquet(tmp, index=False)  # beside, then into place: never half a file
    tmp.replace(out / "results.parquet")
    return df


def _worker(parent: int) -> None:
    """A pool worker: SIGINT is the parent's to handle (it stops the workers); and it ends
    itself when the parent is gone, however the parent died (``kill -9`` included)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)

    def watch() -> None:
        while True:
            time.sleep(0.5)
            try:
                os.kill(parent, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:  # another user's process took the pid: ours is gone
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="parent-watch").start()


def _pool(workers: int) -> ProcessPoolExecutor:
    # forked from a fork server that started clean (no threads: a solver's thread pool in the
    # parent, forked, can deadlock a child) with the package imported once
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["orftpc_cosim.app.runner"])
    return ProcessPoolExecutor(max_workers=workers, initializer=_worker,
                               initargs=(os.getpid(),), mp_context=ctx)


def _stop(pool: ProcessPoolExecutor) -> list[int | None]:
    """End the pool's processes now; their exit codes."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for p in processes:
        p.terminate()  # a stop (a signal, an error) ends the running points now
    pool.shutdown(wait=True, cancel_futures=True)
    return [p.exitcode for p in processes]


def _died(task: Task, code: int | None) -> list[dict]:
    """The rows of a point whose worker process died, written like any failed point's."""
    how = (f"signal {signal.Signals(-code).name}" if code is not None and code < 0
           and -code in signal.valid_signals() else f"exit code {code}")
    rows = _failed(task, f"WorkerDied: the point's process died ({how})", float("nan"))
    _store(task, rows)
    return rows


def run_on_pool(tasks: list[Task], workers: int) -> Iterator[list[dict]]:
    """Run the tasks on a local process pool; yield each point's rows as it finishes.

    A worker that dies (a signal, a segfault in an FMU, out of memory) breaks the pool: the
    points it left unfinished are run again, each in a pool of its own, so that the one
    whose process dies again is recorded as failed with the signal (a failed point never
    stops a campaign) and the others finish.

    Parameters
    ----------
    tasks : list of Task
        Points to run.
    workers : int
        Processes.
    """
    pool = _pool(workers)
    unfinished = []
    try:
        futures = {pool.submit(run_point, t): t for t in tasks}
        for f in as_completed(futures):
            try:
                rows = f.result()
            except BrokenProcessPool:
                unfinished.append(futures[f])
                continue
            yield rows
    finally:
        _stop(pool)
    for task in unfinished:  # alone, so that a death names its point
        pool = _pool(1)
        try:
            rows = pool.submit(run_point, task).result()
        except BrokenProcessPool:
            rows = None
        finally:
            codes = _stop(pool)
        yield rows if rows is not None else _died(task, next(iter(codes), None))


def run_on_dask(tasks: list[Task], scheduler: str) -> Iterator[list[dict]]:
    """Run the tasks on a ``dask.distributed`` cluster; yield each point's rows as it
    finishes.

    Parameters
    ----------
    tasks : list of Task
        Points to run.
    scheduler : str
        The scheduler's address (``tcp://HOST:PORT``).

    Raises
    ------
    ScenarioError
        When the scheduler cannot be reached.
    """
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise ScenarioError("--scheduler needs dask.distributed: pip install "
                            "'dask[distributed]'") from None
    try:
        client = Client(scheduler, timeout=10)
    except (OSError, TimeoutError) as e:
        raise ScenarioError(f"--scheduler {scheduler!r} cannot be reached: "
                            f"{type(e).__name__}: {e}") from None
    try:
        futures = client.map(run_point, tasks, pure=False)
        for f in dask_completed(futures):
            yield f.result()
    finally:
        client.close()


def run_campaign(campaign: Campaign, out: Path, workers: int | None = None,
                 scheduler: str | None = None, traces: bool = False,
                 progress: bool | None = None) -> pd.DataFrame:
    """Run the points that are missing in ``out`` and gather ``out/results.parquet``; the
    axes in words with their units go to ``out/axes.json`` (the report's labels).

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    out : Path
        The campaign folder.
    workers : int, optional
        Process-pool size; default the number of cores.
    scheduler : str, optional
        A Dask scheduler's address: run there instead.
    traces : bool
        Keep every point's traces.
    progress : bool, optional
        A progress bar over points (with the failures so far); default on a terminal only.
    """
    from fmu_models import cached_fmu
    from orftpc_cosim.app.axis_names import axis_label

    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "axes.json", json.dumps(
        {f"axis:{k}": axis_label(k, campaign.base) for k, _ in campaign.axes}, indent=1))
    tasks = tasks_of(campaign, out, traces)
    plants = {t.scenario.get("plant", {}).get("fmu", "QuarterCar") for t in tasks}
    for plant in plants & set(BUILTIN_PLANTS):
        cached_fmu(plant)  # built once, before the workers share the cache
    todo = [t for t in tasks if t.key not in done_keys(out)]
    show = sys.stderr.isatty() if progress is None else progress
    bar = None
    if show and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="point", desc="campaign")
    failures = 0
    engine = run_on_dask(todo, scheduler) if scheduler else \
        run_on_pool(todo, workers or os.cpu_count() or 1)
    for rows in engine if todo else []:
        failures += any(r.get("error") for r in rows)
        if bar is not None:
            bar.set_postfix(failures=failures)
            bar.update(1)
    if bar is not None:
        bar.close()
    return gather(out, [t.key for t in tasks])
