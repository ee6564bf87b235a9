"""Subcommands of the ``dula-deba`` command, one module each.

Each module exposes ``HELP`` (its line in the command list), ``DESCRIPTION`` and optionally
``EPILOG`` (its ``--help`` text, printed as written), ``add_arguments(parser)``, which adds its
options, and ``run(args) -> int``, the exit status; :func:`~dula_deba_ros.cli.build_parser`
makes the parser and its ``run`` default. A new subcommand is one module here and one name in
:data:`COMMANDS`. Modules import heavy dependencies (torch, pinocchio) inside ``run``, so that
building the parser stays fast.
"""

PROG = 'dula-deba'
COMMANDS = ('assess', 'demo', 'dataset', 'train', 'convert', 'report', 'optimize', 'bringup',
            'recover', 'stream', 'dashboard')
