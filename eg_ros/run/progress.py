"""Progress of a run: a live tqdm bar on a terminal, a plain line every PLAIN_EVERY seconds
otherwise."""

from __future__ import annotations

import sys
import time
from typing import TextIO

from tqdm import tqdm

#: Seconds between plain progress lines where the output is a file or a CI log, not a terminal.
PLAIN_EVERY = 30.0


class Progress:
    """Shows steps done of ``total``; call ``update(done)`` as often as you like, ``close()`` at
    the end."""

    def __init__(self, total: int, stream: TextIO | None = None, plain_every: float = PLAIN_EVERY):
        self.stream = stream or sys.stderr
        self.total, self.plain_every = total, plain_every
        self.started = self.last_line = time.monotonic()
        self.done = 0
        self.bar = (
            tqdm(total=total, unit="step", file=self.stream, dynamic_ncols=True)
            if self.stream.isatty()
            else None
        )

    def update(self, done: int) -> None:
        if self.bar is not None:
            self.bar.update(done - self.bar.n)
        elif done > self.done and time.monotonic() - self.last_line >= self.plain_every:
            self._line(done)
        self.done = done

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.done:
            self._line(self.done)

    def _line(self, done: int) -> None:
        self.last_line = time.monotonic()
        text = tqdm.format_meter(
            done, self.total, self.last_line - self.started, unit="step", ncols=0
        )
        print(text, file=self.stream, flush=True)
