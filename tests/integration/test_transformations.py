"""What a connection does to a value (SSP 1.0 transformations and unit conversion), in system
files, SSPs written the way other tools write them, and ``cosim export``; against closed forms
and the C probe's own discrete laws (``n_out = 2 n_in``, ``b_out = !b_in``,
``mode_out = mode_in``)."""

import shutil
import zipfile

import numpy as np
import pandas as pd
import pytest
from cfmu import build_c_fmu, compiler

from master.cli import main as cosim
from master.errors import ConfigurationError
from master.transform import Linear, Unit, conversion, from_table

H = 0.1
T = np.round(np.arange(11) * H, 12)
KMH = 1 / 3.6  # km/h in m/s

UNITS_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="units"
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
          <ssd:Connector name="body.frame_a.v[1]" kind="output"><ssc:Real unit="m/s"/>
          </ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:System name="sub">
        <ssd:Connectors>
          <ssd:Connector name="port.f[1]" kind="input"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:Elements>
          <ssd:Component name="b" source="fmus/Mech.fmu">
            <ssd:Connectors>
              <ssd:Connector name="body.frame_b.f[1]" kind="input"><ssc:Real unit="@UNIT@"/>
              </ssd:Connector>
              <ssd:Connector name="body.x" kind="output"><ssc:Real/></ssd:Connector>
            </ssd:Connectors>
          </ssd:Component>
        </ssd:Elements>
        <ssd:Connections>
          <ssd:Connection startConnector="port.f[1]" endElement="b"
                          endConnector="body.frame_b.f[1]" @SUPPRESS@>
            <ssc:LinearTransformation factor="2.0" offset="1.0"/>
          </ssd:Connection>
        </ssd:Connections>
      </ssd:System>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="a" startConnector="body.frame_a.v[1]" endElement="sub"
                      endConnector="port.f[1]"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:Units>
    <ssc:Unit name="m/s"><ssc:BaseUnit m="1" s="-1"/></ssc:Unit>
    <ssc:Unit name="km/h"><ssc:BaseUnit m="1" s="-1" factor="0.2777777777777778"/></ssc:Unit>
    <ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>
  </ssd:Units>
  <ssd:DefaultExperiment startTime="0.0" stopTime="1.0"/>
