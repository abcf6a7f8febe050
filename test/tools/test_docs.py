"""README's parameter tables are what the schemas say (regenerate with `epc-ros docs`)."""

from epc_ros.tools import docs


def test_readme_parameter_tables_are_up_to_date():
    readme = docs.ROOT / "README.md"
    assert docs.update_readme(readme.read_text()) == readme.read_text(), (
        "README.md is out of date: run `tools/with_env.sh epc-ros docs`")


def test_every_node_documents_its_parameters():
    tables = docs.parameter_tables()
    for name in docs.node_names():
        assert f"### `{name}` parameters" in tables
