"""The wheelchair on its lagging drive: the bundled guided scenarios close the designed loop.

The in-process chain (``identify.simulate_guided_run``) is the simulated graph's own: the same
plant (lag 0.15 s, 6 rad/s^2, 4096-count encoders), odometry (tracking the angle inside each
count, as config/wheelchair.yaml sets it), controller and driver objects, ticked as lockstep
does.
"""

from pathlib import Path

import numpy as np
import pytest

from epc_ros.core.sim.plant_models import WheelchairPlantParameters
from epc_ros.core.sim.scenario import load_scenario
from epc_ros.core.sim.simulation import second_order_response
from epc_ros.tools.identify import fit_lateral_response, simulate_guided_run

pytest.importorskip("mcap")  # rerun.controller_parameters reads params through the bag tools

from epc_ros.tools.rerun import controller_parameters  # noqa: E402

REPOSITORY = Path(__file__).resolve().parents[2]
SCENARIOS = ("wheelchair_line_guided", "wheelchair_sine_guided")
K = 4.0


def _run(name, *, tau_s=None, compensated=True):
    scenario = load_scenario(REPOSITORY / "config" / "scenarios" / f"{name}.yaml")
    sets = [] if compensated else ["drive.time_constant_s=0.0"]
    values = controller_parameters(REPOSITORY / "config" / "wheelchair.yaml", sets)
    assert values["wheelchair"].k_p == K and values["wheelchair"].k_v == K
    assert values[""].max_speed_mps == 0.8
    plant = (WheelchairPlantParameters() if tau_s is None
             else WheelchairPlantParameters(motor_time_constant_s=tau_s))
    return simulate_guided_run(scenario, values, plant=plant)


def test_the_fit_recovers_the_designed_loop():
    s = np.linspace(0.0, 8.0, 1200) ** 1.3 / 8.0 ** 0.3  # uneven spacing, as ticks are
    y = second_order_response(s, 0.0, 1.0, K, K)
    fit = fit_lateral_response(s, y, np.full(s.size, np.pi / 4), np.zeros(s.size),
                               stiffness=K, damping=K)
    assert fit.stiffness == pytest.approx(K, rel=0.01)
    assert fit.damping == pytest.approx(K, rel=0.01)
    assert fit.residual < 0.02
    assert fit.max_error_m < 1e-4


@pytest.fixture(scope="module")
def runs():
    return {(name, compensated): _run(name, compensated=compensated)
            for name in SCENARIOS for compensated in (True, False)}


@pytest.mark.parametrize("name", SCENARIOS)
def test_compensated_loop_is_the_designed_one_on_the_lagging_drive(runs, name):
    run = runs[(name, True)]
    fit = run.response(stiffness=K, damping=K)
    assert abs(fit.stiffness - K) <= 0.05 * K
    assert abs(fit.damping - K) <= 0.05 * K
    assert fit.max_error_m <= 5e-3
    assert fit.limits == 0  # no limit bit in the fitted window (DRIVE_ACCELERATION included)
    assert not run.is_driver_limited.any()  # the driver's rate limits never clip the command
    # The motion itself (ground truth) is the designed response to within the fit's floor.
    truth = fit_lateral_response(run.true_s_m, run.true_lateral_m, run.heading_error_rad,
                                 run.curvature_per_m, stiffness=K, damping=K, alpha=run.alpha)
    assert truth.residual <= 0.02
    # Read through 4096-count encoders and tracked inside the counts, /epc/state's y adds
    # ~1 % of y'' noise to the fit's own floor of 1.1-1.2 %.
    assert fit.residual <= 0.02
    plain = runs[(name, False)].response(stiffness=K, damping=K)
    assert plain.max_error_m > 5 * fit.max_error_m
    assert abs(plain.stiffness - K) > 0.2 * K


@pytest.mark.parametrize("name", SCENARIOS)
def test_compensated_command_is_no_rougher(runs, name):
    change = {compensated: np.sqrt(np.mean(np.diff(runs[(name, compensated)].turn_rate_rad_s)**2))
              for compensated in (True, False)}
    assert change[True] <= 1.5 * change[False]


