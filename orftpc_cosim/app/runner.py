"""Run a scenario: one co-simulated system per variant, traces, metrics and figures.

The system of one variant (method.md, architecture "one communication step")::

    road --w--> plant --y--> fault --y_f--> controller --u--> plant
    (road --w--> controller only with preview, --w_ahead--> with the road previewed in the
    MPC; plant --x--> controller for true-state)
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from fmu_models import cached_fmu
from master import MasterError, Settings, System, load_fmu, run
from master.interrupt import check
from master.trace import TraceWriter, write_text
from orftpc_cosim.app.metrics import compute_metrics, controller_metrics
from orftpc_cosim.app.scenario import BUILTIN_PLANTS, Scenario, Variant
from orftpc_cosim.blocks.controller import ORFTPCController, Passive, StateFeedbackLQR
from orftpc_cosim.blocks.faults import FaultBlock
from orftpc_cosim.blocks.roads import RoadBlock
from orftpc_cosim.control.orftpc import design_controller
from orftpc_cosim.errors import OrftpcError, ScenarioError
from orftpc_cosim.model.lpv import QUARTER_CAR_SX, quarter_car_lpv
from orftpc_cosim.model.quarter_car import STATE_NAMES


def sensor_matrix(sensors: list[str]) -> np.ndarray:
    """``C`` selecting the named states (one row per sensor).

    Parameters
    ----------
    sensors : list of str
        State names of the sensors (``"x3"``, ...).
    """
    C = np.zeros((len(sensors), len(STATE_NAMES)))
    for i, s in enumerate(sensors):
        C[i, STATE_NAMES.index(s)] = 1.0
    return C


def build_controller(scn: Scenario, v: Variant):
    """The controller slave of a variant.

    Parameters
    ----------
    scn : Scenario
        The scenario.
    v : Variant
        The variant.
    """
    if v.controller == "passive":
        return Passive("controller")
    model = quarter_car_lpv(scn.model_parameters, scn.Ts, v.settings.beta,
                            sensor_matrix(v.sensors))
    if v.controller == "lqr":
        norm = model.normalized(QUARTER_CAR_SX, [v.settings.umax], [1.0], [1.0] * model.ny)
        return StateFeedbackLQR("controller", norm, v.settings.Q, v.settings.R, v.settings.umax)
    s = v.settings
    return ORFTPCController("controller", design_controller(model, s), preview=s.preview,
                            constrained=bool(s.output_rows()),
                            solver_path=s.mpc == "hybrid"
                            or (s.mpc == "online" and s.solver == "ipm"))


def _plant(scn: Scenario, base: Path):
    """The scenario's plant FMU as a component (its model description read, nothing run)."""
    plant_ref = scn.plant_path(base)
    fmu = cached_fmu(plant_ref) if plant_ref in BUILTIN_PLANTS else plant_ref
    return load_fmu("plant", fmu, scn.parameters)


def port_problems(scn: Scenario, plant) -> list[str]:
    """What is wrong with ``[plant.ports]`` against the plant's variables: ``u`` and ``w`` are
    written, so each must name a real input; the states, ``body_acc`` and ``tire_force`` are
    read, so each must name a real output.

    Parameters
    ----------
    scn : Scenario
        The scenario (its port mapping).
    plant : master.fmu.FMUComponent
        The plant, as loaded.
    """
    problems = []
    for port, name in scn.ports.items():
        role = "input" if port in ("u", "w") else "output"
        table = plant.inputs if role == "input" else plant.outputs
        if name in table and table[name].type == "real":
            continue
        kinds = {"input": plant.inputs, "output": plant.outputs,
                 "parameter": plant.parameters, "local variable": plant.locals}
        kind = next((f"{table[name].type} {k}" if k == role else k
                     for k, t in kinds.items() if name in t), None)
        what = f"{'an' if kind[0] in 'aeiou' else 'a'} {kind}" if kind else "not a variable"
        choices = [n for n, p in table.items() if p.type == "real"]
        problems.append(f"plant.ports.{port} = {name!r} is {what} of the plant "
                        f"{plant.path.name}; expected a real {role} (the plant's: "
                        f"{', '.join(choices[:8]) or 'none'})")
    return problems


def build_system(scn: Scenario, v: Variant, base: Path) -> System:
    """Road, plant FMU, fault block and controller of variant ``v``, connected by name.

    Parameters
    ----------
    scn : Scenario
        The scenario.
    v : Variant
        The variant.
    base : Path
        Folder that relative plant paths are resolved against.
    """
    plant = _plant(scn, base)
    s = v.settings
    ahead = s.preview_horizon - 1 if v.controller == "orftpc" and s.mpc == "preview" else 0
    road = RoadBlock("road", scn.road, scn.Ts, ahead)
    fault = FaultBlock("fault", len(v.sensors), scn.faults)
    ctrl = build_controller(scn, v)
    P = scn.ports
    conns = [("road.w", f"plant.{P['w']}"), ("controller.u", f"plant.{P['u']}"),
             ([f"plant.{P[s]}" for s in v.sensors], "fault.y_true")]
    if "y_f[1]" in ctrl.inputs:
        conns.append(("fault.y_f", "controller.y_f"))
    if "x[1]" in ctrl.inputs:
        conns.append(([f"plant.{P[s]}" for s in STATE_NAMES], "controller.x"))
    if "w" in ctrl.inputs:
        conns.append(("road.w", "controller.w"))
    if ahead:
        conns.append(("road.w_ahead", "controller.w_ahead"))
    return System([road, plant, fault, ctrl], conns)


