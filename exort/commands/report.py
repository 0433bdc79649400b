"""``exort report SESSION_DIR``: the clinician's one-page session report (PNG or PDF), and the patient's
contribution per exercise and repetition (``interaction.json``, printed); ``exort report --patient ID
[--runs FOLDER]``: that patient's trend across the session records under FOLDER."""

from __future__ import annotations

import argparse
from pathlib import Path

from exort.progress import add_arguments as add_progress_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("session", type=Path, nargs="?", default=None, help="the session folder (written by exort run)")
    p.add_argument("--patient", default=None, help="a patient profile's name: its trend across the records")
    p.add_argument("--runs", type=Path, default=Path("runs"), help="where --patient looks for records (default: runs)")
    p.add_argument("-o", "--out", type=Path, default=None,
                   help="output file, .png or .pdf (default: SESSION_DIR/report.png)")
    add_progress_arguments(p)


def run(args: argparse.Namespace) -> int:
    from exort.commands.preflight import check_output_file
    from exort.records.interaction_report import format_trend, patient_trend, write_interaction
    from exort.records.report import write_report
    from hal.errors import ConfigError

    if (args.session is None) == (args.patient is None):
        raise ConfigError("exort report: give a SESSION_DIR or --patient ID (one of them)")
    if args.patient is not None:
        print(format_trend(patient_trend(args.runs, args.patient)))
        return 0
    check_output_file("--out", args.out)
    path = write_report(args.session, args.out)
    print(f"wrote {path}")
    table, text = write_interaction(args.session)
    print(f"wrote {table}\n{text}")
    return 0
