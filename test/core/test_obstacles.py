"""Run-time obstacles: requests parsed or refused by kind, the set's ids, the clearance logic."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from epc_ros.core.analysis.run_metrics import polygon_circle_clearance
from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry
from epc_ros.core.sim.obstacles import (
    MAX_OBSTACLES,
    MAX_REQUEST_CHARS,
    AddObstacle,
    ClearObstacles,
    FootprintClearance,
    ObstacleRefusalKind,
    ObstacleRequestError,
    ObstacleSet,
    RemoveObstacle,
    footprint_clearances,
    obstacle_request_text,
    parse_obstacle_request,
)
from epc_ros.core.sim.scenario import Obstacle

Kind = ObstacleRefusalKind


@pytest.mark.parametrize("text, expected", [
    ("add: {x_m: 4.0, y_m: 0.5, radius_m: 0.3}", AddObstacle(Obstacle(4.0, 0.5, 0.3))),
    ("add: {id: 7, x_m: -1, y_m: 2, radius_m: 1}", AddObstacle(Obstacle(-1.0, 2.0, 1.0), 7)),
    ('{"add": {"x_m": 1e-07, "y_m": 3, "radius_m": 0.25}}',  # JSON, as the page writes it
     AddObstacle(Obstacle(1e-7, 3.0, 0.25))),
    ("remove: 3", RemoveObstacle(3)),
    ("{remove: 0}", RemoveObstacle(0)),  # a YAML flow mapping, not JSON
    ('{"clear": true}', ClearObstacles()),
    ("clear: true", ClearObstacles()),
])
def test_a_request_parses(text, expected):
    assert parse_obstacle_request(text) == expected


@pytest.mark.parametrize("text, kind", [
    ("remove: " + "1" * MAX_REQUEST_CHARS, Kind.OVERSIZED),
    ("add: {x_m: [1", Kind.MALFORMED),                       # not YAML
    ("[1, 2]", Kind.MALFORMED),                              # not a mapping
    ("{}", Kind.MALFORMED),                                  # no operation
    ("{add: {x_m: 0, y_m: 0, radius_m: 1}, remove: 1}", Kind.MALFORMED),  # two
    ("teleport: 1", Kind.MALFORMED),
    ("clear: false", Kind.MALFORMED),
    ("remove: true", Kind.MALFORMED),                        # a bool is no id
    ("remove: 1.5", Kind.MALFORMED),
    ("remove: -1", Kind.OUT_OF_RANGE),
    ("remove: 2147483648", Kind.OUT_OF_RANGE),               # beyond a Marker's int32 id
    ("add: {x_m: 0, y_m: 0}", Kind.MALFORMED),               # no radius
    ("add: {x_m: 0, y_m: 0, radius_m: 1, colour: red}", Kind.MALFORMED),
    ("add: [0, 0, 1]", Kind.MALFORMED),
    ("add: {x_m: 0, y_m: 0, radius_m: 1e3}", Kind.MALFORMED),  # YAML 1.1: the text "1e3"
    ("add: {x_m: .nan, y_m: 0, radius_m: 1}", Kind.NOT_FINITE),
    ('{"add": {"x_m": 0, "y_m": NaN, "radius_m": 1}}', Kind.NOT_FINITE),
    ("add: {x_m: 0, y_m: 0, radius_m: .inf}", Kind.NOT_FINITE),
    ("add: {x_m: 0, y_m: 0, radius_m: 0}", Kind.OUT_OF_RANGE),
    ("add: {x_m: 0, y_m: 0, radius_m: -0.5}", Kind.OUT_OF_RANGE),
    ("add: {x_m: 0, y_m: 0, radius_m: 10.5}", Kind.OUT_OF_RANGE),
    ('{"add": {"x_m": 1e5, "y_m": 0, "radius_m": 1}}', Kind.OUT_OF_RANGE),
    ("add: {id: yes, x_m: 0, y_m: 0, radius_m: 1}", Kind.MALFORMED),
    ("[" * 2000 + "]" * 2000, Kind.MALFORMED),               # nested: refused unparsed
    ("add: {x_m: [[[[[[[[[0]]]]]]]]], y_m: 0, radius_m: 1}", Kind.MALFORMED),
])
def test_a_bad_request_is_refused_by_kind(text, kind):
    with pytest.raises(ObstacleRequestError) as refused:
        parse_obstacle_request(text)
    assert refused.value.kind is kind, refused.value
    assert str(refused.value)


@pytest.mark.parametrize("request_", [
    AddObstacle(Obstacle(1e-7, -3.25, 0.1)), AddObstacle(Obstacle(2.0, 1.0 / 3.0, 5.0), 9),
    RemoveObstacle(12), ClearObstacles()])
def test_request_text_reads_back_exactly(request_):
    assert parse_obstacle_request(obstacle_request_text(request_)) == request_


def test_the_scenario_obstacles_keep_their_ids_and_added_ones_never_reuse_one():
    scenario = ObstacleSet.from_obstacles([Obstacle(10.0, 0.0, 0.2), Obstacle(12.0, 1.0, 0.3)])
    assert scenario.ids == (0, 1)
    added = scenario.apply(AddObstacle(Obstacle(5.0, 1.0, 0.3)))
    assert added.ids == (0, 1, 2) and added.obstacles[2] == Obstacle(5.0, 1.0, 0.3)
    assert scenario.ids == (0, 1), "apply changed the set it was called on"
    removed = added.apply(RemoveObstacle(2))
    assert removed.ids == (0, 1)
    again = removed.apply(AddObstacle(Obstacle(6.0, 1.0, 0.3)))
    assert again.ids == (0, 1, 3), "a removed id was given out again"
    chosen = again.apply(AddObstacle(Obstacle(7.0, 1.0, 0.3), 40))
    assert chosen.ids == (0, 1, 3, 40)
    assert chosen.apply(AddObstacle(Obstacle(8.0, 1.0, 0.3))).ids[-1] == 41
    cleared = chosen.apply(ClearObstacles())
    assert cleared.ids == () and cleared.apply(AddObstacle(Obstacle(0, 0, 1))).ids == (41,)


@pytest.mark.parametrize("request_, max_obstacles, kind", [
    (RemoveObstacle(5), 4, Kind.UNKNOWN_ID),
    (AddObstacle(Obstacle(0.0, 0.0, 1.0), 1), 4, Kind.ID_IN_USE),
    (AddObstacle(Obstacle(0.0, 0.0, 1.0)), 3, Kind.TOO_MANY),
])
def test_a_request_the_set_cannot_take_is_refused(request_, max_obstacles, kind):
    world = ObstacleSet.from_obstacles([Obstacle(float(i), 0.0, 0.1) for i in range(3)])
    with pytest.raises(ObstacleRequestError) as refused:
        world.apply(request_, max_obstacles=max_obstacles)
    assert refused.value.kind is kind


def test_the_default_limit_refuses_the_add_beyond_it():
    world = ObstacleSet()
    for index in range(MAX_OBSTACLES):
        world = world.apply(AddObstacle(Obstacle(float(index), 0.0, 0.1)))
    with pytest.raises(ObstacleRequestError) as refused:
        world.apply(AddObstacle(Obstacle(0.0, 5.0, 0.1)))
    assert refused.value.kind is Kind.TOO_MANY and len(world.entries) == MAX_OBSTACLES


SQUARE = np.array([[0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5], [0.5, -0.5]])
ELL = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]])


@pytest.mark.parametrize("footprint", [SQUARE, ELL], ids=["square", "concave"])
def test_clearances_equal_the_polygon_disc_rule_for_every_obstacle(footprint):
    rng = np.random.default_rng(11)
    for _ in range(200):
        pose = (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-math.pi, math.pi))
        obstacles = [Obstacle(rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(0.05, 1.0))
                     for _ in range(rng.integers(1, 6))]
        c, s = math.cos(pose[2]), math.sin(pose[2])
        world = footprint @ np.array([[c, -s], [s, c]]).T + np.array(pose[:2])
        expected = [polygon_circle_clearance(world, (o.x_m, o.y_m), o.radius_m)
                    for o in obstacles]
        assert_allclose(footprint_clearances(pose, footprint, obstacles), expected,
                        rtol=0, atol=1e-12)
    assert footprint_clearances((0.0, 0.0, 0.0), footprint, []).shape == (0,)


def test_the_clearance_follows_the_set_and_counts_steps_in_contact():
    footprint = WheelchairGeometry().footprint_vertices()  # 0.8 m ahead, 0.3 behind, +-0.34
    clearance = FootprintClearance(footprint)
    clearance.observe((0.0, 0.0, 0.0))
    assert clearance.clearance_m == math.inf and not clearance.is_in_contact
    world = ObstacleSet.from_obstacles([Obstacle(3.0, 0.0, 0.2)])
    clearance.set_obstacles(world)
    assert clearance.clearance_m == pytest.approx(3.0 - 0.8 - 0.2)
    assert clearance.nearest_id == 0 and clearance.contact_steps == 0
    # Placed onto the vehicle: in contact at once, counted in the minimum, not as a step.
    world = world.apply(AddObstacle(Obstacle(0.2, 0.0, 0.1), 5))
    clearance.set_obstacles(world)
    assert clearance.is_in_contact and clearance.nearest_id == 5
    assert clearance.clearance_m == pytest.approx(-(0.34 + 0.1))
    assert clearance.contact_steps == 0
    clearance.observe((0.0, 0.0, 0.0))
    clearance.observe((0.05, 0.0, 0.0))
    assert clearance.contact_steps == 2
    clearance.set_obstacles(world.apply(RemoveObstacle(5)))
    assert not clearance.is_in_contact and clearance.nearest_id == 0
    assert clearance.clearance_m == pytest.approx(3.0 - 0.85 - 0.2)
    assert clearance.min_clearance_m == pytest.approx(-(0.34 + 0.1)), "the minimum forgot"
    clearance.observe((2.5, 0.0, 0.0))  # driven into the remaining one
    assert clearance.is_in_contact and clearance.contact_steps == 3


def test_a_footprint_that_is_no_polygon_is_refused():
    with pytest.raises(ValueError, match="footprint_m"):
        FootprintClearance(np.array([[0.0, 0.0], [1.0, 0.0]]))
    with pytest.raises(ValueError, match="footprint_m"):
        FootprintClearance(np.array([[0.0, 0.0], [1.0, float("nan")], [0.0, 1.0]]))


class _EveryStepClearance:
    """The clearance rule evaluated exactly at every step: what the gated tracker must equal."""

    def __init__(self, footprint):
        self.footprint, self.world = footprint, ObstacleSet()
        self.minimum, self.contact_steps, self.last = math.inf, 0, (math.inf, None)

    def set_obstacles(self, world, pose):
        self.world = world
        if pose is not None:
            self._evaluate(pose)

    def observe(self, pose):
        if self._evaluate(pose) <= 0.0:
            self.contact_steps += 1

    def _evaluate(self, pose):
        values = footprint_clearances(pose, self.footprint, self.world.obstacles)
        nearest = int(np.argmin(values)) if len(values) else None
        self.last = ((float(values[nearest]), self.world.ids[nearest]) if nearest is not None
                     else (math.inf, None))
        self.minimum = min(self.minimum, self.last[0])
        return self.last[0]


@pytest.mark.parametrize("seed", range(6))
def test_the_gated_clearance_equals_an_exact_evaluation_at_every_step(seed):
    """Drives through, past and into discs (and changes the set mid-run): every figure the
    tracker reports (last clearance, nearest id, minimum, steps in contact) is the exact
    one's, read at random moments (a read evaluates what the bound had put off)."""
    rng = np.random.default_rng(seed)
    footprint = WheelchairGeometry().footprint_vertices()
    gated, exact = FootprintClearance(footprint), _EveryStepClearance(footprint)
    world = ObstacleSet.from_obstacles(
        [Obstacle(float(x), float(y), float(r)) for x, y, r in zip(
            rng.uniform(2.0, 18.0, 4), rng.uniform(-1.5, 1.5, 4), rng.uniform(0.1, 0.5, 4))])
    gated.set_obstacles(world)
    exact.set_obstacles(world, None)
    x, y, yaw, pose = 0.0, 0.0, 0.0, None
    for step in range(3000):
        yaw += rng.normal(0.0, 0.05)
        x, y = x + 0.01 * math.cos(yaw), y + 0.01 * math.sin(yaw)
        pose = (x, y, yaw)
        gated.observe(pose)
        exact.observe(pose)
        assert gated.is_in_contact == (exact.last[0] <= 0.0)  # read every step, as the plant
        if step == 1500:  # a disc placed just ahead of the vehicle
            world = world.apply(AddObstacle(Obstacle(x + 1.0, y, 0.3), 9))
            gated.set_obstacles(world)
            exact.set_obstacles(world, pose)
        if rng.random() < 0.02 or step == 2999:
            assert gated.min_clearance_m == exact.minimum
            assert (gated.clearance_m, gated.nearest_id) == exact.last
            assert gated.contact_steps == exact.contact_steps
    assert exact.minimum < 1.0, "the drive never came near a disc"
