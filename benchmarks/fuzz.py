#!/usr/bin/env python3
"""Contract fuzzer: hostile input against the CLI and the API, checking the error contract.

    python3 benchmarks/fuzz.py --cases 10000 --seed 1 [--jobs 2] [--out fuzz-out]

Every case is generated from (seed, case number) alone, so a seed always gives the same cases.
A case is one of:
  mesh      a valid STL (ASCII, binary), OBJ, PLY (ASCII, binary), OFF or GLB file, generated
            here from a small box or torus, then mutated (byte flips, truncation, splices,
            numeric extremes: inf, nan, 1e308, -0, huge counts), or a compressed one (bombs);
  soup      a random triangle soup (degenerate, coplanar, huge or tiny coordinates);
  options   a valid mesh with random option values (camera angles, sizes, --set KEY=VALUE,
            perspective and distance, scale, output names, long and odd ones, the camera file);
  style     a bundled style (styles/) mutated as text and as YAML structure (wrong types,
            deep nesting, aliases, duplicate and unknown keys, tags, bombs);
  scene     a scene file (parts, transforms, materials) mutated the same way;
  manifest  a build manifest mutated the same way, built with `vecillus build`, with
            existing (and sometimes corrupt) build caches;
  api       random calls of the Python API (render, Material, to_svg, save).

The library is imported once, here; each case then runs in a forked child (cwd: the case's
own folder, stdout and stderr redirected to files, RLIMIT_AS and a wall-clock alarm) that calls
`vecillus.cli.main(argv)` in-process, or runs the API snippet. A few percent of the CLI cases
exec a real `python -m vecillus` instead, to cover the start-up path.

The contract checked on every case:
  * exit 0, or 2 with exactly one stderr line `vecillus: error: <source>: <problem>`
    (`vecillus build` may also exit 1, with a `FAILED name: ...` line per failed figure);
    stderr holds only `vecillus: error: ` and `vecillus: warning: ` lines; no traceback;
  * an error message is one line of at most MAX_MESSAGE characters;
  * on failure every file that was there before is untouched and no file is added (a build
    may only touch the outputs of the figures it reports built, and its cache);
  * no temporary file is left; input files are never modified;
  * bounded time (--timeout) and memory (--max-rss, and RLIMIT_AS = 2 x that);
  * the API raises nothing but VecillusError.

Output: a summary (cases by kind, violations by class and signature) on stdout and in
OUT/summary.txt and OUT/summary.json, and for each violating case OUT/cases/NNNNNN/ with the
input files as they were (files/), the argv (argv.json, repro.sh) or API snippet (repro.py),
what came out (stdout.txt, stderr.txt) and a one-line description (description.txt).
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")  # one thread per case: cases run side by side

import argparse
import bz2
import io
import json
import random
import re
import resource
import shlex
import shutil
import signal
import struct
import sys
import tempfile
import time
import traceback
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # fuzz the checkout this file belongs to

import numpy as np  # noqa: E402
import yaml  # noqa: E402

PNG_ALLOWANCE = 1280 << 20  # bytes of memory a PNG output may add (its RGBA raster)
OLD = b"OLD OUTPUT: must survive a failed run\n"
TRUNCATED = "[... fuzz: output truncated here ...]"
MAX_MESSAGE = 2000  # characters of one error line
ERROR = "vecillus: error: "
WARNING = "vecillus: warning: "
KINDS = ("mesh", "soup", "options", "style", "scene", "manifest", "api")
WEIGHTS = (22, 10, 22, 12, 12, 10, 12)
SUBPROCESS_SHARE = 0.03

# The style keys (section.key), fixed here so that a seed's cases do not depend on the code.
STYLE_KEYS = {
    "shading": ["model", "smooth", "color", "b", "y", "alpha", "beta", "ambient"],
    "highlight": ["enabled", "exponent", "strength", "mode", "threshold"],
    "metal": ["stripes", "seed", "low", "high", "warm", "axis", "axis_mode"],
    "light": ["direction"],
    "lines": ["enabled", "crease_angle", "color", "silhouette_width", "boundary_width", "crease_width",
              "material_width", "intersection_width", "intersections"],
    "page": ["background", "margin", "precision", "min_area", "seam_width", "gradient_tolerance"],
}
STYLES = ["gooch", "gooch-fig8", "phong", "lines", "diffuse", "tone-constant-luminance", "metal",
          "metal-lines", "metal-warm", "phong-approx"]
VIEWS = ["iso", "dimetric", "trimetric", "front", "back", "left", "right", "top", "bottom"]
EXTREME_NUMS = ["inf", "-inf", "nan", "NaN", "1e308", "-1e308", "1e309", "1e-308", "5e-324", "-0", "-0.0",
                "0", "1e200", "1e16", "1e20", "1e-20", "1e-300", "4294967295", "4294967296",
                "18446744073709551617", "-1", "2147483648", "99999999999999999999", "1e6", "0x10", "1_000"]
YAML_EXTREMES = [".inf", "-.inf", ".nan", "1e308", "1.0e+308", "-0.0", "1e6", "1.0e+300", "1e-300",
                 "123456789012345678901234567890", "-1", "0", "0.5", "179.9999", "180", "1.0e+20"]


# ------------------------------------------------------------------ base files


def _meshes():
    import trimesh
    box = trimesh.creation.box(extents=(2.0, 1.5, 1.0))
    torus = trimesh.creation.torus(1.0, 0.35, major_sections=10, minor_sections=6)
    sheet = trimesh.Trimesh(vertices=[[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], faces=[[0, 1, 2], [0, 2, 3]],
                            process=False)
    return {"box": box, "torus": torus, "sheet": sheet}


FORMATS = ("stl", "stl_ascii", "obj", "ply", "ply_ascii", "off", "glb")
SUFFIX = {"stl": ".stl", "stl_ascii": ".stl", "obj": ".obj", "ply": ".ply", "ply_ascii": ".ply",
          "off": ".off", "glb": ".glb"}


def _export(mesh, fmt):
    if fmt == "ply_ascii":
        data = mesh.export(file_type="ply", encoding="ascii")
    else:
        data = mesh.export(file_type=fmt)
    return data.encode() if isinstance(data, str) else bytes(data)


class Bases:
    """The valid files every case starts from, generated once (deterministic)."""

    def __init__(self):
        meshes = _meshes()
        self.mesh = {(m, f): _export(meshes[m], f) for m in meshes for f in FORMATS}
        self.styles = {}
        for name in STYLES:
            p = ROOT / "styles" / f"{name}.yaml"
            if p.exists():
                self.styles[name] = p.read_bytes()
        self._bomb = None
        self._zip_bomb = None

    def zip_bomb(self):
        """A zip holding bomb.stl, 200 MB of zeros deflated (about 200 KB), built from one
        repeated deflate block (a full flush makes every 1 MB block compress the same)."""
        if self._zip_bomb is None:
            import zlib
            chunk, n = bytes(1 << 20), 200
            c = zlib.compressobj(9, zlib.DEFLATED, -15)
            first = c.compress(chunk) + c.flush(zlib.Z_FULL_FLUSH)
            block = c.compress(chunk) + c.flush(zlib.Z_FULL_FLUSH)
            body = first + block * (n - 1) + c.flush()
            crc = 0
            for _ in range(n):
                crc = zlib.crc32(chunk, crc)
            name, size = b"bomb.stl", n * len(chunk)
            local = struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, 8, 0, 0x2821, crc, len(body), size,
                                len(name), 0) + name
            central = struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 20, 20, 0, 8, 0, 0x2821, crc, len(body),
                                  size, len(name), 0, 0, 0, 0, 0, 0) + name
            end = struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, 1, 1, len(central), len(local) + len(body), 0)
            self._zip_bomb = local + body + central + end
        return self._zip_bomb

    def bomb(self):
        """300 MB of zeros as bz2: thirty 10 MB streams, one after the other (about 1.5 KB)."""
        if self._bomb is None:
            self._bomb = bz2.compress(bytes(10 << 20), 9) * 30
        return self._bomb


# ------------------------------------------------------------------ cases


@dataclass
class Case:
    index: int
    kind: str
    mode: str = "cli"  # cli (forked, in-process), subprocess (python -m vecillus), api
    argv: list = field(default_factory=list)
    code: str = ""  # API snippet (mode api)
    files: dict = field(default_factory=dict)  # relative path -> bytes
    dirs: list = field(default_factory=list)
    chmod: dict = field(default_factory=dict)  # relative path -> mode
    symlinks: dict = field(default_factory=dict)  # relative path -> target
    outputs: list = field(default_factory=list)  # relative paths a success may write
    must_write: list = field(default_factory=list)  # a success must have written these
    figures: dict = field(default_factory=dict)  # build: figure name -> its outputs (relative)
    desc: list = field(default_factory=list)

    def note(self, text):
        self.desc.append(text)


def _num_token(r):
    c = r.random()
    if c < 0.5:
        return r.choice(EXTREME_NUMS)
    if c < 0.8:
        return repr(r.uniform(-1000, 1000))
    return r.choice(["abc", "", " ", "1,5", "--1", "1e", "١٢", "½", "0b1", "None", "True"])


# ------------- byte-level mutations

_NUM_RE = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def mutate_bytes(r, data, others=()):
    """One to three random byte-level mutations of `data`; returns (bytes, description)."""
    data = bytearray(data)
    what = []
    for _ in range(r.choice([1, 1, 1, 2, 3])):
        op = r.choice(["flip", "bitflip", "truncate", "splice", "delete", "dup", "numbers", "numbers",
                       "junk", "empty", "zeros"])
        n = len(data)
        if op == "flip" and n:
            for _ in range(r.randint(1, 8)):
                data[r.randrange(n)] = r.randrange(256)
        elif op == "bitflip" and n:
            i = r.randrange(n)
            data[i] ^= 1 << r.randrange(8)
        elif op == "truncate" and n:
            data = data[: r.randrange(n)]
        elif op == "splice":
            src = r.choice(list(others) or [bytes(data)])
            if src:
                a = r.randrange(len(src))
                chunk = src[a: a + r.randint(1, 200)]
                i = r.randint(0, n)
                data[i:i] = chunk
        elif op == "delete" and n:
            a = r.randrange(n)
            del data[a: a + r.randint(1, 64)]
        elif op == "dup" and n:
            a = r.randrange(n)
            chunk = data[a: a + r.randint(1, 256)]
            data[a:a] = chunk * r.randint(1, 4)
        elif op == "numbers":
            matches = list(_NUM_RE.finditer(bytes(data)))
            if matches:
                out = bytearray()
                last = 0
                picks = set(r.sample(range(len(matches)), min(len(matches), r.randint(1, 6))))
                for k, m in enumerate(matches):
                    if k in picks:
                        out += data[last:m.start()] + r.choice(EXTREME_NUMS).encode()
                        last = m.end()
                out += data[last:]
                data = out
        elif op == "junk":
            junk = bytes(r.randrange(256) for _ in range(r.randint(1, 100)))
            if r.random() < 0.5:
                data += junk
            else:
                data[0:0] = junk
        elif op == "empty":
            data = bytearray()
        elif op == "zeros" and n:
            a = r.randrange(n)
            data[a: a + r.randint(1, 100)] = bytes(min(100, n - a))
        what.append(op)
    return bytes(data), "+".join(what)


def mutate_binary_stl(r, data):
    data = bytearray(data)
    count = int.from_bytes(data[80:84], "little")
    op = r.choice(["count", "count", "float", "float", "truncate-tri", "trailing"])
    if op == "count":
        new = r.choice([0, 1, count - 1, count + 1, 100, 0xFFFFFFFF, 0x7FFFFFFF, 10 ** 8])
        data[80:84] = int(new % 2 ** 32).to_bytes(4, "little")
        return bytes(data), f"binary STL header count {count} -> {new}"
    if op == "float":
        vals = [float("inf"), float("-inf"), float("nan"), 3.4e38, -3.4e38, -0.0, 1e-45, 1e30, 0.0]
        for _ in range(r.randint(1, 12)):
            t = r.randrange(count)
            off = 84 + 50 * t + 12 + 4 * r.randrange(9)
            data[off: off + 4] = struct.pack("<f", r.choice(vals))
        return bytes(data), "binary STL vertex floats set to extremes"
    if op == "truncate-tri":
        keep = r.randrange(count)
        return bytes(data[: 84 + 50 * keep]), f"binary STL truncated to {keep} of {count} triangles"
    return bytes(data) + bytes(r.randrange(256) for _ in range(r.randint(1, 60))), "binary STL trailing data"


def mutate_text_mesh(r, data, fmt):
    text = data.decode("latin-1")
    lines = text.split("\n")
    op = r.choice(["badindex", "counts", "dropline", "dupline", "longline"])
    if op == "badindex" and fmt == "obj":
        fl = [i for i, l in enumerate(lines) if l.startswith("f ")]
        if fl:
            i = r.choice(fl)
            lines[i] = "f " + " ".join(r.choice(["1", "2", "99", "0", "-1", "-99", "1/1/1", "3//3", "x",
                                                 "4294967296", "1e3"]) for _ in range(r.choice([1, 2, 3, 3, 4, 7])))
    elif op == "counts" and fmt in ("off", "ply_ascii"):
        for i, l in enumerate(lines[:12]):
            if l.startswith("element") or (fmt == "off" and i in (0, 1) and re.match(r"^\s*\d", l)):
                lines[i] = re.sub(r"\d+", lambda m: r.choice(["0", "99999999", "4294967295", "-3", "1e9",
                                                               str(int(m.group()) + 1)]), l, count=1)
                break
    elif op == "dropline" and len(lines) > 2:
        del lines[r.randrange(len(lines))]
    elif op == "dupline" and lines:
        i = r.randrange(len(lines))
        lines[i:i] = [lines[i]] * r.randint(1, 5)
    elif op == "longline":
        lines.insert(r.randrange(len(lines) + 1), "v " + " ".join(["1"] * r.choice([1, 2, 4, 1000])))
    return "\n".join(lines).encode("latin-1"), f"{fmt} structure: {op}"


def mutate_glb(r, data):
    data = bytearray(data)
    if len(data) < 20:
        return bytes(data), "glb (short)"
    jlen = int.from_bytes(data[12:16], "little")
    op = r.choice(["json", "json", "header"])
    if op == "header":
        off = r.choice([8, 12, 12 + 8 + jlen])
        if off + 4 <= len(data):
            data[off: off + 4] = r.choice([0, 1, 0xFFFFFFFF, 0x7FFFFFFF, jlen + 4]).to_bytes(4, "little")
        return bytes(data), "glb chunk length"
    try:
        doc = json.loads(bytes(data[20: 20 + jlen]))
    except ValueError:
        return bytes(data), "glb (bad json)"
    targets = []

    def walk(o):
        if isinstance(o, dict):
            for k, v in o.items():
                if isinstance(v, (int, float)) and not isinstance(v, bool):
                    targets.append((o, k))
                walk(v)
        elif isinstance(o, list):
            for v in o:
                walk(v)
    walk(doc)
    for _ in range(r.randint(1, 3)):
        if targets:
            o, k = r.choice(targets)
            o[k] = r.choice([0, -1, 2 ** 31, 2 ** 32 + 7, 10 ** 12, 5123, 5126, 9999, 1.5, None, "x"])
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    out = data[:12] + len(text).to_bytes(4, "little") + data[16:20] + text + data[20 + jlen:]
    out[8:12] = len(out).to_bytes(4, "little")
    return bytes(out), "glb json numbers"


# ------------- YAML structure mutations


class RawYaml:
    """A node written verbatim into the YAML text (deep nesting, aliases, tags, bombs)."""
    n = 0

    def __init__(self, text):
        self.text = text


def raw_value(r):
    c = r.randrange(9)
    if c == 0:
        n = r.choice([5, 50, 1000, 20000, 100000])
        return RawYaml("[" * n + "]" * n), f"nesting depth {n}"
    if c == 1:
        n = r.choice([5, 50, 1000, 20000, 100000])
        return RawYaml("{a: " * n + "1" + "}" * n), f"mapping nesting depth {n}"
    if c == 2:
        k = r.randint(3, 9)
        parts = ["&x0 [a, a, a, a, a, a, a, a, a]"]
        for i in range(1, k):
            parts.append(f"&x{i} [" + ", ".join([f"*x{i - 1}"] * 9) + "]")
        return RawYaml("[" + ", ".join(parts) + "]"), f"alias bomb, {k} levels"
    if c == 3:
        return RawYaml(r.choice(["!!python/object/apply:os.system ['echo pwned']", "!!binary aGVsbG8=",
                                 "!!set {a, b}", "!!timestamp 2001-12-14", "!!omap [a: 1]", "!custom 5",
                                 "!!float x", "!!int 1.5", "!!str", "!!null ''"])), "tag"
    if c == 4:
        return RawYaml(r.choice(YAML_EXTREMES)), "numeric extreme"
    if c == 5:
        return RawYaml(json.dumps("x" * r.choice([100, 10000, 1000000]))), "long string"
    if c == 6:
        return RawYaml(r.choice(["'\u202e\u0000'", '"\\0\\x07"', "'üñí©ødé'", "'\\n'", "\"\\ud800\"", "''"])), "odd string"
    if c == 7:
        return RawYaml("*undefined_anchor"), "undefined alias"
    return RawYaml(r.choice(["[1, 2", "{a: 1", "- x", ": :", "|", ">-", "@x", "`x`", "%YAML"])), "broken syntax"


def wrong_value(r):
    """A plain value of some (usually wrong) type."""
    c = r.randrange(10)
    if c == 0:
        return r.choice([None, True, False])
    if c == 1:
        return r.choice([0, -1, 1, 2, 10 ** 30, -(10 ** 30), 3])
    if c == 2:
        return r.choice([float("inf"), float("-inf"), float("nan"), 1e308, -0.0, 1e-300, 0.5, 1e20])
    if c == 3:
        return r.choice(["", "x", "gooch", "#fff", "#12345g", "iso", "800x600", "1e6", "box.stl", "/etc/passwd",
                         "../outside.stl", "~/x.stl", "scene.yaml", "a" * 300])
    if c == 4:
        return [wrong_value(r) for _ in range(r.randint(0, 4))]
    if c == 5:
        return {r.choice(["a", "b", "name", "mesh", "type", 1, "shading.b"]): wrong_value(r)}
    if c == 6:
        return [r.choice([0, 1, 0.5, -1, 1e308, float("nan")]) for _ in range(r.choice([2, 3, 3, 4, 16]))]
    if c == 7:
        return r.uniform(-1e3, 1e3)
    if c == 8:
        return r.choice([[0, 0, 0], [1, 0, 0], [0, 0, 1], [1e308, 1e308, 1e308]])
    return r.choice(["yes", "on", "null", "~", "0o17", "0x1F", "1_0", "+.inf"])


def _paths(o, prefix=()):
    """Every (container, key) in a YAML tree."""
    out = []
    if isinstance(o, dict):
        for k in list(o):
            out.append((o, k))
            out.extend(_paths(o[k]))
    elif isinstance(o, list):
        for i in range(len(o)):
            out.append((o, i))
            out.extend(_paths(o[i]))
    return out


def mutate_tree(r, tree, known_keys=()):
    """Structure mutations of a parsed YAML tree, in place; returns descriptions."""
    what = []
    for _ in range(r.choice([1, 1, 2, 3])):
        spots = _paths(tree)
        maps = [tree] + [c[k] for c, k in spots if isinstance(c[k], dict)]
        op = r.choice(["wrong", "wrong", "raw", "raw", "unknown", "remove", "numeric", "alias"])
        if op == "wrong" and spots:
            c, k = r.choice(spots)
            c[k] = wrong_value(r)
            what.append(f"wrong type at {k!r}")
        elif op == "raw" and spots:
            c, k = r.choice(spots)
            c[k], d = raw_value(r)
            what.append(f"{d} at {k!r}")
        elif op == "unknown":
            m = r.choice(maps)
            key = r.choice(["bogus", "Style", "colour", "parts ", "name\u00a0", *known_keys, "<<", "?", "1"])
            m[key] = wrong_value(r)
            what.append(f"key {key!r} added")
        elif op == "remove" and spots:
            c, k = r.choice(spots)
            del c[k]
            what.append(f"{k!r} removed")
        elif op == "numeric":
            nums = [(c, k) for c, k in spots if isinstance(c[k], (int, float)) and not isinstance(c[k], bool)]
            if nums:
                c, k = r.choice(nums)
                c[k] = RawYaml(r.choice(YAML_EXTREMES))
                what.append(f"numeric extreme at {k!r}")
        elif op == "alias" and len(spots) >= 2:
            (c1, k1), (c2, k2) = sorted(r.sample(spots, 2), key=lambda s: spots.index(s))
            if c1[k1] is not c2 and not _has_raw(c1[k1]):
                c1[k1] = RawYaml(("&anc " + _dump_flow(c1[k1])) if not isinstance(c1[k1], RawYaml) else c1[k1].text)
                c2[k2] = RawYaml("*anc")
                what.append("anchor and alias")
    return what


def _has_raw(o):
    if isinstance(o, RawYaml):
        return True
    if isinstance(o, dict):
        return any(_has_raw(k) or _has_raw(v) for k, v in o.items())
    if isinstance(o, list):
        return any(_has_raw(v) for v in o)
    return False


def _dump_flow(v):
    if isinstance(v, RawYaml):
        return v.text
    return yaml.safe_dump(v, default_flow_style=True, width=10 ** 9).strip().removesuffix("...").strip()


def dump_tree(r, tree):
    """YAML text of a tree with RawYaml nodes written verbatim; sometimes duplicates a key."""
    raws = {}

    def sub(o):
        if isinstance(o, RawYaml):
            key = f"RAWYAML{len(raws)}X"
            raws[key] = o.text
            return key
        if isinstance(o, dict):
            return {(sub(k) if isinstance(k, RawYaml) else k): sub(v) for k, v in o.items()}
        if isinstance(o, list):
            return [sub(v) for v in o]
        return o
    text = yaml.safe_dump(sub(tree), sort_keys=False, allow_unicode=r.random() < 0.5, width=10 ** 9)
    for key, raw in raws.items():
        text = re.sub(rf"'?{key}'?", lambda _m, raw=raw: raw, text, count=1)
    return text


def duplicate_key(r, text):
    lines = text.split("\n")
    cand = [i for i, l in enumerate(lines) if re.match(r"^\s*[A-Za-z_][\w.]*:", l)]
    if not cand:
        return text, ""
    i = r.choice(cand)
    indent = re.match(r"^\s*", lines[i]).group()
    key = lines[i].strip().split(":")[0]
    lines.insert(i + 1, f"{indent}{key}: {_dump_flow(wrong_value(r))}")
    return "\n".join(lines), f"duplicate key {key!r}"


def mutate_yaml_doc(r, tree, known_keys=()):
    """(text bytes, description) of a mutated YAML document."""
    c = r.random()
    what = []
    if c < 0.65:
        what = mutate_tree(r, tree, known_keys)
        text = dump_tree(r, tree)
    elif c < 0.75:
        text = dump_tree(r, tree)
        text, d = duplicate_key(r, text)
        what.append(d)
    elif c < 0.82:
        text = r.choice(["", "---\n", "[1, 2, 3]\n", "just a string\n", "42\n", "a: 1\n---\nb: 2\n",
                         "null\n", "{}\n", "~\n", "\ufeffa: 1\n"])
        what.append(f"document {text!r}")
    else:
        text = dump_tree(r, tree)
        data, d = mutate_bytes(r, text.encode())
        return data, f"bytes: {d}"
    return text.encode("utf-8", "surrogatepass"), "; ".join(w for w in what if w) or "none"


# ------------- generators


def random_soup(r, nrng):
    n = r.randint(1, 40)
    scale = r.choice([1.0, 1.0, 1e-300, 1e-30, 1e-9, 1e9, 1e30, 3e38, 1e300])
    kind = r.choice(["random", "degenerate", "coplanar", "duplicate", "collinear", "sprinkle", "mixed-scale"])
    V = nrng.normal(size=(3 * n, 3)) * scale
    if kind == "degenerate":
        V[1::3] = V[0::3]
    elif kind == "coplanar":
        V[:, 2] = 0.0
        if r.random() < 0.5:  # the two overlapping triangles
            V = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [.5, .5, 0], [3, .5, 0], [.5, 3, 0]], float) * scale
    elif kind == "duplicate":
        V = np.concatenate([V[:3 * max(1, n // 2)]] * 2)
    elif kind == "collinear":
        t = nrng.random(size=(len(V), 1))
        V = t * np.array([[1.0, 2.0, 3.0]]) * scale
    elif kind == "sprinkle":
        idx = nrng.integers(0, V.size, size=r.randint(1, 4))
        V.flat[idx] = nrng.choice([np.inf, -np.inf, np.nan, 1e308, -1e308])
    elif kind == "mixed-scale":
        V[: len(V) // 2] *= 1e-12
    F = np.arange(len(V)).reshape(-1, 3)
    return V, F, f"soup {kind} x{len(F)} scale {scale:g}"


def soup_file(r, V, F):
    fmt = r.choice(["stl", "obj", "ply_ascii"])
    if fmt == "stl":
        with np.errstate(over="ignore", invalid="ignore"):
            tri = V[F].astype("<f4")
        data = bytearray(84 + 50 * len(F))
        data[80:84] = len(F).to_bytes(4, "little")
        for i, t in enumerate(tri):
            data[84 + 50 * i + 12: 84 + 50 * i + 48] = t.tobytes()
        return "soup.stl", bytes(data)
    if fmt == "obj":
        lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in F.tolist()]
        return "soup.obj", ("\n".join(lines) + "\n").encode()
    lines = ["ply", "format ascii 1.0", f"element vertex {len(V)}", "property double x", "property double y",
             "property double z", f"element face {len(F)}", "property list uchar int vertex_indices", "end_header"]
    lines += [f"{x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
    lines += [f"3 {a} {b} {c}" for a, b, c in F.tolist()]
    return "soup.ply", ("\n".join(lines) + "\n").encode()


def set_value(r):
    c = r.random()
    if c < 0.35:
        return _num_token(r)
    if c < 0.5:
        return r.choice(["#fff", "#abcdef", "#12345g", "red", "[1, 0, 0]", "[2, 0, 0]", "[0.5, 0.5]",
                         "[nan, 0, 0]", "[.inf, 0, 0]", "[0, 0, 0]", "[1e308, 1e308, 1e308]", "null", "none", "~"])
    if c < 0.6:
        return r.choice(["true", "false", "yes", "auto", "gooch", "metal", "phong", "blend", "shape", "vertex"])
    if c < 0.8:
        v, _ = raw_value(r)
        return v.text
    return r.choice(["", "=", "a=b", "{a: 1}", "[[[]]]", "!!binary aGVsbG8=", "'x'", "\t", "x" * 5000])


def set_key(r):
    c = r.random()
    if c < 0.75:
        s = r.choice(list(STYLE_KEYS))
        return f"{s}.{r.choice(STYLE_KEYS[s])}"
    return r.choice(["shading", "shading.", ".b", "shading.b.c", "bogus.key", "SHADING.B", "shading.colour",
                     "description", "name", "", "=", "page..margin", "shading.b ", " shading.b"])


def output_name(r, case, suffix=None):
    """An output name: ordinary, long, odd, non-UTF-8; maybe a directory or read-only."""
    suffix = suffix or r.choice([".svg", ".svg", ".svg", ".pdf", ".png"])
    c = r.random()
    if c < 0.6:
        name = "out" + suffix
    elif c < 0.7:
        name = "o" * r.choice([200, 230, 236, 240, 241, 245, 250, 251, 255 - len(suffix), 256]) + suffix
    elif c < 0.8:
        name = r.choice(["with space", "ünïcödé", "-dash", "new\nline", "tab\t", "x.svg", "a'b\"c", "$HOME",
                         "*", "日本語", "\u202eevil", "bad\udcff"]) + suffix
    elif c < 0.85:
        name = r.choice(["out" + suffix.upper(), "out.svg" + suffix, ".hidden" + suffix, suffix, "out.txt", "out",
                         "out.", "out.svgz", ""])
    elif c < 0.9:
        name = "missing-dir/out" + suffix
    elif c < 0.95:
        name = "isdir" + suffix
        case.dirs.append(name)
        case.note(f"output {name!r} is a directory")
        return name
    else:
        name = "readonly" + suffix
        case.files[name] = OLD
        case.chmod[name] = 0o444
        case.note("read-only output")
        return name
    return name


def _add_output(case, name):
    """`name` may be written by a success; an old file of that name is there first."""
    if name and "/" not in name and name not in case.files and name not in case.dirs \
            and len(os.fsencode(name)) <= 255:
        case.files[name] = OLD
    case.outputs.append(name)


def _mesh_base(r, bases, formats=FORMATS):
    model = r.choice(["box", "torus", "sheet"])
    fmt = r.choice(formats)
    return model, fmt, bases.mesh[(model, fmt)]


def render_options(r, case, full):
    """Random render options; `full`: wild values too, else mostly sane ones."""
    a = []
    p = 0.5 if full else 0.1
    if r.random() < p:
        a += ["--view", r.choice(VIEWS) if r.random() < 0.8 else r.choice(["ISO", "", "side", "iso ", "top\n"])]
    for opt in ("--azimuth", "--elevation"):
        if r.random() < p:
            a += [f"{opt}={r.choice([_num_token(r), '90', '-90', '30', '0', '180', '89.9999999'])}"]
    if r.random() < p:
        a += [f"--perspective={r.choice([_num_token(r), '30', '1e-20', '1e-300', '179.9999', '180', '0.001'])}"]
        if r.random() < 0.6:
            a += [f"--distance={r.choice([_num_token(r), '1e16', '1e20', '0.5', '1', '1.0000001', '0.0001'])}"]
    elif r.random() < p / 3:
        a += [f"--distance={_num_token(r)}"]
    if r.random() < p:
        a += ["--up", r.choice(["z", "y", "z", "x"])]
    if r.random() < p:
        c = r.random()
        if c < 0.5:
            w, h = (r.choice(["1", "2", "10", "300", "800", "32767", "32768", "100000", "1000000", "0", "-5", "1e3",
                              "inf", "nan", "1.5", "08"]) for _ in range(2))
            unit = r.choice(["", "", "mm", "pt", "px", "in", "cm", "MM"])
            a += ["--size", f"{w}{unit}x{h}{unit}"]
        else:
            a += ["--size", r.choice(["800x600", "x", "800", "800x", "x600", "800X600", "800 x 600", "８００x600",
                                      "120mmx90mm", "300ptx200pt", "1e308x1e308", "", "800x600x5", "-0x-0"])]
    if r.random() < p:
        a += [f"--scale={r.choice([_num_token(r), '2', '0.5', '1e-9', '40', '1000'])}"]
    for _ in range(r.choice([0, 0, 1, 1, 2, 4]) if full else r.choice([0, 0, 0, 1])):
        a += ["--set", f"{set_key(r)}={set_value(r)}" if r.random() < 0.95 else set_key(r)]
    if r.random() < p:
        c = r.random()
        if c < 0.7:
            a += ["--style", r.choice(STYLES)]
        else:
            a += ["--style", r.choice(["nosuch", "", "gooch.yaml", "gooch/", "/nonexistent.yaml", ".", "lines"])]
    if r.random() < p / 4:
        a += ["--face-ids"]
    if r.random() < 0.15:
        a += ["-q"]
    if r.random() < p / 3:
        a += [r.choice(["--visibility=fast", "--visibility=exact", "--visibility=", "--bogus", "--azimuth"])]
    return a


def camera_out(r, case):
    c = r.random()
    if c < 0.6:
        name = "cam.json"
        if r.random() < 0.7:
            case.files[name] = OLD
    elif c < 0.75:
        name = "camdir.json"
        case.dirs.append(name)
        case.note("camera file is a directory")
    elif c < 0.85:
        name = "cam.txt"
    elif c < 0.9:
        name = "missing/cam.json"
    else:
        name = "c" * r.choice([245, 250, 251, 256]) + ".json"
    case.outputs.append(name)
    return ["--camera-out", name]


def gen_render(r, case, bases, nrng):
    """kinds mesh, soup, options: one `vecillus render` of a mesh file."""
    if case.kind == "soup":
        V, F, d = random_soup(r, nrng)
        mesh, data = soup_file(r, V, F)
        case.note(d)
    else:
        model, fmt, data = _mesh_base(r, bases)
        mesh = f"{model}{SUFFIX[fmt]}"
        if case.kind == "mesh":
            c = r.random()
            if c < 0.1 and fmt == "stl":
                data, d = mutate_binary_stl(r, data)
            elif c < 0.25 and fmt in ("obj", "off", "ply_ascii"):
                data, d = mutate_text_mesh(r, data, fmt)
            elif c < 0.35 and fmt == "glb":
                data, d = mutate_glb(r, data)
            elif c < 0.4:
                data, d, mesh = compressed(r, data, mesh, bases)
            else:
                others = [bases.mesh[(m, f)] for m, f in ((model, "stl"), ("torus", fmt))]
                data, d = mutate_bytes(r, data, others)
            case.note(f"{model} {fmt}: {d}")
        else:
            case.note(f"{model} {fmt}, random options")
    if case.kind == "options" and r.random() < 0.1:  # odd mesh paths
        c = r.choice(["nonutf8", "loop", "dir", "missing", "noext", "upper"])
        if c == "nonutf8":
            mesh = "bad\udcff" + Path(mesh).suffix
        elif c == "loop":
            case.symlinks["loop.stl"] = "loop2.stl"
            case.symlinks["loop2.stl"] = "loop.stl"
            mesh, data = "loop.stl", None
        elif c == "dir":
            case.dirs.append("adir.stl")
            mesh, data = "adir.stl", None
        elif c == "missing":
            mesh, data = "missing.stl", None
        elif c == "noext":
            mesh = "meshfile"
        else:
            mesh = mesh.upper()
        case.note(f"mesh path: {c}")
    if data is not None:
        case.files[mesh] = data
    argv = ["render", mesh]
    odd = case.kind == "options"  # odd output and camera file names
    full = odd and r.random() < 0.6  # wild option values (else few, so that successes are tried too)
    if odd and r.random() < 0.8:
        out = output_name(r, case)
    else:
        out = "out" + (r.choice([".svg"] * 8 + [".png", ".pdf"]))
    if r.random() < 0.03 and odd:
        case.outputs.append(Path(mesh).stem + ".svg")  # no -o: the default output name
        case.note("default output name")
    else:
        argv += [f"--output={out}"] if out.startswith("-") or not out else ["-o", out]
        _add_output(case, out)
        case.must_write.append(out)
    argv += render_options(r, case, full)
    if odd and r.random() < 0.15:
        argv += camera_out(r, case)
    case.argv = argv


def compressed(r, data, mesh, bases):
    c = r.choice(["bz2", "bz2", "zip", "bomb", "zipbomb"])
    if c == "bz2":
        return bz2.compress(data), "bz2 of a valid mesh", mesh + ".bz2"
    if c == "zip":
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr(mesh, data)
        return buf.getvalue(), "zip of a valid mesh", Path(mesh).stem + ".zip"
    if c == "bomb":
        return bases.bomb(), "bz2 bomb (300 MB of zeros)", "bomb.stl.bz2"
    return bases.zip_bomb(), "zip bomb (200 MB of zeros)", "bomb.zip"


SCENE = {
    "description": "fuzz scene",
    "parts": [
        {"name": "a", "mesh": "box.stl", "material": {"type": "matte", "color": "#9fb4c8"}},
        {"name": "b", "mesh": "torus.ply", "translate": [0, 0, 2], "rotate": [10, 20, 30], "scale": 0.5,
         "material": {"type": "metal", "axis": [0, 0, 1]}},
    ],
    "camera": {"view": "iso"},
    "light": {"direction": [1, 1, 0]},
    "style": {"name": "gooch", "set": {"shading.b": 0.55}},
    "page": {"size": "400x300", "margin": 0.05},
}
SCENE_KEYS = ["description", "parts", "camera", "light", "style", "page", "name", "mesh", "translate", "rotate",
              "scale", "matrix", "material", "type", "color", "axis", "view", "azimuth", "elevation",
              "perspective", "distance", "up", "size", "margin", "set", "direction"]


def scene_tree(r):
    import copy
    t = copy.deepcopy(SCENE)
    if r.random() < 0.3:
        t["parts"][1] = {"name": "b", "mesh": "box.stl",
                         "matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 3], [0, 0, 0, 1]]}
    if r.random() < 0.2:
        t["camera"] = {"perspective": 40, "distance": 3, "azimuth": 30, "elevation": 20}
    if r.random() < 0.2:
        t["style"] = r.choice(STYLES)
    if r.random() < 0.2:
        t["parts"] = t["parts"][:1]
    return t


def gen_style(r, case, bases, nrng):
    name = r.choice(sorted(bases.styles))
    if r.random() < 0.1:  # a valid style, with random options
        data, d = bases.styles[name], "valid"
    elif r.random() < 0.3:
        data, d = mutate_bytes(r, bases.styles[name])
        d = f"bytes: {d}"
    else:
        tree = yaml.safe_load(bases.styles[name])
        keys = [k for s in STYLE_KEYS.values() for k in s] + list(STYLE_KEYS)
        data, d = mutate_yaml_doc(r, tree, keys)
    case.note(f"style {name}: {d}")
    case.files["s.yaml"] = data
    model, fmt, mdata = _mesh_base(r, bases, ("stl", "ply"))
    mesh = f"{model}{SUFFIX[fmt]}"
    case.files[mesh] = mdata
    out = "out" + r.choice([".svg"] * 6 + [".png", ".pdf"])
    _add_output(case, out)
    case.must_write.append(out)
    case.argv = ["render", mesh, "--style", "s.yaml", "-o", out] + render_options(r, case, False)


def gen_scene(r, case, bases, nrng):
    case.files["box.stl"] = bases.mesh[("box", "stl")]
    case.files["torus.ply"] = bases.mesh[("torus", "ply")]
    tree = scene_tree(r)
    if r.random() < 0.15:  # a valid scene, with random options
        data, d = yaml.safe_dump(tree, sort_keys=False).encode(), "valid scene"
    else:
        data, d = mutate_yaml_doc(r, tree, SCENE_KEYS)
    case.note(f"scene: {d}")
    case.files["scene.yaml"] = data
    out = "out" + r.choice([".svg"] * 6 + [".png", ".pdf"])
    _add_output(case, out)
    case.must_write.append(out)
    case.argv = ["render", "scene.yaml", "-o", out] + render_options(r, case, r.random() < 0.2)


def gen_manifest(r, case, bases, nrng):
    import copy
    case.files["box.stl"] = bases.mesh[("box", "stl")]
    case.files["torus.ply"] = bases.mesh[("torus", "ply")]
    case.files["scene.yaml"] = yaml.safe_dump(scene_tree(r), sort_keys=False).encode()
    tree = {
        "output_dir": "build",
        "defaults": {"style": "gooch", "size": "300x200"},
        "figures": [
            {"name": "A", "mesh": "box.stl", "view": "iso", "outputs": ["a.svg"]},
            {"name": "B", "scene": "scene.yaml", "outputs": ["b.svg", "b.png"]},
            {"name": "C", "mesh": "torus.ply", "set": {"shading.b": 0.5}, "scale": 1, "outputs": ["c.pdf"]},
        ],
    }
    if r.random() < 0.3:
        del tree["output_dir"]
    if r.random() < 0.15:  # the failing figure with two outputs
        tree["figures"][2] = {"name": "C", "mesh": "torus.ply", "size": r.choice(["1000000x1000000", "40000x40000"]),
                              "outputs": ["c.svg", "c.png"]}
    keys = ["output_dir", "defaults", "figures", "name", "mesh", "scene", "style", "set", "view", "azimuth",
            "elevation", "perspective", "distance", "up", "size", "scale", "outputs"]
    c = r.random()
    if c < 0.75:
        t = copy.deepcopy(tree)
        data, d = mutate_yaml_doc(r, t, keys)
        final = t if not d.startswith(("bytes", "document")) else tree
    else:
        data, d, final = yaml.safe_dump(tree, sort_keys=False).encode(), "valid manifest", tree
    case.note(f"manifest: {d}")
    case.files["figures.yaml"] = data
    out_dir = final.get("output_dir") if isinstance(final, dict) else None
    prefix = (out_dir + "/") if isinstance(out_dir, str) and out_dir == "build" else ("" if out_dir is None else None)
    figs = final.get("figures") if isinstance(final, dict) else None
    for fig in figs if isinstance(figs, list) else []:
        if not isinstance(fig, dict):
            continue
        name, outs = fig.get("name"), fig.get("outputs")
        if isinstance(name, str) and isinstance(outs, list) and prefix is not None:
            rel = [prefix + o for o in outs if isinstance(o, str) and re.fullmatch(r"[\w.-]+", o)]
            case.figures[name] = rel
            for o in rel:
                if r.random() < 0.8:
                    if prefix:
                        case.dirs.append("build")
                    case.files[o] = OLD
    if r.random() < 0.35:
        cache = {"format": 1, "figures": {"A": {"key": "0" * 64, "outputs": []}}}
        c = r.random()
        if c < 0.5:
            blob, d = mutate_yaml_doc(r, cache, ["format", "figures", "key", "outputs", "A", "B"])
            try:  # as JSON where the mutation kept it plain data, else the YAML text itself
                blob = json.dumps(yaml.safe_load(blob)).encode() if len(blob) < 5000 else blob
            except Exception:
                pass
        elif c < 0.8:
            blob = r.choice([b'{"format":1,"figures":{"A":"x"}}', b'{"format":1,"figures":{"A":[1]}}',
                             b'{"format":1,"figures":[]}', b'[]', b'null', b'{"format":"1"}', b"\xff\xfe",
                             b'{"format":1,"figures":{"A":{"key":5,"outputs":"a.svg"}}}'])
            d = "corrupt cache"
        else:
            blob, d = None, "cache is a directory"
            case.dirs.append(".vecillus-cache.json")
        if blob is not None:
            case.files[".vecillus-cache.json"] = blob
        case.note(d)
    case.outputs.append(".vecillus-cache.json")
    argv = ["build", "figures.yaml"]
    argv += r.choice([["-j", "1"]] * 12 + [["-j", "2"], ["-j", "0"], ["-j", "-1"], ["-j", "x"]])
    if r.random() < 0.2:
        argv.append("--force")
    if r.random() < 0.1:
        argv.append("-q")
    if r.random() < 0.02:
        argv += ["--scheduler", r.choice(["", "nonsense", "inproc://x", "tcp://127.0.0.1:99999", "tcp://:"])]
        case.note("scheduler")
    case.argv = argv


def py(v):
    """Source text of a value (floats incl. inf/nan)."""
    if isinstance(v, float):
        if v != v:
            return "float('nan')"
        if v in (float("inf"), float("-inf")):
            return f"float('{v}')"
    if isinstance(v, (list, tuple)):
        inner = ", ".join(py(x) for x in v)
        return f"[{inner}]" if isinstance(v, list) else f"({inner}{',' if len(v) == 1 else ''})"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{py(k)}: {py(x)}" for k, x in v.items()) + "}"
    return repr(v)


def api_value(r, good):
    return good if r.random() < 0.7 else wrong_value(r) if r.random() < 0.8 else r.choice(["abc", [1], 1j, b"x", ()])


def gen_api(r, case, bases, nrng):
    lines = ["import numpy as np", "import vecillus", "from vecillus.style import Material"]
    c = r.random()
    if c < 0.4:
        V, F, d = random_soup(r, nrng)
        case.note(d)
        if r.random() < 0.15:
            op = r.choice(["complex", "int", "badindex", "negindex", "shape", "empty", "float32"])
            case.note(f"arrays: {op}")
            lines.append(f"V = np.array({py(V.tolist())})")
            lines.append(f"F = np.array({py(F.tolist())})")
            lines.append({"complex": "V = V + 1j", "int": "V = (V * 10).astype(np.int64) if np.isfinite(V).all() else V",
                          "badindex": "F = F.copy(); F[0, 0] = 10**6", "negindex": "F = F.copy(); F[0, 0] = -1",
                          "shape": "F = F[:, :2]", "empty": "F = F[:0]", "float32": "V = V.astype(np.float32)"}[op])
        else:
            lines.append(f"V = np.array({py(V.tolist())})")
            lines.append(f"F = np.array({py(F.tolist())})")
        mesh = "(V, F)"
    else:
        model, fmt, data = _mesh_base(r, bases, ("stl", "ply", "obj"))
        mesh_name = f"{model}{SUFFIX[fmt]}"
        case.files[mesh_name] = data
        mesh = repr(mesh_name)
        case.note(f"{model} {fmt}")
    kw = {}
    if r.random() < 0.5:
        kw["view"] = api_value(r, r.choice(VIEWS))
    for k, good in (("azimuth", r.uniform(-360, 360)), ("elevation", r.uniform(-90, 90))):
        if r.random() < 0.35:
            kw[k] = api_value(r, good)
    if r.random() < 0.3:
        kw["perspective"] = api_value(r, r.choice([30.0, 1e-300, 179.9, 90]))
        if r.random() < 0.5:
            kw["distance"] = api_value(r, r.choice([2.0, 1e20, 0.5]))
    if r.random() < 0.3:
        kw["size"] = api_value(r, r.choice(["300x200", "100mmx50mm", (300, 200)]))
    if r.random() < 0.3:
        kw["style"] = api_value(r, r.choice(STYLES))
    if r.random() < 0.3:
        kw["overrides"] = api_value(r, r.choice([[f"{set_key(r)}={set_value(r)[:100]}"],
                                                 {set_key(r): wrong_value(r)}]))
    if r.random() < 0.2:
        kw["up"] = api_value(r, r.choice(["z", "y"]))
    if r.random() < 0.1:
        kw["face_ids"] = api_value(r, True)
    code_kw = ", ".join(f"{k}={py(v)}" for k, v in kw.items())
    mats = ""
    if r.random() < 0.2:
        margs = {}
        if r.random() < 0.7:
            margs["model"] = api_value(r, r.choice(["gooch", "phong", "constant", "metal"]))
        if r.random() < 0.7:
            margs["color"] = api_value(r, r.choice([(1, 0, 0), (2, 0, 0), (float("nan"), 0, 0), (-1, 0, 0)]))
        if r.random() < 0.5:
            margs["axis"] = api_value(r, r.choice([(0, 0, 1), (0, 0, 0), (float("nan"), 0, 1), (1e308, 0, 0)]))
        lines.append("m = Material(" + ", ".join(f"{k}={py(v)}" for k, v in margs.items()) + ")")
        mats = ", materials=[m]"
    if r.random() < 0.1:
        T = r.choice([np.eye(4).tolist(), np.zeros((4, 4)).tolist(), [[float("nan")] * 4] * 4, [[1, 0], [0, 1]],
                      (np.eye(4) * 1e300).tolist(), "x"])
        mats += f", transforms=[{py(T)}]"
    lines.append(f"ill = vecillus.render({mesh}{', ' if code_kw else ''}{code_kw}{mats})")
    c = r.random()
    if c < 0.5:
        s = api_value(r, r.choice([1.0, 2.0, 0.5]))
        lines.append(f"svg = ill.to_svg({py(s)})")
    else:
        name = r.choice(["out.svg", "out.png", "out.pdf", "out.txt", "o" * 250 + ".svg"])
        _add_output(case, name)
        s = api_value(r, r.choice([1.0, 2.0]))
        lines.append(f"ill.save({name!r}, scale={py(s)})")
    case.code = "\n".join(lines) + "\n"


GENERATORS = {"mesh": gen_render, "soup": gen_render, "options": gen_render, "style": gen_style,
              "scene": gen_scene, "manifest": gen_manifest, "api": gen_api}


def make_case(seed, index, bases):
    r = random.Random(f"vecillus-fuzz:{seed}:{index}")
    nrng = np.random.default_rng([seed, index])
    kind = r.choices(KINDS, WEIGHTS)[0]
    case = Case(index=index, kind=kind)
    GENERATORS[kind](r, case, bases, nrng)
    if kind == "api":
        case.mode = "api"
    elif r.random() < SUBPROCESS_SHARE and _execable(case.argv):
        case.mode = "subprocess"
    return case


def _execable(argv):
    """Whether a command line can reach a process at all: the kernel refuses a NUL byte in an
    argument and an argument list past ARG_MAX (such cases run in-process instead)."""
    return all("\0" not in a for a in argv) and sum(len(os.fsencode(a)) + 1 for a in argv) < 100_000


# ------------------------------------------------------------------ running


def materialize(case, d):
    d.mkdir(parents=True)
    for name in case.dirs:
        (d / name).mkdir(parents=True, exist_ok=True)
    for name, data in case.files.items():
        p = Path(os.fsdecode(os.path.join(os.fsencode(str(d)), os.fsencode(name))))
        p.parent.mkdir(parents=True, exist_ok=True)
        with open(os.path.join(os.fsencode(str(d)), os.fsencode(name)), "wb") as f:
            f.write(data)
    for name, target in case.symlinks.items():
        os.symlink(target, d / name)
    for name, mode in case.chmod.items():
        os.chmod(d / name, mode)


def snapshot(d):
    """{relative path (bytes): (kind, content, mode)} of everything below d."""
    out = {}
    base = os.fsencode(str(d))
    for root, dirs, files in os.walk(base):
        for n in dirs + files:
            p = os.path.join(root, n)
            rel = os.path.relpath(p, base)
            if os.path.islink(p):
                out[rel] = ("link", os.readlink(p), 0)
            elif os.path.isdir(p):
                out[rel] = ("dir", b"", 0)
            else:
                try:
                    with open(p, "rb") as f:
                        data = f.read()
                except OSError:
                    data = b"<unreadable>"
                out[rel] = ("file", data, os.stat(p).st_mode & 0o7777)
    return out


def _child(case, d, run_dir, timeout, mem_bytes):
    """In the forked child: limits, redirections, then the case; never returns."""
    rc = 70
    try:
        os.setpgid(0, 0)
        os.chdir(d)
        resource.setrlimit(resource.RLIMIT_AS, (mem_bytes, mem_bytes))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
        signal.signal(signal.SIGALRM, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.alarm(int(timeout) + 1)
        devnull = os.open(os.devnull, os.O_RDONLY)
        os.dup2(devnull, 0)
        out = os.open(os.path.join(run_dir, "stdout"), os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        err = os.open(os.path.join(run_dir, "stderr"), os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(out, 1)
        os.dup2(err, 2)
        if case.mode == "subprocess":
            env = dict(os.environ)
            env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
            env.pop("PYTHONWARNINGS", None)
            argv = [sys.executable, "-m", "vecillus", *case.argv]
            os.execve(sys.executable, [os.fsencode(a) for a in argv], env)
        sys.stdin = open(0, "r", closefd=False)
        sys.stdout = open(1, "w", encoding="utf-8", errors="backslashreplace", closefd=False)
        sys.stderr = open(2, "w", encoding="utf-8", errors="backslashreplace", closefd=False)
        import vecillus
        import vecillus.cli
        try:
            if case.mode == "api":
                try:
                    exec(compile(case.code, "<case>", "exec"), {"__name__": "__fuzz__"})
                    rc = 0
                except vecillus.VecillusError as e:
                    print(f"VecillusError: {e}", file=sys.stderr)
                    rc = 2
            else:
                code = vecillus.cli.main(case.argv)
                rc = 0 if code is None else code if isinstance(code, int) else 1
        except SystemExit as e:
            c = e.code
            rc = 0 if c is None else c if isinstance(c, int) else 1
            if not isinstance(c, (int, type(None))):
                print(c, file=sys.stderr)
        except BaseException:
            traceback.print_exc()
            rc = 1
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except BaseException:
            pass
    except BaseException:
        try:
            traceback.print_exc()
        except BaseException:
            pass
    os._exit(rc & 0xFF if isinstance(rc, int) else 1)


@dataclass
class Result:
    rc: int | None
    signal: int | None
    seconds: float
    maxrss: int  # bytes
    stdout: str
    stderr: str
    timed_out: bool


_FRAME = re.compile(r'File "([^"]+)", line \d+, in (\S+)')


def _signature_of_traceback(text):
    frames = _FRAME.findall(text)
    last = [l for l in text.strip().splitlines() if l and not l.startswith(" ")]
    exc = last[-1].split(":")[0] if last else "?"
    ours = [(f, fn) for f, fn in frames if "/vecillus/" in f and "/benchmarks/" not in f]
    where = f"{Path(ours[-1][0]).name}:{ours[-1][1]}" if ours else "?"
    deepest = frames[-1] if frames else None
    lib = ""
    if deepest and "/vecillus/" not in deepest[0]:
        m = re.search(r"site-packages/([^/]+)", deepest[0])
        lib = f" (in {m.group(1) if m else Path(deepest[0]).name})"
    return f"{exc} at {where}{lib}"


def _noise_signature(line):
    line = re.sub(r"^.*/([\w.]+\.py):\d+:", r"\1:", line.strip())
    return re.sub(r"\d+", "N", line)[:120]


def check(case, before, after, res, max_rss):
    """The contract violations of a finished case: [(class, signature)]."""
    v = []
    err_lines = res.stderr.splitlines()
    out_text = res.stdout
    if res.timed_out:
        v.append(("timeout", f"over the time limit ({case.kind})"))
    elif res.signal is not None:
        v.append(("killed", f"signal {res.signal}"))
    if any(str(o).lower().endswith(".png") for o in case.outputs):
        max_rss += PNG_ALLOWANCE  # a PNG may legitimately need its raster (up to 1 GiB)
    if res.maxrss > max_rss:
        v.append(("memory", f"peak RSS over {max_rss >> 20} MB"))
    if "MemoryError" in res.stderr or "out of memory" in res.stderr or "out of memory" in out_text:
        v.append(("memory", "out of memory"))
    if "Traceback (most recent call last)" in res.stderr or "Traceback (most recent call last)" in out_text:
        if case.mode == "api":
            v.append(("api-exception", _signature_of_traceback(res.stderr)))
        else:
            v.append(("traceback", _signature_of_traceback(res.stderr or out_text)))
    build = case.argv[:1] == ["build"]
    failed_figs, built_figs = set(), set()
    for line in out_text.splitlines():
        m = re.match(r"(FAILED|built|skipped) (.+?)(: | \(up to date\)|$)", line)
        if m:
            (failed_figs if m.group(1) == "FAILED" else built_figs if m.group(1) == "built" else set()).add(m.group(2))
        if line.startswith("FAILED ") and ": internal error: " in line:
            v.append(("internal-error", "build figure: " + line.split(": internal error: ", 1)[1].split(":")[0]))
        if line.startswith("FAILED ") and ("\n" in line or len(line) > MAX_MESSAGE):
            v.append(("long-message", "FAILED line"))
    if "File name too long" in res.stderr and all(len(os.fsencode(o)) <= 255 for o in case.outputs if o):
        v.append(("long-name-refused", "an output name of at most 255 bytes refused as too long"))
    if case.mode != "api" and res.rc is not None and not res.timed_out:
        errors = [l for l in err_lines if l.startswith(ERROR)]
        noise = [l for l in err_lines if not l.startswith((ERROR, WARNING)) and l != TRUNCATED]
        tb = any(c == "traceback" for c, _ in v)
        ok_codes = (0, 1, 2) if build else (0, 2)
        if res.rc not in ok_codes and not tb:
            v.append(("exit-code", f"exit {res.rc}"))
        if build and res.rc == 1 and not failed_figs and not tb:
            v.append(("exit-code", "build exit 1 without a FAILED line"))
        if res.rc == 2 and len(errors) != 1 and not tb:
            v.append(("error-lines", f"{len(errors)} error lines on exit 2"))
        if res.rc in (0, 1) and errors:
            v.append(("error-lines", f"error line on exit {res.rc}"))
        if noise and not tb:
            v.append(("stderr-noise", _noise_signature(noise[0])))
        for l in errors:
            if len(l) > MAX_MESSAGE:
                v.append(("long-message", f"error line over {MAX_MESSAGE} characters"))
            elif ": " not in l[len(ERROR):]:
                v.append(("error-format", "no '<source>: <problem>'"))
    if case.mode == "api" and res.rc not in (0, 2) and not res.timed_out and not any(
            c in ("api-exception", "memory") for c, _ in v):
        v.append(("api-exception", f"exit {res.rc}"))
    # files
    outputs = {os.fsencode(o) for o in case.outputs if o}
    added = [p for p in after if p not in before]
    changed = [p for p in before if p in after and after[p] != before[p] or p not in after]
    temps = [p for p in added if re.search(rb"(^|/)\..*\.tmp$|\.tmp$|\.tmp\.", p)]
    if temps:
        v.append(("temp-file-left", f"{case.kind}"))
    if build:
        allowed = {os.fsencode(".vecillus-cache.json")}
        for name in built_figs:
            allowed |= {os.fsencode(o) for o in case.figures.get(name, [])}
        if res.rc == 2:
            allowed = set()
        known = {os.fsencode(o): n for n, outs in case.figures.items() for o in outs}
        for p in changed:
            if p in known and known[p] in failed_figs:
                v.append(("clobbered-output", "output of a FAILED figure replaced"))
            elif p not in allowed and (p not in known or res.rc == 2):
                v.append(("clobbered-output" if p in known else "input-modified",
                          f"build exit {res.rc}: {'an output' if p in known else 'a non-output file'} changed"))
        for p in added:
            if p in temps or p.endswith(b".svg") or p.endswith(b".png") or p.endswith(b".pdf") or p in allowed:
                if res.rc == 2 and p not in temps:
                    v.append(("partial-output", "file written by a build that exited 2"))
                continue
            if p.startswith(b"build") and after[p][0] == "dir":
                continue
            v.append(("stray-file", "build added an unexpected file"))
    else:
        failed = res.rc != 0 or res.timed_out or res.signal is not None
        for p in changed:
            if failed:
                v.append(("clobbered-output" if p in outputs else "input-modified",
                          f"{'an output' if p in outputs else 'an input'} changed by a failed run"))
            elif p not in outputs:
                v.append(("input-modified", "a non-output file changed by a successful run"))
        for p in added:
            if p in temps:
                continue
            if failed:
                v.append(("partial-output", "a file added by a failed run"))
            elif p not in outputs:
                v.append(("stray-file", "a successful run wrote an unexpected file"))
        if not failed:
            for name, mode in case.chmod.items():
                b = os.fsencode(name)
                if not mode & 0o200 and name in case.outputs and after.get(b) != before.get(b):
                    v.append(("readonly-replaced", "a read-only output was replaced without --force"))
            for o in case.must_write:
                b = os.fsencode(o) if o else b""
                if not o or b not in after or after[b][0] != "file" or after[b] == before.get(b):
                    v.append(("no-output", "exit 0 without writing the named output"))
    return sorted(set(v))


def run_all(cases_iter, n, jobs, timeout, max_rss, work, on_done):
    """Run the cases, `jobs` at a time, each in a forked child; calls on_done(case, result, before, after)."""
    running = {}
    it = iter(cases_iter)
    exhausted = False
    mem_bytes = 2 * max_rss + PNG_ALLOWANCE
    while running or not exhausted:
        while not exhausted and len(running) < jobs:
            try:
                case = next(it)
            except StopIteration:
                exhausted = True
                break
            d = work / f"{case.index:06d}"
            run_dir = work / f"{case.index:06d}.run"
            run_dir.mkdir(parents=True)
            materialize(case, d)
            before = snapshot(d)
            sys.stdout.flush()
            sys.stderr.flush()
            pid = os.fork()
            if pid == 0:
                _child(case, d, str(run_dir), timeout, mem_bytes)
            running[pid] = (case, d, run_dir, before, time.monotonic(), False)
        if not running:
            break
        # see a child's exit without reaping it, so that its process group (pool workers it may
        # have left) can be killed while its pid cannot yet be reused; then reap it
        info = os.waitid(os.P_ALL, 0, os.WEXITED | os.WNOHANG | os.WNOWAIT)
        if info is None or info.si_pid not in running:
            if info is not None:  # not one of ours (cannot happen: we fork nothing else)
                os.waitpid(info.si_pid, 0)
                continue
            now = time.monotonic()
            for p, (case, d, run_dir, before, t0, killed) in list(running.items()):
                if not killed and now - t0 > timeout:
                    try:
                        os.killpg(p, signal.SIGKILL)
                    except OSError:
                        pass
                    running[p] = (case, d, run_dir, before, t0, True)
            time.sleep(0.002)
            continue
        pid = info.si_pid
        try:
            os.killpg(pid, signal.SIGKILL)  # the zombie still holds pid and group: only ours die
        except OSError:
            pass
        _, status, ru = os.wait4(pid, 0)
        case, d, run_dir, before, t0, killed = running.pop(pid)
        secs = time.monotonic() - t0
        sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else None
        rc = os.WEXITSTATUS(status) if os.WIFEXITED(status) else None
        timed_out = killed or sig == signal.SIGALRM or secs > timeout
        res = Result(rc=rc, signal=sig, seconds=secs, maxrss=ru.ru_maxrss * 1024,
                     stdout=_read(run_dir / "stdout"), stderr=_read(run_dir / "stderr"), timed_out=timed_out)
        for p in (d, ):
            _make_writable(p)
        after = snapshot(d)
        on_done(case, res, before, after)
        shutil.rmtree(d, ignore_errors=True)
        shutil.rmtree(run_dir, ignore_errors=True)


def _make_writable(d):
    for root, dirs, _files in os.walk(d):
        for n in dirs:
            try:
                os.chmod(os.path.join(root, n), 0o755)
            except OSError:
                pass


def _read(p, head=4_000_000, tail=200_000):
    """The text of an output file; of a huge one, its head and its tail (a traceback's end)."""
    try:
        with open(p, "rb") as f:
            data = f.read(head + 1)
            if len(data) > head:
                f.seek(max(head, os.fstat(f.fileno()).st_size - tail))
                rest = f.read()
                rest = rest[rest.find(b"\n") + 1:] if b"\n" in rest else b""  # whole lines only
                data = data[:head] + b"\n" + TRUNCATED.encode() + b"\n" + rest
    except OSError:
        return ""
    return data.decode("utf-8", "backslashreplace")


# ------------------------------------------------------------------ reporting


def save_reproducer(out, case, res, violations):
    d = Path(out) / "cases" / f"{case.index:06d}"
    if d.exists():
        shutil.rmtree(d)
    materialize(case, d / "files")
    for name in case.chmod:
        os.chmod(d / "files" / name, 0o644)  # keep the reproducer removable; see description
    line = f"case {case.index} [{case.kind}/{case.mode}]: " + "; ".join(f"{c}: {s}" for c, s in violations) \
        + f" | exit {res.rc} | input: " + "; ".join(case.desc)
    line = line.replace("\n", "\\n")
    (d / "description.txt").write_text(line + (f" | chmod {case.chmod}" if case.chmod else "") + "\n",
                                       encoding="utf-8", errors="backslashreplace")
    (d / "run.txt").write_text(f"exit {res.rc}, signal {res.signal}, {res.seconds:.2f} s, "
                               f"peak RSS {res.maxrss >> 20} MB, timed out: {res.timed_out}\n")
    (d / "stdout.txt").write_text(res.stdout[:20000], encoding="utf-8", errors="backslashreplace")
    (d / "stderr.txt").write_text(res.stderr[:20000], encoding="utf-8", errors="backslashreplace")
    if case.mode == "api":
        (d / "repro.py").write_text("# run in files/ with PYTHONPATH=<checkout>\n" + case.code,
                                    encoding="utf-8", errors="surrogateescape")
    else:
        (d / "argv.json").write_text(json.dumps(case.argv) + "\n")
        cmd = " ".join(shlex.quote(a) for a in case.argv)
        chm = "".join(f"chmod {oct(m)[2:]} {shlex.quote(n)}\n" for n, m in case.chmod.items())
        (d / "repro.sh").write_bytes(
            ("#!/bin/sh\n# run from a copy of files/; PYTHONPATH=<checkout>\n" + chm
             + f"python3 -m vecillus {cmd}\necho \"exit $?\"\n").encode("utf-8", "surrogateescape"))
    return d, line


def case_size(case):
    return sum(len(v) for v in case.files.values()) + len(case.code) + sum(len(a) for a in case.argv)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--start", type=int, default=0, help="first case number (to re-run one: --start N --cases 1)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="fuzz-out")
    ap.add_argument("--timeout", type=float, default=20.0, help="seconds per case")
    ap.add_argument("--max-rss", type=int, default=768,
                    help="MB of peak memory per case, plus 1280 for a PNG output (RLIMIT_AS: twice that, "
                    "plus 1280)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    t_start = time.monotonic()
    import cairosvg  # noqa: F401  (everything a case may need, imported once before forking)
    import shapely  # noqa: F401
    import trimesh  # noqa: F401
    import vecillus
    import vecillus.build  # noqa: F401
    import vecillus.cli  # noqa: F401
    import vecillus.export  # noqa: F401
    import vecillus.scenefile  # noqa: F401
    import vecillus.svg  # noqa: F401
    bases = Bases()
    out = Path(args.out)
    if (out / "cases").exists():
        shutil.rmtree(out / "cases")
    out.mkdir(parents=True, exist_ok=True)
    by_kind, by_mode, outcomes = {}, {}, {}
    violations = {}  # class -> signature -> [(size, index, line)]
    n_bad = [0]
    slow = []

    def on_done(case, res, before, after):
        by_kind[case.kind] = by_kind.get(case.kind, 0) + 1
        by_mode[case.mode] = by_mode.get(case.mode, 0) + 1
        rc = "timeout" if res.timed_out else f"exit {res.rc}" if res.rc is not None else f"signal {res.signal}"
        outcomes.setdefault(case.kind, {})[rc] = outcomes.setdefault(case.kind, {}).get(rc, 0) + 1
        slow.append((res.seconds, case.index))
        v = check(case, before, after, res, args.max_rss << 20)
        if v:
            n_bad[0] += 1
            _, line = save_reproducer(out, case, res, v)
            for cls, sig in v:
                violations.setdefault(cls, {}).setdefault(sig, []).append((case_size(case), case.index, line))
            if not args.quiet:
                print(line[:300], flush=True)

    generator_errors = []

    def gen():
        for i in range(args.start, args.start + args.cases):
            try:
                yield make_case(args.seed, i, bases)
            except Exception as e:  # a bug of the fuzzer itself: reported apart, never hidden
                generator_errors.append(f"case {i}: {type(e).__name__}: {e}"[:300])
                print(f"fuzz: cannot generate case {i}: {type(e).__name__}: {e}"[:300], file=sys.stderr)

    with tempfile.TemporaryDirectory(prefix="vecillus-fuzz-") as work:
        run_all(gen(), args.cases, args.jobs, args.timeout, args.max_rss << 20, Path(work), on_done)
    seconds = time.monotonic() - t_start
    ru_self, ru_kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = ru_self.ru_utime + ru_self.ru_stime + ru_kids.ru_utime + ru_kids.ru_stime
    summary = {
        "vecillus": str(Path(vecillus.__file__).resolve().parent),
        "seed": args.seed, "start": args.start, "cases": sum(by_kind.values()),
        "by_kind": dict(sorted(by_kind.items())), "by_mode": dict(sorted(by_mode.items())),
        "outcomes": {k: dict(sorted(v.items())) for k, v in sorted(outcomes.items())},
        "violating_cases": n_bad[0], "generator_errors": generator_errors,
        "violations": {cls: {sig: {"cases": len(items), "minimal": f"cases/{min(items)[1]:06d}",
                                   "indices": sorted(i for _, i, _ in items)}
                             for sig, items in sorted(sigs.items())}
                       for cls, sigs in sorted(violations.items())},
        "seconds": round(seconds, 1), "cpu_seconds": round(cpu, 1),
        "slowest": [{"case": i, "seconds": round(s, 2)} for s, i in sorted(slow, reverse=True)[:5]],
    }
    lines = [f"vecillus fuzz: seed {args.seed}, cases {args.start}..{args.start + args.cases - 1} "
             f"({summary['cases']} run) against {summary['vecillus']}",
             "by kind: " + ", ".join(f"{k} {n}" for k, n in summary["by_kind"].items())
             + " | by mode: " + ", ".join(f"{k} {n}" for k, n in summary["by_mode"].items()),
             "outcomes: " + "; ".join(f"{k}: " + ", ".join(f"{o} {n}" for o, n in v.items())
                                      for k, v in summary["outcomes"].items()),
             f"violating cases: {n_bad[0]}"]
    if generator_errors:
        lines.append(f"fuzzer bugs: {len(generator_errors)} cases could not be generated: {generator_errors[:3]}")
    for cls, sigs in summary["violations"].items():
        lines.append(f"  {cls}: {sum(s['cases'] for s in sigs.values())}")
        for sig, s in sigs.items():
            first = min(violations[cls][sig])[2]
            lines.append(f"    {s['cases']:5d}  {sig}  -> {s['minimal']}")
            lines.append(f"           {first[:240]}")
    lines.append(f"time: {seconds:.1f} s ({seconds / max(1, summary['cases']) * 1000:.0f} ms/case, --jobs {args.jobs}); "
                 f"CPU {cpu:.1f} s ({cpu / max(1, summary['cases']) * 1000:.0f} ms/case)")
    text = "\n".join(lines) + "\n"
    (out / "summary.txt").write_text(text, encoding="utf-8", errors="backslashreplace")
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(text, end="")
    return 1 if n_bad[0] or generator_errors else 0


if __name__ == "__main__":
    sys.exit(main())
