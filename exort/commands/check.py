"""``exort check CONFIG...``: validate deploy configs and print their CAN bus-load plans, and what bring-up
will ask of each configured drive (``sdo_plan.drive_plan``: each object written, read or skipped by the
drive's profile).

Exit status 0 when every config is valid and fits its bus share, 1 when a bus load is refused, 2 for an
invalid config (the one-line error names the file and the key). A deploy config without a ``bus``
section (the simulator's ``sim.yaml``) has nothing to plan and is reported as such.
"""

from __future__ import annotations

import argparse
import json
import sys


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("configs", nargs="+", help="deploy YAML files (paths or names in configs/deploy)")
    p.add_argument("--json", action="store_true", help="print one JSON object per config instead of tables")


def run(args: argparse.Namespace) -> int:
    from drivers.can_motor.busload import format_plan, plan_bus_load
    from drivers.can_motor.sdo_plan import drive_plan
    from exort.assembly.deploy_config import load_deploy
    from exort.config import read_yaml
    from exort.model import load_robot
    from exort.paths import resolve

    joints = load_robot().joint_names
    status = 0
    for i, path in enumerate(args.configs):
        if "bus" not in read_yaml(resolve(path, "deploy")):
            print(f"{'' if not i else chr(10)}{path}: no CAN bus in this deploy config (a simulator deployment): "
                  "nothing to plan")
            continue
        config = load_deploy(path, enforce_bus_load=False, joint_names=joints)
        plan = plan_bus_load(config)
        if args.json:
            print(json.dumps({
                "config": config.source, "rate_hz": plan.rate_hz, "bitrate": plan.bitrate,
                "bits_per_cycle": plan.bits_per_cycle, "load": round(plan.load, 4), "max_load": plan.max_load,
                "max_rate_hz": round(plan.max_rate_hz, 1), "fits": plan.fits,
                "frames": [{"name": f.name, "cob_id": f.cob_id, "dlc": f.dlc, "bits": f.bits,
                            "per_cycle": f.per_cycle} for f in plan.cyclic],
                "drives": {d.joint: drive_plan(config, d) for d in config.drives},
            }))
        else:
            if i:
                print()
            verdict = "valid" if plan.fits else "well-formed, but its bus load is refused (the verdict below)"
            print(f"{config.source}: {len(config.drives)} drives, {config.mode.name}, "
                  f"{config.bus.interface}/{config.bus.channel}: {verdict}")
            print(format_plan(plan))
            print("bring-up asks of each drive:")
            for d in config.drives:
                print("\n".join(drive_plan(config, d)))
        if not plan.fits:
            print(f"exort check: {config.source}: rate_hz {plan.rate_hz:g}: bus load {plan.load:.1%} exceeds the "
                  f"allowed {plan.max_load:.0%}; the highest feasible rate is {plan.max_rate_hz:.0f} Hz",
                  file=sys.stderr)
            status = 1
    return status
