"""SSP 1.0 export and import against fmpy's SSP reader and simulator, and closed forms."""

import shutil
import zipfile

import numpy as np
import pandas as pd
import pytest
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssd

from master.cli import main as cosim

H, N = 0.1, 10
T = np.round(np.arange(N + 1) * H, 12)

CHAIN = f"""
[experiment]
stop_time = 1.0
step = {H}
algorithm = "gauss-seidel"
[components.clk]
fmu = "Clock.fmu"
{{params_clk}}
[components.integ]
fmu = "Integrator.fmu"
{{params_integ}}
[[connections]]
from = "clk.y"
to = "integ.u"
[[connections]]
from = "clk.n"
to = "integ.m"
"""


def chain(tmp_path, small_fmus, params=True):
    for name in ("Clock", "Integrator"):
        shutil.copy(small_fmus[name], tmp_path / f"{name}.fmu")
    text = CHAIN.format(
        params_clk="parameters = { rate = 2.0 }" if params else "",
        params_integ="parameters = { k = 3.0 }" if params else "")
    (tmp_path / "system.toml").write_text(text)
    return tmp_path / "system.toml"


def test_export_is_valid_ssp_and_runs_back_to_the_same_trace(tmp_path, small_fmus):
    system = chain(tmp_path, small_fmus)
    ssp = tmp_path / "chain.ssp"
    assert cosim(["export", str(system), "--ssp", str(ssp)]) == 0
    ssd = read_ssd(str(ssp))  # fmpy validates against the SSP 1.0 schema
    comps = {c.name: c for c in ssd.system.elements}
    assert set(comps) == {"clk", "integ"}
    assert {c.name: c.kind for c in comps["integ"].connectors}["u"] == "input"
    (rate,) = comps["clk"].parameterBindings[0].parameterValues[0].parameters
    assert rate.name == "rate" and float(rate.value) == 2.0
    with zipfile.ZipFile(ssp) as zf:
        assert {c.source for c in comps.values()} <= set(zf.namelist())
    assert cosim(["run", str(system), "--out", str(tmp_path / "toml")]) == 0
    assert cosim(["run", str(ssp), "--out", str(tmp_path / "ssp")]) == 0
    a = pd.read_csv(tmp_path / "toml" / "trace.csv")
    b = pd.read_csv(tmp_path / "ssp" / "trace.csv")
    pd.testing.assert_frame_equal(a, b)
    # and the numbers: Gauss-Seidel, clock first, so u_k = y(t_k+1) = rate t_k+1
    x = np.r_[0.0, np.cumsum(3.0 * 2.0 * T[1:] * H)]
    np.testing.assert_allclose(b["integ.x"], x, rtol=1e-12)


def test_fmpy_simulates_the_exported_ssp_as_the_master_does(tmp_path, small_fmus):
    """fmpy's simulate_ssp steps every FMU, then passes values (Jacobi), and labels the values
    after the step t_k -> t_k+1 with t_k: its row k is the master's row k + 1."""
    system = chain(tmp_path, small_fmus, params=False)
    text = system.read_text().replace('algorithm = "gauss-seidel"', 'algorithm = "jacobi"')
    system.write_text(text)
    ssp = tmp_path / "chain.ssp"
    assert cosim(["export", str(system), "--ssp", str(ssp)]) == 0
    assert cosim(["run", str(ssp), "--out", str(tmp_path / "ours")]) == 0
    ours = pd.read_csv(tmp_path / "ours" / "trace.csv")
    theirs = simulate_ssp(str(ssp), stop_time=1.0, step_size=H)
    n = min(len(theirs), len(ours) - 1)
    assert n >= N - 1
    np.testing.assert_allclose(theirs["integ.x"][:n], ours["integ.x"][1:n + 1], rtol=1e-12)
    np.testing.assert_allclose(theirs["clk.y"][:n], ours["clk.y"][1:n + 1], rtol=1e-12)