def test_ideal_encoders_leave_only_the_fits_floor():
    scenario = load_scenario(REPOSITORY / "config" / "scenarios" / "wheelchair_sine_guided.yaml")
    values = controller_parameters(REPOSITORY / "config" / "wheelchair.yaml", [])
    run = simulate_guided_run(scenario, values,
                              plant=WheelchairPlantParameters(encoder_counts_per_revolution=0))
    fit = run.response(stiffness=K, damping=K)
    assert fit.residual <= 0.02
    assert abs(fit.stiffness - K) <= 0.05 * K and abs(fit.damping - K) <= 0.05 * K


@pytest.mark.parametrize("ratio", [0.5, 0.75, 1.5, 2.0])
def test_compensation_is_robust_to_a_wrong_time_constant(ratio):
    # On the line the response is a pure transient, so it must die out; on the sine a wrong
    # model leaves a forced error of a few mm that follows the curvature (bench figures).
    name = "wheelchair_line_guided"
    tau = ratio * 0.15
    lead = _run(name, tau_s=tau)
    plain = _run(name, tau_s=tau, compensated=False)
    for result in (lead, plain):
        assert abs(result.lateral_m[-1]) < 1e-3
        # No limit cycle: the last 2 s stay within a millimetre.
        assert np.max(np.abs(result.lateral_m[-200:])) < 1e-3
    lead_error = lead.response(stiffness=K, damping=K).max_error_m
    plain_error = plain.response(stiffness=K, damping=K).max_error_m
    if ratio >= 0.75:
        assert lead_error < plain_error
    else:
        assert lead_error <= 1.5 * plain_error


@pytest.mark.parametrize("gain, tau, limit", [(1.0, 0.15, 6.0), (0.9, 0.25, 2.5)])
def test_drive_fit_recovers_the_simulated_drive(gain, tau, limit):
    from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry
    from epc_ros.core.sim.plant_models import WheelchairPlant
    from epc_ros.tools.identify import acceleration_limit_text, fit_drive

    params = WheelchairPlantParameters(motor_time_constant_s=tau,
                                       max_wheel_acceleration_rad_per_s2=limit)
    base = WheelchairPlant(WheelchairGeometry(), params)
    step_ns = 10_000_000
    commands, stamps, angles = [], [], []
    for index in range(400):
        t = index * 0.01
        step = 2.0 if (t > 1.5 and limit < 6.0) else 0.0  # 2 rad/s / tau needs > 2.5 rad/s^2
        wanted = np.array([2.0 * np.sin(0.8 * t), 1.5 * (1.0 - np.cos(1.1 * t)) + step])
        stamps.append(base.time_ns)
        angles.append(base.encoder_positions)
        commands.append(wanted)
        base.set_command(base.time_ns, *(gain * wanted))
        base.step(step_ns / 1e9)
    fits = fit_drive(np.array(commands), np.array(stamps), np.array(angles))
    for fit in fits.values():
        assert fit.gain == pytest.approx(gain, rel=0.01)
        assert fit.time_constant_s == pytest.approx(tau, abs=0.005)
    right = fits["right_wheel_joint"]
    if limit < 6.0:  # the step asks 8 rad/s^2 of a 2.5 rad/s^2 drive: exciting
        assert right.max_acceleration_rad_per_s2 == pytest.approx(limit, rel=0.03)
        assert acceleration_limit_text(right) == f"{right.max_acceleration_rad_per_s2:.2f} rad/s^2"
    else:  # a gentle run: the limit is never reached, so it is not guessed
        assert right.max_acceleration_rad_per_s2 is None
        assert acceleration_limit_text(right).startswith("not identifiable from this bag")


# ---- `epc-ros identify BAG`: the drive fitted from bags as a robot records them ----------

