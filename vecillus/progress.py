"""One progress line on a terminal for renders that take a while (the CLI's, issue 9).

    vecillus:  43% visibility (3 of 7 stages done) 12 s

`Progress` is told when each stage starts and ends (`vecillus.render` and the CLI call
`expect`, `start` and `end`; any object with those three methods will do) and, once
`delay` seconds have passed since it was made, draws that line on its stream and redraws it
in place (carriage return) as stages change and every `interval` seconds. `clear()` erases
it, for a message to print on a clean line; `close()` stops it and erases it, so nothing is
left on the terminal. The fraction is stages done over stages expected. A render that ends
within `delay` draws nothing; the library draws nothing unless given a Progress, and the
CLI gives it one only when stderr is a terminal and `-q` is not set.
"""

from __future__ import annotations

import os
import threading
import time
import warnings
from typing import Any, TextIO

DELAY = 2.0  # seconds before the line first shows
INTERVAL = 0.5  # seconds between redraws within a stage (the elapsed time moves)


class Progress:
    def __init__(self, stream: TextIO, delay: float | None = None, interval: float | None = None,
                 prefix: str = "vecillus: ") -> None:
        """A progress line on `stream`, first drawn `delay` seconds from now (DELAY) and redrawn
        every `interval` seconds (INTERVAL) by a daemon thread; Python warnings shown meanwhile
        erase the line first."""
        self.stream = stream
        self.delay = DELAY if delay is None else delay
        self.interval = INTERVAL if interval is None else interval
        self.prefix = prefix
        self.t0 = time.monotonic()
        self.expected: list[str] = []  # stage names, in order
        self.done = 0
        self.stage: str | None = None  # the stage running, if any
        self.last: str | None = None  # the stage started last
        self.shown = False  # past the delay: the line is drawn (or will be at once)
        self._width = 0  # characters of the line now on the terminal
        self._text = ""  # and what they say
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._tick, name="vecillus-progress", daemon=True)
        self._showwarning = warnings.showwarning
        warnings.showwarning = self._warning  # Python warnings print on a clean line
        self._thread.start()

    # -------------------------------------------------------------- the stages
    def expect(self, *names: str) -> None:
        """Stages that come next, before those expected earlier and not yet started (a caller
        expects its own stages, then the library it calls expects its stages, which run first)."""
        with self._lock:
            at = self.done + (self.stage is not None)
            self.expected[at:at] = names

    def start(self, name: str) -> None:
        """Stage `name` begins (added to the expected stages if it was not expected); the line
        shows from now on once the delay has passed."""
        with self._lock:
            if name not in self.expected[self.done:]:
                self.expected.insert(self.done, name)
            self.stage = self.last = name
            if not self.shown and not self._stop.is_set() and time.monotonic() - self.t0 >= self.delay:
                self.shown = True
            self._draw()

    def end(self, name: str) -> None:
        """Stage `name` is done."""
        with self._lock:
            self.done = min(self.done + 1, len(self.expected))
            self.stage = None

    # -------------------------------------------------------------- the line
    def line(self) -> str:
        """The line's text: percentage of stages done, the stage running, the seconds so far."""
        total = max(len(self.expected), 1)
        pct = int(100 * self.done / total)
        what = self.stage or self.last or "starting"
        secs = time.monotonic() - self.t0
        return f"{self.prefix}{pct:3d}% {what} ({self.done} of {total} stages done) {secs:.0f} s"

    def _draw(self) -> None:
        """Redraw the line in place, if it shows and its text changed (cut to the terminal width)."""
        if not self.shown:
            return
        text = self.line()[: self._columns() - 1]  # a wrapped line could not be redrawn in place
        if self._width and text == self._text:
            return
        self._write("\r" + text.ljust(self._width))
        self._width, self._text = len(text), text

    def clear(self) -> None:
        """Erase the line (it comes back at the next redraw)."""
        with self._lock:
            if self._width:
                self._write("\r" + " " * self._width + "\r")
                self._width = 0

    def close(self) -> None:
        """Stop redrawing and erase the line; idempotent."""
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join()
        with self._lock:
            self.clear()
            self.shown = False
        if warnings.showwarning == self._warning:
            warnings.showwarning = self._showwarning

    def __enter__(self) -> Progress:
        """The progress line itself (closed when the block ends)."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Close the line (exceptions pass through)."""
        self.close()

    # -------------------------------------------------------------- internals
    def _columns(self) -> int:
        """The terminal's width in characters (80 where the stream is no terminal)."""
        try:
            return os.get_terminal_size(self.stream.fileno()).columns or 80
        except (AttributeError, ValueError, OSError):
            return 80

    def _write(self, text: str) -> None:
        """Write to the stream; a closed or broken stream stops the drawing."""
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):  # a closed or broken terminal: stop drawing
            self.shown = False
            self._stop.set()

    def _tick(self) -> None:
        """The redraw thread: after the delay, draw, then redraw every interval until closed."""
        if self._stop.wait(self.delay):
            return
        while True:
            with self._lock:
                if self._stop.is_set():
                    return
                self.shown = True
                self._draw()
            if self._stop.wait(self.interval):
                return

    def _warning(self, *args: Any, **kwargs: Any) -> None:
        """warnings.showwarning while the line shows: the line erased first, so the warning
        prints on a clean line."""
        self.clear()
        self._showwarning(*args, **kwargs)
