"""The fuzz tests' hypothesis profile: fixed example counts, no deadline, derandomized.

The profile is registered here and applied per test (``@FUZZ`` from
``settings.get_profile(PROFILE)``), not loaded globally, so the property tests elsewhere in the
suite keep their own settings. ``EPC_ROS_FUZZ_EXAMPLES=5000 pytest test/fuzz`` runs longer (a
test that runs a fraction of the default runs that fraction of this); ``EPC_ROS_FUZZ_RANDOM=1``
drops derandomization, so each run looks somewhere new (a failure prints its reproduce blob).
"""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings

PROFILE = "epc_ros_fuzz"
DEFAULT_EXAMPLES = 100
"""Examples per fuzz test in CI: the whole test/fuzz run stays near 20 s on the 2-core VM."""


def fuzz_examples() -> int:
    """Examples per test: EPC_ROS_FUZZ_EXAMPLES, else the CI default."""
    text = os.environ.get("EPC_ROS_FUZZ_EXAMPLES", "")
    if not text:
        return DEFAULT_EXAMPLES
    try:
        count = int(text)
    except ValueError as err:
        raise ValueError(f"EPC_ROS_FUZZ_EXAMPLES must be an integer, got {text!r}") from err
    if count < 1:
        raise ValueError(f"EPC_ROS_FUZZ_EXAMPLES must be >= 1, got {count}")
    return count


settings.register_profile(
    PROFILE,
    max_examples=fuzz_examples(),
    deadline=None,
    # Reproducible in CI: the same examples every run, no example database between runs.
    derandomize=os.environ.get("EPC_ROS_FUZZ_RANDOM", "") in ("", "0"),
    database=None,
    print_blob=True,
    # One node serves all of a test's examples on purpose (its state carries over, as a
    # live node's does), so a function-scoped fixture under @given is intended here.
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                           HealthCheck.data_too_large],
)


# -- in-process nodes ----------------------------------------------------------------------

class NodeUnderFuzz:
    """One node, on sim time set by the test, whose publications are captured, not sent.

    Callbacks are called directly (no executor, no DDS hop), so thousands of messages cost
    milliseconds; ``published`` holds every ``(topic, message)`` the node published.
    """

    EXAMPLE_GAP_NS = 1_000 * 1_000_000_000
    """Sim time between two examples (1000 s): what a stamp-checking node remembers of the
    last example (stamps, filters' age) is then long stale, so each example starts afresh."""

    def __init__(self, node, published: list) -> None:
        self.node = node
        self.published = published
        self.now_ns = 0

    def begin_example(self) -> int:
        """Jump the clock EXAMPLE_GAP_NS ahead, drop captured messages; the new now (ns)."""
        self.published.clear()
        self.advance(self.EXAMPLE_GAP_NS)
        return self.now_ns

    def advance(self, step_ns: int) -> int:
        """Move the sim clock ``step_ns`` ahead; the new now (ns)."""
        self.set_time(self.now_ns + int(step_ns))
        return self.now_ns

    def set_time(self, time_ns: int) -> None:
        """The node clock's sim time (ns), as a /clock message would set it."""
        from rclpy.time import Time

        self.now_ns = int(time_ns)
        self.node.get_clock().set_ros_time_override(Time(nanoseconds=self.now_ns))
        assert self.node.get_clock().now().nanoseconds == self.now_ns

    def take(self, topic: str) -> list:
        """The messages published on ``topic`` since the last take (any topic suffix)."""
        taken = [message for name, message in self.published if name.endswith(topic)]
        self.published[:] = [item for item in self.published if not item[0].endswith(topic)]
        return taken

    def diagnostics(self, publish) -> dict[str, str]:
        """Call the node's diagnostics publisher; its one status's values by key."""
        self.take("/diagnostics")
        publish()
        arrays = self.take("/diagnostics")
        assert len(arrays) == 1, arrays
        return {value.key: value.value for value in arrays[0].status[0].values}


class CapturingPublisher:
    """A node's real publisher whose ``publish`` records ``(topic, message)`` instead of
    sending; everything else (topic_name, subscription counts...) is the real one's."""

    def __init__(self, publisher, published: list) -> None:
        self._publisher = publisher
        self._published = published

    def publish(self, message) -> None:
        self._published.append((self._publisher.topic_name, message))

    def __getattr__(self, name: str):
        return getattr(self._publisher, name)


def capturing(node_class, published: list):
    """A subclass of ``node_class`` whose publishers capture into ``published``: the node's
    own ``create_publisher``, overridden, so no rclpy code is patched."""

    class Capturing(node_class):
        def create_publisher(self, *args, **kwargs):
            return CapturingPublisher(super().create_publisher(*args, **kwargs), published)

    Capturing.__name__ = Capturing.__qualname__ = f"Capturing{node_class.__name__}"
    return Capturing


@pytest.fixture
def node_under_fuzz(rclpy_context):
    """``make(NodeClass, **parameters) -> NodeUnderFuzz``: the node in this test's context.

    Every node is built with use_sim_time (the test sets the clock) and ``parameters`` as
    overrides; its publishers record what it publishes (:func:`capturing`).
    """
    from rclpy.parameter import Parameter

    published: list = []
    nodes = []

    def make(node_class, **parameters):
        overrides = [Parameter("use_sim_time", value=True)] + [
            Parameter(name, value=value) for name, value in parameters.items()]
        node = capturing(node_class, published)(context=rclpy_context,
                                                parameter_overrides=overrides)
        nodes.append(node)
        fuzzed = NodeUnderFuzz(node, published)
        fuzzed.set_time(1_000_000_000)
        return fuzzed

    yield make
    for node in nodes:
        node.destroy_node()
