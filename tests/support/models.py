"""Stand-ins for the model factories, patched at every place a caller looks them up.

The model classes are defined in one module and re-exported by their subpackage; the CLI
and the studies take them from the subpackage, calibration from the module. A test that
must see "no model was built" patches both, so it fails if either path builds one.
"""

from __future__ import annotations

import importlib
from typing import Any

import pytest

LOOKUPS: dict[str, tuple[str, ...]] = {
    "AxisymIndentationModel": ("tissuebench.physics.indentation.model",
                               "tissuebench.physics.indentation"),
    "ForearmIndentationModel": ("tissuebench.physics.indentation.forearm3d",),
    "suction_model": ("tissuebench.physics.suction.model", "tissuebench.physics.suction"),
}


def patch_model(monkeypatch: pytest.MonkeyPatch, name: str, replacement: Any) -> None:
    """Replace the model factory ``name`` (a key of :data:`LOOKUPS`) everywhere.

    Every lookup place is resolved before any is patched: a package resolves its
    re-exports lazily from the defining module, so one resolved after that module was
    patched would keep the replacement once the test is over."""
    modules = [importlib.import_module(m) for m in LOOKUPS[name]]
    for module in modules:
        getattr(module, name)
    for module in modules:
        monkeypatch.setattr(module, name, replacement)


def _refuse(*args: Any, **kwargs: Any) -> None:
    raise AssertionError("invalid input reached the model")


def refuse_models(monkeypatch: pytest.MonkeyPatch, *names: str) -> None:
    """Make building any of ``names`` (default: every model factory) fail the test."""
    for name in names or tuple(LOOKUPS):
        patch_model(monkeypatch, name, _refuse)
