"""Open Simulation Platform system structures (``OspSystemStructure.xml``) written the way
libcosim's users write them, against the C probe's discrete laws and closed forms."""

import shutil

import numpy as np
import pandas as pd
import pytest
from cfmu import build_c_fmu, compiler

from master.cli import main as cosim
from master.trace import read_trace

OSP = """<?xml version="1.0" encoding="utf-8" ?>
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure"
                    version="0.1">
    <StartTime>0.0</StartTime>
    <EndTime>0.5</EndTime>
    <BaseStepSize>0.1</BaseStepSize>
    <Algorithm>fixedStep</Algorithm>
    <Simulators>
        <Simulator name="p1" source="../fmus/probe2.fmu" stepSize="0.1">
            <InitialValues>
                <InitialValue variable="n_in"><Integer value="3"/></InitialValue>
                <InitialValue variable="b_in"><Boolean value="true"/></InitialValue>
                <InitialValue variable="s_in"><String value="h&#233;llo, w&#246;rld"/>
                </InitialValue>
                <InitialValue variable="mode_in"><Integer value="2"/></InitialValue>
            </InitialValues>
        </Simulator>
        <Simulator name="p2" source="../fmus/probe2.fmu"/>
        <Simulator name="mech" source="../fmus/Mech.fmu">
            <InitialValues>
                <InitialValue variable="body.rate"><Real value="2.5"/></InitialValue>
            </InitialValues>
        </Simulator>
        <Simulator name="mech2" source="../fmus/Mech.fmu"/>
    </Simulators>
    <Connections>
        <VariableConnection>
            <Variable simulator="p2" name="n_in"/>
            <Variable simulator="p1" name="n_out"/>
        </VariableConnection>
        <VariableConnection>
            <Variable simulator="p1" name="s_out"/>
            <Variable simulator="p2" name="s_in"/>
        </VariableConnection>
        <VariableConnection>
            <Variable simulator="p1" name="b_out"/>
            <Variable simulator="p2" name="b_in"/>
        </VariableConnection>
        <VariableConnection>
            <Variable simulator="mech" name="body.frame_a.v[1]"/>
            <Variable simulator="mech2" name="body.frame_b.f[1]"/>
        </VariableConnection>
    </Connections>
</OspSystemStructure>
"""

needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    if compiler() is None:
        pytest.skip("no C compiler on this machine")
    return build_c_fmu("probe2", tmp_path_factory.mktemp("probes"), ("CoSimulation",))


def structure(tmp_path, probe, small_fmus, text=OSP):
    """The structure in ``case/``, its FMUs in ``fmus/`` beside it (sources relative to the
    file, as OSP resolves them)."""
    (tmp_path / "fmus").mkdir(exist_ok=True)
    (tmp_path / "case").mkdir(exist_ok=True)
    shutil.copy(probe, tmp_path / "fmus" / "probe2.fmu")
    shutil.copy(small_fmus["Mech"], tmp_path / "fmus" / "Mech.fmu")
    (tmp_path / "case" / "OspSystemStructure.xml").write_text(text, encoding="utf-8")
    return tmp_path / "case" / "OspSystemStructure.xml"


@needs_cc
def test_a_structure_runs_with_initial_values_of_every_type(tmp_path, probe, small_fmus):
    """The probe's laws through the connections, from the first step on: n 3 -> 6 -> 12,
    b true -> false -> true, the string (not ASCII) passed through whole, the enumeration's
    initial value kept; the Mech pair integrates ``2.5 t`` in closed form; the experiment's
    times and step are the file's; a connection given input first is read output first."""
    xml = structure(tmp_path, probe, small_fmus)
    assert cosim(["run", str(xml), "--out", str(tmp_path / "out")]) == 0
    tr = read_trace(tmp_path / "out" / "trace.csv")
    t = np.round(np.arange(6) * 0.1, 12)
    np.testing.assert_allclose(tr["time"], t, rtol=0, atol=1e-12)
    later = tr.iloc[1:]
    assert (later["p1.n_out"] == 6).all() and (later["p2.n_out"] == 12).all()
    assert (later["p1.b_out"] == False).all() and (later["p2.b_out"] == True).all()  # noqa: E712
    assert (later["p2.s_out"] == "h\u00e9llo, w\u00f6rld").all()
    assert (tr["p1.mode_out"] == 2).all()
    np.testing.assert_allclose(tr["mech.body.frame_a.v[1]"], 2.5 * t, rtol=1e-12)
    x = np.r_[0.0, np.cumsum(2.5 * t[:-1] * 0.1)]
    np.testing.assert_allclose(tr["mech2.body.x"], x, rtol=1e-12, atol=1e-15)


@needs_cc
def test_the_command_line_overrides_the_experiment(tmp_path, probe, small_fmus):
    xml = structure(tmp_path, probe, small_fmus, OSP.replace("<EndTime>0.5</EndTime>", ""))
    assert cosim(["run", str(xml), "--out", str(tmp_path / "out"), "--stop-time", "0.3"]) == 0
    assert len(pd.read_csv(tmp_path / "out" / "trace.csv")) == 4


