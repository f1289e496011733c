"""What the package says about itself: its version, its licence, its metadata."""

from __future__ import annotations

import subprocess
import sys
import tomllib

import pytest

import vecillus
from tests.support.helpers import ROOT

PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def test_the_version_is_one_version():
    assert PROJECT["version"] == vecillus.__version__


@pytest.mark.cli
def test_version_flag_prints_it_and_exits_0():
    out = subprocess.run([sys.executable, "-m", "vecillus", "--version"], capture_output=True, text=True)
    assert (out.returncode, out.stdout, out.stderr) == (0, f"vecillus {vecillus.__version__}\n", "")


def test_the_licence_is_shipped_and_named():
    assert PROJECT["license"] == "MIT" and PROJECT["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "WITHOUT WARRANTY OF ANY KIND" in text


def test_metadata_a_package_index_shows():
    assert PROJECT["description"] and PROJECT["readme"] == "README.md"
    assert PROJECT["authors"] and len(PROJECT["keywords"]) >= 3
    classifiers = PROJECT["classifiers"]
    assert "Typing :: Typed" in classifiers and (ROOT / "vecillus" / "py.typed").exists()
    python = PROJECT["requires-python"].removeprefix(">=")
    assert f"Programming Language :: Python :: {sys.version_info.major}.{sys.version_info.minor}" in classifiers
    assert tuple(int(x) for x in python.split(".")) <= sys.version_info[:2]
