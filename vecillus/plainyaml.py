"""The bundled styles' YAML, read without PyYAML: a render with a bundled style need not import it.

PyYAML's import and its first document cost a tenth of a one-triangle render's start-up, and
the bundled styles use a small, regular part of YAML: top-level keys, each a plain scalar or a
mapping, one level deep, of plain scalars; comments and blank lines. `plain_mapping` reads
exactly that part and returns None for anything else (quotes, anchors, block scalars, deeper
nesting, tabs, a key given twice, a scalar YAML would read other than as written here), so the
caller falls back to `vecillus.yamlfile`, the one full reader. What it returns is what
`yamlfile` returns for the same text (the tests hold every bundled style and a range of
near-misses to that). The scalars it takes:

- `true`, `false`: booleans (YAML 1.1's other spellings, `yes`, `On` and so on, are left to
  PyYAML);
- `12`, `-3`: integers (of at most 15 digits); `0.4`, `-1.5e3`, `2e-3`: floats (as
  `yamlfile` reads them, YAML 1.2's rule);
- `[0.5, 1, 0.5]`: a flow list of such numbers;
- a line of ASCII letters, digits, spaces and `_.,;()=/+*&%$!?@<>|^~'-` that starts with a
  letter (no `:`, `#`, double quote, bracket or brace) and has no two spaces in a row: a
  string, trailing spaces dropped (`Gooch tone shading with Figure 8's parameters`).
"""

from __future__ import annotations

import re
from typing import Any

MOST_CHARS = 4096  # in a scalar (64 times as many in a document): far inside yamlfile's limits
_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_INT = re.compile(r"-?(?:0|[1-9][0-9]{0,14})\Z")  # (at most 15 digits: well inside a float)
_FLOAT = re.compile(r"-?[0-9]+(?:\.[0-9]+(?:[eE][-+]?[0-9]+)?|[eE][-+]?[0-9]+)\Z")
_TEXT = re.compile(r"[A-Za-z][A-Za-z0-9 _.,;()=/+*&%$!?@<>|^~'-]*\Z")
# plain words PyYAML reads as something other than a string (YAML 1.1 booleans and null)
_WORDS = frozenset("yes no on off true false null".split())


def _number(text: str) -> int | float | None:
    if _INT.match(text):
        return int(text)
    if _FLOAT.match(text):
        return float(text)
    return None


def plain_scalar(text: str) -> Any:
    """The value of one scalar (a `--set` value, say) as yamlfile reads it, or None where
    this module does not say (no scalar it takes is null)."""
    if len(text) > MOST_CHARS:
        return None
    if text in ("true", "false"):
        return text == "true"
    n = _number(text)
    if n is not None:
        return n
    if text.startswith("[") and text.endswith("]"):
        items = [_number(s.strip()) for s in text[1:-1].split(",")]
        return items if items and all(x is not None for x in items) else None
    if _TEXT.match(text) and text.lower() not in _WORDS and "  " not in text:
        return text
    return None


def _entry(line: str) -> tuple[str, str] | None:
    """(key, value text) of a `key: value` line (comment dropped), or None."""
    key, colon, rest = line.partition(":")
    if not colon or not _KEY.match(key) or key.lower() in _WORDS or (rest and not rest.startswith(" ")):
        return None
    value = rest.split(" #", 1)[0].strip()
    return key, value


def plain_mapping(text: str) -> dict[str, Any] | None:
    """The mapping a bundled style's `text` holds, or None where it is written in more YAML
    than this module reads (module docstring)."""
    if len(text) > 64 * MOST_CHARS:
        return None
    out: dict[str, Any] = {}
    section: dict[str, Any] | None = None  # the mapping being filled, under a `key:` line
    indent = None
    for line in text.split("\n"):
        body = line.rstrip(" ")
        if "\t" in body or "\r" in body:
            return None
        stripped = body.lstrip(" ")
        if not stripped or stripped.startswith("#"):
            continue
        depth = len(body) - len(stripped)
        got = _entry(stripped)
        if got is None:
            return None
        key, value = got
        if depth == 0:
            if section is not None and not section:
                return None  # a `key:` with nothing under it (null)
            if key in out:
                return None
            if value:
                section = None
                out[key] = plain_scalar(value)
                if out[key] is None:
                    return None
            else:
                section, indent = {}, None
                out[key] = section
            continue
        if section is None or (indent is not None and depth != indent) or not value or key in section:
            return None
        indent = depth
        section[key] = plain_scalar(value)
        if section[key] is None:
            return None
    if not out or (section is not None and not section):
        return None  # (an empty document is null, which the caller reads as it will)
    return out
