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
- SingleThreadedExecutor, not the experimental EventsExecutor: in this rclpy wheel
  EventsExecutor.spin() never runs callbacks, and with spin_once(timeout) it measured no
  faster (1 kHz timer on the 2-core project machine: 908 callbacks/s single-threaded, 924
  events; `python -m epc_ros.ros_io.node_main single|events`); the standard executor is the
  one every Jazzy user has and the one the tests exercise.
- A second signal while shutting down raises KeyboardInterrupt, so a stuck teardown still ends.
"""

from __future__ import annotations

import signal
import sys
import threading
from typing import Callable, List, Optional

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

__all__ = ['SPIN_TIMEOUT_S', 'StopRequest', 'run_node']

SPIN_TIMEOUT_S = 0.1  # s, longest a stop request waits for the executor to return


class StopRequest:
    """Set by SIGINT/SIGTERM; a second signal escalates to KeyboardInterrupt."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.signal_number: Optional[int] = None

    def handle(self, signal_number: int, _frame: object) -> None:
        """Signal handler: request a stop, or interrupt if one was already requested."""
        if self._event.is_set():
            raise KeyboardInterrupt
        self.signal_number = signal_number
        self._event.set()

    def request(self) -> None:
        """Request a stop from code (tests, a node that decides to end)."""
        self._event.set()

    @property
    def is_requested(self) -> bool:
        """Whether a stop was requested."""
        return self._event.is_set()


def install_stop_handlers(stop: StopRequest) -> None:
    """Route SIGINT and SIGTERM to `stop`, whatever disposition was inherited."""
    for signal_number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signal_number, stop.handle)


def run_node(
    node_factory: Callable[[], Node],
    args: Optional[List[str]] = None,
    *,
    stop: Optional[StopRequest] = None,
) -> int:
    """Initialise rclpy, build the node, spin until a stop is requested, and tear down.

    Args:
        node_factory: builds the node after rclpy.init (e.g. the Node subclass itself).
        args: command line for rclpy (`--ros-args ...`); None means sys.argv.
        stop: the stop request to honour; a new one, fed by SIGINT/SIGTERM, when None.

    Returns:
        The process exit status: 0 for a requested stop or an external shutdown.
    """
    stop = StopRequest() if stop is None else stop
    install_stop_handlers(stop)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except _rclpy.RCLError as err:
        # A malformed params file or --ros-args: rcl names the file and line; say it once.
        print(f'error: cannot start: {str(err).split(", at /")[0]}', file=sys.stderr)
        return 2
    node: Optional[Node] = None
    executor: Optional[SingleThreadedExecutor] = None
    try:
        try:
            node = node_factory()
        except ValueError as err:
            # Bad configuration: one clear line naming the parameter, no traceback, and
            # nothing left half-started.
            print(f'error: {err}', file=sys.stderr)
            return 2
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_requested and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        try:
            if executor is not None:
                executor.shutdown(timeout_sec=SPIN_TIMEOUT_S)
            if node is not None:
                node.destroy_node()
        except KeyboardInterrupt:
            pass
        rclpy.try_shutdown()
    return 0


def _bench(executor_name: str, duration_s: float = 2.0) -> None:  # pragma: no cover - bench
    """Print timer callbacks per second and stop latency for one executor (manual bench)."""
    import time

    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    node = Node('executor_bench')
    count = [0]
    node.create_timer(0.001, lambda: count.__setitem__(0, count[0] + 1))
    if executor_name == 'events':
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
    else:
        executor = SingleThreadedExecutor()
    executor.add_node(node)
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    print(f'{executor_name}: {count[0] / duration_s:.0f} timer callbacks/s (1 kHz timer)')
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':  # pragma: no cover - `python -m epc_ros.ros_io.node_main events`
    _bench(sys.argv[1] if len(sys.argv) > 1 else 'single')
