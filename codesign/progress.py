"""Progress of a long command on stderr: a one-line bar redrawn in place on a
terminal (episodes done of total, time left, best so far), plain lines
otherwise so logs and CI output stay readable.

On a terminal the bar is cut to the terminal's width (a wrapped line cannot
be redrawn in place), and log records written to the same stream (``-v``)
clear the bar first and redraw it after, so neither garbles the other.
"""
from __future__ import annotations

import logging
import os
import shutil
import sys
import time

from .specs import values_text

__all__ = ["Progress"]


class Progress:
    """Episodes done of total, time left and the best so far, plus a line per
    finished iteration.

    Parameters
    ----------
    enabled : bool
        False: silent (``-q``).
    verbose : bool
        A line per finished episode as well (``-v``).
    stream : file, optional
        Default sys.stderr.
    sense : {"min", "max"}
        Which J is the best.
    design : DesignSpace, optional
        Names and units of the design vector (``scenario.design``): the best
        episode's design is shown with the best J.  Without it the status
        shows the perceived optimum of the latest iteration.
    """

    def __init__(self, enabled=True, verbose=False, stream=None, sense="min", design=None):
        self.enabled, self.verbose, self.sense, self.design = enabled, verbose, sense, design
        self.stream = stream or sys.stderr
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.total = self.done = self.failed = 0
        self.best = None
        self.best_design = None  # typed {name: value} of the best episode, when ``design`` is known
        self.optimum = None      # typed perceived optimum of the latest iteration row
        self._t0 = time.monotonic()
        self._done_at_start = 0
        self._last_draw = 0.0
        self._last_plain = None
        self._bar_shown = False
        self._handlers = []

    def start(self, total, done=0):
        self.total, self.done, self._done_at_start = total, done, done
        self._t0 = time.monotonic()
        if self.tty:
            self._guard_logging()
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
                if self.design is not None:
                    try:
                        self.best_design = self.design.typed(record.design)
                    except (TypeError, ValueError, AttributeError):
                        self.best_design = None
        if self.verbose:
            what = f"J = {record.J:.5g}" if record.ok else f"{record.status}: {record.reason}"
            self._line(f"episode {record.role} {record.iteration + 1}.{record.slot + 1}: {what} "
                       f"({record.simulated_seconds:.0f} s simulated in {record.wall_seconds:.1f} s)")
        self._draw()

    def iteration_done(self, row, text):
        if isinstance(row, dict) and isinstance(row.get("best_design"), dict):
            self.optimum = row["best_design"]
        self._line(text)
        self._draw(force=True)

    def finish(self):
        if self.tty:
            if self._bar_shown:
                self.stream.write("\n")
                self.stream.flush()
            self._bar_shown = False
        elif self.enabled and self._status() != self._last_plain:
            self._plain(self._status())
        self._release_logging()

    # -- drawing -----------------------------------------------------------
    def _status(self, compact=False):
        elapsed = time.monotonic() - self._t0
        new = self.done - self._done_at_start
        left = ""
        if 0 < new and self.done < self.total:
            left = f", {_duration(elapsed / new * (self.total - self.done))} left"
        best = ""
        if self.best is not None:
            best = f", best J {self.best:.5g}"
            if self.best_design and not compact:
                best += " at " + _design_text(self.best_design)
        if self.optimum and not self.best_design and not compact:
            best += ", p* " + _design_text(self.optimum)  # the perceived optimum of the latest iteration
        failed = f", {self.failed} failed" if self.failed else ""
        return f"{self.done}/{self.total} episodes{failed}{left}{best}"  # what matters most survives a cut

    def _draw(self, force=False):
        if not self.enabled:
            return
        now = time.monotonic()
        if self.tty:
            self.stream.write("\r\x1b[K" + self._bar())
            self.stream.flush()
            self._bar_shown = True
        elif force or now - self._last_draw > 30:  # not a terminal: a plain line now and then
            self._plain(self._status())
            self._last_draw = now

    def _bar(self):
        columns = shutil.get_terminal_size((100, 24)).columns

        def bar(status):
            width = max(8, min(24, columns // 6))  # steady on a given terminal; leaves room for the figures
            filled = int(width * self.done / max(self.total, 1))
            return f"[{'#' * filled}{'.' * (width - filled)}] {status}"

        text = bar(self._status())
        if len(text) > columns - 1:  # a wrapped bar cannot be redrawn in place: drop the design, then cut
            text = bar(self._status(compact=True))
        if len(text) > columns - 1:
            text = text[:max(columns - 2, 10)] + "~"
        return text

    def _plain(self, text):
        self.stream.write(text + "\n")
        self.stream.flush()
        self._last_plain = text

    def _line(self, text):
        if not self.enabled:
            return
        self.stream.write(("\r\x1b[K" if self.tty else "") + text + "\n")
        self.stream.flush()
        self._bar_shown = False

    # -- log records on the same terminal ----------------------------------
    def _guard_logging(self):
        """Route the root logger's handlers that write to our stream through
        a proxy that clears the bar before a record and redraws it after."""
        for handler in logging.getLogger().handlers:
            if isinstance(handler, logging.StreamHandler) and getattr(handler, "stream", None) is self.stream:
                handler.setStream(_BarSafeStream(self.stream, self))
                self._handlers.append(handler)

    def _release_logging(self):
        for handler in self._handlers:
            handler.setStream(self.stream)
        self._handlers = []


class _BarSafeStream:
    """A stream for logging handlers while the bar is shown: clears the bar's
    line before a record and redraws the bar after it (in this process only)."""

    def __init__(self, stream, progress):
        self._stream, self._progress, self._pid = stream, progress, os.getpid()

    def write(self, text):
        p = self._progress
        ours = os.getpid() == self._pid
        if ours and p._bar_shown:
            self._stream.write("\r\x1b[K")
            p._bar_shown = False
        self._stream.write(text)
        if ours and text.endswith("\n"):
            self._stream.write(p._bar())
            p._bar_shown = True
        return len(text)

    def flush(self):
        self._stream.flush()

    def isatty(self):
        return self._stream.isatty()

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _design_text(values):
    return values_text(values)


def _duration(seconds):
    seconds = int(seconds)
    if seconds < 90:
        return f"{seconds} s"
    if seconds < 5400:
        return f"{round(seconds / 60)} min"
    return f"{seconds / 3600:.1f} h"
