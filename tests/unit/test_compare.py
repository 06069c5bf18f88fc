"""Comparing with other tools' results: name matching, Modelica .mat files, plots, convert."""

import numpy as np
import pandas as pd
from scipy.io import loadmat, savemat

from master.cli import main as cosim
from master.results import read_result

T = np.linspace(0, 1, 101)


def write_modelica_mat(path, signals: dict[str, np.ndarray], params: dict[str, float]):
    """A result file in the Modelica 'binTrans' layout Dymola and OpenModelica write."""
    names = ["time", *signals, *params]
    width = max(map(len, names))
    # a char matrix with one name per column: its rows as strings of len(names) characters
    chars = lambda rows: np.array(["".join(c) for c in zip(*[r.ljust(width)  # noqa: E731
                                                             for r in rows])])
    info = [[0, 1, 0, -1]]
    info += [[2, i + 2, 0, -1] for i in range(len(signals))]
    info += [[1, i + 2, 0, 0] for i in range(len(params))]
    data_1 = np.array([[T[0], *params.values()], [T[-1], *params.values()]]).T
    data_2 = np.vstack([T, *signals.values()])
    aclass = np.array([s.ljust(11) for s in ["Atrajectory", "1.1", "", "binTrans"]])
    savemat(str(path), {"Aclass": aclass, "name": chars(names), "description": chars(names),
                        "dataInfo": np.array(info).T, "data_1": data_1, "data_2": data_2},
            format="4")


def write_trace(path, columns: dict[str, np.ndarray]):
    df = pd.DataFrame({"time": T, **columns})
    df.to_csv(path, index=False)


def test_modelica_mat_is_read_with_parameters_and_transposition(tmp_path):
    write_modelica_mat(tmp_path / "r.mat", {"x0": np.sin(T), "der(x0)": np.cos(T)}, {"k": 2.5})
    df = read_result(tmp_path / "r.mat")
    assert list(df.columns) == ["time", "x0", "der(x0)", "k"]
    np.testing.assert_array_equal(df["x0"], np.sin(T))
    np.testing.assert_array_equal(df["k"], 2.5)


def test_compare_matches_by_name_suffix_and_map_and_says_which(tmp_path, capsys):
    write_modelica_mat(tmp_path / "ref.mat", {"x0": np.sin(T), "y": T, "v": np.cos(T)}, {})
    write_trace(tmp_path / "cand.csv", {"m.x0": np.sin(T), "y": T, "m.speed": np.cos(T)})
    assert cosim(["compare", str(tmp_path / "ref.mat"), str(tmp_path / "cand.csv"),
                  "--map", "v=m.speed"]) == 0
    out = capsys.readouterr().out
    assert "m.x0 (suffix)" in out and "y (name)" in out and "m.speed (map)" in out
    assert "PASSED" in out
    assert cosim(["compare", str(tmp_path / "ref.mat"), str(tmp_path / "cand.csv")]) == 1
    assert "signal 'v' missing in the candidate" in capsys.readouterr().out


def test_an_ambiguous_suffix_asks_for_a_map(tmp_path, capsys):
    write_trace(tmp_path / "ref.csv", {"x": T})
    write_trace(tmp_path / "cand.csv", {"a.x": T, "b.x": T})
    assert cosim(["compare", str(tmp_path / "ref.csv"), str(tmp_path / "cand.csv")]) == 1
    assert "matches several candidate signals ['a.x', 'b.x']; choose with --map x=" in \
        capsys.readouterr().out
    assert cosim(["compare", str(tmp_path / "ref.csv"), str(tmp_path / "cand.csv"),
                  "--map", "x=b.x"]) == 0


def test_plot_draws_each_failing_signal(tmp_path, capsys):
    write_trace(tmp_path / "ref.csv", {"x": np.sin(T), "y": T})
    write_trace(tmp_path / "cand.csv", {"x": np.sin(T) + 0.5 * (T > 0.5), "y": T})
    assert cosim(["compare", str(tmp_path / "ref.csv"), str(tmp_path / "cand.csv"),
                  "--plot", str(tmp_path / "figs")]) == 1
    out = capsys.readouterr().out
    assert (tmp_path / "figs" / "x.png").stat().st_size > 1000
    assert not (tmp_path / "figs" / "y.png").exists()
    assert "figure:" in out and "x.png" in out


def test_convert_to_mat_and_plain_csv_round_trips(tmp_path, capsys):
    write_trace(tmp_path / "trace.csv", {"m.x0": np.sin(T), "m.y[1]": T, "c.u": 2 * T})
    assert cosim(["convert", str(tmp_path / "trace.csv"), "--to", "mat"]) == 0
    data = loadmat(str(tmp_path / "trace.mat"))
    np.testing.assert_array_equal(data["m_x0"][0, 0]["data"].ravel(), np.sin(T))
    np.testing.assert_array_equal(data["m_x0"][0, 0]["time"].ravel(), T)
    back = read_result(tmp_path / "trace.mat")
    assert list(back.columns) == ["time", "m.x0", "m.y[1]", "c.u"]
    assert cosim(["convert", str(tmp_path / "trace.csv"), "--to", "csv", "--strip-prefix", "m",
                  "--out", str(tmp_path / "plain.csv")]) == 0
    plain = pd.read_csv(tmp_path / "plain.csv")
    assert list(plain.columns) == ["time", "x0", "y[1]"]
    np.testing.assert_array_equal(plain["x0"], np.sin(T))
    assert cosim(["convert", str(tmp_path / "trace.csv"), "--to", "csv", "--strip-prefix",
                  "nope"]) == 1
    assert "no signal of component 'nope'; its components are ['c', 'm']" in \
        capsys.readouterr().err


def test_convert_keeps_64_bit_integers_exact(tmp_path):
    from master.trace import TraceWriter

    w = TraceWriter(["m.n", "m.u"], tmp_path / "trace.csv", ["integer", "integer"])
    w.append(0.0, [18446744073709551615, -1])
    w.append(1.0, [0, -9223372036854775808])
    w.close({})
    assert cosim(["convert", str(tmp_path / "trace.csv"), "--to", "mat"]) == 0
    data = loadmat(str(tmp_path / "trace.mat"))
    assert data["m_n"][0, 0]["data"].ravel().tolist() == [18446744073709551615, 0]
    assert data["m_u"][0, 0]["data"].ravel().tolist() == [-1, -9223372036854775808]
