"""A full memory fence, compiled: the ordering the telemetry ring's seqlock needs on any CPU.

``memory_fence()`` is one LLVM ``fence seq_cst``, compiled by numba for the host: ``lock or`` on x86-64,
``dmb ish`` on aarch64. Every load and store the calling thread issued before it (numpy's and Python's
included) becomes visible to other CPUs before any it issues after it, and no later load is satisfied
before an earlier one. x86's own ordering (TSO) already keeps stores in order and loads in order; ARM's
keeps neither, so without this fence a reader on another core could see a row's new sequence number
before the row, or read a row's data after its sequence check. ``ring.py`` states where it fences.

Real-time safe: no allocation, no lock, no system call; one compiled call (about 0.1 µs). Where numba's
JIT is off (``NUMBA_DISABLE_JIT``, as in the vcan VM) an intrinsic cannot run: the fence is then a lock
taken and released, whose atomic read-modify-writes in the C library are full barriers on both CPUs.
"""

from __future__ import annotations

import threading
from typing import Any

from numba import config, njit, types
from numba.extending import intrinsic


@intrinsic
def _fence_seq_cst(typingctx: Any) -> Any:
    """The LLVM instruction ``fence seq_cst``, as a numba intrinsic."""
    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        builder.fence("seq_cst")
        return context.get_dummy_value()

    return types.void(), codegen


if getattr(config, "DISABLE_JIT", False):
    _BARRIER = threading.Lock()

    def memory_fence() -> None:
        """Order every memory access before the call before every access after it (JIT off: a lock)."""
        with _BARRIER:
            pass
else:
    @njit(types.void(), cache=True, nogil=True)
    def memory_fence() -> None:
        """Order every memory access before the call before every access after it (see the module docstring)."""
        _fence_seq_cst()  # type: ignore[call-arg]  # numba supplies the typing context
