"""Import every command module so that each registers itself on the app."""

from __future__ import annotations

# Each module below adds its commands to cvatool.cli._app.app when imported.
from . import (  # noqa: F401
    classify_cmd,
    convert_cmd,
    evaluate_cmd,
    identify_cmd,
    inspect_cmd,
    learn_cmd,
    minari_cmd,
    predict_cmd,
    reproduce_cmd,
    sim_cmd,
)
