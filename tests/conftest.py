"""Fixtures and markers shared by the test modules; the importable helpers are in tests/support/.

Markers (registered in pyproject.toml):
  slow   the test, or the module fixture it needs, takes seconds (a batch of CLI runs, big
         renders, the fuzzer's slice); `python3 -m pytest -q -m "not slow"` is the quick subset
  cli    the test runs the CLI (`python -m vecillus` as a subprocess, or its main in a fork of
         the test process: helpers.cli_in_fork) or another script

`python3 -m pytest -q` runs everything, whatever the markers.
"""

from __future__ import annotations

import pytest

from tests.support.helpers import ORIGINAL_OUTPUTS, run_cases


@pytest.fixture(scope="session")
def run_error_cases(tmp_path_factory):
    """run(cases, runner, workers=2) -> {case.id: case}: every case in its own temporary folder,
    beside existing outputs with the known bytes of ORIGINAL_OUTPUTS, the folder snapshotted,
    then `runner(args, cwd)` for all of them, a few at a time (see helpers.run_cases)."""
    def run(cases, runner, workers=2):
        return run_cases(cases, tmp_path_factory, ORIGINAL_OUTPUTS, runner, workers)
    return run
