"""The console script's process boundary: signals, stdout, exit codes (imports only the stdlib).

:func:`main` installs the Ctrl-C (SIGINT) and SIGTERM handling *before* it
imports typer and the commands, so an interrupt during start-up ends like
any other: one line ``cvatool: error: interrupted`` on stderr and exit code
130 (143 for SIGTERM), never a traceback.  A signal seen at any time makes
the exit code 130/143 even if some library swallowed the exception it
raised (so a run interrupted while a process pool starts never ends 0).

Standard output is guarded: a full disk or an I/O error on it (``> /dev/full``)
is one line ``cvatool: error: <stdout>: cannot write: ...`` and exit code 1;
a closed pipe (``| head``) ends quietly, as coreutils do (killed by SIGPIPE,
so the shell reports 141).

Usage errors (typer's) are one line plus a hint, exit code 2.  ``--debug``
(or ``CVATOOL_DEBUG=1``) shows tracebacks instead of one-line errors.
"""

from __future__ import annotations

import errno
import os
import signal
import sys
from collections.abc import Sequence
from types import FrameType
from typing import Any

__all__ = ["main", "script"]

_signals: list[int] = []
"""The SIGINT / SIGTERM numbers received, in order (set by the handler)."""
_armed = [True]
"""Whether the next signal raises (the first does; after it, or once the work is over, not)."""


class _Terminated(KeyboardInterrupt):
    """SIGTERM, delivered like Ctrl-C (so every cleanup path runs), exit code 143."""


class _StdoutError(OSError):
    """A write to standard output failed (``errno`` says why)."""


def _on_signal(signum: int, frame: FrameType | None) -> None:
    """Raise on the first signal; a second one during the cleanup ends the process at once."""
    _signals.append(signum)
    if not _armed[0]:
        if len(_signals) > 1 and _working[0]:
            _line("error", "interrupted again: stopping without cleaning up")
            os._exit(128 + _signals[0])
        return
    _armed[0] = False
    if signum == signal.SIGTERM:
        raise _Terminated
    raise KeyboardInterrupt


_working = [True]
"""False once the command's work (and its cleanup) is over."""


def install_signal_handlers() -> None:
    """Route SIGINT and SIGTERM to :func:`_on_signal` (unless the parent ignored them)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(sig) is not signal.SIG_IGN:
            signal.signal(sig, _on_signal)


def signal_exit_code() -> int | None:
    """130 after a SIGINT, 143 after a SIGTERM (the first one seen), None if neither came."""
    return None if not _signals else 128 + _signals[0]


_stdout_failures: list[_StdoutError] = []


class _Guarded:
    """A stream proxy whose write and flush errors become :class:`_StdoutError`."""

    def __init__(self, stream: Any) -> None:
        self._stream = stream

    def _call(self, name: str, *args: Any) -> Any:
        try:
            return getattr(self._stream, name)(*args)
        except OSError as err:
            failure = _StdoutError(err.errno, err.strerror or str(err))
            _stdout_failures.append(failure)  # kept: a library may swallow the exception
            raise failure from err

    def write(self, data: Any) -> Any:
        n = self._call("write", data)
        if isinstance(data, bytes | bytearray | memoryview) and isinstance(n, int):
            view = memoryview(data).cast("B")
            while 0 < n < len(view):  # a short write (a signal during a pipe write)
                more = self._call("write", view[n:])
                if not more:
                    break
                n += more
        return n

    def writelines(self, lines: Any) -> Any:
        return self._call("writelines", lines)

    def flush(self) -> Any:
        return self._call("flush")

    @property
    def buffer(self) -> _Guarded:
        return _Guarded(self._stream.buffer)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _quiet_stdout() -> None:
    """Point stdout's file descriptor at /dev/null: the interpreter's last flush cannot fail again.

    The buffered text that failed to go out is then written there, and lost
    (it is lost anyway).
    """
    stream = sys.stdout._stream if isinstance(sys.stdout, _Guarded) else sys.stdout
    try:
        fd = stream.fileno()
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, fd)
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


def _line(kind: str, text: str) -> None:
    sys.stderr.write(f"cvatool: {kind}: {' '.join(text.split())}\n")
    sys.stderr.flush()


def _broken_pipe() -> None:
    """End as coreutils do on a closed pipe: quietly, by SIGPIPE (the shell shows 141)."""
    _quiet_stdout()
    sys.stderr.flush()
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    os.kill(os.getpid(), signal.SIGPIPE)
    sys.exit(128 + signal.SIGPIPE)  # pragma: no cover - not reached where SIGPIPE exists


def _usage(err: Any) -> int:
    """One line for a typer/click usage error, then the hint; the error's exit code (2)."""
    ctx = getattr(err, "ctx", None)
    message = str(err.format_message()).strip()
    if not message:  # no arguments at all: the help was shown
        return int(getattr(err, "exit_code", 2))
    _line("error", message)
    if ctx is not None:
        sys.stderr.write(f"cvatool: hint: run '{ctx.command_path} --help' for the usage\n")
    return int(getattr(err, "exit_code", 2))


