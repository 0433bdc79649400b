"""The CiA 402 power state machine tables, PDO layouts and EMCY decoding against the specifications."""

from __future__ import annotations

import itertools

import pytest

from drivers.can_motor import cia402, emcy
from drivers.can_motor.cia402 import ROUTE, STATUSWORD_STATES, TRANSITIONS, Command, State
from drivers.can_motor.pdo import OBJECTS, decode_mapping, layout

S = State

# (statusword as a drive sends it, with other bits set) → state, per CiA 402-2 table "State coding"
STATUSWORDS = [
    (0x0000, S.NOT_READY_TO_SWITCH_ON),
    (0x0250, S.SWITCH_ON_DISABLED),  # + voltage enabled, remote
    (0x0270, S.SWITCH_ON_DISABLED),  # quick stop bit is don't care here
    (0x0231, S.READY_TO_SWITCH_ON),
    (0x0233, S.SWITCHED_ON),
    (0x1237, S.OPERATION_ENABLED),  # + drive follows the command value (bit 12)
    (0x0A37, S.OPERATION_ENABLED),  # + internal limit active
    (0x0217, S.QUICK_STOP_ACTIVE),
    (0x021F, S.FAULT_REACTION_ACTIVE),
    (0x0218, S.FAULT),
    (0x0238, S.FAULT),
]


@pytest.mark.parametrize(("word", "state"), STATUSWORDS)
def test_statusword_decoding(word: int, state: State) -> None:
    assert cia402.decode_statusword(word) is state


def test_statusword_patterns_are_disjoint_and_unknown_ones_decode_to_none() -> None:
    for bits in itertools.product((0, 1), repeat=7):  # bits 0, 1, 2, 3, 5, 6 (and 4, which never matters)
        word = sum(b << k for b, k in zip(bits, (0, 1, 2, 3, 4, 5, 6), strict=True))
        matches = [s for mask, value, s in STATUSWORD_STATES if word & mask == value]
        assert len(matches) <= 1, f"0x{word:04X} matches {matches}"
    assert cia402.decode_statusword(0x0001) is None  # ready to switch on without bit 5: no state


def test_state_bits_decode_back() -> None:
    for state, bits in cia402.STATE_BITS.items():
        assert cia402.decode_statusword(bits) is state


# (state, controlword, previous controlword) → transition number, per CiA 402-2 "Device control commands"
DEVICE_CASES = [
    (S.SWITCH_ON_DISABLED, 0x0006, 0, 2),
    (S.READY_TO_SWITCH_ON, 0x0007, 0, 3),
    (S.READY_TO_SWITCH_ON, 0x000F, 0, 3),  # switch on + enable operation: 3, then 4
    (S.SWITCHED_ON, 0x000F, 0, 4),
    (S.OPERATION_ENABLED, 0x0007, 0, 5),
    (S.SWITCHED_ON, 0x0006, 0, 6),
    (S.READY_TO_SWITCH_ON, 0x0000, 0, 7),
    (S.READY_TO_SWITCH_ON, 0x0002, 0, 7),  # quick stop also leaves READY TO SWITCH ON
    (S.OPERATION_ENABLED, 0x0006, 0, 8),
    (S.OPERATION_ENABLED, 0x0000, 0, 9),
    (S.OPERATION_ENABLED, 0x0004, 0, 9),  # bit 1 clear is disable voltage whatever bit 2 says
    (S.SWITCHED_ON, 0x0000, 0, 10),
    (S.SWITCHED_ON, 0x0002, 0, 10),
    (S.OPERATION_ENABLED, 0x0002, 0, 11),
    (S.OPERATION_ENABLED, 0x0003, 0, 11),
    (S.QUICK_STOP_ACTIVE, 0x0000, 0, 12),
    (S.FAULT, 0x0080, 0x0000, 15),  # rising edge of bit 7
    (S.QUICK_STOP_ACTIVE, 0x000F, 0, 16),
]


@pytest.mark.parametrize(("state", "word", "previous", "number"), DEVICE_CASES)
def test_every_commanded_transition(state: State, word: int, previous: int, number: int) -> None:
    t = cia402.device_transition(state, word, previous)
    assert t is not None and t.number == number and t.source is state


def test_no_transition_where_the_spec_has_none() -> None:
    assert cia402.device_transition(S.FAULT, 0x0080, 0x0080) is None  # bit 7 held: no new edge
    assert cia402.device_transition(S.FAULT, 0x000F, 0x0000) is None  # enable does not leave FAULT
    assert cia402.device_transition(S.OPERATION_ENABLED, 0x000F, 0) is None  # stays
    assert cia402.device_transition(S.SWITCH_ON_DISABLED, 0x000F, 0) is None  # needs shutdown first
    assert cia402.device_transition(S.OPERATION_ENABLED, 0x0086, 0) is None  # bit 7 set: fault reset only


