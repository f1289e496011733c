"""Batch builds: `vecillus build figures.yaml` renders every figure a manifest lists.

    output_dir: build                 # optional; outputs resolve against it (else the manifest)
    defaults: {style: gooch}          # optional; settings every figure starts from
    figures:
      - name: bushing-iso
        mesh: bushing.stl             # or `scene: assembly.yaml`; relative to the manifest
        view: iso                     # also azimuth, elevation, perspective, distance, up,
                                      # drawing_scale (1:2) and units (mm); or camera_in: cam.json
        style: gooch                  # a bundled name or a .yaml path (relative to the manifest)
        set: {shading.b: 0.55}        # style overrides, like --set
        size: 120mmx90mm
        scale: 2                      # PNG pixels per px
        dpi: 300                      # what the PNG records (and, on a print-unit page, its scale)
        outputs: [bushing-iso.svg, bushing-iso.pdf, bushing-iso.png]

Each figure is rendered once and every output is written from that one Illustration, all of
them or none (`export.write_all`). Builds are incremental: `.vecillus-cache.json` beside the
manifest keeps, per manifest file and figure name, a hash of everything its picture depends
on (`figure_key`: the bytes of every mesh, the scene and style texts, the overrides and
settings, a camera file's bytes, the vecillus version and source code) and what the build wrote: each output's path
(relative to the manifest's folder) and the sha256 of its bytes. A figure is skipped only if
its hash is unchanged, its outputs are exactly the recorded paths, and each of them is still
a regular file with the recorded digest; anything else rebuilds it. A cache that cannot be
read counts as empty; one that cannot be written gives a warning and the build goes on.
Figures are built in a process pool (`-j N`) or, with `--scheduler tcp://HOST:PORT`, as one
task each on a dask.distributed cluster whose workers see the same files. A figure that fails
is reported and the others are still built; the exit code is 1 if any failed, and 2 (a
VecillusError) if the manifest itself is bad. On SIGINT, SIGTERM or SIGHUP the pool's workers
are stopped (they remove their temporary files), the cache keeps the figures already built,
the summary line says how many were not built, and the exit code is 128 + the signal.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import sys
import time
import uuid
from pathlib import Path
from typing import Any, Callable, TextIO

from vecillus.errors import PATH_QUOTE_LIMIT, VecillusError, check_keys, quote, warnings_kept

CACHE_NAME = ".vecillus-cache.json"
CACHE_FORMAT = 2
SCHEDULER_CONNECT_TIMEOUT = 10.0  # seconds; a lower distributed.comm.timeouts.connect wins
_CAMERA = ("view", "azimuth", "elevation", "perspective", "distance", "up", "drawing_scale", "units",
           "camera_in")
_SETTINGS = ("style", "set", *_CAMERA, "size", "scale", "dpi")
_FIGURE_KEYS = ("name", "mesh", "scene", *_SETTINGS, "outputs")
_TOP_KEYS = ("output_dir", "defaults", "figures")



# ------------------------------------------------------------------ manifest


def _check_settings(fig, src, key):
    """The figure settings of `fig`, checked by the render spec's rules (messages name the
    manifest and the key, `m.yaml: 'figures[0].view': unknown view ...`); values as given."""
    from vecillus.scenefile import flatten_set
    from vecillus.spec import FIELD, Label, check
    label = Label(src, prefix=f"{key}.")
    out = {}
    for k, v in fig.items():
        if v is None:
            continue
        if k in ("mesh", "scene", "style", "name") and (not isinstance(v, str) or not v.strip()):
            raise VecillusError(src, f"'{key}.{k}' must be a non-empty string")
        if k in FIELD and k not in ("mesh", "style"):
            check(k, v, label)
        if k == "set":
            v = flatten_set(v, src, f"{key}.{k}")
        out[k] = v
    return out


def _manifest_top(data, src, base):
    """(the output folder, the checked defaults) of a manifest's top level."""
    check_keys(src, data, _TOP_KEYS)
    out_dir = base
    if data.get("output_dir") is not None:
        if not isinstance(data["output_dir"], str) or not data["output_dir"].strip():
            raise VecillusError(src, "'output_dir' must be the path of a folder")
        out_dir = (base / Path(data["output_dir"]).expanduser()).resolve()
    defaults = data.get("defaults") or {}
    if not isinstance(defaults, dict):
        raise VecillusError(src, "'defaults' must be a mapping of figure settings")
    check_keys(src, defaults, ("mesh", "scene", *_SETTINGS), "defaults")
    return out_dir, _check_settings(defaults, src, "defaults")


