"""Signals end a run cleanly: SIGINT, SIGTERM and SIGHUP become an `Interrupted` exception.

Python's default for SIGTERM and SIGHUP is to die on the spot, which skips every clean-up
(temporary files, worker processes). While `handle_signals()` is active the first of these
signals raises `Interrupted` in the main thread instead, so `finally` blocks and the writer's
clean-up run; the CLI then exits with 128 + the signal number. Further signals during that
clean-up are ignored so it can finish. A signal the parent process set to be ignored (as
`nohup` does) stays ignored.

Some stretches must not be cut in two: renaming a set of finished files into place, and code
running inside a C library's Python callbacks (cairo's write callback, where an exception
would be printed and lost). They run inside `deferred()`: a signal that arrives there is
acted upon as soon as the stretch ends.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from types import FrameType
from typing import Any, Callable, Iterable, Iterator, Literal

SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal; a KeyboardInterrupt, so code that handles Ctrl-C handles it."""

    def __init__(self, signum: int) -> None:
        """The run stopped by signal `signum`; the message is the signal's name."""
        self.signum = int(signum)
        super().__init__(signal_name(signum))


def signal_name(signum: int) -> str:
    """The name of signal `signum` (SIGTERM, ...), or 'signal N' for one Python does not name."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def exit_code(exc: BaseException) -> int:
    """128 + the signal number (SIGINT for a plain KeyboardInterrupt)."""
    return 128 + getattr(exc, "signum", signal.SIGINT)


_depth = 0  # nesting of deferred() in the main thread
_pending = None  # a signal that arrived inside deferred()
_action = None  # what a signal does now: set by handle_signals() or a worker's set-up
_fired = False


def _raise_once(signum: int) -> None:
    """The action of handle_signals: raise Interrupted for the first signal, ignore the rest."""
    global _fired
    if _fired:
        return  # already stopping: let the clean-up finish
    _fired = True
    raise Interrupted(signum)


def _handler(signum: int, frame: FrameType | None) -> None:
    """The signal handler: inside deferred() the signal is kept for later, else acted upon."""
    global _pending
    if _depth:
        if _pending is None:
            _pending = signum
        return
    if _action is not None:
        _action(signum)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold signals back (main thread) until the block ends, then act on the first one."""
    global _depth, _pending
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if not _depth and _pending is not None:
            signum, _pending = _pending, None
            if _action is not None:
                _action(signum)


def install(action: Callable[[int], None], signals: Iterable[int] = SIGNALS,
            respect_ignored: bool = True) -> dict[int, Any]:
    """Route `signals` to `action(signum)` (main thread); returns {signal: old handler}."""
    global _action, _fired
    _action, _fired = action, False
    old_handlers = {}
    for s in signals:
        try:
            old = signal.getsignal(s)
            if respect_ignored and (old is signal.SIG_IGN
                                    or (s == signal.SIGINT and old is not signal.default_int_handler)
                                    or (s != signal.SIGINT and old is not signal.SIG_DFL)):
                continue  # ignored on purpose, or someone else's handler
            signal.signal(s, _handler)
            old_handlers[s] = old
        except (ValueError, OSError):  # not the main thread
            break
    return old_handlers


class handle_signals:
    """Context manager: turn SIGINT, SIGTERM and SIGHUP into `Interrupted` (main thread only)."""

    def __enter__(self) -> handle_signals:
        """Install the handler for SIGINT, SIGTERM and SIGHUP (main thread only)."""
        self._old = install(_raise_once)
        return self

    def __exit__(self, *exc: object) -> Literal[False]:
        """Put the previous handlers back; exceptions pass through."""
        global _action
        for s, old in self._old.items():
            signal.signal(s, old)
        _action = None
        return False