</ssd:SystemStructureDescription>
"""


def units_ssd(tmp_path, small_fmus, unit="km/h", suppress=False):
    (tmp_path / "fmus").mkdir(exist_ok=True)
    shutil.copy(small_fmus["Mech"], tmp_path / "fmus" / "Mech.fmu")
    text = UNITS_SSD.replace("@UNIT@", unit).replace(
        "@SUPPRESS@", 'suppressUnitConversion="true"' if suppress else "")
    (tmp_path / "units.ssd").write_text(text)
    return tmp_path / "units.ssd"


@pytest.mark.parametrize("suppress, factor", [(False, 3.6), (True, 1.0)])
def test_units_convert_before_the_linear_transformation(tmp_path, small_fmus, suppress,
                                                        factor):
    """m/s at the output, nothing at the subsystem's connector (it carries m/s), km/h at the
    input, then ``2 v + 1``: the input is ``2 (3.6 v) + 1`` (``2 v + 1`` where the connection
    suppresses unit conversion), integrated by the FMU in closed form."""
    ssd = units_ssd(tmp_path, small_fmus, suppress=suppress)
    assert cosim(["run", str(ssd), "--out", str(tmp_path / "out"), "--step", str(H)]) == 0
    tr = pd.read_csv(tmp_path / "out" / "trace.csv")
    v = 2.0 * T  # the output, rate 2
    np.testing.assert_allclose(tr["a.body.frame_a.v[1]"], v, rtol=1e-12)
    f = 2.0 * (factor * v) + 1.0
    x = np.r_[0.0, np.cumsum(f[:-1] * H)]  # Jacobi: step k holds the input of t_k
    np.testing.assert_allclose(tr["sub/b.body.x"], x, rtol=1e-12)


@pytest.mark.parametrize("unit, message", [
    ("m", "connection a.body.frame_a.v[1] -> sub/b.body.frame_b.f[1]: unit 'm/s' (m*s^-1) "
          "cannot be converted to 'm' (m); expected units of the same base unit"),
    ("furlong/fortnight", "connection a.body.frame_a.v[1] -> sub/b.body.frame_b.f[1]: unit "
                          "'furlong/fortnight' is not defined"),
])
def test_units_that_cannot_convert_are_one_line_naming_both(tmp_path, small_fmus, capsys,
                                                            unit, message):
    ssd = units_ssd(tmp_path, small_fmus, unit=unit)
    assert cosim(["run", str(ssd), "--out", str(tmp_path / "out"), "--step", str(H)]) == 1
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_unit_conversions_against_closed_forms():
    base = {"m": (0, 1, 0, 0, 0, 0, 0, 0), "K": (0, 0, 0, 0, 1, 0, 0, 0)}
    kmh = Unit("km/h", base["m"][:1] + (1, -1, 0, 0, 0, 0, 0), KMH)
    ms = Unit("m/s", (0, 1, -1, 0, 0, 0, 0, 0))
    assert conversion(kmh, ms, "c")(36.0) == pytest.approx(10.0, rel=1e-15)
    assert conversion(ms, kmh, "c")(10.0) == pytest.approx(36.0, rel=1e-15)
    degc = Unit("degC", base["K"], 1.0, 273.15)
    degf = Unit("degF", base["K"], 5 / 9, 273.15 - 32 * 5 / 9)
    kelvin = Unit("K", base["K"])
    assert conversion(degc, kelvin, "c")(20.0) == pytest.approx(293.15, rel=1e-15)
    assert conversion(kelvin, degc, "c")(0.0) == pytest.approx(-273.15, rel=1e-15)
    assert conversion(degc, degf, "c")(100.0) == pytest.approx(212.0, rel=1e-14)
    assert conversion(degf, degc, "c")(-40.0) == pytest.approx(-40.0, rel=1e-14)
    with pytest.raises(ConfigurationError, match=r"c: unit 'K' \(K\) cannot be converted to "
                                                 r"'m/s' \(m\*s\^-1\)"):
        conversion(kelvin, ms, "c")
    assert Linear(2.0, 1.0).then(Linear(3.0, -1.0))(5.0) == 3.0 * (2.0 * 5.0 + 1.0) - 1.0


# ----- mappings: two C probes (FMI 2 co-simulation) --------------------------------------
needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")

PROBES = """
[experiment]
stop_time = 0.3
step = 0.1
[components.p1]
fmu = "probe2.fmu"
parameters = { n_in = 3, b_in = false, mode_in = 1 }
[components.p2]
fmu = "probe2.fmu"
[[connections]]
from = "p1.n_out"
to = "p2.n_in"
transformation = { kind = "integer", map = [[6, 10], [0, 0]] }
[[connections]]
from = "p1.b_out"
to = "p2.b_in"
transformation = { kind = "boolean", map = [[true, false], [false, true]] }
[[connections]]
from = "p1.mode_out"
to = "p2.mode_in"
transformation = { kind = "enumeration", map = [["off", "fast"], ["fast", "off"]] }
[[connections]]
from = "p1.x"
to = "p2.u"
transformation = { kind = "linear", factor = 2.0, offset = 0.5 }
"""


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    if compiler() is None:
        pytest.skip("no C compiler on this machine")
    return build_c_fmu("probe2", tmp_path_factory.mktemp("probes"), ("CoSimulation",))


def probes(tmp_path, probe, text=PROBES):
    shutil.copy(probe, tmp_path / "probe2.fmu")
    (tmp_path / "s.toml").write_text(text)
    return tmp_path / "s.toml"


@needs_cc
def test_every_mapping_applies_on_its_connection_in_a_system_file(tmp_path, probe):
    """n: 3 -> 6 -> (6 -> 10) -> 20; b: false -> true -> (true -> false) -> true;
    mode: off -> off -> (off -> fast) -> fast (3); from the first step on (at t = 0 the
    second probe shows its own start values: the master sets inputs when it steps)."""
    assert cosim(["run", str(probes(tmp_path, probe)), "--out", str(tmp_path / "out")]) == 0
    tr = pd.read_csv(tmp_path / "out" / "trace.csv")
    assert tr.loc[0, ["p2.n_out", "p2.b_out", "p2.mode_out"]].tolist() == [0, 1, 1]
    tr = tr.iloc[1:]
    assert (tr["p1.n_out"] == 6).all() and (tr["p2.n_out"] == 20).all()
    assert (tr["p1.b_out"] == 1).all() and (tr["p2.b_out"] == 1).all()
    assert (tr["p1.mode_out"] == 1).all() and (tr["p2.mode_out"] == 3).all()


@needs_cc
def test_export_writes_the_transformations_and_the_ssp_runs_the_same(tmp_path, probe):
    """``cosim export`` writes each transformation as its SSP element; the archive runs to
    the system file's trace, byte for byte."""
    system = probes(tmp_path, probe)
    assert cosim(["run", str(system), "--out", str(tmp_path / "toml")]) == 0
    assert cosim(["export", str(system), "--ssp", str(tmp_path / "s.ssp")]) == 0
    ssd = zipfile.ZipFile(tmp_path / "s.ssp").read("SystemStructure.ssd").decode()
    for element in ("IntegerMappingTransformation", "BooleanMappingTransformation",
                    "EnumerationMappingTransformation", "LinearTransformation"):
        assert f"ssc:{element}" in ssd
    assert cosim(["run", str(tmp_path / "s.ssp"), "--out", str(tmp_path / "ssp")]) == 0
    assert (tmp_path / "ssp" / "trace.csv").read_bytes() == \
        (tmp_path / "toml" / "trace.csv").read_bytes()


