"""Subcommands of the ``dula-deba`` command, one module each.

Each module exposes ``add_parser(subparsers)``, which adds and returns its parser, and
``run(args) -> int``, the exit status; :func:`~dula_deba_ros.cli.build_parser` makes ``run``
the parser's ``run`` default. A new subcommand is one module here and one name in
:data:`COMMANDS`. Modules import heavy dependencies (torch, pinocchio) inside ``run``, so that
building the parser stays fast.
"""

PROG = 'dula-deba'
COMMANDS = ('assess', 'demo', 'dataset', 'train', 'convert', 'report', 'optimize', 'bringup',
            'recover', 'stream', 'dashboard')