@dataclass
class ScenarioResult:
    """Traces and metrics of every variant.

    Parameters
    ----------
    traces : dict of DataFrame
        Trace of each variant.
    metrics : dict of dict
        Metrics of each variant.
    """

    traces: dict[str, pd.DataFrame] = field(default_factory=dict)
    metrics: dict[str, dict] = field(default_factory=dict)


def metric_columns(scn: Scenario) -> dict[str, str]:
    """Trace columns the metrics read.

    Parameters
    ----------
    scn : Scenario
        The scenario (its port mapping).
    """
    P = scn.ports
    return {"body_acc": f"plant.{P['body_acc']}", "tire_force": f"plant.{P['tire_force']}",
            "u": "controller.u", **{s: f"plant.{P[s]}" for s in STATE_NAMES}}


def select_variants(scn: Scenario, variants: list[str] | None) -> list[str]:
    """The names of the variants to run: ``variants`` (every one when ``None``).

    Parameters
    ----------
    scn : Scenario
        The scenario.
    variants : list of str or None
        The names asked for.

    Raises
    ------
    ScenarioError
        For names that are not in the scenario, each named with the known ones.
    """
    known = [v.name for v in scn.variants]
    unknown = [n for n in variants or [] if n not in known]
    if unknown:
        raise ScenarioError([f"--variant {n!r} is not in the scenario; expected one of "
                             f"{known}" for n in unknown], scn.source)
    return [n for n in known if not variants or n in variants]


def build_systems(scn: Scenario, base: Path, variants: list[str] | None = None
                  ) -> dict[str, System]:
    """Every variant's system (or the named ones'), built before anything runs: a typo in
    the last variant shows before the first has run. Every problem of every variant is in
    one :class:`ScenarioError`.
    Parameters
    ----------
    scn : Scenario
        The scenario.
    base : Path
        Folder that relative plant paths are resolved against.
    variants : list of str, optional
        Only these variants.


    Raises
    ------
    ScenarioError
        For unknown variant names, and every variant whose system cannot be built (its LMI
        infeasible, its plant FMU unreadable, a port missing), each named.
    """
    select_variants(scn, variants)
    try:
        plant = _plant(scn, base)
    except (OrftpcError, MasterError):
        plant = None  # each variant names it
    problems = port_problems(scn, plant) if plant is not None else []
    if problems:
        raise ScenarioError(problems, scn.source)
    systems, problems = {}, []
    for v in scn.variants:
        if variants and v.name not in variants:
            continue
        try:
            systems[v.name] = build_system(scn, v, base)
        except (OrftpcError, MasterError) as e:
            problems.append(f"variant {v.name!r}: {e}")
        check()  # an interrupt a solver swallowed during the design stops here
    if problems:
        raise ScenarioError(problems, scn.source)
    return systems


def run_scenario(scn: Scenario, out: Path | None, base: Path, progress=None,
                 variants: list[str] | None = None) -> ScenarioResult:
    """Run every variant (or the named ones) and write traces and ``metrics.json``.

    Every variant's system is built first (:func:`build_systems`). Each variant's trace is
    written incrementally to ``out/variants/<name>/trace.csv``; at the end ``out/trace.csv``
    holds all of them side by side (``<variant>.<component>.<var>``) and ``metrics.json``
    is written: it exists only for a run that finished. A failing or interrupted variant
    keeps its trace and stops the run with the master's error.

    Parameters
    ----------
    scn : Scenario
        The scenario.
    out : Path or None
        Output folder; ``None`` writes nothing.
    base : Path
        Folder that relative plant paths are resolved against.
    progress : bool, optional
        Progress bar (``None``: on a terminal).
    variants : list of str, optional
        Only these variants.
    """
    res = ScenarioResult()
    for name, system in build_systems(scn, base, variants).items():
        v = next(x for x in scn.variants if x.name == name)
        csv = None if out is None else out / "variants" / v.name / "trace.csv"
        result = run(system, Settings(stop_time=scn.stop_time, step=scn.Ts,
                                      algorithm=scn.algorithm, progress=progress),
                     out_csv=csv, parquet=True)
        res.traces[v.name] = result.trace
        m = compute_metrics(result.trace, metric_columns(scn),
                            scn.model_parameters.static_tire_load, scn.zmax)
        m.update(road_known=v.road_known, true_state=v.true_state, sensors=v.sensors,
                 controller=v.controller, algorithm=result.algorithm,
                 wall_time_s={k: round(t, 4) for k, t in result.wall_time.items()})
        if v.controller == "orftpc":
            ctrl = system.components["controller"]
            m.update(observer=v.settings.observer, mpc=v.settings.mpc,
                     **controller_metrics(ctrl.diagnostics, "mpc_solver" in ctrl.outputs,
                                          "output_slack" in ctrl.outputs))
            record = ctrl.controller.observer_record
            if record is not None:
                m.update(observer_gamma=record.gamma, observer_margin=record.margin)
        res.metrics[v.name] = m
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        wide = pd.concat([df.set_index("time").add_prefix(f"{n}.") for n, df in
                          res.traces.items()], axis=1)
        w = TraceWriter(list(wide.columns), out / "trace.csv")
        for row in wide.itertuples(index=True):  # the index is the time
            w.append(row[0], list(row[1:]))
        w.close()
        write_text(out / "metrics.json", json.dumps({"variants": res.metrics}, indent=2) + "\n")
    return res