NESTED_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="nested"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="top">
    <ssd:ParameterBindings>
      <ssd:ParameterBinding>
        <ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="top">
            <ssv:Parameters>
              <ssv:Parameter name="clk.rate"><ssv:Real value="2.0"/></ssv:Parameter>
              <ssv:Parameter name="sub.integ.k"><ssv:Real value="3.0"/></ssv:Parameter>
            </ssv:Parameters>
          </ssv:ParameterSet>
        </ssd:ParameterValues>
      </ssd:ParameterBinding>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="clk" source="fmus/Clock.fmu">
        <ssd:Connectors>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:System name="sub">
        <ssd:Connectors>
          <ssd:Connector name="in" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="out" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="sub.ssv"/>
        </ssd:ParameterBindings>
        <ssd:Elements>
          <ssd:Component name="integ" source="fmus/Integrator.fmu">
            <ssd:Connectors>
              <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
              <ssd:Connector name="x" kind="output"><ssc:Real/></ssd:Connector>
            </ssd:Connectors>
          </ssd:Component>
        </ssd:Elements>
        <ssd:Connections>
          <ssd:Connection startConnector="in" endElement="integ" endConnector="u"/>
          <ssd:Connection startElement="integ" startConnector="x" endConnector="out"/>
        </ssd:Connections>
      </ssd:System>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="clk" startConnector="y" endElement="sub"
                      endConnector="in"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0" stopTime="1.0"/>
</ssd:SystemStructureDescription>
"""

SUB_SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet version="1.0" name="sub"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssv:Parameters>
    <ssv:Parameter name="integ.k"><ssv:Real value="5.0"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""


def test_bare_ssd_with_a_nested_system_and_parameter_files(tmp_path, small_fmus, capsys):
    """A hand-written SSD (not made by export): the subsystem's connector is traced to the
    clock, the .ssv beside the .ssd is read, and the outer binding (k = 3) wins over the
    subsystem's (k = 5)."""
    (tmp_path / "fmus").mkdir()
    for name in ("Clock", "Integrator"):
        shutil.copy(small_fmus[name], tmp_path / "fmus" / f"{name}.fmu")
    (tmp_path / "nested.ssd").write_text(NESTED_SSD)
    (tmp_path / "sub.ssv").write_text(SUB_SSV)
    assert cosim(["run", str(tmp_path / "nested.ssd"), "--out", str(tmp_path / "out")]) == 1
    assert "--step" in capsys.readouterr().err  # SSP 1.0 carries no communication step
    assert cosim(["run", str(tmp_path / "nested.ssd"), "--out", str(tmp_path / "out"),
                  "--step", str(H)]) == 0
    tr = pd.read_csv(tmp_path / "out" / "trace.csv")
    np.testing.assert_allclose(tr["clk.y"], 2.0 * T, rtol=1e-12)
    x = np.r_[0.0, np.cumsum(3.0 * 2.0 * T[:-1] * H)]  # Jacobi
    np.testing.assert_allclose(tr["sub/integ.x"], x, rtol=1e-12)


MODELICA_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="mech"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="top">
    <ssd:ParameterBindings>
      <ssd:ParameterBinding>
        <ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="top">
            <ssv:Parameters>
              <ssv:Parameter name="a.body.rate"><ssv:Real value="2.0"/></ssv:Parameter>
            </ssv:Parameters>
          </ssv:ParameterSet>
        </ssd:ParameterValues>
      </ssd:ParameterBinding>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="a" source="fmus/Mech.fmu">
        <ssd:Connectors>
          <ssd:Connector name="body.frame_a.v[1]" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:System name="sub">
        <ssd:Connectors>
          <ssd:Connector name="port.f[1]" kind="input"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:Elements>
          <ssd:Component name="b" source="fmus/Mech.fmu">
            <ssd:Connectors>
              <ssd:Connector name="body.frame_b.f[1]" kind="input"><ssc:Real/></ssd:Connector>
              <ssd:Connector name="body.x" kind="output"><ssc:Real/></ssd:Connector>
            </ssd:Connectors>
          </ssd:Component>
        </ssd:Elements>
        <ssd:Connections>
          <ssd:Connection startConnector="port.f[1]" endElement="b"
                          endConnector="body.frame_b.f[1]"/>
        </ssd:Connections>
      </ssd:System>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="a" startConnector="body.frame_a.v[1]" endElement="sub"
                      endConnector="port.f[1]"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0" stopTime="1.0"/>
