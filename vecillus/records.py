"""`frozen`: `dataclasses.dataclass(frozen=True)`, made at a fraction of the cost.

Python 3.11's dataclass compiles six small functions for a frozen class (`__init__`,
`__repr__`, `__eq__`, `__hash__`, `__setattr__`, `__delattr__`), one `exec` each, some 2 ms a
class on a slow machine: the package's 40-odd records took half of a one-triangle render's own
start-up. `frozen` has dataclass compile only `__init__`, the one method that depends on the
fields' order and defaults, and gives every class the same five functions for the rest, which
read the class's fields from tuples computed once. They do what dataclass's would:

- `repr(x)`: `Name(a=1, b=2)` over the fields with `repr=True`, `...` where an object holds
  itself;
- `x == y`: the fields with `compare=True` as a tuple, for two instances of the same class
  (NotImplemented otherwise); `hash(x)`: the hash of the fields with `hash=True`, or
  `hash=None` and `compare=True`, as a tuple;
- assigning or deleting a field after `__init__` raises `dataclasses.FrozenInstanceError`, as
  does assigning any other attribute (`__init__` sets each field once; `__post_init__` may use
  `object.__setattr__`, as with a frozen dataclass);

and a method the class defines itself is kept. `dataclasses.fields`, `replace`, `asdict` and
pickling work as on any dataclass, and the class reports a frozen dataclass's parameters (a
dataclass that derives from it must be frozen too). `__init__` sets each field through the
shared `__setattr__`: making a record takes some 1.2 times as long as a frozen dataclass's.
(Python 3.13's dataclass compiles all its methods in one call; there this saves less.)
"""

from __future__ import annotations

import dataclasses
import reprlib
import sys
from typing import Any, Callable, TypeVar

if sys.version_info >= (3, 11):
    from typing import dataclass_transform
else:  # (Python 3.10: type checkers read the 3.11 branch; at run time it changes nothing)
    def dataclass_transform(**kwargs: Any) -> Callable[[Any], Any]:
        return lambda f: f

T = TypeVar("T")


@dataclasses.dataclass(frozen=True)
class _Frozen:
    """(made the usual way once, for the parameters a frozen dataclass reports)"""


def _names(cls: type, which: str) -> tuple[str, ...]:
    names: tuple[str, ...] = getattr(cls, "__frozen_" + which + "__")
    return names


@reprlib.recursive_repr()
def _repr(self: Any) -> str:
    cls = type(self)
    inner = ", ".join(f"{n}={getattr(self, n)!r}" for n in _names(cls, "repr"))
    return f"{cls.__qualname__}({inner})"


def _eq(self: Any, other: Any) -> Any:
    if other.__class__ is self.__class__:
        names = _names(type(self), "compare")
        return tuple(getattr(self, n) for n in names) == tuple(getattr(other, n) for n in names)
    return NotImplemented


def _hash(self: Any) -> int:
    return hash(tuple(getattr(self, n) for n in _names(type(self), "hash")))


def _setattr(self: Any, name: str, value: Any) -> None:
    # __init__ sets each field once; anything else is refused, as on a frozen dataclass
    # (__init__ calls this for every field of every record made: it is kept short)
    d = self.__dict__
    if name in d or name not in type(self).__frozen_names__:
        raise dataclasses.FrozenInstanceError(f"cannot assign to field {name!r}")
    d[name] = value


def _delattr(self: Any, name: str) -> None:
    raise dataclasses.FrozenInstanceError(f"cannot delete field {name!r}")


@dataclass_transform(frozen_default=True, field_specifiers=(dataclasses.field,))
def frozen(cls: type[T]) -> type[T]:
    """The class as `@dataclasses.dataclass(frozen=True)` makes it (module docstring)."""
    own = set(cls.__dict__)
    if cls.__dict__.get("__hash__", 0) is None and "__eq__" in own:
        own.discard("__hash__")  # (Python's implicit None beside an __eq__: dataclass adds a hash)
    out = dataclasses.dataclass(repr=False, eq=False)(cls)
    fields = dataclasses.fields(out)  # type: ignore[arg-type]
    setattr(out, "__frozen_names__", frozenset(f.name for f in fields))
    setattr(out, "__frozen_repr__", tuple(f.name for f in fields if f.repr))
    setattr(out, "__frozen_compare__", tuple(f.name for f in fields if f.compare))
    setattr(out, "__frozen_hash__", tuple(f.name for f in fields if (f.compare if f.hash is None else f.hash)))
    # what dataclasses reads of a class it is given as a base: frozen, with eq and repr
    setattr(out, "__dataclass_params__", getattr(_Frozen, "__dataclass_params__"))
    for name, fn in (("__repr__", _repr), ("__eq__", _eq), ("__hash__", _hash), ("__setattr__", _setattr),
                     ("__delattr__", _delattr)):
        if name not in own:
            setattr(out, name, fn)
    return out
