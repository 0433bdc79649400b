"""Drive profiles: bring-up against the emulator in each shipped family's shape, per-object rules, refusals."""

from __future__ import annotations

import struct
from dataclasses import replace
from pathlib import Path

import can
import numpy as np
import pytest
from can_rig import Rig, Sniffer, config_with, rig, virtual_config

from drivers.can_motor import objects as ob
from drivers.can_motor.cia402 import State
from drivers.can_motor.config import DeployConfig
from drivers.can_motor.objects import NmtState, OperatingMode
from drivers.can_motor.profile import PROFILE_DIR, DriveProfile, Rule, StoRule, load_profile
from drivers.can_motor.sdo_plan import drive_plan
from exort.assembly.deploy_config import load_deploy
from exort.model import RobotModel
from hal.errors import CommTimeoutError, CommunicationError, ConfigError
from hal.types import JointCommand

SHIPPED = sorted(p.stem for p in PROFILE_DIR.glob("*.yaml"))
MOTOR_DATA = (ob.RATED_CURRENT, ob.RATED_TORQUE)


def test_the_three_families_ship_and_cite_their_manuals() -> None:
    assert SHIPPED == ["elmo_gold", "generic_cia402", "maxon_epos4"]
    for name in SHIPPED:
        profile = load_profile(name)
        assert profile.name == name and profile.manuals and profile.units
        assert profile.rule(ob.RATED_TORQUE) is not Rule.WRITE or name == "generic_cia402"


def with_profile(profile: DriveProfile) -> DeployConfig:
    return virtual_config(profile=profile)


def downloads(sniffer: Sniffer) -> list[tuple[int, int]]:
    """(node, index) of every SDO download request seen (CiA 301: ccs 1, the command byte's top bits 001)."""
    return [(m.arbitration_id - 0x600, int.from_bytes(m.data[1:3], "little")) for m in sniffer.collect()
            if 0x601 <= m.arbitration_id <= 0x67F and m.data[0] & 0xE0 == 0x20]


def requests_for(sniffer: Sniffer, index: int) -> list[bytes]:
    return [bytes(m.data) for m in sniffer.frames if 0x601 <= m.arbitration_id <= 0x67F
            and int.from_bytes(m.data[1:3], "little") == index]


def adapter_stamped(r: Rig) -> None:
    """Frames stamped as gs_usb, Kvaser or IXXAT stamp them: on the adapter's own clock, not the epoch."""
    bus = r.drv.bus
    assert bus is not None
    recv = bus.recv

    def stamped(timeout: float | None = None) -> can.Message | None:
        msg = recv(timeout)
        if msg is not None:
            msg.timestamp = r.time.now() - 990.0
        return msg

    bus.recv = stamped  # type: ignore[method-assign]


@pytest.mark.parametrize("name", SHIPPED)
def test_bring_up_against_each_profiles_shape(robot: RobotModel, name: str) -> None:
    """The emulator in the family's shape, with its motor data read-only, 0x6065 absent and adapter stamps on
    a clock of their own: bring-up reaches OPERATION ENABLED, writes no object the family does not let it
    write, and asks nothing of an absent one."""
    shipped = load_profile(name)
    shape = replace(shipped, absent=shipped.absent | {ob.FOLLOWING_ERROR_WINDOW},
                    read_only=shipped.read_only | (set(MOTOR_DATA) - shipped.absent))
    with rig(robot, with_profile(shape), configure=False) as r:
        assert ob.FOLLOWING_ERROR_WINDOW not in r.emu.drives[0].object_dictionary
        sniffer = Sniffer(r.cfg)
        adapter_stamped(r)
        r.drv.configure()
        r.drv.activate()
        state = r.run(20)
        assert (state.status == 0).all(), state.status
        assert r.drv.stats.late_tpdos == 0
        assert all(d.state is State.OPERATION_ENABLED for d in r.emu.drives)
        written = {index for _, index in downloads(sniffer)}
        assert not written & (shape.read_only | shape.absent), sorted(hex(i) for i in written)
        assert not requests_for(sniffer, ob.FOLLOWING_ERROR_WINDOW)
        for index in shape.absent:
            assert not requests_for(sniffer, index), hex(index)
        sniffer.stop()


