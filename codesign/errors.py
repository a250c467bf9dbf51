"""Exceptions raised by codesign; each subclasses a builtin so callers can
catch them as usual."""

__all__ = ["CodesignError", "ToolchainError", "ExecutorError", "FMUError", "ScenarioError", "SimulationError"]


class CodesignError(Exception):
    """Base class of every error codesign raises on purpose."""


class ToolchainError(CodesignError, RuntimeError):
    """A build tool (compiler, CMake, SUNDIALS) is missing or failed."""


class ExecutorError(CodesignError, RuntimeError):
    """The workers cannot be started or reached (a Dask scheduler that does not answer)."""


class FMUError(CodesignError, ValueError):
    """An FMU is missing, foreign, or used with names/values it does not accept."""


class ScenarioError(CodesignError, ValueError):
    """A scenario (or --set) mistake: ``file: field: reason``.

    When a file has several mistakes, the first is raised and ``errors``
    lists them all (the message has one line per mistake)."""

    def __init__(self, source, field_name, reason, more=()):
        self.source, self.field, self.reason = str(source), field_name, reason
        self.errors = [self, *more]
        lines = [f"{e.source}: {e.field}: {e.reason}" if e.field else f"{e.source}: {e.reason}" for e in self.errors]
        super().__init__("\n".join(lines))


class SimulationError(CodesignError, RuntimeError):
    """An FMU call failed or the simulation stopped being valid.

    Attributes
    ----------
    function : str
        The FMI function that reported the failure (or "outputs" for
        non-finite outputs).
    status : int
        The FMI status code (2 discard, 3 error, 4 fatal); 0 for non-finite outputs.
    time : float
        Simulation time of the last successful communication point, s.
    log : list of str
        The FMU's log lines up to the failure.
    """

    def __init__(self, message, function="", status=0, time=float("nan"), log=()):
        self.function = function
        self.status = status
        self.time = time
        self.log = list(log)
        super().__init__(message)

    @property
    def reason(self):
        """The FMU's last log message (without its status and category), or the message."""
        if not self.log:
            return str(self)
        line = self.log[-1]
        return line.split(": ", 1)[1] if line.startswith("[") and ": " in line else line
