# A drive that implements CiA 301 and the CiA 402 objects exort uses as the standards define them:
# every object present and writable, 4 + 4 configurable PDOs of up to 8 objects, heartbeat.
name: generic_cia402
family: any CiA 402 servo drive without a profile of its own
manuals:
  - "CiA 301 v4.2.0, CANopen application layer and communication profile: 7.4.8 (PDO), 7.5.2 (objects 0x1000-0x1FFF)"
  - "CiA 402-2 v4.1 (IEC 61800-7-201), drives and motion control, operation modes and application data: 6 (objects 0x6007-0x60FF)"
modes: [CSP, CSV, CST]
absent: []
read_only: []
pdo: {rpdos: 4, tpdos: 4, max_entries: 8, mapping: configurable}
heartbeat: true
# CiA 402 defines no STO bit and no EMCY code for it that every drive sends: name them in a family profile
# an open STO input: none is set; how a drive shows it is the vendor's (give such a drive a profile of its
# own, with the code from its manual)
sto: {emcy: [], statusword_mask: 0, statusword_value: 0}
units:
  position: "increments of the position sensor (0x6064, 0x607A), factor group at 1"
  velocity: "increments per second (0x606C, 0x60FF)"
  torque: "per mille of the motor rated torque 0x6076 (0x6071, 0x6072, 0x6077)"
  rated_torque: "mN·m (0x6076)"
  rated_current: "mA (0x6075)"
quirks: []