def _merged_figure(fig, defaults, src, key, names):
    """A figure's own settings over the defaults; its name is new, it has one mesh or scene."""
    if not isinstance(fig, dict):
        raise VecillusError(src, f"'{key}' must be a mapping with name, mesh or scene, and outputs")
    check_keys(src, fig, _FIGURE_KEYS, key)
    own = _check_settings(fig, src, key)
    name = own.get("name")
    if name is None:
        raise VecillusError(src, f"'{key}.name' is missing")
    if name in names:
        raise VecillusError(src, f"'{key}.name': another figure is already called {quote(name)}")
    names.add(name)
    if "mesh" in own and "scene" in own:
        raise VecillusError(src, f"'{key}' needs exactly one of 'mesh' and 'scene', not both")
    merged = {**defaults, **own}
    if "mesh" in own or "scene" in own:  # a figure's own input replaces the default's
        merged.pop("scene" if "mesh" in own else "mesh", None)
    merged["set"] = {**defaults.get("set", {}), **own.get("set", {})}
    if ("mesh" in merged) == ("scene" in merged):
        raise VecillusError(src, f"'{key}' needs exactly one of 'mesh' and 'scene'")
    return name, merged


def _outputs(outs, src, key, out_dir, name, outputs):
    """A figure's outputs as absolute paths: known formats, none another figure's too."""
    from vecillus import export
    if not isinstance(outs, list) or not outs or not all(isinstance(o, str) and o.strip() for o in outs):
        raise VecillusError(src, f"'{key}.outputs' must be a non-empty list of .svg, .pdf or .png files")
    resolved = []
    for o in outs:
        p = (out_dir / Path(o).expanduser()).resolve()
        if p.suffix.lower() not in export.FORMATS:
            raise VecillusError(src, f"'{key}.outputs': unknown output format {quote(p.suffix)} of {quote(o, PATH_QUOTE_LIMIT)} "
                                "(use .svg, .pdf or .png)")
        if str(p) in outputs:
            raise VecillusError(src, f"'{key}.outputs': {quote(o, PATH_QUOTE_LIMIT)} is also an output of {quote(outputs[str(p)])}")
        outputs[str(p)] = name
        resolved.append(str(p))
    return resolved


def _figure_dict(name, merged, resolved, src, key, base):
    """The plain dict `build_figure` takes: absolute paths, every setting (None: not set)."""
    from vecillus.scenefile import is_scene, resolve_style
    from vecillus.spec import Label, RenderSpec
    kind = "scene" if "scene" in merged else "mesh"
    inp = str((base / Path(merged[kind]).expanduser()).resolve())
    if is_scene(inp):  # `mesh: x.yaml` is a scene too
        kind = "scene"
    else:  # the rules between settings; a scene's own camera takes part in them when rendered
        RenderSpec.of(Label(src, prefix=f"{key}."), **{k: merged.get(k) for k in (*_CAMERA, "size")})
    spec = {"name": name, "mesh": None, "scene": None, kind: inp, "outputs": resolved}
    for k in _SETTINGS:
        spec[k] = merged.get(k)
    if spec["camera_in"] is not None:  # relative to the manifest, like the mesh
        spec["camera_in"] = str((base / Path(spec["camera_in"]).expanduser()).resolve())
    spec["set"] = merged["set"]
    if spec["style"] is not None:
        spec["style"] = resolve_style(spec["style"], base)
    return spec


