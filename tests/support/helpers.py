"""Small helpers shared by the tests: run the CLI, read its output, snapshot folders, read the
README's code blocks."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # the repository (this file is tests/support/helpers.py)
ASSEMBLY = ROOT / "samples" / "assembly"  # the bundled assembly: parts, scene, manifest
CAD_MODELS = ROOT.parent / "shared" / "models" / "cad"  # real CAD exports (STL), kept beside the checkout

# what an error must leave untouched: an existing output of each format, with known bytes
ORIGINAL_OUTPUTS = {
    ".svg": b"<!-- original svg, must survive -->\n",
    ".png": b"\x89PNG original png bytes, must survive\n",
    ".pdf": b"%PDF-original pdf bytes, must survive\n",
}


def readme_block(first_line):
    """The fenced block of README.md whose first line is `first_line` (the tests run them)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    for m in re.finditer(r"```[a-z]*\n(.*?)```", text, re.S):
        if m.group(1).splitlines()[0].strip() == first_line:
            return m.group(1)
    raise AssertionError(f"README.md has no fenced block starting with {first_line!r}")


def cli(args, cwd, env_extra=None, timeout=240):
    """Run `python -m vecillus ARGS` in `cwd` with no standard input."""
    import os
    import subprocess
    import sys
    env = dict(os.environ)
    env.pop("PYTHONWARNINGS", None)
    env.update(env_extra or {})
    return subprocess.run([sys.executable, "-m", "vecillus", *map(str, args)], cwd=cwd,
                          stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=timeout, env=env)


def describe(r):
    return f"\nexit {r.returncode}\n--- stdout ---\n{r.stdout}--- stderr ---\n{r.stderr}"


def build_status(r):
    """{name: 'built'|'skipped'|'FAILED'} from `vecillus build`'s plain lines, and its summary."""
    out = {}
    for line in r.stdout.splitlines():
        m = re.fullmatch(r"(built|skipped|FAILED) (\S+?)(:| \(up to date\)|)( .*)?", line)
        if m:
            out[m.group(2)] = m.group(1)
    return out, r.stdout.strip().splitlines()[-1] if r.stdout.strip() else ""


def snapshot(folder):
    """{relative path: bytes} of every file below `folder` (to show nothing was touched)."""
    folder = Path(folder)
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def run_cases(cases, tmp_path_factory, original, runner, workers=2):
    """Set up every error case in its own folder, beside an existing output with known bytes
    (`original[suffix]`), snapshot the folder, and run `runner(args, cwd)` for all, a few at a
    time. Each case gets .dir, .args, .before and .result; returns {case.id: case}."""
    from concurrent.futures import ThreadPoolExecutor
    for case in cases:
        d = tmp_path_factory.mktemp(case.id)
        case.dir = d
        args = case.setup(d)
        (d / case.out).write_bytes(original[Path(case.out).suffix])
        if "-o" not in args:
            args = [*args, "-o", case.out]
        case.args = ["render", *args]
        case.before = snapshot(d)
    with ThreadPoolExecutor(workers) as pool:
        futures = {case.id: pool.submit(runner, case.args, case.dir) for case in cases}
        for case in cases:
            case.result = futures[case.id].result()
    return {case.id: case for case in cases}
