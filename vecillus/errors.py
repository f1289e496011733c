"""Errors a user can act on.

Every failure caused by input (a file, a style, a camera) is a `VecillusError` whose text
names the offending file or setting; the CLI prints it as one line and exits with code 2.
It is a `ValueError`, so callers that catch ValueError around a render (bad values were
plain ValueErrors before) keep working.
"""

from __future__ import annotations

import contextlib
import contextvars
import reprlib
from typing import Iterable, Iterator, Sequence

from vecillus.names import printable


class VecillusError(ValueError):
    """Bad input: the message names the file or key and the problem."""

    def __init__(self, source: object, problem: object) -> None:
        """The error `source: problem`, both made printable (a file name may hold bytes
        that are not UTF-8, or control characters)."""
        self.source = printable(source)  # a file name may hold bytes that are not UTF-8
        self.problem = printable(problem)
        super().__init__(f"{self.source}: {self.problem}")

    def __reduce__(self) -> tuple[type[VecillusError], tuple[str, str]]:
        """Pickle with both fields (process pools, dask)."""
        return type(self), (self.source, self.problem)


class VecillusWarning(UserWarning):
    """A problem with the input that still gives a drawing (a mesh's flaws, a camera inside a
    part); `vecillus.render` issues each one and keeps it in `Illustration.warnings`."""


class _ShortRepr(reprlib.Repr):
    """reprlib with tighter limits; its cost is bounded by them, not by the value's size."""

    def __init__(self, limit: int) -> None:
        """Limits for a repr of at most about `limit` characters."""
        super().__init__()
        self.maxlevel = 3
        self.maxlist = self.maxtuple = self.maxset = self.maxfrozenset = self.maxdeque = 6
        self.maxarray = 6
        self.maxdict = 4
        self.maxstring = max(limit - 10, 10)
        self.maxlong = 40
        self.maxother = 70

    def repr_int(self, x: int, level: int) -> str:
        """An int's repr, or a note of its size for a huge one (repr() of a huge int is slow,
        or refused past 4300 digits)."""
        if x.bit_length() > 200:  # repr() of a huge int is slow, or refused past 4300 digits
            return f"<an integer of {x.bit_length()} bits>"
        return super().repr_int(x, level)

    def repr_instance(self, x: object, level: int) -> str:
        """An object's repr, or `<TypeName>` where its __repr__ fails."""
        try:
            return super().repr_instance(x, level)
        except Exception:
            return f"<{type(x).__name__}>"


QUOTE_LIMIT = 80  # characters of a value quoted in a message
PATH_QUOTE_LIMIT = 240  # ... of a file name, which the user needs whole more often


def quote(value: object, limit: int = QUOTE_LIMIT) -> str:
    """`repr(value)` shortened to at most `limit` characters, for messages that quote user input.

    A value read from YAML may be a small document whose aliases expand to millions of items; the
    full repr would take that memory and print it all. This one looks at a bounded part of it
    (a few items per level, a few levels), and a long string keeps its two ends."""
    text = _ShortRepr(limit).repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def check_keys(source: object, mapping: Iterable[object], allowed: Sequence[str], key: str = "",
               beside: str = "") -> None:
    """Refuse a key of `mapping` that is not in `allowed`, in one message naming it and the
    allowed ones as they are written under `key` (`camera.view`; top level: `view`), e.g.
    `unknown key 'camera.veiw' (allowed: camera.view, camera.azimuth, ...)`; `beside` is said
    after the key (" beside 'explode.auto'")."""
    for k in mapping:
        if k not in allowed:
            shown = ", ".join(f"{key}.{a}" if key else a for a in allowed)
            raise VecillusError(source, f"unknown key {quote(f'{key}.{k}' if key else k)}{beside} (allowed: {shown})")


# How a message names an option depends on who gave it: `--view` on the command line, `view=`
# in Python, `:view:` in a Sphinx directive. The front end in charge says so for the calls it
# makes (a context variable: threads and tasks keep their own); the library's default is Python.
_FRONT_END = contextvars.ContextVar("vecillus_front_end", default="python")
_OPTION_FORMS = {"cli": "--{key}", "sphinx": ":{key}:", "python": "{key}"}


@contextlib.contextmanager
def front_end(name: str) -> Iterator[None]:
    """Name options in messages as front end `name` does (cli, sphinx or python) inside."""
    token = _FRONT_END.set(name)
    try:
        yield
    finally:
        _FRONT_END.reset(token)


_ISSUE_WARNINGS = contextvars.ContextVar("vecillus_issue_warnings", default=True)


@contextlib.contextmanager
def warnings_kept() -> Iterator[None]:
    """Inside, a render keeps its mesh warnings in `Illustration.warnings` without issuing
    them as VecillusWarning: for a front end that reports them its own way (the CLI's
    `vecillus: warning:` lines, a build's report). A context variable, so that threads and
    tasks (a build's workers) keep their own, where warnings.catch_warnings would swap the
    whole process's filters."""
    token = _ISSUE_WARNINGS.set(False)
    try:
        yield
    finally:
        _ISSUE_WARNINGS.reset(token)


def issuing_warnings() -> bool:
    """Whether a render issues its mesh warnings (not inside warnings_kept)."""
    return _ISSUE_WARNINGS.get()


def option_name(key: str) -> str:
    """`key` as the current front end spells the option: --view, :view: or view (a key
    with an underscore is --drawing-scale on the command line)."""
    end = _FRONT_END.get()
    return _OPTION_FORMS[end].format(key=key.replace("_", "-") if end == "cli" else key)


def override_source(dotted: str) -> str:
    """The source of a message about a style override: `--set shading.b` on the command line,
    `:set: shading.b` in Sphinx, `overrides shading.b` in Python."""
    name = "overrides" if _FRONT_END.get() == "python" else option_name("set")
    return f"{name} {dotted}"


def option_source(key: str, value: object, text: str | None = None) -> str:
    """The source of a message about an option's value: `--view iso` (`text`, the value as the
    user typed it, shortened by the caller), `:view: iso`, or in Python `view='iso'`."""
    if _FRONT_END.get() == "python":
        return f"{key}={quote(value, 40)}"
    return f"{option_name(key)} {value if text is None else text}"
