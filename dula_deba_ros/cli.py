"""The ``dula-deba`` command: RULA and REBA assessment, with one module per subcommand.

Subcommands live in :mod:`dula_deba_ros.commands` (see there for how to add one). Errors of
the package print as ``dula-deba: error: ...`` lines on stderr with exit status 2.
"""
import argparse
import importlib
import sys
from typing import Optional, Sequence

from dula_deba_ros import __version__
from dula_deba_ros.commands import COMMANDS, print_errors, PROG
from dula_deba_ros.exceptions import DulaDebaError, InputFileErrorGroup

EXIT_BAD_INPUT = 2
EXIT_OUTPUT_FAILED = 1
EXIT_INTERRUPTED = 130


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser, with a subparser for each of :data:`COMMANDS`."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description='Ergonomic risk assessment of human postures: RULA and REBA scores (both '
                    'sides and the worse one, every part score) and their differentiable '
                    'surrogates DULA and DEBA.',
        epilog=f'Run "{PROG} COMMAND --help" for the options of a command.')
    parser.add_argument('--version', action='version', version=f'{PROG} {__version__}')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    for name in COMMANDS:
        module = importlib.import_module(f'dula_deba_ros.commands.{name}')
        # Help from the module's docstring; ``python -OO`` strips it, and the command still runs.
        summary, _, body = (module.__doc__ or f'{name}: {name}.').partition('\n\n')
        command = subparsers.add_parser(
            name, help=summary.split(': ', 1)[1].rstrip('.'),
            description=getattr(module, 'DESCRIPTION', body),
            epilog=getattr(module, 'EPILOG', None),
            formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(command)
        command.set_defaults(run=module.run)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``) and return the exit status.

    Returns:
        0 on success, 2 on bad input or usage, 1 when the output cannot be written, 130 when
        interrupted.
    """
    try:
        args = build_parser().parse_args(argv)
        return args.run(args)
    except DulaDebaError as error:
        # One line per error of a group.
        errors = error.errors if isinstance(error, InputFileErrorGroup) else (error,)
        print_errors('error', errors, getattr(error, 'total', len(errors)))
        return EXIT_BAD_INPUT
    except OSError as error:
        where = f' {error.filename}' if error.filename else ''
        print(f'{PROG}: error: cannot write{where}: {error.strerror or error}', file=sys.stderr)
        return EXIT_OUTPUT_FAILED
    except KeyboardInterrupt:
        print(f'{PROG}: interrupted', file=sys.stderr)
        return EXIT_INTERRUPTED
    except SystemExit as exit_:
        # argparse exits for --help, --version and usage errors.
        if exit_.code is None:
            return 0
        return exit_.code if isinstance(exit_.code, int) else EXIT_BAD_INPUT


if __name__ == '__main__':
    sys.exit(main())
