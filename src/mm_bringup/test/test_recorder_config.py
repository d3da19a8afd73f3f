"""The recorder's configuration is its schema: a field per parameter (the per-topic names gathered in
`topic_names`), each defaulting to the schema's default."""

from __future__ import annotations

from dataclasses import MISSING, fields

from mm_bringup.orchestration.recorder_config import PARAMETERS, RecorderConfig, topic_parameter
from mm_description import topics


def test_the_config_has_a_field_per_parameter_defaulting_to_the_schemas_default() -> None:
    per_topic = {topic_parameter(t) for t in topics.ALL}
    assert per_topic <= set(PARAMETERS)
    defaults = {f.name: f.default for f in fields(RecorderConfig)}
    assert set(defaults) == (set(PARAMETERS) - per_topic) | {"topic_names"}
    for name, default in defaults.items():
        if default is not MISSING:
            assert default == PARAMETERS[name].default, name
