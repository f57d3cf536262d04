"""Errors of granresp's own, each carrying what was reached."""

from __future__ import annotations

__all__ = ["GranrespError", "JammingError", "ConvergenceError", "UnstablePackingError", "RunInterruptedError"]


class GranrespError(Exception):
    """Base class of granresp's errors."""


class JammingError(GranrespError, RuntimeError):
    """A packing could not be brought to the target state.

    Attributes
    ----------
    residual : float
        The relative residual reached (max net force over mean contact force,
        or relative pressure error, whichever is larger).
    """

    def __init__(self, message: str, residual: float = float("nan")):
        super().__init__(f"{message} (residual reached: {residual:.3e})")
        self.residual = residual


class ConvergenceError(GranrespError, RuntimeError):
    """An iterative solve missed its tolerance.

    Attributes
    ----------
    history : list of float
        Relative residual per iteration.
    info : object
        The solver's info record.
    """

    def __init__(self, message: str, history=(), info=None):
        super().__init__(message)
        self.history = list(history)
        self.info = info


class UnstablePackingError(GranrespError, ValueError):
    """A packing is not a mechanically stable, force-balanced solid."""


class RunInterruptedError(GranrespError, RuntimeError):
    """A scene run lost a worker process (killed, or out of memory) before it finished.

    Every stage finished before the loss is in the cache; running the same
    scene again resumes from there.

    Attributes
    ----------
    done, total : int
        Packings whose stages had all finished, and packings in the scene.
    """

    def __init__(self, message: str, done: int = 0, total: int = 0):
        super().__init__(message)
        self.done, self.total = done, total
