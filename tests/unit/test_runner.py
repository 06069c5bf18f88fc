"""The scenario runner's checks of a plant against the controller side's ports."""

from pathlib import Path
from types import SimpleNamespace

from master.component import Port
from orftpc_cosim.app.runner import port_problems
from orftpc_cosim.app.scenario import PLANT_PORTS, parse_scenario


def plant(inputs: dict, outputs: dict, parameters=(), locals_=()):
    """A stand-in for a loaded plant FMU: its variable tables by causality."""
    table = lambda d: {n: Port(n, type=t) for n, t in d.items()}  # noqa: E731
    return SimpleNamespace(inputs=table(inputs), outputs=table(outputs),
                           parameters=table(dict.fromkeys(parameters, "real")),
                           locals=table(dict.fromkeys(locals_, "real")),
                           path=Path("plant.fmu"))


SCENARIO = {"simulation": {"Ts": 0.01, "stop_time": 0.1}, "road": {"kind": "bump"},
            "variants": [{"name": "passive", "controller": "passive"}]}


def test_a_plant_with_every_port_in_its_role_has_no_problem():
    reads = {p: "real" for p in PLANT_PORTS if p not in ("u", "w")}
    assert port_problems(parse_scenario(SCENARIO), plant({"u": "real", "w": "real"},
                                                         reads)) == []


def test_each_port_in_the_wrong_role_or_type_is_named_once():
    """Each mismatch is one problem naming the port, the variable, what it is and what was
    expected, with the plant's variables of the right role."""
    scn = parse_scenario({**SCENARIO, "plant": {"ports": {"u": "gear", "x1": "u", "w": "k",
                                                          "x2": "T", "x3": "nope"}}})
    reads = {"x4": "real", "body_acc": "real", "tire_force": "real", "x1": "real"}
    p = plant({"gear": "integer", "u": "real", "w": "real"}, reads, parameters=["k"],
              locals_=["T"])
    got = port_problems(scn, p)
    expected_in = "(the plant's: u, w)"
    assert got == [
        f"plant.ports.u = 'gear' is an integer input of the plant plant.fmu; expected a real "
        f"input {expected_in}",
        f"plant.ports.w = 'k' is a parameter of the plant plant.fmu; expected a real input "
        f"{expected_in}",
        "plant.ports.x1 = 'u' is an input of the plant plant.fmu; expected a real output "
        "(the plant's: x4, body_acc, tire_force, x1)",
        "plant.ports.x2 = 'T' is a local variable of the plant plant.fmu; expected a real "
        "output (the plant's: x4, body_acc, tire_force, x1)",
        "plant.ports.x3 = 'nope' is not a variable of the plant plant.fmu; expected a real "
        "output (the plant's: x4, body_acc, tire_force, x1)"]
