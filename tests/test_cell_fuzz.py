"""Fuzz families of the cell (hypothesis, bounded): whatever the overrides, load_cell
raises nothing but ConfigError or UsageError, and a cell it accepts becomes a world that
runs a short HOME without a Python exception (robot faults are results, not errors)."""

from __future__ import annotations

import math
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rrl.cell import BOUNDS, Cell, command_line_overrides, default_cell, load_cell
from rrl.errors import ConfigError, UsageError

FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
RUNS = settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _leaf_keys(tree: dict[str, Any], prefix: str = "") -> list[str]:
    keys = []
    for key, value in tree.items():
        if isinstance(value, dict) and key not in ("locations",):
            keys += _leaf_keys(value, f"{prefix}{key}.")
        else:
            keys.append(f"{prefix}{key}")
    return keys


REAL_KEYS = sorted(set(_leaf_keys(dict(default_cell().data))) | {"tools.2.mass", "locations.P", "signals.input"})

NASTY_NUMBERS = st.sampled_from(
    [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -0.0, 0, -1, 2**63, 2**64, 10**400, -(10**30), 1.5]
)
SCALARS = st.one_of(
    NASTY_NUMBERS,
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(),
    st.booleans(),
    st.text(max_size=12),
    st.sampled_from(["paper", "fy", "²", "é", "１", "\x00", "1" * 30]),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=7),
        st.dictionaries(st.text(max_size=6), inner, max_size=4),
    ),
    max_leaves=25,
)
KEYS = st.one_of(
    st.sampled_from(REAL_KEYS),
    st.text(max_size=20),
    st.lists(st.sampled_from(["tools", "locations", "sensor", "0", "01", "²", "a", "", "mass", "x"]),
             min_size=1, max_size=12).map(".".join),
)  # fmt: skip
# TOML-ish text as typed after --set KEY=
TEXTS = st.one_of(
    st.text(max_size=30),
    st.sampled_from(["nan", "inf", "-inf", "1e308", "1e400", "-0", "99999999999999999999999", "[]", "{}",
                     '["fy","fy","mz"]', "[[-1e20,0],[1e20,0]]", "[" * 60 + "]" * 60, "{a = {b = {c = 1}}}"]),
)  # fmt: skip


def _only_cell_errors(overrides: list[Any]) -> Cell | None:
    try:
        return load_cell(None, overrides)
    except (ConfigError, UsageError) as exc:
        assert str(exc)  # a message, never empty
        return None


def _simulate_home(cell: Cell) -> None:
    """The world of the cell, and HOME on it: no Python exception (faults are results)."""
    from rrl.sim.run import run

    result = run("HOME\n", cell)
    assert result.robot_time_s >= 0.0
    for fault in result.faults:
        assert fault.code.startswith("E_")


@FUZZ
@given(st.lists(st.tuples(KEYS, VALUES), min_size=1, max_size=4))
def test_api_overrides_raise_only_cell_errors(pairs: list[tuple[str, Any]]) -> None:
    cell = _only_cell_errors(list(pairs))
    if cell is not None:
        _simulate_home(cell)


@FUZZ
@given(st.lists(st.tuples(KEYS, TEXTS), min_size=1, max_size=4))
def test_set_options_raise_only_cell_errors(pairs: list[tuple[str, str]]) -> None:
    texts = [f"{key}={text}" for key, text in pairs]
    try:
        overrides = command_line_overrides(texts)
    except (ConfigError, UsageError):
        return
    cell = _only_cell_errors(list(overrides))
    if cell is not None:
        _simulate_home(cell)


def _in_range(key: str) -> st.SearchStrategy[Any]:
    bound = BOUNDS[key]
    if key == "seed":
        return st.integers(int(bound.low), int(bound.high))
    ends = st.sampled_from([bound.low, bound.high])
    return st.one_of(ends, st.floats(bound.low, bound.high, allow_nan=False))


_LIST_KEYS = ("tools.N.pose", "tools.N.cog", "locations.", "robot.", "workpiece.pose", "sensor.offset", "signals.")
SCALAR_KEYS = sorted(k for k in BOUNDS if not k.startswith(_LIST_KEYS))


@st.composite
def valid_overrides(draw: st.DrawFn) -> list[tuple[str, Any]]:
    keys = draw(st.lists(st.sampled_from(SCALAR_KEYS), min_size=1, max_size=6, unique=True))
    pairs = [(k.replace("tools.N.", "tools.1."), draw(_in_range(k))) for k in keys]
    pairs.append(("sensor.offset", [0.0, 0.0, 0.0]))  # inside any range
    if draw(st.booleans()):
        n = draw(st.integers(2, 8))
        xs = sorted(draw(st.sets(st.integers(-400, 400), min_size=n, max_size=n)))
        heights = [draw(st.floats(-5, 5)) * 0.9 for _ in xs]  # at most 9 mm per mm over 1 mm
        pairs.append(("workpiece.profile", [[float(x), h] for x, h in zip(xs, heights, strict=True)]))
    if draw(st.booleans()):
        pairs.append(("sensor.channels", draw(st.permutations(["fx", "fy", "fz", "mx", "my", "mz"]))[:3]))
    return pairs


