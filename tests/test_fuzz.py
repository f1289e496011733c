"""The fuzzer's seeded CI slice (issue 10): a few hundred hostile cases, zero contract violations.

`benchmarks/fuzz.py` generates every case from (seed, case number) alone: mutated STL, OBJ,
PLY, OFF and GLB files, style, scene and manifest files, random options and triangle soups,
and random API calls. It runs each one in a forked child (or, for a few, `python -m vecillus`)
and checks the contract: exit 0, or 2 with one `vecillus: error: ` line; no traceback; stderr
holds only our lines; an old output untouched on failure; no temporary file left; bounded
time and memory; the API raises only VecillusError. A failure lists each violation class with
its smallest reproducer (saved under the test's temporary folder).
"""

import json
import os
import subprocess
import sys

import pytest

from tests.support import bench
from tests.support.helpers import ROOT

fuzz = bench.load("fuzz")

SEED = 1
CASES = 250


@pytest.fixture(scope="module")
def slice_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fuzz")
    env = dict(os.environ)
    env.pop("PYTHONWARNINGS", None)
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "fuzz.py"), "--cases", str(CASES),
                        "--seed", str(SEED), "--jobs", "2", "--timeout", "15", "--out", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=600, env=env, stdin=subprocess.DEVNULL)
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else None
    return r, summary, out


@pytest.mark.cli
@pytest.mark.slow
def test_seeded_slice_has_no_contract_violations(slice_run):
    r, summary, out = slice_run
    assert summary is not None, f"the fuzzer did not finish:\n{r.stdout}\n{r.stderr}"
    assert summary["generator_errors"] == []
    assert summary["cases"] == CASES
    assert summary["violating_cases"] == 0, (
        f"{summary['violating_cases']} of {CASES} cases broke the contract "
        f"(reproducers in {out}/cases):\n{(out / 'summary.txt').read_text()}")
    assert r.returncode == 0, r.stdout + r.stderr


def test_cases_depend_only_on_seed_and_number():
    bases = fuzz.Bases()
    for i in range(0, 400, 7):
        a, b = fuzz.make_case(SEED, i, bases), fuzz.make_case(SEED, i, bases)
        assert (a.kind, a.mode, a.argv, a.code, a.files, a.dirs, a.outputs) == \
               (b.kind, b.mode, b.argv, b.code, b.files, b.dirs, b.outputs)
    kinds = {fuzz.make_case(SEED, i, bases).kind for i in range(CASES)}
    assert kinds == set(fuzz.KINDS)  # the slice covers every kind of case


def _result(rc, stderr="", stdout=""):
    return fuzz.Result(rc=rc, signal=None, seconds=0.1, maxrss=100 << 20, stdout=stdout, stderr=stderr,
                       timed_out=False)


def test_checker_flags_each_class():
    """The checker itself: each kind of breach is reported, a clean error is not."""
    case = fuzz.Case(index=0, kind="options", argv=["render", "m.stl", "-o", "out.svg"],
                     outputs=["out.svg"], must_write=["out.svg"])
    old = {b"m.stl": ("file", b"x", 0o644), b"out.svg": ("file", fuzz.OLD, 0o644)}
    new_out = {**old, b"out.svg": ("file", b"<svg/>", 0o644)}
    ok_error = _result(2, "vecillus: error: m.stl: mesh is empty\n")
    assert fuzz.check(case, old, old, ok_error, 1 << 30) == []
    assert fuzz.check(case, old, new_out, _result(0, "vecillus: warning: w\n"), 1 << 30) == []
    tb = "Traceback (most recent call last):\n  File \"/x/vecillus/camera.py\", line 1, in make_camera\n" \
         "ZeroDivisionError: float division by zero\n"
    classes = lambda v: {c for c, _ in v}  # noqa: E731
    assert classes(fuzz.check(case, old, old, _result(1, tb), 1 << 30)) == {"traceback"}
    assert "clobbered-output" in classes(fuzz.check(case, old, new_out, ok_error, 1 << 30))
    tmp = {**old, b".out.svg.abcd.tmp": ("file", b"", 0o600)}
    assert "temp-file-left" in classes(fuzz.check(case, old, tmp, ok_error, 1 << 30))
    two = _result(2, "RuntimeWarning: overflow\nvecillus: error: a: b\nvecillus: error: c: d\n")
    assert classes(fuzz.check(case, old, old, two, 1 << 30)) == {"stderr-noise", "error-lines"}
    assert "no-output" in classes(fuzz.check(case, old, old, _result(0), 1 << 30))
    big = _result(2, "vecillus: error: a: " + "x" * 5000 + "\n")
    assert classes(fuzz.check(case, old, old, big, 1 << 30)) == {"long-message"}
    huge = fuzz.Result(rc=2, signal=None, seconds=1, maxrss=2 << 30, stdout="", stderr=ok_error.stderr,
                       timed_out=False)
    assert classes(fuzz.check(case, old, old, huge, 1 << 30)) == {"memory"}
