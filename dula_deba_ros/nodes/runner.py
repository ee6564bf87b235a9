"""What every node of the package shares: parameter declaration, the main loop, time stamps.

Every node module's ``main()`` is ``run_nodes([NodeClass])``: init, spin a
:class:`~rclpy.executors.SingleThreadedExecutor`, and on Ctrl-C (SIGINT), SIGTERM or an
external shutdown (``ExternalShutdownException``) close and destroy the nodes and shut rclpy
down with exit status 0. The signals are the runner's own, not rclpy's: rclpy's handlers shut
the context down from a thread of their own while this thread may be inside a wait or a
callback (a CI run saw a monitor end with SIGSEGV at such a stop). Here a signal only asks the
loop to end: the callback running then finishes, and the shutdown runs in order on this thread
(executor, ``close()``, nodes, context). A second signal while closing stops at once (exit
status 130: a close that hangs can still be interrupted).

A configuration error at start-up (a bad parameter value, a bad model
file: a :class:`~dula_deba_ros.exceptions.DulaDebaError` or a ``ParameterException`` raised
while the nodes are built) is logged as one FATAL line and gives exit status 2, as the
``dula-deba`` command's bad input does.

Once the nodes spin, an error is not a configuration error. A bad message is the node's to
report (its callback catches the package's error, publishes or logs it, and goes on). Any
exception that still escapes a callback into the executor is a bug: it is logged at ERROR with
its traceback (each distinct error in full once, repeats at most every
:data:`CALLBACK_ERROR_THROTTLE_S` with a count), and the node stays up. A node beside a robot
that stops at its first unforeseen message gives no feedback at all; one that logs and goes on
keeps scoring the messages that work. A node may end the run
itself (a bag that has played): it sets its ``finished`` attribute, and its ``exit_status``
attribute, if any, becomes the process's. A node's ``close()`` (stop and join its threads) is
called before it is destroyed.

A node that only shows the newest data at a fixed rate (the dashboard) sets a
``spin_period_s`` attribute. Where every node of the process sets one, the executor wakes once
per (shortest) period instead of once per message and runs every callback ready then (the
subscriptions keep the newest message: depth 1); beside any other node it spins per message as
usual, so the period never slows a node that did not ask for it. The wake-ups are on the
multiples of the period of ``time.monotonic()``, the grid the dashboard's server paces its
frames on (:func:`dula_deba_ros.dashboard.server.slot_wait`).
"""
import contextlib
from dataclasses import dataclass
import gc
import re
import signal
import sys
import time
import traceback
from typing import Callable, Optional, Sequence

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor, TimeoutException
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from dula_deba_ros.exceptions import ConfigError, DulaDebaError

EXIT_OK = 0
EXIT_BAD_CONFIG = 2
EXIT_INTERRUPTED = 130  # a second SIGINT or SIGTERM while the nodes close (as a shell gives)
# At most one log per this many seconds for an error that escaped a callback before.
CALLBACK_ERROR_THROTTLE_S = 10.0
# The newest message kept for late subscribers (descriptions, suggested postures).
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


@dataclass(frozen=True)
class ParameterSpec:
    """One declared parameter, and the rules its value must keep (checked by :func:`declare`).

    Attributes:
        name: Parameter name, dotted for groups (``task.load_kg``).
        default: Default value: bool, int, float, str, or a list of str (``list_of_str``).
        description: What it is, with its unit.
        read_only: Set only at start-up (changing it would need the node rebuilt).
        list_of_str: The default is a (possibly empty) list of strings.
        required: The value must not be empty.
        above: The value must be greater than this (NaN is not).
        at_least: The value must be at least this (NaN is not).
        at_most: The value must be at most this (NaN is not).
        choices: The value must be one of these.
        check: A function of the value that raises a package error for a bad one: a
            ``ConfigError`` as it is (it names the parameter), any other prefixed with the
            parameter's name.
    """

    name: str
    default: object
    description: str
    read_only: bool = False
    list_of_str: bool = False
    required: bool = False
    above: Optional[float] = None
    at_least: Optional[float] = None
    at_most: Optional[float] = None
    choices: tuple = ()
    check: Optional[Callable] = None

    def validate(self, value) -> None:
        """Refuse ``value`` if it breaks one of the rules.

        Raises:
            ConfigError: The value breaks a rule; the message names the parameter.
        """
        name = self.name
        if self.required and not value:
            raise ConfigError(f'parameter {name} is required: {self.description}')
        if self.above is not None and not value > self.above:
            raise ConfigError(f'parameter {name} must be > {self.above:g}, got {value}')
        if self.at_least is not None and not value >= self.at_least:
            raise ConfigError(f'parameter {name} must be >= {self.at_least:g}, got {value}')
        if self.at_most is not None and not value <= self.at_most:
            raise ConfigError(f'parameter {name} must be <= {self.at_most:g}, got {value}')
        if self.choices and value not in self.choices:
            raise ConfigError(f'parameter {name} must be one of {self.choices}, got {value!r}')
        if self.check is not None:
            try:
                self.check(value)
            except ConfigError:
                raise
            except DulaDebaError as error:
                raise ConfigError(f'parameter {name}: {error}') from None


