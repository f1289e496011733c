"""Errors a user can act on.

Every failure caused by input (a file, a style, a camera) is a `VecillusError` whose text
names the offending file or setting; the CLI prints it as one line and exits with code 2.
It is a `ValueError`, so callers that catch ValueError around a render (bad values were
plain ValueErrors before) keep working.
"""

import reprlib

from vecillus.names import printable


class VecillusError(ValueError):
    """Bad input: the message names the file or key and the problem."""

    def __init__(self, source, problem):
        self.source = printable(source)  # a file name may hold bytes that are not UTF-8
        self.problem = printable(problem)
        super().__init__(f"{self.source}: {self.problem}")

    def __reduce__(self):  # pickles with both fields (process pools, dask)
        return type(self), (self.source, self.problem)


class _ShortRepr(reprlib.Repr):
    """reprlib with tighter limits; its cost is bounded by them, not by the value's size."""

    def __init__(self, limit):
        super().__init__()
        self.maxlevel = 3
        self.maxlist = self.maxtuple = self.maxset = self.maxfrozenset = self.maxdeque = 6
        self.maxarray = 6
        self.maxdict = 4
        self.maxstring = max(limit - 10, 10)
        self.maxlong = 40
        self.maxother = 70

    def repr_int(self, x, level):
        if x.bit_length() > 200:  # repr() of a huge int is slow, or refused past 4300 digits
            return f"<an integer of {x.bit_length()} bits>"
        return super().repr_int(x, level)

    def repr_instance(self, x, level):
        try:
            return super().repr_instance(x, level)
        except Exception:
            return f"<{type(x).__name__}>"


QUOTE_LIMIT = 80  # characters of a value quoted in a message
PATH_QUOTE_LIMIT = 240  # ... of a file name, which the user needs whole more often


def quote(value, limit=QUOTE_LIMIT):
    """`repr(value)` shortened to at most `limit` characters, for messages that quote user input.

    A value read from YAML may be a small document whose aliases expand to millions of items; the
    full repr would take that memory and print it all. This one looks at a bounded part of it
    (a few items per level, a few levels), and a long string keeps its two ends."""
    text = _ShortRepr(limit).repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."
