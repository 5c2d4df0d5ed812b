"""No input of any kind makes parse, check or `rrl check` fail with a traceback.

Random text, random bytes and mutations of the real programs go through the parser,
the checker and the command line; every outcome must be a result, a SourceError, or
an exit code 0 / 1 / 2 with no traceback on stderr.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rrl.cli import main
from rrl.errors import Source, SourceError, render
from rrl.lang import check, parse

ROOT = Path(__file__).resolve().parents[1]
PROGRAMS = [p.read_text(encoding="utf-8") for p in sorted(ROOT.glob("programs/*.rrl"))]
FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

_RRL_CHARS = st.sampled_from([*"MOVESTAPRFHDLYGICNUK0123456789 \t\n*=+-/()<>.ex_", "\x00", "é", "\r", "\u2028"])


def front_end(text: str) -> None:
    try:
        program = parse(Source("f.rrl", text))
    except SourceError as exc:
        assert exc.diagnostics(), "a SourceError carries its diagnostics"
        render(exc)
        return
    for diag in check(program, locations={"1"}, channels=3):
        assert diag.severity in ("error", "warning")


def run_cli(tmp_path: Path, data: bytes, capsys: pytest.CaptureFixture[str]) -> int:
    path = tmp_path / "fuzz.rrl"
    path.write_bytes(data)
    code = main(["check", str(path)])
    err = capsys.readouterr().err
    assert code in (0, 1, 2)
    assert "Traceback" not in err
    return code


@FAST
@given(st.text(max_size=200))
def test_random_text(text: str) -> None:
    front_end(text)


@FAST
@given(st.lists(_RRL_CHARS, max_size=200).map("".join))
def test_random_rrl_like_text(text: str) -> None:
    front_end(text)


@st.composite
def mutated_program(draw: st.DrawFn) -> str:
    text = draw(st.sampled_from(PROGRAMS))
    for _ in range(draw(st.integers(1, 6))):
        pos = draw(st.integers(0, len(text)))
        kind = draw(st.sampled_from(["insert", "delete", "replace", "duplicate"]))
        piece = draw(st.text(alphabet=_RRL_CHARS, min_size=1, max_size=4))
        if kind == "insert":
            text = text[:pos] + piece + text[pos:]
        elif kind == "delete":
            text = text[:pos] + text[pos + len(piece) :]
        elif kind == "replace":
            text = text[:pos] + piece + text[pos + len(piece) :]
        else:
            start = text.rfind("\n", 0, pos) + 1
            end = text.find("\n", pos)
            line = text[start : end if end >= 0 else len(text)]
            text = text[:start] + line + "\n" + text[start:]
    return text


@FAST
@given(mutated_program())
def test_mutated_programs(text: str) -> None:
    front_end(text)


@FAST
@given(st.binary(max_size=300))
def test_cli_random_bytes(tmp_path: Path, capsys: pytest.CaptureFixture[str], data: bytes) -> None:
    run_cli(tmp_path, data, capsys)


@FAST
@given(mutated_program())
def test_cli_mutated_programs(tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str) -> None:
    run_cli(tmp_path, text.encode("utf-8", errors="surrogatepass"), capsys)


# ---------------------------------------------------------------- particular inputs


def test_empty_file_is_a_good_program(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_cli(tmp_path, b"", capsys) == 0


def test_non_utf8_reports_line_and_column(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bad.rrl"
    path.write_bytes(b"HOME\nMOVE TO \xc3(\n")
    assert main(["check", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"{path}:2:9: error: the file is not UTF-8 text: byte 0xc3")


def test_nul_bytes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_cli(tmp_path, b"HOME\x00\n\x00\x00\x00", capsys) == 1


def test_missing_file_and_directory(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(tmp_path / "nope.rrl")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["check", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err
    assert main(["check", "--cell", str(tmp_path / "none.cell.toml"), str(tmp_path)]) == 2


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="needs file permissions")
def test_unreadable_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "secret.rrl"
    path.write_text("HOME\n")
    path.chmod(0)
    try:
        assert main(["check", str(path)]) == 2
        assert "permission denied" in capsys.readouterr().err
    finally:
        path.chmod(0o600)


def test_usage_errors(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 2
    assert main(["check"]) == 2
    assert main(["frobnicate"]) == 2
    assert main(["--help"]) == 0
    err = capsys.readouterr().err
    assert "Traceback" not in err


def test_deep_nesting_through_the_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = ("x = " + "(" * 10_000 + "1" + ")" * 10_000 + "\n").encode()
    assert run_cli(tmp_path, data, capsys) == 1


def test_hundred_thousand_lines(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # (parse speed is measured by benchmarks/bench_parse.py; this is about robustness)
    body = "FSEL 0 1 0 0 0 0\nCALIBRATE FS\n" + "* pass\n\nHOME\nDELAY 1\n" * 25_000
    start = time.perf_counter()
    assert run_cli(tmp_path, body.encode(), capsys) == 0
    assert time.perf_counter() - start < 60


def test_hundred_thousand_bad_lines(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_cli(tmp_path, b"FSEL 1\n" * 20_000, capsys) == 1


# ---------------------------------------------------------------- rrl run: the run is always reported
#
# Random bad --log / --plot / --set / --cell arguments never give a traceback, never touch
# the program or its cell (hashed before and after), and end with exit 0, 1 or 2.
# Names stay inside the test's directory (no "..", no absolute paths but devices).

RUN_FUZZ = settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)
_NAME_CHARS = st.sampled_from([*"abcXYZ019._- é", "\x00", "\t", "*", "?", "'", "\\"])
_TRICKY_NAMES = [
    "p.rrl",
    "./p.rrl",
    "p.cell.toml",
    "P.RRL",
    "other.rrl",
    "x.toml",
    "",
    " ",
    ".",
    "sub",
    "sub/",
    "missing/x.csv",
    "fifo",
    "link_to_p.csv",
    "hard_to_p.png",
    "link_to_cell.svg",
    "/dev/null",
    "/dev/zero",
    "/dev/full",
    "out.csv",
    "out.png",
    "OUT.PDF",
    "out.svg",
    "out.xyz",
    "out",
    "sub/out.png",
    "-",
    "--",
    "p.rrl.csv",
    ".hidden.png",
]
_names = st.one_of(
    st.sampled_from(_TRICKY_NAMES),
    st.lists(_NAME_CHARS, min_size=0, max_size=12)
    .map("".join)
    .filter(lambda n: not n.startswith("/") and ".." not in n),
)
_overrides = st.one_of(
    st.sampled_from(
        [
            "workpiece.stiffness=4",
            "workpiece.stiffness=-1",
            "workpiece.stiffness=nan",
            "workpiece.stiffness=1e308",
            "seed=2",
            "seed=-1",
            "nonsense",
            "=",
            "force.adaptive=maybe",
            "sensor.noise=0",
            "no.such.key=1",
            "run_time=1e308",
            "workpiece=3",
        ]
    ),
    st.text(alphabet=_NAME_CHARS, max_size=20),
)


@st.composite
def run_arguments(draw: st.DrawFn) -> list[str]:
    argv = ["run", "p.rrl", "--quiet"]
    if draw(st.booleans()):
        argv += ["--log", draw(_names)]
    if draw(st.booleans()):
        argv += ["--plot", draw(_names)]
    if draw(st.booleans()):
        argv += [
            "--cell",
            draw(
                st.one_of(
                    st.sampled_from(["p.cell.toml", "fifo", "/dev/null", "/dev/zero", "sub", "none.toml", "p.rrl"]),
                    _names,
                )
            ),
        ]
    for override in draw(st.lists(_overrides, max_size=3)):
        argv += ["--set", override]
    return argv


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("run_fuzz")
    (root / "p.rrl").write_text("DELAY 0.02\n", encoding="utf-8")
    (root / "p.cell.toml").write_text("[workpiece]\nstiffness = 2.0\n", encoding="utf-8")
    (root / "other.rrl").write_text("HOME\n", encoding="utf-8")
    (root / "x.toml").write_text("[workpiece]\nstiffness = 3.0\n", encoding="utf-8")
    (root / "sub").mkdir()
    os.mkfifo(root / "fifo")
    os.symlink("p.rrl", root / "link_to_p.csv")
    os.link(root / "p.rrl", root / "hard_to_p.png")
    os.symlink("p.cell.toml", root / "link_to_cell.svg")
    return root


def _sources(root: Path) -> dict[str, str]:
    import hashlib

    return {
        name: hashlib.sha256((root / name).read_bytes()).hexdigest()
        for name in ("p.rrl", "p.cell.toml", "other.rrl", "x.toml")
    }


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
@RUN_FUZZ
@given(run_arguments())
def test_run_is_always_reported(run_dir: Path, capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    before = _sources(run_dir)
    cwd = os.getcwd()
    os.chdir(run_dir)
    try:
        code = main(argv)
    finally:
        os.chdir(cwd)
    out, err = capsys.readouterr()
    assert code in (0, 1, 2), (argv, code)
    assert "Traceback" not in err and "Traceback" not in out
    if code == 0:
        assert out.startswith("robot time "), argv  # a run that went is reported
    else:
        assert err.strip(), argv  # every failure says why
    assert _sources(run_dir) == before, argv
    assert Path(os.devnull).is_char_device()
    assert (run_dir / "fifo").is_fifo() and (run_dir / "link_to_p.csv").is_symlink()
