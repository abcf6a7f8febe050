"""The studio's part 2 in a real headless browser, wheelchair (issue 20, done-when (1)-(4)):
a bundled and a drawn path with an initial pose, obstacles added and removed by click, a live
plot of y against s, and Record / Play / Compare.

One studio graph for the module; judged on the graph's own topics and stamps (/sim/ground_truth,
/sim/obstacles, /epc/state, /joy) and on what the page holds, never on wall-clock sleeps.
"""

from __future__ import annotations

import importlib
import math
import threading
import urllib.error
import urllib.request
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from helpers.studio_browser import open_page  # noqa: E402
from helpers.studio_driving import (  # noqa: E402
    REASON_LOCKED,
    _drive,
    _hold_stick,
    _joy_tuple,
    _pose,
    _release_stick,
    _speed,
    _stamp_ns,
)

pytestmark = [pytest.mark.timeout(240), pytest.mark.realtime]

# The drawn path's clicks (odom frame, m): a gentle S, 12 m long.
CLICKS = [(0.0, 0.0), (3.0, 0.3), (6.0, 1.0), (9.0, 1.2), (12.0, 0.8)]


def _page(driver, expression: str):
    return driver.execute_script(f"return {expression}")


def _answer(run, driver, kind: str, count: int, *, timeout_s: float = 15.0) -> dict:
    """The page's first result of ``kind`` after its first ``count`` results."""
    found: list[dict] = []

    def arrived() -> bool:
        found[:] = _page(driver, f"window.studio.results.slice({count})"
                                 f".filter((r) => r.type === {kind!r}).slice(0, 1)")
        return bool(found)
    run.watch.wait_for(arrived, timeout_s=timeout_s, what=f"the page's {kind}")
    return found[0]


def _results(driver) -> int:
    return _page(driver, "window.studio.results.length")


FILL = """for (const [id, value] of Object.entries(arguments[0])) {
  const element = document.getElementById(id);
  if (!element) throw new Error(`no element #${id}`);
  if (element.tagName === "SELECT" && ![...element.options].some((o) => o.value === value))
    throw new Error(`#${id} offers no ${value}`);
  element.value = value;
  element.dispatchEvent(new Event("input", {bubbles: true}));
  element.dispatchEvent(new Event("change", {bubbles: true}));
}"""


def _fill(driver, **values) -> None:
    """Type into the page's fields and choose its selects' options (element id: value), in
    one WebDriver round trip: beside the realtime graph on two cores each command costs
    0.05-0.5 s, and clear + send_keys per field made most of a set-up's time. The buttons,
    the view and the stick are still clicked and dragged as a person does."""
    driver.execute_script(FILL, {key.replace("_", "-"): str(v) for key, v in values.items()})


def _click_world(driver, *points_m: tuple[float, float]) -> None:
    """Clicks on the top view at each (x, y) of the odom frame, in order: one pointer action
    sequence (one WebDriver round trip for all of them)."""
    from selenium.webdriver import ActionChains

    view = driver.find_element("id", "view")
    offsets = driver.execute_script(
        "return arguments[0].map(([x, y]) => window.studio.worldToOffset(x, y))",
        [list(p) for p in points_m])
    actions = ActionChains(driver)
    for dx, dy in offsets:
        actions.move_to_element_with_offset(view, round(dx), round(dy)).click()
    actions.perform()


def _apply(run, driver, *, lateral_m: float, heading_error_rad: float) -> dict:
    _fill(driver, setup_lateral=lateral_m, setup_heading=heading_error_rad)
    count = _results(driver)
    driver.find_element("id", "apply-setup").click()
    answer = _answer(run, driver, "setup_result", count)
    assert answer["successful"], answer
    return answer


