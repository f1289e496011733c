"""The package's type hints hold: mypy with the project's configuration (pyproject.toml), which
holds the typed modules, the public API (`vecillus/__init__.py`) and the Drawing among them, to
mypy's strict checks."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.support.helpers import ROOT


@pytest.mark.slow
@pytest.mark.cli
def test_mypy_finds_no_errors(tmp_path):
    out = subprocess.run([sys.executable, "-m", "mypy", "--cache-dir", str(tmp_path / "cache"), "vecillus"],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.startswith("Success: no issues found")


@pytest.mark.slow
@pytest.mark.cli
def test_the_public_api_and_the_drawing_pass_strict_mypy(tmp_path):
    out = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--follow-imports=silent", "--cache-dir",
                          str(tmp_path / "cache"), "vecillus/__init__.py", "vecillus/drawing.py", "vecillus/compose.py",
                          "vecillus/spec.py"], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