@pytest.mark.parametrize("name", SHIPPED)
def test_a_mode_change_the_drive_refuses_is_refused_cleanly(robot: RobotModel, name: str) -> None:
    """A drive that aborts the 0x6060 write (it does not run CST) stops bring-up in step 2, naming the node, the
    object and the mode; no drive is started, and shutdown leaves the bus cleanly."""
    with rig(robot, with_profile(load_profile(name)), configure=False) as r:
        r.emu.by_id[3].modes = frozenset({OperatingMode.CSP})
        with pytest.raises(CommunicationError, match=(
                r"node 3 \(shoulder_rotation\): bring-up step 2 \(SDO configuration\): writing 0x6060:00 \(modes "
                r"of operation \(CST\)\) = 0xA was refused: SDO abort Code 0x06090030")):
            r.drv.configure()
        assert all(d.nmt is not NmtState.OPERATIONAL for d in r.emu.drives)


def set_as_configured(r: Rig) -> None:
    """Every emulated drive's 0x6072 at its config's max torque (as set in the drive by its vendor's tool)."""
    for d, emulated in zip(r.cfg.drives, r.emu.drives, strict=True):
        emulated.values[(ob.MAX_TORQUE, 0)] = d.max_torque_permille


def test_a_read_only_parameter_is_read_and_compared_not_written(robot: RobotModel) -> None:
    """0x6072 read-only on the drive: bring-up reads it; equal to the config's value it passes without a write,
    different it is refused naming the node, the object and both values."""
    shape = replace(load_profile("generic_cia402"), read_only=frozenset({ob.MAX_TORQUE}))
    with rig(robot, with_profile(shape), configure=False) as r:
        set_as_configured(r)
        sniffer = Sniffer(r.cfg)
        r.drv.configure()
        assert not [i for _, i in downloads(sniffer) if i == ob.MAX_TORQUE]
        sniffer.stop()
    with rig(robot, with_profile(shape), configure=False) as r:
        set_as_configured(r)
        r.emu.by_id[2].values[(ob.MAX_TORQUE, 0)] = 1000
        with pytest.raises(CommunicationError, match=(
                r"node 2 \(shoulder_abduction\): .* 0x6072:00 \(max torque \[‰\]\) is read-only on this drive "
                r"\(profile generic_cia402\) and reads 1000; the deploy config asks for 2400")):
            r.drv.configure()


@pytest.mark.parametrize("index", [ob.ABORT_CONNECTION_OPTION, ob.RATED_TORQUE], ids=["0x6007", "0x6076"])
def test_an_absent_object_is_never_asked_for(robot: RobotModel, index: int) -> None:
    """A drive without 0x6007 (abort connection option) or 0x6076 (motor rated torque) comes up: its profile
    says it has none, so the plan marks it skip and bring-up neither reads, writes nor checks it (without the
    profile its abort 0x06020000 would stop bring-up)."""
    shape = replace(load_profile("generic_cia402"), absent=frozenset({index}))
    with rig(robot, with_profile(shape), configure=False) as r:
        sniffer = Sniffer(r.cfg)
        r.drv.configure()
        sniffer.collect()
        assert not requests_for(sniffer, index)
        sniffer.stop()


def profile_file(tmp_path: Path, **changes: str) -> str:
    text = (PROFILE_DIR / "generic_cia402.yaml").read_text().replace("name: generic_cia402", "name: lab_drive")
    for old, new in changes.items():
        assert old in text, old
        text = text.replace(old, new)
    (tmp_path / "lab_drive.yaml").write_text(text)
    return "lab_drive.yaml"


