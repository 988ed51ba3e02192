"""The progress of a sweep on stderr: a tqdm bar on a terminal; elsewhere (a log file, a batch
job's output) a plain line now and then, since a bar redrawn with carriage returns turns into
one unreadable line there."""

import math
import sys
from time import monotonic

from tqdm import tqdm

LOG_EVERY_S = 30.0          # a log line at least this often while instances finish ...
LOG_FRACTION = 0.1          # ... and whenever another tenth of the work to do is done


class Progress:
    """Instances done out of `total`. `done` of them were done before (chunks resumed from
    disk): they count as done but not in the rate, which is this run's own. quiet: print
    nothing. stream: default sys.stderr."""

    def __init__(self, total, done=0, quiet=False, stream=None):
        self.total, self.initial, self.done = total, done, done
        self.stream = stream or sys.stderr
        self.bar, self.logging = None, False
        if quiet:
            return
        if self.stream.isatty():
            self.bar = tqdm(total=total, initial=done, unit="inst", file=self.stream, dynamic_ncols=True)
            return
        self.logging = True
        self.t0 = self.last_t = monotonic()
        self.step = max(1, math.ceil(LOG_FRACTION * (total - done)))
        self.next_mark = done + self.step
        self.logged = done
        resumed = f", {done} resumed from chunks on disk" if done else ""
        self._line(f"{done}/{total} instances{resumed}")

    def update(self, n):
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
        elif self.logging:
            now = monotonic()
            if self.done >= self.next_mark or now - self.last_t >= LOG_EVERY_S:
                self._log(now)

    def close(self):
        if self.bar is not None:
            self.bar.close()
        elif self.logging and self.logged != self.done:
            self._log(monotonic())

    def _log(self, now):
        rate = (self.done - self.initial) / max(now - self.t0, 1e-9)
        eta = f"{(self.total - self.done) / rate:.0f} s" if rate > 0 else "unknown"
        self._line(f"{self.done}/{self.total} instances, {rate:.1f} inst/s, ETA {eta}")
        self.last_t, self.logged = now, self.done
        while self.next_mark <= self.done:
            self.next_mark += self.step

    def _line(self, text):
        print(text, file=self.stream, flush=True)
