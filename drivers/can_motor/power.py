"""The CAN master's CiA-402 power words: the controlword each drive gets, the enable sequence, power-down.

Every cycle ``observe`` decodes the statuswords into states and status flags; then one of ``run_words``
(towards OPERATION ENABLED, one transition per cycle), ``brake_words`` (the configured ``brake_command``)
fills ``controlword``. A drive in QUICK STOP ACTIVE is powered off by disable voltage (transition 12)
unless the brake command is quick stop; a drive in FAULT is reset (one rising edge of bit 7) only when
asked (``reset_faults``); a rebooted drive is never enabled again. Real-time rules: ``observe`` and the
word choices are table look-ups on preallocated lists and never raise; ``enable`` and ``power_down``
(bring-up and shutdown) sleep and raise ``CommunicationError`` naming the drive.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import cast

from drivers.can_motor import cia402
from drivers.can_motor.cia402 import State
from drivers.can_motor.config import DeployConfig, DriveConfig
from drivers.can_motor.heartbeat import NodeWatch
from drivers.can_motor.link import BusLink
from drivers.can_motor.objects import OperatingMode
from hal.errors import CommTimeoutError, CommunicationError
from hal.types import JointState, JointStatus

_BRAKE_COMMAND = {
    "quick_stop": cia402.Command.QUICK_STOP,
    "disable_operation": cia402.Command.DISABLE_OPERATION,
    "disable_voltage": cia402.Command.DISABLE_VOLTAGE,
}
#: transition 12: with 16 (enable operation) the only way out of QUICK STOP ACTIVE that a master commands
_QUICK_STOP_OFF = cia402.TRANSITIONS[(State.QUICK_STOP_ACTIVE, State.SWITCH_ON_DISABLED)]
_DISABLE_VOLTAGE = cia402.Command.DISABLE_VOLTAGE.word
_ENABLE_OPERATION = cia402.Command.ENABLE_OPERATION.word
POWERED = (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE)
_STALE, _DRIVE_FAULT = int(JointStatus.STALE), int(JointStatus.DRIVE_FAULT)
_NOT_ENABLED, _BRAKE_ENGAGED = int(JointStatus.NOT_ENABLED), int(JointStatus.BRAKE_ENGAGED)
_LIMIT, _NOT_FOLLOWING = int(JointStatus.LIMIT), int(JointStatus.NOT_FOLLOWING)
_SW_LIMIT = cia402.SW_INTERNAL_LIMIT
#: in CST, OPERATION ENABLED: bit 12 (the drive follows the command value) and bit 4 (voltage enabled)
_FOLLOWING = cia402.SW_DRIVE_FOLLOWS | cia402.SW_VOLTAGE_ENABLED
#: the status flags of a drive that is not OPERATION ENABLED, by its state (None: no valid statusword yet)
_STATE_FLAGS: dict[State | None, int] = {
    s: _NOT_ENABLED | (_DRIVE_FAULT if s in (State.FAULT, State.FAULT_REACTION_ACTIVE) else 0)
    | (0 if s in POWERED else _BRAKE_ENGAGED)
    for s in (*State, None)
}


class PowerControl:
    """The drives' CiA-402 states as last read and the controlwords they get next.

    Args:
        config: the deploy configuration (brake command, enable step timeout, period).
        link: the bus's event log (enable and power-down failures).
        watch: the drives' node watches (``NodeWatcher.watch``: reboots, the last EMCY).
    """

    def __init__(self, config: DeployConfig, link: BusLink, watch: list[NodeWatch]) -> None:
        n = len(config.drives)
        self.n = n
        self.config = config
        self.link = link
        self.watch = watch
        self.states: list[State | None] = [None] * n
        self.statusword = [0] * n
        self.controlword = [0] * n
        self.prev_controlword = [0] * n  # as last sent: the fault reset's edge
        self.fault_reset = [False] * n
        self.enabling = [0] * n  # cycles a drive has been commanded towards OPERATION ENABLED in vain
        self.heard = [False] * n  # a TPDO of the drive came in on time since the enable sequence began
        self.check_following = config.mode is OperatingMode.CST
        self.not_following = [False] * n  # in CST, enabled, without bit 12 or bit 4 at the last read
        self.enable_step = [config.timeouts_of(d).enable_step for d in config.drives]  # [s] per drive
        self.enable_cycles = [max(2, round(t / config.period_s)) for t in self.enable_step]
        self.all_enabled = False  # every drive OPERATION ENABLED at the last read
        self._enable_all = [_ENABLE_OPERATION] * n
        brake = _BRAKE_COMMAND[config.brake_command]
        self._brake_word = brake.word
        # to a drive in QUICK STOP ACTIVE (``off_word``): quick stop leaves it on its ramp, any other command is 12
        self._brake_word_in_quick_stop = (brake.word if brake is cia402.Command.QUICK_STOP
                                          else cast(cia402.Command, _QUICK_STOP_OFF.command).word)

    # ---- per cycle ------------------------------------------------------------------------------------------
    def observe(self, statuswords: list[int], flags: list[int], now: float) -> None:
        """Decode the statuswords into ``states`` and add each joint's state flags (NOT_ENABLED,
        BRAKE_ENGAGED, DRIVE_FAULT, LIMIT; DRIVE_FAULT also for an enable that failed; NOT_FOLLOWING in CST) to
        ``flags``."""
        self.statusword = statuswords
        states, watch = self.states, self.watch
        enabling, enable_cycles = self.enabling, self.enable_cycles
        decode = cia402.decode_statusword
        enabled = 0
        for i, sw in enumerate(statuswords):
            f = flags[i]
            if not f & _STALE:
                self.heard[i] = True
            state = decode(sw)
            states[i] = state
            if state is State.OPERATION_ENABLED and not watch[i].rebooted:  # (write() takes a rebooted one out)
                enabled += 1
                if self.check_following and sw & _FOLLOWING != _FOLLOWING:
                    f |= _NOT_FOLLOWING
                    if not self.not_following[i]:
                        self.not_following[i] = True
                        self._not_following_event(i, sw, now)
                else:
                    self.not_following[i] = False
            else:
                f |= _STATE_FLAGS[state]
                if state is not State.FAULT:
                    self.fault_reset[i] = False
            if sw & _SW_LIMIT:
                f |= _LIMIT
            if enabling[i] > enable_cycles[i]:
                f |= _DRIVE_FAULT
                if enabling[i] == enable_cycles[i] + 1:
                    enabling[i] += 1
                    d = self.config.drives[i]
                    self.link.event(now, d.node_id, "enable_failed",
                                    self.enable_failure(i, state, self.enable_step[i]))
            flags[i] = f
        self.all_enabled = enabled == self.n

    def _not_following_event(self, i: int, sw: int, now: float) -> None:
        d = self.config.drives[i]
        bits = ((cia402.SW_DRIVE_FOLLOWS, "bit 12 (drive follows the command value)"),
                (cia402.SW_VOLTAGE_ENABLED, "bit 4 (voltage enabled)"))
        lost = " and ".join(what for bit, what in bits if not sw & bit)
        self.link.event(now, d.node_id, "not_following",
                        f"{d.label}: OPERATION ENABLED in CST without statusword {lost} (0x{sw:04X}): "
                        "the drive does not follow the torque command")

    def run_words(self) -> None:
        """A command without ``brake``: every drive one transition towards OPERATION ENABLED, a rebooted one
        disable voltage (its power-on defaults: never enabled again, latched until configure())."""
        cw = self.controlword
        if self.all_enabled:  # the cyclic steady state
            cw[:] = self._enable_all
            if any(self.enabling):
                self.enabling = [0] * self.n
            return
        states, watch, enabling = self.states, self.watch, self.enabling
        for i in range(self.n):
            if watch[i].rebooted:
                cw[i] = _DISABLE_VOLTAGE
                enabling[i] = 0
            elif states[i] is State.OPERATION_ENABLED:
                cw[i] = _ENABLE_OPERATION
                enabling[i] = 0
            else:
                cw[i] = self.enable_word(i)
                if states[i] is not State.FAULT and enabling[i] <= self.enable_cycles[i]:
                    enabling[i] += 1

    def brake_words(self) -> None:
        """A command with ``brake``: the brake command (``off_word``) to every drive, except that a drive in
        FAULT with a reset asked gets the edge (15: its power stage stays off)."""
        cw, states = self.controlword, self.states
        for i in range(self.n):
            if states[i] is State.FAULT and self.fault_reset[i]:
                cw[i] = self.enable_word(i)
            else:
                cw[i] = self.off_word(states[i])
        self.enabling = [0] * self.n

    def sent(self) -> None:
        """The controlwords went out (the fault reset's edge is judged against them)."""
        self.prev_controlword[:] = self.controlword

    def off_word(self, state: State | None) -> int:
        """The controlword that powers a drive in ``state`` off: ``brake_command``, except in QUICK STOP ACTIVE,
        which only transitions 12 (disable voltage) and 16 (enable operation) leave: there disable operation
        (or any command but quick stop, whose ramp ends in SWITCH ON DISABLED by itself: 0x605A options 0-2)
        gets disable voltage, transition 12. One comparison: real-time safe."""
        return self._brake_word_in_quick_stop if state is State.QUICK_STOP_ACTIVE else self._brake_word

    def enable_word(self, i: int) -> int:
        """The controlword that moves drive i one transition towards OPERATION ENABLED; for a drive in FAULT
        with a reset asked, the rising edge of bit 7 (which uses the request up), else disable voltage. A drive
        whose statusword no state has (``decode_statusword`` None) gets disable voltage: no command is safe to
        send towards a state that is not known, and disable voltage (bits 0-3 0000, bit 1 clear) triggers no
        transition but those that take the power stage off. Real-time safe: table look-ups."""
        state = self.states[i]
        if state is None:
            return _DISABLE_VOLTAGE
        if state is State.OPERATION_ENABLED:
            return _ENABLE_OPERATION
        if state is State.FAULT:
            if not self.fault_reset[i] or self.prev_controlword[i] & cia402.CW_FAULT_RESET:
                return _DISABLE_VOLTAGE  # (bit 7 low first, for the edge)
            self.fault_reset[i] = False  # one edge per request: a drive that refuses it waits for the next
            return cia402.Command.FAULT_RESET.word
        t = cia402.next_transition(state, State.OPERATION_ENABLED)
        return _DISABLE_VOLTAGE if t is None or t.command is None else t.command.word

    def switch_on_word(self, i: int) -> int:
        """Bring-up: the controlword that moves drive i one transition towards SWITCHED ON without entering
        OPERATION ENABLED (``cia402.ROUTE_HELD``; a drive in FAULT as in ``enable_word``)."""
        state = self.states[i]
        if state is State.SWITCHED_ON:
            return cia402.Command.SWITCH_ON.word
        if state is State.FAULT:
            return self.enable_word(i)
        t = None if state is None else cia402.next_transition(state, State.SWITCHED_ON, held=True)
        return _DISABLE_VOLTAGE if t is None or t.command is None else t.command.word

    # ---- operator actions -------------------------------------------------------------------------------------
    def reset_faults(self) -> int:
        """Ask every drive in FAULT for one fault reset at the next writes; returns how many were asked."""
        asked = 0
        for i, s in enumerate(self.states):
            if s is State.FAULT:
                self.fault_reset[i] = True
                asked += 1
        return asked

    # ---- enable and power-down (not real-time) -----------------------------------------------------------------
    def enable(self, read: Callable[[], JointState], send_hold: Callable[[], bool]) -> None:
        """The enable sequence up to SWITCHED ON, one transition per cycle (``read`` then, while a drive is
        not there, ``send_hold`` with the words), each checked within the drive's ``enable_step`` timeout from the
        drive's arrival in a state it has not shown before in this activation (see ``_EnableSequence``)."""
        clock = self.link.time
        self.heard = [False] * self.n
        sequence = _EnableSequence(self)
        next_cycle = clock.now()
        while True:
            read()
            if not sequence.pending(clock.now()):
                break
            for i in range(self.n):
                self.controlword[i] = self.switch_on_word(i)
            send_hold()
            next_cycle += self.config.period_s
            clock.sleep(next_cycle - clock.now())
        self.enabling = [0] * self.n

    def power_down(self, read: Callable[[], JointState], send_hold: Callable[[], bool]) -> None:
        """Torque off with brakes: the brake command (``off_word``) to every drive until none has its power
        stage on, for at most the longest ``enable_step`` timeout, at least 2 s; a drive still powered then is a
        ``CommTimeoutError`` (and a "deactivate_failed" event) naming it and its state (the last one it sent
        when its TPDOs have stopped) and, when the controller is bus-off, saying so."""
        clock = self.link.time
        wait = max(*self.enable_step, 2.0)
        deadline = clock.now() + wait
        while True:
            self.controlword[:] = [self.off_word(s) for s in self.states]
            send_hold()
            state = read()
            if all(s not in POWERED for s in self.states):
                return
            if clock.now() > deadline:
                break
            clock.sleep(self.config.period_s)
        stale = state.status & _STALE
        powered = ", ".join(f"{d.label} {'no statusword, last ' if stale[i] else ''}{s.label}"
                            for i, (d, s) in enumerate(zip(self.config.drives, self.states, strict=True))
                            if s in POWERED)
        text = (f"{self.link.where}deactivate: power stage still on after {wait:g} s of "
                f"{self.config.brake_command}: {powered}")
        if self.link.bus_off:
            text += (f"; the CAN controller is BUS_OFF: each drive reacts by its 0x6007 abort connection option "
                     f"{self.config.master.drive_consumer_ms} ms after the master's last heartbeat")
        self.link.event(clock.now(), 0, "deactivate_failed", text)
        raise CommTimeoutError(text)

    def enable_failure(self, i: int, state: State | None, timeout: float | None, held: bool = False) -> str:
        """Why drive i failed the enable sequence: stuck in ``state`` for ``timeout`` [s], or (``timeout``
        None) gone to FAULT during it; ``held``: in bring-up, on its way to SWITCHED ON."""
        d: DriveConfig = self.config.drives[i]
        where = self.link.where
        if self.sto_open(i):
            return self.sto_failure(i)
        if not self.heard[i] and timeout is not None:
            stats = self.link.stats
            return (f"{where}{d.label}: bring-up step 4 (enable): no TPDO within the deadline after any SYNC for "
                    f"{timeout:g} s ({stats.late_tpdos} late TPDOs discarded on the bus, {stats.missed_tpdos} missing)")
        if state is None:
            return f"{where}{d.label}: bring-up step 4 (enable): no TPDO with a valid statusword for {timeout:g} s"
        sw = f"statusword 0x{int(self.statusword[i]):04X}"
        if timeout is None:
            text = (f"{where}{d.label}: bring-up step 4 (enable): the drive went to {state.label} during the enable "
                    f"sequence ({sw}); bring-up does not reset a fault it saw arise")
        else:
            t = (cia402.next_transition(state, State.SWITCHED_ON, held=True) if held
                 else cia402.next_transition(state, State.OPERATION_ENABLED))
            step = (f"transition {t.number} ({t.command.name.lower().replace('_', ' ')})" if t and t.command
                    else "enable")
            text = f"{where}{d.label}: bring-up step 4 (enable), {step}: {sw} still {state.label} after {timeout:g} s"
            if not d.profile.sto.known and state is not State.FAULT and not self.watch[i].emcy_active:
                text += (f"; profile {d.profile.name} names no STO sign, so an open STO input shows only as this "
                         "timeout: check the drive's STO inputs")
        if self.watch[i].emcy_active:
            text += f"; last EMCY 0x{self.watch[i].emcy_active:04X}"
            last = self.link.last_emcy_text(d.node_id)
            if last is not None:
                text += f" ({last})"
        return text

    def sto_open(self, i: int) -> bool:
        """Whether drive i shows an open STO input, by its profile's rule (statusword bits, its last EMCY)."""
        return self.config.drives[i].profile.sto.open_in(int(self.statusword[i]), self.watch[i].emcy_active)

    def sto_failure(self, i: int) -> str:
        """Why drive i cannot be enabled: its STO input is open, as its statusword and EMCY say."""
        d = self.config.drives[i]
        code = self.watch[i].emcy_active
        emcy_text = f", EMCY 0x{code:04X}" if code else ""
        return (f"{self.link.where}{d.label}: bring-up step 4 (enable): STO (safe torque off) is open "
                f"(statusword 0x{int(self.statusword[i]):04X}{emcy_text}, profile {d.profile.name}): the power stage "
                "cannot be enabled until the STO input is closed")


class _EnableSequence:
    """``enable``'s bookkeeping per drive. A drive already in FAULT when its first statusword comes in (a
    fault latched before bring-up) gets one fault reset (the operator's activation is the decision to clear
    it; the drive refuses while the cause persists, and the step times out naming its last EMCY). A drive
    that goes to FAULT during the sequence, or again after that reset, is never reset here: activation
    fails at once, naming it. The step's timer restarts only in a state a drive has not shown before, so
    that one going back and forth cannot hold it off for ever (activation ends within len(State) + 1 steps)."""

    def __init__(self, power: PowerControl) -> None:
        n = power.n
        self.power = power
        self.timeout = power.enable_step  # per drive [s]
        self.since = [power.link.time.now()] * n
        self.seen: list[set[State | None]] = [{s} for s in power.states]
        self.latched: list[bool | None] = [None] * n  # per drive: a fault from bring-up's start, being reset
        self.reset_asked = [False] * n  # its one fault reset has been asked for

    def pending(self, now: float) -> bool:
        """Whether a drive is not yet SWITCHED ON; raises for a drive that faulted or timed out."""
        power = self.power
        pending = False
        for i in range(power.n):
            state = power.states[i]
            if state not in self.seen[i]:
                self.since[i] = now
                self.seen[i].add(state)
            faulted = state is State.FAULT or state is State.FAULT_REACTION_ACTIVE
            if self.latched[i] is None and state is not None:
                self.latched[i] = faulted
            elif self.latched[i] and not faulted:
                self.latched[i] = False  # reset done: a fault from now on is a new one
            if state is State.SWITCHED_ON:
                continue
            pending = True
            if (faulted and not self.latched[i]) or power.sto_open(i):
                raise CommunicationError(power.enable_failure(i, state, None))
            if state is State.FAULT and not self.reset_asked[i]:
                power.fault_reset[i] = self.reset_asked[i] = True
            if now - self.since[i] > self.timeout[i]:
                raise CommTimeoutError(power.enable_failure(i, state, self.timeout[i], held=True))
        return pending
