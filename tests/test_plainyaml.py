"""plainyaml reads the bundled styles without PyYAML (start-up, issue 9): wherever it gives an
answer it must be yamlfile's answer, the same values of the same types; anything it does not
read it must leave to yamlfile (None)."""

from hypothesis import given, settings
from hypothesis import strategies as st

from vecillus.plainyaml import plain_mapping, plain_scalar
from vecillus.style import styles_dir
from vecillus.yamlfile import _load, parse_value


def typed(x):
    """x with every value tagged by its type: True == 1 and 1 == 1.0 in Python, not here."""
    if isinstance(x, dict):
        return ("dict", tuple((typed(k), typed(v)) for k, v in x.items()))
    if isinstance(x, list):
        return ("list", tuple(typed(v) for v in x))
    return (type(x).__name__, repr(x))


def yaml_of(text):
    try:
        return ("ok", typed(_load(text)))
    except Exception as e:  # a document yamlfile refuses: plainyaml must not read it either
        return ("refused", type(e).__name__)


def test_every_bundled_style_is_read_without_pyyaml_as_pyyaml_reads_it():
    paths = sorted(styles_dir().glob("*.yaml"))
    assert len(paths) >= 10
    for p in paths:
        text = p.read_text(encoding="utf-8")
        got = plain_mapping(text)
        assert got is not None, f"{p.name}: plainyaml no longer reads it (a render would import PyYAML)"
        assert ("ok", typed(got)) == yaml_of(text), p.name


SCALARS = ["true", "false", "True", "FALSE", "yes", "No", "on", "Off", "null", "Null", "~", "y", "n", "0", "-0",
           "12", "+3", "012", "0x1f", "1_000", "0.4", "-1.5", "1.", ".5", "1e3", "-2E-3", "1.5e+3", "1e400",
           "12:30", "1:20.5", "2001-12-14", ".inf", ".nan", "nan", "inf", "[0.5, 1, 0.5]", "[1,2]", "[ 1 , 2 ]",
           "[]", "[1, [2]]", "[a, b]", "[1, 2", "gooch", "Gooch tone, Figure 7 (b = 0.4)", "Figure 8's b",
           "a: b", "a#b", "a # b", "x  y", "'quoted'", '"quoted"', "&anchor x", "*alias", "!!str 1", "- item",
           "|", ">", "@x", "%x", "a - b", "e", "E", "=", "?x", "x?", "a\\b", "tab\there", "caf\u00e9",
           "1" * 16, "-" + "9" * 15, "a" * 5000]


def test_every_scalar_it_reads_is_what_pyyaml_reads():
    for s in SCALARS:
        got = plain_scalar(s)
        if got is not None:
            assert ("ok", typed(got)) == yaml_of(s), s
            assert typed(got) == typed(parse_value(s, "--set x.y")), s
    assert plain_scalar("0.4") == 0.4 and plain_scalar("true") is True and plain_scalar("[1, 0.5]") == [1, 0.5]
    assert plain_scalar("yes") is None and plain_scalar("a: b") is None


DOCUMENTS = [
    "", "# only a comment\n", "a: 1\n", "a: 1\nb:\n  c: 2\n  d: x y\n", "a:\n  b: 1\n    c: 2\n",
    "a:\n    b: 1\n  c: 2\n", "a:\n  b: 1\nc: 2\n", "a: 1\n  b: 2\n", "a: one\n  two\n", "a:\n", "a:\nb: 1\n",
    "a: 1\na: 2\n", "a:\n  b: 1\n  b: 2\n", "a:\n  b:\n    c: 1\n", "on: 1\n", "y: 1\n", "a: 1 # c\n",
    "a: 1#c\n", "a:1\n", "- a\n", "---\na: 1\n", "a: 1\n...\n", "a: &x 1\nb: *x\n", "\ta: 1\n", "a:\n\tb: 1\n",
    "a: 1\r\nb: 2\r\n", "\ufeffa: 1\n", "a: 'x'\n", "a: [1, 2]\n", "a: {b: 1}\n", "a: |\n  text\n",
    "a:\n  # note\n  b: 1\n\n  c: 2\n", "  a: 1\n", "a:\n  b: 1\n   \n", "1: a\n", "a b: 1\n", "a: b: c\n",
    "description: x\nshading:\n  model: gooch\n  b: 0.4\nhighlight:\n  enabled: true\n",
]


def test_every_document_it_reads_is_what_pyyaml_reads():
    read = 0
    for d in DOCUMENTS:
        got = plain_mapping(d)
        if got is not None:
            read += 1
            assert ("ok", typed(got)) == yaml_of(d), repr(d)
    assert read >= 8  # (and it does read the plain ones)


LINES = st.sampled_from(["a: 1", "b: x", "a:", "  a: 1", "  b: 0.5", "    c: 2", "  d: [1, 2]", "# c", "",
                         "  # c", "e: true", "  on: 1", "  f: yes", "g: 1 # note", "  h: a b", "i: 'q'"])


@settings(max_examples=300, deadline=None)
@given(st.lists(LINES, max_size=8))
def test_random_documents_are_read_as_pyyaml_reads_them_or_left_to_it(lines):
    text = "\n".join(lines) + "\n"
    got = plain_mapping(text)
    if got is not None:
        assert ("ok", typed(got)) == yaml_of(text), repr(text)