MS = 1_000_000
ENCODER_STEP_NS = 10 * MS  # joint_states at 100 Hz
COMMAND_STEP_NS = 20 * MS  # commands at 50 Hz, not in step with the encoders (as on a robot)
COMMAND_OFFSET_NS = 7 * MS
BAG_START_NS = 1_700_000_000 * 1_000_000_000  # a real clock's time


def wheel_demand(t_s: float, *, exciting: bool) -> tuple[float, float]:
    """(left, right) wheel speeds asked (rad/s): smooth sweeps, plus steps when exciting."""
    left = 2.0 * np.sin(0.8 * t_s)
    right = 1.5 * (1.0 - np.cos(1.1 * t_s))
    if exciting:  # steps of 2.5 rad/s ask 2.5 / tau rad/s^2 > 6 rad/s^2 of a 0.25 s lag
        left += 2.5 * ((t_s > 0.4) - (t_s > 1.4))
        right += 2.5 * (t_s > 0.9)
    return float(left), float(right)


def simulated_drive(*, gain, tau, limit, exciting, duration_s=2.0, wheel_demand=wheel_demand,
                    truth=None):
    """The simulated plant (4096-count encoders) driven by `wheel_demand` scaled by `gain`:
    [(log time ns, 'joint', (left, right) angle rad) | (log time ns, 'command', (l, r))].

    truth: a wheelchair (WheelchairGeometry) whose right wheel is `ratio` times the left's,
    (geometry, ratio): its ground-truth pose (x, y, yaw), driven by the plant's true wheel
    angles, is recorded as 'pose' with every encoder sample.
    """
    from epc_ros.core.estimation.odometry_fusion import (
        WheelchairGeometry,
        pose_after_displacement,
        twist_from_wheel_speeds,
    )
    from epc_ros.core.sim.plant_models import WheelchairPlant

    params = WheelchairPlantParameters(motor_time_constant_s=tau,
                                       max_wheel_acceleration_rad_per_s2=limit)
    assert params.encoder_counts_per_revolution == 4096
    base = WheelchairPlant(WheelchairGeometry(), params)
    events = [(index * ENCODER_STEP_NS, "joint")
              for index in range(int(duration_s * 1e9) // ENCODER_STEP_NS + 1)]
    events += [(COMMAND_OFFSET_NS + index * COMMAND_STEP_NS, "command")
               for index in range(int(duration_s * 1e9) // COMMAND_STEP_NS)]
    recorded = []
    now_ns = 0
    pose = np.zeros(3)
    for time_ns, kind in sorted(events):
        if time_ns > now_ns:
            before = base.wheel_positions
            base.step((time_ns - now_ns) / 1e9)
            now_ns = time_ns
            if truth is not None:
                geometry, ratio = truth
                left, right = base.wheel_positions - before
                # A right wheel `ratio` times larger rolls `ratio` times as far per radian.
                forward, turned = twist_from_wheel_speeds(geometry, left, ratio * right)
                pose = pose_after_displacement(pose, (forward, 0.0, turned))
        if kind == "joint":
            recorded.append((time_ns, kind, tuple(float(v) for v in base.encoder_positions)))
            if truth is not None:
                recorded.append((time_ns, "pose", tuple(float(v) for v in pose)))
        else:
            wanted = wheel_demand(time_ns / 1e9, exciting=exciting)
            base.set_command(time_ns, *(gain * np.asarray(wanted)))
            recorded.append((time_ns, kind, wanted))
    return recorded


def write_drive_bag(bag: Path, recorded, *, commands: str | None = "wheels",
                    joints: bool = True, command_topic: str = "/wheel_controller/commands",
                    geometry=None, pose_topic="/ground_truth", pose_type=None,
                    extra=()) -> Path:
    """A bag of `recorded` (simulated_drive) as a robot's recorder writes it: JointState on
    /joint_states, commands on `command_topic` as Float64MultiArray ('wheels'), as the
    Twist or TwistStamped of those wheel speeds on `geometry` ('twist', 'twist_stamped'),
    or none; the truth's poses on `pose_topic` as `pose_type` (Odometry or PoseStamped, None:
    not written); `extra`: more (topic, msgtype, log time ns, message) to write."""
    from epc_ros.bag.typestore import typestore
    from epc_ros.bag.writer import BagWriter
    from epc_ros.core.estimation.odometry_fusion import twist_from_wheel_speeds
    from epc_ros.core.kinematics.joints import WHEELCHAIR_JOINTS

    store = typestore()
    types = store.types
    rows = []
    for time_ns, kind, values in recorded:
        ns = BAG_START_NS + time_ns
        if kind == "joint" and joints:
            seconds, nanoseconds = divmod(ns, 1_000_000_000)
            header = types["std_msgs/msg/Header"](
                stamp=types["builtin_interfaces/msg/Time"](sec=seconds, nanosec=nanoseconds),
                frame_id="")
            message = types["sensor_msgs/msg/JointState"](
                header=header, name=list(WHEELCHAIR_JOINTS),
                position=np.asarray(values, dtype=float), velocity=np.zeros(2),
                effort=np.zeros(0))
            rows.append(("/joint_states", "sensor_msgs/msg/JointState", ns, message))
        elif kind == "command" and commands == "wheels":
            layout = types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
            message = types["std_msgs/msg/Float64MultiArray"](
                layout=layout, data=np.asarray(values, dtype=float))
            rows.append((command_topic, "std_msgs/msg/Float64MultiArray", ns, message))
        elif kind == "command" and commands in ("twist", "twist_stamped"):
            speed, turn_rate = twist_from_wheel_speeds(geometry, *values)
            vector = types["geometry_msgs/msg/Vector3"]
            twist = types["geometry_msgs/msg/Twist"](linear=vector(x=speed, y=0.0, z=0.0),
                                                     angular=vector(x=0.0, y=0.0, z=turn_rate))
            if commands == "twist":
                rows.append((command_topic, "geometry_msgs/msg/Twist", ns, twist))
                continue
            seconds, nanoseconds = divmod(ns, 1_000_000_000)
            header = types["std_msgs/msg/Header"](
                stamp=types["builtin_interfaces/msg/Time"](sec=seconds, nanosec=nanoseconds),
                frame_id="base_footprint")
            rows.append((command_topic, "geometry_msgs/msg/TwistStamped", ns,
                         types["geometry_msgs/msg/TwistStamped"](header=header, twist=twist)))
    for time_ns, kind, values in recorded:
        if kind == "pose" and pose_type is not None:
            rows.append(pose_row(types, pose_topic, pose_type, BAG_START_NS + time_ns, values))
    rows += list(extra)
    with BagWriter(bag, store=store) as writer:
        for topic, msgtype in dict.fromkeys((row[0], row[1]) for row in rows):
            writer.add_topic(topic, msgtype)
        for topic, msgtype, ns, message in sorted(rows, key=lambda row: row[2]):
            writer.write(topic, bytes(store.serialize_cdr(message, msgtype)), ns)
    return bag


def pose_row(types, topic, msgtype, ns, values):
    """(topic, msgtype, ns, message) of a pose (x, y, yaw) as Odometry or PoseStamped."""
    from epc_ros.core.units import quaternion_from_yaw

    x, y, yaw = values
    seconds, nanoseconds = divmod(ns, 1_000_000_000)
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=seconds, nanosec=nanoseconds),
        frame_id="map")
    qx, qy, qz, qw = quaternion_from_yaw(yaw)
    pose = types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
        orientation=types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))
    if msgtype == "geometry_msgs/msg/PoseStamped":
        return topic, msgtype, ns, types[msgtype](header=header, pose=pose)
    vector = types["geometry_msgs/msg/Vector3"]
    still = types["geometry_msgs/msg/Twist"](linear=vector(x=0.0, y=0.0, z=0.0),
                                             angular=vector(x=0.0, y=0.0, z=0.0))
    return topic, msgtype, ns, types[msgtype](
        header=header, child_frame_id="base_footprint",
        pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](twist=still,
                                                             covariance=np.zeros(36)))


