"""The telemetry ring: ordering, independent cursors, drop accounting, a concurrent consumer, a consumer in
another process (shared memory) and the segment's removal."""

from __future__ import annotations

import gc
import multiprocessing
import threading
from multiprocessing.connection import Connection
from pathlib import Path

import numba
import numpy as np
import pytest

from exort.telemetry.ring import Ring, RingHandle, RingReader, SampleLayout, loop_layout, run_state_code
from exort.telemetry.segments import SHM_DIR

JOINTS = ["a", "b", "c"]


def scalar_layout() -> SampleLayout:
    return SampleLayout([("seq", 1, "", False), ("x", 3, "", True)], JOINTS)


def push_seq(ring: Ring, start: int, count: int) -> None:
    row = ring.layout.row()
    for k in range(start, start + count):
        row[0] = k
        row[1:] = k * 10.0
        ring.push(row)


def test_layout_offsets_labels_and_views() -> None:
    lay = loop_layout(JOINTS, {"sigma": 3, "gain": 1})
    assert lay.width == sum(ch.width for ch in lay.channels.values())
    assert len(lay.labels()) == lay.width
    assert "q.b" in lay.labels() and "diag.gain" in lay.labels()
    row = lay.row()
    lay.view(row, "q")[:] = [1.0, 2.0, 3.0]
    assert row[lay.slice("q")].tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(KeyError, match="no telemetry channel 'qq'"):
        lay.channel("qq")
    with pytest.raises(ValueError, match="duplicate"):
        SampleLayout([("q", 1, "", False), ("q", 1, "", False)])
    with pytest.raises(ValueError, match="per-joint channel"):
        SampleLayout([("q", 2, "", True)], JOINTS)
    assert run_state_code("RUNNING") >= 0 and run_state_code("nonsense") == -1.0


def test_readers_have_independent_cursors_and_see_rows_in_order() -> None:
    ring = Ring(scalar_layout(), capacity=16)
    a = ring.reader("a")
    push_seq(ring, 0, 5)
    b = ring.reader("b", start="now")
    push_seq(ring, 5, 5)
    rows_a, drop_a = a.drain()
    rows_b, drop_b = b.drain()
    assert rows_a[:, 0].tolist() == list(range(10)) and drop_a == 0
    assert rows_b[:, 0].tolist() == list(range(5, 10)) and drop_b == 0
    assert a.drain()[0].shape == (0, ring.layout.width)
    with pytest.raises(ValueError, match="exists already"):
        ring.reader("a")


def test_max_rows_and_wrap_around() -> None:
    ring = Ring(scalar_layout(), capacity=8)
    r = ring.reader("r")
    push_seq(ring, 0, 6)
    first, _ = r.drain(max_rows=4)
    push_seq(ring, 6, 5)  # wraps the buffer
    rest, dropped = r.drain()
    assert first[:, 0].tolist() == [0, 1, 2, 3]
    assert rest[:, 0].tolist() == list(range(4, 11)) and dropped == 0
    assert (rest[:, 1] == rest[:, 0] * 10).all()


def test_a_slow_reader_loses_the_oldest_rows_and_counts_them() -> None:
    ring = Ring(scalar_layout(), capacity=8)
    r = ring.reader("slow")
    push_seq(ring, 0, 30)
    rows, dropped = r.drain()
    assert dropped == 30 - 8 and r.dropped == dropped
    assert rows[:, 0].tolist() == list(range(22, 30))
    assert ring.latest(3)[:, 0].tolist() == [27, 28, 29]


def test_a_push_in_place_is_hidden_until_published_and_its_overwrite_counts_as_a_loss() -> None:
    """``begin`` / ``publish`` (the loop's push without a staging copy): readers never return a row before it
    is published, and a row whose slot a begun push is overwriting is reported lost, not returned."""
    ring = Ring(scalar_layout(), capacity=4)
    r = ring.reader("r")
    push_seq(ring, 0, 4)  # full: the next push overwrites row 0
    slot = ring.begin()
    assert slot == 0
    ring.buffer[slot] = [4.0, 40.0, 40.0, 40.0]
    rows, dropped = r.drain()
    assert rows[:, 0].tolist() == [1, 2, 3] and dropped == 1  # row 0 is being overwritten; row 4 not yet out
    ring.publish()
    rows, dropped = r.drain()
    assert rows.tolist() == [[4.0, 40.0, 40.0, 40.0]] and dropped == 0
    assert ring.written == ring.started == 5


def test_concurrent_consumer_never_sees_a_torn_or_missing_row() -> None:
    """Every row is either delivered intact, in order, or counted as dropped."""
    ring = Ring(scalar_layout(), capacity=64)
    r = ring.reader("c")
    total = 50_000
    got: list[np.ndarray] = []
    dropped = 0
    done = threading.Event()

    def consume() -> None:
        nonlocal dropped
        while not done.is_set() or r.lag:
            rows, d = r.drain(max_rows=37)
            got.append(rows)
            dropped += d

    t = threading.Thread(target=consume)
    t.start()
    push_seq(ring, 0, total)
    done.set()
    t.join()
    rows = np.concatenate(got)
    assert len(rows) + dropped == total
    assert np.all(np.diff(rows[:, 0]) > 0)
    assert (rows[:, 1:] == rows[:, :1] * 10).all()  # no torn rows