#: CiA 402-2 / IEC 61800-7-201, figure "State machine of the PDS": transition number → (source, target, the
#: device control commands that cause it; None: the drive makes it by itself). 0 leaves START, which is no
#: state of the drive's; 13 leaves any state on a fault.
SPEC_TRANSITIONS: dict[int, tuple[State | str, State, frozenset[str | None]]] = {
    0: ("start", S.NOT_READY_TO_SWITCH_ON, frozenset({None})),
    1: (S.NOT_READY_TO_SWITCH_ON, S.SWITCH_ON_DISABLED, frozenset({None})),
    2: (S.SWITCH_ON_DISABLED, S.READY_TO_SWITCH_ON, frozenset({"shutdown"})),
    3: (S.READY_TO_SWITCH_ON, S.SWITCHED_ON, frozenset({"switch on"})),
    4: (S.SWITCHED_ON, S.OPERATION_ENABLED, frozenset({"enable operation"})),
    5: (S.OPERATION_ENABLED, S.SWITCHED_ON, frozenset({"disable operation"})),
    6: (S.SWITCHED_ON, S.READY_TO_SWITCH_ON, frozenset({"shutdown"})),
    7: (S.READY_TO_SWITCH_ON, S.SWITCH_ON_DISABLED, frozenset({"disable voltage", "quick stop"})),
    8: (S.OPERATION_ENABLED, S.READY_TO_SWITCH_ON, frozenset({"shutdown"})),
    9: (S.OPERATION_ENABLED, S.SWITCH_ON_DISABLED, frozenset({"disable voltage"})),
    10: (S.SWITCHED_ON, S.SWITCH_ON_DISABLED, frozenset({"disable voltage", "quick stop"})),
    11: (S.OPERATION_ENABLED, S.QUICK_STOP_ACTIVE, frozenset({"quick stop"})),
    # the end of the quick stop ramp (0x605A options 1-4), or disable voltage (options 5-8)
    12: (S.QUICK_STOP_ACTIVE, S.SWITCH_ON_DISABLED, frozenset({None, "disable voltage"})),
    13: ("any", S.FAULT_REACTION_ACTIVE, frozenset({None})),
    14: (S.FAULT_REACTION_ACTIVE, S.FAULT, frozenset({None})),
    15: (S.FAULT, S.SWITCH_ON_DISABLED, frozenset({"fault reset"})),
    16: (S.QUICK_STOP_ACTIVE, S.OPERATION_ENABLED, frozenset({"enable operation"})),
}

#: CiA 402-2 table "Device control commands": controlword bits 7..0 ("x": not evaluated); fault reset is the
#: rising edge of bit 7 (the previous controlword's bit 7 clear)
SPEC_COMMAND_BITS = {
    "shutdown": "0xxxx110",
    "switch on": "0xxx0111",
    "disable voltage": "0xxxxx0x",
    "quick stop": "0xxxx01x",
    "disable operation": "0xxx0111",
    "enable operation": "0xxx1111",
    "fault reset": "1xxxxxxx",
}


def _spec_mask_and_value(bits: str) -> tuple[int, int]:
    mask = value = 0
    for k, b in enumerate(reversed(bits)):
        if b != "x":
            mask |= 1 << k
            value |= int(b) << k
    return mask, value


def test_transition_table_has_the_spec_numbers() -> None:
    table = {t.number: t for t in TRANSITIONS.values()}
    assert sorted(table) == [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 14, 15, 16]  # 0 and 13 have no single source
    for number, t in table.items():
        source, target, commands = SPEC_TRANSITIONS[number]
        assert (t.source, t.target) == (source, target), f"transition {number}"
        name = None if t.command is None else t.command.name.lower().replace("_", " ")
        assert name in commands, f"transition {number}: {name}"
        also = commands - {name, None}
        assert also == ({"quick stop"} if number in cia402.QUICK_STOP_ALSO else set()), f"transition {number}"
    assert cia402.FAULT_TRANSITION == 13
    assert SPEC_TRANSITIONS[13][1] is S.FAULT_REACTION_ACTIVE
    assert all(t.target is not S.FAULT_REACTION_ACTIVE for t in TRANSITIONS.values())  # 13: the drive's, on a fault


@pytest.mark.parametrize("command", list(Command))
def test_command_words_match_the_spec_bit_patterns(command: Command) -> None:
    mask, value = _spec_mask_and_value(SPEC_COMMAND_BITS[command.name.lower().replace("_", " ")])
    assert command.word & mask == value  # the word a master sends is the spec's command
    # the drive accepts every word the spec gives the command: it evaluates no bit the spec leaves open (switch
    # on also ignores bit 3, so that 0x0F from READY TO SWITCH ON is switch on, then enable operation: 3, 4)
    assert command.mask & ~mask == 0 and value & command.mask == command.pattern