def declare(node, specs: Sequence[ParameterSpec]) -> dict:
    """Declare ``specs`` on ``node`` and return their values (overrides applied, validated).

    Returns:
        Parameter name to value; a string list parameter that is unset reads as ``[]``.

    Raises:
        ConfigError: A value breaks its spec's rules (:meth:`ParameterSpec.validate`).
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
    validate(specs, values)
    return values


def validate(specs: Sequence[ParameterSpec], values: dict) -> None:
    """Check ``values`` (parameter name to value) against the rules of ``specs``.

    Raises:
        ConfigError: A value breaks its spec's rules; the message names the parameter.
    """
    for spec in specs:
        spec.validate(values[spec.name])


def updated(values: dict, parameters) -> dict:
    """A copy of ``values`` with ``parameters`` (rclpy Parameters being set) applied.

    String lists read as lists, as :func:`declare` returns them.
    """
    out = dict(values)
    out.update({p.name: (list(p.value) if p.value is not None
                         and p.type_ == Parameter.Type.STRING_ARRAY else p.value)
                for p in parameters})
    return out


def accept_changes(node, values: dict, check: Callable, apply: Callable) -> None:
    """Let ``node``'s parameters (now ``values``) change only where ``check`` accepts them.

    ``check(values)`` gets the values a change would give and returns what the node builds of
    them, or raises a package error: the change is refused with its message as the reason.
    ``apply(values, built)`` runs once rclpy has set them.
    """
    now, pending = [values], []

    def on_set(parameters) -> SetParametersResult:
        changed = updated(now[0], parameters)
        try:
            pending[:] = [(changed, check(changed))]
        except DulaDebaError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def after_set(parameters) -> None:
        if pending:
            now[0], built = pending.pop()
            apply(now[0], built)

    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(after_set)


def stamp_ns(stamp) -> int:
    """A header stamp (``builtin_interfaces/Time``) as integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def sensor_data_qos(depth: int) -> QoSProfile:
    """The sensor-data QoS (best effort, volatile, keep-last) of ``depth``, as rclpy's."""
    return QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE,
                      history=HistoryPolicy.KEEP_LAST, depth=depth)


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
            (:func:`dula_deba_ros.threads.limited_threads`).

    Returns:
        The exit status: 0 after Ctrl-C, SIGTERM or an external shutdown, 2 on a
        configuration error, 130 after a second signal while closing.
    """
    if one_math_thread:
        from dula_deba_ros.threads import limited_threads
        with limited_threads(1):
            return run_nodes(factories, args)
    with _stop_signals() as stop:
        try:
            return _run(factories, args, stop)
        except KeyboardInterrupt:  # a second signal while closing: stop now
            return EXIT_INTERRUPTED


@contextlib.contextmanager
def _stop_signals():
    """SIGINT and SIGTERM ask the loop to end (a list that is no longer empty); then restored."""
    asked = []

    def ask(signum, _frame):
        if asked:
            raise KeyboardInterrupt
        asked.append(signum)

    previous = {s: signal.signal(s, ask) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield asked
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def _run(factories: Sequence[Callable], args: Optional[Sequence[str]], stop: list) -> int:
    """:func:`run_nodes` with the stop signals set: the loop ends once ``stop`` is not empty."""
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as error:
        # rcl's own parse errors (a missing or malformed --params-file, a bad --ros-args):
        # the message names the file; the C source locations after it are of no use here.
        reason = re.sub(r'(, at /\S+:\d+)+', '', str(error)).strip()
        rclpy.logging.get_logger('dula_deba_ros').fatal(f'cannot start: {reason}')
        return EXIT_BAD_CONFIG
    nodes, status = [], EXIT_OK
    executor = SingleThreadedExecutor()
    try:
        try:
            for factory in factories:
                nodes.append(factory())
                executor.add_node(nodes[-1])
        except (DulaDebaError, ParameterException) as error:
            where = _parameter_files(sys.argv if args is None else args)
            origin = (f' (parameters from {", ".join(where)} and the command line)'
                      if where and isinstance(error, ParameterException) else '')
            rclpy.logging.get_logger('dula_deba_ros').fatal(
                f'configuration error: {error}{origin}')
            return EXIT_BAD_CONFIG
        # Everything built so far (models, tables, the human model: about 180,000 objects)
        # lives as long as the process: out of the collector's sight, a full collection takes
        # microseconds instead of about 100 ms in the middle of a message.
        gc.collect()
        gc.freeze()
        errors = CallbackErrors(nodes[0].get_logger() if nodes else
                                rclpy.logging.get_logger('dula_deba_ros'))
        periods = [getattr(n, 'spin_period_s', 0) for n in nodes]
        period_s = min(periods) if periods and all(periods) else 0.0
        next_s = time.monotonic() // period_s * period_s if period_s else 0.0
        while (rclpy.ok() and not stop
               and not any(getattr(n, 'finished', False) for n in nodes)):
            try:
                if not period_s:
                    executor.spin_once(timeout_sec=0.1)
                    continue
                spin_ready(executor)
                next_s += period_s
                now = time.monotonic()
                if next_s > now:
                    time.sleep(next_s - now)
                else:  # fell behind: back on the grid from now on, no burst to catch up
                    next_s = now // period_s * period_s
            except (KeyboardInterrupt, ExternalShutdownException):
                raise
            except Exception as error:  # noqa: B902 (the callback boundary: log, stay up)
                errors.report(error)
        if not stop:
            status = max([getattr(n, 'exit_status', EXIT_OK) for n in nodes], default=EXIT_OK)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        for node in reversed(nodes):
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return status


def spin_ready(executor) -> int:
    """Run every callback of ``executor`` that is ready now, without waiting; return how many."""
    count = 0
    while True:
        try:
            handler, _, _ = executor.wait_for_ready_callbacks(timeout_sec=0.0)
        except TimeoutException:
            return count
        handler()
        count += 1
        handler.result()  # raises what the callback raised


class CallbackErrors:
    """Logs the exceptions that escape callbacks: tracebacks, throttled per distinct error.

    Args:
        logger: An rclpy logger.
        throttle_s: Seconds between two logs of the same error (type and raising line).
    """

    def __init__(self, logger, throttle_s: float = CALLBACK_ERROR_THROTTLE_S):
        """Start with no error seen."""
        self._logger = logger
        self._throttle_s = throttle_s
        self._seen = {}  # (type, file, line) -> [last log time s, repeats since]
        self.count = 0

    def report(self, error: BaseException) -> None:
        """Log ``error`` with its traceback unless the same one was logged just before."""
        self.count += 1
        frames = traceback.extract_tb(error.__traceback__)
        where = (frames[-1].filename, frames[-1].lineno) if frames else ('', 0)
        key = (type(error).__name__, *where)
        now = time.monotonic()
        seen = self._seen.get(key)
        if seen is not None and now - seen[0] < self._throttle_s:
            seen[1] += 1
            return
        repeats = f' ({seen[1]} more since the last log)' if seen and seen[1] else ''
        self._seen[key] = [now, 0]
        text = ''.join(traceback.format_exception(type(error), error, error.__traceback__))
        self._logger.error(f'unexpected error in a callback ({self.count} so far){repeats}; '
                           f'the node goes on:\n{text.rstrip()}')
