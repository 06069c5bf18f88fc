"""FMI 2.0 components over fmpy's :class:`fmpy.fmi2.FMU2Slave` and :class:`fmpy.fmi2.FMU2Model`.

The FMU's log messages reach :meth:`FMUComponent._on_log` through fmpy's logger proxy (which
formats the variadic message in C).
"""

from __future__ import annotations

import ctypes
from ctypes import byref

from fmpy import fmi2
from fmpy.fmi1 import FMICallException

from master.fmu.access import accessor, bound
from master.fmu.base import FMUComponent
from master.fmu.exchange import ModelExchange

#: Log categories that carry warnings and errors only.
STATUS_CATEGORIES = ("logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal")


class FMI2Component(FMUComponent):
    """What FMI 2.0 Co-Simulation and Model Exchange share."""

    enumeration_suffix = "Integer"
    _fmpy_class = fmi2.FMU2Slave

    def _instantiate(self):
        def logger(env, instance, status, category, message):
            self._on_log(status, category, message)

        callbacks = fmi2.fmi2CallbackFunctions()
        self._logger = fmi2.fmi2CallbackLoggerTYPE(logger)
        callbacks.logger = self._logger
        callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmi2.calloc)
        callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmi2.free)
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(byref(callbacks))
        self._callbacks = callbacks  # keep the C callbacks alive as long as the instance
        slave = self._fmpy_class(guid=self.md.guid, unzipDirectory=self._unzipdir,
                                 modelIdentifier=self._model_identifier(),
                                 instanceName=self.name)
        # logging on while instantiating (a failure there can only be told by the log), then,
        # without --fmu-log, only the status categories the FMU declares (the names FMI 3
        # standardizes, which FMI 2 exporters such as pythonfmu and Dymola use), so that a
        # failure can quote the FMU's own error message
        slave.instantiate(callbacks=callbacks, loggingOn=True)
        if not self.fmu_log:
            status = [c.name for c in self.md.logCategories if c.name in STATUS_CATEGORIES]
            try:
                slave.setDebugLogging(fmi2.fmi2True if status else fmi2.fmi2False, status)
            except FMICallException:
                pass  # logging is a courtesy: an FMU that refuses it still runs
        return slave

    def _initialize(self, t0: float) -> None:
        self._call("fmi2SetupExperiment", self._slave.setupExperiment, startTime=t0)
        self._call("fmi2EnterInitializationMode", self._slave.enterInitializationMode)
        self._call("fmi2ExitInitializationMode", self._slave.exitInitializationMode)

    def _accessor(self, suffix, vrs, n, write):
        return accessor(self._slave, "fmi2", suffix, vrs, n, write=write, n_values=False,
                        label=self.name)


class FMI2Slave(FMI2Component):
    """An FMI 2.0 Co-Simulation FMU.

    ``fmi2DoStep`` returning ``fmi2Discard`` with ``fmi2Terminated`` true is the FMU ending
    the simulation itself: :meth:`do_step` returns ``fmi2LastSuccessfulTime``; unless the FMU
    logged an error in that call, which makes it a refused step, a failure (pythonfmu reports
    every refused step as terminated).
    """

    interface = "CoSimulation"

    def _instantiate(self):
        slave = super()._instantiate()
        self._t, self._h = ctypes.c_double(), ctypes.c_double()
        self._do_step = bound(slave, "fmi2DoStep", ctypes.c_void_p(slave.component), self._t,
                              self._h, ctypes.c_int(fmi2.fmi2True))
        return slave

    def _step(self, t: float, h: float) -> float | None:
        s = self._slave
        self._t.value, self._h.value = t, h
        errors = self.errors_logged
        try:
            self._do_step()
        except FMICallException as e:
            if (getattr(e, "status", None) == fmi2.fmi2Discard and self._terminated()
                    and self.errors_logged == errors):
                try:
                    return s.getRealStatus(fmi2.fmi2LastSuccessfulTime)
                except FMICallException:
                    return t
            raise self.failure(str(e).rstrip(".")) from None
        return None

    def _terminated(self) -> bool:
        try:
            return self._slave.getBooleanStatus(fmi2.fmi2Terminated)
        except FMICallException:
            return False


class FMI2Model(ModelExchange, FMI2Component):
    """An FMI 2.0 Model Exchange FMU, integrated within each communication step."""

    _fmpy_class = fmi2.FMU2Model

    def _update_discrete(self):
        return self._slave.newDiscreteStates()

    @property
    def _derivatives(self):
        return self._slave.getDerivatives