def test_fault_reset_is_the_rising_edge_of_bit_7() -> None:
    assert Command.FAULT_RESET.word == cia402.CW_FAULT_RESET == 0x80
    reset = TRANSITIONS[(S.FAULT, S.SWITCH_ON_DISABLED)]
    assert cia402.device_transition(S.FAULT, 0x0080, 0x0000) is reset
    assert cia402.device_transition(S.FAULT, 0x0080, 0x0080) is None  # bit 7 held: no edge


@pytest.mark.parametrize("start", [s for s in State if s not in (S.NOT_READY_TO_SWITCH_ON, S.FAULT_REACTION_ACTIVE)])
def test_route_reaches_operation_enabled_by_commands(start: State) -> None:
    state, path = start, []
    while state is not S.OPERATION_ENABLED:
        t = ROUTE[(state, S.OPERATION_ENABLED)]
        assert t.source is state and t.command is not None
        # the drive agrees: the command's word causes exactly this transition
        previous = 0
        device = cia402.device_transition(state, t.command.word, previous)
        assert device is t
        path.append(t.number)
        state = t.target
        assert len(path) <= 4
    expected = {S.SWITCH_ON_DISABLED: [2, 3, 4], S.FAULT: [15, 2, 3, 4], S.QUICK_STOP_ACTIVE: [16],
                S.READY_TO_SWITCH_ON: [3, 4], S.SWITCHED_ON: [4], S.OPERATION_ENABLED: []}
    assert path == expected[start]


def test_command_words_are_the_canonical_ones() -> None:
    assert Command.SHUTDOWN.word == 0x06
    assert Command.SWITCH_ON.word == 0x07
    assert Command.ENABLE_OPERATION.word == 0x0F
    assert Command.DISABLE_VOLTAGE.word == 0x00
    assert Command.QUICK_STOP.word == 0x02
    assert Command.FAULT_RESET.word == 0x80


def test_pdo_layout_packs_little_endian_back_to_back() -> None:
    tpdo = layout(0x181, ["statusword", "position", "torque"])
    assert tpdo.size == 8
    assert tpdo.mapping_words() == [0x60410010, 0x60640020, 0x60770010]
    assert tpdo.codec.pack(0x1237, 123456, -250) == bytes([0x37, 0x12, 0x40, 0xE2, 0x01, 0x00, 0x06, 0xFF])
    rpdo = layout(0x201, ["controlword", "target_torque"])
    assert rpdo.mapping_words() == [0x60400010, 0x60710010]
    assert rpdo.codec.pack(0x000F, 400) == bytes([0x0F, 0x00, 0x90, 0x01])
    csp = layout(0x201, ["controlword", "target_position"])
    assert csp.codec.pack(0x001F, -2) == bytes([0x1F, 0x00, 0xFE, 0xFF, 0xFF, 0xFF])


def test_pdo_layout_refuses_more_than_a_frame_and_unknown_objects() -> None:
    with pytest.raises(ValueError, match="10 bytes"):
        layout(0x181, ["statusword", "position", "velocity"])
    with pytest.raises(ValueError, match="unknown PDO object 'speed'"):
        layout(0x181, ["statusword", "speed"])


def test_mapping_words_decode_back() -> None:
    for obj in OBJECTS.values():
        assert decode_mapping(obj.mapping) is obj
    assert decode_mapping(0x60410008) is None  # wrong length


def test_emcy_decoding() -> None:
    frame = bytes([0x10, 0x23, 0x03, 0x00, 0x00, 0x00, 0x00, 0x00])  # 0x2310, register 0x03
    event = emcy.decode_emcy(3, frame, 0.0)
    assert event is not None and event.code == 0x2310 and event.register == 0x03 and not event.is_reset
    assert event.text == "Current: continuous over-current"
    assert "node 3: EMCY 0x2310" in str(event)
    assert emcy.encode_emcy(0x2310, 0x03) == frame
    reset = emcy.decode_emcy(3, bytes(8), 0.0)
    assert reset is not None and reset.is_reset
    assert emcy.decode_emcy(3, frame[:7], 0.0) is None  # wrong DLC: malformed


def test_lookup_table_agrees_with_the_mask_table_for_every_statusword() -> None:
    assert all(cia402.decode_statusword(w) is cia402._decode_by_masks(w) for w in range(0x10000))


@pytest.mark.parametrize("start", [s for s in State if s not in (S.NOT_READY_TO_SWITCH_ON, S.FAULT_REACTION_ACTIVE)])
def test_held_route_reaches_switched_on_without_enabling_operation(start: State) -> None:
    state, steps = start, 0
    while state is not S.SWITCHED_ON:
        t = cia402.next_transition(state, S.SWITCHED_ON, held=True)
        assert t is not None and t.source is state and t.command is not None
        assert t.target is not S.OPERATION_ENABLED
        assert cia402.device_transition(state, t.command.word, 0) is t  # the drive agrees
        state, steps = t.target, steps + 1
        assert steps <= 4
