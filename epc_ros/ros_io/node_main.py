"""The main() of every node: init, spin until SIGINT or SIGTERM, shut down promptly and quietly.

Why it is written this way:

- `with rclpy.init(args=args):` is the idiom of newer rclpy; Jazzy's rclpy 7.1 returns None from
  init(), so the context is shut down in a `finally` instead (same effect, works on both).
- rclpy's own signal handlers are replaced (SignalHandlerOptions.NO) by explicit
  `signal.signal(SIGINT/SIGTERM, ...)` handlers: a process started in the background by a
  non-interactive shell inherits SIGINT *ignored*, and Python then never raises
  KeyboardInterrupt; an explicit handler restores it. The handler only sets an event.
- The node spins with `spin_once(timeout_sec=SPIN_TIMEOUT_S)` in a loop that checks the event, so
  shutdown takes at most one timeout plus the callback in progress (well under 2 s), even when
  rclpy's wait set is not woken by the signal.
- Every node spins rclpy's EventsExecutor (C++) except the recorder, which asks for the
  SingleThreadedExecutor (``run_node(..., executor='single')``). The EventsExecutor takes a
  delivery without a wait set rebuilt in Python (~30 us of CPU per spin for a node with five
  subscriptions instead of 150-230 us on the 2-core project machine) and its C++ timer
  thread wakes a 1 kHz timer more punctually (bench/control_rate.py). Measured in one window
  (bench/lockstep.py, separate processes): 11.9 ms per lockstep step at 100 Hz against
  15.2 ms with SingleThreadedExecutors, 10.4 against 15.1 ms at 1 kHz, no stall in 20 runs;
  the realtime studio graph at 50 Hz: driver 19 -> 9 %, plant 29 -> 16 %, odometry 22 ->
  15 % of a core. Its spin() never runs callbacks in this rclpy wheel and it does not stop on
  SIGTERM by itself, so it is only ever driven by spin_once(timeout) from this loop, which
  checks the stop request. A subscription callback taking ``(message, message_info)`` fails
  on it ("SystemError: null argument to internal routine"): the recorder's do (receive
  time, sequence number). ``EPC_ROS_EXECUTOR=events|single`` overrides the choice for every
  node. A composed process (``epc_ros.nodes.composed``, :func:`run_nodes`) makes the same
  choice per node.
- :class:`DeadlineSchedule` is for a node whose timer must keep a rate the way a plain loop
  sleeping to absolute deadlines does: an rcl timer that wakes late skips every period it
  missed (on a loaded 2-core machine 10-30 % of the ticks at 1 kHz); the schedule tells the
  callback how many deadlines have passed, so a late tick is run late instead of lost.
- A second signal while shutting down raises KeyboardInterrupt, so a stuck teardown still ends;
  one within REPEAT_SIGNAL_S of the first is the same request (Ctrl-C under `ros2 launch`
  reaches each node twice: from the terminal and forwarded by launch). Once torn down,
  SIGINT is ignored for the interpreter's exit (see the end of :func:`run_nodes`).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.time_source import CLOCK_TOPIC, TimeSource
from rosgraph_msgs.msg import Clock

from epc_ros.ros_io.parameters import remember_arguments

__all__ = ["EXECUTOR_ENV", "SPIN_TIMEOUT_S", "DeadlineSchedule", "StopRequest",
           "DEFAULT_EXECUTOR", "create_executor", "run_node", "run_nodes"]

SPIN_TIMEOUT_S = 0.1  # s, longest a stop request waits for the executor to return
EXECUTOR_ENV = "EPC_ROS_EXECUTOR"
"""Environment variable that overrides every node's executor: ``events`` or ``single``."""
EXECUTOR_NAMES = ("events", "single")
DEFAULT_EXECUTOR = "events"
"""Every node's executor unless it asks for another (the recorder: ``single``)."""


REPEAT_SIGNAL_S = 1.0
"""A signal this soon (s, monotonic) after the one that requested the stop repeats it."""


class StopRequest:
    """Set by SIGINT/SIGTERM; a later signal escalates to KeyboardInterrupt."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.signal_number: int | None = None
        self._signalled_at: float | None = None

    def handle(self, signal_number: int, _frame: object) -> None:
        """Signal handler: request a stop, or interrupt if one was already requested (and
        this signal is not the same request arriving twice, within REPEAT_SIGNAL_S)."""
        now = time.monotonic()
        if self._event.is_set():
            if self._signalled_at is not None and now - self._signalled_at < REPEAT_SIGNAL_S:
                return
            raise KeyboardInterrupt
        self.signal_number = signal_number
        self._signalled_at = now
        self._event.set()

    def request(self) -> None:
        """Request a stop from code (tests, a node that decides to end)."""
        self._event.set()

    def wait(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for a stop request; whether one was made."""
        return self._event.wait(timeout_s)

    @property
    def is_requested(self) -> bool:
        """Whether a stop was requested."""
        return self._event.is_set()


