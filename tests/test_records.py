"""vecillus.records.frozen makes what dataclass(frozen=True) makes (start-up, issue 9): the
same repr, equality, hash, refusals, replace, asdict and pickling, checked side by side on one
class declared both ways; and every dataclass of the package is made by it."""

import ast
import copy
import dataclasses
import pickle
from dataclasses import field
from pathlib import Path
from typing import ClassVar

import pytest

from vecillus.records import frozen

ROOT = Path(__file__).resolve().parents[1]


def _declare(deco):
    class Rec:
        """A record with every kind of field the package uses."""
        a: int
        b: float = 1.0
        c: list = field(default_factory=list, compare=False)
        d: dict = field(default_factory=dict, init=False, repr=False, compare=False)
        e: str = field(default="x", hash=False)
        k: ClassVar[int] = 3
    Rec.__qualname__ = Rec.__name__ = f"Rec{deco.__name__.title()}"
    return deco(Rec)


def dataclass_frozen(cls):
    return dataclasses.dataclass(frozen=True)(cls)


Real, Ours = _declare(dataclass_frozen), _declare(frozen)
RecDataclass_Frozen, RecFrozen = Real, Ours  # (module attributes: pickle finds them by name)


def _outcome(fn):
    try:
        return ("ok", fn())
    except Exception as e:
        return (type(e).__name__, str(e))


def _behaviour(cls):
    x, y, z = cls(1, 2.0, [1]), cls(1, 2.0, [2]), cls(2)
    shown = repr(x).replace(cls.__qualname__, "Rec")
    out = [shown, x == y, x == z, x != z, x == (1, 2.0), hash(x) == hash(y), hash(x) == hash(cls(1, 2.0, [], "y"))]
    out += [_outcome(lambda: setattr(x, "a", 5)), _outcome(lambda: setattr(x, "new", 5)),
            _outcome(lambda: setattr(x, "k", 5)), _outcome(lambda: delattr(x, "a")), _outcome(lambda: delattr(x, "new"))]
    r = dataclasses.replace(x, a=7)
    out += [repr(r).replace(cls.__qualname__, "Rec"), dataclasses.asdict(x), [f.name for f in dataclasses.fields(cls)]]
    out += [pickle.loads(pickle.dumps(x)) == x, copy.deepcopy(x) == x, cls.__match_args__, cls.k, x.d == {}]
    params = cls.__dataclass_params__
    out += [(params.frozen, params.eq, params.repr, params.init)]
    return out


def test_frozen_behaves_as_a_frozen_dataclass():
    assert _behaviour(Ours) == _behaviour(Real)


def test_a_frozen_record_holding_itself_repr_stops():
    x = Ours(1, 2.0, [])
    x.c.append(x)
    assert repr(x).endswith("c=[...], e='x')")


def test_a_frozen_dataclass_may_derive_from_a_record_and_a_plain_one_may_not():
    sub = dataclasses.dataclass(frozen=True)(type("Sub", (Ours,), {"__annotations__": {"z": int}, "z": 0}))
    s = sub(1, z=3)
    assert (s.a, s.z) == (1, 3) and _outcome(lambda: setattr(s, "z", 1))[0] == "FrozenInstanceError"
    with pytest.raises(TypeError, match="non-frozen"):
        dataclasses.dataclass(type("Plain", (Ours,), {"__annotations__": {"z": int}, "z": 0}))


def test_every_dataclass_of_the_package_is_a_frozen_record():
    """(A plain @dataclass would work, at five compiled functions more of start-up.)"""
    plain = []
    for path in sorted((ROOT / "vecillus").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                for d in node.decorator_list:
                    name = ast.unparse(d)
                    if name.startswith("dataclass") and path.name != "records.py":
                        plain.append(f"{path.name}: {node.name}")
    assert plain == []


def test_methods_a_class_defines_are_kept_as_dataclass_keeps_them():
    def declare(deco):
        class Own:
            a: int

            def __repr__(self):
                return "own"

            def __eq__(self, other):
                return isinstance(other, Own) and self.a % 2 == other.a % 2
        return deco(Own)
    for cls in (declare(dataclass_frozen), declare(frozen)):
        assert repr(cls(1)) == "own" and cls(1) == cls(3) and cls(1) != cls(2)
        assert hash(cls(1)) == hash(cls(1)) and hash(cls(1)) != hash(cls(3))  # (the fields' hash)
