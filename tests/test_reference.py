"""The generated reference pages are the code's: regenerate them when a declaration changes."""
from pathlib import Path

from mocosim.pipeline.reference import blocks, main, scenario_keys
from mocosim.pipeline.scenario.schema import Generic, HighLevel

DOCS = Path(__file__).resolve().parent.parent / "docs"


def test_the_reference_pages_equal_the_declarations():
    assert (DOCS / "scenario-keys.md").read_text() == scenario_keys() + "\n", \
        "regenerate: python -m mocosim.pipeline.reference scenario > docs/scenario-keys.md"
    assert (DOCS / "blocks.md").read_text() == blocks() + "\n", \
        "regenerate: python -m mocosim.pipeline.reference blocks > docs/blocks.md"


def test_every_scenario_key_is_described_and_listed():
    text = scenario_keys()
    for model in (HighLevel, Generic):
        for name, f in model.model_fields.items():
            assert f.description, (model.__name__, name)
            assert f"| `{f.alias or name}` |" in text
    for key in ("controller.velocity_filter", "latency.initial", "units[].values", "connections[].from"):
        assert f"| `{key}` |" in text
    assert main(["nope"]) == 2


def test_every_law_parameter_is_in_the_blocks_page():
    from mocosim.controllers.block import MODEL_PARAMS
    from mocosim.controllers.registry import BUILTIN_LAWS as LAWS

    text = blocks()
    for name, cls in LAWS.items():
        section = text.split(f"### `{name}`:")[1].split("\n### ")[0]
        for p in cls.params:
            assert (f"| `{p.name}` |" in section) is (p not in MODEL_PARAMS), (name, p.name)
        for port in cls.inputs + cls.outputs:
            assert f"`{port.name}` |" in section, (name, port.name)