def load_manifest(path):
    """The figures of a manifest as plain dicts (absolute paths), ready for `build_figure`."""
    from vecillus.yamlfile import read_yaml_mapping
    path = Path(path)
    _, data = read_yaml_mapping(path, "manifest")
    src, base = path, path.resolve().parent
    out_dir, defaults = _manifest_top(data, src, base)
    figs = data.get("figures")
    if not isinstance(figs, list) or not figs:
        raise VecillusError(src, "'figures' must be a non-empty list of figures")
    specs, names, outputs = [], set(), {}
    for i, fig in enumerate(figs):
        key = f"figures[{i}]"
        name, merged = _merged_figure(fig, defaults, src, key, names)
        resolved = _outputs(fig.get("outputs"), src, key, out_dir, name, outputs)
        specs.append(_figure_dict(name, merged, resolved, src, key, base))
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
    from vecillus.style import bundled_names, is_style_path, styles_dir
    if style is None:
        style = "gooch"
    if is_style_path(style):  # the rule load_style follows, so the hash is of what is rendered
        return ["file", _file_digest(Path(style), "style")]
    known = style in bundled_names()
    return ["bundled", style, _file_digest(styles_dir() / f"{style}.yaml", "style") if known else None]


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
        if scene.spec.camera_in is not None:
            inputs["scene_camera"] = _file_digest(scene.spec.camera_in, "camera")
    else:
        inputs["mesh"] = _file_digest(spec["mesh"], "mesh")
    if spec.get("camera_in"):
        inputs["camera"] = _file_digest(spec["camera_in"], "camera")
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


def figure_spec(spec):
    """The RenderSpec of a figure dict (`load_manifest`'s, or the Sphinx directive's), checked;
    messages name its settings as the current front end does (vecillus.errors.front_end)."""
    from vecillus.spec import RenderSpec
    values = {k: spec.get(k) for k in (*_CAMERA, "size", "scale", "dpi")}
    return RenderSpec.of(rules=not spec.get("scene"), mesh=spec.get("scene") or spec["mesh"],
                         style=spec.get("style"), overrides=spec.get("set") or None,
                         outputs=spec.get("outputs"), **values)


def render_figure(spec, allowed=None):
    """Render one figure spec (mesh or scene plus settings) to an Illustration.

    `allowed`: folders every file read must be in (vecillus.confine), or None for any.
    Mesh warnings are in the Illustration's `warnings`; they are not issued again."""
    import vecillus
    from vecillus.scenefile import render_scene
    _confine(spec, allowed)
    rs = figure_spec(spec)
    with warnings_kept():  # (reported with the figure; a context variable, safe in worker threads)
        if spec.get("scene"):
            return render_scene(spec["scene"], rs, allowed=allowed)
        return vecillus.render(rs)


def build_figure(spec, replace_read_only=False):
    """Render one figure and write all its outputs, all or none; never raises (but for
    KeyboardInterrupt and signals). Runs in workers too. `ok` results carry `outputs`, the
    sha256 of each file written, by path."""
    from vecillus import export
    t0 = time.perf_counter()
    result = {"name": spec["name"], "ok": False, "message": "", "warnings": [], "seconds": 0.0}
    hint = "--replace-read-only"
    try:
        for out in spec["outputs"]:  # before rendering: no time spent on a figure that cannot be written
            if Path(out).parent.is_dir():
                export.check_target(out, replace_read_only, hint)
        ill = render_figure(spec)
        scale = spec.get("scale")  # None: 1, or dpi/96 on a print-unit page (Illustration.png_resolution)
        files = [(out, ill.encoded(out, scale)) for out in spec["outputs"]]  # every one, before writing any
        for out in spec["outputs"]:
            Path(out).parent.mkdir(parents=True, exist_ok=True)
        result.update(ok=True, warnings=[str(w) for w in ill.warnings],
                      outputs=export.write_all(files, replace_read_only, hint, digests=True))
    except VecillusError as e:
        result["message"] = str(e)
    except MemoryError:
        result["message"] = "out of memory"
    except OSError as e:  # e.g. an output folder that cannot be made
        result["message"] = f"{getattr(e, 'filename', None) or spec['name']}: {e.strerror or e}"
    except Exception as e:  # a bug: report it as this figure's failure, keep building the others
        result["message"] = f"internal error: {type(e).__name__}: {e}"
    result["seconds"] = time.perf_counter() - t0
    return result


