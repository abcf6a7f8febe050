"""`epc-ros rerun <bag> [--set name=value ...] [--out DIR]`: the controller again, offline.

No DDS: the bag's inputs go straight through ``ElasticPathController`` (the class the node runs),
tick by tick, with the inputs each recorded tick used (``epc_ros.bag.controller_inputs``), the
guiding path stored in the bag (``/epc/path_definition``) and the controller parameters of the
run (``params.yaml`` next to the bag, as ``epc-ros sim`` writes it; else the defaults, or
``--params-file``), changed by ``--set``. With the run's own parameters the recorded commands are
reproduced (to 1e-9, checked by the tests); changed parameters give what the controller would
have commanded instead. The re-run is open loop: the poses are the recorded ones.

The new bag holds the re-run's ``/epc/state`` and commands, the inputs it used (``/odom``,
``/user_intent``, ``/joint_states``) and the path definition, so ``epc-ros compare`` and
``epc-ros report`` read it like any run.
"""

from __future__ import annotations

import argparse
import dataclasses
import heapq
import math
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from epc_ros.bag.controller_inputs import (
    ControllerInputs,
    MissingPathDefinitionError,
    pose_sample,
    read_controller_inputs,
    samples_for_ticks,
    topic_names,
    without_unread_tail,
)
from epc_ros.bag.reader import BagReader, BagReadError
from epc_ros.bag.typestore import typestore
from epc_ros.bag.writer import BagWriter
from epc_ros.core.control.controller import (
    CONTROLLER_SCHEMAS,
    ControllerNodeParameters,
    ControllerOutput,
    ElasticPathController,
    SteeringSample,
    steering_sample_from_joints,
)
from epc_ros.core.control.driver_logic import asked_splay_fraction
from epc_ros.core.files.path_files import load_path_file, load_path_yaml
from epc_ros.core.kinematics.scooter_geometry import ScooterGeometry
from epc_ros.core.parameters import parameter_specs
from epc_ros.core.units import NS_PER_S
from epc_ros.graph import names
from epc_ros.graph.nodes import flat_parameters, params_file_key

__all__ = [
    "CONTROLLER_SCHEMAS",
    "RerunResult",
    "controller_parameters",
    "main",
    "missing_inputs",
    "rerun",
    "run_parameters_file",
]

STATE_FIELDS = ("s", "y", "heading_error", "orientation_error", "curvature", "speed",
                "alpha_translation", "alpha_rotation", "normal_input", "torque_input", "u_y",
                "u_theta", "front_wheel_angle", "curvature_command", "turn_rate")
OUTPUT_FIELDS = ("s_m", "lateral_m", "heading_error_rad", "orientation_error_rad",
                 "curvature_per_m", "speed_mps", "alpha_translation", "alpha_rotation",
                 "normal_input", "torque_input", "u_y", "u_theta", "front_wheel_angle_rad",
                 "curvature_command_per_m", "turn_rate_rad_s")


# ------------------------------------------------------------------------------ parameters
def run_parameters_file(bag: Path) -> Path | None:
    """The params.yaml of the run a bag belongs to (run_dir/params.yaml, bag = run_dir/bag)."""
    bag = Path(bag).resolve()
    for directory in (bag if bag.is_dir() else bag.parent, bag.parent, bag.parent.parent):
        candidate = directory / "params.yaml"
        if candidate.is_file():
            return candidate
    return None


def _controller_section(document: dict, node_name: str) -> dict:
    for key in (params_file_key(node_name), node_name, "/" + node_name, "/**"):
        section = (document or {}).get(key)
        if isinstance(section, dict) and isinstance(section.get("ros__parameters"), dict):
            return section["ros__parameters"]
    return {}


def _schema_field(name: str) -> tuple[str, str] | None:
    prefix, _, field = name.rpartition(".")
    schema = CONTROLLER_SCHEMAS.get(prefix)
    if schema is None or field not in {spec.name for spec in parameter_specs(schema)}:
        return None
    return prefix, field


