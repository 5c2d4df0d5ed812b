"""The parser's standing fuzz suite (issue 9): random and mutated program texts.

Whatever the text (unicode, control characters, no-break spaces, very long lines, huge
numbers, deep nesting, statements of every kind spelt oddly), ``rrl.lang.parse``
returns a program or raises SourceError, nothing else; every diagnostic's span lies in
the source's lines; parsing is deterministic, and a line parsed alone at the teach
session (``parse_line``) gives what it gives inside its program. Each property runs a
bounded number of examples (a few seconds in all).
"""

from __future__ import annotations

from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rrl.errors import Source, SourceError
from rrl.lang import ast, parse, parse_line

ROOT = Path(__file__).resolve().parents[1]
PROGRAMS = [p.read_text(encoding="utf-8") for p in sorted(ROOT.glob("programs/*.rrl"))]
BOUNDED = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# ---------------------------------------------------------------- texts

_ODD = [
    "\x1c",
    "\x1d",
    "\x0b",
    "\x0c",
    "\x85",
    "\u2028",
    "\x00",
    "\x7f",
    "\u00a0",
    "\u2003",
    "\ufeff",
    "\r",
    "\u0410",
    "\u041e",
    "\uff11",
    "\u2212",
    "\u00e9",
    "\u0131",
    "\u212a",
    "\U0001f916",
    "\t",
]
_RRL_CHARS = st.sampled_from(list("MOVESTAPRFHDLYGICNUK0123456789 \t\n*=+-/()<>.ex_") + _ODD)
_HUGE = st.sampled_from(
    [
        "9" * 400,
        "1e999999",
        "1" * 5000,
        "0" * 3000 + "1",
        "." + "5" * 2000,
        "1e-99999",
        "99999999999",
        "1234567890",
        "-" + "9" * 50,
    ]
)


def _deep(n: int) -> st.SearchStrategy[str]:
    return st.sampled_from(
        [
            "(" * n + "1" + ")" * n,
            "-" * n + "a",
            "- " * n + "1",
            "+".join(["1"] * n),
            "-(" * n + "1" + ")" * n,
            "a * (" * n + "1" + ")" * n,
            "(" * n + "1",
        ]
    )


@st.composite
def _long_line(draw: st.DrawFn) -> str:
    kind = draw(st.sampled_from(["x = ", "DELAY ", "DEPART FOR 0 ", "IF ", "", "HOME", "* "]))
    body = draw(st.one_of(_deep(draw(st.integers(1, 3000))), _HUGE))
    pad = " " * draw(st.sampled_from([0, 1, 999, 5000]))
    return kind + body + draw(st.sampled_from(["", " 0", " THEN GOTO 1"])) + pad


# Statements of every kind, built from the grammar's pieces with random spelling: signs,
# case, blanks and tabs (or none) between tokens, labels, expressions; some of them wrong
# (value counts, missing or repeated words, adjacent values).
_BLANK = st.sampled_from(["", " ", " ", " ", "  ", "\t", " \t "])
_NAMES = st.sampled_from(["a", "N", "back", "p1", "x_2", "To1", "_q", "Movez", "TO", "for", "é"])
_NUMBERS = st.sampled_from(
    ["0", "1", "10", "007", "2.5", "1.", ".5", "1e3", "2E-2", "1e", "1.2.3", "99999999999", "1234567890", "-0", "+0"]
)
_SIGN = st.sampled_from(["", "", "-", "+"])
_OPS = st.sampled_from(["+", "-", "*", "/"])


@st.composite
def _expr(draw: st.DrawFn, depth: int = 0) -> str:
    kind = draw(st.integers(0, 5 if depth < 3 else 1))
    if kind == 0:
        return draw(_SIGN) + draw(_NUMBERS)
    if kind == 1:
        return draw(_SIGN) + draw(_NAMES)
    if kind in (2, 3):
        return draw(_expr(depth + 1)) + draw(_BLANK) + draw(_OPS) + draw(_BLANK) + draw(_expr(depth + 1))
    if kind == 4:
        return draw(_SIGN) + "(" + draw(_BLANK) + draw(_expr(depth + 1)) + draw(_BLANK) + ")"
    return draw(st.sampled_from(["-", "+", "- ", "-\t"])) + draw(_expr(depth + 1))


@st.composite
def _value(draw: st.DrawFn) -> str:
    kind = draw(st.integers(0, 3))
    if kind == 0:
        return draw(_SIGN) + draw(_NUMBERS)
    if kind == 1:
        return draw(_SIGN) + draw(_NAMES) if draw(st.integers(0, 3)) else draw(_component())
    return draw(_SIGN) + "(" + draw(_BLANK) + draw(_expr()) + draw(_BLANK) + ")"


