"""The progress of a run on stderr: a tqdm bar on a terminal, a line every tenth of the run otherwise."""

import sys
import time

from .outputs import Output


class Progress(Output):
    """One of the Runner's outputs: due after every step, ``write(k)`` moves the bar to step k."""

    def __init__(self, sim, n_steps, tty=None):
        self.sim, self.n = sim, n_steps  # sim: whose time the bar shows (None: update(k, t) gives it)
        self.tty = sys.stderr.isatty() if tty is None else tty
        self.t0 = time.perf_counter()
        self.k0 = 0
        self.next_line = 0.1
        if self.tty:
            from tqdm import tqdm

            self.bar = tqdm(total=n_steps, unit="step", file=sys.stderr, dynamic_ncols=True)

    def restart(self, k):
        """Rates from step k on (the first step compiles the kernels)."""
        self.t0, self.k0 = time.perf_counter(), k
        if self.tty:
            self.bar.reset(total=self.n)
            self.bar.update(k)

    def say(self, line):
        """A line above the bar."""
        from tqdm import tqdm

        tqdm.write(line, file=sys.stderr)

    def write(self, k):
        self.update(k, self.sim.t)

    def update(self, k, t):
        if self.tty:
            self.bar.n = k
            if k % 20 == 0 or k == self.n:
                self.bar.set_postfix_str(f"t={t:.3f}s", refresh=False)
                self.bar.refresh()
        elif k >= self.next_line * self.n:
            el = time.perf_counter() - self.t0
            rate = (k - self.k0) / el if el > 0 else 0
            eta = (self.n - k) / rate if rate > 0 else 0
            print(
                f"  t = {t:.3f} s  step {k}/{self.n}  {rate:.0f} steps/s  ETA {eta:.0f} s", file=sys.stderr, flush=True
            )
            self.next_line += 0.1

    def close(self):
        if self.tty:
            self.bar.close()
