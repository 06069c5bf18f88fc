"""FMI 3.0 Co-Simulation component, through fmpy's :class:`fmpy.fmi3.FMU3Slave`.

Array variables become one port per element, ``name[1]`` .. ``name[n]``.
"""

from __future__ import annotations

import math

from fmpy.fmi3 import FMU3Slave

from master.errors import FMUError
from master.fmu import FMUComponent

_INTEGERS = ("Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")


class FMI3Component(FMUComponent):
    """An FMI 3.0 Co-Simulation FMU (see :class:`~master.fmu.FMUComponent`)."""

    TYPES = {"Float64": ("real", "Float64"), "Float32": ("real", "Float32"),
             "Boolean": ("boolean", "Boolean"), "Enumeration": ("integer", "Int64"),
             "String": ("string", "String"), "Binary": ("binary", "Binary"),
             "Clock": ("clock", "Clock"), **{t: ("integer", t) for t in _INTEGERS}}

    def _size(self, variable) -> int | None:
        dims = getattr(variable, "dimensions", None) or []
        if not dims:
            return None
        sizes = []
        for d in dims:
            if d.start is not None:
                sizes.append(int(d.start))
            else:  # size given by a structural parameter
                sizes.append(int(d.variable.start))
        return math.prod(sizes)

    def _get(self, suffix: str, vrs: list[int], n: int) -> list:
        return self._call("fmi3Get" + suffix, getattr(self._slave, "get" + suffix), vrs,
                          nValues=n)

    def _instantiate(self, t0: float):
        slave = FMU3Slave(guid=self.md.guid, unzipDirectory=self._unzipdir,
                          modelIdentifier=self.md.coSimulation.modelIdentifier,
                          instanceName=self.name)
        slave.instantiate(loggingOn=False)
        return slave

    def _initialize(self, t0: float) -> None:
        self._call("fmi3EnterInitializationMode", self._slave.enterInitializationMode,
                   startTime=t0)
        self._call("fmi3ExitInitializationMode", self._slave.exitInitializationMode)

    def _step(self, t: float, h: float) -> None:
        result = self._call("fmi3DoStep", self._slave.doStep, currentCommunicationPoint=t,
                            communicationStepSize=h)
        terminate = result[1] if isinstance(result, tuple) else False
        if terminate:
            raise FMUError(f"FMU {self.label}: fmi3DoStep asked to terminate at t={t:g}")
