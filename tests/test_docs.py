"""[parts] The scenario field table is generated from the schema's declarations and the
registered kinds (issue 11, Deliver 5)."""

from conftest import ROOT

from tdo_mj.apps import docs
from tdo_mj.core.scenario import docs_table
from tdo_mj.parts import registry


def test_committed_scenario_readme_equals_the_generated_one():
    text = (ROOT / "scenarios" / "README.md").read_text()
    assert docs.rendered(text) == text, "run: python -m tdo_mj.apps.docs"


def test_every_key_and_kind_parameter_is_in_the_table():
    table = docs_table()
    for key in ("plant.physics_dt", "sensor.resolver.counts_per_rev", "controller",
                "divergence.max_abs_state", "reference.model_poles"):
        assert f"`{key}`" in table
    for role in ("observer", "controller"):
        for name, kind in registry.kinds(role).items():
            assert f"| `{name}` |" in table
            for p in kind.params:
                assert f"`{p.name}`" in table


def test_a_changed_declaration_changes_the_table(monkeypatch):
    kind = registry.kinds("observer")["numdiff"]
    monkeypatch.setattr(kind, "doc", "a changed description")
    assert "a changed description" in docs_table()