def printed_fits(output: str) -> dict[str, tuple[float, float, float | None]]:
    """{joint: (gain, time constant s, acceleration limit rad/s^2 or None)} as printed."""
    fits = {}
    for line in output.splitlines():
        if "_wheel_joint: gain " not in line:
            continue
        joint, rest = line.strip().split(": gain ")
        gain = float(rest.split(",")[0])
        tau = float(rest.split("time constant ")[1].split(" ms")[0]) / 1000
        limit_text = rest.split("acceleration limit ")[1]
        limit = None if limit_text.startswith("not identifiable") else float(
            limit_text.split(" rad/s^2")[0])
        fits[joint] = (gain, tau, limit)
    assert len(fits) == 2, output
    return fits


@pytest.mark.parametrize("gain, tau, limit", [(0.92, 0.25, 4.0), (1.05, 0.12, 8.0)])
def test_identify_recovers_a_simulated_drive_from_its_bag(tmp_path, capsys, gain, tau, limit):
    from epc_ros.tools.identify import main

    bag = write_drive_bag(tmp_path / "drive", simulated_drive(
        gain=gain, tau=tau, limit=limit, exciting=True))
    assert main([str(bag)]) == 0
    output = capsys.readouterr().out
    for fitted in printed_fits(output).values():
        assert fitted == pytest.approx((gain, tau, limit), rel=0.05)
    assert "closed loop" not in output  # no /epc/state: only the drive is fitted
    # Without an independent pose the geometry is not fitted, and the output says so.
    assert ("wheel radius ratio and track width: not fitted (give --pose-topic: commands "
            "against encoders cannot see them)") in output


