"""Scenario files (TOML) and how a scenario becomes co-simulated systems, one per variant.

A scenario holds the control period, stop time, the plant (built-in or an FMU path, parameter
overrides, a port mapping), the sensors, the road, the faults and one or more variants (a
controller each), all run on the same road and faults. Unknown keys and wrong types are
rejected with their dotted name, every problem at once. See ``examples/paper.toml``.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

from orftpc_cosim.blocks.faults import FAULT_KINDS, Fault, fault_fields
from orftpc_cosim.blocks.roads import ISO8608, Bump, PaperFormula, Road, Sine
from orftpc_cosim.control.settings import ORFTPCSettings
from orftpc_cosim.errors import ScenarioError
from orftpc_cosim.model.quarter_car import STATE_NAMES, QuarterCarParameters

BUILTIN_PLANTS = ("QuarterCar", "LinearQuarterCar")
#: The most control samples a scenario runs.
MAX_SAMPLES = 10**7
#: Variant names become folder names.
VARIANT_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_-]*")
CONTROLLERS = ("passive", "lqr", "orftpc")
#: Ports the controller side expects of a plant; ``[plant.ports]`` maps them to its names.
PLANT_PORTS = ("u", "w", *STATE_NAMES, "body_acc", "tire_force")

_ROADS = {
    "bump": (Bump, {"amplitude": float, "length": float, "speed_kmh": float, "start": float}),
    "paper": (PaperFormula, {"amplitude": float}),
    "sine": (Sine, {"amplitude": float, "frequency": float}),
    "iso8608": (ISO8608, {"road_class": str, "speed_kmh": float, "seed": int,
                          "n_waves": int}),
}
_TYPES = {"float": float, "int": int, "str": str, "bool": bool, "float | None": float,
          "int | None": int}


def _check(table: dict, schema: dict[str, type], where: str, problems: list[str]) -> dict:
    """Keep known keys of the right type; record every unknown key and wrong type."""
    out = {}
    for key, value in table.items():
        if key not in schema:
            problems.append(f"unknown key {where}.{key}; expected one of {sorted(schema)}")
            continue
        kinds = schema[key] if isinstance(schema[key], tuple) else (schema[key],)
        number = isinstance(value, int | float) and not isinstance(value, bool)
        ok = any(number if k is float else isinstance(value, k)
                 and not (k is int and isinstance(value, bool)) for k in kinds)
        if not ok:
            names = " or ".join(k.__name__ for k in kinds)
            problems.append(f"key {where}.{key} has the wrong type; expected {names}, "
                            f"got {type(value).__name__} {value!r}")
            continue
        if number and not math.isfinite(value):
            problems.append(f"key {where}.{key} = {value!r} is invalid; expected a finite "
                            "number")
            continue
        out[key] = float(value) if kinds[0] is float and number else value
    return out


_SETTINGS_SCHEMA = {f.name: _TYPES.get(str(f.type), (float, list) if "float |" in str(f.type)
                                     else list) for f in fields(ORFTPCSettings)}


@dataclass
class Variant:
    """One run of the scenario: a controller and its settings.

    Parameters
    ----------
    name : str
        Its name (a folder name).
    controller : str
        ``passive``, ``lqr`` or ``orftpc``.
    settings : ORFTPCSettings
        Controller settings.
    sensors : list of str
        Measured states.
    """

    name: str
    controller: str
    settings: ORFTPCSettings
    sensors: list[str]

    @property
    def road_known(self) -> bool:
        """Whether the controller is given the road velocity."""
        return self.controller == "orftpc" and self.settings.preview

    @property
    def true_state(self) -> bool:
        """Whether the controller is given the true state (a reference, not realizable)."""
        return self.controller == "lqr" or (self.controller == "orftpc"
                                            and self.settings.observer == "true-state")


@dataclass
class Scenario:
    """A parsed scenario (see the module docstring).

    Parameters
    ----------
    Ts : float
        Control period and communication step [s].
    stop_time : float
        Run length [s].
    algorithm : str
        Master algorithm.
    plant : str
        Built-in plant name or FMU path.
    parameters : dict
        Plant FMU start values.
    ports : dict
        Controller-side port -> plant variable name.
    sensors : list of str
        Measured states.
    road : Road
        Road profile.
    faults : list of Fault
        Sensor faults.
    variants : list of Variant
        Runs on the same road and faults.
    zmax : float
        Stroke limit for the violation count [m].
    source : str
        Where it came from (for messages).
    model_parameters : QuarterCarParameters
        Parameters of the controller's model.
    description : str
        Free text.
    """

    Ts: float
    stop_time: float
    algorithm: str
    plant: str
    parameters: dict[str, float]
    ports: dict[str, str]
    sensors: list[str]
    road: Road
    faults: list[Fault]
    variants: list[Variant]
    zmax: float = 0.04
    source: str = "scenario"
    model_parameters: QuarterCarParameters = field(default_factory=QuarterCarParameters)
    description: str = ""

    def plant_path(self, base: Path) -> Path | str:
        """The plant FMU: a built-in name, or a path resolved against the scenario folder.

        Parameters
        ----------
        base : Path
            Folder of the scenario file.
        """
        if self.plant in BUILTIN_PLANTS:
            return self.plant
        p = Path(self.plant).expanduser()
        return p if p.is_absolute() else (base / p)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.
    Parameters
    ----------
    path : path-like
        The TOML file.


    Raises
    ------
    ScenarioError
        Missing file, TOML syntax error, unknown keys, wrong types or invalid values; every
        problem is listed.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"scenario file {str(path)!r} does not exist", str(path))
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as e:
        raise ScenarioError(f"not UTF-8 text ({e.reason} at byte {e.start})", str(path)) \
            from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"not valid TOML: {e}", str(path)) from None
    except RecursionError:
        raise ScenarioError("arrays or tables nested too deeply to read; expected a "
                            "scenario", str(path)) from None
    return parse_scenario(data, str(path))


def parse_scenario(data: dict, source: str = "scenario") -> Scenario:
    """Validate a scenario given as nested dicts (the parsed TOML).

    Parameters
    ----------
    data : dict
        The parsed TOML.
    source : str
        Names the source in messages.
    """
    p: list[str] = []
    top = _check(data, {"description": str, "simulation": dict, "plant": dict, "sensors": dict,
                        "road": dict, "faults": list, "controller": dict, "variants": list,
                        "metrics": dict}, "scenario", p)
    sim = _check(top.get("simulation", {}), {"Ts": float, "stop_time": float,
                                             "algorithm": str}, "simulation", p)
    Ts, stop = sim.get("Ts", 0.01), sim.get("stop_time", 4.0)
    if not Ts > 0:
        p.append(f"simulation.Ts = {Ts} is invalid; expected > 0")
    elif not stop > 0:
        p.append(f"simulation.stop_time = {stop} is invalid; expected > 0")
    elif not stop / Ts <= MAX_SAMPLES:
        p.append(f"simulation.stop_time = {stop} is {stop / Ts:.3g} samples of Ts = {Ts}; "
                 f"expected at most {MAX_SAMPLES:.0e}")
    elif abs(stop / Ts - round(stop / Ts)) > 1e-9 * stop / Ts:
        p.append(f"simulation.stop_time = {stop} is invalid; expected a multiple of "
                 f"Ts = {Ts}")
    if sim.get("algorithm", "jacobi") not in ("jacobi", "gauss-seidel"):
        p.append(f"simulation.algorithm = {sim['algorithm']!r} is unknown; expected 'jacobi' "
                 "or 'gauss-seidel'")
    plant = _check(top.get("plant", {}), {"fmu": str, "parameters": dict, "ports": dict},
                   "plant", p)
    params = _check(plant.get("parameters", {}),
                    {k: float for k in (*QuarterCarParameters.__dataclass_fields__,
                                        "max_substep")}, "plant.parameters", p)
    ports = _check(plant.get("ports", {}), dict.fromkeys(PLANT_PORTS, str), "plant.ports", p)
    ports = {k: ports.get(k, k) for k in PLANT_PORTS}
    for name in sorted({n for n in ports.values() if list(ports.values()).count(n) > 1}):
        shared = [k for k, n in ports.items() if n == name]
        p.append(f"plant.ports: {', '.join(shared)} all name the plant's variable {name!r}; "
                 "expected one variable per port")
    p += [f"plant.ports.{k} = {n!r} is empty; expected a variable name of the plant"
          for k, n in ports.items() if not n.strip()]
    for k, v in params.items():
        if not v > 0 and not (v == 0 and k in ("Ns", "cs", "cus")):
            p.append(f"plant.parameters.{k} = {v} is invalid; expected > 0"
                     + (" (or 0)" if k in ("Ns", "cs", "cus") else ""))
    sensors_t = _check(top.get("sensors", {}), {"outputs": list}, "sensors", p)
    sensors = sensors_t.get("outputs", ["x3", "x4"])
    p += _sensor_problems(sensors, "sensors.outputs")
    road = _road(top.get("road", {"kind": "bump"}), Ts, p)
    faults = []
    for i, f in enumerate(top.get("faults", [])):
        where = f"faults[{i}]"
        if not isinstance(f, dict):
            p.append(f"{where} must be a table")
            continue
        kind = f.get("kind")
        if kind is None:
            p.append(f"{where} has no 'kind'; expected one of {sorted(FAULT_KINDS)}")
            continue
        if not isinstance(kind, str) or kind not in FAULT_KINDS:
            p.append(f"{where}.kind {kind!r} is unknown; expected one of {sorted(FAULT_KINDS)}")
            continue
        schema = {k: _TYPES.get(t, float) for k, t in fault_fields(kind).items()}
        kw = _check({k: v for k, v in f.items() if k != "kind"}, schema, f"{where} ({kind})", p)
        fault = FAULT_KINDS[kind](**kw)
        p += [f"{where}: {m}" for m in fault.problems(len(sensors))]
        faults.append(fault)
    defaults = _check(top.get("controller", {}), _SETTINGS_SCHEMA, "controller", p)
    variants = []
    given = top.get("variants", [{"name": "passive", "controller": "passive"}])
    if not given:
        p.append("variants is empty; expected at least one [[variants]] table")
    for i, v in enumerate(given):
        where = f"variants[{i}]"
        if not isinstance(v, dict):
            p.append(f"{where} must be a table")
            continue
        kw = _check(v, {"name": str, "controller": str, "sensors": list, **_SETTINGS_SCHEMA},
                    where, p)
        name, ctrl = kw.pop("name", f"variant{i}"), kw.pop("controller", "orftpc")
        vs = kw.pop("sensors", sensors)
        p += _sensor_problems(vs, f"{where}.sensors")
        if ctrl not in CONTROLLERS:
            p.append(f"{where}.controller {ctrl!r} is unknown; expected one of {list(CONTROLLERS)}")
        if not VARIANT_NAME.fullmatch(name) or name in ("..", "."):
            p.append(f"{where}.name {name!r} is invalid; expected letters, digits and '_-' "
                     "(it names a folder)")
        elif name in (x.name for x in variants):
            p.append(f"{where}.name {name!r} is used twice; expected unique names")
        settings = ORFTPCSettings(**{**defaults, **kw})
        p += [f"{where}: {m}" for m in settings.problems()]
        if faults and vs != sensors:
            p += [f"{where}: fault on sensor {f.sensor} is out of range for sensors {vs}"
                  for f in faults if f.sensor > len(vs)]
        variants.append(Variant(name, ctrl, settings, list(vs)))
    zmax = _check(top.get("metrics", {}), {"zmax": float}, "metrics", p).get("zmax", 0.04)
    if not zmax > 0:
        p.append(f"metrics.zmax = {zmax} is invalid; expected > 0")
    try:
        model_params = QuarterCarParameters.from_overrides(
            {k: v for k, v in params.items() if k != "max_substep"})
    except ScenarioError as e:
        p += e.problems
        model_params = QuarterCarParameters()
    if p:
        raise ScenarioError(p, source)
    return Scenario(Ts=Ts, stop_time=stop, algorithm=sim.get("algorithm", "jacobi"),
                    plant=plant.get("fmu", "QuarterCar"), parameters=params, ports=ports,
                    sensors=list(sensors), road=road, faults=faults, variants=variants,
                    zmax=zmax, source=source, model_parameters=model_params,
                    description=top.get("description", ""))


def _sensor_problems(sensors: list, where: str) -> list[str]:
    bad = [s for s in sensors if s not in STATE_NAMES]
    if not sensors:
        return [f"{where} is empty; expected one or more of {list(STATE_NAMES)}"]
    if bad:
        return [f"{where} names {s!r}; expected one of {list(STATE_NAMES)}" for s in bad]
    twice = sorted({s for s in sensors if sensors.count(s) > 1})
    return [f"{where} names {s!r} twice; expected each sensor once" for s in twice]


def _road(table: dict, Ts: float, p: list[str]):
    kind = table.get("kind", "bump")
    if not isinstance(kind, str) or kind not in _ROADS:
        p.append(f"road.kind {kind!r} is unknown; expected one of {sorted(_ROADS)}")
        return None
    cls, schema = _ROADS[kind]
    kw = _check({k: v for k, v in table.items() if k != "kind"}, schema, "road", p)
    for key in ("speed_kmh", "length", "frequency", "n_waves"):
        if key in kw and not kw[key] > 0:
            p.append(f"road.{key} = {kw.pop(key)} is invalid; expected > 0")
    if "speed_kmh" in kw:
        kw["speed"] = kw.pop("speed_kmh") / 3.6
    try:
        return cls(Ts=Ts, **kw) if cls is PaperFormula else cls(**kw)
    except ValueError as e:
        p.append(f"road: {e}")
        return None
