"""The CiA 402 (IEC 61800-7-201) power drive system state machine, as tables.

- ``State``: the eight states of the power state machine.
- ``STATUSWORD_STATES``: (mask, value) pairs of statusword 0x6041 bits 0-3, 5, 6 → ``State``.
- ``Command``: the controlword 0x6040 device control commands, each a (mask, value) that the drive
  matches and the canonical word that a master sends.
- ``TRANSITIONS``: a table keyed by (from state, to state) carrying the specification's transition
  number and the command that causes it (``None``: the drive makes it by itself).
- ``ROUTE``: for every (state, target) the first transition on the shortest path, so that a master
  reaches any target one transition per cycle; ``ROUTE_HELD`` the same without entering OPERATION ENABLED.
- ``device_transition``: the drive's side, which transition a received controlword triggers.

Fault reset (transition 15) is a rising edge of controlword bit 7. Everything here is table look-ups
and integer masks: real-time safe.
"""

from __future__ import annotations

import enum
from collections import deque
from dataclasses import dataclass
from typing import Final


class State(enum.IntEnum):
    """Power state machine states."""

    NOT_READY_TO_SWITCH_ON = 0
    SWITCH_ON_DISABLED = 1
    READY_TO_SWITCH_ON = 2
    SWITCHED_ON = 3
    OPERATION_ENABLED = 4
    QUICK_STOP_ACTIVE = 5
    FAULT_REACTION_ACTIVE = 6
    FAULT = 7

    @property
    def label(self) -> str:
        return self.name.replace("_", " ")


#: statusword (mask, value) → state; bits: 0 ready to switch on, 1 switched on, 2 operation enabled,
#: 3 fault, 5 quick stop (active low), 6 switch on disabled.
STATUSWORD_STATES: Final[tuple[tuple[int, int, State], ...]] = (
    (0x004F, 0x0000, State.NOT_READY_TO_SWITCH_ON),
    (0x004F, 0x0040, State.SWITCH_ON_DISABLED),
    (0x006F, 0x0021, State.READY_TO_SWITCH_ON),
    (0x006F, 0x0023, State.SWITCHED_ON),
    (0x006F, 0x0027, State.OPERATION_ENABLED),
    (0x006F, 0x0007, State.QUICK_STOP_ACTIVE),
    (0x004F, 0x000F, State.FAULT_REACTION_ACTIVE),
    (0x004F, 0x0008, State.FAULT),
)

#: the statusword bits 0-3, 5, 6 that a drive reports in each state (bit 5 set where it is "don't care")
STATE_BITS: Final[dict[State, int]] = {
    State.NOT_READY_TO_SWITCH_ON: 0x0000,
    State.SWITCH_ON_DISABLED: 0x0040,
    State.READY_TO_SWITCH_ON: 0x0021,
    State.SWITCHED_ON: 0x0023,
    State.OPERATION_ENABLED: 0x0027,
    State.QUICK_STOP_ACTIVE: 0x0007,
    State.FAULT_REACTION_ACTIVE: 0x000F,
    State.FAULT: 0x0008,
}

# statusword bits beyond the state
SW_VOLTAGE_ENABLED: Final = 1 << 4
SW_WARNING: Final = 1 << 7
SW_REMOTE: Final = 1 << 9
SW_TARGET_REACHED: Final = 1 << 10
SW_INTERNAL_LIMIT: Final = 1 << 11
SW_DRIVE_FOLLOWS: Final = 1 << 12  # cyclic synchronous modes: the drive follows the command value
SW_FOLLOWING_ERROR: Final = 1 << 13

# controlword bits
CW_FAULT_RESET: Final = 1 << 7
CW_HALT: Final = 1 << 8


def _decode_by_masks(statusword: int) -> State | None:
    for mask, value, state in STATUSWORD_STATES:
        if statusword & mask == value:
            return state
    return None


#: the (mask, value) table evaluated once for every combination of the state bits 0-6
_DECODED: Final[tuple[State | None, ...]] = tuple(_decode_by_masks(bits) for bits in range(0x80))


def decode_statusword(statusword: int) -> State | None:
    """The state that a statusword reports, or None for a bit pattern no state has (one table look-up)."""
    return _DECODED[statusword & 0x7F]


class Command(enum.Enum):
    """Controlword commands: (mask, value) the drive matches, and the word a master sends."""

    SHUTDOWN = (0x0087, 0x0006, 0x0006)
    SWITCH_ON = (0x0087, 0x0007, 0x0007)  # bit 3 don't care: 0x0F from READY TO SWITCH ON is 3 then 4
    DISABLE_VOLTAGE = (0x0082, 0x0000, 0x0000)
    QUICK_STOP = (0x0086, 0x0002, 0x0002)
    DISABLE_OPERATION = (0x008F, 0x0007, 0x0007)
    ENABLE_OPERATION = (0x008F, 0x000F, 0x000F)
    FAULT_RESET = (0x0080, 0x0080, 0x0080)  # on the rising edge of bit 7

    def __init__(self, mask: int, pattern: int, word: int) -> None:
        self.mask = mask
        self.pattern = pattern
        self.word = word

    def matches(self, controlword: int) -> bool:
        return controlword & self.mask == self.pattern


