"""The studio in a real headless browser, wheelchair: drive, elastic push, settings, Abort and
Reset, a closed page, refused sockets and messages, the Gamepad API (issue 19 (1)-(7)).

One studio graph for the module (its fixture); each test starts from a Reset to the start
pose and Start. Judged on the graph's own messages: ground truth, epc/state, odom, joy and
cmd_vel, with the sim time each arrived at; never on wall-clock sleeps.
"""

from __future__ import annotations

import http.server
import threading

import pytest

pytest.importorskip("rclpy")

from helpers.studio_browser import open_page  # noqa: E402
from helpers.studio_driving import (  # noqa: E402
    ELASTIC,
    GUIDED,
    REASON_LOCKED,
    STOPPED,
    _drive,
    _drive_with,
    _hold_stick,
    _joy_tuple,
    _move_stick,
    _pose,
    _release_stick,
    _reset_and_start,
    _speed,
    _stamp_ns,
)

# A realtime graph and a browser: run alone, after the rest (make test).
pytestmark = [pytest.mark.timeout(240), pytest.mark.realtime]


def test_start_then_drive_forward_on_the_stick_moves_the_vehicle(wheelchair_studio, driver):
    run, watch = wheelchair_studio, wheelchair_studio.watch
    open_page(driver, run.url)
    _reset_and_start(run, driver)
    since = watch.now_ns()
    _drive(run, driver, 0, -85,  # up: forward 85/90
           lambda: _pose(watch.latest("sim/ground_truth"))[0] > 0.5,
           what="the vehicle 0.5 m forward on /sim/ground_truth")
    _release_stick(driver)
    watch.wait_for(lambda: _joy_tuple(watch.since("joy", since)[-1][1]) == ((0.0, 0.0), (0,)),
                   what="the released stick's neutral, disabled joy")
    joys = [m for _, m in watch.since("joy", since)]
    driving = [j for j in joys if j.axes[1] > 0.9]
    assert driving and all(tuple(j.buttons) == (1,) for j in driving)  # deadman held
    assert max(j.axes[1] for j in joys) == pytest.approx(85 / 90, abs=0.02)
    x, y, _ = _pose(watch.latest("sim/ground_truth"))
    assert abs(y) < 0.05  # guided along the line


def test_pushing_left_makes_the_path_elastic(wheelchair_studio, driver):
    run, watch = wheelchair_studio, wheelchair_studio.watch
    open_page(driver, run.url)
    _reset_and_start(run, driver)
    since = watch.now_ns()
    _drive(run, driver, -60, -60,  # up and left: lateral +0.67 (left), forward 0.67
           lambda: any(m.alpha_translation > 0.0 and m.mode == ELASTIC and m.y > 0.05
                       for _, m in watch.since("epc/state", since)),
           what="alpha > 0 (ELASTIC) and the vehicle left of the path on /epc/state")
    _release_stick(driver)
    text = driver.find_element("id", "num-alpha").text
    assert text != "-"


def _set_on_page(driver, name: str, value: str) -> dict:
    from selenium.webdriver.support.ui import Select

    field = driver.find_element("id", f"setting-{name}")
    if field.tag_name == "select":
        Select(field).select_by_value(value)
    else:
        field.clear()
        field.send_keys(value)
    count = driver.execute_script("return window.studio.results.length")
    driver.find_element("id", f"set-{name}").click()
    for _ in range(300):
        results = driver.execute_script("return window.studio.results")
        if len(results) > count:
            return results[-1]
        driver.implicitly_wait(0)
        threading.Event().wait(0.02)
    pytest.fail(f"no answer on the page for {name}")


def test_settings_change_live_and_a_refused_value_shows_ros_reason(wheelchair_studio, driver):
    run, watch = wheelchair_studio, wheelchair_studio.watch
    open_page(driver, run.url)
    driver.find_element("id", "setting-elastic_translation.threshold")
    method = _set_on_page(driver, "normal_input_method", "1")
    assert method["successful"], method
    assert watch.parameter("controller", "normal_input_method") == 1
    threshold = _set_on_page(driver, "elastic_translation.threshold", "0.2")
    assert threshold["successful"], threshold
    assert watch.parameter("controller", "elastic_translation.threshold") == pytest.approx(0.2)
    refused = _set_on_page(driver, "elastic_translation.alpha_max", "5")
    assert not refused["successful"]
    # ROS's own reason for the same value, shown on the page word for word.
    ros = watch.set_parameter("controller", "elastic_translation.alpha_max", 5.0)
    assert not ros.successful and ros.reason and refused["reason"] == ros.reason
    assert ros.reason in driver.find_element("id", "setting-result").text
    assert watch.parameter("controller", "elastic_translation.alpha_max") != 5.0
    for name, value in (("normal_input_method", "3"), ("elastic_translation.threshold", "0.15")):
        assert _set_on_page(driver, name, value)["successful"]


