"""Command line: ``uwteleop run | reproduce | scenarios | config`` (:mod:`.run`) and the analysis and
study commands, imported only when used (``PLUGINS``).  A thin layer: every command resolves its
configuration with :func:`uwteleop.config.resolve.resolve_scenario` and writes through :mod:`uwteleop.io`.

Errors a user can fix (unknown key, bad value, unreadable file, existing output folder, a size beyond
the memory budget) print one line ``error: ...`` and exit with code 2; a simulation that diverges
writes what it computed, prints where it diverged and exits with code 1, as does a run that completes
with the verdict "unstable" (a growing or sustained oscillation, :mod:`uwteleop.analysis.verdict`).
Ctrl-C (SIGINT) and SIGTERM
stop the command cleanly: what was finished stays (a study keeps its chunks for ``--resume``), one line
says so, and the exit code is 130 or 143.  A closed stdout (``uwteleop config free | head -1``) ends the
command quietly with 141 = 128 + SIGPIPE, as a shell reports for a program SIGPIPE ended (not 2: it is
no bad input).  No command prints a traceback: an error this package did
not foresee is one line ``error: internal error ...`` with exit code 3 (``UWTELEOP_DEBUG=1`` shows the
traceback).  Every output folder is held with a lock and a manifest for the command's life
(:func:`uwteleop.io.files.output_scope`).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import re
import signal
import sys
import threading
import warnings

from .._version import __version__
from .._extras import from_import_error
from ..errors import _VOICE, Interrupted, UwteleopError
from ..io.files import output_scope
from .run import add_commands

# Commands that live in other modules: name -> (module, function that adds the subparser(s), help).
# Imported only when used, so `uwteleop run` pays for none of them.
PLUGINS = {
    "analyze": ("uwteleop.linear.cli", "add_subcommand",
                "frequency-domain analysis: DOB, transparency (Z_t, Z-width), Llewellyn stability"),
    "compare": ("uwteleop.compare", "add_subcommand",
                "run the controller/scenario matrix and write a comparison table"),
    "sweep": ("uwteleop.study.cli", "add_subcommands", "parameter sweep from a study TOML file"),
    "montecarlo": ("uwteleop.study.cli", "add_subcommands", "Monte Carlo study from a study TOML file"),
    "serve": ("uwteleop.deploy.bridge", "add_subcommand", "run the master or the slave site over UDP"),
    "emulate": ("uwteleop.deploy.reach", "add_subcommand",
                "a simulated arm behind its real protocol (the Reach Alpha 5, for serve --plant alpha5)"),
    "report": ("uwteleop.htmlreport", "add_subcommand", "one self-contained HTML report of a run or study"),
    "app": ("uwteleop.app", "add_subcommand", "local page to tune gains live (Bokeh server, loopback)"),
}


def _one_line_warnings(message, category, filename, lineno, file=None, line=None):
    print(f"warning: {message}", file=sys.stderr)


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors in one line (``error: uwteleop run: ...``), exit code 2."""

    def error(self, message):
        message = " ".join(str(message).split())
        m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)$", message)
        if m:                                    # a typo of a command or a choice: the nearest ones
            from ..errors import did_you_mean

            choices = re.findall(r"'([^']*)'", m.group(2))
            hint = did_you_mean(m.group(1), choices)
            if hint:
                head = message[:m.start(2) - len("(choose from ")].rstrip()
                message = f"{head}{hint}; choose from {m.group(2)}"
        m = re.search(r"unrecognized arguments: (.*)$", message)
        if m:                                    # a mistyped --option: the command's nearest ones
            message = message[:m.start(1)] + " ".join(self._option_hint(tok) for tok in m.group(1).split())
        self.exit(2, f"error: {self.prog}: {message}\n")

    def _option_hint(self, token: str) -> str:
        """``token`` with the nearest options of the command being parsed (``argv`` as given to
        :func:`build_parser`), if it is a mistyped ``--option``."""
        from ..errors import did_you_mean

        if not token.startswith("--"):
            return token
        sub = self._subparsers._group_actions[0].choices if self._subparsers is not None else {}
        command = next((a for a in getattr(self, "argv", []) if not a.startswith("-")), None)
        parser = sub.get(command, self)
        # compared without the dashes, which every option shares (with them, --bogus is "close" to --out)
        names = [o[2:] for a in parser._actions for o in a.option_strings if o.startswith("--")]
        hint = did_you_mean(token.split("=", 1)[0][2:], names)
        return token + re.sub(r"'([^']*)'", r"'--\1'", hint)


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    """The parser of every command; ``argv[0]``'s plugin module (``PLUGINS``) is imported if it is one."""
    parser = _Parser(
        prog="uwteleop",
        description="Bilateral teleoperation of an underwater manipulator (Kwon, Ryu, Lee, Hong).",
    )
    parser.add_argument("--version", action="version", version=f"uwteleop {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    add_commands(sub)

    wanted = argv[0] if argv else None
    if wanted in PLUGINS:
        module, func, _ = PLUGINS[wanted]
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:
            raise (from_import_error(exc, f"uwteleop {wanted}")
                   or UwteleopError(f"command {wanted!r} is not available: {exc}")) from None
        getattr(mod, func)(sub)
    for name, (_, _, help_text) in PLUGINS.items():
        if name not in sub.choices:          # listed in --help; its module is imported when used
            sub.add_parser(name, help=help_text)
    parser.argv = list(argv)                 # for the "did you mean" of a mistyped --option
    return parser


def _one_line(text) -> str:
    return "; ".join(line.strip() for line in str(text).splitlines() if line.strip())


def _redeliver_unraisable(hook):
    """An ``sys.unraisablehook`` for the command's run: a signal's exception (KeyboardInterrupt,
    :class:`Interrupted`) that landed inside a finalizer (an object's ``__del__``, where Python can only
    print "Exception ignored" and go on) is not printed but delivered again, from a timer thread, so
    that it stops the command where it can (the promise: one line, no traceback).  Anything else goes
    to ``hook``."""
    def unraisable(u):
        exc = getattr(u, "exc_value", None)
        if isinstance(exc, (KeyboardInterrupt, Interrupted)):
            signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
            threading.Timer(0.0, signal.raise_signal, args=(signum,)).start()
            return
        hook(u)
    return unraisable


@contextlib.contextmanager
def _signals():
    """SIGTERM raises :class:`Interrupted` and SIGINT KeyboardInterrupt while a command runs in the
    main thread (:func:`uwteleop._signals.handler`: not while a file and its manifest entry are being
    written, but right after); the previous handlers come back after.  A signal that interrupts a
    finalizer is delivered again (:func:`_redeliver_unraisable`)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    from .._signals import handler

    old_hook = sys.unraisablehook
    sys.unraisablehook = _redeliver_unraisable(old_hook)
    old = signal.signal(signal.SIGTERM, handler)     # raises, or waits for a file being written
    old_int = signal.getsignal(signal.SIGINT)
    if old_int is signal.SIG_IGN or old_int is None:
        old_int = None
    else:
        signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
        if old_int is not None:
            signal.signal(signal.SIGINT, old_int)
        sys.unraisablehook = old_hook


def _run(argv: list[str]) -> int:
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help()
        return 0 if not argv else 2
    with output_scope():
        return int(args.func(args) or 0)


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit code: 0, 1 (a run
    diverged or is unstable, a study's chunks failed), 2 (bad input, a refused folder or size), 3 (internal
    error), 130 / 143 (SIGINT / SIGTERM), 141 (stdout's reader went away: a closed pipe, quietly)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    warnings.showwarning = _one_line_warnings
    voice = _VOICE["cli"]
    _VOICE["cli"] = True            # messages name options as flags (--force), not keywords
    try:
        code = _main(argv)
        sys.stdout.flush()          # a reader that went away shows here, not at interpreter exit
        return code
    except BrokenPipeError:
        return _stdout_closed()
    finally:
        _VOICE["cli"] = voice


SIGPIPE_EXIT = 128 + 13


def _stdout_closed() -> int:
    """The reader of stdout went away (``uwteleop config free | head -1``): not bad input.  As
    Python's documentation advises (signal module, "Note on SIGPIPE"), stdout is pointed at
    /dev/null so that the interpreter's last flush cannot fail again, and the command ends quietly
    with 141 = 128 + SIGPIPE, the code a shell reports for a program that SIGPIPE ended."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    return SIGPIPE_EXIT


def _main(argv: list[str]) -> int:
    signum = None
    try:
        with _signals():
            try:
                return _run(argv)
            except Interrupted as exc:
                signum = exc.signum
            except KeyboardInterrupt:
                signum = signal.SIGINT
    except Interrupted as exc:                  # a second signal while the first one was handled
        signum = exc.signum
    except KeyboardInterrupt:
        signum = signal.SIGINT
    except UwteleopError as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except ImportError as exc:                  # an optional dependency a code path imports late
        err = from_import_error(exc, f"uwteleop {argv[0] if argv else ''}".strip())
        if err is None:
            return _internal(exc)
        print(f"error: {_one_line(err)}", file=sys.stderr)
        return 2
    except MemoryError as exc:
        print(f"error: out of memory{': ' + _one_line(exc) if str(exc) else ''}; make the run smaller "
              "(sim.t_final, sim.substeps, fewer runs) or lower --max-memory so that it is refused "
              "before it starts", file=sys.stderr)
        return 2
    except BrokenPipeError as exc:
        if _stdout_broken():
            return _stdout_closed()
        return _cannot_write(exc)
    except OSError as exc:                      # a file that cannot be written: disk full, permissions
        return _cannot_write(exc)
    except SystemExit as exc:                   # argparse: --help, --version, a usage error (one line)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except Exception as exc:  # noqa: BLE001 - the promise: no traceback, one line
        return _internal(exc)
    name = signal.Signals(signum).name
    print(f"error: interrupted by {name}; the files already finished are kept (a study continues from "
          "its chunks with --resume)", file=sys.stderr)
    return 128 + int(signum)


def _cannot_write(exc: OSError) -> int:
    where = f" {exc.filename!r}" if exc.filename else ""
    print(f"error: cannot write{where}: {_one_line(exc.strerror or exc)}", file=sys.stderr)
    return 2


def _stdout_broken() -> bool:
    """Whether stdout's reader is gone (the BrokenPipeError was stdout's, not a socket's): a pipe
    whose reader closed polls as an error for writing."""
    import select

    try:
        p = select.poll()
        p.register(sys.stdout.fileno(), select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in p.poll(0))
    except (OSError, ValueError, AttributeError):
        return False


def _internal(exc: BaseException) -> int:
    if os.environ.get("UWTELEOP_DEBUG"):
        raise exc
    print(f"error: internal error ({type(exc).__name__}: {_one_line(exc)[:300]}); please report it "
          "(UWTELEOP_DEBUG=1 shows the traceback)", file=sys.stderr)
    return 3
