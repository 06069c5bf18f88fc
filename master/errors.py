"""Every exception the master raises; each subclasses a built-in so callers can catch broadly."""


class MasterError(Exception):
    """Base of the master's errors that are the user's to fix (exit non-zero, no traceback)."""


class ConfigurationError(MasterError, ValueError):
    """A system, connection or component configuration is wrong; lists every problem found."""

    def __init__(self, problems: list[str] | str):
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        if len(self.problems) == 1:
            message = self.problems[0]
        else:
            message = f"{len(self.problems)} problems:\n" + "\n".join(
                f"  - {p}" for p in self.problems)
        super().__init__(message)


class FMUError(MasterError, RuntimeError):
    """An FMU could not be loaded or one of its FMI calls failed.

    The message names the FMU, the FMI function, its status, and the time where known,
    e.g. ``"plant (QuarterCar.fmu): fmi2DoStep failed with status 3 (error) at t=0.5"``.
    """


class StepError(MasterError, RuntimeError):
    """A component failed or produced a non-finite value during a run.

    Attributes
    ----------
    component : str
        Name of the component.
    time : float
        Communication point at which it failed.
    """

    def __init__(self, message: str, component: str, time: float):
        super().__init__(message)
        self.component = component
        self.time = time


class WriteError(MasterError, OSError):
    """A file the master writes could not be written (a full disk, a file size limit): the
    message names the file, the reason and where the part written so far is kept."""


class InterruptError(BaseException):
    """A run or a command was stopped by SIGINT or SIGTERM.

    Like :class:`KeyboardInterrupt` it is not an :class:`Exception`: a library's ``except
    Exception`` (cvxpy's solver imports, a variant's design) neither swallows nor rewraps it.

    Attributes
    ----------
    signum : int
        The signal; :attr:`exit_code` is ``128 + signum`` (130 for SIGINT, 143 for SIGTERM).
    """

    def __init__(self, signum: int, message: str | None = None):
        import signal

        self.signum = signum
        self.signal_name = signal.Signals(signum).name
        self.exit_code = 128 + signum
        super().__init__(message or f"interrupted ({self.signal_name})")