@dataclass(frozen=True, slots=True)
class Transition:
    """One arc of the state machine: its number in CiA 402 and the command that causes it."""

    number: int
    source: State
    target: State
    command: Command | None  # None: the drive makes the transition by itself


S = State
C = Command
#: (from, to) → transition, numbered as in CiA 402-2 figure "State machine of the PDS".
TRANSITIONS: Final[dict[tuple[State, State], Transition]] = {
    (t.source, t.target): t
    for t in (
        Transition(1, S.NOT_READY_TO_SWITCH_ON, S.SWITCH_ON_DISABLED, None),
        Transition(2, S.SWITCH_ON_DISABLED, S.READY_TO_SWITCH_ON, C.SHUTDOWN),
        Transition(3, S.READY_TO_SWITCH_ON, S.SWITCHED_ON, C.SWITCH_ON),
        Transition(4, S.SWITCHED_ON, S.OPERATION_ENABLED, C.ENABLE_OPERATION),
        Transition(5, S.OPERATION_ENABLED, S.SWITCHED_ON, C.DISABLE_OPERATION),
        Transition(6, S.SWITCHED_ON, S.READY_TO_SWITCH_ON, C.SHUTDOWN),
        Transition(7, S.READY_TO_SWITCH_ON, S.SWITCH_ON_DISABLED, C.DISABLE_VOLTAGE),
        Transition(8, S.OPERATION_ENABLED, S.READY_TO_SWITCH_ON, C.SHUTDOWN),
        Transition(9, S.OPERATION_ENABLED, S.SWITCH_ON_DISABLED, C.DISABLE_VOLTAGE),
        Transition(10, S.SWITCHED_ON, S.SWITCH_ON_DISABLED, C.DISABLE_VOLTAGE),
        Transition(11, S.OPERATION_ENABLED, S.QUICK_STOP_ACTIVE, C.QUICK_STOP),
        Transition(12, S.QUICK_STOP_ACTIVE, S.SWITCH_ON_DISABLED, C.DISABLE_VOLTAGE),
        Transition(14, S.FAULT_REACTION_ACTIVE, S.FAULT, None),
        Transition(15, S.FAULT, S.SWITCH_ON_DISABLED, C.FAULT_RESET),
        Transition(16, S.QUICK_STOP_ACTIVE, S.OPERATION_ENABLED, C.ENABLE_OPERATION),
    )
}
#: Transition 13 (any state → FAULT REACTION ACTIVE on a fault) has no single source; the drive makes it.
FAULT_TRANSITION: Final = 13
#: Quick stop (command) also leads from READY TO SWITCH ON / SWITCHED ON to SWITCH ON DISABLED
#: (transitions 7 and 10 accept "quick stop" as well as "disable voltage").
QUICK_STOP_ALSO: Final[frozenset[int]] = frozenset({7, 10})


def _routes(commanded: list[Transition]) -> dict[tuple[State, State], Transition]:
    """First transition on the shortest path over ``commanded`` for every reachable (state, target)."""
    routes: dict[tuple[State, State], Transition] = {}
    for start in State:
        first: dict[State, Transition] = {}
        queue: deque[State] = deque([start])
        seen = {start}
        while queue:
            s = queue.popleft()
            for t in commanded:
                if t.source is s and t.target not in seen:
                    seen.add(t.target)
                    first[t.target] = first.get(s, t)
                    queue.append(t.target)
        for target, t in first.items():
            routes[(start, target)] = t
    return routes


_COMMANDED: Final = [t for t in TRANSITIONS.values() if t.command is not None]
#: (state, target) → the next transition to command (absent: already there, or unreachable by command)
ROUTE: Final[dict[tuple[State, State], Transition]] = _routes(_COMMANDED)
#: the same over the transitions that do not enter OPERATION ENABLED (bring-up: the brake stays engaged;
#: from QUICK STOP ACTIVE through disable voltage, 12, rather than enable operation, 16)
ROUTE_HELD: Final[dict[tuple[State, State], Transition]] = _routes(
    [t for t in _COMMANDED if t.target is not State.OPERATION_ENABLED])


def next_transition(state: State, target: State, *, held: bool = False) -> Transition | None:
    """The transition a master commands next to move a drive from ``state`` towards ``target``; with
    ``held``, never one into OPERATION ENABLED (``ROUTE_HELD``)."""
    return (ROUTE_HELD if held else ROUTE).get((state, target))


def device_transition(state: State, controlword: int, previous_controlword: int) -> Transition | None:
    """The transition that a drive in ``state`` makes on receiving ``controlword``, if any.

    Fault reset needs a rising edge of bit 7; while bit 7 is set no other command is evaluated.
    """
    if controlword & CW_FAULT_RESET:
        if state is State.FAULT and not previous_controlword & CW_FAULT_RESET:
            return TRANSITIONS[(State.FAULT, State.SWITCH_ON_DISABLED)]
        return None
    for t in _DEVICE_ORDER.get(state, ()):
        if t.command is not None and t.command.matches(controlword):
            return t
        if t.number in QUICK_STOP_ALSO and Command.QUICK_STOP.matches(controlword):
            return t
    return None


_DEVICE_ORDER: Final[dict[State, tuple[Transition, ...]]] = {
    s: tuple(t for t in TRANSITIONS.values() if t.source is s and t.command is not None) for s in State
}