@needs_cc
@pytest.mark.parametrize("edit, message", [
    (("<Algorithm>fixedStep</Algorithm>", "<Algorithm>ecco</Algorithm>"),
     "OspSystemStructure.xml: Algorithm = 'ecco'; expected fixedStep"),
    (('stepSize="0.1"', 'stepSize="0.2"'),
     "Simulator 'p1' stepSize = 0.2 differs from BaseStepSize = 0.1; expected every simulator "
     "at the base step"),
    (('<Variable simulator="p2" name="n_in"/>', '<Variable simulator="p2" name="n_out"/>'),
     "VariableConnection joins p2.n_out (output) and p1.n_out (output); expected an output "
     "and an input"),
    (('<Variable simulator="p2" name="n_in"/>', '<Variable simulator="p9" name="n_in"/>'),
     "VariableConnection joins p9.n_in (no simulator 'p9') and p1.n_out (output)"),
    (('name="s_out"', 'name="k"'), "joins p1.k (parameter) and p2.s_in (input)"),
    (('version="0.1"', 'version="2.0"'), "OspSystemStructure version = '2.0'; expected '0.1'"),
    (("<Simulators>", "<Simulatorz/><Simulators>"), "element 'Simulatorz' is not allowed in "
                                                    "OspSystemStructure; expected StartTime"),
    (("<StartTime>0.0</StartTime>", ""), None),  # optional: fine
    (("<BaseStepSize>0.1</BaseStepSize>", ""), "gives no BaseStepSize; pass --step"),
    (("<EndTime>0.5</EndTime>", "<EndTime>soon</EndTime>"), "EndTime = 'soon'; expected a "
                                                           "finite number"),
    (('<Real value="2.5"/>', '<Real value="NaN"/>'), "Real value = 'NaN'; expected a finite "
                                                     "number"),
    (('<Integer value="3"/>', '<Integer value="3.5"/>'), "Integer value = '3.5'; expected an "
                                                         "integer"),
    (('<Boolean value="true"/>', '<Boolean value="yes"/>'),
     "Boolean value = 'yes'; expected true, false, 1 or 0"),
    (('<Simulator name="p2"', '<Simulator name="p1"'), "two simulators are named 'p1'"),
    (('<Simulator name="p2"', '<Simulator name="a.b"'), "Simulator 'a.b': the name is not safe"),
    (('source="../fmus/Mech.fmu">', 'source="../fmus/Missing.fmu">'),
     "Simulator 'mech' source"),
    (('<InitialValue variable="n_in">', '<InitialValue variable="n_nope">'),
     "has no variable 'n_nope'"),
    (("</Simulators>", "</Simulators><Functions/>"), "Functions: functions (LinearTransformation"
                                                     ", Sum, VectorSum) are not run"),
    (("<VariableConnection>", "<VariableGroupConnection>", 1), None),
    (("<Connections>", "<Connections><SignalConnection/>"), "SignalConnection: signal "
                                                            "connections (to functions)"),
    (("<Simulators>", "<Connections/><Simulators>"), "element 'Simulators' is out of place"),
    (("</OspSystemStructure>", "<"), "not readable XML"),
    (('source="../fmus/Mech.fmu">', 'source="proxyfmu://localhost?file=Mech.fmu">'),
     "Simulator 'mech': source 'proxyfmu://localhost?file=Mech.fmu' uses the scheme "
     "'proxyfmu'; expected a file path or a file: URI"),
])
def test_bad_structures_are_one_line(tmp_path, probe, small_fmus, capsys, edit, message):
    if message is None and edit[0] == "<VariableConnection>":
        text = OSP.replace("<VariableConnection>", "<VariableGroupConnection>", 1).replace(
            "</VariableConnection>", "</VariableGroupConnection>", 1)
        message = "VariableGroupConnection: variable groups need OSP model descriptions"
    else:
        text = OSP.replace(*edit)
    assert text != OSP
    xml = structure(tmp_path, probe, small_fmus, text)
    rc = cosim(["run", str(xml), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    if message is None:
        assert rc == 0, err
        return
    assert rc == 1 and message in err and "Traceback" not in err, err
    assert not (tmp_path / "out").exists()


@needs_cc
def test_sources_as_uris_resolve_to_files(tmp_path, probe, small_fmus):
    """A ``file:`` URI and a relative URI with a percent-escaped space name the FMUs."""
    (tmp_path / "my fmus").mkdir()
    shutil.copy(small_fmus["Mech"], tmp_path / "my fmus" / "Mech.fmu")
    uri = (tmp_path / "fmus" / "probe2.fmu").as_uri()
    text = OSP.replace('source="../fmus/probe2.fmu" stepSize', f'source="{uri}" stepSize') \
        .replace('source="../fmus/Mech.fmu">', 'source="../my%20fmus/Mech.fmu">')
    xml = structure(tmp_path, probe, small_fmus, text)
    assert cosim(["run", str(xml), "--out", str(tmp_path / "out")]) == 0
    tr = read_trace(tmp_path / "out" / "trace.csv")
    assert (tr["p1.n_out"].iloc[1:] == 6).all()
    np.testing.assert_allclose(tr["mech.body.frame_a.v[1]"], 2.5 * tr["time"], rtol=1e-12)