def controller_parameters(params_file: Path | None, sets: list[str], *,
                          node_name: str = "controller") -> dict[str, Any]:
    """{prefix: validated schema} from a ROS params file's controller section and ``--set``.

    Raises:
        ValueError: a ``--set`` entry is malformed or names no controller parameter, or a value
            breaks its schema (the message names the parameter).
    """
    changes: dict[str, dict[str, Any]] = {prefix: {} for prefix in CONTROLLER_SCHEMAS}
    if params_file is not None:
        document = yaml.safe_load(Path(params_file).read_text()) or {}
        for name, value in flat_parameters(_controller_section(document, node_name)).items():
            target = _schema_field(name)
            if target is not None:  # use_sim_time and the like are not the controller's
                changes[target[0]][target[1]] = value
        if not changes["drive"]:
            # A run whose parameters name no drive.* predates the wheelchair's lag
            # compensation: its controller commanded the law as it is (tau = 0).
            changes["drive"]["time_constant_s"] = 0.0
        if "compensate_command_hold" not in changes["drive"]:
            # Runs from before the hold was accounted for led by tau alone.
            changes["drive"]["compensate_command_hold"] = False
        for law in ("wheelchair", "scooter"):
            if "elastic_damping" not in changes[law]:
                # Runs from before the damping option scaled k_v by (1 - alpha).
                changes[law]["elastic_damping"] = "one_minus_alpha"
        if "law" not in changes["free_mode"]:
            # Runs from before the virtual caster: the Scooter's MANUAL mode translated.
            changes["free_mode"]["law"] = "translation"
    for entry in sets:
        name, separator, text = entry.partition("=")
        if not separator or not name:
            raise ValueError(f"--set expects name=value, got {entry!r}")
        target = _schema_field(name.strip())
        if target is None:
            raise ValueError(f"--set {name}: not a controller parameter")
        changes[target[0]][target[1]] = yaml.safe_load(text)
    values = {}
    for prefix, schema in CONTROLLER_SCHEMAS.items():
        fields = {k: tuple(v) if isinstance(v, list) else v for k, v in changes[prefix].items()}
        try:
            values[prefix] = schema(**fields)
        except (TypeError, ValueError) as err:
            raise ValueError(f"invalid controller parameter ({prefix or 'controller'}): {err}"
                             ) from err
    return values


# ---------------------------------------------------------------------------------- re-run
@dataclasses.dataclass(frozen=True, slots=True)
class RerunResult:
    """What a re-run did: ticks, time taken, and how far it is from the recorded run."""

    ticks: int
    wall_time_s: float
    max_state_difference: float
    max_command_difference: float
    mode_mismatches: int
    output_bag: Path | None
    damage: tuple[str, ...]

    @property
    def ticks_per_s(self) -> float:
        return self.ticks / self.wall_time_s if self.wall_time_s > 0 else math.inf


def _steering_samples(inputs: ControllerInputs, geometry: ScooterGeometry,
                      max_curvature_per_m: float) -> list[SteeringSample | None]:
    """Each joint_states sample as the node's SteeringSample (in arrival order, as the node
    computes them: each one's reference direction is the previous one's angle)."""
    samples: list[SteeringSample | None] = []
    latest: SteeringSample | None = None
    for joint in inputs.joints:
        sample = steering_sample_from_joints(joint.stamp_ns, joint.positions, geometry, latest,
                                             max_curvature_per_m=max_curvature_per_m)
        samples.append(sample)
        latest = sample if sample is not None else latest
    return samples


def _message_builders():
    store = typestore()
    types = store.types
    time_type = types["builtin_interfaces/msg/Time"]
    header_type = types["std_msgs/msg/Header"]

    def stamp(ns: int):
        seconds, nanoseconds = divmod(int(ns), NS_PER_S)
        return time_type(sec=seconds, nanosec=nanoseconds)

    def header(ns: int, frame_id: str):
        return header_type(stamp=stamp(ns), frame_id=frame_id)

    return store, types, stamp, header


def _state_message(output: ControllerOutput, frame_id: str, method: int, builders):
    _store, types, stamp, header = builders
    values = {field: float(getattr(output, attribute))
              for field, attribute in zip(STATE_FIELDS, OUTPUT_FIELDS)}
    return types["epc_ros_msgs/msg/ElasticState"](
        header=header(output.stamp_ns, frame_id), normal_input_method=int(method),
        mode=int(output.mode), fault_reason=output.fault_reason,
        reason_code=int(output.reason_code),
        limits_engaged=int(output.limits), end_of_path=bool(output.end_of_path),
        input_stamp=stamp(output.input_stamp_ns), **values)


