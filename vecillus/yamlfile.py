"""Reading YAML (style, scene and manifest files, `--set` values) with one loader and one set of limits.

Every YAML the library reads goes through `Loader` (but for the bundled styles: written in a
small, plain part of YAML, they are read by `vecillus.plainyaml`, which gives the same values
without importing PyYAML), a `yaml.SafeLoader` that

- refuses documents nested deeper than `MAX_DEPTH` levels, and documents whose aliases would
  expand them past `MAX_NODES` nodes or `MAX_DEPTH` levels (an "alias bomb", or an alias that
  refers to the node holding it). The expanded size is counted on the composed node graph, where
  an alias is a second reference to the same node, so nothing is expanded in memory to count it;
  the values the constructor builds share those nodes the same way;
- refuses a key given twice in one mapping (PyYAML would silently keep the last one);
- reads `1e6`, `1.0e20`, `-2E-3` and `.5` as floats (YAML 1.2), where PyYAML's YAML 1.1 rules
  read them as strings; integers stay integers;
- refuses integers too large for a float (every number a setting takes is a float).

Files larger than `MAX_BYTES` are refused before they are parsed: PyYAML parses a few hundred
kilobytes a second, and no style, scene or manifest comes near that size.
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path
from typing import Any

import yaml
from yaml.nodes import MappingNode, ScalarNode, SequenceNode

from vecillus.errors import VecillusError, quote

MAX_BYTES = 2 * 1024 * 1024  # a style, scene or manifest file (or a --set value)
MAX_DEPTH = 64  # levels of nested lists and mappings, aliases expanded
MAX_NODES = 1_000_000  # scalars, lists and mappings, aliases expanded


class LimitError(yaml.MarkedYAMLError):
    """A YAML document is syntactically valid but refused (a limit, a duplicate key)."""


# YAML 1.2 floats, and YAML 1.1's sexagesimal ones: an exponent needs no dot and no sign.
_FLOAT = re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+
    |[-+]?\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+\.[0-9_]*
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""", re.X)
_FLOAT_TAG = "tag:yaml.org,2002:float"
_MERGE_TAG = "tag:yaml.org,2002:merge"


