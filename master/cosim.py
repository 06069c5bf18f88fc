"""The co-simulation loop: fixed communication step, Jacobi or Gauss-Seidel.

At every communication point ``t_k = t0 + k*h``:

1. feedthrough components (in their topological order) receive their inputs and update their
   outputs, so that every value at ``t_k`` is consistent;
2. one trace row is recorded;
3. the components step from ``t_k`` to ``t_{k+1}``:

   - **Jacobi**: every component gets its inputs from the outputs at ``t_k``, then all step;
   - **Gauss-Seidel**: components step one after the other in dependency order (or the order
     given); each gets the newest outputs of those that stepped before it. Feedthrough
     components keep the inputs resolved in 1.

Every component is terminated and freed in ``finally``, whatever happens.
"""

from __future__ import annotations

import functools
import math
import os
import sys
import time as _time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from master.component import Value, tuple_getter
from master.errors import ConfigurationError, InterruptError, MasterError, StepError, WriteError
from master.interrupt import check, deferred, pending
from master.system import System
from master.trace import TraceWriter
from master.transform import UnmappedValueError

if TYPE_CHECKING:
    import pandas as pd

ALGORITHMS = ("jacobi", "gauss-seidel")
#: The most communication steps a run takes (a step of 1e-320 s is a typo, not a plan).
MAX_STEPS = 10**9


@dataclass
class Settings:
    """How to run a system."""

    stop_time: float
    """End of the run [s]."""
    step: float
    """Communication step ``h`` [s]; ``stop_time - start_time`` must be a multiple of it."""
    start_time: float = 0.0
    """Start of the run [s]."""
    algorithm: str = "jacobi"
    """``"jacobi"`` or ``"gauss-seidel"``."""
    order: list[str] | None = None
    """Gauss-Seidel order by component name; default: the system's dependency order."""
    record: list[str] | None = None
    """``component.variable`` names to record (outputs, and an FMU's parameters and locals);
    default: every output of every component."""
    progress: bool | None = None
    """Show a progress bar: ``None`` = only on a terminal and for runs of 500 steps or more."""
    feedthrough: bool = True
    """Resolve direct feedthrough at each communication point (step 1 of the module
    docstring). ``False`` steps every component as if its outputs depended on its state only:
    a plain Jacobi master such as fmpy's ``simulate_ssp``, where each feedthrough component
    on a path delays it by one step (for cross-checks against such masters)."""

    def validate(self, system: System) -> list[str]:
        """Every problem of these settings for ``system`` (empty when fine): numbers that are
        not numbers (no coercion: ``"10"`` is not one), non-finite times, a step that is not
        positive, larger than the span, or makes more than :data:`MAX_STEPS` steps, a span
        that is not a whole number of steps, an unknown algorithm, an order that does not
        name every component once, record entries that are unknown or repeated."""
        problems = []
        times = {"stop_time": self.stop_time, "step": self.step, "start_time": self.start_time}
        bad = [k for k, v in times.items() if isinstance(v, bool) or not isinstance(v, int | float)
               or not math.isfinite(v)]
        for k in bad:
            problems.append(f"experiment {k} = {times[k]!r} is invalid; expected a finite number")
        if not bad:
            span = self.stop_time - self.start_time
            if not self.step > 0:
                problems.append(f"experiment step = {self.step!r} is invalid; expected > 0")
            elif not span > 0:
                problems.append(f"experiment stop_time = {self.stop_time!r} is not after "
                                f"start_time = {self.start_time!r}")
            elif self.step > span:
                problems.append(f"experiment step = {self.step!r} is larger than the span "
                                f"stop_time - start_time = {span:g}; expected at most the span")
            elif not span / self.step <= MAX_STEPS:
                problems.append(f"experiment step = {self.step!r} makes {span / self.step:.3g} "
                                f"steps over {span:g} s; expected at most {MAX_STEPS:.0e}")
            elif abs(span / self.step - round(span / self.step)) > 1e-9 * max(1, span
                                                                              / self.step):
                problems.append(f"experiment stop_time - start_time = {span:g} s is not a whole "
                                f"number of communication steps of {self.step:g} s")
        if not isinstance(self.algorithm, str) or self.algorithm not in ALGORITHMS:
            problems.append(f"experiment algorithm = {self.algorithm!r} is unknown; expected "
                            f"one of {list(ALGORITHMS)}")
        if self.order is not None:
            if not isinstance(self.order, list) or not all(isinstance(n, str)
                                                           for n in self.order):
                problems.append(f"experiment order = {self.order!r} is invalid; expected a "
                                "list of component names")
            elif sorted(self.order) != sorted(system.components):
                problems.append(f"experiment order = {self.order} must name every component "
                                f"once; components are {list(system.components)}")
        if self.record is not None:
            if not isinstance(self.record, list) or not all(isinstance(n, str)
                                                            for n in self.record):
                problems.append(f"experiment record = {self.record!r} is invalid; expected a "
                                "list of 'component.variable' names")
            else:
                seen = set()
                for name in self.record:
                    comp, _, var = name.partition(".")
                    c = system.components.get(comp)
                    if name in seen:
                        problems.append(f"experiment record lists {name!r} twice")
                    elif c is None or var not in c.readable:
                        problems.append(f"experiment record variable {name!r} is not an "
                                        "output, parameter or local of a component")
                    seen.add(name)
        return problems

    @property
    def n_steps(self) -> int:
        """Number of communication steps."""
        return round((self.stop_time - self.start_time) / self.step)