@pytest.mark.parametrize(("change", "refusal"), [
    ({"mapping: configurable": "mapping: fixed"}, "the drive's PDO mapping is fixed; exort writes its own mapping "
                                                  r"\(0x1600-0x1603, 0x1A00-0x1A03\) and needs it configurable"),
    ({"heartbeat: true": "heartbeat: false"}, "the drive has node guarding only; exort supervises drives by "
                                              r"heartbeat \(producer 0x1017, consumer 0x1016\) and needs both"),
    ({"modes: [CSP, CSV, CST]": "modes: [CSP]"}, "mode CST is not one the drive runs"),
    ({"max_entries: 8": "max_entries: 2"}, "a PDO maps 3 objects; the drive maps at most 2"),
])
def test_a_family_exort_cannot_drive_is_refused_at_load(tmp_path: Path, change: dict[str, str], refusal: str) -> None:
    name = profile_file(tmp_path, **change)
    path = config_with(tmp_path, **{"  mode: CST\n": f"  mode: CST\n  profile: {name}\n"})
    with pytest.raises(ConfigError, match=rf"drive_defaults.profile: profile lab_drive: {refusal}"):
        load_deploy(path)


def test_write_motor_data_on_a_family_with_read_only_motor_data_is_refused(tmp_path: Path) -> None:
    path = config_with(tmp_path, **{"  mode: CST\n": "  mode: CST\n  profile: elmo_gold\n  write_motor_data: true\n"})
    with pytest.raises(ConfigError, match=r"write_motor_data: profile elmo_gold: 0x6075, 0x6076 cannot be written"):
        load_deploy(path)
    path = config_with(tmp_path, **{"  mode: CST\n": "  mode: CST\n  profile: no_such_drive\n"})
    with pytest.raises(ConfigError, match=r"drive_defaults.profile: no drive profile 'no_such_drive' \(shipped: "):
        load_deploy(path)


def test_the_plan_is_what_bring_up_does() -> None:
    """``exort check``'s plan for an EPOS4 in CST: 0x6075 skipped, 0x6076 read, 0x6065 skipped, the rest written."""
    cfg = virtual_config(profile=load_profile("maxon_epos4"))
    text = "\n".join(drive_plan(cfg, cfg.drives[0]))
    assert "node 1 (shoulder_flexion), profile maxon_epos4" in text
    assert "read  0x6076:00 motor rated torque [mN·m], must be 250" in text
    assert "skip  0x6065:00 following error window [counts] (a position loop's window: not in CST)" in text
    assert "write 0x6072:00 max torque [‰] = 2400" in text
    assert "skip  0x6075:00 motor rated current [mA] (absent on profile maxon_epos4)" in text
    assert "map   RPDO1 COB-ID 0x201, transmission type 255: controlword, target_torque" in text


def test_exort_check_prints_what_each_drive_will_be_asked(capsys: pytest.CaptureFixture[str]) -> None:
    from exort.cli import main

    assert main(["check", "exo5_virtual"]) == 0
    out = capsys.readouterr().out
    assert "bring-up asks of each drive:" in out
    assert out.count("read  0x6076:00 motor rated torque [mN·m]") == 5
    assert out.count("read  0x6075:00 motor rated current [mA] (taken and reported") == 5
    assert "write 0x1016:01 consumer heartbeat: master node 127, 100 ms = 0x007F0064" in out


#: a family that shows an open STO by EMCY 0xFF51 and statusword bit 14 (manufacturer-specific)
STO_SHAPE = replace(load_profile("generic_cia402"), name="sto_drive",
                    sto=StoRule(emcy=frozenset({0xFF51}), statusword_mask=1 << 14, statusword_value=1 << 14))


@pytest.mark.parametrize("by", ["emcy", "statusword"])
def test_an_open_sto_is_reported_as_sto_not_as_a_timeout(robot: RobotModel, by: str) -> None:
    """Node 2's STO input is open: the enable sequence stops at once (no wait for the enable-step timeout) with a
    CommunicationError that says STO and gives the statusword and the EMCY, by either sign the profile names."""
    shape = replace(STO_SHAPE, sto=replace(STO_SHAPE.sto, **({"statusword_mask": 0} if by == "emcy" else
                                                             {"emcy": frozenset()})))
    with rig(robot, with_profile(shape), activate=False) as r:
        r.emu.inject(2, "sto")
        start = r.time.now()
        with pytest.raises(CommunicationError) as info:
            r.drv.activate()
        assert not isinstance(info.value, CommTimeoutError)
        assert r.time.now() - start < r.cfg.timeouts.enable_step
        emcy_text = ", EMCY 0xFF51" if by == "emcy" else ""
        assert (f"node 2 (shoulder_abduction): bring-up step 4 (enable): STO (safe torque off) is open (statusword "
                f"0x{r.drv.power.statusword[1]:04X}{emcy_text}, profile sto_drive)") in str(info.value)
        assert r.emu.by_id[2].state is State.SWITCH_ON_DISABLED


