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
"""

from orftpc_cosim.app.metrics import compute_metrics, table2
from orftpc_cosim.app.runner import ScenarioResult, build_system, build_systems, run_scenario
from orftpc_cosim.app.scenario import Scenario, Variant, load_scenario, parse_scenario
from orftpc_cosim.blocks.controller import ORFTPCController, Passive, StateFeedbackLQR
from orftpc_cosim.blocks.faults import (
    FAULT_KINDS,
    Bias,
    Drift,
    Dropout,
    Fault,
    FaultBlock,
    Gain,
    Noise,
    Sinusoid,
    Stuck,
)
from orftpc_cosim.blocks.roads import ISO8608, Bump, PaperFormula, Road, RoadBlock, Sine
from orftpc_cosim.blocks.settings import ORFTPCSettings
from orftpc_cosim.control.lqr import lqr_gain
from orftpc_cosim.control.offline import OfflineRobustMPC, geometric_states
from orftpc_cosim.control.online import LMISolution, MPCSolution, RobustMPC
from orftpc_cosim.errors import (
    DimensionError,
    InfeasibleLMIError,
    OrftpcError,
    ScenarioError,
    SettingError,
)
from orftpc_cosim.estimation.base import Estimate, Observer
from orftpc_cosim.estimation.descriptor import DescriptorObserver
from orftpc_cosim.estimation.design import ObserverDesign, ObserverWeights, design_observer
from orftpc_cosim.estimation.dynamic_fault import DynamicFaultObserver
from orftpc_cosim.model.lpv import LPVModel, quarter_car_lpv, scheduled
from orftpc_cosim.model.quarter_car import QuarterCarParameters

__all__ = [
    "FAULT_KINDS", "ISO8608", "Bias", "Bump", "DescriptorObserver", "DimensionError", "Drift",
    "Dropout", "DynamicFaultObserver", "Estimate", "Fault", "FaultBlock", "Gain",
    "InfeasibleLMIError", "LMISolution", "LPVModel", "MPCSolution", "Noise", "ORFTPCController",
    "ORFTPCSettings", "Observer", "ObserverDesign", "ObserverWeights", "OfflineRobustMPC",
    "OrftpcError", "PaperFormula", "Passive", "QuarterCarParameters", "Road", "RoadBlock",
    "RobustMPC", "Scenario", "ScenarioError", "ScenarioResult", "SettingError", "Sine",
    "StateFeedbackLQR", "Stuck", "Sinusoid", "Variant", "build_system", "build_systems",
    "compute_metrics", "design_observer", "geometric_states", "load_scenario", "lqr_gain",
    "parse_scenario", "quarter_car_lpv", "run_scenario", "scheduled", "table2",
]
