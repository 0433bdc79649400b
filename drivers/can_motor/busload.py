"""CAN bus-load planning: the bits a deploy config puts on the bus per cycle and per second.

A classical CAN data frame with an 11-bit identifier and n data bytes is 47 + 8n bits (SOF, identifier,
RTR, IDE, r0, DLC, data, CRC, CRC delimiter, ACK slot and delimiter, EOF and the 3-bit interframe
space). Bit stuffing applies to the 34 + 8n bits from SOF to the end of the CRC; in the worst case the
first stuff bit comes after 5 equal bits and every further one after 4 (a stuff bit starts the next run),
which gives ⌊(34 + 8n − 1) / 4⌋ stuff bits (Davis et al., "Controller Area Network (CAN) schedulability
analysis: refuted, revisited and revised", 2007). With a 29-bit identifier: 67 + 8n and ⌊(54 + 8n − 1) / 4⌋.

Per cycle: SYNC (0 bytes), every RPDO and every TPDO (a TPDO with transmission type k counts 1/k).
Per second: the heartbeats of the master and of every drive. EMCY and SDO traffic are sporadic and not
planned. The load at the configured rate must stay within ``bus.max_load`` (default 70 %).
"""

from __future__ import annotations

from dataclasses import dataclass

from drivers.can_motor import objects as ob
from drivers.can_motor.config import DeployConfig


def frame_bits(n_bytes: int, *, extended: bool = False, stuffing: bool = True) -> int:
    """Bits on the wire for one data frame of ``n_bytes`` (0-8), worst-case stuffing included."""
    if not 0 <= n_bytes <= 8:
        raise ValueError(f"a classical CAN frame carries 0-8 bytes, not {n_bytes}")
    base, stuffed = (67, 54) if extended else (47, 34)
    bits = base + 8 * n_bytes
    if stuffing:
        bits += (stuffed + 8 * n_bytes - 1) // 4
    return bits


@dataclass(frozen=True, slots=True)
class PlannedFrame:
    """One frame of the plan: ``per_cycle`` (cyclic) or ``per_second`` (background) times."""

    name: str
    cob_id: int
    dlc: int
    bits: int
    per_cycle: float = 0.0
    per_second: float = 0.0


@dataclass(frozen=True, slots=True)
class BusLoadPlan:
    """The cyclic and background frames of a config and the resulting load."""

    config_name: str
    bitrate: int
    rate_hz: float
    max_load: float
    cyclic: tuple[PlannedFrame, ...]
    background: tuple[PlannedFrame, ...]

    @property
    def bits_per_cycle(self) -> float:
        return sum(f.bits * f.per_cycle for f in self.cyclic)

    @property
    def background_bps(self) -> float:
        return sum(f.bits * f.per_second for f in self.background)

    def load_at(self, rate_hz: float) -> float:
        """Share of the bus [0..] at a cycle rate [Hz]."""
        return (self.bits_per_cycle * rate_hz + self.background_bps) / self.bitrate

    @property
    def load(self) -> float:
        return self.load_at(self.rate_hz)

    @property
    def max_rate_hz(self) -> float:
        """The highest cycle rate [Hz] that keeps the load within ``max_load``."""
        return max(0.0, (self.max_load * self.bitrate - self.background_bps) / self.bits_per_cycle)

    @property
    def fits(self) -> bool:
        return self.load <= self.max_load

    @property
    def cycle_time_s(self) -> float:
        """Time the cyclic frames occupy the bus in one cycle [s]."""
        return self.bits_per_cycle / self.bitrate

    def refusal(self) -> str:
        """Why the plan is refused, with the numbers (empty when it fits)."""
        if self.fits:
            return ""
        return (f"{self.config_name}: bus load {self.load:.1%} at {self.rate_hz:g} Hz exceeds the allowed "
                f"{self.max_load:.0%} of {self.bitrate / 1e6:g} Mbit/s ({self.bits_per_cycle:.0f} bits per "
                f"cycle, worst-case stuffing); the highest feasible rate is {self.max_rate_hz:.0f} Hz")


def plan_bus_load(config: DeployConfig) -> BusLoadPlan:
    """The bus-load plan of a deploy config (no bus needed)."""
    cyclic = [PlannedFrame("SYNC", ob.SYNC_COB, 0, frame_bits(0), per_cycle=1.0)]
    background = [PlannedFrame(f"heartbeat master (node {config.master.node_id})",
                               ob.heartbeat_cob(config.master.node_id), 1, frame_bits(1),
                               per_second=1000.0 / config.master.heartbeat_ms)]
    for d in config.drives:
        for k, p in enumerate(d.rpdos):
            cyclic.append(PlannedFrame(f"RPDO{k + 1} {d.label}: {', '.join(p.names)}", p.cob_id, p.size,
                                       frame_bits(p.size), per_cycle=1.0))
        for k, p in enumerate(d.tpdos):
            every = p.transmission_type if 1 <= p.transmission_type <= 240 else 1
            cyclic.append(PlannedFrame(f"TPDO{k + 1} {d.label}: {', '.join(p.names)}", p.cob_id, p.size,
                                       frame_bits(p.size), per_cycle=1.0 / every))
        if d.heartbeat_ms > 0:
            background.append(PlannedFrame(f"heartbeat {d.label}", ob.heartbeat_cob(d.node_id), 1, frame_bits(1),
                                           per_second=1000.0 / d.heartbeat_ms))
    return BusLoadPlan(config.name, config.bus.bitrate, config.rate_hz, config.bus.max_load,
                       tuple(cyclic), tuple(background))


def format_plan(plan: BusLoadPlan) -> str:
    """A human-readable table of the plan."""
    lines = [
        f"{plan.config_name}: {len(plan.cyclic)} frames per cycle at {plan.rate_hz:g} Hz on "
        f"{plan.bitrate / 1e6:g} Mbit/s (frame bits = 47 + 8n + worst-case stuffing)",
        f"  {'COB-ID':>6}  {'DLC':>3}  {'bits':>4}  {'per cycle':>9}  frame",
    ]
    for f in plan.cyclic:
        lines.append(f"  0x{f.cob_id:03X}  {f.dlc:>3}  {f.bits:>4}  {f.per_cycle:>9.2f}  {f.name}")
    lines.append(f"  {'':>6}  {'':>3}  {'':>4}  {'per s':>9}  background")
    for f in plan.background:
        lines.append(f"  0x{f.cob_id:03X}  {f.dlc:>3}  {f.bits:>4}  {f.per_second:>9.1f}  {f.name}")
    lines += [
        f"  bits per cycle: {plan.bits_per_cycle:.0f} ({plan.cycle_time_s * 1e6:.0f} µs of bus time per cycle)",
        f"  background: {plan.background_bps / 1e3:.1f} kbit/s",
        f"  bus load at {plan.rate_hz:g} Hz: {plan.load:.1%} (allowed {plan.max_load:.0%})",
        f"  highest feasible rate: {plan.max_rate_hz:.0f} Hz",
        "  verdict: " + ("fits" if plan.fits else "REFUSED, " + plan.refusal()),
    ]
    return "\n".join(lines)