class DeadlineSchedule:
    """Absolute deadlines ``start + k * period_ns`` on one clock: how many are due now.

    ``due(now_ns)`` counts the deadlines passed since the previous call, a deadline counting
    as passed from half a period before it (so a timer waking a little early or late, around
    the same deadlines, gets exactly one per period). When more than ``max_lag_ns`` worth are
    due (a stall of the machine), the schedule restarts at now (one due, ``restarts`` + 1)
    instead of asking for a burst; also when the clock goes backwards.
    """

    def __init__(self, period_ns: int, *, max_lag_ns: int = 100_000_000) -> None:
        if period_ns <= 0:
            raise ValueError(f"period_ns must be > 0, got {period_ns!r}")
        self.period_ns = int(period_ns)
        self.max_lag_ns = int(max_lag_ns)
        self.restarts = 0
        self._start_ns: int | None = None
        self._counted = 0

    def set_period(self, period_ns: int) -> None:
        """A new period; the schedule restarts at the next call."""
        if period_ns <= 0:
            raise ValueError(f"period_ns must be > 0, got {period_ns!r}")
        self.period_ns = int(period_ns)
        self._start_ns = None

    def due(self, now_ns: int) -> int:
        """Deadlines passed since the previous call (>= 0; 1 on the first call)."""
        if self._start_ns is None or now_ns < self._start_ns:
            self._start_ns, self._counted = now_ns, 0
        passed = (now_ns - self._start_ns + self.period_ns // 2) // self.period_ns + 1
        due = passed - self._counted
        if due * self.period_ns > self.max_lag_ns:
            self.restarts += 1
            self._start_ns, passed, due = now_ns, 1, 1
        self._counted = passed
        return due


def resolved_executor_name(name: str = DEFAULT_EXECUTOR) -> str:
    """The executor a node asking for ``name`` gets: $EPC_ROS_EXECUTOR's if set."""
    return os.environ.get(EXECUTOR_ENV, "") or name


def create_executor(name: str = DEFAULT_EXECUTOR, **kwargs) -> Executor:
    """$EPC_ROS_EXECUTOR's executor if set, else ``name``: ``single`` or ``events``.

    Raises:
        ValueError: for any other name.
    """
    name = resolved_executor_name(name)
    if name == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(**kwargs)
    if name == "single":
        return SingleThreadedExecutor(**kwargs)
    raise ValueError(f"{EXECUTOR_ENV} must be one of {EXECUTOR_NAMES}, got {name!r}")


def install_stop_handlers(stop: StopRequest) -> None:
    """Route SIGINT and SIGTERM to `stop`, whatever disposition was inherited."""
    for signal_number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signal_number, stop.handle)


def spin_until_stopped(executor: Executor, stop: StopRequest) -> None:
    """Spin until a stop is requested (or rclpy shuts down)."""
    while not stop.is_requested and rclpy.ok():
        executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)


def run_node(
    node_factory: Callable[[], Node],
    args: list[str] | None = None,
    *,
    stop: StopRequest | None = None,
    executor: str = DEFAULT_EXECUTOR,
) -> int:
    """Initialise rclpy, build the node, spin until a stop is requested, and tear down.

    Args:
        node_factory: builds the node after rclpy.init (e.g. the Node subclass itself).
        args: command line for rclpy (`--ros-args ...`); None means sys.argv.
        stop: the stop request to honour; a new one, fed by SIGINT/SIGTERM, when None.
        executor: ``single`` or ``events`` (see the module docstring); $EPC_ROS_EXECUTOR
            overrides it.

    Returns:
        The process exit status: 0 for a requested stop or an external shutdown, 2 for a bad
        configuration (a parameter or $EPC_ROS_EXECUTOR).
    """
    return run_nodes([node_factory], args, stop=stop, executor=executor)


