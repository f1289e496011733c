"""File names and other user text made safe to print on one line.

A POSIX file name is any bytes but '/' and NUL. Python decodes the bytes that are not UTF-8
as lone surrogates ('\\udcff'), which cannot be encoded back to UTF-8 text (libraries that
hash or print the name fail), and a name may hold a newline or a terminal escape, which
would break the one-line error contract or repaint the user's terminal. `printable` shows
such bytes as backslash escapes: b'bad\\xff.stl' prints as `bad\\xff.stl`.
"""

from __future__ import annotations


def printable(text: object) -> str:
    """`text` (str, or anything str() takes) with every byte that is not UTF-8 shown as
    `\\xNN` and every unprintable character (newline, tab, ESC, ...) as its escape."""
    s = str(text)
    if s.isprintable():
        return s
    try:
        raw = s.encode("utf-8", "surrogateescape")  # the file name's own bytes
    except UnicodeEncodeError:  # surrogates that no byte decodes to (from Python strings)
        raw = s.encode("utf-8", "backslashreplace")
    s = raw.decode("utf-8", "backslashreplace")
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in s)
