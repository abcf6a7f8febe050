"""The studio's browser tests: one `epc-ros studio` graph per vehicle (module scope), watched
from a test node in its ROS domain, and Debian's headless chromium driven by selenium.

Without /usr/bin/chromium, /usr/bin/chromedriver or selenium the tests skip saying why; with
CI=true that is a failure (CI installs them: make setup runs apt-get as root).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
REPO = Path(__file__).resolve().parents[2]
URL_PATTERN = re.compile(r"open (http://\S+)")
START_TIMEOUT_S = 90.0


def browser_missing() -> str | None:
    """Why no browser test can run here (None: they can)."""
    missing = [str(p) for p in (CHROMIUM, CHROMEDRIVER) if not os.access(p, os.X_OK)]
    try:
        import selenium  # noqa: F401
    except ImportError:
        missing.append("the selenium package")
    if missing:
        return (f"no browser for the studio tests: {', '.join(missing)} missing (make setup "
                "installs chromium and chromium-driver with apt-get when run as root)")
    return None


def require_browser() -> None:
    """Skip (or, under CI=true, fail) when the browser is missing."""
    reason = browser_missing()
    if reason is None:
        return
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"CI=true: {reason}", pytrace=False)
    print(reason)
    pytest.skip(reason)


class StudioRun:
    """A running `epc-ros studio`: its URL and ROS domain, and a test node watching it.

    The tool starts in the background: ``url`` waits for it, so a browser started meanwhile
    (the module's ``driver`` fixture) comes up while the graph's processes do."""

    def __init__(self, vehicle: str, run_dir: Path) -> None:
        from epc_ros.tools.child_processes import popen_tied
        from epc_ros.tools.ros_domain import claim_domain_id

        self.vehicle = vehicle
        self.run_dir = run_dir
        # A domain of its own: the studio refuses one where nodes (ours) already run.
        self.domain_id = claim_domain_id(os.getpid() + (7 if vehicle == "scooter" else 3))
        environment = dict(os.environ, ROS_DOMAIN_ID=str(self.domain_id))
        self.log = open(run_dir / "studio-tool.log", "w+b")
        self.process = popen_tied(
            [str(REPO / "tools" / "with_env.sh"), str(REPO / ".venv" / "bin" / "epc-ros"),
             "studio", "--vehicle", vehicle, "--port", "0", "--out", str(run_dir / "run")],
            stdout=self.log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            env=environment, cwd=run_dir)
        self._url: str | None = None
        self._watch: GraphWatch | None = None

    @property
    def url(self) -> str:
        """The page's URL with its token, once the studio serves it."""
        if self._url is None:
            self._url = self._wait_for_url()
        return self._url

    @property
    def watch(self) -> GraphWatch:
        """The test node, joining the domain once the studio runs (the tool refuses to start
        in a domain where nodes already are)."""
        if self._watch is None:
            self.url  # noqa: B018 - waits for the studio
            self._watch = GraphWatch(self.domain_id)
        return self._watch

    def _wait_for_url(self) -> str:
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            text = (self.run_dir / "studio-tool.log").read_text(errors="replace")
            found = URL_PATTERN.search(text)
            if found:
                return found.group(1)
            if self.process.poll() is not None:
                break
            time.sleep(0.1)
        raise RuntimeError(f"epc-ros studio did not start: {self.output()}")

    def output(self) -> str:
        return (self.run_dir / "studio-tool.log").read_text(errors="replace")

    def close(self) -> None:
        if self._watch is not None:
            self._watch.close()
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGTERM)
            try:
                self.process.wait(timeout=30.0)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait(timeout=5.0)
        self.log.close()