def test_abort_holds_the_vehicle_and_reset_puts_it_at_the_given_pose(wheelchair_studio, driver):
    run, watch = wheelchair_studio, wheelchair_studio.watch
    open_page(driver, run.url)
    _reset_and_start(run, driver)
    _drive(run, driver, 0, -85, lambda: _speed(watch.latest("sim/ground_truth")) > 0.3,
           what="moving")
    # Abort while driving: the stick let go and Abort pressed in one go, as a person would.
    from selenium.webdriver import ActionChains
    aborted = watch.now_ns()
    ActionChains(driver).release().move_to_element(
        driver.find_element("id", "abort")).click().perform()
    watch.wait_for(lambda: driver.execute_script(
        "return (window.studio.live || {}).locked") is True, what="the page shows the hold")
    watch.wait_for(lambda: any(_speed(m) < 1e-3 for _, m in watch.since(
        "sim/ground_truth", aborted)), what="at rest after Abort")
    # Held: the stick held at centre shows the lock (the input is fresh, so the controller
    # says why it holds: locked, not a stale intent), and driving it moves nothing.
    _move_stick(driver, 0, 0)
    held = watch.now_ns()
    ActionChains(driver).click_and_hold().perform()
    watch.wait_for(lambda: any(m.reason_code == REASON_LOCKED and m.mode == STOPPED
                               for _, m in watch.since("epc/state", held)),
                   what="STOPPED, locked, with the stick held after Abort")
    _move_stick(driver, 0, -85)
    pushed = watch.now_ns()
    watch.wait_sim(1.0)
    assert all(_speed(m) < 1e-3 for _, m in watch.since("sim/ground_truth", pushed))
    states = [m for _, m in watch.since("epc/state", pushed)]
    assert states and not any(m.mode in (GUIDED, ELASTIC) for m in states)
    assert any(m.reason_code == REASON_LOCKED for m in states), watch.describe()
    _release_stick(driver)
    pose = (3.0, 0.4, 0.2)
    _reset_and_start(run, driver, pose)  # asserts the plant and odometry at the pose
    _hold_stick(run, driver)  # GUIDED: the controller computes y from the reset odometry
    state = watch.latest("epc/state")
    assert abs(state.y - 0.4) < 1e-3 and abs(state.s - 3.0) < 1e-3
    _release_stick(driver)


def test_closing_the_page_commands_zero_within_the_bound(wheelchair_studio, driver):
    run, watch = wheelchair_studio, wheelchair_studio.watch
    # The tab the session goes on in, opened before driving: opening it later takes the
    # focus from the page, whose blur releases the stick (so the close found nothing held).
    page = driver.current_window_handle
    driver.switch_to.new_window("tab")
    spare = driver.current_window_handle
    driver.switch_to.window(page)
    open_page(driver, run.url)
    _reset_and_start(run, driver)
    _drive(run, driver, 0, -85, lambda: _speed(watch.latest("sim/ground_truth")) > 0.4,
           what="moving")
    assert driver.execute_script("return window.studio.held") == "stick"
    # The page sends at its own rate: a held joy seen from here on, so that the page's last
    # one is among those read below (closing at once raced it: only the studio's neutral).
    closed = watch.now_ns()
    watch.wait_for(lambda: any(_joy_tuple(m) != ((0.0, 0.0), (0,))
                               for _, m in watch.since("joy", closed)),
                   what="a held joy from the page before the close")
    driver.close()  # the page (and its socket) gone while the stick is held
    driver.switch_to.window(spare)
    watch.wait_sim(1.0)  # whatever was on its way has arrived, and the studio has spoken
    # Judged on the stamps the graph gives its messages (the studio stamps each joy with its
    # sim time, the controller each command with its tick's), not on when the test's node
    # got round to them: on a loaded machine it takes one topic's backlog before another's.
    # The page's last message is its last (held, forward) joy; on a loaded machine the page
    # may have fallen silent for 0.1 s before, each time a neutral joy from the studio, then
    # the page's again. After the last one: exactly one centred, disabled joy, then nothing
    # (the graph's timeout acts).
    joys = sorted((_stamp_ns(m), _joy_tuple(m)) for _, m in watch.since("joy", closed))
    page_joys = [i for i, (_, joy) in enumerate(joys) if joy != ((0.0, 0.0), (0,))]
    assert page_joys, joys
    tail = [joy for _, joy in joys[page_joys[-1] + 1:]]
    assert tail == [((0.0, 0.0), (0,))], joys
    lost = joys[page_joys[-1]][0]
    speed = _speed(max((m for _, m in watch.since("sim/ground_truth")
                        if _stamp_ns(m) <= lost), key=_stamp_ns))

    def commands() -> list[tuple[int, float]]:
        return sorted((_stamp_ns(m), m.twist.linear.x) for _, m in watch.since("cmd_vel")
                      if _stamp_ns(m) >= lost)

    watch.wait_for(lambda: any(abs(v) < 1e-3 for _, v in commands()),
                   what="a zero command after the page's last message")
    watch.wait_sim(0.5)  # and some ticks after it
    zero = [t for t, v in commands() if abs(v) < 1e-3]
    zero_at = zero[0]
    intent_timeout = watch.parameter("controller", "intent_timeout_s")
    deceleration = watch.parameter("controller", "max_deceleration_mps2")
    bound_s = intent_timeout + speed / deceleration + 0.1
    assert (zero_at - lost) / 1e9 <= bound_s, (
        f"zero commanded {(zero_at - lost) / 1e9:.3f} s (sim) after the page's last message, "
        f"bound {bound_s:.3f} s (at {speed:.3f} m/s)")
    # And zero it stays: nothing drives the vehicle once the page is gone.
    assert all(abs(v) < 1e-3 for t, v in commands() if t >= zero_at), [
        (round((t - lost) / 1e9, 3), round(v, 4)) for t, v in commands()]


