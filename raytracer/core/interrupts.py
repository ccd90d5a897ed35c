"""Ctrl-C, SIGTERM and time limits: one line on stderr, a clean exit, nothing left behind.

The command line promises that an interrupted render prints
``raytracer: interrupted; no image written``, exits with 130 (SIGINT) or 143
(SIGTERM), leaves no worker process and no temporary file, and leaves an existing
output as it was. This module holds the pieces:

* :func:`handling`: while the command line runs, SIGINT and SIGTERM raise
  :class:`Interrupted` in the main thread (and SIGALRM, the ``--time-limit``
  timer, raises :class:`TimeLimitReached`), so that ``finally`` blocks and
  context managers clean up: the process pool is terminated, temporary files
  are removed;
* :func:`held`: signals wait while worker processes are forked or outputs are
  renamed into place, so that neither happens half way;
* :func:`worker_init`: a pool worker ignores SIGINT (a Ctrl-C reaches the whole
  process group; the parent decides) and dies quietly of SIGTERM (what
  ``Pool.terminate`` sends);
* :func:`quiet_start`: before the command line's own imports are done, a signal
  ends the process with the one line and the status, instead of a traceback
  from inside ``import numpy``.

Nothing here imports NumPy: :func:`quiet_start` runs first thing when
``python -m raytracer`` starts.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator

__all__ = [
    "INTERRUPTED_MESSAGE",
    "Interrupted",
    "TimeLimitReached",
    "handling",
    "held",
    "quiet_start",
    "worker_init",
]

INTERRUPTED_MESSAGE = "raytracer: interrupted; no image written"
# The signals that stop a render.
STOPPING = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """A signal stopped the render (a :class:`KeyboardInterrupt`, whatever the signal).

    Attributes
    ----------
    signum : int
        The signal.
    status : int
        The exit status the shell convention gives it: 128 + the signal number
        (130 for SIGINT, 143 for SIGTERM).
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.status = 128 + signum


class TimeLimitReached(Interrupted):
    """The ``--time-limit`` timer (SIGALRM) went off before the render was done."""

    def __init__(self, seconds: float) -> None:
        super().__init__(signal.SIGALRM)
        self.seconds = seconds


# Signals that arrived while held(): raised when the outermost held() block ends.
_holding = {"depth": 0, "pending": []}


def _raise(signum: int, frame) -> None:
    if _holding["depth"]:
        _holding["pending"].append(Interrupted(signum))
        return
    raise Interrupted(signum)


@contextlib.contextmanager
def handling(*, time_limit: float | None = None) -> Iterator[None]:
    """While the block runs, SIGINT and SIGTERM raise :class:`Interrupted`.

    Parameters
    ----------
    time_limit : float or None
        Seconds after which :class:`TimeLimitReached` is raised (a SIGALRM
        timer); None for no limit.

    Notes
    -----
    Signal handlers can only be set from the main thread; elsewhere (a test
    runner's worker thread, say) the block runs with the handlers it has. The
    previous handlers and timer are restored on the way out.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    # A signal ignored on the way in stays ignored (a job started in the background
    # by a shell ignores SIGINT, so that Ctrl-C in the terminal is not for it).
    previous = {s: signal.signal(s, _raise) for s in STOPPING if not _ignored(s)}

    def alarm(signum: int, frame) -> None:
        if _holding["depth"]:
            _holding["pending"].append(TimeLimitReached(time_limit))
            return
        raise TimeLimitReached(time_limit)

    if time_limit is not None:
        previous[signal.SIGALRM] = signal.signal(signal.SIGALRM, alarm)
        signal.setitimer(signal.ITIMER_REAL, time_limit)
    try:
        yield
    finally:
        if time_limit is not None:
            signal.setitimer(signal.ITIMER_REAL, 0)
        for s, handler in previous.items():
            signal.signal(s, handler)


def _ignored(signum: int) -> bool:
    return signal.getsignal(signum) is signal.SIG_IGN


@contextlib.contextmanager
def held() -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGALRM back while the block runs; they arrive after it.

    Two layers: this thread blocks the signals (so do the threads and processes
    started inside the block: a forked child keeps the signal mask of the thread
    that forked it, which is what :func:`worker_init` relies on), and a signal
    that reaches another thread meanwhile, whose Python handler still runs here,
    is kept by :func:`handling`'s handlers and raised when the outermost block
    ends.
    """
    masked = hasattr(signal, "pthread_sigmask")
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {*STOPPING, signal.SIGALRM}) if masked else None
    _holding["depth"] += 1
    try:
        yield
    finally:
        _holding["depth"] -= 1
        if masked:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
    if not _holding["depth"] and _holding["pending"]:
        first = _holding["pending"][0]
        _holding["pending"].clear()
        raise first


def ignore_from_now() -> None:
    """Ignore SIGINT, SIGTERM and the time limit from now on: the work is done.

    Called while they are :func:`held`, once the outputs are in place, so that a
    signal that arrived meanwhile is dropped instead of reporting "no image
    written" about an image that was written. :func:`handling` restores the
    handlers when its block ends.
    """
    if threading.current_thread() is threading.main_thread():
        for s in (*STOPPING, signal.SIGALRM):
            signal.signal(s, signal.SIG_IGN)
    # After the handlers are replaced: signal.signal() first runs the Python
    # handlers of signals already received, which would record them again.
    _holding["pending"].clear()


def worker_init() -> None:
    """Set up a pool worker's signals: SIGINT ignored, SIGTERM the default (a quiet death).

    The pool's parent forks workers while the signals are :func:`held`; this
    runs first in each worker, then lets the signals through.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {*STOPPING, signal.SIGALRM})


def _is_command_line() -> bool:
    """Whether this process is ``python -m raytracer`` or the ``raytracer`` script."""
    args = iter(getattr(sys, "orig_argv", [])[1:])
    for arg in args:
        if arg in ("-X", "-W"):  # the interpreter's options that take a value
            next(args, None)
        elif arg == "-m":
            return next(args, None) in ("raytracer", "raytracer.study")
        elif arg.startswith("-m"):
            return arg in ("-mraytracer", "-mraytracer.study")
        elif arg.startswith("-c"):
            return False
        elif not arg.startswith("-"):
            # The script being run: the console script is named after the command.
            return os.path.basename(arg) == "raytracer"
    return False


# What _quit prints: the study says it in its own name.
_quit_message = {"text": INTERRUPTED_MESSAGE}


def _quit(signum: int, frame) -> None:
    os.write(2, (_quit_message["text"] + "\n").encode())
    os._exit(128 + signum)


def quiet_start() -> None:
    """When this process is the command line, let a signal during its imports exit quietly.

    ``python -m raytracer`` (and ``python -m raytracer.study``) imports NumPy and
    the whole package before the command line's ``main`` can set up its
    handlers; a Ctrl-C in those first quarter seconds would otherwise print a
    ``KeyboardInterrupt`` traceback from inside an import and die of the signal.
    Until :func:`handling` takes over, SIGINT and SIGTERM print the one line and
    exit with 128 + the signal. Does nothing in any other program that imports
    the package.
    """
    if threading.current_thread() is not threading.main_thread() or not _is_command_line():
        return
    if "raytracer.study" in getattr(sys, "orig_argv", ()) or "-mraytracer.study" in getattr(
        sys, "orig_argv", ()
    ):
        _quit_message["text"] = "raytracer.study: interrupted; nothing written"
    for s in STOPPING:
        if signal.getsignal(s) in (signal.default_int_handler, signal.SIG_DFL):
            signal.signal(s, _quit)