@needs_cc
@pytest.mark.parametrize("edit, message", [
    (('kind = "integer", map = [[6, 10], [0, 0]]', 'kind = "integer", map = [[0, 1]]'),
     "connection p1.n_out -> p2.n_in at t=0: 6 has no entry in the mapping (its sources: 0)"),
    (('kind = "boolean"', 'kind = "linear", factor = 2.0 }\n#'),
     "connection p1.b_out -> p2.b_in joins an output of type boolean to an input of type "
     "boolean; its Linear transformation applies to real variables"),
    (('["off", "fast"]', '["off", "warp"]'),
     "connection p1.mode_out -> p2.mode_in: enumeration mapping target 'warp' is not an item "
     "of the input's enumeration (off, slow, fast)"),
    (('kind = "integer"', 'kind = "cubic"'),
     "connections[0].transformation: kind = 'cubic'; expected one of ['linear', 'boolean', "
     "'integer', 'enumeration']"),
    (('[[6, 10], [0, 0]]', '[[6, 10], [6, 0]]'),
     "connections[0].transformation: map has the source 6 twice; expected each source once"),
    (('factor = 2.0', 'factor = 0.0'), "needs a finite factor other than 0"),
    (('factor = 2.0', 'factor = "2"'), "factor = '2'; expected a number"),
    (('map = [[true, false], [false, true]]', 'map = [[1, 0]]'),
     "map = [[1, 0]]; expected a non-empty list of [source, target] pairs of bool values"),
    (('kind = "integer", map', 'kind = "integer", offset = 1, map'),
     "unknown key 'offset' for kind 'integer'; expected ['map']"),
])
def test_bad_transformations_are_one_line(tmp_path, probe, capsys, edit, message):
    text = PROBES.replace(*edit)
    assert text != PROBES
    rc = cosim(["run", str(probes(tmp_path, probe, text)), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 1 and message in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1


def test_a_system_file_table_reads_each_kind():
    assert from_table({"kind": "linear", "factor": 3, "offset": -1}, "w") == Linear(3.0, -1.0)
    assert from_table({"kind": "integer", "map": [[1, 2]]}, "w")(1) == 2
    assert from_table({"kind": "boolean", "map": [[True, False]]}, "w")(True) is False
    assert from_table({"kind": "enumeration", "map": [["a", "b"]]}, "w").names == {"a": "b"}


MAPPED_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="probes"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="top">
    <ssd:Elements>
      <ssd:Component name="p1" source="probe2.fmu">
        <ssd:Connectors>
          <ssd:Connector name="n_out" kind="output"><ssc:Integer/></ssd:Connector>
          <ssd:Connector name="b_out" kind="output"><ssc:Boolean/></ssd:Connector>
          <ssd:Connector name="mode_out" kind="output"><ssc:Enumeration name="Mode"/>
          </ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="p1">
                <ssv:Parameters>
                  <ssv:Parameter name="n_in"><ssv:Integer value="3"/></ssv:Parameter>
                  <ssv:Parameter name="b_in"><ssv:Boolean value="false"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:System name="sub">
        <ssd:Connectors>
          <ssd:Connector name="n" kind="input"><ssc:Integer/></ssd:Connector>
          <ssd:Connector name="b" kind="input"><ssc:Boolean/></ssd:Connector>
          <ssd:Connector name="mode" kind="input"><ssc:Enumeration name="Mode"/>
          </ssd:Connector>
        </ssd:Connectors>
        <ssd:Elements>
          <ssd:Component name="p2" source="probe2.fmu">
            <ssd:Connectors>
              <ssd:Connector name="n_in" kind="input"><ssc:Integer/></ssd:Connector>
              <ssd:Connector name="b_in" kind="input"><ssc:Boolean/></ssd:Connector>
              <ssd:Connector name="mode_in" kind="input"><ssc:Enumeration name="Mode"/>
              </ssd:Connector>
            </ssd:Connectors>
          </ssd:Component>
        </ssd:Elements>
        <ssd:Connections>
          <ssd:Connection startConnector="n" endElement="p2" endConnector="n_in"/>
          <ssd:Connection startConnector="b" endElement="p2" endConnector="b_in"/>
          <ssd:Connection startConnector="mode" endElement="p2" endConnector="mode_in">
            <ssc:EnumerationMappingTransformation>
              <ssc:MapEntry source="off" target="fast"/>
              <ssc:MapEntry source="fast" target="off"/>
            </ssc:EnumerationMappingTransformation>
          </ssd:Connection>
        </ssd:Connections>
      </ssd:System>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="p1" startConnector="n_out" endElement="sub" endConnector="n">
        <ssc:IntegerMappingTransformation>
          <ssc:MapEntry source="6" target="10"/>
        </ssc:IntegerMappingTransformation>
      </ssd:Connection>
      <ssd:Connection startElement="p1" startConnector="b_out" endElement="sub" endConnector="b">
        <ssc:BooleanMappingTransformation>
          <ssc:MapEntry source="true" target="false"/>
          <ssc:MapEntry source="false" target="true"/>
        </ssc:BooleanMappingTransformation>
      </ssd:Connection>
      <ssd:Connection startElement="p1" startConnector="mode_out" endElement="sub"
                      endConnector="mode"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0" stopTime="0.3"/>
</ssd:SystemStructureDescription>
"""


@needs_cc
def test_an_ssd_written_by_hand_maps_through_a_subsystem(tmp_path, probe):
    """The three mappings as another tool writes them, two on the outer connections and the
    enumeration one inside the subsystem: n 3 -> 6 -> 10 -> 20, b false -> true -> false ->
    true, mode off -> off -> fast."""
    shutil.copy(probe, tmp_path / "probe2.fmu")
    (tmp_path / "probes.ssd").write_text(MAPPED_SSD)
    assert cosim(["run", str(tmp_path / "probes.ssd"), "--out", str(tmp_path / "out"),
                  "--step", "0.1"]) == 0
    tr = pd.read_csv(tmp_path / "out" / "trace.csv").iloc[1:]
    assert (tr["sub/p2.n_out"] == 20).all() and (tr["sub/p2.b_out"] == 1).all()
    assert (tr["sub/p2.mode_out"] == 3).all()
