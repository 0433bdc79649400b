"""When an emulated drive's TPDOs go out, by transmission type (CiA 301 7.4.8.3, object 0x180x:02).

- 1-240: synchronous, every n-th SYNC;
- 0: synchronous acyclic: at a SYNC, when the data differ from the last sent;
- 252: synchronous, remote request only: sampled at each SYNC, sent on RTR;
- 253: asynchronous, remote request only: sampled and sent on RTR;
- 254, 255: event-driven: sent when the data change, and when the event timer (0x180x:05, ms) runs out
  since the last one (0: no timer); never again before the inhibit time (0x180x:03, in 100 µs; 0: none)
  has passed since the last one (CiA 301 7.5.2.35): a change or a timer within it goes out when it ends,
  with the data as sampled then.
An RTR is answered for any valid TPDO whose COB-ID allows it (0x180x:01 bit 30 clear). Times: the
emulator's time base [s]. Runs on the emulator's thread; not real-time.
"""

from __future__ import annotations

from collections.abc import Callable

from drivers.can_motor.emulator.dictionary import Pdo

Frame = tuple[int, bytes]
#: a TPDO's payload sampled now
Pack = Callable[[Pdo], bytes]


class TpdoProducer:
    """The TPDO schedule of one drive; ``pack`` samples a PDO's payload now."""

    def __init__(self, pack: Pack) -> None:
        self.pack = pack
        self.tpdos: list[Pdo] = []
        self._last: list[bytes | None] = []
        self._sent_at: list[float] = []
        self._sampled: list[bytes | None] = []
        self._held: list[bool] = []  # an event-driven TPDO due, but held back by its inhibit time

    def reset(self, tpdos: list[Pdo]) -> None:
        """A new PDO configuration (power on, NMT reset, an SDO write to a PDO or heartbeat object): nothing
        sent yet, so each event-driven TPDO goes out at its first chance in OPERATIONAL (timers from time 0)."""
        self.tpdos = tpdos
        self._last = [None] * len(tpdos)
        self._sent_at = [0.0] * len(tpdos)
        self._sampled = [None] * len(tpdos)
        self._held = [False] * len(tpdos)

    def _send(self, k: int, data: bytes, now: float) -> Frame:
        self._last[k] = data
        self._sent_at[k] = now
        return self.tpdos[k].cob_id, data

    def on_sync(self, sync_count: int, now: float) -> list[Frame]:
        """The TPDOs a SYNC (the ``sync_count``-th since NMT start) sends."""
        out = []
        for k, p in enumerate(self.tpdos):
            tt = p.transmission_type
            if not p.valid or p.codec is None or tt > 252:
                continue
            if tt == 252:
                self._sampled[k] = self.pack(p)
            elif tt == 0:
                data = self.pack(p)
                if data != self._last[k]:
                    out.append(self._send(k, data, now))
            elif not sync_count % tt:
                out.append(self._send(k, self.pack(p), now))
        return out

    def on_rtr(self, cob_id: int, now: float) -> list[Frame]:
        """A remote request for ``cob_id``: that TPDO (type 252: as sampled at the last SYNC), if RTR is allowed."""
        for k, p in enumerate(self.tpdos):
            if p.valid and p.rtr and p.codec is not None and p.cob_id == cob_id:
                sampled = self._sampled[k] if p.transmission_type == 252 else None
                return [self._send(k, sampled if sampled is not None else self.pack(p), now)]
        return []

    def on_time(self, now: float) -> list[Frame]:
        """The event-driven TPDOs due at ``now``: changed data, or an event timer run out; one within its inhibit
        time since the last is held until it ends."""
        out = []
        for k, p in enumerate(self.tpdos):
            if not p.valid or p.codec is None or p.transmission_type < 254:
                continue
            data = self.pack(p)
            if data != self._last[k] or (p.event_timer and now >= self._sent_at[k] + p.event_timer):
                inhibited = self._last[k] is not None and now < self._sent_at[k] + p.inhibit_time
                self._held[k] = inhibited
                if not inhibited:
                    out.append(self._send(k, data, now))
        return out

    def next_due(self) -> float | None:
        """When the next event timer runs out or a held TPDO's inhibit time ends, if any."""
        due = []
        for k, p in enumerate(self.tpdos):
            if not p.valid or p.transmission_type < 254:
                continue
            if self._held[k]:
                due.append(self._sent_at[k] + p.inhibit_time)
            elif p.event_timer:
                due.append(self._sent_at[k] + max(p.event_timer, p.inhibit_time))
        return min(due) if due else None
