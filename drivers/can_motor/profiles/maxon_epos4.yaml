# maxon EPOS4 positioning controllers (CANopen firmware), from the manuals below. The entries are the
# objects bring-up touches; check them against the firmware version of the drives in use.
name: maxon_epos4
family: maxon EPOS4 positioning controllers (CAN)
vendor_id: 0x000000FB
manuals:
  - "maxon motor ag, EPOS4 Positioning Controllers, Firmware Specification, document rel8234 (edition 2018-11): 3.6-3.8 (CSP, CSV, CST), 6 (object dictionary)"
  - "maxon motor ag, EPOS4 Communication Guide, document rel8759 (2019-11): 3 (CAN communication, PDO and heartbeat)"
modes: [CSP, CSV, CST]
# the motor's nominal current lives in the motor data record 0x3001:01 (mA), not in 0x6075
absent: [0x6075]
# the rated torque follows from the motor data (nominal current × torque constant): set with EPOS Studio
read_only: [0x6076]
pdo: {rpdos: 4, tpdos: 4, max_entries: 8, mapping: configurable}
heartbeat: true
# an open STO input: device error 0x8A88 "STO error" (EMCY), reported when the power stage is to be enabled
# and not clearable while the STO inputs are open. Source: maxon Support Center, "EPOS4: Causes of STO error
# 0x8A88" (support.maxongroup.com/hc/en-us/articles/6734166345628), quoting the EPOS4 Firmware Specification,
# chapter 7 "Error Handling"; also "EPOS4 STO Safety Card: STO signal sequence at start-up" (article
# 25020247920412). No statusword bit for STO was found in a citable source: the statusword rule stays off.
sto: {emcy: [0x8A88], statusword_mask: 0, statusword_value: 0}
units:
  position: "increments (inc) of the main position sensor"
  velocity: "the unit of 0x60A9 (SI unit velocity); exort's counts/s need it set to increments per second"
  torque: "per mille of the motor rated torque 0x6076"
  rated_torque: "read as mN·m by exort: check the unit of 0x6076 in the firmware specification of the drives in use"
quirks:
  - "motor data (0x3001) and the rated torque are configured with EPOS Studio; exort reads, never writes them"
  - "the velocity unit is 0x60A9's (SI unit velocity), not necessarily increments per second"
