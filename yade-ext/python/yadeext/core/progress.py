"""A periodic progress line with rate and ETA for long runs (stderr, one line every few seconds)."""
import sys
import time as _time


class ProgressLine:
    def __init__(self, total, label="run", unit="s", interval_s=2.0, stream=None, particles=0):
        self.total = float(total)
        self.label = label
        self.unit = unit
        self.interval_s = interval_s
        self.stream = stream if stream is not None else sys.stderr
        self.particles = particles
        self.start = _time.perf_counter()
        self.last = self.start
        self.steps = 0

    def update(self, done, steps_done, force=False):
        now = _time.perf_counter()
        if not force and now - self.last < self.interval_s:
            return
        self.last = now
        elapsed = now - self.start
        frac = min(max(done / self.total, 0.0), 1.0) if self.total > 0 else 1.0
        eta = elapsed * (1.0 - frac) / frac if frac > 0 else float("inf")
        rate = self.particles * steps_done / elapsed if elapsed > 0 else 0.0
        self.stream.write(
            f"[{self.label}] {100 * frac:5.1f}%  {done:.4g}/{self.total:.4g} {self.unit}  "
            f"{steps_done} steps  {rate:.3g} particle-steps/s  elapsed {elapsed:.1f} s  ETA {eta:.1f} s\n")
        self.stream.flush()
