"""Every exception of :mod:`orftpc_cosim`; each subclasses a built-in so callers can catch broadly.
"""


class OrftpcError(Exception):
    """Base of the errors that are the user's to fix (the CLI exits 1 without a traceback)."""


class ScenarioError(OrftpcError, ValueError):
    """A scenario file is wrong: unknown key, wrong type, bad value. Lists every problem.

    Parameters
    ----------
    problems : str or list of str
        Every problem.
    source : str
        The file or table they are in.
    """

    def __init__(self, problems: list[str] | str, source: str = "scenario"):
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        n = len(self.problems)
        head = f"{source}: " if n == 1 else f"{source}: {n} problems:\n  - "
        super().__init__(head + "\n  - ".join(self.problems))


class DimensionError(OrftpcError, ValueError):
    """A matrix argument has the wrong shape; the message names the argument."""


class InfeasibleLMIError(OrftpcError, RuntimeError):
    """An LMI synthesis problem has no solution (or the solver could not certify one).

    The message names the LMI, the solver status and the likely cause.
    """


class SettingError(OrftpcError, ValueError):
    """A setting has a wrong value (not a wrong shape): a bound that is not positive, an
    unknown option, a weight out of range. The message names the setting."""
