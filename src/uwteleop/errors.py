"""Errors a user can act on.  Each message names the field, the value and what is allowed."""

from __future__ import annotations


_VOICE = {"cli": False}


def cli_voice() -> bool:
    """Whether the messages speak to a command-line user (``--force``) rather than a Python caller
    (``force=True``): :func:`uwteleop.cli.main` says so while it runs a command."""
    return _VOICE["cli"]


def did_you_mean(word, choices) -> str:
    """``" (did you mean 'x'?)"`` for the choices closest to a mistyped ``word`` (difflib), or ``""``."""
    import difflib

    if not isinstance(word, str):
        return ""
    close = difflib.get_close_matches(word, [str(c) for c in choices], n=3, cutoff=0.6)
    if not close:
        return ""
    return " (did you mean " + " or ".join(repr(c) for c in close) + "?)"


class UwteleopError(Exception):
    """Base of every error this package raises on purpose (the CLI prints it in one line, exit 2)."""


class ConfigError(UwteleopError, ValueError):
    """A configuration value, key, section or file that is not allowed."""


class DataFileError(UwteleopError, ValueError):
    """A data file (a saved Trajectory, a study, a chunk) that is missing, not a regular file, truncated,
    corrupt or inconsistent (signals of different lengths, a foreign format).  ``path`` names the file
    and ``reason`` says what is wrong with it; the message holds both, in one line.  Every loader
    (:meth:`uwteleop.Trajectory.load`, :func:`uwteleop.study.load_study`) raises this and nothing else
    for a bad file."""

    def __init__(self, path, reason: str):
        self.path = str(path)
        self.reason = reason
        super().__init__(f"cannot load {self.path!r}: {reason}")


class Interrupted(KeyboardInterrupt):
    """The command was stopped by a signal (SIGTERM; SIGINT is Python's KeyboardInterrupt); ``signum``
    says which.  A KeyboardInterrupt, not an Exception, so that no ``except Exception`` (a study's
    retry of a failing chunk) swallows it."""

    def __init__(self, signum: int):
        import signal

        self.signum = int(signum)
        super().__init__(f"interrupted by {signal.Signals(signum).name}")


class MissingExtra(UwteleopError, ImportError):
    """A feature needs an optional dependency group (``pip install 'uwteleop[EXTRA]'``) that is not
    installed.  ``extra`` names the group, ``module`` the first missing import; the message says, in one
    line, what needs it and the install command (:func:`uwteleop._extras.install_command`)."""

    def __init__(self, message: str, extra: str = "", module: str = ""):
        super().__init__(message, name=module or None)
        self.extra = extra
        self.module = module


class SimulationDiverged(UwteleopError, RuntimeError):
    """The simulation left the finite, plausible state space.

    Attributes
    ----------
    t : float
        Time [s] of the first sample at which a signal was non-finite or beyond the limit.
    signal : str
        Name of that signal (a paper symbol, e.g. ``"x_s"``).
    trajectory : Trajectory
        What was computed up to (and including) the sample before ``t``.
    """

    def __init__(self, t: float, signal: str, value: float, trajectory=None):
        self.t = t
        self.signal = signal
        self.value = value
        self.trajectory = trajectory
        super().__init__(
            f"simulation diverged at t = {t:.6g} s: {signal} = {value:.6g} "
            "(non-finite or beyond sim.state_limit); the samples before it are kept"
        )
