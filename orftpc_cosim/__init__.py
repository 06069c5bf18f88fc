"""orftpc-cosim: FMU-based co-simulation of observer-based robust fault-tolerant predictive
control (ORFTPC) for LPV systems, on a nonlinear quarter-car suspension.

The package follows the loop, one subpackage per role:

- :mod:`orftpc_cosim.model`: the quarter car, its polytopic LPV model and scheduling;
- :mod:`orftpc_cosim.estimation`: the observers (one :class:`Observer` interface) and their
  LMI design;
- :mod:`orftpc_cosim.control`: the robust MPC LMIs, the online and offline MPC, LQR;
- :mod:`orftpc_cosim.blocks`: the co-simulation slaves: controller, sensor faults, road;
- :mod:`orftpc_cosim.app`: scenarios, the runner, metrics, figures and the CLI.

What a user imports is re-exported here (``__all__``).

Names are imported on first use: an exported FMU that loads a designed controller imports
only what that controller needs (numpy and scipy for the offline MPC; cvxpy for the online
one).
"""

from __future__ import annotations

import importlib

#: Public name -> the module that defines it (imported on first use, PEP 562).
_WHERE = {
    "Bias": "orftpc_cosim.blocks.faults",
    "Bump": "orftpc_cosim.blocks.roads",
    "DescriptorObserver": "orftpc_cosim.estimation.descriptor",
    "DimensionError": "orftpc_cosim.errors",
    "Drift": "orftpc_cosim.blocks.faults",
    "Dropout": "orftpc_cosim.blocks.faults",
    "DynamicFaultObserver": "orftpc_cosim.estimation.dynamic_fault",
    "Estimate": "orftpc_cosim.estimation.base",
    "FAULT_KINDS": "orftpc_cosim.blocks.faults",
    "Fault": "orftpc_cosim.blocks.faults",
    "FaultBlock": "orftpc_cosim.blocks.faults",
    "Gain": "orftpc_cosim.blocks.faults",
    "ISO8608": "orftpc_cosim.blocks.roads",
    "InfeasibleLMIError": "orftpc_cosim.errors",
    "LMISolution": "orftpc_cosim.control.online",
    "LPVModel": "orftpc_cosim.model.lpv",
    "MPCSolution": "orftpc_cosim.control.online",
    "Noise": "orftpc_cosim.blocks.faults",
    "ORFTPCController": "orftpc_cosim.blocks.controller",
    "ORFTPCSettings": "orftpc_cosim.control.settings",
    "Observer": "orftpc_cosim.estimation.base",
    "ObserverDesign": "orftpc_cosim.estimation.design",
    "ObserverWeights": "orftpc_cosim.estimation.design",
    "OfflineRobustMPC": "orftpc_cosim.control.offline",
    "OrftpcError": "orftpc_cosim.errors",
    "PaperFormula": "orftpc_cosim.blocks.roads",
    "Passive": "orftpc_cosim.blocks.controller",
    "QuarterCarParameters": "orftpc_cosim.model.quarter_car",
    "Road": "orftpc_cosim.blocks.roads",
    "RoadBlock": "orftpc_cosim.blocks.roads",
    "RobustMPC": "orftpc_cosim.control.online",
    "Scenario": "orftpc_cosim.app.scenario",
    "ScenarioError": "orftpc_cosim.errors",
    "ScenarioResult": "orftpc_cosim.app.runner",
    "SettingError": "orftpc_cosim.errors",
    "Sine": "orftpc_cosim.blocks.roads",
    "Sinusoid": "orftpc_cosim.blocks.faults",
    "StateFeedbackLQR": "orftpc_cosim.blocks.controller",
    "Stuck": "orftpc_cosim.blocks.faults",
    "Variant": "orftpc_cosim.app.scenario",
    "build_system": "orftpc_cosim.app.runner",
    "build_systems": "orftpc_cosim.app.runner",
    "compute_metrics": "orftpc_cosim.app.metrics",
    "design_observer": "orftpc_cosim.estimation.design",
    "geometric_states": "orftpc_cosim.control.offline",
    "load_scenario": "orftpc_cosim.app.scenario",
    "lqr_gain": "orftpc_cosim.control.lqr",
    "parse_scenario": "orftpc_cosim.app.scenario",
    "quarter_car_lpv": "orftpc_cosim.model.lpv",
    "run_scenario": "orftpc_cosim.app.runner",
    "scheduled": "orftpc_cosim.model.lpv",
    "table2": "orftpc_cosim.app.metrics",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))
