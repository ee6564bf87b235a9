"""What every node of the package shares: parameter declaration, the main loop, time stamps.

Every node module's ``main()`` is ``run_nodes([NodeClass])``: init, spin a
:class:`~rclpy.executors.SingleThreadedExecutor`, and on Ctrl-C (``KeyboardInterrupt``) or an
external shutdown (``ExternalShutdownException``) close and destroy the nodes and shut rclpy
down with exit status 0. A configuration error at start-up (a bad parameter value) is logged
and gives exit status 2, as the ``dula-deba`` command's bad input does. A node may end the run
itself (a bag that has played): it sets its ``finished`` attribute, and its ``exit_status``
attribute, if any, becomes the process's. A node's ``close()`` (stop and join its threads) is
called before it is destroyed.
"""
from dataclasses import dataclass
import gc
import re
import sys
from typing import Callable, Optional, Sequence

from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter

from dula_deba_ros.exceptions import DulaDebaError

EXIT_OK = 0
EXIT_BAD_CONFIG = 2


@dataclass(frozen=True)
class ParameterSpec:
    """One declared parameter.

    Attributes:
        name: Parameter name, dotted for groups (``task.load_kg``).
        default: Default value: bool, int, float, str, or a list of str (``list_of_str``).
        description: What it is, with its unit.
        read_only: Set only at start-up (changing it would need the node rebuilt).
        list_of_str: The default is a (possibly empty) list of strings.
    """

    name: str
    default: object
    description: str
    read_only: bool = False
    list_of_str: bool = False


def declare(node, specs: Sequence[ParameterSpec]) -> dict:
    """Declare ``specs`` on ``node`` and return their values (overrides applied).

    Returns:
        Parameter name to value; a string list parameter that is unset reads as ``[]``.
    """
    values = {}
    for spec in specs:
        descriptor = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
        if spec.list_of_str:
            parameter = node.declare_parameter(spec.name, Parameter.Type.STRING_ARRAY, descriptor)
            value = parameter.value
            if value is None:
                value = list(spec.default)
            values[spec.name] = list(value)
        else:
            parameter = node.declare_parameter(spec.name, spec.default, descriptor)
            values[spec.name] = parameter.value
    return values


def scoring_parameter_specs() -> list:
    """The ``task.*`` and ``thresholds.*`` parameters that every scoring node declares."""
    from dula_deba_ros.nodes.assessment import task_defaults, threshold_defaults
    specs = [ParameterSpec(name, default, f'task parameter {name[5:]} (spec section 5)')
             for name, default in task_defaults().items()]
    specs += [ParameterSpec(name, default, f'threshold {name[11:]}, degrees (spec section 2)')
              for name, default in threshold_defaults().items()]
    return specs


def _parameter_files(args: Sequence[str]) -> list:
    """The files named by ``--params-file`` in a command line."""
    args = list(args)
    return [args[i + 1] for i, arg in enumerate(args[:-1]) if arg == '--params-file']


def run_nodes(factories: Sequence[Callable], args: Optional[Sequence[str]] = None, *,
              one_math_thread: bool = False) -> int:
    """Create nodes, spin them in one SingleThreadedExecutor, and clean up.

    Args:
        factories: Callables returning a node each (e.g. node classes), called after init.
        args: Command-line arguments for rclpy (default ``sys.argv``).
        one_math_thread: Run torch and OpenBLAS on one thread: a node scores one message
            (or a small batch) at a time, where more threads only wait for each other
            (:func:`dula_deba_ros.report.threads.limited_threads`).

    Returns:
        The exit status: 0 after Ctrl-C or an external shutdown, 2 on a configuration error.
    """
    if one_math_thread:
        from dula_deba_ros.report.threads import limited_threads
        with limited_threads(1):
            return run_nodes(factories, args)
    try:
        rclpy.init(args=args)
    except RuntimeError as error:
        # rcl's own parse errors (a missing or malformed --params-file, a bad --ros-args):
        # the message names the file; the C source locations after it are of no use here.
        reason = re.sub(r'(, at /\S+:\d+)+', '', str(error)).strip()
        rclpy.logging.get_logger('dula_deba_ros').fatal(f'cannot start: {reason}')
        return EXIT_BAD_CONFIG
    nodes, status = [], EXIT_OK
    executor = SingleThreadedExecutor()
    try:
        for factory in factories:
            nodes.append(factory())
            executor.add_node(nodes[-1])
        # Everything built so far (models, tables, the human model: about 180,000 objects)
        # lives as long as the process: out of the collector's sight, a full collection takes
        # microseconds instead of about 100 ms in the middle of a message.
        gc.collect()
        gc.freeze()
        while rclpy.ok() and not any(getattr(n, 'finished', False) for n in nodes):
            executor.spin_once(timeout_sec=0.1)
        status = max([getattr(n, 'exit_status', EXIT_OK) for n in nodes], default=EXIT_OK)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (DulaDebaError, ParameterException) as error:
        where = _parameter_files(sys.argv if args is None else args)
        origin = (f' (parameters from {", ".join(where)} and the command line)'
                  if where and isinstance(error, ParameterException) else '')
        rclpy.logging.get_logger('dula_deba_ros').fatal(f'configuration error: {error}{origin}')
        status = EXIT_BAD_CONFIG
    finally:
        executor.shutdown()
        for node in reversed(nodes):
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return status