def _command_message(output: ControllerOutput, *, scooter: bool, stamped: bool, base: str,
                     builders):
    _store, types, _stamp, header = builders
    if scooter:
        return "epc_ros_msgs/msg/SteeringCommand", types["epc_ros_msgs/msg/SteeringCommand"](
            header=header(output.stamp_ns, base),
            front_wheel_angle=float(output.front_wheel_angle_rad),
            curvature=float(output.curvature_command_per_m),
            immobilize=bool(output.immobilize),
            splay_fraction=float(output.splay_fraction))
    vector = types["geometry_msgs/msg/Vector3"]
    twist = types["geometry_msgs/msg/Twist"](
        linear=vector(x=float(output.speed_mps), y=0.0, z=0.0),
        angular=vector(x=0.0, y=0.0, z=float(output.turn_rate_rad_s)))
    if not stamped:
        return "geometry_msgs/msg/Twist", twist
    return "geometry_msgs/msg/TwistStamped", types["geometry_msgs/msg/TwistStamped"](
        header=header(output.stamp_ns, base), twist=twist)


def _command_values(message, scooter: bool) -> tuple[float, ...]:
    if scooter:
        # Compared as the splay each wheel is asked for (immobilize is the full one): bags
        # recorded before the graded splay carry no splay_fraction.
        return (message.front_wheel_angle, message.curvature,
                asked_splay_fraction(message.immobilize, getattr(message, "splay_fraction", 0.0)))
    twist = getattr(message, "twist", message)
    return (twist.linear.x, twist.angular.z)


def _output_command_values(output: ControllerOutput, scooter: bool) -> tuple[float, ...]:
    if scooter:
        return (output.front_wheel_angle_rad, output.curvature_command_per_m,
                asked_splay_fraction(output.immobilize, output.splay_fraction))
    return (output.speed_mps, output.turn_rate_rad_s)


def missing_inputs(inputs: ControllerInputs, namespace: str = "/", *, scooter: bool,
                   path_file_given: bool) -> list[str]:
    """Each input a re-run needs that the bag lacks (a topic missing or empty), as
    "<topic> (<what it is>)": the controller's ticks, the guiding path (unless a path file
    is given), odometry, user intent and, for a Scooter, joint states."""
    resolved = topic_names(namespace)
    needed = [
        (names.ELASTIC_STATE, inputs.ticks, "the controller's recorded ticks"),
        (names.PATH_DEFINITION, inputs.path_definitions or path_file_given,
         "the guiding path, or give --path-file"),
        (names.ODOM, inputs.odometry, "odometry"),
        (names.USER_INTENT, inputs.intents, "user intent"),
    ]
    if scooter:
        needed.append((names.JOINT_STATES, inputs.joints, "the Scooter's steering joints"))
    return [f"{resolved[name]} ({what})" for name, present, what in needed if not present]