@dataclass
class Result:
    """What a run produced, complete or up to its end.

    :attr:`trace` is the DataFrame: kept in memory when the run was asked to keep it (or
    had no file), else read from the trace file when first asked for.
    """

    writer: TraceWriter = field(repr=False)
    algorithm: str
    order: list[str]
    wall_time: dict[str, float] = field(default_factory=dict)
    """Seconds spent in each component (setup, set, step, get, terminate)."""
    error: str | None = None
    """Why the run failed, ``None`` when it did not."""
    ended: str = "completed"
    """How the run ended: ``"completed"``, ``"terminated by FMU plant at t=9"`` (a
    component ended the simulation itself), or ``"failed at t=..: ..."``."""

    rows: int = 0
    """Rows in the trace."""

    @property
    def completed(self) -> bool:
        """Whether the run reached its stop time."""
        return self.ended == "completed"

    @functools.cached_property
    def trace(self) -> pd.DataFrame:
        """The trace (``time`` first), with ``attrs`` algorithm and order."""
        df = self.writer.frame()
        df.attrs.update(algorithm=self.algorithm, order=self.order)
        return df


class _Timed:
    """Accumulate the wall time of every call into one component; remember which component
    was called last, so that a failure can name it."""

    def __init__(self, names):
        self.total = dict.fromkeys(names, 0.0)
        self.current = "?"

    def __call__(self, name, fn, *args):
        self.current = name
        t0 = _time.perf_counter()
        try:
            return fn(*args)
        finally:
            self.total[name] += _time.perf_counter() - t0


