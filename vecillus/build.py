"""Batch builds: `vecillus build figures.yaml` renders every figure a manifest lists.

    output_dir: build                 # optional; outputs resolve against it (else the manifest)
    defaults: {style: gooch}          # optional; settings every figure starts from
    figures:
      - name: bushing-iso
        mesh: bushing.stl             # or `scene: assembly.yaml`; relative to the manifest
        view: iso                     # also azimuth, elevation, perspective, distance, up
        style: gooch                  # a bundled name or a .yaml path (relative to the manifest)
        set: {shading.b: 0.55}        # style overrides, like --set
        size: 120mmx90mm
        scale: 2                      # PNG pixels per px
        outputs: [bushing-iso.svg, bushing-iso.pdf, bushing-iso.png]

Each figure is rendered once and every output is written from that one Illustration. Builds
are incremental: `.vecillus-cache.json` beside the manifest maps each figure's name to a hash
of everything its picture depends on (`figure_key`: the bytes of every mesh, the scene and
style texts, the overrides and settings, the vecillus version and source code); a figure
whose hash is unchanged and whose outputs all exist is skipped. Figures are built in a process pool (`-j N`)
or, with `--scheduler tcp://HOST:PORT`, as one task each on a dask.distributed cluster whose
workers see the same files. A figure that fails is reported and the others are still built;
the exit code is 1 if any failed, and 2 (a VecillusError) if the manifest itself is bad.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import sys
import time
import uuid
from pathlib import Path

from vecillus.errors import VecillusError

CACHE_NAME = ".vecillus-cache.json"
CACHE_FORMAT = 1
_CAMERA = ("view", "azimuth", "elevation", "perspective", "distance", "up")
_SETTINGS = ("style", "set", *_CAMERA, "size", "scale")
_FIGURE_KEYS = ("name", "mesh", "scene", *_SETTINGS, "outputs")
_TOP_KEYS = ("output_dir", "defaults", "figures")

figures_built_here = 0  # figures this process has rendered (tests use it to see where work ran)


# ------------------------------------------------------------------ manifest


def _is_num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _check_settings(fig, src, key):
    """Validate the types of figure settings; values are checked again when rendering."""
    from vecillus.camera import VIEWS
    from vecillus.scenefile import flatten_set
    out = {}
    for k, v in fig.items():
        where = f"{key}.{k}"
        if v is None:
            continue
        if k in ("mesh", "scene", "style", "size", "name") and (not isinstance(v, str) or not v.strip()):
            raise VecillusError(src, f"'{where}' must be a non-empty string")
        if k == "view" and v not in VIEWS:
            raise VecillusError(src, f"'{where}' must be one of {', '.join(VIEWS)}, got {v!r}")
        if k in ("azimuth", "elevation", "perspective", "distance", "scale") and not _is_num(v):
            raise VecillusError(src, f"'{where}' must be a number, got {v!r}")
        if k == "scale" and v <= 0:
            raise VecillusError(src, f"'{where}' must be a positive number, got {v!r}")
        if k == "up" and v not in ("z", "y"):
            raise VecillusError(src, f"'{where}' must be z or y, got {v!r}")
        if k == "set":
            v = flatten_set(v, src, where)
        out[k] = v
    return out


def load_manifest(path):
    """The figures of a manifest as plain dicts (absolute paths), ready for `build_figure`."""
    from vecillus import export
    from vecillus.scenefile import is_scene, resolve_style
    from vecillus.yamlfile import read_yaml_mapping
    path = Path(path)
    _, data = read_yaml_mapping(path, "manifest")
    src, base = path, path.resolve().parent
    for k in data:
        if k not in _TOP_KEYS:
            raise VecillusError(src, f"unknown key '{k}' (allowed: {', '.join(_TOP_KEYS)})")
    out_dir = base
    if data.get("output_dir") is not None:
        if not isinstance(data["output_dir"], str) or not data["output_dir"].strip():
            raise VecillusError(src, "'output_dir' must be the path of a folder")
        out_dir = (base / Path(data["output_dir"]).expanduser()).resolve()
    defaults = data.get("defaults") or {}
    if not isinstance(defaults, dict):
        raise VecillusError(src, "'defaults' must be a mapping of figure settings")
    for k in defaults:
        if k not in ("mesh", "scene", *_SETTINGS):
            raise VecillusError(src, f"unknown key 'defaults.{k}' (allowed: "
                                + ", ".join(f"defaults.{a}" for a in ("mesh", "scene", *_SETTINGS)) + ")")
    defaults = _check_settings(defaults, src, "defaults")
    figs = data.get("figures")
    if not isinstance(figs, list) or not figs:
        raise VecillusError(src, "'figures' must be a non-empty list of figures")
    specs, names, outputs = [], set(), {}
    for i, fig in enumerate(figs):
        key = f"figures[{i}]"
        if not isinstance(fig, dict):
            raise VecillusError(src, f"'{key}' must be a mapping with name, mesh or scene, and outputs")
        for k in fig:
            if k not in _FIGURE_KEYS:
                raise VecillusError(src, f"unknown key '{key}.{k}' (allowed: "
                                    + ", ".join(f"{key}.{a}" for a in _FIGURE_KEYS) + ")")
        own = _check_settings(fig, src, key)
        name = own.get("name")
        if name is None:
            raise VecillusError(src, f"'{key}.name' is missing")
        if name in names:
            raise VecillusError(src, f"'{key}.name': another figure is already called '{name}'")
        names.add(name)
        if "mesh" in own and "scene" in own:
            raise VecillusError(src, f"'{key}' needs exactly one of 'mesh' and 'scene', not both")
        merged = {**defaults, **own}
        if "mesh" in own or "scene" in own:  # a figure's own input replaces the default's
            merged.pop("scene" if "mesh" in own else "mesh", None)
        merged["set"] = {**defaults.get("set", {}), **own.get("set", {})}
        if ("mesh" in merged) == ("scene" in merged):
            raise VecillusError(src, f"'{key}' needs exactly one of 'mesh' and 'scene'")
        outs = fig.get("outputs")
        if not isinstance(outs, list) or not outs or not all(isinstance(o, str) and o.strip() for o in outs):
            raise VecillusError(src, f"'{key}.outputs' must be a non-empty list of .svg, .pdf or .png files")
        resolved = []
        for o in outs:
            p = (out_dir / Path(o).expanduser()).resolve()
            if p.suffix.lower() not in export.FORMATS:
                raise VecillusError(src, f"'{key}.outputs': unknown output format '{p.suffix}' of '{o}' "
                                    "(use .svg, .pdf or .png)")
            if str(p) in outputs:
                raise VecillusError(src, f"'{key}.outputs': '{o}' is also an output of '{outputs[str(p)]}'")
            outputs[str(p)] = name
            resolved.append(str(p))
        kind = "scene" if "scene" in merged else "mesh"
        inp = str((base / Path(merged[kind]).expanduser()).resolve())
        if is_scene(inp):  # `mesh: x.yaml` is a scene too
            kind = "scene"
        spec = {"name": name, "mesh": None, "scene": None, kind: inp, "outputs": resolved}
        for k in _SETTINGS:
            spec[k] = merged.get(k)
        spec["set"] = merged["set"]
        if spec["style"] is not None:
            spec["style"] = resolve_style(spec["style"], base)
        specs.append(spec)
    return specs


# ------------------------------------------------------------------ the hash of a figure's inputs


def _file_digest(path, role):
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except FileNotFoundError:
        raise VecillusError(path, f"{role} file not found") from None
    except IsADirectoryError:
        raise VecillusError(path, f"{role} is a directory, not a file") from None
    except OSError as e:
        raise VecillusError(path, f"cannot read {role}: {e.strerror or e}") from None


def _style_digest(style):
    """The style's text (a path, or a bundled name's file); None for the default."""
    from vecillus.style import styles_dir
    if style is None:
        style = "gooch"
    p = Path(style)
    if p.is_absolute():
        return ["file", _file_digest(p, "style")]
    bundled = styles_dir() / f"{style}.yaml"
    return ["bundled", style, _file_digest(bundled, "style") if bundled.exists() else None]


@functools.lru_cache(maxsize=1)
def _code_digest():
    """The library's own source: a development checkout changes without a new version."""
    h = hashlib.sha256()
    for p in sorted(Path(__file__).resolve().parent.glob("*.py")):
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def figure_key(spec, allowed=None):
    """A hash of everything a figure's picture depends on (shared by builds and Sphinx).

    The bytes of every mesh it reads, the scene text, the style text and overrides, the
    figure's own settings (every key of `spec` except its name, paths and outputs),
    `vecillus.__version__` and a digest of the library's own source files (so that a
    development checkout's changes invalidate too). Paths themselves are not hashed, so a
    moved tree keeps its cache. `allowed` confines every file it reads (vecillus.confine).
    """
    import vecillus
    from vecillus.scenefile import load_scene_file
    _confine(spec, allowed)
    inputs = {"version": vecillus.__version__, "code": _code_digest()}
    if spec.get("scene"):
        scene = load_scene_file(spec["scene"], allowed)
        inputs["scene"] = hashlib.sha256(scene.text.encode()).hexdigest()
        inputs["parts"] = [_file_digest(p.mesh, "mesh") for p in scene.parts]
        inputs["scene_style"] = _style_digest(scene.style) if scene.style else None
    else:
        inputs["mesh"] = _file_digest(spec["mesh"], "mesh")
    inputs["style"] = _style_digest(spec.get("style")) if spec.get("style") or not spec.get("scene") else None
    inputs["settings"] = {k: v for k, v in sorted(spec.items())
                          if k not in ("name", "mesh", "scene", "style", "outputs")}
    blob = json.dumps(inputs, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


# ------------------------------------------------------------------ one figure


def _confine(spec, allowed):
    """Refuse a spec's mesh, scene or style path outside the `allowed` folders (if not None)."""
    from vecillus.confine import check_path
    from vecillus.scenefile import resolve_style
    if allowed is not None:
        check_path(spec.get("scene") or spec["mesh"], allowed)
        if spec.get("style"):
            resolve_style(spec["style"], Path.cwd(), allowed)


def render_figure(spec, allowed=None):
    """Render one figure spec (mesh or scene plus settings) to an Illustration.

    `allowed`: folders every file read must be in (vecillus.confine), or None for any."""
    import vecillus
    from vecillus.scenefile import render_scene
    _confine(spec, allowed)
    cam = {k: spec.get(k) for k in _CAMERA}
    if spec.get("scene"):
        return render_scene(spec["scene"], style=spec.get("style"), size=spec.get("size"),
                            overrides=spec.get("set") or None, allowed=allowed, **cam)
    cam["view"] = cam["view"] or "iso"
    cam["up"] = cam["up"] or "z"
    return vecillus.render(spec["mesh"], style=spec.get("style") or "gooch", size=spec.get("size") or "800x600",
                           overrides=spec.get("set") or None, **cam)


def build_figure(spec):
    """Render one figure and write all its outputs; never raises. Runs in workers too."""
    global figures_built_here
    t0 = time.perf_counter()
    result = {"name": spec["name"], "ok": False, "message": "", "warnings": [], "seconds": 0.0}
    try:
        ill = render_figure(spec)
        scale = float(spec.get("scale") or 1.0)
        for out in spec["outputs"]:
            Path(out).parent.mkdir(parents=True, exist_ok=True)
            ill.save(out, scale=scale)
        result.update(ok=True, warnings=[str(w) for w in ill.warnings])
        figures_built_here += 1
    except VecillusError as e:
        result["message"] = str(e)
    except MemoryError:
        result["message"] = "out of memory"
    except Exception as e:  # a bug: report it as this figure's failure, keep building the others
        result["message"] = f"internal error: {type(e).__name__}: {e}"
    result["seconds"] = time.perf_counter() - t0
    return result


# ------------------------------------------------------------------ backends


def _failed(spec, message):
    return {"name": spec["name"], "ok": False, "message": message, "warnings": [], "seconds": 0.0}


def _run_inline(specs):
    for spec in specs:
        yield spec, build_figure(spec)


def _run_pool(specs, jobs):
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool
    pool = ProcessPoolExecutor(max_workers=jobs)
    try:
        futures = {pool.submit(build_figure, spec): spec for spec in specs}
        for fut in as_completed(futures):
            spec = futures[fut]
            try:
                res = fut.result()
            except BrokenProcessPool:
                res = _failed(spec, "the worker process died (out of memory?)")
            except Exception as e:
                res = _failed(spec, f"worker failed: {type(e).__name__}: {e}")
            yield spec, res
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _run_dask(specs, address):
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise VecillusError(f"--scheduler {address}",
                            "needs dask.distributed: pip install 'vecillus[dask]'") from None
    from distributed.comm.addressing import parse_address, parse_host_port
    try:
        scheme, where = parse_address(address)
        from distributed.comm.registry import backends
        if scheme not in backends:
            raise ValueError(f"unknown scheme '{scheme}://'")
        if scheme in ("tcp", "tls"):
            parse_host_port(where)
    except (ValueError, TypeError) as e:
        raise VecillusError(f"--scheduler {address}", f"not a scheduler address like tcp://HOST:PORT ({e})") from None
    try:  # the connect timeout is dask's: distributed.comm.timeouts.connect
        client = Client(address, set_as_default=False)
    except Exception as e:  # OSError, TimeoutError, ValueError for a malformed address, ...
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise VecillusError(f"--scheduler {address}", f"cannot connect to the dask scheduler: {msg}") from None
    token = uuid.uuid4().hex[:8]
    done = set()
    try:
        futures = {client.submit(build_figure, spec, key=f"vecillus-{spec['name']}-{token}", pure=False): spec
                   for spec in specs}
        try:
            for fut in as_completed(list(futures), loop=client.loop):
                spec = futures[fut]
                try:
                    res = fut.result()
                except Exception as e:  # the worker died, or the task could not run there
                    res = _failed(spec, f"dask task failed: {type(e).__name__}: {e}")
                done.add(spec["name"])
                yield spec, res
        except Exception as e:  # lost the scheduler: the figures not back yet fail
            msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            for spec in specs:
                if spec["name"] not in done:
                    yield spec, _failed(spec, f"lost the dask scheduler: {msg}")
    finally:
        client.close()


# ------------------------------------------------------------------ cache and report


def _load_cache(path):
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        if data.get("format") == CACHE_FORMAT and isinstance(data.get("figures"), dict):
            return data["figures"]
    except (OSError, ValueError, AttributeError):
        pass
    return {}  # missing or unreadable: everything is rebuilt


def _save_cache(path, figures):
    from vecillus.export import write_atomic
    text = json.dumps({"format": CACHE_FORMAT, "figures": figures}, indent=1, sort_keys=True) + "\n"
    write_atomic(path, text.encode())


class _Report:
    """Plain lines off a TTY; one redrawn `\\r` progress line on a TTY (failures still get a line)."""

    def __init__(self, total, stream=None):
        self.stream = stream or sys.stdout
        self.tty = self.stream.isatty()
        self.total, self.done = total, 0
        self.counts = {"built": 0, "skipped": 0, "failed": 0}
        self._width = 0

    def _line(self, text):
        if self.tty:
            self._clear()
        print(text, file=self.stream, flush=True)

    def _clear(self):
        if self._width:
            self.stream.write("\r" + " " * self._width + "\r")
            self._width = 0

    def _bar(self, last):
        if not self.tty:
            return
        n = 24
        fill = n * self.done // max(self.total, 1)
        text = f"[{'#' * fill}{'.' * (n - fill)}] {self.done}/{self.total} {last}"
        try:
            cols = os.get_terminal_size(self.stream.fileno()).columns - 1
        except (OSError, ValueError, AttributeError):
            cols = 0
        cols = cols if cols >= 20 else 79  # a pty may report 0 columns
        text = text[:cols]
        self.stream.write("\r" + text + " " * max(0, self._width - len(text)))
        self.stream.flush()
        self._width = len(text)

    def building(self, n):
        if n:
            self._bar(f"building {n} figure{'s' if n > 1 else ''}...")

    def __call__(self, status, name, message=""):
        self.done += 1
        self.counts[status] += 1
        if status == "failed":
            self._line(f"FAILED {name}: {message}")
        elif not self.tty:
            self._line(f"built {name}" if status == "built" else f"skipped {name} (up to date)")
        self._bar(name)

    def summary(self):
        if self.tty:
            self._clear()
        c = self.counts
        print(f"{c['built']} built, {c['skipped']} skipped, {c['failed']} failed", file=self.stream, flush=True)


def build(manifest, jobs=None, scheduler=None, force=False, stream=None, warn=None):
    """Build a manifest's figures; returns {"built": n, "skipped": n, "failed": n}."""
    if jobs is not None and jobs < 1:
        raise VecillusError(f"-j {jobs}", "the number of jobs must be at least 1")
    manifest = Path(manifest)
    specs = load_manifest(manifest)
    cache_path = manifest.resolve().parent / CACHE_NAME
    cache = _load_cache(cache_path)
    report = _Report(len(specs), stream)
    todo, keys = [], {}
    for spec in specs:
        try:
            keys[spec["name"]] = key = figure_key(spec)
        except VecillusError as e:
            cache.pop(spec["name"], None)
            report("failed", spec["name"], str(e))
            continue
        entry = cache.get(spec["name"]) or {}
        if not force and entry.get("key") == key and all(Path(o).exists() for o in spec["outputs"]):
            report("skipped", spec["name"])
        else:
            todo.append(spec)
    report.building(len(todo))
    jobs = jobs or os.cpu_count() or 1
    if scheduler:
        results = _run_dask(todo, scheduler)
    elif min(jobs, len(todo)) <= 1:
        results = _run_inline(todo)
    else:
        results = _run_pool(todo, min(jobs, len(todo)))
    for spec, res in results:
        name = spec["name"]
        for w in res.get("warnings", ()):
            if warn:
                warn(f"{name}: {w}")
        if res["ok"]:
            cache[name] = {"key": keys[name], "outputs": spec["outputs"]}
            report("built", name)
        else:
            cache.pop(name, None)
            report("failed", name, res["message"])
        _save_cache(cache_path, cache)  # after every figure, so an interrupted build keeps its work
    _save_cache(cache_path, cache)
    report.summary()
    return dict(report.counts)


# ------------------------------------------------------------------ CLI


def run(args):
    """`vecillus build`: exit 0 if every figure is built or up to date, 1 if any failed."""
    def warn(text):
        if not args.quiet:
            print(f"vecillus: warning: {text}", file=sys.stderr)
    counts = build(args.manifest, jobs=args.jobs, scheduler=args.scheduler, force=args.force, warn=warn)
    return 1 if counts["failed"] else 0
