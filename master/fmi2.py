"""FMI 2.0 Co-Simulation component, through fmpy's :class:`fmpy.fmi2.FMU2Slave`."""

from __future__ import annotations

from fmpy.fmi2 import FMU2Slave

from master.errors import FMUError
from master.fmu import FMUComponent


class FMI2Component(FMUComponent):
    """An FMI 2.0 Co-Simulation FMU (see :class:`~master.fmu.FMUComponent`)."""

    TYPES = {"Real": ("real", "Real"), "Integer": ("integer", "Integer"),
             "Enumeration": ("integer", "Integer"), "Boolean": ("boolean", "Boolean"),
             "String": ("string", "String")}

    def _instantiate(self, t0: float):
        slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self._unzipdir,
                          modelIdentifier=self.md.coSimulation.modelIdentifier,
                          instanceName=self.name)
        slave.instantiate(loggingOn=False)
        return slave

    def _initialize(self, t0: float) -> None:
        self._call("fmi2SetupExperiment", self._slave.setupExperiment, startTime=t0)
        self._call("fmi2EnterInitializationMode", self._slave.enterInitializationMode)
        self._call("fmi2ExitInitializationMode", self._slave.exitInitializationMode)

    def _step(self, t: float, h: float) -> None:
        status = self._call("fmi2DoStep", self._slave.doStep, currentCommunicationPoint=t,
                            communicationStepSize=h)
        if status not in (None, 0, 1):
            raise FMUError(f"FMU {self.label}: fmi2DoStep returned status {status} at t={t:g}")