def _start_and_first_truth(run, driver):
    """Press Start; once the controller has released (a state arriving after the press, not
    locked), the first ground truth stamped at or after the press (sim time)."""
    watch = run.watch
    pressed = watch.now_ns()
    driver.find_element("id", "start").click()
    watch.wait_for(lambda: any(m.reason_code != REASON_LOCKED
                               for _, m in watch.since("epc/state", pressed)),
                   timeout_s=30.0, what="the controller released (Start)")
    after = []

    def stamped_after() -> bool:
        after[:] = [m for _, m in watch.since("sim/ground_truth", pressed)
                    if _stamp_ns(m) >= pressed][:1]
        return bool(after)
    watch.wait_for(stamped_after, what="ground truth stamped after Start")
    return after[0]


def _abort(run, driver) -> None:
    from selenium.webdriver import ActionChains

    ActionChains(driver).release().move_to_element(
        driver.find_element("id", "abort")).click().perform()
    run.watch.wait_for(lambda: _page(driver, "(window.studio.live || {}).locked") is True,
                       what="the page shows the hold")


def _import_meanwhile(module: str) -> threading.Thread:
    """Import ``module`` in a thread of its own (started; join it before the import is
    used): a test's heavy oracle imports then overlap its waits on the page and the graph."""
    thread = threading.Thread(target=importlib.import_module, args=(module,))
    thread.start()
    return thread


def _close(a, b, tolerance: float) -> bool:
    return all(abs(math.remainder(x - y, math.tau)) <= tolerance if i == 2 else
               abs(x - y) <= tolerance for i, (x, y) in enumerate(zip(a, b)))


