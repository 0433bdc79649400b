"""The bad-input corpus: every case is one line, a command line (and the files it names) for ``exort``.

``cli(id, argv, says, files)``: ``argv`` is split on spaces; ``{tmp}`` is the case's own folder, where
``files`` (name -> text, or bytes) are written first, beside a valid short session ``short.yaml``. Every
``exort run`` case gets ``--out {tmp}/rec``, so a partial record would show. A refused case (exit 2, one
line ``exort <command>: error: ...``) must name what it is refused for: ``says`` is a part of that line,
so a case refused for another reason (a base config that is itself wrong) fails. ``expect="accepted"``:
exit 0. The mutation tables (``_mutations``) give one case per key and bad value of a shipped or a short
config, which must be refused at that file and key; adding an input is adding a line to one of the lists.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import yaml

from exort.paths import CONFIG_DIR

RUN_SINKS = "run --fast --quiet --out {tmp}/rec --session {tmp}/short.yaml"  # for the --rerun cases
RUN = "run --fast --quiet --rerun off --out {tmp}/rec"
SHORT = {
    "name": "short", "units": "deg",
    "exercises": [{"name": "Curl", "kind": "point_to_point", "repetitions": 1, "rest": 0.1,
                   "start": {"elbow_flexion": 30},
                   "targets": [{"posture": {"elbow_flexion": 45}, "hold": 0.1, "duration": 1.5}]}],
}
SHORT_RUN = RUN + " --session {tmp}/short.yaml"


@dataclass(frozen=True)
class Case:
    id: str
    argv: str
    says: str
    files: dict[str, str | bytes] = field(default_factory=dict)
    expect: str = "refused"


def cli(name: str, argv: str, says: str = "", files: dict[str, str | bytes] | None = None,
        expect: str = "refused") -> Case:
    return Case(name, argv, says, {"short.yaml": yaml.safe_dump(SHORT), **(files or {})}, expect)


def _shipped(kind: str, name: str) -> dict:  # type: ignore[type-arg]
    return yaml.safe_load((CONFIG_DIR / kind / f"{name}.yaml").read_text())


def set_key(data: dict, path: str, value: object) -> dict:  # type: ignore[type-arg]
    """A copy of ``data`` with the key at ``path`` (``a.b[0].c``) set to ``value``."""
    data = yaml.safe_load(yaml.safe_dump(data))
    node, parts = data, path.replace("[", ".[").split(".")
    for part in parts[:-1]:
        node = node[int(part[1:-1])] if part.startswith("[") else node.setdefault(part, {})
    last = parts[-1]
    node[int(last[1:-1]) if last.startswith("[") else last] = value
    return data


#: values no number, count, name or posture key should take (YAML text: `.nan` and `.inf` are floats)
BAD_VALUES = {"word": "x", "negative": -1, "huge": 1e300, "nan": "<.nan>", "inf": "<.inf>", "null": None,
              "list": [1e9, -1e9], "map": {"a": 1}, "bool": True}


def _dump(data: dict) -> str:  # type: ignore[type-arg]
    return yaml.safe_dump(data, sort_keys=False).replace("'<.nan>'", ".nan").replace("'<.inf>'", ".inf")


def _mutations(prefix: str, base: dict, paths: list[str], argv: str, file: str,  # type: ignore[type-arg]
               values: dict[str, object] | None = None) -> list[Case]:
    """One refused case per key path and bad value: ``base`` with that key set, written to ``file``."""
    return [cli(f"{prefix}:{path}={vid}", argv, f"{file}: {path}", {file: _dump(set_key(base, path, value))})
            for path in paths for vid, value in (values or BAD_VALUES).items()]


SESSION_KEYS = ["units", "exercises[0].kind", "exercises[0].repetitions", "exercises[0].rest", "exercises[0].speed",
                "exercises[0].start.elbow_flexion", "exercises[0].targets[0].posture.elbow_flexion",
                "exercises[0].targets[0].hold", "exercises[0].targets[0].duration", "home.elbow_flexion"]
PATIENT_KEYS = ["speed_scale", "rest.elbow_flexion", "joints.elbow_flexion.range",
                "joints.elbow_flexion.max_velocity", "joints.elbow_flexion.max_jerk"]
SAFETY_KEYS = ["limits.rom_margin", "stop.stop_time", "stop.plan_fraction", "arming_cycles", "reactions.estop"]
SIM_DEPLOY_KEYS = ["scheduler.rate_hz", "scheduler.policy", "plant.rate_hz", "plant.noise_q"]
SCENARIO_KEYS = ["duration", "rate_hz", "reference.omega", "plant.mass_scale"]
CONTROLLER_KEYS = ["type", "params.kp"]
CAN_KEYS = ["bus.bitrate", "rate_hz", "master.heartbeat_ms", "drive_defaults.counts_per_rev"]

S_RUN = RUN + " --session {tmp}/s.yaml"  # a session file of the case's own


def _session(path: str, value: object) -> dict[str, str | bytes]:
    return {"s.yaml": _dump(set_key(SHORT, path, value))}


ISSUE_17 = [  # the issue's own inputs (17.4, 17.7, 17.8, 17.10)
    cli("rerun serve 0", RUN_SINKS + " --rerun serve 0", "--rerun serve 0: the port must be"),
    cli("rerun serve 99999", RUN_SINKS + " --rerun serve 99999", "--rerun serve 99999: the port must be"),
    cli("rerun save x.txt", RUN_SINKS + " --rerun save x.txt", "--rerun save x.txt: the file name must end in .rrd"),
    cli("out /proc/x", "run --fast --quiet --rerun off --out /proc/x --session {tmp}/short.yaml",
        "--out /proc/x: folder /proc does not take new files"),
    cli("rerun-bind 999.1.1.1", RUN_SINKS + " --rerun serve --rerun-bind 999.1.1.1", "--rerun-bind '999.1.1.1'"),
    cli("hold 1e9", SHORT_RUN + " --hold 1e9", "--hold 1e+09: must be in [0, 60]"),
    cli("repetitions 1e8", S_RUN, "s.yaml: exercises[0].repetitions", _session("exercises[0].repetitions", 10**8)),
    cli("hold 1e300", S_RUN, "s.yaml: exercises[0].targets[0].hold", _session("exercises[0].targets[0].hold", 1e300)),
    cli("duration 1e9", S_RUN, "s.yaml: exercises[0].targets[0].duration",
        _session("exercises[0].targets[0].duration", 1e9)),
    cli("ruckig -101", S_RUN, "longer than Ruckig's limit of 7600 s", _session("exercises[0].speed", 1e-7)),
    cli("binary session", S_RUN, "s.yaml: line 1: a NUL byte", {"s.yaml": bytes(range(256))}),
    cli("utf-16 session", S_RUN, "s.yaml: is UTF-16", {"s.yaml": "name: x\n".encode("utf-16")}),
    cli("deep nesting", S_RUN, "nested deeper than 64", {"s.yaml": "a: " + "[" * 5000 + "]" * 5000 + "\n"}),
    cli("alias bomb", S_RUN, "once its aliases are expanded", {"s.yaml": "a: &a [x, x]\n" + "".join(
        f"{chr(98 + i)}: &{chr(98 + i)} [*{chr(97 + i)}, *{chr(97 + i)}]\n" for i in range(20))}),
    cli("oversized session", S_RUN, "larger than a config may be", {"s.yaml": "# " + "x" * 300_000 + "\n"}),
    cli("omega 1e300", "simulate {tmp}/c.yaml --controller pd_gravity --out {tmp}/out", "c.yaml: reference.omega",
        {"c.yaml": _dump(set_key(_shipped("scenarios", "paper_s1"), "reference.omega", 1e300))}),
]

ARGUMENTS = [  # command lines beyond the configs
    cli("unknown command", "frobnicate", "invalid choice: 'frobnicate'"),
    cli("unknown option", SHORT_RUN + " --frob", "unrecognized arguments: --frob"),
    cli("rate not a number", SHORT_RUN + " --rate fast", "argument --rate: invalid float value"),
    cli("rate nan", SHORT_RUN + " --rate nan", "--rate: nan Hz is outside [1, 5000] Hz"),
    cli("rate 1e9", SHORT_RUN + " --rate 1e9", "--rate: 1e+09 Hz is outside [1, 5000] Hz"),
    cli("hold negative", SHORT_RUN + " --hold -1", "--hold -1: must be in"),
    cli("hold inf", SHORT_RUN + " --hold inf", "--hold inf: must be finite"),
    cli("backend unknown", SHORT_RUN + " --backend quantum", "invalid choice: 'quantum'"),
    cli("missing session", RUN + " --session {tmp}/none.yaml", "none.yaml: no such session file"),
    cli("empty session name", RUN + " --session=", "'': no such session file"),
    cli("session is a folder", RUN + " --session {tmp}", "no such session file"),
    cli("missing patient", SHORT_RUN + " --patient nobody", "nobody: no such patient profile"),
    cli("missing safety", SHORT_RUN + " --safety nothing", "nothing: no such safety config"),
    cli("missing deploy", SHORT_RUN + " --deploy nowhere", "nowhere: no such deploy config"),
    cli("missing controller", SHORT_RUN + " --controller nothing", "unknown controller 'nothing'"),
    cli("json is a folder", SHORT_RUN + " --json {tmp}", "is a folder; give a file name"),
    cli("json in /proc", SHORT_RUN + " --json /proc/s.json", "--json /proc/s.json: folder /proc does not take"),
    cli("can-log missing folder", SHORT_RUN + " --can-log {tmp}/no/bus.log", "/no does not exist"),
    cli("socket missing folder", SHORT_RUN + " --socket {tmp}/no/ctl.sock", "(it is not created)"),
    cli("rerun unknown sink", RUN_SINKS + " --rerun telepathy", "--rerun telepathy: unknown sink"),
    cli("rerun off and save", RUN_SINKS + " --rerun off --rerun save {tmp}/x.rrd", "--rerun off cannot be combined"),
    cli("rerun save twice", RUN_SINKS + " --rerun save {tmp}/x.rrd --rerun save {tmp}/x.rrd", "the same sink is given"),
    cli("rerun save no file", RUN_SINKS + " --rerun save", "'save' takes a FILE.rrd"),
    cli("rerun spawn with an argument", RUN_SINKS + " --rerun spawn now", "'spawn' takes no argument"),
    cli("rerun serve word", RUN_SINKS + " --rerun serve http", "--rerun serve http: the port must be"),
    cli("rerun serve -1", RUN_SINKS + " --rerun serve -1", "--rerun serve -1: the port must be"),
    cli("rerun save in /proc", RUN_SINKS + " --rerun save /proc/x.rrd", "--rerun save /proc/x.rrd: folder /proc"),
    cli("rerun save in a missing folder", RUN_SINKS + " --rerun save {tmp}/no/x.rrd", "/no does not exist"),
    cli("rerun-bind host name", RUN_SINKS + " --rerun serve --rerun-bind example.org", "--rerun-bind 'example.org'"),
    cli("rerun-bind foreign", RUN_SINKS + " --rerun serve --rerun-bind 192.0.2.7", "cannot listen on 192.0.2.7:9876"),
    cli("rerun-bind empty", RUN_SINKS + " --rerun serve --rerun-bind=", "--rerun-bind '': not an IP address"),
    cli("inject unknown", SHORT_RUN + " --inject quake@0.5", "quake"),
    cli("inject after the end", SHORT_RUN + " --inject nan@1e6", "session 'short'"),
    cli("inject unknown joint", SHORT_RUN + " --inject push@0.5:knee", "knee"),
    cli("compare empty list", "compare paper_s1 --controllers ,", "--controllers ',': no controller names"),
    cli("simulate missing scenario", "simulate {tmp}/none.yaml", "none.yaml: no such scenario file"),
    cli("sweep samples 0", "sweep paper_s1 --samples 0", "--samples 0: must be in"),
    cli("sweep samples 1e6", "sweep paper_s1 --samples 1000000", "--samples 1000000: must be in"),
    cli("tune population 1", "tune paper_s1 --controller smc --population 1", "--population 1: must be in"),
    cli("tune generations 1e6", "tune paper_s1 --controller smc --generations 1000000", "--generations 1000000"),
    cli("ctl unknown request", "ctl dance", "invalid choice: 'dance'"),
    cli("ctl timeout 0", "ctl status --timeout 0", "--timeout 0: must be in"),
    cli("ctl no session", "ctl status --socket {tmp}/ctl.sock --timeout 1", "no running exort session"),
    cli("emulate duration inf", "emulate exo5_virtual --duration inf", "--duration inf: must be finite"),
    cli("emulate bad fault", "emulate exo5_virtual --fault 3:melt@1 --duration 0", "unknown fault 'melt'"),
    cli("emulate unknown interface", "emulate exo5_virtual --interface carrier_pigeon", "'carrier_pigeon'"),
    cli("emulate plant rate 0", "emulate exo5_virtual --plant-rate 0 --duration 0", "--plant-rate 0 Hz"),
    cli("check missing", "check {tmp}/none.yaml", "none.yaml: no such file"),
    cli("export not a record", "export {tmp}", "no per-cycle record"),
    cli("replay not a record", "replay {tmp}", "no per-cycle record"),
    cli("report missing", "report {tmp}/none", "/none not found"),
    cli("export csv in missing folder", "export {tmp} --csv {tmp}/no/x.csv", "/no does not exist"),
    cli("replay out not rrd", "replay {tmp} --out {tmp}/x.txt", "the file name must end in .rrd"),
    cli("a patient file as the session", RUN + " --session configs/patients/default.yaml", "exercises"),
    cli("a session file as the patient", SHORT_RUN + " --patient configs/sessions/shoulder_flexion.yaml", "joints"),
    cli("a deploy file as the safety config", SHORT_RUN + " --safety configs/deploy/sim.yaml", "scheduler"),
    cli("a safety file as the deploy config", SHORT_RUN + " --deploy configs/safety/default.yaml", "limits"),
    cli("sim noise 1e300 (blamed the session)", SHORT_RUN + " --deploy {tmp}/d.yaml", "d.yaml: plant.noise_q",
        {"d.yaml": _dump(set_key(_shipped("deploy", "sim"), "plant.noise_q", 1e300))}),
    cli("sim plant rate 1e300", SHORT_RUN + " --deploy {tmp}/d.yaml", "d.yaml: plant.rate_hz",
        {"d.yaml": _dump(set_key(_shipped("deploy", "sim"), "plant.rate_hz", 1e300))}),
    cli("a CAN deploy on the simulator", SHORT_RUN + " --deploy exo5_virtual", "run it with --backend can_motor"),
]

ACCEPTED = [  # valid inputs: must pass (the short session proves the base of every run case valid)
    cli("the short session runs", SHORT_RUN, expect="accepted"),
    cli("check a shipped deploy", "check exo5_vcan_500hz", expect="accepted"),
    cli("check the sim deploy", "check sim", expect="accepted"),
    cli("version", "--version", expect="accepted"),
]

CASES: list[Case] = [
    *ISSUE_17, *ARGUMENTS, *ACCEPTED,
    *_mutations("session", SHORT, SESSION_KEYS, RUN + " --session {tmp}/s.yaml", "s.yaml"),
    *_mutations("patient", _shipped("patients", "default"), PATIENT_KEYS, SHORT_RUN + " --patient {tmp}/p.yaml",
                "p.yaml"),
    *_mutations("safety", _shipped("safety", "default"), SAFETY_KEYS, SHORT_RUN + " --safety {tmp}/f.yaml", "f.yaml"),
    *_mutations("deploy", _shipped("deploy", "sim"), SIM_DEPLOY_KEYS, SHORT_RUN + " --deploy {tmp}/d.yaml", "d.yaml"),
    *_mutations("scenario", _shipped("scenarios", "paper_s1"), SCENARIO_KEYS,
                "simulate {tmp}/c.yaml --controller pd_gravity --out {tmp}/out", "c.yaml"),
    *_mutations("controller", _shipped("controllers", "pd_gravity"), CONTROLLER_KEYS,
                SHORT_RUN + " --controller {tmp}/k.yaml", "k.yaml"),
    *_mutations("can deploy", _shipped("deploy", "exo5_vcan_500hz"), CAN_KEYS, "check {tmp}/n.yaml", "n.yaml"),
]
