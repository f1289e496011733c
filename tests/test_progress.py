"""The progress line (README "Command line"): a render that runs longer than about 2 s shows
one line on a terminal -- stage and fraction done -- redrawn in place on stderr, and erased
at the end, before any warning or error. Nothing with `-q`, when stderr is not a terminal, or
from the library unless asked; the output bytes are the same either way.

The delay is set to 0 here (`vecillus.progress.DELAY`), so that a small render shows it;
what a terminal would show is worked out from the bytes written (`screen`).
"""

from __future__ import annotations

import io
import os
import pty
import struct
import subprocess
import sys
import time

import pytest

import vecillus
import vecillus.progress
from vecillus import cli
from vecillus.errors import VecillusError
from vecillus.progress import Progress


def screen(text):
    """The lines a terminal shows after printing `text` (\\r returns, \\n new line, \\b back)."""
    rows, row, col = [[]], 0, 0
    for ch in text:
        if ch == "\r":
            col = 0
        elif ch == "\n":
            row, col = row + 1, 0
            if row == len(rows):
                rows.append([])
        elif ch == "\b":
            col = max(col - 1, 0)
        else:
            line = rows[row]
            line.extend(" " * (col + 1 - len(line)))
            line[col] = ch
            col += 1
    lines = ["".join(r).rstrip() for r in rows]
    while lines and not lines[-1]:
        lines.pop()
    return lines


class FakeTTY(io.StringIO):
    def isatty(self):
        return True


class NotTTY(io.StringIO):
    def isatty(self):
        return False


def _stl(path, n=2):
    tris = [(0, 0, 0, 1, 0, 0, 0, 1, 0), (1, 0, 0, 1, 1, 0, 0, 1, 0), (0, 0, 0, 0, 0, 0, 1, 1, 1)][:n]
    data = b"\0" * 80 + struct.pack("<I", len(tris))
    for t in tris:
        data += struct.pack("<12f", 0, 0, 1, *t) + b"\0\0"
    path.write_bytes(data)
    return path


@pytest.fixture
def no_delay(monkeypatch):
    monkeypatch.setattr(vecillus.progress, "DELAY", 0.0)
    monkeypatch.setattr(vecillus.progress, "INTERVAL", 0.01)


def _cli(monkeypatch, stream, args):
    monkeypatch.setattr(sys, "stderr", stream)
    return cli.main(args)


# ---------------------------------------------------------------- the reporter


def test_line_shows_stage_and_fraction_and_is_erased():
    out = FakeTTY()
    p = Progress(out, delay=0.0, interval=0.01)
    p.expect("svg")
    p.expect("load", "visibility")
    for stage in ("load", "visibility"):
        p.start(stage)
        time.sleep(0.05)
        p.end(stage)
    p.start("svg")
    time.sleep(0.05)
    p.end("svg")
    drawn = out.getvalue()
    p.close()
    assert "\r" in drawn and "\n" not in out.getvalue()
    assert "  0% load (0 of 3 stages done)" in drawn
    assert " 33% visibility (1 of 3 stages done)" in drawn
    assert " 66% svg (2 of 3 stages done)" in drawn
    assert screen(out.getvalue()) == []
    p.close()  # twice is fine


def test_nothing_within_the_delay():
    out = FakeTTY()
    with Progress(out, delay=60.0) as p:
        p.expect("load")
        p.start("load")
        p.end("load")
    assert out.getvalue() == ""


def test_clear_leaves_a_clean_line_for_a_message():
    out = FakeTTY()
    with Progress(out, delay=0.0, interval=0.01) as p:
        p.start("visibility")
        time.sleep(0.05)
        p.clear()
        out.write("vecillus: warning: something\n")
        time.sleep(0.05)
    assert screen(out.getvalue()) == ["vecillus: warning: something"]


def test_python_warnings_print_on_a_clean_line():
    import warnings
    out = FakeTTY()

    def show(message, category, filename, lineno, file=None, line=None):
        out.write(f"{category.__name__}: {message}\n")

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = show
        with Progress(out, delay=0.0, interval=0.01) as p:
            p.start("shade")
            time.sleep(0.05)
            warnings.warn("careful", RuntimeWarning)
            time.sleep(0.05)
        assert warnings.showwarning is show
    assert screen(out.getvalue()) == ["RuntimeWarning: careful"], repr(out.getvalue())


def test_library_reports_only_when_asked(capfd):
    class Recorder:
        def __init__(self):
            self.calls = []

        def expect(self, *names):
            self.calls.append(("expect", names))

        def start(self, name):
            self.calls.append(("start", name))

        def end(self, name):
            self.calls.append(("end", name))

    mesh = ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    quiet = vecillus.render(mesh, size="200x150")
    rec = Recorder()
    told = vecillus.render(mesh, size="200x150", progress=rec)
    assert capfd.readouterr() == ("", "")
    # (the shading runs beside the visibility, and is told when the visibility is done)
    assert rec.calls[0] == ("expect", ("load", "project", "visibility", "shade", "lines", "compose"))
    stages = ["load", "project", "visibility", "shade", "lines", "compose"]
    assert rec.calls[1:] == [(k, s) for s in stages for k in ("start", "end")]
    assert told.to_svg() == quiet.to_svg()