class GraphWatch:
    """A test node on sim time in the studio's domain, spun in a thread; keeps every message
    of the topics the tests judge, each with the sim time it arrived at."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from epc_ros_msgs.msg import ElasticState
        from geometry_msgs.msg import TwistStamped, WrenchStamped
        from nav_msgs.msg import Odometry
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from sensor_msgs.msg import Joy
        from visualization_msgs.msg import MarkerArray

        from epc_ros.ros_io.node_main import create_executor
        from epc_ros.ros_io.qos import COMMAND, LATCHED, STREAM

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node("studio_test_watch", context=self.context,
                         parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.lock = threading.Lock()
        self.messages: dict[str, list] = {}
        for topic, kind, qos in (("sim/ground_truth", Odometry, STREAM),
                                 ("epc/state", ElasticState, STREAM),
                                 ("odom", Odometry, STREAM), ("joy", Joy, STREAM),
                                 ("operator/handle_wrench", WrenchStamped, STREAM),
                                 ("cmd_vel", TwistStamped, COMMAND),
                                 ("sim/obstacles", MarkerArray, LATCHED)):
            self.messages[topic] = []
            self.node.create_subscription(kind, topic, self._keeper(topic), qos)
        # The nodes' own executor (rclpy's EventsExecutor): the watch keeps up with seven
        # topics at a fraction of the SingleThreadedExecutor's CPU, left to the browser.
        self.executor = create_executor(context=self.context)
        self.executor.add_node(self.node)
        self._stopping = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()
        # Matched: from the first state and ground truth on, the reliable topics lose nothing.
        self.wait_for(lambda: self.latest("epc/state") is not None
                      and self.latest("sim/ground_truth") is not None,
                      what="the watch's first /epc/state and /sim/ground_truth")

    def _keeper(self, topic: str):
        def keep(message) -> None:
            with self.lock:
                self.messages[topic].append((self.now_ns(), message))
        return keep

    def _spin(self) -> None:
        while not self._stopping:
            self.executor.spin_once(timeout_sec=0.05)

    def now_ns(self) -> int:
        """The sim time (ns) as the test node's clock has it."""
        return self.node.get_clock().now().nanoseconds

    def since(self, topic: str, start_ns: int = 0) -> list:
        """(arrival sim ns, message) of ``topic`` that arrived at or after ``start_ns``."""
        with self.lock:
            return [(t, m) for t, m in self.messages[topic] if t >= start_ns]

    def latest(self, topic: str):
        with self.lock:
            return self.messages[topic][-1][1] if self.messages[topic] else None

    def wait_for(self, condition, *, timeout_s: float = 15.0, what: str = "") -> None:
        """Poll ``condition()`` until true; fail naming ``what`` after ``timeout_s`` (wall)."""
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                pytest.fail(f"timed out after {timeout_s:g} s waiting for {what}; "
                            f"{self.describe()}")
            time.sleep(0.02)

    def describe(self) -> str:
        """The newest controller state and true pose, for a failure message."""
        state, truth = self.latest("epc/state"), self.latest("sim/ground_truth")
        parts = []
        if state is not None:
            parts.append(f"epc/state mode {state.mode} reason {state.reason_code} "
                         f"{state.fault_reason!r} s {state.s:.3f} y {state.y:.3f} "
                         f"alpha {state.alpha_translation:.3f} speed {state.speed:.3f}")
        if truth is not None:
            p = truth.pose.pose.position
            parts.append(f"truth x {p.x:.4f} y {p.y:.4f} vx {truth.twist.twist.linear.x:.3f}")
        joy = self.latest("joy")
        if joy is not None:
            parts.append(f"joy {list(joy.axes)} {list(joy.buttons)}")
        return "; ".join(parts)

    def wait_sim(self, duration_s: float, *, timeout_s: float = 20.0) -> None:
        """Wait until ``duration_s`` of sim time has passed (the plant's clock, not ours)."""
        end = self.now_ns() + int(duration_s * 1e9)
        self.wait_for(lambda: self.now_ns() >= end, timeout_s=timeout_s,
                      what=f"{duration_s} s of sim time")

    def parameter(self, node: str, name: str):
        from helpers.graph import get_parameter_values, parameter_value
        return parameter_value(get_parameter_values(self._client_node(), f"/{node}",
                                                    [name])[0])

    def _client_node(self):
        from rclpy.node import Node
        if not hasattr(self, "_clients_node"):
            self._clients_node = Node("studio_test_client", context=self.context)
        return self._clients_node

    def set_parameter(self, node: str, name: str, value):
        """Ask ``node`` to set one parameter; its SetParametersResult."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter

        client_node = self._client_node()
        client = client_node.create_client(SetParameters, f"/{node}/set_parameters")
        try:
            assert client.wait_for_service(timeout_sec=10.0)
            future = client.call_async(SetParameters.Request(
                parameters=[Parameter(name, value=value).to_parameter_msg()]))
            executor = SingleThreadedExecutor(context=self.context)
            executor.add_node(client_node)
            executor.spin_until_future_complete(future, timeout_sec=10.0)
            executor.remove_node(client_node)
            executor.shutdown()
            return future.result().results[0]
        finally:
            client_node.destroy_client(client)

    def close(self) -> None:
        self._stopping = True
        self.thread.join(timeout=2.0)
        self.executor.shutdown()
        self.context.try_shutdown()


def start_browser(*, init_script: str | None = None):
    """Headless Debian chromium through its chromedriver (selenium), optionally with a script
    evaluated in every new document before the page's own."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for argument in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
                     "--disable-gpu", "--window-size=1280,800", "--disable-extensions",
                     "--no-first-run", "--disable-background-networking",
                     # Timers at full rate in a headless, never-focused window.
                     "--disable-background-timer-throttling",
                     "--disable-renderer-backgrounding",
                     "--disable-backgrounding-occluded-windows"):
        options.add_argument(argument)
    driver = webdriver.Chrome(service=Service(executable_path=str(CHROMEDRIVER)),
                              options=options)
    driver.set_script_timeout(10)
    if init_script:
        driver.execute_cdp_cmd("Page.addScriptToEvaluateOnNewDocument", {"source": init_script})
    return driver


def open_page(driver, url: str) -> None:
    """Load the studio page (leaving any previous one: its socket closes) and wait until it
    holds the controls (the previous page's close may reach the studio a moment later: the
    new one is then a viewer, and is loaded again)."""
    deadline = time.monotonic() + 20.0
    while True:
        driver.get("about:blank")
        driver.get(url)
        role = None
        while role is None and time.monotonic() < deadline:
            role = driver.execute_script("return window.studio && window.studio.role")
            time.sleep(0.05)
        if role == "driver":
            return
        if time.monotonic() > deadline:
            pytest.fail(f"the page did not get the controls (role {role!r})")
        time.sleep(0.3)


def studio_run(vehicle: str, tmp_path_factory):
    """A StudioRun for a module fixture, closed afterwards."""
    run = StudioRun(vehicle, tmp_path_factory.mktemp(f"studio_{vehicle}"))
    try:
        yield run
    finally:
        run.close()
