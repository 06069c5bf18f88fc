"""A campaign axis in words, with its unit, from the base scenario it sweeps: the label of the
campaign's figures (``faults.0.amplitude`` is "fault 1 (sinusoid on x3) amplitude [m]")."""

from __future__ import annotations

from fmu_models.quarter_car_tables import PARAMETERS
from orftpc_cosim.model.quarter_car import STATE_UNITS

#: Scenario fields whose unit does not depend on the scenario: words, unit.
FIELDS = {
    "simulation": {"Ts": ("sample time Ts", "s"), "stop_time": ("stop time", "s")},
    "road": {"amplitude": ("bump height", "m"), "length": ("bump length", "m"),
             "speed_kmh": ("vehicle speed", "km/h"), "start": ("bump start", "s"),
             "road_class": ("ISO 8608 road class", ""), "seed": ("road seed", ""),
             "n_waves": ("road waves", ""), "frequency": ("road frequency", "Hz")},
    "controller": {"umax": ("actuator limit umax", "N"), "stroke_limit": ("stroke limit", "m"),
                   "Q": ("state weight Q", ""), "R": ("input weight R", ""),
                   "decay": ("observer decay rate", ""), "Ts": ("sample time", "s")},
}
#: A fault's fields: words, and the unit (``None``: the faulty sensor's unit).
FAULT_FIELDS = {"amplitude": ("amplitude", None), "value": ("value", None),
                "offset": ("offset", None), "std": ("noise std", None),
                "rate": ("drift rate", "/s"), "omega": ("angular frequency", "rad/s"),
                "phase": ("phase", "rad"), "factor": ("gain factor", ""),
                "start": ("start", "s"), "stop": ("stop", "s"), "period": ("period", "s"),
                "duration": ("duration", "s"), "sensor": ("sensor", "")}


def _with_unit(words: str, unit: str | None) -> str:
    return f"{words} [{unit}]" if unit else words


def axis_label(key: str, base: dict) -> str:
    """``key`` (a dotted scenario key) in words with its unit, from the scenario ``base``
    (parsed TOML); the key itself where nothing names it.

    Parameters
    ----------
    key : str
        The axis, e.g. ``"plant.parameters.ms"``.
    base : dict
        The campaign's base scenario.
    """
    parts = key.split(".")
    if parts[:2] == ["plant", "parameters"] and len(parts) == 3:
        table = {name: (words, unit) for name, _, unit, words in PARAMETERS}
        if parts[2] in table:
            words, unit = table[parts[2]]
            return _with_unit(f"{words} {parts[2]}", unit)
    if parts[0] == "faults" and len(parts) == 3 and parts[1].isdigit():
        faults = base.get("faults", [])
        i = int(parts[1])
        fault = faults[i] if i < len(faults) and isinstance(faults[i], dict) else {}
        sensors = base.get("sensors", {}).get("outputs", [])
        s = fault.get("sensor", 1)
        sensor = sensors[s - 1] if isinstance(s, int) and 0 < s <= len(sensors) else "?"
        words, unit = FAULT_FIELDS.get(parts[2], (parts[2].replace("_", " "), ""))
        unit = STATE_UNITS.get(sensor, "sensor units") if unit is None else unit
        return _with_unit(f"fault {i + 1} ({fault.get('kind', '?')} on {sensor}) {words}",
                          unit)
    if parts[0] == "variants" and len(parts) == 3:
        parts = ["controller", parts[2]]
    if len(parts) == 2 and parts[1] in FIELDS.get(parts[0], {}):
        return _with_unit(*FIELDS[parts[0]][parts[1]])
    return key
