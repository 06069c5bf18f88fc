"""FMI 1.0 components over fmpy's :class:`fmpy.fmi1.FMU1Slave` and :class:`fmpy.fmi1.FMU1Model`.

FMI 1.0 differs from 2.0 where the master meets it:

- every function carries the model identifier (``Probe1_fmiGetReal``); a ``Boolean`` is a C
  ``char``;
- a variable may be a ``negatedAlias`` of another (its value is minus the other's, a
  Boolean's its negation), which fmpy reads as a plain alias: the negated names are read from
  the model description and their values negated both ways;
- Co-Simulation has no ``terminated`` status: ``fmiDoStep`` returning ``fmiDiscard`` is the
  FMU ending the simulation at ``fmiLastSuccessfulTime`` (unless it logged an error in that
  call, which makes it a refused step);
- Model Exchange has no event and continuous-time modes: ``fmiInitialize`` returns the first
  event information and ``fmiEventUpdate`` iterates; the shared integration loop
  (:mod:`~master.fmu.exchange`) runs over :class:`FMU1ModelModes`, fmpy's model with those modes as
  no-ops.
"""

from __future__ import annotations

import ctypes
import zipfile
from collections.abc import Mapping
from ctypes import byref

import lxml.etree as etree
from fmpy import fmi1
from fmpy.fmi1 import FMICallException

from master.component import Value
from master.fmu.access import accessor, bound
from master.fmu.base import FMUComponent
from master.fmu.exchange import ModelExchange

#: FMI 1.0's status kind of ``fmiGetRealStatus`` for the last successful time.
LAST_SUCCESSFUL_TIME = 2


def negated_aliases(path) -> set[str]:
    """The names the FMU's model description declares ``alias="negatedAlias"``.

    Parameters
    ----------
    path : path-like
        The ``.fmu``.
    """
    with zipfile.ZipFile(path) as z:
        root = etree.fromstring(z.read("modelDescription.xml"),
                                etree.XMLParser(resolve_entities=False, no_network=True))
    return {v.get("name") for v in root.iter("ScalarVariable")
            if v.get("alias") == "negatedAlias"}


def _negated(value: Value) -> Value:
    return not value if isinstance(value, bool) else -value


class FMI1Component(FMUComponent):
    """What FMI 1.0 Co-Simulation and Model Exchange share."""

    enumeration_suffix = "Integer"
    _fmpy_class = fmi1.FMU1Slave

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        #: Ports that are negated aliases of their value reference's variable.
        self.negated = negated_aliases(self.path) & set(self.elements)

    def _instantiate(self):
        def logger(component, instance, status, category, message):
            self._on_log(status, category, message)

        callbacks = fmi1.fmi1CallbackFunctions()
        self._logger = fmi1.fmi1CallbackLoggerTYPE(logger)
        callbacks.logger = self._logger
        callbacks.allocateMemory = fmi1.fmi1CallbackAllocateMemoryTYPE(fmi1.calloc)
        callbacks.freeMemory = fmi1.fmi1CallbackFreeMemoryTYPE(fmi1.free)
        callbacks.stepFinished = fmi1.fmi1StepFinishedTYPE()
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(byref(callbacks))
        self._callbacks = callbacks  # keep the C callbacks alive as long as the instance
        slave = self._fmpy_class(guid=self.md.guid, unzipDirectory=self._unzipdir,
                                 modelIdentifier=self._model_identifier(),
                                 instanceName=self.name)
        slave.instantiate(functions=callbacks, loggingOn=self.fmu_log)
        if not slave.component:
            raise self.failure("fmiInstantiate returned no instance")
        return slave

    def _accessor(self, suffix, vrs, n, write):
        return accessor(self._slave, "fmi1", suffix, vrs, n, write=write, n_values=False,
                        label=self.name, symbol=f"{self._model_identifier()}_fmi")

    def set_inputs(self, values: Mapping[str, Value]) -> None:
        """Set values by port name, a negated alias's negated."""
        if self.negated.intersection(values):
            values = {n: _negated(v) if n in self.negated else v for n, v in values.items()}
        super().set_inputs(values)

    def get_outputs(self) -> dict[str, Value]:
        """Every output (and watched variable), a negated alias's negated."""
        out = super().get_outputs()
        for n in self.negated.intersection(out):
            out[n] = _negated(out[n])
        return out


class FMI1Slave(FMI1Component):
    """An FMI 1.0 Co-Simulation FMU (``CoSimulation_StandAlone`` or ``_Tool``)."""

    interface = "CoSimulation"

    def _instantiate(self):
        slave = super()._instantiate()
        self._t, self._h = ctypes.c_double(), ctypes.c_double()
        self._do_step = bound(slave, f"{self._model_identifier()}_fmiDoStep",
                              ctypes.c_void_p(slave.component), self._t, self._h,
                              ctypes.c_char(fmi1.fmi1True))
        return slave

    def _initialize(self, t0: float) -> None:
        self._call("fmiInitializeSlave", self._slave.initialize, tStart=t0)

    def _step(self, t: float, h: float) -> float | None:
        self._t.value, self._h.value = t, h
        errors = self.errors_logged
        try:
            self._do_step()
        except FMICallException as e:
            if getattr(e, "status", None) == fmi1.fmi1Discard and self.errors_logged == errors:
                try:
                    reached = self._slave.getRealStatus(LAST_SUCCESSFUL_TIME)
                except FMICallException:
                    return t
                return float(getattr(reached, "value", reached))  # fmpy 1.0: a c_double
            raise self.failure(str(e).rstrip(".")) from None
        return None


class FMU1ModelModes(fmi1.FMU1Model):
    """fmpy's FMI 1.0 model with the calls of :class:`~master.fmu.exchange.ModelExchange`:
    FMI 1.0 has no event or continuous-time mode (no-ops), and its integrator step returns
    whether to update events, never a termination. (fmpy binds a class's FMI functions by
    the prefix of its name: it starts with ``FMU1``.)"""

    def enterEventMode(self) -> None:
        """FMI 1.0 has no event mode."""

    def enterContinuousTimeMode(self) -> None:
        """FMI 1.0 has no continuous-time mode."""

    def getNominalsOfContinuousStates(self, x, size):
        """``fmiGetNominalContinuousStates``."""
        return self.getNominalContinuousStates(x, size)

    def completedIntegratorStep(self) -> tuple[bool, bool]:
        """``(callEventUpdate, False)``."""
        return super().completedIntegratorStep(), False


class _ModelStart(FMI1Component):
    """FMI 1.0 Model Exchange up to its first event information (``fmiInitialize``)."""

    _fmpy_class = FMU1ModelModes

    def _initialize(self, t0: float) -> None:
        self._call("fmiSetTime", self._slave.setTime, t0)
        self._first = self._call("fmiInitialize", self._slave.initialize)


class FMI1Model(ModelExchange, _ModelStart):
    """An FMI 1.0 Model Exchange FMU, integrated within each communication step."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # FMI 1.0 calls fmiCompletedIntegratorStep after every step; fmpy reads FMI 2's
        # attribute for it, which a 1.0 description lacks
        self.md.modelExchange.needsCompletedIntegratorStep = True

    def _update_discrete(self):
        """One event update as FMI 2's 6-tuple: ``(needed, terminate, nominals changed,
        values changed, next time defined, next time)``; the first is ``fmiInitialize``'s."""
        first, self._first = getattr(self, "_first", None), None
        converged, refs, values, terminate, upcoming, next_time = \
            first if first is not None else self._slave.eventUpdate()
        return not converged, terminate, refs, values, upcoming, next_time

    @property
    def _derivatives(self):
        return self._slave.getDerivatives
