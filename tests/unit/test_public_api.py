"""The package's public names (``orftpc_cosim.__all__``): what a user imports, each importing
only what it needs; a designed controller steps where cvxpy is not installed."""

import pickle
import subprocess
import sys

import numpy as np

import orftpc_cosim

#: The names that need cvxpy to be imported: the observer design (the online MPC needs it to
#: be built, not imported).
NEED_CVXPY = {"design_observer"}


def blocked(code: str, *modules: str, stdin: bytes = b"") -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh Python where ``modules`` cannot be imported."""
    block = "".join(f"sys.modules[{m!r}] = None\n" for m in modules)
    return subprocess.run([sys.executable, "-c", "import sys\n" + block + code], input=stdin,
                          capture_output=True, check=False)


def test_every_public_name_resolves_and_the_list_is_short():
    assert len(orftpc_cosim.__all__) <= 20
    for name in orftpc_cosim.__all__:
        assert getattr(orftpc_cosim, name) is not None
    assert set(orftpc_cosim.__all__) <= set(dir(orftpc_cosim))


def test_each_public_name_imports_only_what_it_needs():
    """With cvxpy, clarabel, numba and pythonfmu blocked, every public name but the observer
    design imports (``MPCSolution`` among them, from the module that holds what an MPC
    returns), and that one fails for cvxpy alone."""
    code = ("import orftpc_cosim\n"
            "failed = []\n"
            "for name in orftpc_cosim.__all__:\n"
            "    try:\n"
            "        getattr(orftpc_cosim, name)\n"
            "    except ImportError as e:\n"
            "        failed.append((name, e.name))\n"
            "print(sorted(failed))\n")
    r = blocked(code, "cvxpy", "clarabel", "numba", "pythonfmu", "pythonfmu3")
    assert r.returncode == 0, r.stderr.decode()
    assert r.stdout.decode().strip() == repr(sorted((n, "cvxpy") for n in NEED_CVXPY))


def test_a_designed_offline_controller_steps_without_cvxpy():
    """Pickled once designed, the offline ORFTPC controller loads and steps in a Python
    without cvxpy, clarabel and numba, and gives the same ``u`` as here."""
    from orftpc_cosim import ORFTPCSettings, design_controller, quarter_car_lpv
    from orftpc_cosim.app.runner import sensor_matrix
    from orftpc_cosim.model.quarter_car import QuarterCarParameters

    model = quarter_car_lpv(QuarterCarParameters(), 0.01, 0.2, sensor_matrix(["x3", "x4"]))
    settings = ORFTPCSettings(mpc="offline", offline_state=[0.05, 1.0, 0.1, 1.0],
                              offline_levels=4)
    c = design_controller(model, settings)
    data = pickle.dumps(c)
    ys = [[0.012, -0.08], [0.010, -0.05], [0.004, 0.02]]
    here = [float(c.step(np.array(y))[0][0]) for y in ys]
    code = ("import pickle, numpy as np\n"
            "c = pickle.loads(sys.stdin.buffer.read())\n"
            f"print([float(c.step(np.array(y))[0][0]) for y in {ys!r}])\n")
    r = blocked(code, "cvxpy", "clarabel", "numba", stdin=data)
    assert r.returncode == 0, r.stderr.decode()
    assert r.stdout.decode().strip() == repr(here)


def test_a_designed_online_controller_steps_without_cvxpy():
    """Pickled between two samples, the online ORFTPC controller (the ipm, its Clarabel
    fallback) loads in a Python without cvxpy and goes on exactly as here: the same ``u``
    to the last bit, so its warm start and its last gain travel with it."""
    from orftpc_cosim import ORFTPCSettings, design_controller, quarter_car_lpv
    from orftpc_cosim.app.runner import sensor_matrix
    from orftpc_cosim.model.quarter_car import QuarterCarParameters

    model = quarter_car_lpv(QuarterCarParameters(), 0.01, 0.2, sensor_matrix(["x3", "x4"]))
    c = design_controller(model, ORFTPCSettings(solver="ipm"))
    ys = [[0.012, -0.08], [0.010, -0.05], [0.004, 0.02], [-0.003, 0.04]]
    c.step(np.array(ys[0]))
    data = pickle.dumps(c)
    here = [float(c.step(np.array(y))[0][0]) for y in ys[1:]]
    assert c.mpc.paths["ipm"] >= 2  # warm-started solves, which the pickle must carry
    code = ("import pickle, numpy as np\n"
            "c = pickle.loads(sys.stdin.buffer.read())\n"
            f"print([float(c.step(np.array(y))[0][0]) for y in {ys[1:]!r}])\n"
            "print(sorted(m for m, v in sys.modules.items() if v is not None\n"
            "             and m.split('.')[0] == 'cvxpy'))\n")
    r = blocked(code, "cvxpy", stdin=data)
    assert r.returncode == 0, r.stderr.decode()
    assert r.stdout.decode().split("\n")[:2] == [repr(here), "[]"]