def test_difference_channels_are_computed_for_every_row_a_reader_returns() -> None:
    lay = SampleLayout([("a", 3, "", True), ("b", 3, "", True), ("d", 3, "", True)], JOINTS,
                       differences=[("d", "a", "b")])
    ring = Ring(lay, capacity=4)
    reader = ring.reader("r")
    row = lay.row()
    for k in range(6):  # the producer leaves d at 0; the ring wraps
        lay.view(row, "a")[:] = [k, 2.0 * k, 0.5]
        lay.view(row, "b")[:] = [1.0, k * k, 0.5]
        ring.push(row)
    assert np.all(lay.view(ring.buffer, "d") == 0.0)
    rows, dropped = reader.drain()
    assert dropped == 2
    np.testing.assert_array_equal(lay.view(rows, "d"), lay.view(rows, "a") - lay.view(rows, "b"))
    assert lay.view(rows, "d")[:, 1].tolist() == [2.0 * k - k * k for k in range(2, 6)]
    np.testing.assert_array_equal(lay.view(ring.latest(2), "d"), lay.view(rows[-2:], "d"))
    with pytest.raises(ValueError, match="widths differ"):
        SampleLayout([("a", 3, "", True), ("s", 1, "", False)], JOINTS, differences=[("s", "a", "a")])


def _drain_in_child(handle: RingHandle, cursor: int, out: Connection) -> None:
    rows, dropped = RingReader(Ring.attach(handle), "child", cursor).drain()
    out.send((rows, dropped))


def test_another_process_reads_the_rows_through_shared_memory() -> None:
    ring = Ring(scalar_layout(), capacity=8)
    push_seq(ring, 0, 11)  # 3 rows overwritten
    ctx = multiprocessing.get_context("spawn")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_drain_in_child, args=(ring.handle, 0, child))
    proc.start()
    rows, dropped = parent.recv()
    proc.join(30)
    assert rows[:, 0].tolist() == list(range(3, 11)) and dropped == 3
    assert np.array_equal(rows, ring.latest(8))


def test_the_shared_segment_is_removed_with_its_ring() -> None:
    ring = Ring(scalar_layout(), capacity=8)
    path = Path(SHM_DIR) / ring.handle.name
    assert path.exists()
    attached = Ring.attach(ring.handle)
    del attached  # an attached ring never unlinks
    assert path.exists()
    del ring
    gc.collect()
    assert not path.exists()


def test_a_missing_or_full_shared_memory_directory_is_a_clear_start_up_error(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """No /dev/shm (a bare initramfs) or a full one (a small container tmpfs) fails at start-up, naming the
    directory and what to do, instead of a bare FileNotFoundError or a SIGBUS at the first page touched."""
    import errno

    from exort.telemetry import segments
    from hal.errors import HalError

    layout = loop_layout(["a", "b"])
    monkeypatch.setattr(segments, "SHM_DIR", str(tmp_path / "no-shm"))
    with pytest.raises(HalError, match=r"no-shm does not exist.*mount -t tmpfs"):
        Ring(layout, 16)
    monkeypatch.setattr(segments, "SHM_DIR", str(tmp_path))

    def full(fd: int, offset: int, length: int) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(segments.os, "posix_fallocate", full)
    with pytest.raises(HalError, match=r"cannot reserve .* MiB .*No space left"):
        Ring(layout, 16)
    assert list(tmp_path.iterdir()) == []  # the half-made segment is removed


@pytest.mark.skipif(bool(getattr(numba.config, "DISABLE_JIT", False)),
                    reason="inspects numba's compiled IR, and the JIT is off (NUMBA_DISABLE_JIT)")
def test_the_seqlock_fence_is_a_full_barrier_on_x86_and_on_arm() -> None:
    """The ring's fence compiles to LLVM's ``fence seq_cst``, which LLVM lowers to ``dmb ish`` on aarch64
    (the barrier a weakly ordered CPU needs) and to a locked instruction on x86-64."""
    import llvmlite.binding as llvm
    from numba import njit, types

    from exort.telemetry.fence import memory_fence

    fresh = njit(types.void(), cache=False)(memory_fence.py_func)  # the cached one keeps no IR
    ir = fresh.inspect_llvm(fresh.signatures[0])
    assert "fence seq_cst" in ir
    llvm.initialize_all_targets()
    llvm.initialize_all_asmprinters()
    module = llvm.parse_assembly("define void @f() {\n  fence seq_cst\n  ret void\n}\n")
    lowered = {triple: llvm.Target.from_triple(triple).create_target_machine().emit_assembly(module)
               for triple in ("aarch64-unknown-linux-gnu", "x86_64-unknown-linux-gnu")}
    assert "dmb\tish" in lowered["aarch64-unknown-linux-gnu"]
    assert "lock" in lowered["x86_64-unknown-linux-gnu"] or "mfence" in lowered["x86_64-unknown-linux-gnu"]


def test_closing_a_ring_removes_its_segment_now_and_keeps_the_mapping(tmp_path: Path) -> None:
    from exort.telemetry.segments import SHM_DIR as DIR

    ring = Ring(SampleLayout([("x", 1, "", False)]), 4)
    path = Path(DIR) / ring.handle.name
    assert path.exists()
    ring.close()
    assert not path.exists()
    ring.push(np.ones(1))  # the mapping is still the producer's
    assert ring.written == 1
    ring.close()  # idempotent
