"""Reading YAML files (styles, scenes, manifests) with one clear error naming the file."""

from pathlib import Path

import yaml

from vecillus.errors import VecillusError


def read_yaml_mapping(path, what, empty_ok=False):
    """(text, mapping) of a YAML file that must hold a mapping; errors name the file.
    With empty_ok, an empty file is an empty mapping."""
    path = Path(path)
    if not path.exists():
        raise VecillusError(path, f"{what} file not found")
    if path.is_dir():
        raise VecillusError(path, f"is a directory, not a {what} file")
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise VecillusError(path, f"cannot read {what}: {e.strerror or e}") from None
    except UnicodeDecodeError:
        raise VecillusError(path, f"{what} is not UTF-8 text") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise VecillusError(path, f"invalid YAML{where}: {getattr(e, 'problem', None) or e}") from None
    if data is None and empty_ok:
        return text, {}
    if not isinstance(data, dict):
        raise VecillusError(path, f"a {what} must be a YAML mapping")
    return text, data