def rerun(bag: Path, *, out: Path | None = None, sets: list[str] | None = None,
          params_file: Path | None = None, path_file: Path | None = None,
          namespace: str = "/") -> RerunResult:
    """Re-run the controller on a bag (see the module docstring).

    Args:
        bag: the recorded run's bag.
        out: bag directory to write (None: compute and compare only).
        sets: ``name=value`` parameter changes (ROS names, e.g. ``wheelchair.k_p=4.0``).
        params_file: a ROS params file (default: the run's params.yaml next to the bag).
        path_file: a guiding path file, when the bag holds no path definition.
        namespace: the controller's namespace in the bag.

    Raises:
        BagReadError: unreadable bag, or inputs missing (every one named, see
            :func:`missing_inputs`); MissingPathDefinitionError (a BagReadError): among them
            the path definition, and no ``path_file``; ValueError: a bad parameter.
    """
    if out is not None and Path(out).exists() and any(Path(out).iterdir()):
        raise FileExistsError(f"{out} exists already, not overwriting")
    params_file = params_file or run_parameters_file(bag)
    values = controller_parameters(params_file, list(sets or ()))
    inputs = read_controller_inputs(bag, namespace=namespace, require_path=False)
    settings: ControllerNodeParameters = values["node"]
    core = ElasticPathController(
        values[""], wheelchair=values["wheelchair"], scooter=values["scooter"],
        elastic_translation=values["elastic_translation"],
        elastic_rotation=values["elastic_rotation"], orientation=values["orientation"],
        drive=values["drive"], wheelchair_geometry=values["wheelchair_geometry"],
        free_mode=values["free_mode"])
    scooter = core.vehicle.value == "scooter"
    lacking = missing_inputs(inputs, namespace, scooter=scooter or inputs.is_scooter,
                             path_file_given=path_file is not None)
    if lacking:
        # Everything at once, so that one more option or recording is never followed by a
        # second refusal naming the next missing piece.
        error = (MissingPathDefinitionError if any("--path-file" in entry for entry in lacking)
                 else BagReadError)
        raise error(f"{bag}: cannot re-run, the bag lacks {'; '.join(lacking)}")
    if inputs.command_type and scooter != inputs.is_scooter:
        raise ValueError(f"{bag}: recorded commands are {inputs.command_type} but the "
                         f"controller parameters say vehicle={core.vehicle.value}")
    steering = (_steering_samples(inputs, values["scooter_geometry"],
                                  core.scooter.max_curvature_per_m) if scooter else [])
    definitions = list(inputs.path_definitions)
    resolved_topics = topic_names(namespace)
    definition_topic = resolved_topics[names.PATH_DEFINITION]
    if path_file is not None:
        core.set_path(load_path_file(path_file))
        current_definition = None
    else:
        current_definition = definitions[0][1]
        core.set_path(load_path_yaml(current_definition, filename=definition_topic))
    switches = sorted([(log, "path", text) for log, text in definitions[1:]]
                      + [(log, "lock", flag) for log, flag in inputs.locks]
                      + [(log, "manual", flag) for log, flag in inputs.manuals],
                      key=lambda item: item[0])
    builders = _message_builders()
    method = core.params.normal_input_method

    tick_records: list[tuple[int, str, bytes]] = []
    max_state = max_command = 0.0
    mismatched_modes = 0
    next_switch = 0
    started = time.perf_counter()
    pairs = samples_for_ticks(inputs)
    if inputs.damage:
        pairs = without_unread_tail(inputs, pairs)
    outputs = []
    for pair in pairs:
        tick = pair.tick
        while next_switch < len(switches) and switches[next_switch][0] <= tick.log_time_ns:
            _log, kind, value = switches[next_switch]
            next_switch += 1
            if kind == "path" and value != current_definition:
                current_definition = value
                core.set_path(load_path_yaml(value, filename=definition_topic))
            elif kind == "lock":
                core.locked = value
            elif kind == "manual":
                core.manual = value
        steering_sample = (steering[pair.joints] if scooter and pair.joints is not None
                           else None)
        pose, fault = None, ""
        if pair.odometry is not None:
            odometry = inputs.odometry[pair.odometry]
            if odometry.frame_id != settings.path_frame_id:
                fault = (f"odometry frame '{odometry.frame_id}' is not the path frame "
                         f"'{settings.path_frame_id}'")
            angle = (steering_sample.front_wheel_angle_rad
                     if scooter and steering_sample is not None else None)
            pose = pose_sample(odometry, front_wheel_angle_rad=angle)
        intent = inputs.intents[pair.intent][1] if pair.intent is not None else None
        output = core.step(tick.stamp_ns, pose, intent, steering_sample, fault=fault)
        outputs.append(output)
    wall_time_s = time.perf_counter() - started

    for pair, output in zip(pairs, outputs):
        recorded = pair.tick.state
        for field, attribute in zip(STATE_FIELDS, OUTPUT_FIELDS):
            max_state = max(max_state, abs(getattr(recorded, field) - getattr(output, attribute)))
        mismatched_modes += int(int(recorded.mode) != int(output.mode))
        command = inputs.commands.get(pair.tick.stamp_ns)
        if command is not None:
            for a, b in zip(_command_values(command, scooter),
                            _output_command_values(output, scooter)):
                max_command = max(max_command, abs(a - b))
        if out is not None:
            tick_records += _tick_records(output, resolved_topics, scooter, settings, method,
                                          builders, pair.tick.log_time_ns)
    if out is not None:
        _write_output(out, inputs, resolved_topics, scooter, settings, tick_records)
    return RerunResult(len(outputs), wall_time_s, max_state, max_command, mismatched_modes,
                       out, tuple(str(d) for d in inputs.damage))


