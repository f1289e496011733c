"""Errors a user can act on.

Every failure caused by input (a file, a style, a camera) is a `VecillusError` whose text
names the offending file or setting; the CLI prints it as one line and exits with code 2.
"""

from vecillus.names import printable


class VecillusError(Exception):
    """Bad input: the message names the file or key and the problem."""

    def __init__(self, source, problem):
        self.source = printable(source)  # a file name may hold bytes that are not UTF-8
        self.problem = printable(problem)
        super().__init__(f"{self.source}: {self.problem}")
