r"""Model Exchange FMUs as co-simulation components: integrated within each communication step.

Over a step from ``t`` to ``t + h`` the inputs are held (zero-order hold, as for every
component) and the FMU's state is integrated by a solver fmpy provides, stopping at state
events (zero crossings of the event indicators, located by the solver), time events (the
FMU's ``nextEventTime``) and step events (``completedIntegratorStep``), where the FMU's event
iteration runs before integration resumes. It is the loop of fmpy's own ``simulateME``, cut
at communication points, so a run matches ``simulate_fmu(fmi_type="ModelExchange")`` on the
same grid and solver settings.

Solvers: ``"cvode"`` (fmpy's SUNDIALS CVODE bindings, BDF with root finding; ``rtol`` and
``max_step`` settable) and ``"euler"`` (fmpy's explicit Euler, fixed sub-steps of ``max_step``,
default one per communication step; events located at the end of a sub-step).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from fmpy.fmi1 import FMICallException

from master.component import Value
from master.errors import ConfigurationError, FMUError

SOLVERS = ("cvode", "euler")


class _HeldInputs:
    """What fmpy's solvers call between steps: nothing to do, the inputs are held."""

    def apply(self, *args, **kwargs) -> None:
        """Inputs are set by the master at communication points."""


class ModelExchange:
    """Mixin for the Model Exchange component of one FMI version.

    The version class supplies ``_initialize`` (up to leaving initialization mode),
    ``_update_discrete()`` (one call of the event update, fmpy's 6-tuple) and
    ``_derivatives`` (fmpy's bound derivative getter).
    """

    interface = "ModelExchange"

    def configure(self, solver: str = "cvode", rtol: float = 1e-5,
                  max_step: float | None = None) -> None:
        """Solver settings (see the module docstring).

        Raises
        ------
        ConfigurationError
            For an unknown solver, ``rtol`` not in (0, 1), ``max_step`` not > 0.
        """
        problems = []
        if solver not in SOLVERS:
            problems.append(f"FMU {self.label}: solver {solver!r} is unknown; expected one of "
                            f"{list(SOLVERS)}")
        if isinstance(rtol, bool) or not isinstance(rtol, int | float) or not 0 < rtol < 1:
            problems.append(f"FMU {self.label}: rtol {rtol!r} is invalid; expected a number in "
                            "(0, 1)")
        if max_step is not None and (isinstance(max_step, bool)
                                     or not isinstance(max_step, int | float)
                                     or not max_step > 0):
            problems.append(f"FMU {self.label}: max_step {max_step!r} is invalid; expected a "
                            "number > 0")
        if problems:
            raise ConfigurationError(problems)
        self.solver_name, self.rtol, self.max_step = solver, float(rtol), max_step
        self._discrete_inputs = {n for n, el in self.elements.items()
                                 if el.causality == "input" and el.variability != "continuous"}
        self._continuous = False  # in Continuous-Time Mode: discrete inputs need Event Mode
        self._terminated_in_event = False
        self._last_discrete: dict = {}

    def _initialize(self, t0: float) -> None:
        super()._initialize(t0)
        self._clock = t0
        try:
            if self._event_iteration():
                raise self.failure("the FMU asked to terminate during its initial event "
                                   "update")
            self._slave.enterContinuousTimeMode()
            self._continuous = True
            self._solver = self._make_solver(t0)
        except FMICallException as e:
            raise self.failure(str(e).rstrip(".")) from None
        self._last_discrete = {n: self.start_values[n] for n in self._discrete_inputs
                               if n in self.start_values}

    def _make_solver(self, t0: float):
        s = self._slave
        nx, nz = self._sizes()
        args = dict(nx=nx, nz=nz, get_x=s.getContinuousStates, set_x=s.setContinuousStates,
                    get_dx=self._derivatives, get_z=s.getEventIndicators, input=_HeldInputs())
        if self.solver_name == "euler":
            from fmpy.simulation import ForwardEuler

            return ForwardEuler(**args)
        from fmpy.sundials import CVodeSolver

        return CVodeSolver(get_nominals=s.getNominalsOfContinuousStates, set_time=s.setTime,
                           startTime=t0, maxStep=self.max_step or math.inf,
                           relativeTolerance=self.rtol, **args)

    def _sizes(self) -> tuple[int, int]:
        return self.md.numberOfContinuousStates, self.md.numberOfEventIndicators

    def _event_iteration(self) -> bool:
        """Run the FMU's event update until it settles; whether it asked to terminate."""
        needed, terminate = True, False
        while needed and not terminate:
            needed, terminate, _, _, defined, next_time = self._update_discrete()
        self._next_event = next_time if defined else None
        return bool(terminate)

    def set_inputs(self, values: Mapping[str, Value]) -> None:
        """Set inputs; a change of a discrete input is an event (FMI: set in Event Mode)."""
        changed = [n for n in self._discrete_inputs.intersection(values)
                   if self._last_discrete.get(n) != values[n]]
        if not changed or not self._continuous:
            super().set_inputs(values)
            return
        try:
            self._slave.enterEventMode()
            super().set_inputs(values)
            self._last_discrete.update({n: values[n] for n in changed})
            self._terminated_in_event = self._event_iteration()
            self._slave.enterContinuousTimeMode()
            self._solver.reset(self._clock)
        except FMICallException as e:
            raise self.failure(str(e).rstrip(".")) from None

    def _step(self, t: float, h: float) -> float | None:
        if self._terminated_in_event:
            return t
        target = t + h
        time = t
        try:
            while time < target and not math.isclose(time, target, rel_tol=1e-12,
                                                     abs_tol=1e-15):
                tnext = target
                if self._next_event is not None and self._next_event < tnext:
                    tnext = self._next_event
                if self.solver_name == "euler" and self.max_step is not None:
                    tnext = min(tnext, time + self.max_step)
                state_event, _, time = self._solver.step(time, tnext)
                self._slave.setTime(time)
                self._clock = time
                step_event = False
                if self.md.modelExchange.needsCompletedIntegratorStep:
                    step_event, terminate = self._slave.completedIntegratorStep()
                    if terminate:
                        return time
                time_event = self._next_event is not None and math.isclose(
                    time, self._next_event, rel_tol=1e-12, abs_tol=1e-15)
                if state_event or time_event or step_event:
                    self._slave.enterEventMode()
                    if self._event_iteration():
                        return time
                    self._slave.enterContinuousTimeMode()
                    self._solver.reset(time)
        except FMICallException as e:
            raise self.failure(str(e).rstrip(".")) from None
        except RuntimeError as e:  # CVode's failures
            raise FMUError(f"FMU {self.label}: {e} at t={time:g}{self.log_tail()}") from None
        self._clock = target
        return None