def _write_output(out: Path, inputs: ControllerInputs, resolved_topics: dict[str, str],
                  scooter: bool,
                  settings: ControllerNodeParameters, tick_records: list[tuple[int, str, bytes]]
                  ) -> None:
    """The new bag: the re-run's state and commands, and the inputs and path as recorded
    (so it is a self-contained run), all in log-time order."""
    store = typestore()
    command_topic = resolved_topics[names.STEERING_COMMAND if scooter else names.CMD_VEL]
    command_type = ("epc_ros_msgs/msg/SteeringCommand" if scooter
                    else "geometry_msgs/msg/TwistStamped" if settings.publish_stamped_twist
                    else "geometry_msgs/msg/Twist")
    copied = [resolved_topics[n] for n in (names.ODOM, names.USER_INTENT, names.JOINT_STATES,
                                           names.PATH_DEFINITION, names.LOCK, names.MANUAL)
              if resolved_topics[n] in inputs.topics]
    with BagWriter(out, store=store) as writer, BagReader(inputs.bag) as reader:
        writer.add_topic(resolved_topics[names.ELASTIC_STATE], "epc_ros_msgs/msg/ElasticState")
        writer.add_topic(command_topic, command_type)
        for topic in copied:
            info = reader.topics[topic]
            writer.add_topic(topic, info.msgtype, offered_qos_profiles=info.offered_qos_profiles)
        recorded = ((r.log_time_ns, r.topic, r.data)
                    for r in reader.messages(copied, deserialize=False))
        for log_time_ns, topic, data in heapq.merge(recorded, tick_records,
                                                    key=lambda item: item[0]):
            writer.write(topic, data, log_time_ns)


def _tick_records(output: ControllerOutput, resolved_topics: dict[str, str], scooter: bool,
                  settings: ControllerNodeParameters, method: int, builders,
                  log_time_ns: int) -> list[tuple[int, str, bytes]]:
    """One tick's command and state, serialized, at the recorded tick's log time."""
    store = builders[0]
    state = _state_message(output, settings.path_frame_id, method, builders)
    msgtype, command = _command_message(output, scooter=scooter,
                                        stamped=settings.publish_stamped_twist,
                                        base=settings.base_frame_id, builders=builders)
    command_topic = resolved_topics[names.STEERING_COMMAND if scooter else names.CMD_VEL]
    return [(log_time_ns, command_topic, bytes(store.serialize_cdr(command, msgtype))),
            (log_time_ns, resolved_topics[names.ELASTIC_STATE],
             bytes(store.serialize_cdr(state, "epc_ros_msgs/msg/ElasticState")))]


def main(argv: list[str], prog: str = "epc-ros rerun") -> int:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="the recorded run's bag (directory or .mcap)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="change a controller parameter (ROS name, e.g. "
                        "wheelchair.k_p=4.0); repeatable")
    parser.add_argument("--params-file", type=Path,
                        help="ROS params file (default: params.yaml of the run, if any)")
    parser.add_argument("--path-file", type=Path,
                        help="guiding path file, for a bag without /epc/path_definition")
    parser.add_argument("--namespace", default="/", help="the controller's namespace")
    parser.add_argument("--out", type=Path, help="bag directory to write (must not exist)")
    options = parser.parse_args(argv)
    try:
        result = rerun(options.bag, out=options.out, sets=options.set,
                       params_file=options.params_file, path_file=options.path_file,
                       namespace=options.namespace)
    except (BagReadError, ValueError, FileExistsError) as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 1
    for damage in result.damage:
        print(f"{prog}: warning: bag damaged, re-ran the part before it: {damage}",
              file=sys.stderr)
    rows = [("ticks", result.ticks), ("wall time [s]", f"{result.wall_time_s:.3f}"),
            ("speed [ticks/s]", f"{result.ticks_per_s:.0f}"),
            ("max |state - recorded|", f"{result.max_state_difference:.3g}"),
            ("max |command - recorded|", f"{result.max_command_difference:.3g}"),
            ("ticks whose mode differs", result.mode_mismatches),
            ("output bag", result.output_bag or "(none: --out not given)")]
    for name, value in rows:
        print(f"{name:>26}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