def run(system: System, settings: Settings, out_csv: str | os.PathLike | None = None,
        parquet: bool = False, keep: bool | None = None) -> Result:
    """Co-simulate ``system`` with ``settings``; optionally write the trace incrementally.

    Parameters
    ----------
    system : System
        A validated system.
    settings : Settings
        Times, step, algorithm, recording.
    out_csv : path-like, optional
        Trace CSV written row by row (and ``.meta.json`` beside it).
    parquet : bool
        Also stream ``<out_csv>.parquet`` (row groups) when pyarrow is installed.
    keep : bool, optional
        Keep every row in memory for :attr:`Result.trace`; default only without ``out_csv``
        (with it, memory stays flat and the trace is read back from disk when asked for).

    Returns
    -------
    Result
        When the run completed, or a component ended it (:attr:`Result.ended` says which).

    Notes
    -----
    Under :func:`master.interrupt.signals_handled`, SIGINT and SIGTERM stop the run at the
    next communication point: every component terminated, the trace complete to there, the
    meta ``"ended": "interrupted (SIGINT) at t=..."``, and :class:`InterruptError` raised.
    Anything a component raises, ``BaseException`` included, is a failure.

    Raises
    ------
    ConfigurationError
        If the settings do not fit the system (nothing is run).
    StepError, FMUError
        When a component fails; the exception's ``result`` attribute holds the trace up to the
        last complete communication point, which is also on disk.
    InterruptError
        On a handled signal, with ``result`` likewise.
    """
    problems = settings.validate(system)
    if problems:
        raise ConfigurationError(problems)
    comps = system.components
    order = list(settings.order or system.dependency_order)
    record = settings.record or [f"{n}.{o}" for n, c in comps.items() for o in c.outputs]
    record_idx = [(r.partition(".")[0], r.partition(".")[2]) for r in record]
    for name, comp in comps.items():
        comp.watch([v for c, v in record_idx if c == name and v not in comp.outputs])
    feeds = {n: [(c.source.component, c.source.variable, c.target.variable)
                 for c in system.inputs_of(n) if c.transform is None] for n in comps}
    transformed = {n: [(c.source.component, c.source.variable, c.target.variable, c.transform)
                       for c in system.inputs_of(n) if c.transform is not None] for n in comps}
    fed = {n for n in comps if feeds[n] or transformed[n]}
    real_outputs = {}
    for n, c in comps.items():
        reals = [p for p, port in c.outputs.items() if port.type == "real"]
        if reals:
            real_outputs[n] = (reals, tuple_getter(reals))
    ports = [comps[c].readable[v] for c, v in record_idx]
    writer = TraceWriter(record, out_csv, ["uint64" if p.type == "integer" and p.unsigned
                                           else p.type for p in ports],
                         parquet=parquet, keep=keep)
    timed = _Timed(comps)
    values: dict[str, dict[str, Value]] = {}
    t = settings.start_time
    failure: BaseException | None = None
    ended = "completed"
    h, t0 = settings.step, settings.start_time

    clock, total = _time.perf_counter, timed.total
    getters = {n: c.get_outputs for n, c in comps.items()}
    steppers = {n: c.do_step for n, c in comps.items()}
    by_component = [(c, [v for cc, v in record_idx if cc == c]) for c in comps]
    row_parts = [(c, tuple_getter(vs)) for c, vs in by_component if vs]

    def gather(name: str) -> dict[str, Value]:
        got = {dst: values[src][var] for src, var, dst in feeds[name]}
        for src, var, dst, transform in transformed[name]:
            try:
                got[dst] = transform(values[src][var])
            except UnmappedValueError as e:
                raise StepError(f"connection {src}.{var} -> {name}.{dst} at t={t:g}: {e}",
                                name, t) from None
        return got

    def refresh(name: str, at: float) -> None:
        timed.current = name
        t_call = clock()
        out = getters[name]()
        total[name] += clock() - t_call
        reals = real_outputs.get(name)
        # one C-level sum over the reals; only when it is not finite look for the culprit
        if reals and not math.isfinite(sum(reals[1](out))):
            for var in reals[0]:
                v = out[var]
                if not math.isfinite(v):
                    raise StepError(f"component {name!r} output {var!r} is {v} at t={at:g}",
                                    name, at)
        values[name] = out

    def step(name: str, at: float) -> float | None:
        timed.current = name
        t_call = clock()
        reached = steppers[name](at, h)
        total[name] += clock() - t_call
        return None if reached is None else float(reached)

    def record_row(at: float) -> None:
        row = []
        for c, get in row_parts:
            row.extend(get(values[c]))
        writer.append(at, row)

    def loop() -> str:
        nonlocal t
        for name, comp in comps.items():
            timed(name, comp.setup, t0)
            refresh(name, t0)
        last = settings.n_steps
        feedthrough = system.feedthrough_order if settings.feedthrough else ()
        for k in range(last + 1):
            t = t0 + k * h
            check()  # a signal noted during the step stops the run here
            for name in feedthrough:
                timed(name, comps[name].set_inputs, gather(name))
                refresh(name, t)
            record_row(t)
            if k == last:
                break
            stops: list[tuple[float, str]] = []
            if settings.algorithm == "jacobi":
                for name, comp in comps.items():
                    if name in fed and not (comp.feedthrough and settings.feedthrough):
                        timed(name, comp.set_inputs, gather(name))
                for name in comps:
                    reached = step(name, t)
                    if reached is not None:
                        stops.append((reached, name))
                for name in comps:
                    refresh(name, t + h)
            else:
                for name in order:
                    comp = comps[name]
                    if name in fed and not (comp.feedthrough and settings.feedthrough):
                        timed(name, comp.set_inputs, gather(name))
                    reached = step(name, t)
                    refresh(name, t + h)
                    if reached is not None:
                        stops.append((reached, name))
                        break
            if stops:
                at, who = min(stops)
                kind = "FMU" if hasattr(comps[who], "md") else "component"
                if at > t:
                    record_row(at)
                return f"terminated by {kind} {who} at t={at:g}"
            if progress is not None:
                progress.update(1)
        return "completed"

    progress = _progress(settings)
    try:
        with deferred():
            ended = loop()
    except (MasterError, InterruptError) as e:
        failure = e
    except BaseException as e:  # a component's own bug (SystemExit too): name it and the time
        who = timed.current
        failure = StepError(f"component {who!r} failed at t={t:g}: {type(e).__name__}: {e}",
                            who, t)
        failure.__cause__ = e
    finally:
        with deferred():  # a second Ctrl-C during the cleanup waits for the meta
            if progress is not None:
                progress.close()
            for name, comp in comps.items():
                try:
                    timed(name, comp.terminate)
                except Exception as e:  # noqa: BLE001 - free the others whatever this does
                    failure = failure or StepError(f"terminating {name!r} failed: {e}", name,
                                                   t)
            error = None if failure is None else str(failure)
            if isinstance(failure, InterruptError):
                failure.time = t
                ended = f"{failure} at t={t:g}"
            elif failure is not None:
                ended = f"failed at t={t:g}: {error}"
            meta = {"algorithm": settings.algorithm, "order": order, "step": h,
                    "start_time": t0, "stop_time": settings.stop_time,
                    "completed": ended == "completed", "ended": ended, "error": error,
                    "wall_time_s": timed.total,
                    "components": {n: str(getattr(c, "path", type(c).__name__))
                                   for n, c in comps.items()}}
            try:
                writer.close(meta)
            except WriteError as e:  # the trace's own failure first, then the meta's
                failure = WriteError(f"{failure}; {e}") if isinstance(failure, WriteError) \
                    else failure or e
        late = pending()
    result = Result(writer, settings.algorithm, order, timed.total, error, ended, writer.count)
    if failure is None and late is not None:  # the run completed; the signal still stops
        failure = InterruptError(late)
        failure.time = t
    if failure is not None:
        failure.result = result
        raise failure
    return result


def _progress(settings: Settings):
    show = settings.progress
    if show is None:
        show = sys.stderr.isatty() and settings.n_steps >= 500
    if not show:
        return None
    from tqdm import tqdm

    return tqdm(total=settings.n_steps, unit="step", desc="co-simulation", leave=False)