def test_a_bundled_and_a_drawn_path_start_the_vehicle_at_the_set_pose(wheelchair_studio,
                                                                      driver):
    """(1) Bundled path, then a drawn one smoothed by the server and drawn before Start; each
    with an initial pose, and the first ground truth after Start there."""
    from epc_ros.core.files.path_files import load_path_file
    from epc_ros.core.sim.studio_setup import (
        InitialPose,
        PathFromSpec,
        PathFromWaypoints,
        initial_world_pose,
        setup_path,
    )
    from epc_ros.ros_io import plant_io

    # The drawn path's smoothing imports scipy.interpolate (1-3.5 s of CPU beside the realtime
    # graph): done while this thread waits for the studio and the page.
    warm_up = _import_meanwhile("scipy.interpolate")
    run = wheelchair_studio
    open_page(driver, run.url)
    assert "sine_slalom" in _page(driver, "window.studio.scene.bundled_paths")
    _fill(driver, bundled_path="sine_slalom")
    _apply(run, driver, lateral_m=0.4, heading_error_rad=-0.2)
    bundled = setup_path(PathFromSpec(load_path_file(
        plant_io.bundled_path_file("sine_slalom")).spec()))
    expected = initial_world_pose(bundled, InitialPose(0.4, -0.2))
    first = _start_and_first_truth(run, driver)
    assert _close(_pose(first), expected, 1e-6), (_pose(first), expected)
    state = _guided_state(run, driver)
    assert state.y == pytest.approx(0.4, abs=2e-3)  # the controller has the bundled path
    assert state.heading_error == pytest.approx(-0.2, abs=2e-3)

    # Drawn: waypoints clicked on the view, smoothed by Apply and drawn before Start.
    _fill(driver, click_mode="waypoint")
    _page(driver, "window.studio.setView(6, 0.5, 50) || true")
    _click_world(driver, *CLICKS)
    clicked = [tuple(p) for p in _page(driver, "window.studio.waypoints")]
    assert len(clicked) == len(CLICKS)
    assert all(_close((*c, 0), (*w, 0), 0.03) for c, w in zip(clicked, CLICKS))
    assert driver.find_element("id", "source-drawn").is_selected()
    answer = _apply(run, driver, lateral_m=-0.3, heading_error_rad=0.15)
    warm_up.join()
    drawn = setup_path(PathFromWaypoints(tuple(clicked)))
    shown = _page(driver, "window.studio.scene.path")
    assert shown == answer["path"] and len(shown) > 100
    for index in (0, len(shown) // 2, len(shown) - 1):  # the controller's own smoothing
        sample = drawn.sample(drawn.length_m * index / (len(shown) - 1))
        assert shown[index] == pytest.approx([sample.x_m, sample.y_m], abs=1e-9)
    expected = initial_world_pose(drawn, InitialPose(-0.3, 0.15))
    assert _page(driver, "(window.studio.live || {}).locked") is True  # not started yet
    first = _start_and_first_truth(run, driver)
    assert _close(_pose(first), expected, 1e-6), (_pose(first), expected)
    state = _guided_state(run, driver)
    assert state.y == pytest.approx(-0.3, abs=2e-3)
    assert state.heading_error == pytest.approx(0.15, abs=2e-3)
    _abort(run, driver)

    # Save set-up: the scenario's text offered as a download, with the pose.
    import yaml

    _fill(driver, setup_name="drawn_s")
    count = _results(driver)
    driver.find_element("id", "save-setup").click()
    saved = _answer(run, driver, "setup_saved", count)
    assert saved["successful"], saved
    link = driver.find_element("id", "setup-download")
    assert link.is_displayed() and link.get_attribute("download") == "drawn_s.yaml"
    assert link.get_attribute("href").startswith("blob:")
    document = yaml.safe_load(_page(driver, "window.studio.savedScenario"))
    assert document["start"] == {"s_m": 0.0, "lateral_m": -0.3, "heading_error_rad": 0.15}


def _guided_state(run, driver):
    """The controller's state once GUIDED with the stick held still at centre (the vehicle
    has not moved: where the controller sees it on its path)."""
    _hold_stick(run, driver)
    state = run.watch.latest("epc/state")
    _release_stick(driver)
    return state


def _markers(watch) -> list:
    message = watch.latest("sim/obstacles")
    return [] if message is None else [m for m in message.markers if m.action == 0]


def test_obstacles_added_and_removed_by_click_at_run_time(wheelchair_studio, driver):
    """(2) A click on the view adds an obstacle, a click on it removes it, with the
    controller released (run time); judged on the latched /sim/obstacles."""
    run, watch = wheelchair_studio, wheelchair_studio.watch
    open_page(driver, run.url)
    _start_and_first_truth(run, driver)
    _fill(driver, click_mode="obstacle", obstacle_radius=0.25)
    _page(driver, "window.studio.setView(4, 0, 50) || true")
    before = {m.id for m in _markers(watch)}
    _click_world(driver, (5.0, 1.5))
    watch.wait_for(lambda: {m.id for m in _markers(watch)} - before,
                   what="the clicked obstacle on /sim/obstacles")
    (added,) = [m for m in _markers(watch) if m.id not in before]
    assert (added.pose.position.x, added.pose.position.y) == pytest.approx((5.0, 1.5), abs=0.03)
    assert added.scale.x == pytest.approx(0.5)  # a diameter of 2 x 0.25 m
    watch.wait_for(lambda: any(o[3] == added.id for o in _page(
        driver, "window.studio.scene.obstacles")), what="the page shows it")
    assert _page(driver, "(window.studio.live || {}).locked") is False  # at run time
    _click_world(driver, (added.pose.position.x, added.pose.position.y))
    watch.wait_for(lambda: added.id not in {m.id for m in _markers(watch)},
                   what="the obstacle removed from /sim/obstacles")
    assert {m.id for m in _markers(watch)} == before
    _abort(run, driver)


def test_a_live_plot_of_y_against_s_shows_epc_state_values(wheelchair_studio, driver):
    """(3) A plot of y against s while driving (on whatever set-up the studio has): every
    plotted point is the /epc/state message of the same stamp's (s, y), exactly."""
    run, watch = wheelchair_studio, wheelchair_studio.watch
    open_page(driver, run.url)
    _fill(driver, plot_y="state.y_m", plot_x="state.s_m")
    driver.find_element("id", "add-plot").click()
    _fill(driver, plot_y="truth.x_m", plot_x="time")
    driver.find_element("id", "add-plot").click()  # several at once
    plots = _page(driver, "window.studio.plots.map((p) => [p.y, p.x])")
    assert plots == [["state.y_m", "state.s_m"], ["truth.x_m", "time"]]
    _start_and_first_truth(run, driver)
    since = watch.now_ns()
    y_start = watch.latest("epc/state").y
    # Pushed 5 cm sideways, and for at least a second of states (the push alone took 0.8 s
    # in one CI run: 42 points): enough points that the exact-match checks below are not
    # vacuous.
    _drive(run, driver, -60, -60, lambda: len(watch.since("epc/state", since)) >= 60 and any(
        abs(m.y - y_start) > 0.05 for _, m in watch.since("epc/state", since)),
        what="the vehicle pushed 5 cm sideways, 60 states on")
    _release_stick(driver)
    plotted = "window.studio.plots.map((p) => p.points)"
    watch.wait_for(lambda: all(len(p) > 50 for p in _page(driver, plotted)),
                   what="50 points in each of the page's plots")
    points, timeline = _page(driver, plotted)
    for topic, last in (("epc/state", points[-1][0]), ("sim/ground_truth", timeline[-1][0])):
        watch.wait_for(lambda topic=topic, last=last: any(
            _stamp_ns(m) >= last for _, m in watch.since(topic, since)),
            what=f"the watch's {topic} up to the page's last point")
    states = {_stamp_ns(m): m for _, m in watch.since("epc/state", 0)}
    assert all(stamp in states for stamp, _, _ in points)  # reliable topics: none lost
    assert [(s, y) for _, s, y in points] == [
        (states[stamp].s, states[stamp].y) for stamp, _, _ in points]
    assert max(y for _, _, y in points) - min(y for _, _, y in points) > 0.05
    truths = {_stamp_ns(m): _pose(m)[0] for _, m in watch.since("sim/ground_truth", 0)}
    assert [(t, x) for _, t, x in timeline] == [
        (stamp / 1e9, truths[stamp]) for stamp, _, _ in timeline]
    _abort(run, driver)


def _runs(driver) -> list[dict]:
    return _page(driver, "window.studio.runs")


def _wait_ready(run, driver, number: int) -> dict:
    run.watch.wait_for(lambda: any(r["run"] == number and r["status"] in ("ready", "failed")
                                   for r in _runs(driver)),
                       timeout_s=30.0, what=f"run {number}'s record")
    (record,) = [r for r in _runs(driver) if r["run"] == number]
    assert record["status"] == "ready", record
    return record


def _recorded_run(run, driver, dx_px: int) -> int:
    """Start where the vehicle is, drive 0.25 m (stick at dx, 70 px up), Abort: one run."""
    watch = run.watch
    start = _pose(_start_and_first_truth(run, driver))
    _drive(run, driver, dx_px, -70, lambda: math.dist(
        _pose(watch.latest("sim/ground_truth"))[:2], start[:2]) > 0.25,
        what="0.25 m driven")
    _abort(run, driver)
    return max(r["run"] for r in _runs(driver))


def _download(link: str, linked: int, number: int, directory: Path) -> Path:
    """Run ``number``'s bag, fetched with the page's link of run ``linked`` (its token)."""
    target = directory / f"run{number}" / "bag" / "run.mcap"
    target.parent.mkdir(parents=True)
    with urllib.request.urlopen(link.replace(f"/runs/{linked}.", f"/runs/{number}."),
                                timeout=10) as response:
        target.write_bytes(response.read())
    return target.parent


TABLE = """return [...document.querySelectorAll("#compare-table tr")].map(
  (row) => [...row.querySelectorAll("th, td")].map((cell) => cell.innerText.trim()));"""


def test_record_two_runs_play_one_and_compare(wheelchair_studio, driver, tmp_path):
    """(4) Two recorded runs (their bags downloadable with the token only), one played into a
    new run from its set-up (the same joys at the same offsets from Start), and the three
    compared: `epc-ros compare`'s table on the page."""
    # `epc-ros compare`'s imports (seconds beside the realtime graph) while the runs are made.
    warm_up = _import_meanwhile("epc_ros.tools.compare")
    run, watch = wheelchair_studio, wheelchair_studio.watch
    open_page(driver, run.url)
    driver.find_element("id", "source-bundled").click()
    _fill(driver, bundled_path="sine_slalom")
    _apply(run, driver, lateral_m=0.0, heading_error_rad=0.0)
    first = _recorded_run(run, driver, 0)
    second = _recorded_run(run, driver, -40)  # on from where the first ended
    records = {n: _wait_ready(run, driver, n) for n in (first, second)}
    warm_up.join()
    from epc_ros.bag.reader import BagReader
    from epc_ros.tools.compare import compare_runs, markdown_table

    assert all(r["downloadable"] and r["played_from"] is None for r in records.values())

    # Record: the run's bag from the page's own link (the token is the session's).
    link = driver.find_element("id", f"download-run-{first}").get_attribute("href")
    files = {number: _download(link, first, number, tmp_path) for number in (first, second)}
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(link.split("?")[0] + "?token=wrong", timeout=10)
    assert refused.value.code == 403
    with BagReader(files[first]) as reader:
        recorded = [(_stamp_ns(m.message), _joy_tuple(m.message))
                    for m in reader.messages(["/joy"])]
        assert {"/epc/state", "/sim/ground_truth", "/epc/path_definition",
                "/sim/obstacles"} <= set(reader.topics)
        start_first = _pose(next(reader.messages(["/sim/ground_truth"])).message)
    assert any(axes[1] > 0.5 for _, (axes, _b) in recorded)

    # Play the first run into a new one: the same set-up, its joys at the same offsets.
    count = _results(driver)
    played_at = watch.now_ns()
    driver.find_element("id", f"play-run-{first}").click()
    answer = _answer(run, driver, "play_result", count)
    assert answer["successful"], answer
    third = answer["run"]
    third_record = _wait_ready(run, driver, third)
    assert third_record["played_from"] == first
    joys = [m for _, m in watch.since("joy", played_at)]
    played = [_joy_tuple(m) for m in joys]
    assert [j for _, j in recorded] == played[:len(recorded)]
    played_truth = [m for _, m in watch.since("sim/ground_truth", played_at)
                    if _stamp_ns(m) >= _stamp_ns(joys[0])]
    assert _close(_pose(played_truth[0]), start_first, 1e-6)
    assert max(_speed(m) for m in played_truth) > 0.2  # the played input drove it

    # Compare all three: the page shows `epc-ros compare`'s table of the runs' bags.
    for number in (first, second, third):
        driver.find_element("id", f"compare-run-{number}").click()
    count = _results(driver)
    driver.find_element("id", "compare").click()
    answer = _answer(run, driver, "compare_result", count, timeout_s=30.0)
    assert answer["successful"], answer
    rows = driver.execute_script(TABLE)  # the table's cells as shown, in one round trip
    files[third] = _download(link, first, third, tmp_path)
    series, summaries = compare_runs([files[first], files[second], files[third]])
    expected = [[c.strip() for c in line.strip("|").split(" | ")]
                for line in markdown_table(series, summaries).splitlines()][2:]
    assert len(rows) == 1 + len(expected) and len(rows[0]) == 4
    assert [r[0] for r in rows[1:]] == [e[0] for e in expected]
    assert any(r[0] == "max abs y [m]" for r in rows)
    assert [r[1:] for r in rows[1:] if r[0] != "damage"] == [
        e[1:] for e in expected if e[0] != "damage"]
    assert len(answer["overlays"]) == 3