class Loader(yaml.SafeLoader):
    """The one YAML loader of the library: safe tags only, bounded, strict about keys."""

    # the float rule replaced by _FLOAT (the int rule is tried first and is unchanged)
    yaml_implicit_resolvers = {
        ch: [(tag, rx) for tag, rx in rules if tag != _FLOAT_TAG]
        for ch, rules in yaml.SafeLoader.yaml_implicit_resolvers.items()}

    def __init__(self, stream: str | bytes) -> None:
        """A loader of `stream` that counts how deep it is in nested nodes."""
        super().__init__(stream)
        self._depth = 0

    # -- limits, on the composed node graph
    def compose_node(self, parent: Any, index: Any) -> Any:
        """Compose a node, refusing nesting deeper than MAX_DEPTH as written."""
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise LimitError(None, None, f"nested more than {MAX_DEPTH} levels deep (the limit)",
                                 self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def compose_document(self) -> Any:
        """Compose the document, then refuse it if its aliases expand past the limits."""
        node = super().compose_document()
        _check_expanded(node)
        return node

    def compose_mapping_node(self, anchor: Any) -> Any:
        """Refuse a key given twice, checked here on the mapping as written: the constructor
        later copies merged (`<<`) entries into it, and those may be overridden."""
        node = super().compose_mapping_node(anchor)
        seen: dict[Any, int] = {}  # key -> line of its first appearance
        for key_node, _ in node.value:
            if not isinstance(key_node, ScalarNode) or key_node.tag == _MERGE_TAG:
                continue  # a list or mapping as a key is refused as unhashable anyway
            key = self.construct_object(key_node)
            if key in seen:
                raise LimitError(None, None, f"duplicate key {quote(key)} (first at line {seen[key]})",
                                 key_node.start_mark)
            seen[key] = key_node.start_mark.line + 1
        return node

    # -- integers
    def construct_yaml_int(self, node: Any) -> Any:
        """An int, refused where it has more digits than Python converts or is larger
        than any float (no option takes one that large)."""
        try:
            value = super().construct_yaml_int(node)
        except ValueError:  # more digits than Python converts (sys.get_int_max_str_digits)
            value = None
        if value is None or abs(value) > sys.float_info.max:
            raise LimitError(None, None, f"integer {quote(node.value)} is too large", node.start_mark)
        return value


Loader.add_implicit_resolver(_FLOAT_TAG, _FLOAT, list("-+0123456789."))
Loader.add_constructor("tag:yaml.org,2002:int", Loader.construct_yaml_int)


def _check_expanded(root: Any) -> None:
    """Refuse `root` if expanding its aliases passes MAX_NODES or MAX_DEPTH, or never ends.

    Each node's expanded size and height are computed once (an alias is the same node object
    again), so the cost is the size of the document, not of its expansion."""
    if root is None:
        return
    known: dict[int, tuple[int, int]] = {}  # id(node) -> (expanded node count, expanded height)
    on_path = set()

    def deep(node: Any) -> LimitError:
        """The error for `node` nested past MAX_DEPTH."""
        return LimitError(None, None, f"aliases nest it more than {MAX_DEPTH} levels deep (the limit)",
                          node.start_mark)

    def visit(node: Any, depth: int) -> tuple[int, int]:
        """(expanded node count, expanded height) of `node`, met at `depth`; raises
        LimitError past the limits or on an alias that holds itself."""
        key = id(node)
        if key in known:
            size, height = known[key]
            if depth - 1 + height > MAX_DEPTH:
                raise deep(node)
            return size, height
        if key in on_path:
            raise LimitError(None, None, "an alias refers to the list or mapping that holds it",
                             node.start_mark)
        if depth > MAX_DEPTH:
            raise deep(node)
        if isinstance(node, SequenceNode):
            children = node.value
        elif isinstance(node, MappingNode):
            children = [n for pair in node.value for n in pair]
        else:
            children = ()
        on_path.add(key)
        size, height = 1, 0
        for child in children:
            s, h = visit(child, depth + 1)
            size, height = size + s, max(height, h)
            if size > MAX_NODES:
                raise LimitError(None, None, f"aliases expand it to more than {MAX_NODES:,} values "
                                 "(the limit)", node.start_mark)
        on_path.discard(key)
        known[key] = size, height + 1
        return known[key]

    visit(root, 1)


def _load(text: str) -> Any:
    """The document in `text`, through `Loader`; raises yaml.YAMLError."""
    loader = Loader(text)
    try:
        return loader.get_single_data()
    except RecursionError:  # a safety net: the limits above keep every path well inside it
        raise LimitError(None, None, "nested too deeply", None) from None
    except yaml.YAMLError:
        raise
    except (ValueError, TypeError, OverflowError, ArithmeticError, AttributeError, LookupError) as e:
        # PyYAML's constructors let plain errors out for explicit tags (`!!float x`, `!!timestamp x`,
        # `!!binary ...`): the same class of fault as a syntax error, so reported as one
        if isinstance(e, VecillusError):
            raise
        raise yaml.constructor.ConstructorError(None, None, f"cannot read a tagged value: {quote(str(e))}",
                                                None) from None
    finally:
        loader.dispose()


def _where(e: yaml.MarkedYAMLError) -> str:
    """' at line N' for a YAML error that has a position, else ''."""
    mark = getattr(e, "problem_mark", None)
    return f" at line {mark.line + 1}" if mark is not None else ""


def parse_value(text: str, source: str) -> Any:
    """A `--set` value: `text` read as YAML, or `text` itself if it is not valid YAML.

    Limits and duplicate keys raise VecillusError naming `source`, as in a file."""
    if len(text.encode("utf-8", "surrogatepass")) > MAX_BYTES:
        raise VecillusError(source, f"the value is longer than {MAX_BYTES:,} bytes (the limit)")
    try:
        return _load(text)
    except LimitError as e:
        where = _where(e) if "\n" in text.strip() else ""
        raise VecillusError(source, f"YAML value refused{where}: {e.problem}") from None
    except yaml.YAMLError:
        return text


def read_yaml_mapping(path: str | os.PathLike[str], what: str,
                      empty_ok: bool = False) -> tuple[str, dict[Any, Any]]:
    """(text, mapping) of a YAML file that must hold a mapping; errors name the file.
    With empty_ok, an empty file is an empty mapping."""
    path = Path(path)
    if not path.exists():
        raise VecillusError(path, f"{what} file not found")
    if path.is_dir():
        raise VecillusError(path, f"is a directory, not a {what} file")
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_BYTES + 1)  # bounded, even for a device or a pipe
    except OSError as e:
        raise VecillusError(path, f"cannot read {what}: {e.strerror or e}") from None
    if len(raw) > MAX_BYTES:
        raise VecillusError(path, f"{what} file is larger than {MAX_BYTES:,} bytes (the limit)")
    try:  # newlines as Path.read_text gives them
        text = raw.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")
    except UnicodeDecodeError:
        raise VecillusError(path, f"{what} is not UTF-8 text") from None
    try:
        data = _load(text)
    except yaml.YAMLError as e:
        raise VecillusError(path, f"invalid YAML{_where(e)}: {getattr(e, 'problem', None) or e}") from None
    if data is None and empty_ok:
        return text, {}
    if not isinstance(data, dict):
        raise VecillusError(path, f"a {what} must be a YAML mapping")
    return text, data