def test_a_gentle_bag_leaves_the_acceleration_limit_unidentified(tmp_path, capsys):
    import yaml

    from epc_ros.tools.identify import main

    bag = write_drive_bag(tmp_path / "gentle", simulated_drive(
        gain=1.0, tau=0.15, limit=6.0, exciting=False))
    out = tmp_path / "fitted.yaml"
    assert main([str(bag), "--out", str(out)]) == 0
    output = capsys.readouterr().out
    for gain, tau, limit in printed_fits(output).values():
        assert gain == pytest.approx(1.0, rel=0.05)
        assert tau == pytest.approx(0.15, rel=0.05)
        assert limit is None
    needed = [float(text.split(" rad/s^2")[0])
              for text in output.split("acceleration limit not identifiable from this bag "
                                       "(the run never reached it: it needed at most ")[1:]]
    assert len(needed) == 2 and max(needed) < 6.0
    # Never guessed into the params file either: the configured limit stands, and it says why.
    drive = yaml.safe_load(out.read_text())["/**/controller"]["ros__parameters"]["drive"]
    assert drive == {"time_constant_s": pytest.approx(0.15, rel=0.05)}
    assert "max_wheel_acceleration_rad_per_s2: not identifiable from this bag" in out.read_text()


def one_line_error(capsys) -> str:
    captured = capsys.readouterr()
    assert captured.err.endswith("\n") and captured.err.count("\n") == 1, captured.err
    return captured.err


@pytest.mark.parametrize("lacking", ["commands", "joint_states"])
def test_a_bag_lacking_what_the_fit_needs_says_so_in_one_line(tmp_path, capsys, lacking):
    from epc_ros.tools.identify import main

    recorded = simulated_drive(gain=1.0, tau=0.15, limit=6.0, exciting=False, duration_s=0.5)
    bag = write_drive_bag(tmp_path / lacking, recorded,
                          commands=None if lacking == "commands" else "wheels",
                          joints=lacking != "joint_states")
    assert main([str(bag)]) != 0
    error = one_line_error(capsys)
    named = {"commands": "/wheel_controller/commands (wheel-velocity commands",
             "joint_states": "/joint_states (wheel encoder angles"}
    assert named[lacking] in error
    assert all(text not in error for key, text in named.items() if key != lacking)


