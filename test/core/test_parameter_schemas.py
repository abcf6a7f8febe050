"""Every bound and choice a node's schema declares is enforced at construction (no rclpy)."""

from __future__ import annotations

import dataclasses
import enum

import pytest

from epc_ros.core.control.controller import ControllerParameters
from epc_ros.core.control.elastic import NormalInputMethod
from epc_ros.core.parameters import (
    is_parameter_schema,
    parameter,
    parameter_schema,
    parameter_specs,
)
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph.nodes import NODES, closest_name

from helpers.parameter_cases import violations

CASES = violations()


def test_the_table_covers_every_node_and_kind_of_rule():
    assert {case.node for case in CASES} == set(NODES) - {"operator"}  # operator: no bounds
    assert {case.rule for case in CASES} == {"choice", "minimum", "maximum"}


@pytest.mark.parametrize("case", CASES, ids=[case.id for case in CASES])
def test_each_violation_is_refused_at_construction_naming_field_and_value(case):
    with pytest.raises(ValueError) as caught:
        case.slot.schema(**{case.spec.name: case.value})
    message = str(caught.value)
    assert case.spec.name in message and repr(case.value) in message


def test_every_schema_in_the_graph_validates_at_construction():
    for spec in NODES.values():
        for slots in spec.parameters.values():
            for slot in slots:
                assert is_parameter_schema(slot.schema), slot.schema.__name__


def test_a_schema_without_the_decorator_cannot_be_used():
    @dataclasses.dataclass(frozen=True)
    class Forgetful:
        gain: float = parameter(1.0, minimum=0.0, description="a gain")

    with pytest.raises(TypeError, match="parameter_schema"):
        parameter_specs(Forgetful)


def test_the_measured_controller_bugs_are_refused():
    for bad in ({"normal_input_method": 4}, {"max_deceleration_mps2": 0.0},
                {"pose_timeout_s": 0.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            ControllerParameters(**bad)


def test_an_option_takes_its_ros_value_and_refuses_others_listing_the_allowed():
    assert ControllerParameters(normal_input_method=2).normal_input_method is (
        NormalInputMethod.VEHICLE_NORMAL)
    assert ControllerParameters(vehicle="scooter").vehicle is VehicleKind.SCOOTER
    with pytest.raises(ValueError, match=r"one of \(1, 2, 3\), got '2'"):
        ControllerParameters(normal_input_method="2")
    with pytest.raises(ValueError, match=r"one of \('wheelchair', 'scooter'\)"):
        ControllerParameters(vehicle="bicycle")


def test_cross_field_rules_run_after_the_field_checks():
    class Kind(enum.Enum):
        A = "a"

    @parameter_schema
    class Pair:
        low: float = parameter(0.0, minimum=0.0, description="low")
        high: float = parameter(1.0, minimum=0.0, description="high")
        kind: Kind = parameter(Kind.A, description="kind")

        def __post_init__(self) -> None:
            if self.low > self.high:
                raise ValueError("Pair.low must be <= high")

    with pytest.raises(ValueError, match="low must be in"):
        Pair(low=-1.0, high=-2.0)
    with pytest.raises(ValueError, match="<= high"):
        Pair(low=2.0)
    assert Pair(kind="a").kind is Kind.A


def test_closest_name_finds_a_misspelling_and_a_missing_prefix():
    names = NODES["controller"].parameter_names(VehicleKind.WHEELCHAIR)
    assert closest_name("max_sped_mps", names) == "max_speed_mps"
    assert closest_name("k_p", names) in ("wheelchair.k_p", "scooter.k_p")