def _run(args: Sequence[str] | None) -> int:
    """Import the commands, run the app in non-standalone mode; the exit code."""
    import typer

    from . import _commands  # noqa: F401  (registers every command on the app)
    from ._app import app

    command = typer.main.get_command(app)
    try:
        rv = command.main(
            args=list(args) if args is not None else None,
            prog_name="cvatool",
            standalone_mode=False,
        )
    except typer.Exit as err:
        return int(err.exit_code)
    except typer.Abort:
        _line("error", "aborted")
        return 1
    except typer.TyperException as err:  # click's UsageError, BadParameter, ...
        return _usage(err)
    except SystemExit as err:
        code = err.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    return rv if isinstance(rv, int) else 0


def main(args: Sequence[str] | None = None) -> None:
    """Console-script entry point: run ``cvatool ARGS`` and exit with its code.

    Exit codes: 0 ok, 1 a data or runtime error, 2 a usage error, 130 Ctrl-C,
    143 SIGTERM; a closed stdout pipe ends by SIGPIPE (141 in the shell).
    """
    _signals.clear()
    _stdout_failures.clear()
    _armed[0] = _working[0] = True
    install_signal_handlers()
    stdout = sys.stdout
    sys.stdout = _Guarded(stdout)  # type: ignore[assignment]
    code = 1
    try:
        try:
            code = _body(args)
        finally:
            _armed[0] = _working[0] = False  # from here on a signal is only recorded
    except KeyboardInterrupt:
        code = 130
    finally:
        sys.stdout = stdout
    late = signal_exit_code()
    if late is not None:
        _line("error", "terminated" if late == 143 else "interrupted")
        _exit_now(late)
    sys.exit(code)


def script() -> None:
    """The console script (and ``python -m cvatool``): :func:`main`, then :func:`_exit_now`.

    In-process callers of :func:`main` get its ``SystemExit`` instead.
    """
    try:
        main()
    except SystemExit as done:
        code = done.code
        _exit_now(code if isinstance(code, int) else (0 if code is None else 1))


def _exit_now(code: int) -> None:
    """End the process without the interpreter's shutdown, once the command is over.

    Two failures of that shutdown, not of the command, are avoided: after a
    signal, a library lock the exception left held (``concurrent.futures``
    interrupted inside ``submit`` keeps its shutdown lock, and the exit then
    waits on it for ever); after an error, Arrow's native threads torn down
    while still alive (the process aborts with "terminate called without an
    active exception", apache/arrow#34314; ``make fuzz`` met it in 7 of 904
    runs on a loaded machine).  The command's own cleanup (temporary
    files, the pools' workers, a Dask cluster) has run by then; only the
    standard streams need flushing.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def _body(args: Sequence[str] | None) -> int:
    """Run the command, flush stdout; map stdout failures to their exit (KeyboardInterrupt passes).

    A failed write to stdout counts even when something caught its exception
    (typer turns EPIPE into exit code 1, rich a broken pipe into SystemExit).
    """
    try:
        try:
            code = _run(args)
        finally:
            sys.stdout.flush()  # inside the guard: a late write error is reported too
    except _StdoutError:
        code = 1
    except BrokenPipeError:  # a write to the raw stdout, around the guard
        _broken_pipe()
        code = 1  # pragma: no cover - not reached
    if _stdout_failures:
        err = _stdout_failures[0]
        if err.errno == errno.EPIPE:
            _broken_pipe()
        _quiet_stdout()
        _line("error", f"<stdout>: cannot write: {err.strerror}")
        return 1
    return code
