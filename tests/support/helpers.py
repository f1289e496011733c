"""Small helpers shared by the tests: run the CLI, read its output, snapshot folders, read the
README's code blocks."""

import locale
import os
import re
import resource
import signal
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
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


def cli_env(env_extra=None):
    """The environment a CLI run gets: this process's, without PYTHONWARNINGS (the CLI's
    stderr must not depend on how the suite was started), plus `env_extra`."""
    env = dict(os.environ)
    env.pop("PYTHONWARNINGS", None)
    env.update({k: str(v) for k, v in (env_extra or {}).items()})
    return env


def cli(args, cwd, env_extra=None, timeout=240):
    """Run `python -m vecillus ARGS` in `cwd` with no standard input."""
    import subprocess
    return subprocess.run([sys.executable, "-m", "vecillus", *map(str, args)], cwd=cwd, stdin=subprocess.DEVNULL,
                          capture_output=True, text=True, timeout=timeout, env=cli_env(env_extra))


@dataclass
class Run:
    """What a CLI run gave: exit code, output, wall time, the child's peak RSS (os.wait4), and
    whether it was killed for running past its time limit."""
    returncode: int
    stdout: str
    stderr: str
    seconds: float
    maxrss_kb: int
    timed_out: bool


_FORKING = threading.Lock()  # one fork at a time: no other thread of ours is mid-fork when a child starts


def cli_in_fork(args, cwd, env_extra=None, timeout=240, address_space=None):
    """Run `vecillus ARGS` as `python -m vecillus ARGS` would, but in a fork of this test process
    (which has already imported the package and its dependencies), in `cwd`, with no standard
    input, the environment of `cli`, Python's default warning filters, no logging handlers,
    and standard output and error on files of their own, encoded as the interpreter's own
    streams are. The child runs `vecillus.cli.main`, flushes, and leaves with its exit code
    (1 and a traceback on stderr for an exception that escapes main, as Python would) without
    running this process's exit handlers. `address_space` (bytes) caps the child's with
    RLIMIT_AS. Killed after `timeout` s. Returns a Run.

    This saves an interpreter start-up per run, which is what the error-path tests pay most
    for. A few cases of tests/test_cli_errors.py, and the tests of start-up, imports, signals,
    `-W error` and builds, still run real subprocesses."""
    import vecillus.cli  # noqa: F401 -- imported here, once, so that every fork starts warm
    env = cli_env(env_extra)
    args = [os.fsdecode(a) if isinstance(a, bytes) else str(a) for a in args]
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        with _FORKING:
            pid = os.fork()
        if pid == 0:  # the child: never returns
            _child_main(args, cwd, env, out.fileno(), err.fileno(), address_space)
        timed_out = False
        pause = 0.001
        while True:
            done, status, usage = os.wait4(pid, os.WNOHANG)
            if done:
                break
            if time.perf_counter() - t0 > timeout:
                timed_out = True
                os.kill(pid, signal.SIGKILL)
                done, status, usage = os.wait4(pid, 0)
                break
            time.sleep(pause)
            pause = min(2 * pause, 0.02)
        seconds = time.perf_counter() - t0
        texts = []
        for f in (out, err):
            f.seek(0)
            texts.append(f.read().decode(locale.getpreferredencoding(False), "backslashreplace"))
    return Run(os.waitstatus_to_exitcode(status), texts[0], texts[1], seconds, int(usage.ru_maxrss), timed_out)


def _child_main(args, cwd, env, out_fd, err_fd, address_space):
    """The forked child of cli_in_fork: set up as a fresh `python -m vecillus`, run main, exit."""
    import io
    import logging
    import traceback
    import warnings
    code = 1
    try:
        os.chdir(cwd)
        os.environ.clear()
        os.environ.update(env)
        os.dup2(os.open(os.devnull, os.O_RDONLY), 0)
        os.dup2(out_fd, 1)
        os.dup2(err_fd, 2)
        sys.stdin = io.TextIOWrapper(io.FileIO(0, "r", closefd=False), encoding=sys.__stdin__.encoding)
        sys.stdout = io.TextIOWrapper(io.FileIO(1, "w", closefd=False), encoding=sys.__stdout__.encoding,
                                      errors=sys.__stdout__.errors)  # block-buffered: not a terminal
        sys.stderr = io.TextIOWrapper(io.FileIO(2, "w", closefd=False), encoding=sys.__stderr__.encoding,
                                      errors="backslashreplace", line_buffering=True)
        sys.argv = [str(_vecillus_main()), *args]
        warnings.resetwarnings()  # as the interpreter starts, with no -W option
        for category in (ResourceWarning, ImportWarning, PendingDeprecationWarning, DeprecationWarning):
            warnings.simplefilter("ignore", category)
        warnings.filterwarnings("default", category=DeprecationWarning, module="__main__")
        for handler in list(logging.root.handlers):  # pytest's capture; a fresh process has none
            logging.root.removeHandler(handler)
        if address_space is not None:
            resource.setrlimit(resource.RLIMIT_AS, (address_space, address_space))
        from vecillus.cli import main
        code = main(args)
    except SystemExit as e:  # as the interpreter maps SystemExit to an exit code
        if e.code is None or isinstance(e.code, int):
            code = e.code or 0
        else:
            print(e.code, file=sys.stderr)
    except BaseException:
        traceback.print_exc()
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)


def _vecillus_main():
    """The file `python -m vecillus` runs (its sys.argv[0])."""
    import vecillus
    return Path(vecillus.__file__).with_name("__main__.py")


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