</ssd:SystemStructureDescription>
"""


def test_connectors_with_modelica_names_are_traced_whole(tmp_path, small_fmus):
    """Connector and variable names with dots and brackets, as Modelica tools export them
    (``body.frame_a.v[1]``), through a subsystem connector named the same way
    (``port.f[1]``) and a binding by dotted path (``a.body.rate``): the input is driven and
    integrates in closed form."""
    (tmp_path / "fmus").mkdir()
    shutil.copy(small_fmus["Mech"], tmp_path / "fmus" / "Mech.fmu")
    (tmp_path / "mech.ssd").write_text(MODELICA_SSD)
    assert cosim(["run", str(tmp_path / "mech.ssd"), "--out", str(tmp_path / "out"),
                  "--step", str(H)]) == 0
    tr = pd.read_csv(tmp_path / "out" / "trace.csv")
    np.testing.assert_allclose(tr["a.body.frame_a.v[1]"], 2.0 * T, rtol=1e-12)
    x = np.r_[0.0, np.cumsum(2.0 * T[:-1] * H)]  # Jacobi: the input of step k is v(t_k)
    np.testing.assert_allclose(tr["sub/b.body.x"], x, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("name", ["a.b", "x/y"])
def test_a_component_or_system_name_with_a_separator_is_refused(tmp_path, small_fmus, capsys,
                                                               name):
    (tmp_path / "fmus").mkdir()
    shutil.copy(small_fmus["Mech"], tmp_path / "fmus" / "Mech.fmu")
    for kind, old in (("component", 'Component name="a"'), ("system", 'System name="sub"')):
        text = MODELICA_SSD.replace(old, old.split("=")[0] + f'="{name}"')
        (tmp_path / "bad.ssd").write_text(text)
        assert cosim(["run", str(tmp_path / "bad.ssd"), "--out", str(tmp_path / kind),
                      "--step", str(H)]) == 1
        err = capsys.readouterr().err
        assert f"{kind} name {name!r} is not safe" in err and "Traceback" not in err


def test_export_refuses_components_that_are_not_fmus(tmp_path, small_fmus, capsys):
    shutil.copy(small_fmus["Clock"], tmp_path / "Clock.fmu")
    (tmp_path / "s.toml").write_text('[components.clk]\nfmu = "Clock.fmu"\n'
                                     '[components.ctrl]\npython = "mypkg:Ctrl"\n')
    assert cosim(["export", str(tmp_path / "s.toml"), "--ssp", str(tmp_path / "s.ssp")]) == 1
    err = capsys.readouterr().err
    assert "'ctrl'" in err and "only FMUs" in err and "Traceback" not in err
    assert not (tmp_path / "s.ssp").exists()


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace(' endConnector="in"/>', "/>"), "not a valid SSP 1.0"),
    (lambda t: t.replace('endConnector="in"/>', 'endConnector="in">'
                         '<ssc:LinearTransformation factor="0"/></ssd:Connection>'),
     "LinearTransformation: a linear transformation needs a finite factor other than 0"),
    (lambda t: t.replace('endConnector="in"/>', 'endConnector="in">'
                         '<ssc:BooleanMappingTransformation><ssc:MapEntry source="true" '
                         'target="false"/></ssc:BooleanMappingTransformation>'
                         '</ssd:Connection>'),
     "its Mapping transformation applies to boolean variables"),
    (lambda t: t.replace("fmus/Clock.fmu", "fmus/Missing.fmu"), "Missing.fmu"),
    (lambda t: t.replace('name="clk.rate"', 'name="nobody.rate"'), "names no component"),
    (lambda t: t.replace('stopTime="1.0"/>', 'stopTime="1.0"><ssd:Annotations>'
                         '<ssc:Annotation type="org.orftpc-cosim.experiment">'
                         '<c:Experiment xmlns:c="https://orftpc-cosim.org/ssp/experiment" '
                         'step="abc"/></ssc:Annotation></ssd:Annotations>'
                         '</ssd:DefaultExperiment>'),
     "the cosim annotation's step = 'abc' is not a number"),
])
def test_bad_ssd_is_reported(tmp_path, small_fmus, capsys, edit, message):
    (tmp_path / "fmus").mkdir()
    for name in ("Clock", "Integrator"):
        shutil.copy(small_fmus[name], tmp_path / "fmus" / f"{name}.fmu")
    (tmp_path / "bad.ssd").write_text(edit(NESTED_SSD))
    (tmp_path / "sub.ssv").write_text(SUB_SSV)
    assert cosim(["run", str(tmp_path / "bad.ssd"), "--out", str(tmp_path / "out"),
                  "--step", "0.1"]) == 1
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_integer_and_real_bindings_survive_the_round_trip(tmp_path, small_fmus, capsys):
    """Faulty with t_fail = 0.3 (Real) and mode = 0 (Integer) bound in the SSP: the run from
    the archive ends at t = 0.3 (pythonfmu's discard says terminated), its trace up to there."""
    shutil.copy(small_fmus["Faulty"], tmp_path / "Faulty.fmu")
    (tmp_path / "s.toml").write_text('[experiment]\nstop_time = 1.0\nstep = 0.1\n'
                                     '[components.f]\nfmu = "Faulty.fmu"\n'
                                     'parameters = { t_fail = 0.3, mode = 0 }\n')
    assert cosim(["export", str(tmp_path / "s.toml"), "--ssp", str(tmp_path / "s.ssp")]) == 0
    (mode,) = [p for p in read_ssd(str(tmp_path / "s.ssp")).system.elements[0]
               .parameterBindings[0].parameterValues[0].parameters if p.name == "mode"]
    assert mode.type == "Integer" and mode.value == "0"
    assert cosim(["run", str(tmp_path / "s.ssp"), "--out", str(tmp_path / "out")]) == 0
    assert "terminated by FMU f at t=0.3" in capsys.readouterr().out
    np.testing.assert_allclose(pd.read_csv(tmp_path / "out" / "trace.csv")["f.y"],
                               [0, 0.1, 0.2, 0.3], atol=1e-12)
    (tmp_path / "bad.toml").write_text('[components.f]\nfmu = "Faulty.fmu"\n'
                                       'parameters = { nope = 1.0 }\n')
    assert cosim(["export", str(tmp_path / "bad.toml"), "--ssp", str(tmp_path / "b.ssp")]) == 1
    assert "'nope'" in capsys.readouterr().err


def test_export_never_replaces_its_inputs_and_an_existing_file_only_when_asked(
        tmp_path, small_fmus, capsys):
    """``--ssp`` naming the system file or one of its FMUs is refused even with
    ``--overwrite``; an existing archive is replaced only with it; a symbolic link as the
    target is never followed."""
    system = chain(tmp_path, small_fmus)
    text, fmu = system.read_bytes(), (tmp_path / "Clock.fmu").read_bytes()
    for target in (system, tmp_path / "Clock.fmu"):
        for extra in ([], ["--overwrite"]):
            assert cosim(["export", str(system), "--ssp", str(target), *extra]) == 1
            err = capsys.readouterr().err
            assert "is an input of this export" in err and len(err.strip().splitlines()) == 1
    assert system.read_bytes() == text and (tmp_path / "Clock.fmu").read_bytes() == fmu
    ssp = tmp_path / "chain.ssp"
    assert cosim(["export", str(system), "--ssp", str(ssp)]) == 0
    assert cosim(["export", str(system), "--ssp", str(ssp)]) == 1
    assert "exists; pass --overwrite to replace it" in capsys.readouterr().err
    assert cosim(["export", str(system), "--ssp", str(ssp), "--overwrite"]) == 0
    notes = tmp_path / "notes.txt"
    notes.write_text("mine")
    (tmp_path / "link.ssp").symlink_to(notes)
    assert cosim(["export", str(system), "--ssp", str(tmp_path / "link.ssp"),
                  "--overwrite"]) == 1
    assert "is a symbolic link" in capsys.readouterr().err
    assert notes.read_text() == "mine"
    assert not list(tmp_path.glob(".*.part*"))  # no staged file left behind


def _rewritten(ssp, out, edit, extra=()):
    """``ssp`` with its SSD edited by ``edit`` and the entries ``extra`` (name, bytes) added."""
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "SystemStructure.ssd":
                data = edit(data.decode()).encode()
            dst.writestr(info, data)
        for name, data in extra:
            dst.writestr(name, data)
    return out


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace('source="resources/', 'source="../../outside/', 1), "lies outside"),
    (lambda t: t.replace('source="resources/', 'source="/abs/resources/', 1), "lies outside"),
    (lambda t: t.replace('name="integ"', 'name="clk"', 1), "two components are named 'clk'"),
    (lambda t: t.replace('name="integ"', 'name="../../x"', 1), "is not safe"),
])
def test_an_archive_stays_an_archive(tmp_path, small_fmus, capsys, edit, message):
    """Reliability: an SSP's components resolve only inside it, names are unique and safe."""
    system = chain(tmp_path, small_fmus)
    ssp = tmp_path / "chain.ssp"
    assert cosim(["export", str(system), "--ssp", str(ssp)]) == 0
    bad = _rewritten(ssp, tmp_path / "bad.ssp", edit)
    assert cosim(["run", str(bad), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_only_the_referenced_fmus_are_extracted_within_the_limit(tmp_path, small_fmus,
                                                                 capsys, monkeypatch):
    """An unreferenced 50 MB entry (it compresses to 50 kB) is never unpacked; a limit below
    the referenced FMUs' size is refused, naming the option that raises it."""
    system = chain(tmp_path, small_fmus)
    ssp = tmp_path / "chain.ssp"
    assert cosim(["export", str(system), "--ssp", str(ssp)]) == 0
    padded = _rewritten(ssp, tmp_path / "padded.ssp", lambda t: t,
                        [("resources/padding.bin", b"\0" * 50_000_000)])
    temp = tmp_path / "temp"
    temp.mkdir()
    monkeypatch.setenv("TMPDIR", str(temp))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)  # TMPDIR read again
    seen = []
    real_extract = zipfile.ZipFile.extract
    monkeypatch.setattr(zipfile.ZipFile, "extract",
                        lambda self, member, *a, **k: seen.append(getattr(member, "filename",
                                                                          member))
                        or real_extract(self, member, *a, **k))
    assert cosim(["run", str(padded), "--out", str(tmp_path / "out")]) == 0
    assert sorted(seen) == sorted(n for n in zipfile.ZipFile(ssp).namelist()
                                  if n.endswith(".fmu"))
    assert cosim(["run", str(padded), "--out", str(tmp_path / "out2"),
                  "--max-extract", "0.001"]) == 1
    assert "above the limit of 1048 (cosim run --max-extract MB raises it)" in \
        capsys.readouterr().err


MAPPED_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="mapped"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping">
  <ssd:System name="top">
    <ssd:Elements>
      <ssd:Component name="clk" source="fmus/Clock.fmu">
        <ssd:Connectors>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="vehicle">
                <ssv:Parameters>
                  <ssv:Parameter name="speed"><ssv:Real value="4.0"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
            <ssd:ParameterMapping>
              <ssm:ParameterMapping version="1.0">
                <ssm:MappingEntry source="speed" target="rate">
                  <ssc:LinearTransformation factor="0.5"/>
                </ssm:MappingEntry>
              </ssm:ParameterMapping>
            </ssd:ParameterMapping>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="integ" source="fmus/Integrator.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="x" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="params/integ.ssv">
            <ssd:ParameterMapping source="params/integ.ssm"/>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="clk" startConnector="y" endElement="integ"
                      endConnector="u"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0" stopTime="1.0"/>
</ssd:SystemStructureDescription>
"""

INTEG_SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet version="1.0" name="integ"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssv:Parameters>
    <ssv:Parameter name="gain"><ssv:Real value="1.5"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""

INTEG_SSM = """<?xml version="1.0" encoding="UTF-8"?>
<ssm:ParameterMapping version="1.0"
    xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssm:MappingEntry source="gain" target="k">
    <ssc:LinearTransformation factor="2.0"/>
  </ssm:MappingEntry>
</ssm:ParameterMapping>
"""


def mapped(tmp_path, small_fmus, ssd=MAPPED_SSD, ssm=INTEG_SSM):
    (tmp_path / "fmus").mkdir()
    (tmp_path / "params").mkdir()
    for name in ("Clock", "Integrator"):
        shutil.copy(small_fmus[name], tmp_path / "fmus" / f"{name}.fmu")
    (tmp_path / "mapped.ssd").write_text(ssd)
    (tmp_path / "params" / "integ.ssv").write_text(INTEG_SSV)
    (tmp_path / "params" / "integ.ssm").write_text(ssm)
    return tmp_path / "mapped.ssd"


@pytest.mark.parametrize("packed", [False, True])
def test_parameter_mappings_inline_and_from_files_rename_and_transform(tmp_path, small_fmus,
                                                                       packed):
    """An inline mapping (``speed`` -> ``rate``, times 0.5) on an inline parameter set, and
    an ``.ssm`` file (``gain`` -> ``k``, times 2) on an ``.ssv`` file, beside a bare ``.ssd``
    and inside an archive: ``rate = 2``, ``k = 3`` in the closed form."""
    ssd = mapped(tmp_path, small_fmus)
    if packed:
        with zipfile.ZipFile(tmp_path / "mapped.ssp", "w") as zf:
            zf.write(ssd, "SystemStructure.ssd")
            for f in ("fmus/Clock.fmu", "fmus/Integrator.fmu", "params/integ.ssv",
                      "params/integ.ssm"):
                zf.write(tmp_path / f, f)
        shutil.rmtree(tmp_path / "params")
        ssd = tmp_path / "mapped.ssp"
    assert cosim(["run", str(ssd), "--out", str(tmp_path / "out"), "--step", str(H)]) == 0
    tr = pd.read_csv(tmp_path / "out" / "trace.csv")
    np.testing.assert_allclose(tr["clk.y"], 2.0 * T, rtol=1e-12)
    np.testing.assert_allclose(tr["integ.x"], np.r_[0.0, np.cumsum(3.0 * 2.0 * T[:-1] * H)],
                               rtol=1e-12)


@pytest.mark.parametrize("ssm, message", [
    (INTEG_SSM.replace('source="gain"', 'source="gian"'),
     "parameter binding of 'integ': mapping 'gian' names no parameter of its parameter set "
     "(gain)"),
    (INTEG_SSM.replace('target="k"', 'target="kk"'), "has no variable 'kk'"),
    (INTEG_SSM.replace('factor="2.0"', 'factor="0"'), "needs a finite factor other than 0"),
])
def test_bad_parameter_mappings_are_one_line(tmp_path, small_fmus, capsys, ssm, message):
    ssd = mapped(tmp_path, small_fmus, ssm=ssm)
    assert cosim(["run", str(ssd), "--out", str(tmp_path / "out"), "--step", str(H)]) == 1
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err, err


def test_names_with_spaces_in_the_ssd_the_bindings_the_trace_and_map(tmp_path, small_fmus,
                                                                     capsys):
    """Connector and variable names with spaces (``front wheel.v[1]``), through a subsystem
    connector with a space and a binding by dotted path: the run integrates in closed form,
    the trace names the columns whole, and ``cosim compare --map`` pairs them."""
    (tmp_path / "fmus").mkdir()
    shutil.copy(small_fmus["Spaced"], tmp_path / "fmus" / "Mech.fmu")
    ssd = MODELICA_SSD.replace("body.frame_a.v[1]", "front wheel.v[1]").replace(
        "body.frame_b.f[1]", "drive shaft.f[1]").replace("port.f[1]", "drive in.f[1]")
    (tmp_path / "spaced.ssd").write_text(ssd)
    assert cosim(["run", str(tmp_path / "spaced.ssd"), "--out", str(tmp_path / "out"),
                  "--step", str(H)]) == 0
    tr = pd.read_csv(tmp_path / "out" / "trace.csv")
    np.testing.assert_allclose(tr["a.front wheel.v[1]"], 2.0 * T, rtol=1e-12)
    x = np.r_[0.0, np.cumsum(2.0 * T[:-1] * H)]
    np.testing.assert_allclose(tr["sub/b.body.x"], x, rtol=1e-12, atol=1e-15)
    other = tr.rename(columns={"a.front wheel.v[1]": "car.front wheel speed"})
    other.to_csv(tmp_path / "other.csv", index=False)
    capsys.readouterr()
    assert cosim(["compare", str(tmp_path / "out" / "trace.csv"), str(tmp_path / "other.csv"),
                  "--vars", "a.front wheel.v[1]",
                  "--map", "a.front wheel.v[1]=car.front wheel speed"]) == 0
    assert "a.front wheel.v[1]" in capsys.readouterr().out
