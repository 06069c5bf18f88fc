"""Sources of small FMUs built inside the tests (pythonfmu for FMI 2.0, pythonfmu3 for FMI 3.0).

Each has behaviour whose answer is known in closed form; none is shaped by the project's code.
"""

CLOCK = '''
from pythonfmu import Fmi2Slave, Fmi2Causality, Fmi2Variability, Real, Integer, Boolean


class Clock(Fmi2Slave):
    """y = rate t, n = number of steps taken, odd = n is odd."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.rate, self.y, self.n, self.odd = 1.0, 0.0, 0, False
        self.register_variable(Real("rate", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.register_variable(Integer("n", causality=Fmi2Causality.output,
                                variability=Fmi2Variability.discrete))
        self.register_variable(Boolean("odd", causality=Fmi2Causality.output,
                                variability=Fmi2Variability.discrete))

    def do_step(self, current_time, step_size):
        self.y = self.rate * (current_time + step_size)
        self.n += 1
        self.odd = self.n % 2 == 1
        return True
'''

INTEGRATOR = '''
from pythonfmu import Fmi2Slave, Fmi2Causality, Fmi2Variability, Real, Integer, Boolean


class Integrator(Fmi2Slave):
    """Over each step, with its inputs held: x += k u h, msum += m, flags += flag."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k, self.u, self.m, self.flag = 1.0, 0.0, 0, False
        self.x, self.msum, self.flags = 0.0, 0, 0
        self.register_variable(Real("k", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Integer("m", causality=Fmi2Causality.input,
                                variability=Fmi2Variability.discrete))
        self.register_variable(Boolean("flag", causality=Fmi2Causality.input,
                                variability=Fmi2Variability.discrete))
        self.register_variable(Real("x", causality=Fmi2Causality.output))
        self.register_variable(Integer("msum", causality=Fmi2Causality.output,
                                variability=Fmi2Variability.discrete))
        self.register_variable(Integer("flags", causality=Fmi2Causality.output,
                                variability=Fmi2Variability.discrete))

    def do_step(self, current_time, step_size):
        self.x += self.k * self.u * step_size
        self.msum += self.m
        self.flags += int(self.flag)
        return True
'''

FAULTY = '''
from pythonfmu import Fmi2Slave, Fmi2Causality, Fmi2Variability, Real, Integer


class Faulty(Fmi2Slave):
    """y = t. doStep fails from t_fail on: mode 0 returns False (fmi2Discard), mode 1 raises
    (the FMU reports an error). h_ok > 0: any other communication step is refused."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.t_fail, self.mode, self.h_ok, self.y = 1e9, 0, 0.0, 0.0
        self.register_variable(Real("t_fail", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Integer("mode", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.tunable))
        self.register_variable(Real("h_ok", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        if self.h_ok > 0 and abs(step_size - self.h_ok) > 1e-12:
            return False
        if current_time >= self.t_fail - 1e-12:
            if self.mode == 1:
                raise RuntimeError("model blew up")
            return False
        self.y = current_time + step_size
        return True
'''

ARRAY3 = '''
import numpy as np
from pythonfmu3 import (Fmi3Slave, Fmi3Causality, Fmi3Variability, Float64, Int32, Boolean,
                        Dimension)


class Array3(Fmi3Slave):
    """Over each step, inputs held: x[i] += k u[i] h (three elements); count = steps taken;
    big = x[1] > 0.5."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 1.0
        self.u = np.zeros(3)
        self.x = np.zeros(3)
        self.count, self.big = 0, False
        dim = [Dimension(start="3")]
        self.register_variable(Float64("k", causality=Fmi3Causality.parameter,
                                       variability=Fmi3Variability.tunable))
        # own setter: pythonfmu3 0.3's default one calls np.reshape(newshape=...), gone in
        # numpy 2.4
        self.register_variable(Float64("u", causality=Fmi3Causality.input, dimensions=dim,
                                       setter=lambda v: setattr(self, "u", np.asarray(v))))
        self.register_variable(Float64("x", causality=Fmi3Causality.output, dimensions=dim))
        self.register_variable(Int32("count", causality=Fmi3Causality.output))
        self.register_variable(Boolean("big", causality=Fmi3Causality.output))

    def do_step(self, current_time, step_size):
        self.x = self.x + self.k * self.u * step_size
        self.count += 1
        self.big = bool(self.x[0] > 0.5)
        return True
'''

MECH = '''
from pythonfmu import Fmi2Slave, Fmi2Causality, Fmi2Variability, Real


class Mech(Fmi2Slave):
    """Variables named as Modelica exports them (dots and brackets): body.frame_a.v[1] =
    body.rate t; over each step, with its input held, body.x += body.frame_b.f[1] h."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.values = {"body.rate": 1.0, "body.frame_a.v[1]": 0.0, "body.frame_b.f[1]": 0.0,
                       "body.x": 0.0}
        for name, causality in (("body.rate", Fmi2Causality.parameter),
                                ("body.frame_a.v[1]", Fmi2Causality.output),
                                ("body.frame_b.f[1]", Fmi2Causality.input),
                                ("body.x", Fmi2Causality.output)):
            extra = {"variability": Fmi2Variability.tunable} \
                if causality == Fmi2Causality.parameter else {}
            self.register_variable(Real(
                name, causality=causality, getter=lambda n=name: self.values[n],
                setter=lambda v, n=name: self.values.__setitem__(n, v), **extra))

    def do_step(self, current_time, step_size):
        v = self.values
        v["body.x"] += v["body.frame_b.f[1]"] * step_size
        v["body.frame_a.v[1]"] = v["body.rate"] * (current_time + step_size)
        return True
'''

#: Mech with names holding spaces (SSP and FMI allow any name): "front wheel.v[1]" and
#: "drive shaft.f[1]".
SPACED = MECH.replace("class Mech", "class Spaced").replace(
    "body.frame_a.v[1]", "front wheel.v[1]").replace("body.frame_b.f[1]", "drive shaft.f[1]")

FMI2 = {"Clock": CLOCK, "Integrator": INTEGRATOR, "Faulty": FAULTY, "Mech": MECH,
        "Spaced": SPACED}
FMI3 = {"Array3": ARRAY3}