def _other_origin_server():
    class Blank(http.server.BaseHTTPRequestHandler):
        def do_GET(self):
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.end_headers()
            self.wfile.write(b"<html><body>elsewhere</body></html>")

        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Blank)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server


SOCKET_PROBE = """
const [url, done] = arguments;
const socket = new WebSocket(url);
let opened = false;
socket.onopen = () => { opened = true; socket.close(); };
socket.onclose = () => done(opened ? "opened" : "refused");
"""


def test_a_cross_origin_socket_and_a_wrong_token_are_refused(wheelchair_studio, driver):
    run = wheelchair_studio
    socket_url = run.url.replace("http://", "ws://").replace("/?token=", "/ws?token=")
    token = run.url.split("token=")[1]
    elsewhere = _other_origin_server()
    try:
        driver.get(f"http://127.0.0.1:{elsewhere.server_address[1]}/")
        assert driver.execute_async_script(SOCKET_PROBE, socket_url) == "refused"
    finally:
        elsewhere.shutdown()
    open_page(driver, run.url)
    # A token that differs in its first character (the random token starts with "x" once in
    # 64 runs: a fixed "x" then sent the right token and the probe saw the socket open).
    wrong = socket_url.replace(token, ("y" if token[0] == "x" else "x") + token[1:])
    assert wrong != socket_url
    assert driver.execute_async_script(SOCKET_PROBE, wrong) == "refused"
    # Same origin, right token: accepted (as a viewer: this page already drives).
    assert driver.execute_async_script(SOCKET_PROBE, socket_url) == "opened"
    counts = _page_counts(driver, lambda c: c.get("refused_sockets", 0) >= 2)
    assert counts["refused_sockets"] >= 2


def _page_counts(driver, condition, *, held: bool | None = None) -> dict:
    """The studio's counts as the page last got them, once ``condition(counts)`` holds (and,
    ``held`` given, the studio's input is held or released)."""
    live = None
    for _ in range(1000):
        live = driver.execute_script("return window.studio.live")
        if live and condition(live["counts"]) and (held is None or live["held"] == held):
            return live["counts"]
        threading.Event().wait(0.02)
    pytest.fail(f"the page's counts never met the condition: {live and live['counts']}, "
                f"held {live and live['held']}")


FLOOD = """
const socket = window.studio.socket;
socket.send("x".repeat(5000));
socket.send("{not json");
socket.send(JSON.stringify({type: "joy", lateral: 2.0, forward: 0, enabled: true}));
for (let i = 0; i < 2000; i += 1) {
  socket.send(JSON.stringify({type: "joy", lateral: 0, forward: 0, enabled: true}));
}
socket.send(JSON.stringify({type: "release"}));
"""
FLOOD_MESSAGES = 2004


