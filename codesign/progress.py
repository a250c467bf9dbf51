"""Progress of a long command on stderr: a one-line bar redrawn in place on a
terminal (episodes done of total, time left, best so far), plain lines
otherwise so logs and CI output stay readable."""
from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """``enabled=False``: silent.  ``verbose``: a line per episode as well."""

    def __init__(self, enabled=True, verbose=False, stream=None, sense="min"):
        self.enabled, self.verbose, self.sense = enabled, verbose, sense
        self.stream = stream or sys.stderr
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.total = self.done = self.failed = 0
        self.best = None
        self._t0 = time.monotonic()
        self._done_at_start = 0
        self._last_draw = 0.0

    def start(self, total, done=0):
        self.total, self.done, self._done_at_start = total, done, done
        self._t0 = time.monotonic()
        if self.enabled and done:
            self._line(f"resuming: {done} episodes already in the store")
        self._draw(force=True)

    def episode_done(self, record):
        self.done += 1
        if not record.ok:
            self.failed += 1
        elif record.role == "batch" and record.J is not None:
            better = self.best is None or (record.J < self.best if self.sense == "min" else record.J > self.best)
            if better:
                self.best = record.J
        if self.verbose:
            what = f"J = {record.J:.5g}" if record.ok else f"{record.status}: {record.reason}"
            self._line(f"episode {record.role} {record.iteration + 1}.{record.slot + 1}: {what} "
                       f"({record.simulated_seconds:.0f} s simulated in {record.wall_seconds:.1f} s)")
        self._draw()

    def iteration_done(self, row, text):
        self._line(text)
        self._draw(force=True)

    def finish(self):
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()

    def _status(self):
        elapsed = time.monotonic() - self._t0
        new = self.done - self._done_at_start
        left = ""
        if 0 < new and self.done < self.total:
            left = f", about {_duration(elapsed / new * (self.total - self.done))} left"
        best = "" if self.best is None else f", best J {self.best:.5g}"
        failed = f", {self.failed} failed" if self.failed else ""
        return f"{self.done}/{self.total} episodes{failed}{best}{left}"

    def _draw(self, force=False):
        if not self.enabled:
            return
        now = time.monotonic()
        if self.tty:
            width = 24
            filled = int(width * self.done / max(self.total, 1))
            self.stream.write(f"\r\x1b[K[{'#' * filled}{'.' * (width - filled)}] {self._status()}")
            self.stream.flush()
        elif force or now - self._last_draw > 30:  # not a terminal: a plain line now and then
            self.stream.write(self._status() + "\n")
            self.stream.flush()
            self._last_draw = now

    def _line(self, text):
        if not self.enabled:
            return
        self.stream.write(("\r\x1b[K" if self.tty else "") + text + "\n")
        self.stream.flush()


def _duration(seconds):
    seconds = int(seconds)
    if seconds < 90:
        return f"{seconds} s"
    if seconds < 5400:
        return f"{round(seconds / 60)} min"
    return f"{seconds / 3600:.1f} h"
