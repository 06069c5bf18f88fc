"""orftpc-cosim: FMU-based co-simulation of observer-based robust fault-tolerant predictive
control (ORFTPC) for LPV systems, on a nonlinear quarter-car suspension.

The package follows the loop, one subpackage per role:

- :mod:`orftpc_cosim.model`: the quarter car, its polytopic LPV model and scheduling;
- :mod:`orftpc_cosim.estimation`: the observers (one :class:`Observer` interface) and their
  LMI design;
- :mod:`orftpc_cosim.control`: the designed controller over arrays (``design_controller``,
  ``ORFTPC.step``) and its settings; the robust MPC (its problem data, LMIs, cvxpy program,
  solvers), the online and offline MPC, LQR;
- :mod:`orftpc_cosim.blocks`: the co-simulation slaves: controller, sensor faults, road;
- :mod:`orftpc_cosim.app`: scenarios, the runner, metrics, figures, the CLI, and the export
  of a variant as FMUs with the runtime of its block FMUs.

What a user imports is re-exported here (``__all__``).

Names are imported on first use: an exported FMU that loads a designed controller imports
only what that controller needs (numpy and scipy for the offline MPC; cvxpy for the online
one).
"""

from __future__ import annotations

from master.lazy import lazy_exports

#: Public name -> the module that defines it (imported on first use, PEP 562).
_WHERE = {
    "Diagnostics": "orftpc_cosim.control.orftpc",
    "InfeasibleLMIError": "orftpc_cosim.errors",
    "LPVModel": "orftpc_cosim.model.lpv",
    "MPCSolution": "orftpc_cosim.control.solution",
    "ORFTPC": "orftpc_cosim.control.orftpc",
    "ORFTPCSettings": "orftpc_cosim.control.settings",
    "OfflineRobustMPC": "orftpc_cosim.control.offline",
    "OrftpcError": "orftpc_cosim.errors",
    "QuarterCarParameters": "orftpc_cosim.model.quarter_car",
    "RobustMPC": "orftpc_cosim.control.online",
    "ScenarioError": "orftpc_cosim.errors",
    "ScenarioResult": "orftpc_cosim.app.runner",
    "design_controller": "orftpc_cosim.control.orftpc",
    "design_observer": "orftpc_cosim.estimation.design",
    "load_scenario": "orftpc_cosim.app.scenario",
    "quarter_car_lpv": "orftpc_cosim.model.lpv",
    "run_scenario": "orftpc_cosim.app.runner",
}

__all__ = sorted(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
