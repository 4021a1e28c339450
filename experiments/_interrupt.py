"""Ctrl-C for the command line: exit code 130 and one line on stderr, at any moment.

Before :func:`experiments.cli.main` runs (interpreter start-up, imports), a
SIGINT ends the process at once: there is nothing to clean up yet. While a
command runs, SIGINT raises :class:`KeyboardInterrupt` as usual, so that
stores are closed, temporary files removed and workers stopped, and
``main`` prints the line and returns 130. Python ignores an exception raised
inside a destructor or weakref callback; so that such a Ctrl-C is not lost,
the process also ends by itself if it is still alive a few seconds later.

Python runs a signal handler only between bytecodes of the main thread, so a
Ctrl-C during a long compiled call (the RK4 kernel, which releases the GIL)
would wait for the call to return. When running as the program, a watchdog
thread is woken by the signal itself (``signal.set_wakeup_fd``) and tells the
physics kernels to stop (``physics.dynamics.interrupt_kernels``: the RK4 kernel
reads the flag every few dozen steps and returns, and the solver raises
KeyboardInterrupt), so the command unwinds as usual and says what it kept. If
the main thread has still not handled the signal within :data:`STUCK_S`, it is
inside other compiled code with nothing of ours half-written, and the process
ends at once with the plain line and exit code 130.
"""

from __future__ import annotations

import os
import signal
import sys
import threading

__all__ = [
    "MESSAGE",
    "install_startup_handler",
    "install_run_handler",
    "restore_run_handler",
    "exit_interrupted",
    "interrupted",
    "GRACE_S",
    "TEMPORARY_FILES",
]

MESSAGE = "bridgelife: interrupted\n"
#: True once started as the program (not when ``main`` is called from Python).
AS_PROGRAM = False
#: Seconds given to clean-up after Ctrl-C before the process ends regardless.
GRACE_S = 10.0
#: Seconds the main thread may take to notice Ctrl-C before the watchdog ends the process.
STUCK_S = 5.0


#: Temporary files to remove if the process is ended by force (see ``outputs.write_atomic``).
TEMPORARY_FILES: set[str] = set()


def _exit_now(signum=None, frame=None) -> None:
    for path in list(TEMPORARY_FILES):
        try:
            os.unlink(path)
        except OSError:
            pass
    try:
        sys.stderr.write(MESSAGE)
        sys.stderr.flush()
    finally:
        os._exit(130)


def install_startup_handler() -> None:
    """Ctrl-C during start-up: one line, exit code 130 (only from the main thread)."""
    global AS_PROGRAM
    if threading.current_thread() is threading.main_thread():
        AS_PROGRAM = True
        signal.signal(signal.SIGINT, _exit_now)


def exit_interrupted() -> int:
    """After clean-up: the line, then exit code 130 (at once when running as the program,
    so that nothing at interpreter shutdown can turn it into another status)."""
    sys.stderr.write(MESSAGE)
    if AS_PROGRAM:
        for f in (sys.stdout, sys.stderr):
            try:
                f.flush()
            except (OSError, ValueError):
                pass
        os._exit(130)
    return 130


_INTERRUPTED = threading.Event()


def interrupted() -> bool:
    """Whether Ctrl-C arrived while the command ran (libraries sometimes turn the
    KeyboardInterrupt of an interrupted import into an ImportError or RuntimeError)."""
    return _INTERRUPTED.is_set()


def _raise(signum, frame) -> None:
    _INTERRUPTED.set()
    t = threading.Timer(GRACE_S, _exit_now)
    t.daemon = True
    t.start()
    raise KeyboardInterrupt


def _quiet_unraisable(previous):
    """A ``sys.unraisablehook`` that drops the KeyboardInterrupt of our Ctrl-C (raised in a
    destructor or a ctypes callback, e.g. numba's cache callback while a kernel loads:
    Python would print "Exception ignored in ..." and its traceback); ``main`` then
    ends the command with the one line (see :func:`interrupted`)."""

    def hook(unraisable) -> None:
        if _INTERRUPTED.is_set() and isinstance(unraisable.exc_value, KeyboardInterrupt):
            return
        previous(unraisable)

    hook.previous = previous
    return hook


def install_run_handler():
    """Ctrl-C while a command runs: KeyboardInterrupt, then a forced exit after GRACE_S.

    Returns the previous handler (``None`` off the main thread, where nothing changes);
    :func:`restore_run_handler` puts it back.
    """
    if threading.current_thread() is not threading.main_thread():
        return None
    _INTERRUPTED.clear()
    _call_solver("clear_kernel_interrupt")
    previous = signal.signal(signal.SIGINT, _raise)
    sys.unraisablehook = _quiet_unraisable(sys.unraisablehook)
    if AS_PROGRAM:
        _start_watchdog()
    return previous


def restore_run_handler(previous) -> None:
    """Undo :func:`install_run_handler` (``previous``: what it returned)."""
    if previous is None:
        return
    signal.signal(signal.SIGINT, previous)
    hook = sys.unraisablehook
    if hasattr(hook, "previous"):
        sys.unraisablehook = hook.previous


_WATCHDOG: list = []


def _call_solver(name: str) -> None:
    """Call ``physics.dynamics.solver.<name>()`` if that module is loaded. It may be in
    ``sys.modules`` half-imported (Ctrl-C during start-up) and then lacks the name: nothing
    runs a kernel yet, so there is nothing to do. Never raises (the watchdog must not die)."""
    fn = getattr(sys.modules.get("physics.dynamics.solver"), name, None)
    if fn is not None:
        try:
            fn()
        except Exception:  # noqa: BLE001 - pragma: no cover
            pass


def _start_watchdog() -> None:
    """Wake on SIGINT even while the main thread is inside compiled code (see module doc)."""
    import socket

    if _WATCHDOG:
        return
    r, w = socket.socketpair()
    w.setblocking(False)
    try:
        signal.set_wakeup_fd(w.fileno(), warn_on_full_buffer=False)
    except (ValueError, OSError):  # pragma: no cover - not the main thread / no support
        r.close()
        w.close()
        return
    _WATCHDOG.extend((r, w))

    def watch() -> None:
        while True:
            try:
                data = r.recv(64)
            except OSError:  # pragma: no cover
                return
            if not data:  # pragma: no cover
                return
            if signal.SIGINT not in data:
                continue
            _call_solver("interrupt_kernels")  # loaded: a kernel may run
            if not _INTERRUPTED.wait(STUCK_S):
                _exit_now()

    threading.Thread(target=watch, name="bridgelife-sigint", daemon=True).start()