@pytest.mark.parametrize("stamped", [False, True])
def test_commands_from_cmd_vel_are_converted_with_the_configured_geometry(tmp_path, capsys,
                                                                          stamped):
    import yaml

    from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry
    from epc_ros.tools.identify import main

    # Not the default wheelchair: a conversion with the default geometry would misfit the gain.
    geometry = WheelchairGeometry(wheel_radius_m=0.15, track_width_m=0.62)
    params = tmp_path / "config" / "params.yaml"  # not where the run's params.yaml would be
    params.parent.mkdir()
    params.write_text(yaml.safe_dump({"/**/controller": {"ros__parameters": {
        "wheelchair_geometry": {"wheel_radius_m": 0.15, "track_width_m": 0.62}}}}))
    bag = write_drive_bag(tmp_path / "twists", simulated_drive(
        gain=0.95, tau=0.2, limit=5.0, exciting=True), geometry=geometry,
        commands="twist_stamped" if stamped else "twist", command_topic="/chair/cmd_vel")
    assert main([str(bag), "--cmd-vel-topic", "/chair/cmd_vel", "--params", str(params)]) == 0
    for fitted in printed_fits(capsys.readouterr().out).values():
        assert fitted == pytest.approx((0.95, 0.2, 5.0), rel=0.05)
    if stamped:
        return  # the rest is the message type's business no more
    # Converted on the default wheelchair (0.17 m wheels, 0.56 m track) the same twists ask
    # other wheel speeds: the fit is off, which is why the geometry is the configured one.
    assert main([str(bag), "--cmd-vel-topic", "chair/cmd_vel"]) == 0
    fits = printed_fits(capsys.readouterr().out)
    assert all(abs(gain - 0.95) > 0.05 for gain, _, _ in fits.values())
    # The wheel-velocity topic is not in this bag: one line names it and the option.
    assert main([str(bag)]) != 0
    assert "or give --cmd-vel-topic" in one_line_error(capsys)


def _controller_values(context_args, ros_domain_id):
    """What the controller node declares from `context_args` (its own rclpy context)."""
    rclpy = pytest.importorskip("rclpy")
    from rclpy.node import Node

    from epc_ros.graph.nodes import NODES
    from epc_ros.ros_io.parameters import declare_node_parameters

    context = rclpy.Context()
    rclpy.init(args=context_args, context=context, domain_id=ros_domain_id)
    try:
        node = Node("controller", namespace="/identify", context=context)
        try:
            return declare_node_parameters(node, NODES["controller"])
        finally:
            node.destroy_node()
    finally:
        context.try_shutdown()