def run_nodes(
    node_factories: Sequence[Callable[[], Node]],
    args: list[str] | None = None,
    *,
    stop: StopRequest | None = None,
    executor: str | Sequence[str] = DEFAULT_EXECUTOR,
) -> int:
    """:func:`run_node` for several nodes in one process (``epc_ros.nodes.composed``).

    The nodes that ask for the EventsExecutor share one, spun in one thread, as ROS
    composition's ``component_container`` spins its nodes; each node that asks for the
    SingleThreadedExecutor (the recorder) gets one of its own in a thread of its own, as
    ``component_container_isolated`` does. Why: the EventsExecutor dispatches from a C++ event
    queue, so sharing it costs nothing per delivery, and one thread instead of six saves the
    GIL hand-overs and thread wake-ups of every delivery of a lockstep chain (bench/lockstep.py,
    the default scenario composed: 4.2 ms per step with a thread per node, 2.6 ms shared). A
    shared SingleThreadedExecutor would rebuild one wait set of every node's entities in
    Python for each delivery (~60-90 ms per step of seven nodes). Built in the given order,
    destroyed in the reverse order (a node built first, e.g. the recorder, goes after every
    node it hears).

    Every node reads its own parameters from the params files in ``args`` (a file's blocks
    are keyed by node name); a bad configuration of any node stops all of them (exit 2), and
    the nodes already built are destroyed.
    """
    stop = StopRequest() if stop is None else stop
    install_stop_handlers(stop)
    remember_arguments(args)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except _rclpy.RCLError as err:
        # A malformed params file or --ros-args: rcl names the file and line; say it once.
        print(f'error: cannot start: {str(err).split(", at /")[0]}', file=sys.stderr)
        return 2
    nodes: list[Node] = []
    node_executors: list[Executor] = []  # each node's, in build order
    threads: list[threading.Thread] = []
    failed: list[BaseException] = []
    try:
        try:
            names = [executor] * len(node_factories) if isinstance(executor, str) else executor
            shared_events: Executor | None = None
            for factory, name in zip(node_factories, names, strict=True):
                if resolved_executor_name(name) != "events":
                    node_executors.append(create_executor(name))
                else:
                    if shared_events is None:
                        shared_events = create_executor(name)
                    node_executors.append(shared_events)
                nodes.append(factory())
        except ValueError as err:
            # Bad configuration: one clear line naming the parameter, no traceback, and
            # nothing left half-started.
            print(f"error: {err}", file=sys.stderr)
            return 2
        if shared_events is not None:
            share_sim_time(nodes, host=[node for node, spinner in zip(nodes, node_executors)
                                        if spinner is shared_events])
        for node, spinner in zip(nodes, node_executors, strict=True):
            spinner.add_node(node)
        spinners = _distinct(node_executors)
        if len(nodes) == 1:
            spin_until_stopped(spinners[0], stop)
        else:
            threads = [threading.Thread(target=_spin_in_thread, args=(spinner, stop, failed),
                                        name=f"spin-{index}", daemon=True)
                       for index, spinner in enumerate(spinners)]
            for thread in threads:
                thread.start()
            # The main thread only waits (signal handlers run here); a node's callback that
            # raised ends its thread, which stops the others too.
            while not stop.is_requested and rclpy.ok() and all(t.is_alive() for t in threads):
                stop.wait(SPIN_TIMEOUT_S)
            stop.request()
    except (KeyboardInterrupt, ExternalShutdownException):
        stop.request()
    finally:
        try:
            for thread in threads:
                thread.join()
            for spinner in _distinct(node_executors):
                spinner.shutdown(timeout_sec=SPIN_TIMEOUT_S)
            for node in reversed(nodes):
                node.destroy_node()
        except KeyboardInterrupt:
            pass
        rclpy.try_shutdown()
        # Torn down: the interpreter's exit is left, during which Python resets its signal
        # handlers to the default, and a late copy of the stop signal then killed the process
        # (`ros2 launch` forwards the terminal's Ctrl-C: "process has died [... exit code
        # -2]", no traceback). SIGTERM keeps its default: a hung exit still ends.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return 1 if failed else 0


def share_sim_time(nodes: Sequence[Node], *, host: Sequence[Node]) -> TimeSource | None:
    """One /clock subscription for the nodes of one process that are on sim time.

    A time source of the process's own, subscribed once (on the first node of ``host`` on sim
    time: one spun by the shared EventsExecutor, so that /clock never waits behind the
    recorder's coalescing; rclpy's /clock QoS), sets every such node's clock, and the nodes'
    own /clock subscriptions go: one delivery per /clock message in the process instead of
    one per node (four fewer each step of a composed lockstep graph). Each node keeps its own
    time source and its ``use_sim_time`` parameter: set false, that node's clock runs on
    system time; set true again, its time source subscribes again (the shared one still sets
    it: the same time).
    Returns the shared time source (None: fewer than two nodes on sim time).
    """
    on_sim_time = [node for node in nodes if node.get_parameter("use_sim_time").value]
    hosts = [node for node in host if node in on_sim_time]
    if len(on_sim_time) < 2 or not hosts:
        return None
    shared = TimeSource()  # no node: its own parameter never turns it off
    shared.ros_time_is_active = True
    hosts[0].create_subscription(
        Clock, CLOCK_TOPIC, shared.clock_callback,
        QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    for node in on_sim_time:
        # rclpy keeps a node's TimeSource private (Node._time_source): its subscription is
        # what its ros_time_is_active setter destroys and its _subscribe_to_clock_topic makes.
        own = node._time_source
        if own._clock_sub is not None:
            node.destroy_subscription(own._clock_sub)
            own._clock_sub = None
        shared.attach_clock(node.get_clock())
    return shared


def _distinct(executors: list[Executor]) -> list[Executor]:
    """Each executor once, in first-use order (nodes sharing one list it once)."""
    return list(dict.fromkeys(executors))


def _spin_in_thread(spinner: Executor, stop: StopRequest, failed: list) -> None:
    """A composed node's spin: a callback that raises is reported (traceback on stderr) and
    stops every node, and the process then exits 1, as a lone node's would."""
    try:
        spin_until_stopped(spinner, stop)
    except ExternalShutdownException:
        pass
    except BaseException as err:  # noqa: BLE001 - reported, then the whole process stops
        import traceback
        traceback.print_exc()
        failed.append(err)
        stop.request()
