"""Subcommands of the ``dula-deba`` command, one module each.

A module's docstring opens with the command in double backquotes, a colon and what it does:
after the colon, its line in the command list. Its ``--help`` text, printed as written, is
``DESCRIPTION`` (else the rest of the docstring) and optionally ``EPILOG``. It exposes
``add_arguments(parser)``, which adds its options, and ``run(args) -> int``, the exit status;
:func:`~dula_deba_ros.cli.build_parser` makes the parser and its ``run`` default. A new
subcommand is one module here and one name in :data:`COMMANDS`. Modules import heavy
dependencies (torch, pinocchio) inside ``run``, so that building the parser stays fast.
"""
import sys
from typing import Sequence

PROG = 'dula-deba'
COMMANDS = ('assess', 'demo', 'dataset', 'train', 'prune', 'convert', 'report', 'optimize',
            'bringup', 'recover', 'stream', 'dashboard')


def print_errors(label: str, errors: Sequence, total: int):
    """Print ``dula-deba: LABEL: ERROR`` on stderr for each error, then the count of the rest.

    Args:
        label: ``error``, or ``skipped`` for the rows a lenient reading left out.
        errors: The errors listed.
        total: How many errors there are in all; ``total - len(errors)`` are counted only.
    """
    for error in errors:
        print(f'{PROG}: {label}: {error}', file=sys.stderr)
    if total > len(errors):
        print(f'{PROG}: {label}: ... and {total - len(errors)} more errors', file=sys.stderr)
