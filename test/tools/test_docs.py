"""README's topic and parameter tables are what the graph spec says (regenerate with
`epc-ros docs`)."""

from epc_ros.tools import docs


def test_readme_parameter_tables_are_up_to_date():
    readme = docs.ROOT / "README.md"
    assert docs.update_readme(readme.read_text()) == readme.read_text(), (
        "README.md is out of date: run `tools/with_env.sh epc-ros docs`")


def test_every_node_documents_its_parameters_for_every_vehicle():
    from epc_ros.core.parameters import parameter_specs
    from epc_ros.graph.nodes import NODES

    tables = docs.parameter_tables()
    assert docs.table_problems() == []
    for name in docs.node_names():
        assert f"### `{name}` parameters" in tables
        spec = NODES[name]
        for vehicle, slots in spec.parameters.items():
            heading = (f"### `{name}` parameters" if spec.is_vehicle_independent()
                       else f"### `{name}` parameters ({vehicle.value})")
            table = tables.split(heading + "\n", 1)[1].split("\n### ", 1)[0]
            for slot in slots:
                for field in parameter_specs(slot.schema):
                    assert f"| `{slot.ros_name(field.name)}` |" in table, (heading, field.name)


def test_the_topic_table_lists_every_endpoint_of_every_node_and_vehicle():
    from epc_ros.core.vehicle import VehicleKind
    from epc_ros.graph.nodes import NODES

    rows = docs.topic_table().splitlines()[2:]
    assert {row.split(" | ")[0].strip("| `") for row in rows} == set(docs.node_names())
    for name in docs.node_names():
        for vehicle in VehicleKind:
            row = next(r for r in rows if r.startswith(f"| `{name}` | ")
                       and r.split(" | ")[1] in (vehicle.value, "both"))
            _, _, subscribes, publishes = row.strip("| ").split(" | ")
            endpoints = NODES[name].endpoints_for(vehicle)
            for cell, listed in ((subscribes, endpoints.subscriptions),
                                 (publishes, endpoints.publications)):
                assert cell.count("`") == 2 * len(listed), (name, vehicle, cell)
                for endpoint in listed:
                    assert (f"`{endpoint.topic}` {endpoint.msgtype.rsplit('/', 1)[-1]} "
                            f"({endpoint.role.value.replace('_', ' ')})") in cell


def test_a_node_declaring_parameters_without_a_spec_fails_the_check(monkeypatch, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# x\n\n## Nodes\n")
    monkeypatch.setattr(docs, "NODES", {name: spec for name, spec in docs.NODES.items()
                                        if name != "recorder"})
    assert docs.main(["--readme", str(readme)]) == 1        # written, but reported
    assert docs.main(["--check", "--readme", str(readme)]) == 1
    assert any("recorder" in problem for problem in docs.table_problems())