#: the shipped families whose profile names how they show an open STO (the others: no citable code found)
WITH_STO = [name for name in SHIPPED if load_profile(name).sto.emcy or load_profile(name).sto.statusword_mask]


def test_the_shipped_sto_codes_are_the_cited_ones() -> None:
    """EPOS4: EMCY 0x8A88 "STO error" (maxon's EPOS4 Firmware Specification, 7 Error Handling, as its support
    center quotes it), no statusword bit; Elmo Gold and the generic profile: none found, none set."""
    assert WITH_STO == ["maxon_epos4"]
    assert load_profile("maxon_epos4").sto == StoRule(emcy=frozenset({0x8A88}))


@pytest.mark.parametrize("name", WITH_STO)
def test_a_shipped_profiles_sto_code_is_reported_as_sto(robot: RobotModel, name: str) -> None:
    """The emulator in the shipped family's shape, node 4's STO input open: it sends the family's EMCY (byte for
    byte: code little-endian, error register 0x01 generic, 5 bytes 0) and the enable sequence stops at once
    with an STO error naming the node, the statusword, that EMCY code and the profile."""
    profile = load_profile(name)
    code = min(profile.sto.emcy)
    with rig(robot, with_profile(profile), activate=False) as r:
        sniffer = Sniffer(r.cfg)
        r.emu.inject(4, "sto")
        start = r.time.now()
        with pytest.raises(CommunicationError) as info:
            r.drv.activate()
        assert not isinstance(info.value, CommTimeoutError) and r.time.now() - start < r.cfg.timeouts.enable_step
        assert sniffer.with_id(0x084) == [struct.pack("<HB5x", code, 0x01)]
        sniffer.stop()
        assert (f"node 4 (elbow_flexion): bring-up step 4 (enable): STO (safe torque off) is open (statusword "
                f"0x{r.drv.power.statusword[3]:04X}, EMCY 0x{code:04X}, profile {name})") in str(info.value)


@pytest.mark.parametrize("name", sorted(set(SHIPPED) - set(WITH_STO)))
def test_without_an_sto_code_an_open_sto_is_an_enable_timeout(robot: RobotModel, name: str) -> None:
    """A family whose profile names no STO sign: node 4's open STO is only an enable step that times out, and
    the timeout says that this profile cannot tell an open STO from it."""
    with rig(robot, with_profile(load_profile(name)), activate=False) as r:
        r.emu.inject(4, "sto")
        with pytest.raises(CommTimeoutError, match=r"node 4 \(elbow_flexion\): bring-up step 4 \(enable\).*"
                           rf"profile {name} names no STO sign, so an open STO input shows only as this timeout"):
            r.drv.activate()


def test_a_fault_with_its_emcy_gets_no_sto_hint(robot: RobotModel) -> None:
    """A drive that says why it will not enable (FAULT, EMCY 0x7305) is not suspected of an open STO."""
    cfg = replace(virtual_config(), timeouts=replace(virtual_config().timeouts, enable_step=0.2))
    with rig(robot, cfg, activate=False) as r:
        r.emu.inject(2, "encoder")
        with pytest.raises(CommTimeoutError, match=r"still FAULT after 0\.2 s; last EMCY 0x7305") as err:
            r.drv.activate()
    assert "STO" not in str(err.value)