@st.composite
def _component(draw: st.DrawFn) -> str:
    """A component function, DX(p) ... YAW(p), of any location (some of the wrong shape)."""
    name = draw(st.sampled_from(["DX", "dy", "Dz", "ROLL", "pitch", "YAW"]))
    return draw(_SIGN) + name + draw(st.sampled_from(["(", "(", " ("])) + draw(_LOCATION) + ")"


def _values(n: int) -> st.SearchStrategy[list[str]]:
    return st.one_of(
        st.lists(_value(), min_size=n, max_size=n), st.lists(_value(), min_size=max(n - 1, 0), max_size=n + 1)
    )


_INTS = st.builds(lambda s, n: s + n, _SIGN, st.sampled_from(["0", "1", "3", "20", "007", "1.5", "a", "1234567890"]))
_LOCATION = st.one_of(_NAMES, st.sampled_from(["1", "01", "20", "p", "P12", "1.5", "-1", "1234567890", "(1)"]))
# location expressions (docs/language.md, "Locations"), some of the wrong shape
_LOCATION_FORMS = st.sampled_from(
    ["HERE", "a:b", "a : b:1", "(a:b):c", "a:", ":b", "SHIFT(p BY 1, -2, n * 3)", "SHIFT(p BY 1, 2)", "SHIFT(p 1 2 3)",
     "shift(a:b by DZ(q), 0, 0)", "INVERSE(f):p", "INVERSE()", "DX(p)", "SHIFT(HERE BY (1), 2, 3", "a:(b)"]
)  # fmt: skip
_LOCATION = st.one_of(_LOCATION, _LOCATION_FORMS)

_STATEMENT = st.one_of(
    st.builds(lambda v: ["MAXSP", "=", *v], _values(2)),
    st.builds(lambda v: ["SPEED", "=", *v], _values(1)),
    st.builds(lambda t, v: ["TCP", t, "=", *v], _INTS, _values(6)),
    st.builds(lambda p, v: ["POINT", p, "=", *v], _LOCATION, _values(6)),
    st.builds(lambda p, q: ["POINT", p, "=", q], _LOCATION, _LOCATION),
    st.builds(lambda p: ["HERE", p], _LOCATION),
    st.builds(lambda k, p: [k, "TO", p], st.sampled_from(["MOVE", "MOVES"]), _LOCATION),
    st.builds(lambda p, v: ["APPRO", "TO", p, "FOR", *v], _LOCATION, st.one_of(_values(3), _values(6))),
    st.builds(lambda v: ["DEPART", "FOR", *v], st.one_of(_values(3), _values(6))),
    st.sampled_from([["HOME"], ["END"], ["CALIBRATE", "FS"], ["CALIBRATE"], ["HOME", "1"]]),
    st.builds(lambda v: ["FSEL", *v], st.lists(_INTS, min_size=5, max_size=7)),
    st.builds(
        lambda v, u: ["FTRACK", *v, *u],
        _values(6),
        st.one_of(
            st.just([]),
            st.builds(lambda n: ["UNTIL", "SIG", n], _INTS),
            st.builds(lambda v: ["UNTIL", "TIME", *v], _values(1)),
            st.just(["UNTIL"]),
        ),
    ),
    st.builds(lambda v: ["DELAY", *v], _values(1)),
    st.builds(lambda n: ["SIGNAL", n], _INTS),
    st.builds(lambda n: ["WAIT", "SIG", n], _INTS),
    st.builds(lambda n: ["GOTO", n], _INTS),
    st.builds(
        lambda a, op, b, n: ["IF", a, op, b, "THEN", "GOTO", n],
        _expr(),
        st.sampled_from(["=", "<>", "<", ">", "<=", ">=", "=="]),
        _expr(),
        _INTS,
    ),
    st.builds(lambda name, e: [name, "=", e], _NAMES, _expr()),
)


