"""The bridge's configuration is its schema: one field per parameter, each defaulting to the schema's default;
importing the schema loads no Pinocchio."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import fields
from enum import Enum

from mm_sim.bridge_config import PARAMETERS, BridgeConfig


def test_the_config_has_one_field_per_parameter_defaulting_to_the_schemas_default() -> None:
    defaults = {f.name: f.default for f in fields(BridgeConfig)}
    assert list(defaults) == list(PARAMETERS)
    for name, spec in PARAMETERS.items():
        default = defaults[name]
        assert (default.value if isinstance(default, Enum) else default) == spec.default, name


def test_importing_the_bridge_schema_loads_no_pinocchio() -> None:
    code = "import sys, mm_sim.bridge_config; print('pinocchio' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert done.stdout.strip() == "False", done.stdout + done.stderr
