"""A progress bar for campaigns: trials done, rate, time left. On a terminal it redraws
one line; into a log (CI) it writes a line at every tenth of the way."""
from __future__ import annotations

import sys
import threading
import time


def _clock(seconds: float) -> str:
    seconds = int(seconds)
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


class Progress:
    def __init__(self, total: int, stream=sys.stderr, width: int = 30):
        self.total, self.done, self.skipped = total, 0, 0
        self.stream, self.width = stream, width
        self.started = time.monotonic()
        self.lock = threading.Lock()
        self.tty = stream.isatty()
        self.next_report = 0.1

    def advance(self, n: int = 1, skipped: bool = False) -> None:
        with self.lock:
            self.done += n
            self.skipped += n if skipped else 0
            fraction = self.done / self.total if self.total else 1.0
            if self.tty or fraction >= self.next_report or self.done == self.total:
                while self.next_report <= fraction:
                    self.next_report += 0.1
                self.stream.write(("\r" if self.tty else "") + self.line()
                                  + ("" if self.tty else "\n"))
                self.stream.flush()

    def note(self, text: str) -> None:
        """A line of its own above the bar (on a terminal, the bar is redrawn under it)."""
        with self.lock:
            self.stream.write(("\r\033[K" if self.tty else "") + text + "\n")
            self.stream.flush()

    def line(self) -> str:
        ran = self.done - self.skipped
        elapsed = time.monotonic() - self.started
        rate = ran / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        filled = int(self.width * self.done / self.total) if self.total else self.width
        eta = _clock(left) if left == left else "?"
        return (f"[{'#' * filled}{'.' * (self.width - filled)}] {self.done}/{self.total} trials"
                f" ({self.skipped} kept from before), {rate:.1f} trials/s, ETA {eta}")

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