@st.composite
def _line(draw: st.DrawFn) -> str:
    words = draw(_STATEMENT)
    if draw(st.integers(0, 9)) == 7 and words:  # drop or repeat a word
        k = draw(st.integers(0, len(words) - 1))
        words = words[:k] + words[k + 1 :] if draw(st.booleans()) else words[: k + 1] + words[k:]
    text = draw(_BLANK)
    for w in words:
        text += w + draw(st.sampled_from([" ", " ", " ", "  ", "\t", ""]))
    flips = draw(st.lists(st.booleans(), max_size=len(text)))
    padded = flips + [False] * len(text)  # longer than the text on purpose: zip stops at the text's end
    text = "".join(c.lower() if f else c for c, f in zip(text, padded, strict=False))
    label = draw(st.sampled_from(["", "", "", "10 ", "0020\t", "7", "1234567890 ", "12 "]))
    comment = draw(st.sampled_from(["", "", "", "", " * note", "*"]))
    return label + (comment.lstrip() if comment and not words else text + comment)


@st.composite
def _mutated_program(draw: st.DrawFn) -> str:
    text = draw(st.sampled_from(PROGRAMS))
    for _ in range(draw(st.integers(1, 6))):
        pos = draw(st.integers(0, len(text)))
        kind = draw(st.sampled_from(["insert", "delete", "replace", "line"]))
        piece = draw(st.one_of(st.text(alphabet=_RRL_CHARS, min_size=1, max_size=4), _HUGE, _line()))
        if kind == "insert":
            text = text[:pos] + piece + text[pos:]
        elif kind == "delete":
            text = text[:pos] + text[pos + len(piece) :]
        elif kind == "replace":
            text = text[:pos] + piece + text[pos + len(piece) :]
        else:
            text = text[:pos] + "\n" + draw(_long_line()) + "\n" + text[pos:]
    return text


_TEXTS = st.one_of(
    st.text(max_size=200),
    st.lists(_RRL_CHARS, max_size=200).map("".join),
    st.lists(st.one_of(_line(), _long_line(), st.text(alphabet=_RRL_CHARS, max_size=30)), max_size=6).map("\n".join),
    _mutated_program(),
)

# ---------------------------------------------------------------- properties


def _outcome(text: str) -> ast.Program | list[object]:
    """The program, or the diagnostics; any exception but SourceError fails the test."""
    try:
        return parse(Source("f.rrl", text))
    except SourceError as exc:
        diagnostics = list(exc.diagnostics())
        assert diagnostics, "a SourceError carries its diagnostics"
        return diagnostics


def _assert_spans_in_source(text: str, diagnostics: list[object]) -> None:
    lines = Source("f.rrl", text).lines
    for d in diagnostics:
        span = d.span  # type: ignore[attr-defined]
        assert span is not None, d
        assert 1 <= span.line <= max(len(lines), 1) and span.end_line == span.line, d
        width = len(lines[span.line - 1]) if lines else 0
        assert 1 <= span.column <= width + 1 and span.column < span.end_column <= width + 2, (d, width)


@BOUNDED
@given(_TEXTS)
def test_parse_raises_only_source_errors_with_spans_in_the_source(text: str) -> None:
    result = _outcome(text)
    if isinstance(result, list):
        _assert_spans_in_source(text, result)
    else:
        lines = Source("f.rrl", text).lines
        for line in result.lines:
            span = line.statement.span
            assert span.line == span.end_line == line.line
            assert 1 <= span.column < span.end_column <= len(lines[span.line - 1]) + 1


@BOUNDED
@given(_TEXTS)
def test_parsing_is_deterministic(text: str) -> None:
    assert _outcome(text) == _outcome(text)


@BOUNDED
@given(st.lists(st.one_of(_line(), _long_line()), min_size=1, max_size=4), st.integers(1, 40))
def test_a_line_alone_parses_as_it_does_in_its_program(lines: list[str], first: int) -> None:
    """parse_line (the teach session) and parse give the same statement, spans on the
    same line, or the same messages."""
    text = "\n" * (first - 1) + "\n".join(lines)
    whole = _outcome(text)
    for k, line in enumerate(lines):
        assert len(line.splitlines()) == 1, line  # the strategies draw single lines
        number = first + k
        try:
            alone: object = parse_line(line, line=number)
        except SourceError as exc:
            alone = [d for d in exc.diagnostics() if "label" not in d.message]
        if isinstance(whole, list):
            mine = [
                d
                for d in whole
                if d.span is not None
                and d.span.line == number  # type: ignore[attr-defined]
                and "label" not in d.message
            ]  # type: ignore[attr-defined]
            if isinstance(alone, list):
                assert alone == mine
            else:
                assert mine == [], (line, mine)
        elif isinstance(alone, ast.Line):
            (same,) = [w for w in whole.lines if w.line == number]
            assert same.statement == alone.statement
        else:  # the program parsed, so each of its lines parses alone (or is blank / a comment)
            assert alone is None or alone == [], (line, alone)
