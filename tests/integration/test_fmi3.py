"""An FMI 3.0 Co-Simulation FMU built here with pythonfmu3, beside an FMI 2.0 one."""

import numpy as np
import pytest

from master import Settings, System, load_fmu, run

SOURCE = '''
from pythonfmu3 import Fmi3Slave, Fmi3Causality, Fmi3Variability, Float64, Int32


class Decay3(Fmi3Slave):
    """y(k+1) = y + h (k u - y) (forward Euler); n counts the steps."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k, self.u, self.y, self.n = 2.0, 1.0, 0.0, 0
        self.register_variable(Float64("k", causality=Fmi3Causality.parameter,
                                       variability=Fmi3Variability.tunable))
        self.register_variable(Float64("u", causality=Fmi3Causality.input))
        self.register_variable(Float64("y", causality=Fmi3Causality.output))
        self.register_variable(Int32("n", causality=Fmi3Causality.output))

    def do_step(self, current_time, step_size):
        self.y = self.y + step_size * (self.k * self.u - self.y)
        self.n += 1
        return True
'''


@pytest.fixture(scope="module")
def decay3(tmp_path_factory):
    pytest.importorskip("pythonfmu3")
    from pythonfmu3.builder import FmuBuilder

    d = tmp_path_factory.mktemp("fmi3")
    (d / "Decay3.py").write_text(SOURCE)
    return FmuBuilder.build_FMU(d / "Decay3.py", dest=d)


def test_fmi3_fmu_matches_closed_form_and_feeds_an_fmi2_fmu(decay3, quarter_car_fmu):
    """y_k = 3 (1 - 0.9^k) for k = 3, u = 1, h = 0.1; its Float64 output drives the FMI 2
    plant's actuator input, its Int32 output is recorded as an integer."""
    d = load_fmu("d", decay3, {"k": 3.0, "u": 1.0})
    plant = load_fmu("plant", quarter_car_fmu, {"w": 0.0})
    res = run(System([d, plant], [("d.y", "plant.u")]),
              Settings(stop_time=1.0, step=0.1, algorithm="jacobi"))
    k = np.arange(11)
    np.testing.assert_allclose(res.trace["d.y"], 3 * (1 - 0.9 ** k), rtol=1e-12)
    assert res.trace["d.n"].tolist() == list(range(11))
    assert type(d).__name__ == "FMI3Slave" and d.outputs["n"].type == "integer"
    assert abs(res.trace["plant.x3"].iloc[-1]) > 0  # the force reached the FMI 2 plant


def test_integer_output_cannot_feed_a_boolean_or_unknown_input(decay3):
    from master import ConfigurationError, PythonSlave

    class Sink(PythonSlave):
        def __init__(self, name):
            super().__init__(name, inputs=["flag"])
            from master.component import Port

            self.inputs["flag"] = Port("flag", "boolean")

        def do_step(self, t, h):
            pass

        def get_outputs(self):
            return {}

    with pytest.raises(ConfigurationError, match="output of type integer to an input of type b"):
        System([load_fmu("d", decay3), Sink("s")], [("d.n", "s.flag"), ("d.y", "d.u")])