def test_rated_torque_drive_takes_the_drives_0x6076_as_the_unit(robot: RobotModel) -> None:
    """``rated_torque: drive``: bring-up reads 0x6076 and converts every torque with it (node 2: 180 mN·m, gear
    100: 1 ‰ = 0.018 N·m at the joint, so 9 N·m goes out as 500 ‰); a drive whose 0x6076 reads 0 is refused."""
    cfg = virtual_config(rated_torque_from_drive=True)
    with rig(robot, cfg, configure=False) as r:
        r.emu.by_id[2].values[(ob.RATED_TORQUE, 0)] = 180
        r.drv.configure()
        assert r.drv.units.nm_per_permille[1] == pytest.approx(100 * 0.180 / 1000)
        r.drv.activate()
        sniffer = Sniffer(r.cfg)
        tau = np.zeros(5)
        tau[1] = 9.0
        r.cycle(JointCommand(tau))
        rpdo = [bytes(m.data) for m in sniffer.collect() if m.arbitration_id == 0x202]
        assert rpdo and struct.unpack("<Hh", rpdo[-1])[1] == 500
        sniffer.stop()
    with rig(robot, cfg, configure=False) as r:
        r.emu.by_id[3].values[(ob.RATED_TORQUE, 0)] = 0
        with pytest.raises(CommunicationError, match=r"node 3 \(shoulder_rotation\): .* 0x6076 \(motor rated "
                                                     r"torque\) reads 0 mN·m: .* no torque"):
            r.drv.configure()


def test_rated_torque_is_a_number_or_drive(tmp_path: Path) -> None:
    path = config_with(tmp_path, **{"node_id: 1, gear_ratio: 100, rated_torque: 0.25":
                                    "node_id: 1, gear_ratio: 100, rated_torque: drive"})
    drive = load_deploy(path).drives[0]
    assert drive.rated_torque_from_drive and not load_deploy(path).drives[1].rated_torque_from_drive
    path = config_with(tmp_path, **{"node_id: 1, gear_ratio: 100, rated_torque: 0.25":
                                    "node_id: 1, gear_ratio: 100, rated_torque: motor"})
    with pytest.raises(ConfigError, match=r"drives\[0\].rated_torque: expected a number \[N·m\] or 'drive'"):
        load_deploy(path)


@pytest.mark.parametrize("name", SHIPPED)
def test_the_rated_current_is_read_where_the_profile_has_it(robot: RobotModel, name: str) -> None:
    """Each drive's 0x6075 (motor rated current, mA) is uploaded once at bring-up (CiA 301 initiate upload:
    0x40, index little-endian, sub 0), never written, kept as read and reported in the summary; the drive's
    0x6078 (current in ‰) is in units of it. A profile without 0x6075 (EPOS4) is never asked for it; on
    the others a drive reading 0 mA is refused naming the node."""
    profile = load_profile(name)
    has_it = profile.rule(ob.RATED_CURRENT) is not Rule.SKIP
    with rig(robot, with_profile(profile), configure=False) as r:
        for k, d in enumerate(r.emu.drives):
            d.values[(ob.RATED_CURRENT, 0)] = 4000 + k
        sniffer = Sniffer(r.cfg)
        r.drv.configure()
        sniffer.collect()
        requests = requests_for(sniffer, ob.RATED_CURRENT)
        sniffer.stop()
        if not has_it:
            assert requests == [] and r.drv.summary()["rated_current_ma"] == {}
            assert "  skip  0x6075:00 motor rated current [mA] (absent on profile maxon_epos4)" in drive_plan(
                r.cfg, r.cfg.drives[0])
            return
        assert requests == [bytes([0x40, 0x75, 0x60, 0x00, 0, 0, 0, 0])] * len(r.cfg.drives)
        assert r.drv.summary()["rated_current_ma"] == {d.joint: 4000 + k for k, d in enumerate(r.cfg.drives)}
        plan = [line.strip() for line in drive_plan(r.cfg, r.cfg.drives[0])]
        assert "read  0x6075:00 motor rated current [mA] (taken and reported: the unit of 0x6078 current in ‰)" in plan
        r.drv.activate()
        r.run(5, JointCommand(np.full(5, 0.5)))
        drive, scaling = r.emu.by_id[2], r.cfg.drives[1].scaling
        amps = drive.tau / scaling.gear_ratio / scaling.torque_constant
        assert drive.read_value(ob.CURRENT_ACTUAL, 0) == round(amps * 1e6 / 4001 * scaling.direction)
    with rig(robot, with_profile(profile), configure=False) as r:
        r.emu.by_id[4].values[(ob.RATED_CURRENT, 0)] = 0
        with pytest.raises(CommunicationError, match=r"node 4 \(elbow_flexion\): .* 0x6075 \(motor rated current\) "
                                                     r"reads 0 mA: the drive's motor data is not set"):
            r.drv.configure()
