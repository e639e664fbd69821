"""The package keeps its layering: import-linter's contracts in pyproject.toml hold."""

from __future__ import annotations

from pathlib import Path

from importlinter import api  # noqa: F401  (configures import-linter)
from importlinter.application import use_cases

import rtcjax

ROOT = Path(__file__).resolve().parents[1]


def test_import_layers_hold(capsys):
    assert Path(rtcjax.__file__).resolve().parent == ROOT / "rtcjax", "lint this checkout's rtcjax, not an installed copy"
    ok = use_cases.lint_imports(config_filename=str(ROOT / "pyproject.toml"), cache_dir=None, no_logo=True)
    assert ok, "import-linter: a layering contract is broken\n" + capsys.readouterr().out
