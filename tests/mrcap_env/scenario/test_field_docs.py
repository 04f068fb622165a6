"""The field reference and the template: every config field documented, with its default."""

from __future__ import annotations

import dataclasses
import json

import pytest
import yaml

from mrcap_env import PRESETS
from mrcap_env.scenario.config import Noise, RandomLayout, RewardWeights, RobotSpec, Scenario
from mrcap_env.scenario.field_docs import SECTIONS, field_docs, key_doc, markdown_reference
from mrcap_env.scenario.files import (
    KEYS,
    dump_scenario,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
)


def test_every_config_field_has_a_docstring() -> None:
    docs = field_docs()
    for cls in (Scenario, *SECTIONS.values()):
        missing = {f.name for f in dataclasses.fields(cls)} - set(docs[cls.__name__])
        assert not missing, (cls.__name__, missing)


def test_the_reference_lists_every_key_with_its_default() -> None:
    page = markdown_reference(KEYS)
    for key in KEYS:
        assert f"| `{key}` |" in page, key
    for section, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            assert f"| `{section}.{f.name}` |" in page, (section, f.name)
    assert '| `traction` | `"coulomb"` | – |' in page
    assert "| `robots.mass` | `1.8` | kg | Mass [kg]. |" in page
    assert "| `noise.delay` | `0.0` | s |" in page and "stacked" in page


def test_key_doc_reads_the_section_class() -> None:
    assert key_doc("noise.motor_lag").startswith("Time constant")
    assert key_doc("layout.area").startswith("Region")
    assert key_doc("no_such_key") == ""


@pytest.mark.parametrize("name", PRESETS)
def test_the_template_writes_every_field_and_loads_back(name) -> None:
    preset = PRESETS[name]
    text = dump_scenario(preset, template=True)
    assert load_scenario(text) == preset
    data = yaml.safe_load(text)
    assert set(data) >= set(KEYS) - {"layout", "disturbance", "failure"}
    for section, cls in (("robots", RobotSpec), ("reward", RewardWeights), ("noise", Noise)):
        assert set(data[section]) >= {f.name for f in dataclasses.fields(cls)}, section
    if preset.layout is None:  # a left-out section is listed as comments
        for f in dataclasses.fields(RandomLayout):
            assert f"#   {f.name}: " in text, f.name
    full = scenario_to_dict(preset, every_field=True)
    assert scenario_from_dict(json.loads(json.dumps(full))) == preset