# ------------------------------------------------------------------ backends


def _failed(spec, message):
    return {"name": spec["name"], "ok": False, "message": message, "warnings": [], "seconds": 0.0}


def _run_inline(specs, replace_read_only=False):
    for spec in specs:
        yield spec, build_figure(spec, replace_read_only)


_in_task = False  # in a pool worker: a figure is being built (a signal must clean up first)


def _worker_signal(signum):
    """SIGTERM/SIGHUP in a pool worker: mid-figure, unwind (the writer removes its temporary
    files) and exit; idle, exit at once. Never back to the pool's loop, never a traceback."""
    from vecillus.interrupt import _raise_once
    if _in_task:
        _raise_once(signum)
    else:
        os._exit(128 + signum)


def _worker_init():
    """Pool workers leave Ctrl-C to the parent (which stops them) and exit cleanly on SIGTERM,
    and run one thread each unless VECILLUS_THREADS says otherwise (the pool spreads over the CPUs)."""
    import signal
    from vecillus import interrupt, threads
    if not os.environ.get(threads.ENV, "").strip():
        threads.set_threads(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    interrupt.install(_worker_signal, [s for s in interrupt.SIGNALS if s != signal.SIGINT], respect_ignored=False)


def _pool_task(spec, replace_read_only):
    global _in_task
    try:
        _in_task = True
        return build_figure(spec, replace_read_only)
    except KeyboardInterrupt as e:  # vecillus.interrupt.Interrupted: stopped by the parent
        os._exit(128 + getattr(e, "signum", 2))
    finally:
        _in_task = False


def _stop_workers(pool, grace=5.0):
    """Terminate the pool's worker processes (SIGTERM, then SIGKILL after `grace` s) and wait.

    SIGTERM lets a worker remove its temporary files first (`_worker_signal`). The executor
    has no public way to reach its processes before Python 3.14, hence `_processes`."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        try:
            p.terminate()
        except (OSError, ValueError, AttributeError):
            pass
    deadline = time.monotonic() + grace
    for p in procs:
        try:
            p.join(max(0.0, deadline - time.monotonic()))
            if p.is_alive():
                p.kill()
                p.join(1.0)
        except (OSError, ValueError, AttributeError, AssertionError):
            pass


def _run_pool(specs, jobs, replace_read_only=False):
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool
    pool = ProcessPoolExecutor(max_workers=jobs, initializer=_worker_init)
    finished = False
    try:
        futures = {pool.submit(_pool_task, spec, replace_read_only): spec for spec in specs}
        for fut in as_completed(futures):
            spec = futures[fut]
            try:
                res = fut.result()
            except BrokenProcessPool:
                res = _failed(spec, "the worker process died (out of memory?)")
            except Exception as e:
                res = _failed(spec, f"worker failed: {type(e).__name__}: {e}")
            yield spec, res
        finished = True
    finally:
        if not finished:  # interrupted, or the caller stopped early: no worker may go on writing
            _stop_workers(pool)
        pool.shutdown(wait=True, cancel_futures=True)


def _one_line(text):
    return " ".join(part.strip() for part in str(text).splitlines() if part.strip())


def _first_line(e):
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__


def _scheduler_address(address):
    """(host, port) of a tcp:// or tls:// scheduler address; anything else is refused at once."""
    where = f"--scheduler {address}"
    usage = "not a scheduler address like tcp://HOST:PORT"
    scheme, sep, rest = address.partition("://")
    if not sep:
        raise VecillusError(where, f"{usage} (no scheme)")
    if scheme not in ("tcp", "tls"):
        raise VecillusError(where, f"{usage}: the scheme '{scheme}://' is not supported (use tcp:// or tls://)")
    host, colon, port = rest.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not colon or not host or "/" in rest:
        raise VecillusError(where, f"{usage} (no host and port)")
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise VecillusError(where, f"{usage}: the port must be a number from 1 to 65535, got '{port}'")
    return host, int(port)


def _connect_timeout():
    try:
        import dask.config
        from dask.utils import parse_timedelta
        configured = parse_timedelta(dask.config.get("distributed.comm.timeouts.connect"), "s")
        return min(float(configured), SCHEDULER_CONNECT_TIMEOUT)
    except Exception:
        return SCHEDULER_CONNECT_TIMEOUT


def _run_dask(specs, address, replace_read_only=False):
    """Build on a dask.distributed scheduler: (spec, result) pairs as the figures finish.
    Phases: connect (a refused port fails at once), submit every figure, collect; dask's own
    logging of a lost connection is silenced meanwhile (the report says it once)."""
    host, port = _scheduler_address(address)
    try:  # imported first: its loggers (distributed.client, ...) exist when they are silenced
        import distributed  # noqa: F401
    except ImportError:
        raise VecillusError(f"--scheduler {address}", "needs dask.distributed: pip install 'vecillus[dask]'") from None
    with _quiet_dask_logs():
        client = _dask_client(address, host, port)
        try:
            yield from _dask_results(client, specs, replace_read_only)
        finally:
            try:
                client.close(timeout=_connect_timeout())
            except Exception:
                pass


def _dask_client(address, host, port):
    """A dask Client on `address` (at host:port), or a VecillusError naming --scheduler."""
    import socket
    where = f"--scheduler {address}"
    from distributed import Client
    timeout = _connect_timeout()
    try:  # fail at once on a refused port rather than after dask's retries
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as e:
        raise VecillusError(where, f"cannot connect to the dask scheduler: {e.strerror or e}") from None
    try:
        return Client(address, set_as_default=False, timeout=timeout)
    except Exception as e:  # OSError, TimeoutError, ValueError for a malformed address, ...
        raise VecillusError(where, f"cannot connect to the dask scheduler: {_first_line(e)}") from None


def _dask_results(client, specs, replace_read_only):
    """Submit every figure and yield (spec, result) as each finishes; a figure whose task
    fails, or that is not back when the scheduler is lost, fails with a one-line message.
    Figures still running when the caller stops listening are cancelled."""
    from distributed import as_completed
    token = uuid.uuid4().hex[:8]
    done, futures, finished = set(), {}, False
    try:
        futures = {client.submit(build_figure, spec, replace_read_only,
                                 key=f"vecillus-{spec['name']}-{token}", pure=False): spec for spec in specs}
        try:
            for fut in as_completed(list(futures), loop=client.loop):
                spec = futures[fut]
                try:
                    res = fut.result()
                except Exception as e:  # the worker died, the task could not run, the scheduler went away
                    message = "lost the dask scheduler" if "connection-lost" in str(e) else \
                        f"dask task failed: {type(e).__name__}: {_first_line(e)}"
                    res = _failed(spec, message)
                done.add(spec["name"])
                yield spec, res
        except Exception as e:  # lost the scheduler: the figures not back yet fail
            for spec in specs:
                if spec["name"] not in done:
                    yield spec, _failed(spec, f"lost the dask scheduler: {_first_line(e)}")
        finished = True
    finally:
        if not finished and futures:
            try:
                client.cancel(list(futures), force=True)
            except Exception:
                pass


@contextlib.contextmanager
def _quiet_dask_logs():
    """Silence dask's, tornado's and asyncio's loggers for the build, restoring their levels."""
    import logging
    names = [n for n in list(logging.Logger.manager.loggerDict)
             if n.split(".")[0] in ("distributed", "dask", "tornado", "asyncio")]
    quiet = [logging.getLogger(n) for n in {"distributed", "tornado", "asyncio", *names}]
    levels = [lg.level for lg in quiet]
    for lg in quiet:
        lg.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for lg, level in zip(quiet, levels):
            lg.setLevel(level)


# ------------------------------------------------------------------ cache and report


def _valid_entry(entry):
    return (isinstance(entry, dict) and isinstance(entry.get("key"), str)
            and isinstance(entry.get("outputs"), dict)
            and all(isinstance(k, str) and isinstance(v, str) for k, v in entry["outputs"].items()))


def _read_cache_file(path):
    """The cache file's data if it is a readable cache of this format, else {}."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError, MemoryError):
        return {}
    if not isinstance(data, dict) or data.get("format") != CACHE_FORMAT or not isinstance(data.get("manifests"), dict):
        return {}
    return data


def _load_cache(path, manifest_name):
    """{figure name: entry} of one manifest; an entry that is not the expected mapping is dropped.

    Missing, unreadable or malformed: nothing is cached and everything is rebuilt."""
    figures = _read_cache_file(path).get("manifests", {}).get(manifest_name)
    if not isinstance(figures, dict):
        return {}
    return {name: e for name, e in figures.items() if isinstance(name, str) and _valid_entry(e)}


def _save_cache(path, manifest_name, figures):
    """Write this manifest's entries, keeping other manifests' (re-read just before)."""
    from vecillus.export import write_atomic
    data = _read_cache_file(path) or {"format": CACHE_FORMAT, "manifests": {}}
    data["manifests"][manifest_name] = figures
    text = json.dumps(data, indent=1, sort_keys=True) + "\n"
    write_atomic(path, text.encode())


def _file_sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _up_to_date(entry, key, outputs, base):
    """The cache entry is for this key and these outputs, and each output is still what was written."""
    if not entry or entry.get("key") != key:
        return False
    recorded = entry["outputs"]
    if set(recorded) != {_rel(o, base) for o in outputs}:
        return False
    for o in outputs:
        try:
            if not Path(o).is_file() or _file_sha256(o) != recorded[_rel(o, base)]:
                return False
        except OSError:
            return False
    return True


def _rel(path, base):
    """An output's path as the cache keeps it: relative to the manifest's folder (a moved tree
    keeps its cache)."""
    return Path(os.path.relpath(path, base)).as_posix()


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
            self._line(f"FAILED {name}: {_one_line(message)}")
        elif not self.tty:
            self._line(f"built {name}" if status == "built" else f"skipped {name} (up to date)")
        self._bar(name)

    def summary(self, interrupted=None):
        if self.tty:
            self._clear()
        c = self.counts
        text = f"{c['built']} built, {c['skipped']} skipped, {c['failed']} failed"
        if interrupted:
            text += f", {self.total - self.done} not built (interrupted by {interrupted})"
        print(text, file=self.stream, flush=True)


def build(manifest: str | os.PathLike[str], jobs: int | None = None, scheduler: str | None = None,
          force: bool = False, stream: TextIO | None = None, warn: Callable[[str], None] | None = None,
          replace_read_only: bool = False) -> dict[str, int]:
    """Build a manifest's figures; returns {"built": n, "skipped": n, "failed": n}.

    `force` rebuilds every figure; `replace_read_only` lets outputs without write permission
    be replaced (they are refused otherwise). A KeyboardInterrupt (or a signal turned into
    `vecillus.interrupt.Interrupted`) stops the workers, saves the cache, prints the summary
    line and is raised again. Phases: check the arguments and load the manifest and cache;
    plan (which figures are up to date); run the backend; record each result as it comes."""
    from vecillus.interrupt import signal_name
    if jobs is not None and jobs < 1:
        raise VecillusError(f"-j {jobs}", "the number of jobs must be at least 1")
    if scheduler is not None:
        _scheduler_address(scheduler)  # a bad address is refused before anything is reported
    manifest = Path(manifest)
    specs = load_manifest(manifest)
    base = manifest.resolve().parent
    cache = _Cache(base / CACHE_NAME, manifest.resolve().name, warn)
    report = _Report(len(specs), stream)
    interrupted = None
    results: Any = iter(())
    try:
        todo, keys = _plan(specs, cache.figures, force, base, report)
        report.building(len(todo))
        results = _backend(todo, jobs or os.cpu_count() or 1, scheduler, replace_read_only)
        for spec, res in results:
            _record(spec, res, keys, base, cache, report, warn)
    except KeyboardInterrupt as e:
        interrupted = e
    finally:
        if hasattr(results, "close"):
            results.close()  # a backend's clean-up (stopping its workers) runs on any way out
    cache.save()
    report.summary(signal_name(getattr(interrupted, "signum", 2)) if interrupted else None)
    if interrupted is not None:
        raise interrupted
    return dict(report.counts)


class _Cache:
    """The build cache of one manifest: {figure name: entry}, saved after every figure so an
    interrupted build keeps its work; a cache that cannot be saved is warned about once, and
    the build goes on (the next one rebuilds what it could not record)."""

    def __init__(self, path: Path, manifest_name: str, warn: Callable[[str], None] | None) -> None:
        self.path, self.manifest_name, self.warn = path, manifest_name, warn
        self.figures: dict[str, Any] = _load_cache(path, manifest_name)
        self.warned = False

    def save(self) -> None:
        try:
            _save_cache(self.path, self.manifest_name, self.figures)
        except VecillusError as e:
            if not self.warned:
                self.warned = True
                if self.warn:
                    self.warn(f"{e} (the build cache is not saved)")


def _plan(specs: list[dict[str, Any]], cache: dict[str, Any], force: bool, base: Path,
          report: _Report) -> tuple[list[dict[str, Any]], dict[str, str]]:
    """The figures to build (not up to date, or all with `force`) and every figure's key; a
    figure whose key cannot be made (an unreadable input) fails here, and skipped ones are
    reported."""
    todo, keys = [], {}
    for spec in specs:
        try:
            keys[spec["name"]] = key = figure_key(spec)
        except VecillusError as e:
            cache.pop(spec["name"], None)
            report("failed", spec["name"], str(e))
            continue
        if not force and _up_to_date(cache.get(spec["name"]), key, spec["outputs"], base):
            report("skipped", spec["name"])
        else:
            todo.append(spec)
    return todo, keys


def _backend(todo: list[dict[str, Any]], jobs: int, scheduler: str | None, replace_read_only: bool) -> Any:
    """The (spec, result) pairs of building `todo`, as they finish: on a Dask scheduler, in
    this process (one job or one figure), or in a pool of worker processes."""
    if scheduler:
        return _run_dask(todo, scheduler, replace_read_only)
    if min(jobs, len(todo)) <= 1:
        return _run_inline(todo, replace_read_only)
    return _run_pool(todo, min(jobs, len(todo)), replace_read_only)


def _record(spec: dict[str, Any], res: dict[str, Any], keys: dict[str, str], base: Path, cache: _Cache,
            report: _Report, warn: Callable[[str], None] | None) -> None:
    """One finished figure: its warnings passed on, its cache entry written (or dropped if it
    failed), the report told, and the cache saved."""
    name = spec["name"]
    for w in res.get("warnings", ()):
        if warn:
            warn(f"{name}: {w}")
    if res["ok"]:
        cache.figures[name] = {"key": keys[name], "outputs": {_rel(p, base): d for p, d in res["outputs"].items()}}
        report("built", name)
    else:
        cache.figures.pop(name, None)
        report("failed", name, res["message"])
    cache.save()


# ------------------------------------------------------------------ CLI


def run(args):
    """`vecillus build`: exit 0 if every figure is built or up to date, 1 if any failed."""
    def warn(text):
        if not args.quiet:
            print(f"vecillus: warning: {text}", file=sys.stderr)
    counts = build(args.manifest, jobs=args.jobs, scheduler=args.scheduler, force=args.force, warn=warn,
                   replace_read_only=getattr(args, "replace_read_only", False))
    return 1 if counts["failed"] else 0
