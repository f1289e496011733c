"""Errors a user can act on.

Every failure caused by input (a file, a style, a camera) is a `VecillusError` whose text
names the offending file or setting; the CLI prints it as one line and exits with code 2.
It is a `ValueError`, so callers that catch ValueError around a render (bad values were
plain ValueErrors before) keep working.
"""


class VecillusError(ValueError):
    """Bad input: the message names the file or key and the problem."""

    def __init__(self, source, problem):
        self.source = str(source)
        self.problem = problem
        super().__init__(f"{self.source}: {problem}")

    def __reduce__(self):  # pickles with both fields (process pools, dask)
        return type(self), (self.source, self.problem)
