"""The process pool of the offline commands (``exort sweep``, ``exort tune``). Never in a real-time loop.

``worker_pool(n)`` forks ``n`` workers that ignore SIGINT: Ctrl-C reaches the whole process group, and
only the parent should handle it (stop, keep what is finished, say so). The pool's exit terminates the
workers.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
from multiprocessing.pool import Pool


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def worker_pool(workers: int) -> Pool:
    """A fork pool of ``workers`` processes that leave Ctrl-C to the parent (use it as a context manager)."""
    return mp.get_context("fork").Pool(workers, initializer=_ignore_sigint)