def test_out_writes_a_params_file_the_controller_loads(tmp_path, capsys, ros_domain_id):
    import yaml

    from epc_ros.tools.identify import main

    bag = write_drive_bag(tmp_path / "drive", simulated_drive(
        gain=1.0, tau=0.22, limit=4.5, exciting=True))
    out = tmp_path / "fitted.yaml"
    assert main([str(bag), "--out", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    document = yaml.safe_load(out.read_text())
    assert list(document) == ["/**/controller"]
    drive = document["/**/controller"]["ros__parameters"]["drive"]
    assert drive["time_constant_s"] == pytest.approx(0.22, rel=0.05)
    assert drive["max_wheel_acceleration_rad_per_s2"] == pytest.approx(4.5, rel=0.05)
    # The controller node declares it after the vehicle's config, as a robot would start it
    # (a name it does not declare or a value out of its schema would stop it here).
    values = _controller_values(
        ["--ros-args", "--params-file", str(REPOSITORY / "config" / "wheelchair.yaml"),
         "--params-file", str(out)], ros_domain_id)
    assert values["drive"].time_constant_s == drive["time_constant_s"]
    assert (values["drive"].max_wheel_acceleration_rad_per_s2
            == drive["max_wheel_acceleration_rad_per_s2"])
    assert values["wheelchair"].k_p == K  # the vehicle's config is kept
    # And the offline tools read it the same way (rerun's loading of a run's params).
    assert controller_parameters(out, [])["drive"].time_constant_s == drive["time_constant_s"]


def test_an_independent_pose_fits_the_radius_ratio_and_track_width(tmp_path, capsys):
    import yaml

    from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry
    from epc_ros.tools.identify import main

    # The right wheel 2 % larger than the left, on a track wider than configured.
    truth = WheelchairGeometry(wheel_radius_m=0.17, track_width_m=0.60)
    ratio = 1.02
    # 3 s: enough driving (1.3 m) and turning (1.7 rad) to count as excited.
    recorded = simulated_drive(gain=1.0, tau=0.15, limit=6.0, exciting=True, duration_s=3.0,
                               truth=(truth, ratio))
    bag = write_drive_bag(tmp_path / "posed", recorded, pose_topic="/localization/pose",
                          pose_type="nav_msgs/msg/Odometry")  # the straight drive's: PoseStamped
    out = tmp_path / "fitted.yaml"
    assert main([str(bag), "--pose-topic", "localization/pose", "--out", str(out)]) == 0
    output = capsys.readouterr().out
    fitted_ratio = float(output.split("wheel radius ratio (right/left): ")[1].split()[0])
    fitted_track = float(output.split("track width: ")[1].split()[0]) / 1000
    assert fitted_ratio == pytest.approx(ratio, rel=0.05)
    assert abs(fitted_ratio - ratio) < 0.1 * (ratio - 1.0)  # the 2 % itself, to a tenth
    assert fitted_track == pytest.approx(0.60, rel=0.05)
    geometry = yaml.safe_load(out.read_text())["/**/controller"]["ros__parameters"][
        "wheelchair_geometry"]
    assert geometry["track_width_m"] == pytest.approx(0.60, rel=0.05)
    assert geometry["wheel_radius_m"] == pytest.approx(0.17 * (1 + ratio) / 2, rel=0.01)
    assert controller_parameters(out, [])["wheelchair_geometry"].track_width_m == \
        geometry["track_width_m"]


def test_a_straight_drive_leaves_the_geometry_unidentified(tmp_path, capsys):
    from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry
    from epc_ros.core.estimation.wheel_calibration import MIN_DISTANCE_M
    from epc_ros.tools.identify import main

    def straight(t_s, *, exciting):
        return 3.0 * min(t_s, 1.0), 3.0 * min(t_s, 1.0)

    truth = WheelchairGeometry(wheel_radius_m=0.17, track_width_m=0.60)
    recorded = simulated_drive(gain=1.0, tau=0.15, limit=6.0, exciting=False, duration_s=3.0,
                               wheel_demand=straight, truth=(truth, 1.02))
    bag = write_drive_bag(tmp_path / "straight", recorded,
                          pose_type="geometry_msgs/msg/PoseStamped")
    assert main([str(bag), "--pose-topic", "/ground_truth"]) == 0
    output = capsys.readouterr().out
    # Both wheels turned alike: the drift tells (r_r - r_l) / b, not each apart. It drove
    # far enough: the ratio is refused for its standard error, not for the distance.
    ratio_text = "wheel radius ratio (right/left): not identifiable from this bag (it drove "
    assert ratio_text in output
    assert float(output.split(ratio_text)[1].split(" m)")[0]) > MIN_DISTANCE_M
    assert "track width: not identifiable from this bag" in output


def test_a_lockstep_graphs_own_bag_gives_back_its_simulated_drive(capsys):
    from epc_ros.tools.identify import main

    # Recorded by the lockstep graph (pre-contract fixture: ideal encoders, the default drive
    # of 0.15 s and 6 rad/s^2). Its recorder logs on the sim clock as it takes messages, a
    # step or two late at times, so the run's params.yaml (driver.lockstep) has the commands
    # paired with the encoder samples they answer instead.
    bag = REPOSITORY / "test" / "fixtures" / "pre_contract_bags" / "wheelchair_short_elastic"
    assert main([str(bag / "bag")]) == 0
    output = capsys.readouterr().out
    assert "closed loop in path length" in output
    for fitted in printed_fits(output).values():
        assert fitted == pytest.approx((1.0, 0.15, 6.0), rel=0.01)
    assert "RMS angle error 0.00 mrad" in output
