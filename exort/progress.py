"""Progress bars with an ETA for long offline jobs (tune, sweep, compare, simulate, replay, report, export,
runs), on tqdm, with one policy for every command.

``progress(total, description)`` is a context manager that yields a ``Bar``: ``bar.update_to(done)`` as the
work advances (absolute, in the bar's unit), ``bar.note(text)`` for a short status after the ETA (e.g. the
best objective so far), ``bar.write(line)`` for a line printed above the bar without tearing it. The bar is
closed on leaving the block, also on an exception or Ctrl-C.

Where the bar shows (``set_mode``, set by the commands' ``--quiet`` and ``--progress`` options,
``add_arguments``): ``auto`` (default) draws on stderr only when stderr is a terminal, so logs and pipes
stay clean; ``never`` (``--quiet``) draws nothing; ``always`` (``--progress``) draws even when stderr is
not a terminal (a CI log, ``script``). Lines given to ``write`` are printed in every mode. Never used inside
a real-time cycle.
"""

from __future__ import annotations

import argparse
import io
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Literal, TextIO

if TYPE_CHECKING:
    from tqdm import tqdm

Mode = Literal["auto", "always", "never"]
_mode: Mode = "auto"


def set_mode(mode: Mode) -> None:
    """Where bars show from now on, for every command in this process (see the module docstring)."""
    global _mode
    _mode = mode


@contextmanager
def using_mode(mode: Mode) -> Iterator[None]:
    """``mode`` inside the block (one command's run), the previous mode after it."""
    previous = _mode
    set_mode(mode)
    try:
        yield
    finally:
        set_mode(previous)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``--quiet`` and ``--progress`` of a command that runs long (``mode_of`` reads them back)."""
    group = p.add_mutually_exclusive_group()
    group.add_argument("--quiet", dest="progress_mode", action="store_const", const="never", default="auto",
                       help="no progress bar (for scripts); the results are printed as usual")
    group.add_argument("--progress", dest="progress_mode", action="store_const", const="always",
                       help="show the progress bar even when stderr is not a terminal")


def mode_of(args: argparse.Namespace) -> Mode:
    """The mode chosen by ``add_arguments``' options (``auto`` for a command without them)."""
    mode: Mode = getattr(args, "progress_mode", "auto")
    return mode


class Bar:
    """One job's bar; a no-op when the mode hides it."""

    def __init__(self, bar: tqdm, stream: TextIO) -> None:
        self._bar = bar
        self._stream = stream

    def update_to(self, done: float) -> None:
        """The work done so far, in the bar's unit."""
        self._bar.update(done - self._bar.n)

    def resumed_at(self, done: float) -> None:
        """The work done before this run (a resumed job found it): counted, but not in the rate or ETA."""
        self._bar.initial = done
        self._bar.n = done

    def note(self, text: str) -> None:
        """A short status shown after the ETA (replaces the previous one)."""
        self._bar.set_postfix_str(text, refresh=False)

    def write(self, line: str) -> None:
        """A line above the bar (printed whether or not the bar shows)."""
        self._bar.write(line, file=self._stream)

    @property
    def shown(self) -> bool:
        return not self._bar.disable


@contextmanager
def progress(total: float, description: str, *, unit: str = "", decimals: int = 0,
             stream: TextIO | None = None) -> Iterator[Bar]:
    """A bar for ``total`` units of work (``unit`` after the counts, e.g. " runs"; counts shown with
    ``decimals``) on ``stream`` (default stderr); work found done by a resumed job: ``Bar.resumed_at``."""
    from tqdm import tqdm  # here, so that building the command line stays fast

    out = stream if stream is not None else sys.stderr
    hidden = _mode == "never" or (_mode == "auto" and not _is_terminal(out))
    counts = f"{{n:.{decimals}f}}/{{total:.{decimals}f}}{unit}"
    columns = _fixed_columns(out)
    bar = tqdm(total=total, desc=description, file=out, disable=hidden, ncols=columns,
               dynamic_ncols=columns is None,
               bar_format=f"{{desc}} {{percentage:3.0f}}%|{{bar}}| {counts} [{{elapsed}}, ETA {{remaining}}]"
                          "{postfix}")
    try:
        yield Bar(bar, out)
    finally:
        bar.close()


#: the bar's width where the stream reports none (a pseudo-terminal of size 0, a forced bar in a log)
FALLBACK_COLUMNS = 100


def _fixed_columns(stream: TextIO) -> int | None:
    """None: follow the terminal's width as it changes; ``FALLBACK_COLUMNS`` where it has none."""
    try:
        return None if os.get_terminal_size(stream.fileno()).columns > 0 else FALLBACK_COLUMNS
    except (AttributeError, OSError, ValueError, io.UnsupportedOperation):
        return FALLBACK_COLUMNS


def _is_terminal(stream: TextIO) -> bool:
    isatty = getattr(stream, "isatty", None)
    return bool(isatty is not None and isatty())
