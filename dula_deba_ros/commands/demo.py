"""``dula-deba demo``: score a built-in sample of work postures, as assess scores a file."""
import argparse
import csv
import textwrap

from dula_deba_ros.commands.assess import (
    add_output_options, add_surrogate_options, load_thresholds, report)
from dula_deba_ros.ergonomics.sample import SAMPLE_POSTURES, sample_records
from dula_deba_ros.inputs.csv.postures import parse_posture_records
from dula_deba_ros.report.score_table import format_csv, write_text_atomic

DESCRIPTION = textwrap.fill(
    f'Score {len(SAMPLE_POSTURES)} built-in work postures '
    f'({", ".join(posture.name for posture in SAMPLE_POSTURES)}) with RULA and REBA, exactly '
    'as "assess" scores a CSV file, and print the scores and the summary.', 92)


def sample_csv_text() -> str:
    """Return the sample postures as a posture CSV file (degrees), as ``assess`` reads it."""
    records = sample_records()
    return format_csv({name: [record[name] for record in records] for name in records[0]})


def add_arguments(parser: argparse.ArgumentParser):
    """Add the ``demo`` options to ``parser``."""
    parser.add_argument('--write-sample', metavar='FILE.csv',
                        help='write the sample as an input file for "assess" and exit')
    add_output_options(parser, default_format='text')
    add_surrogate_options(parser)


def run(args: argparse.Namespace) -> int:
    """Run ``dula-deba demo``; return the exit status."""
    text = sample_csv_text()
    if args.write_sample:
        write_text_atomic(args.write_sample, text)
        return 0
    table = parse_posture_records(csv.reader(text.splitlines()), 'the built-in sample')
    return report(table, args, {}, load_thresholds(args.thresholds))