# ---------------------------------------------------------------- the CLI


def test_cli_draws_the_line_on_a_terminal_and_erases_it(tmp_path, monkeypatch, no_delay):
    stl = _stl(tmp_path / "part.stl")
    plain = NotTTY()
    assert _cli(monkeypatch, plain, ["render", str(stl), "-o", str(tmp_path / "plain.svg")]) == 0
    assert plain.getvalue() == ""  # not a terminal: nothing
    tty = FakeTTY()
    assert _cli(monkeypatch, tty, ["render", str(stl), "-o", str(tmp_path / "tty.svg")]) == 0
    text = tty.getvalue()
    for stage in ("load", "visibility", "lines", "compose", "svg"):
        assert f"% {stage} (" in text, text
    assert "(6 of 7 stages done)" in text
    assert screen(text) == [], repr(text)
    assert (tmp_path / "tty.svg").read_bytes() == (tmp_path / "plain.svg").read_bytes()


def test_cli_quiet_draws_nothing(tmp_path, monkeypatch, no_delay):
    stl = _stl(tmp_path / "part.stl")
    tty = FakeTTY()
    assert _cli(monkeypatch, tty, ["render", str(stl), "-q", "-o", str(tmp_path / "q.png")]) == 0
    assert tty.getvalue() == ""


def test_cli_warning_on_a_clean_line(tmp_path, monkeypatch, no_delay):
    stl = _stl(tmp_path / "part.stl", n=3)  # the third triangle has no area: dropped, warned
    tty = FakeTTY()
    assert _cli(monkeypatch, tty, ["render", str(stl), "-o", str(tmp_path / "w.pdf")]) == 0
    lines = screen(tty.getvalue())
    assert len(lines) == 1 and lines[0].startswith("vecillus: warning: ") and "1 degenerate" in lines[0], lines


def test_cli_error_on_a_clean_line(tmp_path, monkeypatch, no_delay):
    stl = _stl(tmp_path / "part.stl")

    def fail(*args):
        time.sleep(0.05)  # the line is drawn meanwhile
        raise VecillusError(stl, "cannot go on")

    monkeypatch.setattr(vecillus, "compute_fragments", fail)
    tty = FakeTTY()
    assert _cli(monkeypatch, tty, ["render", str(stl), "-o", str(tmp_path / "e.svg")]) == 2
    text = tty.getvalue()
    assert "% visibility (" in text
    assert screen(text) == [f"vecillus: error: {stl}: cannot go on"], repr(text)
    assert not (tmp_path / "e.svg").exists()


# ---------------------------------------------------------------- a real terminal

_RUN = ("import sys, vecillus.progress as p; p.DELAY = 0.0; p.INTERVAL = 0.01\n"
        "from vecillus.cli import main; sys.exit(main(sys.argv[1:]))")


def _on_pty(args, cwd):
    """Run the CLI with stderr on a pseudo-terminal; (exit code, what it wrote there)."""
    master, slave = pty.openpty()
    p = subprocess.Popen([sys.executable, "-c", _RUN, *args], cwd=cwd, stdin=subprocess.DEVNULL,
                         stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    data = b""
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # EIO: the child closed the terminal
            break
        if not chunk:
            break
        data += chunk
    os.close(master)
    return p.wait(timeout=120), data.decode()


@pytest.mark.cli
def test_pty_progress_then_clean(tmp_path):
    _stl(tmp_path / "part.stl")
    rc, text = _on_pty(["render", "part.stl", "-o", "a.svg"], tmp_path)
    assert rc == 0, text
    assert "\r" in text and "% visibility (" in text, repr(text)
    assert screen(text) == [], repr(text)
    rc, text = _on_pty(["render", "part.stl", "-q", "-o", "b.svg"], tmp_path)
    assert rc == 0 and text == "", repr(text)
    assert (tmp_path / "a.svg").read_bytes() == (tmp_path / "b.svg").read_bytes()


@pytest.mark.cli
def test_pty_error_is_one_clean_line(tmp_path):
    (tmp_path / "bad.stl").write_bytes(b"solid x\nfacet\nendsolid\n")
    rc, text = _on_pty(["render", "bad.stl", "-o", "a.svg"], tmp_path)
    assert rc == 2
    lines = screen(text)
    assert len(lines) == 1 and lines[0].startswith("vecillus: error: bad.stl: "), repr(text)