@RUNS
@given(valid_overrides())
def test_every_cell_in_range_is_accepted_and_runs_home(pairs: list[tuple[str, Any]]) -> None:
    cell = load_cell(None, pairs)  # every value lies in its range: accepted
    _simulate_home(cell)


@pytest.mark.parametrize("extreme", ["low", "high"])
def test_all_ranges_at_one_end_at_once_run_home(extreme: str) -> None:
    pairs: list[tuple[str, Any]] = [("sensor.offset", [0.0, 0.0, 0.0])]
    for key in SCALAR_KEYS:
        bound = BOUNDS[key]
        value = bound.low if extreme == "low" else bound.high
        pairs.append((key.replace("tools.N.", "tools.1."), int(value) if key == "seed" else value))
    _simulate_home(load_cell(None, pairs))


@pytest.mark.parametrize("pi_zero", [0.53125, 0.6])
def test_the_highest_damping_in_range_has_a_design_where_099_has_none(pi_zero: float) -> None:
    """The upper end of force.damping (docs/cell.md): the hypothesis family above found
    damping 0.99 without a design gain at pi_zero 0.53125; 0.9 designs there."""
    from rrl.control.design import design_force_loop

    with pytest.raises(ValueError, match="no gain below the critical one"):
        design_force_loop(1.0, 0.99, pi_zero=pi_zero)
    assert design_force_loop(1.0, BOUNDS["force.damping"].high, pi_zero=pi_zero).design_loop_gain > 0.0


# ------------------------------------------------------------------ SAVE's writer

_NAMES = st.from_regex(r"[A-Za-z][A-Za-z0-9_]{0,6}", fullmatch=True).filter(
    lambda n: n.upper() not in {"TO", "IF", "FOR", "END", "FS", "SIG", "TCP", "HOME", "MOVE", "TIME", "WAIT", "HERE"}
)
_POSES = st.lists(st.floats(-360, 360, allow_nan=False).map(lambda v: round(v, 3)), min_size=6, max_size=6)
_COMMENTS = st.sampled_from(["", "   # mine", "  # ünïcode — kept"])


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    written=st.dictionaries(_NAMES, st.tuples(_POSES, _COMMENTS), max_size=4),
    taught=st.dictionaries(_NAMES, _POSES, max_size=3),
    stiffness=st.sampled_from([None, 2.0, 4]),
)
def test_save_over_a_users_file_says_what_the_session_holds_and_keeps_its_comments(
    tmp_path_factory: pytest.TempPathFactory, written: dict[str, Any], taught: dict[str, Any], stiffness: Any
) -> None:
    from pathlib import Path

    from rrl.cell import cell_toml, load_cell

    folder: Path = tmp_path_factory.mktemp("save")
    written = {n: v for n, v in written.items() if n.upper() not in {t.upper() for t in written if t != n}}
    lines = ["# the user's cell", "[locations]"]
    lines += [f"{name} = [{', '.join(repr(v) for v in pose)}]{comment}" for name, (pose, comment) in written.items()]
    if stiffness is not None:
        lines += ["", "[workpiece]  # measured", f"stiffness = {stiffness}"]
    user = "\n".join(lines) + "\n"
    (folder / "job.cell.toml").write_text(user, encoding="utf-8")
    cell = load_cell(folder / "job.cell.toml", [("workpiece.width", 50.0)])  # a change the session made
    locations = dict(cell.locations) | {name.upper(): tuple(pose) for name, pose in taught.items()}
    tools = {int(n): t for n, t in cell.data["tools"].items()}
    text = cell_toml(cell, locations, tools, folder / "job.rrl")
    (folder / "job.cell.toml").write_text(text, encoding="utf-8")
    saved = load_cell(folder / "job.cell.toml")
    assert saved.locations.keys() == locations.keys()
    for name, pose in locations.items():
        assert saved.locations[name] == pytest.approx(pose, abs=1e-6)
    assert saved.workpiece.width_mm == 50.0
    assert saved.workpiece.stiffness_n_per_mm == (1.0 if stiffness is None else float(stiffness))
    for comment in {c for _, c in written.values() if c} | {"# the user's cell"}:
        assert comment.strip() in text
