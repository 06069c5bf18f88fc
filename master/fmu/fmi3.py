"""FMI 3.0 components over fmpy's :class:`fmpy.fmi3.FMU3Slave` and :class:`fmpy.fmi3.FMU3Model`.

Array variables become one port per element, ``name[1]`` .. ``name[n]``; the accessors pass
``nValues``, the total number of elements of the value references in one call.
"""

from __future__ import annotations

import ctypes

from fmpy import fmi3
from fmpy.fmi1 import FMICallException

from master.fmu.access import accessor, bound
from master.fmu.base import FMUComponent
from master.fmu.exchange import ModelExchange


class FMI3Component(FMUComponent):
    """What FMI 3.0 Co-Simulation and Model Exchange share."""

    enumeration_suffix = "Int64"

    def _instantiate(self):
        def log_message(env, status, category, message):
            self._on_log(status, category, message)

        cls = fmi3.FMU3Slave if self.interface == "CoSimulation" else fmi3.FMU3Model
        slave = cls(guid=self.md.guid, unzipDirectory=self._unzipdir,
                    modelIdentifier=self._model_identifier(), instanceName=self.name)
        slave.instantiate(loggingOn=self.fmu_log, logMessage=log_message)
        return slave

    def _initialize(self, t0: float) -> None:
        self._call("fmi3EnterInitializationMode", self._slave.enterInitializationMode,
                   startTime=t0)
        self._call("fmi3ExitInitializationMode", self._slave.exitInitializationMode)

    def _accessor(self, suffix, vrs, n, write):
        return accessor(self._slave, "fmi3", suffix, vrs, n, write=write, n_values=True,
                        label=self.name)


class FMI3Slave(FMI3Component):
    """An FMI 3.0 Co-Simulation FMU; ``terminateSimulation`` from ``fmi3DoStep`` ends the run
    at ``lastSuccessfulTime``."""

    interface = "CoSimulation"

    def _instantiate(self):
        slave = super()._instantiate()
        self._t, self._h = ctypes.c_double(), ctypes.c_double()
        self._terminate, self._last = ctypes.c_bool(), ctypes.c_double()
        event, early = ctypes.c_bool(), ctypes.c_bool()
        self._do_step = bound(slave, "fmi3DoStep", ctypes.c_void_p(slave.component), self._t,
                              self._h, ctypes.c_bool(True), ctypes.byref(event),
                              ctypes.byref(self._terminate), ctypes.byref(early),
                              ctypes.byref(self._last))
        self._keep = (event, early)
        return slave

    def _step(self, t: float, h: float) -> float | None:
        self._t.value, self._h.value = t, h
        try:
            self._do_step()
        except FMICallException as e:
            raise self.failure(str(e).rstrip(".")) from None
        return self._last.value if self._terminate.value else None


class FMI3Model(ModelExchange, FMI3Component):
    """An FMI 3.0 Model Exchange FMU, integrated within each communication step."""

    def _update_discrete(self):
        return self._slave.updateDiscreteStates()

    def _sizes(self) -> tuple[int, int]:
        return self._slave.getNumberOfContinuousStates(), self._slave.getNumberOfEventIndicators()

    @property
    def _derivatives(self):
        return self._slave.getContinuousStateDerivatives