def test_oversized_malformed_and_flooding_messages_are_refused_and_counted(
        wheelchair_studio, driver):
    run, watch = wheelchair_studio, wheelchair_studio.watch
    open_page(driver, run.url)
    before = _page_counts(driver, lambda c: True)
    since = watch.now_ns()
    driver.execute_script(FLOOD)
    # Judged once the studio has read the whole flood (its own count of messages received)
    # and the input is released again (the release, or the silence after a refused one):
    # counts read earlier are those of a flood still being read.
    delta = lambda c, key: c.get(key, 0) - before.get(key, 0)  # noqa: E731
    counts = _page_counts(driver, lambda c: delta(c, "received") >= FLOOD_MESSAGES,
                          held=False)
    assert delta(counts, "received") == FLOOD_MESSAGES
    assert delta(counts, "oversized") == 1  # refused by size before the rate is counted
    # The bucket of this fresh socket is full: the two malformed ones pass the rate.
    assert delta(counts, "malformed") == 2
    refused = delta(counts, "too_frequent")
    assert 0 < refused < 2000
    # Every rate-checked control message (2000 joys and the release) was refused or, a joy,
    # published exactly once; only whether the flood's last message, the release, was
    # refused is the machine's.
    assert delta(counts, "published") + refused in (2000, 2001), counts
    # The studio's own neutral joys: the release's or the silence's (an earlier one too if
    # the flood was read with a pause of 0.1 s), never more than the silences and one.
    neutral = delta(counts, "published_neutral")
    assert 1 <= neutral <= delta(counts, "silences") + 1
    # On the graph: never more joys than the studio published (no repeat), the studio's
    # neutral one last (by the stamps the studio gives them). A burst of a thousand joys may
    # lose some on the way to the test's node on a loaded machine (keep-last queues): the
    # exact count is the studio's own, above.
    published = delta(counts, "published") + neutral

    def last_joy() -> tuple:
        joys = [m for _, m in watch.since("joy", since)]
        return _joy_tuple(max(joys, key=_stamp_ns)) if joys else ()

    watch.wait_for(lambda: last_joy() == ((0.0, 0.0), (0,)), what="the studio's neutral joy last")
    assert len(watch.since("joy", since)) <= published


PAD = """
window.__pad = {id: "scripted pad", index: 0, connected: true, mapping: "standard",
  timestamp: 0, axes: [0, 0, 0, 0],
  buttons: Array.from({length: 16}, () => ({pressed: false, touched: false, value: 0}))};
navigator.getGamepads = () => [window.__pad, null, null, null];
"""
CONNECT_PAD = """
const event = new Event("gamepadconnected");
event.gamepad = window.__pad;
window.dispatchEvent(event);
"""


def test_a_stubbed_gamepad_drives_as_the_on_screen_stick(wheelchair_studio, driver):
    run, watch = wheelchair_studio, wheelchair_studio.watch
    # The Gamepad API stubbed in the tab's every new document: a scripted pad, which the
    # page sees once its connect event is fired.
    driver.execute_cdp_cmd("Page.addScriptToEvaluateOnNewDocument", {"source": PAD})
    open_page(driver, run.url)
    # The on-screen stick, fully forward, for comparison.
    _reset_and_start(run, driver)
    since = watch.now_ns()
    _drive(run, driver, 0, -90, lambda: _pose(watch.latest("sim/ground_truth"))[0] > 0.3,
           what="moving on the stick")
    _release_stick(driver)
    # Collected once the released stick's neutral sample is seen (the page sends it a tick
    # or so after the release; reading at once raced it on CI).
    watch.wait_for(lambda: _joy_tuple(watch.since("joy", since)[-1][1]) == ((0.0, 0.0), (0,)),
                   what="the released stick's neutral joy")
    stick = {_joy_tuple(m) for _, m in watch.since("joy", since)}
    # The pad: connect event, hold button 0 centred, then the left stick fully up.
    _reset_and_start(run, driver)
    driver.execute_script(CONNECT_PAD)
    assert "scripted pad" in driver.find_element("id", "gamepad").text
    since = watch.now_ns()
    driver.execute_script("window.__pad.buttons[0] = {pressed: true, value: 1};")
    watch.wait_for(lambda: watch.latest("epc/state").mode == GUIDED, what="GUIDED (pad)")
    _drive_with(run, lambda: driver.execute_script("window.__pad.axes[1] = -1.0;"),  # up
                lambda: driver.execute_script("window.__pad.axes[1] = 0.0;"),
                lambda: _pose(watch.latest("sim/ground_truth"))[0] > 0.3,
                what="moving on the pad", driver=driver)
    driver.execute_script("window.__pad.buttons[0] = {pressed: false, value: 0};")
    watch.wait_for(lambda: _joy_tuple(watch.since("joy", since)[-1][1]) == ((0.0, 0.0), (0,)),
                   what="the released pad's neutral joy")
    pad = {_joy_tuple(m) for _, m in watch.since("joy", since)}
    # The same samples as the stick: centred held, fully forward held, released.
    for sample in (((0.0, 0.0), (1,)), ((0.0, 1.0), (1,)), ((0.0, 0.0), (0,))):
        assert sample in pad
    assert ((0.0, 1.0), (1,)) in stick and ((0.0, 0.0), (0,)) in stick
