# Elmo Gold line servo drives (Gold Twitter, Gold Whistle, Gold Solo ...) on CANopen, from the manuals
# below. The entries are the objects bring-up touches; check them against the firmware version in use.
name: elmo_gold
family: Elmo Motion Control Gold line servo drives (CAN)
vendor_id: 0x0000009A
manuals:
  - "Elmo Motion Control, CANopen DSP 402 Implementation Guide, MAN-CAN402IG (ver. 1.2): objects 0x6007-0x60FF, modes of operation"
  - "Elmo Motion Control, CANopen DS 301 Implementation Guide, MAN-CAN301IG: PDO mapping, heartbeat and node guarding"
modes: [CSP, CSV, CST]
absent: []
# the motor's rated current and torque follow from the drive's own motor setup (CL[1], MC), made with
# the vendor's tool; the objects reflect them
read_only: [0x6075, 0x6076]
pdo: {rpdos: 4, tpdos: 4, max_entries: 8, mapping: configurable}
heartbeat: true
# an open STO input: no EMCY code or statusword bit for it was found in a citable Elmo source (the Gold
# installation guides describe the STO inputs' hardware only; the EMCY tables found list no STO code), so
# none is set: an open STO shows as an enable that times out. Add the code from the drive's own manual.
sto: {emcy: [], statusword_mask: 0, statusword_value: 0}
units:
  position: "counts of the main feedback"
  velocity: "counts per second"
  torque: "per mille of the motor rated torque 0x6076"
  rated_torque: "mN·m (0x6076)"
  rated_current: "mA (0x6075)"
quirks:
  - "motor data is the drive's own setup (Elmo Application Studio): exort reads 0x6075 and 0x6076, never writes them"
