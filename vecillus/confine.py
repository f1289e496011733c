"""Confinement: refuse to read a file outside a set of allowed folders.

The CLI and the Python API read whatever path they are given (their caller is trusted).
Documentation sources are not: a `.. vecillus::` directive in a contributed page could name
`../../secret.stl`, a style outside the tree, or a scene whose parts point anywhere. So the
readers that take paths from such sources (`scenefile.load_scene_file`, `resolve_style`,
`render_scene`, `build.figure_key`/`render_figure`) accept `allowed`: None (the default)
reads anything, otherwise a list of folders, and every path is checked with `check_path`
before it is opened, after resolving symlinks (a link inside a folder that points outside
it is outside). A path outside raises `PathNotAllowed`, before anything about the file
(even whether it exists) is looked at.

Files a mesh itself refers to (an OBJ's material library, a glTF's buffers) are confined to
the mesh's own folder by trimesh's file resolver, so they stay inside an allowed folder too.
"""

from __future__ import annotations

import os
from typing import Iterable, Sequence

from vecillus.errors import VecillusError


class PathNotAllowed(VecillusError):
    """A path outside the allowed folders (a VecillusError: reported like any bad input)."""


def _real(path: str | os.PathLike[str]) -> str:
    """`path` with '~' expanded and every symlink it can follow resolved, absolute."""
    # os.path.realpath, not Path.resolve: it follows every symlink it can and, unlike
    # Path.resolve in Python 3.11, does not raise on a symlink loop (the reader reports that)
    return os.path.realpath(os.path.expanduser(os.fspath(path)))


def is_allowed(path: str | os.PathLike[str], allowed: Iterable[str | os.PathLike[str]] | None) -> bool:
    """Is `path`, symlinks resolved, inside one of the `allowed` folders (or is allowed None)?"""
    if allowed is None:
        return True
    real = _real(path)
    for folder in allowed:
        top = _real(folder)
        if real == top or real.startswith(top.rstrip(os.sep) + os.sep):
            return True
    return False


def check_path(path: str | os.PathLike[str], allowed: Sequence[str | os.PathLike[str]] | None,
               source: str | os.PathLike[str] | None = None, key: str | None = None) -> None:
    """Raise PathNotAllowed unless `path` is inside an allowed folder (see is_allowed).

    The error names `source` and `key` when given (a scene file and its 'parts[0].mesh'),
    else the path itself; it lists the allowed folders, and where the path leads when a
    symlink takes it elsewhere.
    """
    if is_allowed(path, allowed):
        return
    shown = os.fspath(path)
    real = _real(path)
    where = f" (it leads to {real})" if real != os.path.abspath(os.path.expanduser(shown)) else ""
    folders = ", ".join(_real(f) for f in allowed or ()) or "none"
    problem = f"is outside the allowed folders ({folders}){where}"
    if source is None:
        raise PathNotAllowed(shown, problem)
    raise PathNotAllowed(source, f"'{key}': {shown!r} {problem}")


__all__ = ["PathNotAllowed", "check_path", "is_allowed"]
