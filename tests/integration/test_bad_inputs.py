"""A table of bad inputs across system files, scenario files and command-line arguments: each
must exit non-zero with a message that names the key, and never a traceback."""

import shutil
from pathlib import Path

import pytest
from cfmu import build_c_fmu, compiler

from master import PythonSlave
from master.cli import main as cosim
from orftpc_cosim.app.cli import main as orftpc

BAD_NUMBERS = ['"10"', "nan", "inf", "-inf", "true", "[1.0]"]

# ----- system files (cosim run) -------------------------------------------------------------
SYSTEM_BASE = """
[experiment]
stop_time = 1.0
step = 0.1
[components.p]
fmu = "p.fmu"
[components.src]
python = "test_bad_inputs:Source"
[[connections]]
from = "src.y"
to = "p.u"
"""


def system_cases():
    cases = []
    for key in ("stop_time", "step", "start_time"):
        for bad in BAD_NUMBERS:
            cases.append((SYSTEM_BASE.replace("[experiment]", f"[experiment]\n{key} = {bad}")
                          .replace(f"{key} = 1.0\n", "").replace(f"{key} = 0.1\n", ""), key))
    exp = lambda extra: SYSTEM_BASE.replace("[experiment]", f"[experiment]\n{extra}")  # noqa
    cases += [
        (SYSTEM_BASE.replace("stop_time = 1.0", "stop_time = 1e308"), "step"),
        (SYSTEM_BASE.replace("step = 0.1", "step = 1e-320"), "step"),
        (SYSTEM_BASE.replace("step = 0.1", "step = 10.0"), "larger than the span"),
        (SYSTEM_BASE.replace("step = 0.1", "step = 0.3"), "whole number"),
        (SYSTEM_BASE.replace("step = 0.1", "step = 0"), "step"),
        (exp('algorithm = "newton"'), "algorithm"),
        (exp("algorithm = 5"), "algorithm"),
        (exp("order = 5"), "order"),
        (exp('order = ["p"]'), "order"),
        (exp("order = [1, 2]"), "order"),
        (exp("record = [5]"), "record"),
        (exp('record = "p.x"'), "record"),
        (exp('record = ["p.x", "p.x"]'), "twice"),
        (exp('record = ["p.nope"]'), "p.nope"),
        (exp('record = ["nope.x"]'), "nope.x"),
        (exp("bogus = 1"), "bogus"),
        ("components = 5\n", "components"),
        ("[experiment]\nstop_time = 1.0\n", "no components"),
        ("experiment = 3\n[components.src]\npython = \"test_bad_inputs:Source\"\n",
         "experiment"),
        (SYSTEM_BASE + "[components.q]\n", "exactly one of fmu, python, csv"),
        (SYSTEM_BASE + "[components.q]\nfmu = 5\n", "fmu"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"\"\n", "fmu"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"missing.fmu\"\n", "missing.fmu"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\ncsv = \"x.csv\"\n", "exactly one"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\nparameters = 5\n", "parameters"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\nparameters = { k = \"abc\" }\n",
         "'k' expects a number"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\nparameters = { k = true }\n", "'k'"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\nparameters = { k = nan }\n",
         "'k' expects a number, not NaN"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\nparameters = { s_in = \"a\\u0000b\" }\n",
         "'s_in' expects a string without NUL"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\nparameters = { n_in = 1.5 }\n",
         "'n_in' expects an integer"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\nparameters = { n_in = 3000000000 }\n",
         "'n_in' expects an integer in"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\nparameters = { b_in = 1 }\n", "b_in"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\nparameters = { s_in = 1 }\n", "s_in"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\nparameters = { mode_in = \"x\" }\n",
         "mode_in"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\nparameters = { nope = 1 }\n", "nope"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\nparameters = { k = 1, k_alias = 2 }\n",
         "aliases"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\nparameters = { k = -1.0 }\n",
         "k = -1 is invalid"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\nsolver = \"cvode\"\n", "solver"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\ninterface = \"me\"\n", "interface"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\ninterface = \"model-exchange\"\n"
                       "solver = \"rk4\"\n", "solver"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\ninterface = \"model-exchange\"\n"
                       "rtol = 2.0\n", "rtol"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\ninterface = \"model-exchange\"\n"
                       "max_step = -1.0\n", "max_step"),
        (SYSTEM_BASE + "[components.q]\npython = \"x\"\nsolver = \"cvode\"\n", "FMUs only"),
        (SYSTEM_BASE + "[components.q]\nfmu = \"p.fmu\"\nwhat = 1\n", "what"),
        (SYSTEM_BASE + "[components.q]\npython = \"os:system\"\n", "Component subclass"),
        (SYSTEM_BASE + "[components.q]\npython = \"os\"\n", "module:Class"),
        (SYSTEM_BASE + "[components.q]\npython = \"nosuchmodule:X\"\n", "nosuchmodule"),
        (SYSTEM_BASE + "[components.q]\npython = \"test_bad_inputs:Nope\"\n", "Nope"),
        (SYSTEM_BASE + "[components.q]\npython = \"test_bad_inputs:Source\"\n"
                       "parameters = { gain = 2 }\n", "could not be constructed"),
        (SYSTEM_BASE + "[components.q]\npython = \"test_bad_inputs:Broken\"\n",
         "could not be constructed: RuntimeError"),
        (SYSTEM_BASE + "[components.\"a/b\"]\npython = \"test_bad_inputs:Source\"\n", "a/b"),
        (SYSTEM_BASE + "[components.\"..\"]\npython = \"test_bad_inputs:Source\"\n", "'..'"),
        (SYSTEM_BASE + "[components.\"a.b\"]\npython = \"test_bad_inputs:Source\"\n", "a.b"),
        (SYSTEM_BASE + "[components.q]\ncsv = \"missing.csv\"\n", "missing.csv"),
        (SYSTEM_BASE + "[components.q]\ncsv = \"in.csv\"\nparameters = { a = 1 }\n",
         "no parameters"),
        (SYSTEM_BASE + "connections = 5\n", "connections"),
        (SYSTEM_BASE + "[[connections]]\nfrom = \"src.y\"\n", "connections[1]"),
        (SYSTEM_BASE + "[[connections]]\nfrom = 5\nto = \"p.u\"\n", "connections[1]"),
        (SYSTEM_BASE + "[[connections]]\nfrom = \"src.y\"\nto = []\n", "connections[1]"),
        (SYSTEM_BASE + "[[connections]]\nfrom = \"src.y\"\nto = \"p.u\"\nx = 1\n",
         "connections[1]"),
        (SYSTEM_BASE + "[[connections]]\nfrom = \"srcy\"\nto = \"p.u\"\n", "malformed"),
        (SYSTEM_BASE + "[[connections]]\nfrom = \"src.y\"\nto = \"p.u\"\n", "fed twice"),
        (SYSTEM_BASE + "[[connections]]\nfrom = \"src.y\"\nto = \"p.u_alias\"\n", "aliases"),
        (SYSTEM_BASE + "[[connections]]\nfrom = \"src.y\"\nto = \"nope.u\"\n", "nope"),
        (SYSTEM_BASE + "[[connections]]\nfrom = \"src.y\"\nto = \"p.nope\"\n", "nope"),
        (SYSTEM_BASE + "[[connections]]\nfrom = \"src.y\"\nto = \"p.x\"\n", "'x'"),
        (SYSTEM_BASE + "[[connections]]\nfrom = \"p.s_out\"\nto = \"p.b_in\"\n",
         "type string to an input of type boolean"),
        (SYSTEM_BASE + "[[connections]]\nfrom = \"p.x\"\nto = \"p.n_in\"\n",
         "type real to an input of type integer"),
        (SYSTEM_BASE + "[[connections]]\nfrom = \"p.h\"\nto = \"src.y\"\n", "src"),
        (SYSTEM_BASE + "[components.e]\npython = \"test_bad_inputs:Echo\"\n"
                       "[[connections]]\nfrom = \"e.y\"\nto = \"e.u\"\n", "algebraic loop"),
        (SYSTEM_BASE + "nonsense = 1\n", "nonsense"),
        ("[experiment\n", "not valid TOML"),
    ]
    return cases


CSV_CASES = [
    ('"time","u"\n1,1\n0,2\n', "goes backwards"),
    ('"time","u"\nnan,1\n', "time"),
    ('"time","u"\n0,a\n', "'u'"),
    ('"t","u"\n0,1\n', "time"),
    ('"time","u"\n0,1,2\n', "row 2"),
    ('"time","u"\n', "no rows"),
    ('"time","n_in"\n0,1.5\n', "'n_in'"),
    ('"time","b_in"\n0,2\n', "'b_in'"),
    ('"time","u","u"\n0,1,2\n', "column(s) ['u'] appear twice"),
    ('"time","u"\n0,1_000\n', "'u'"),
    ('"time","u"\n0,nan\n', "'u'"),
    ('"time","n_in"\n0,1_0\n', "'n_in'"),
]


def test_an_input_csv_with_a_byte_order_mark_is_read(tmp_path, fmu):
    """Excel writes UTF-8 with a BOM: the 'time' column is found."""
    shutil.copy(fmu, tmp_path / "p.fmu")
    (tmp_path / "in.csv").write_bytes(b'\xef\xbb\xbf"time","u"\n0,1.5\n1,2.5\n')
    (tmp_path / "s.toml").write_text('[experiment]\nstop_time = 1.0\nstep = 0.5\n'
                                     '[components.i]\ncsv = "in.csv"\n'
                                     '[components.p]\nfmu = "p.fmu"\n'
                                     '[[connections]]\nfrom = "i.u"\nto = "p.u"\n')
    assert cosim(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")]) == 0
    assert "i.u" in (tmp_path / "out" / "trace.csv").read_text().splitlines()[0]


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    if compiler() is None:
        pytest.skip("no C compiler on this machine")
    return build_c_fmu("probe2", tmp_path_factory.mktemp("bad"), ("CoSimulation",
                                                                   "ModelExchange"))


def check(rc: int, err: str, key: str) -> None:
    assert rc != 0, "accepted"
    assert "Traceback" not in err, err
    assert key in err, f"{key!r} not named in: {err}"


@pytest.mark.parametrize("text, key", system_cases())
def test_bad_system_file(tmp_path, fmu, capsys, monkeypatch, text, key):
    monkeypatch.syspath_prepend(str(Path(__file__).parent))
    shutil.copy(fmu, tmp_path / "p.fmu")
    (tmp_path / "in.csv").write_text('"time","a"\n0,1\n')
    (tmp_path / "s.toml").write_text(text)
    rc = cosim(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")])
    check(rc, capsys.readouterr().err, key)


@pytest.mark.parametrize("csv, key", CSV_CASES)
def test_bad_input_csv(tmp_path, fmu, capsys, csv, key):
    shutil.copy(fmu, tmp_path / "p.fmu")
    column = csv.split("\n")[0].split(",")[1].strip('"')
    (tmp_path / "in.csv").write_text(csv)
    (tmp_path / "s.toml").write_text(f'[experiment]\nstop_time = 1.0\nstep = 0.5\n'
                                     f'[components.i]\ncsv = "in.csv"\n'
                                     f'[components.p]\nfmu = "p.fmu"\n'
                                     f'[[connections]]\nfrom = "i.{column}"\n'
                                     f'to = "p.{column if column in ("n_in", "b_in") else "u"}"\n')
    rc = cosim(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")])
    check(rc, capsys.readouterr().err, key)


# ----- scenario files (orftpc-cosim run) ----------------------------------------------------
SCENARIO = """
[simulation]
Ts = 0.01
stop_time = 0.1
[road]
kind = "bump"
[[variants]]
name = "passive"
controller = "passive"
"""


def scenario_cases():
    cases = []
    for section, keys in (("simulation", ("Ts", "stop_time")),
                          ("controller", ("Q", "R", "umax", "beta", "road_weight",
                                          "noise_weight", "decay", "offline_ratio",
                                          "fault_error_weight")),
                          ("metrics", ("zmax",)),
                          ("road", ("amplitude", "length", "speed_kmh", "start")),
                          ("plant.parameters", ("ms", "ks", "max_substep"))):
        for key in keys:
            for bad in ('"10"', "nan", "inf", "-1.0", "true"):
                text = SCENARIO.replace("Ts = 0.01\n", "").replace("stop_time = 0.1\n", "") \
                    if section == "simulation" else SCENARIO
                if section == "simulation":
                    other = {"Ts": "stop_time = 0.1", "stop_time": "Ts = 0.01"}[key]
                    text = text.replace("[simulation]", f"[simulation]\n{other}\n{key} = {bad}")
                elif section == "road":
                    if bad == "-1.0" and key in ("amplitude", "start"):
                        continue  # a dip, a bump before t = 0: both fine
                    text = text.replace('kind = "bump"', f'kind = "bump"\n{key} = {bad}')
                else:
                    text = f"[{section}]\n{key} = {bad}\n" + text
                cases.append((text, key))
    variant = lambda extra: SCENARIO + "[[variants]]\nname = \"v\"\n" + extra  # noqa: E731
    cases += [
        (SCENARIO.replace("stop_time = 0.1", "stop_time = 1e308"), "stop_time"),
        (SCENARIO.replace("Ts = 0.01", "Ts = 1e-320"), "stop_time"),
        (SCENARIO.replace("stop_time = 0.1", "stop_time = 0.015"), "stop_time"),
        (SCENARIO.replace("[simulation]", "[simulation]\nalgorithm = \"x\""), "algorithm"),
        (SCENARIO.replace("[simulation]", "[simulation]\nwhat = 1"), "what"),
        (SCENARIO.replace('kind = "bump"', 'kind = ["a"]'), "road.kind"),
        (SCENARIO.replace('kind = "bump"', 'kind = "gravel"'), "road.kind"),
        (SCENARIO.replace('kind = "bump"', 'kind = "iso8608"\nroad_class = "Z"'), "road"),
        (SCENARIO.replace('kind = "bump"', 'kind = "iso8608"\nseed = 1.5'), "seed"),
        (SCENARIO + '[[faults]]\nkind = "noise"\nstd = 0.1\nseed = -1\n',
         "seed -1 is negative"),
        (SCENARIO + '[plant]\nports = { x3 = "x4" }\n',
         "x3, x4 all name the plant's variable 'x4'"),
        (SCENARIO + '[plant]\nports = { u = "" }\n', "plant.ports.u = '' is empty"),
        # the roles: u and w are written to the plant, the rest read from it
        (SCENARIO + '[plant]\nports = { u = "ks" }\n',
         "s.toml: plant.ports.u = 'ks' is a parameter of the plant QuarterCar.fmu; expected a real "
         "input (the plant's: u, w)"),
        (SCENARIO + '[plant]\nports = { x1 = "u", u = "w", w = "x1" }\n',
         "s.toml: 2 problems:\n  - plant.ports.w = 'x1' is an output of the plant "
         "QuarterCar.fmu; expected a real input (the plant's: u, w)\n  - plant.ports.x1 = 'u' "
         "is an input"),
        (SCENARIO + '[plant]\nports = { tire_force = "nope" }\n',
         "plant.ports.tire_force = 'nope' is not a variable of the plant QuarterCar.fmu; "
         "expected a real output (the plant's: x1, x2, x3, x4, body_acc, tire_force)"),
        (SCENARIO.replace('kind = "bump"', 'kind = "sine"\nfrequency = "x"'), "frequency"),
        ("variants = []\n", "variants is empty"),
        ("variants = [5]\n", "variants[0]"),
        ("variants = 5\n", "variants"),
        (SCENARIO + "[[variants]]\nname = \"passive\"\ncontroller = \"passive\"\n",
         "used twice"),
        (variant('controller = "pid"'), "controller 'pid'"),
        (SCENARIO.replace('name = "passive"', 'name = "/abs/path"'), "/abs/path"),
        (SCENARIO.replace('name = "passive"', 'name = "../up"'), "../up"),
        (SCENARIO.replace('name = "passive"', 'name = "a.b"'), "a.b"),
        (SCENARIO.replace('name = "passive"', 'name = ""'), "name"),
        (SCENARIO.replace('name = "passive"', "name = 5"), "name"),
        (variant('observer = "kalman"'), "observer"),
        (variant('lyapunov = "quadratic"'), "lyapunov"),
        (variant('mpc = "fast"'), "mpc"),
        (variant('solver = "gurobi"'), "solver 'gurobi' is unknown"),
        (variant('solver = 3'), "solver"),
        (variant("disturbance_weight = -1.0"), "disturbance_weight"),
        (variant("state_scale = [0.0, 0.0, 0.0, 0.0]"), "state_scale"),
        (variant("state_scale = [1.0]"), "state_scale"),
        (variant('state_scale = ["a", 1, 1, 1]'), "state_scale"),
        (variant('mpc = "offline"'), "offline_state"),
        (variant('mpc = "offline"\noffline_state = [nan, nan, nan, nan]'), "offline_state"),
        (variant('mpc = "offline"\noffline_state = [0.0, 0.0, 0.0, 0.0]'), "offline_state"),
        (variant('mpc = "offline"\noffline_state = [1.0, 1.0, 1.0, 1.0]\noffline_levels = 0'),
         "offline_levels"),
        (variant('mpc = "offline"\noffline_state = [1.0, 1.0, 1.0, 1.0]\n'
                 'offline_levels = 1.5'), "offline_levels"),
        (variant("fault_increment = []"), "fault_increment"),
        (variant("fault_increment = [1.0, -1.0]"), "fault_increment"),
        (variant("fault_increment = [1.0, 1.0, 1.0]"), "fault_increment"),
        (variant("Q = 1e308"), "Q"),
        (variant("stroke_limit = -0.04"), "stroke_limit"),
        (variant("stroke_limit = \"4cm\""), "stroke_limit"),
        (variant('output_form = "loose"'), "output_form"),
        (variant("slack_weight = 0.0"), "slack_weight"),
        (variant("acc_weight = -1.0"), "acc_weight"),
        (variant("acc_weight = nan"), "acc_weight"),
        (variant('mpc = "preview"\noffline_state = [1.0, 1.0, 1.0, 1.0]'),
         "preview = False with mpc = 'preview'; expected true"),
        (variant('mpc = "preview"\npreview = true'), "offline_state"),
        (variant('mpc = "preview"\npreview = true\noffline_state = [1.0, 1.0, 1.0, 1.0]\n'
                 'preview_horizon = 0'), "preview_horizon = 0 is invalid; expected an integer"),
        (variant('mpc = "preview"\npreview = true\noffline_state = [1.0, 1.0, 1.0, 1.0]\n'
                 'preview_horizon = 2.5'), "preview_horizon"),
        (variant('mpc = "preview"\npreview = true\noffline_state = [1.0, 1.0, 1.0, 1.0]\n'
                 'output_form = "hard"'), "output_form = 'hard' with mpc = 'preview'"),
        (variant('mpc = "preview"\npreview = true\noffline_state = [1.0, 1.0, 1.0, 1.0]\n'
                 'disturbance_weight = 1.0'), "disturbance_weight is set with mpc = 'preview'"),
        (variant("acc_weight = 1e13"), "acc_weight"),
        (variant("output_constraints = 5"), "output_constraints"),
        (variant('output_constraints = [{ state = "x9", limit = 0.1 }]'), "x9"),
        (variant("output_constraints = [{ row = [1.0], limit = 0.1 }]"), "row"),
        (variant('output_constraints = [{ state = "x1" }]'), "output_constraints[0]"),
        (variant('sensors = ["x9"]'), "x9"),
        (variant("sensors = []"), "sensors"),
        (variant('sensors = ["x3", "x3"]'), "twice"),
        (variant("preview = 1"), "preview"),
        (variant("what = 1"), "what"),
        ("[sensors]\noutputs = [\"x3\", \"x3\"]\n" + SCENARIO, "twice"),
        ("[sensors]\noutputs = []\n" + SCENARIO, "sensors.outputs"),
        ("[sensors]\noutputs = \"x3\"\n" + SCENARIO, "sensors.outputs"),
        ("[plant]\nfmu = \"missing.fmu\"\n" + SCENARIO, "missing.fmu"),
        ("[plant]\nfmu = 5\n" + SCENARIO, "plant.fmu"),
        ("[plant]\nports = { u = 5 }\n" + SCENARIO, "plant.ports.u"),
        ("[plant]\nports = { nope = \"u\" }\n" + SCENARIO, "nope"),
        ("[plant]\nports = { u = \"F_act\" }\n" + SCENARIO, "F_act"),
        ("[plant.parameters]\nbogus = 1.0\n" + SCENARIO, "bogus"),
        ("[[faults]]\nsensor = 1\n" + SCENARIO, "kind"),
        ("[[faults]]\nkind = \"melt\"\n" + SCENARIO, "melt"),
        ("[[faults]]\nkind = \"bias\"\n" + SCENARIO, "value"),
        ("[[faults]]\nkind = \"bias\"\nvalue = 1.0\nsensor = 9\n" + SCENARIO, "sensor 9"),
        ("[[faults]]\nkind = \"bias\"\nvalue = 1.0\nstart = 2.0\nstop = 1.0\n" + SCENARIO,
         "window"),
        ("[[faults]]\nkind = \"noise\"\nstd = -1.0\n" + SCENARIO, "std"),
        ("[[faults]]\nkind = \"dropout\"\nperiod = 0.0\n" + SCENARIO, "dropout"),
        ("[[faults]]\nkind = \"bias\"\nvalue = \"x\"\n" + SCENARIO, "value"),
        ("[[faults]]\nkind = \"bias\"\nvalue = 1.0\nrate = 1.0\n" + SCENARIO,
         "unknown key faults[0] (bias).rate"),
        ("[[faults]]\nkind = \"noise\"\nstd = 0.1\nfactor = 2.0\n" + SCENARIO, "factor"),
        ("[[faults]]\nkind = 5\n" + SCENARIO, "faults[0].kind"),
        ("faults = 5\n" + SCENARIO, "faults"),
        ("faults = [5]\n" + SCENARIO, "faults[0]"),
        ("description = 5\n" + SCENARIO, "description"),
        ("wat = 1\n" + SCENARIO, "wat"),
        ("[simulation\n", "not valid TOML"),
    ]
    return cases


@pytest.mark.parametrize("text, key", scenario_cases())
def test_bad_scenario_file(tmp_path, capsys, text, key):
    (tmp_path / "s.toml").write_text(text)
    rc = orftpc(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "--quiet",
                 "--no-figures"])
    check(rc, capsys.readouterr().err, key)


def test_deeply_nested_files_are_one_line_in_every_command(tmp_path, capsys):
    """A 5000-deep array (tomllib recurses) is refused by name, not as a RecursionError."""
    (tmp_path / "s.toml").write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    for main, args in ((orftpc, ["run"]), (cosim, ["run"]), (orftpc, ["campaign"])):
        rc = main([*args, str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err
        check(rc, err, "nested too deeply")
        assert "RecursionError" not in err and len(err.strip().splitlines()) == 1


def test_non_utf8_files(tmp_path, capsys):
    (tmp_path / "s.toml").write_bytes(b"[simulation]\nTs = 0.01 # \xff\xfe\n")
    check(orftpc(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")]),
          capsys.readouterr().err, "not UTF-8")
    check(cosim(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")]),
          capsys.readouterr().err, "not UTF-8")


# ----- command-line arguments ---------------------------------------------------------------
def cli_cases(tmp):
    ok_scn, ok_sys = tmp / "ok.toml", tmp / "sys.toml"
    (tmp / "file").write_text("x")
    ro = tmp / "file"  # a folder below a file cannot be made, not even by root
    return [
        (orftpc, ["run", str(ok_scn), "--out", str(tmp / "o"), "--variant", "nope"], "nope"),
        (orftpc, ["run", str(ok_scn), "--out", str(tmp / "file")], "existing file"),
        (orftpc, ["run", str(ok_scn), "--out", ""], "--out is empty"),
        (orftpc, ["run", str(ok_scn), "--out", str(ro / "sub")], "cannot be written"),
        (orftpc, ["run", str(tmp / "missing.toml"), "--out", str(tmp / "o")], "missing.toml"),
        (orftpc, ["table", str(tmp / "missing.json")], "missing.json"),
        (orftpc, ["table", str(tmp / "file")], "is not a metrics.json"),
        (cosim, ["run", str(ok_sys), "--out", str(tmp / "file")], "existing file"),
        (cosim, ["run", str(ok_sys), "--out", ""], "--out is empty"),
        (cosim, ["run", str(ok_sys), "--out", str(ro / "sub")], "cannot be written"),
        (cosim, ["run", str(ok_sys), "--out", str(tmp / "o2"), "--step", "0.3"], "step"),
        (cosim, ["run", str(ok_sys), "--out", str(tmp / "o3"), "--stop-time", "inf"],
         "stop_time"),
        (cosim, ["run", str(tmp / "missing.toml"), "--out", str(tmp / "o")], "missing.toml"),
        (cosim, ["run", str(tmp / "missing.ssp"), "--out", str(tmp / "o")], "missing.ssp"),
        (cosim, ["compare", str(tmp / "missing.csv"), str(ok_sys)], "missing.csv"),
        (cosim, ["compare", str(ok_sys), str(ok_sys), "--map", "nonsense"], "--map"),
        (cosim, ["convert", str(tmp / "missing.csv"), "--to", "mat"], "missing.csv"),
    ]


def test_bad_command_line_arguments(tmp_path, capsys, monkeypatch):
    monkeypatch.syspath_prepend(str(Path(__file__).parent))
    (tmp_path / "ok.toml").write_text(SCENARIO)
    (tmp_path / "sys.toml").write_text('[experiment]\nstop_time = 1.0\nstep = 0.1\n'
                                       '[components.src]\npython = "test_bad_inputs:Source"\n')
    cases = cli_cases(tmp_path)
    failures = []
    for main, argv, key in cases:
        rc = main(argv)
        err = capsys.readouterr().err
        if rc == 0 or "Traceback" in err or key not in err:
            failures.append((argv, rc, err))
    assert not failures, failures
    assert len(cases) >= 17


# ----- the slaves the system files above import ---------------------------------------------
class Source(PythonSlave):
    """y = 1."""

    def __init__(self, name):
        super().__init__(name, outputs=["y"])

    def get_outputs(self):
        return {"y": 1.0}

    def do_step(self, t, h):
        pass


class Broken(PythonSlave):
    def __init__(self, name):
        raise RuntimeError("cannot start")

    def get_outputs(self):
        return {}

    def do_step(self, t, h):
        pass


class Echo(PythonSlave):
    feedthrough = True

    def __init__(self, name):
        super().__init__(name, inputs=["u"], outputs=["y"])

    def get_outputs(self):
        return {"y": self.u["u"]}

    def do_step(self, t, h):
        pass


def test_the_table_has_at_least_150_cases():
    assert len(system_cases()) + len(CSV_CASES) + len(scenario_cases()) + 17 >= 150
