"""The cell file: defaults, layering, overrides, ranges, and errors that name the layer,
the key and what is allowed."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rrl.cell import (
    ANGLE,
    BOUNDS,
    DEFAULT_CELL_NAME,
    MAX_SEED,
    bound_for,
    cell_for_program,
    cell_path_for,
    command_line_overrides,
    default_cell,
    load_cell,
    parse_override,
)
from rrl.errors import ConfigError, UsageError

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs" / "cell.md"
DEFAULT_TOML = ROOT / "rrl" / "data" / "default.cell.toml"


def test_default_cell_is_the_paper_task() -> None:
    cell = default_cell()
    assert cell.source == "<default cell>"
    assert "1" in cell.locations
    assert cell.tools[1].pose == (0.0, 350.0, 0.0, 0.0, 0.0, 0.0)
    assert cell.sensor.channels == ("fy", "mx", "mz")
    assert cell.workpiece.stiffness_n_per_mm == 1.0
    assert cell.force.adaptive is True
    assert cell.force.pi_zero == 0.9
    assert [s.signal for s in cell.inputs] == [0]


def test_file_layers_over_the_default(tmp_path: Path) -> None:
    path = tmp_path / "c.cell.toml"
    path.write_text("[workpiece]\nstiffness = 4\n[locations]\nstart = [1, 2, 3, 0, 0, 0]\n")
    cell = load_cell(path)
    assert cell.workpiece.stiffness_n_per_mm == 4.0
    assert cell.workpiece.width_mm == default_cell().workpiece.width_mm  # untouched keys stay
    assert set(cell.locations) == {"1", "START"}  # names are upper-case, tables merge


@pytest.mark.parametrize(
    "text, key, words",
    [
        ("[workpiece]\nstifness = 4\n", "workpiece.stifness", "unknown key; did you mean 'workpiece.stiffness'?"),
        ("[workpiece]\nstiffness = true\n", "workpiece.stiffness", "must be a number in 0.001 .. 100000 N/mm"),
        ("seed = 1.5\n", "seed", "must be an integer"),
        ("[sensor]\nchannels = ['fq']\noffset = [0]\n", "sensor.channels", "not one of"),
        ("[locations]\np = [1, 2]\n", "locations.p", "6 numbers"),
        ("[workpiece]\nstiffness = -1\n", "workpiece.stiffness", "0.001 .. 100000 N/mm, got -1"),
        ("[[signals.input]]\nsignal = 1\n", "signals.input[0]", "exactly one of"),
        ("[force]\ndamping = 1.5\n", "force.damping", "0.01 .. 0.9, got 1.5"),
        ("[tools.2]\npose = [0, 0, 0, 0, 400, 0]\n", "tools.2.pose", "pitch must be in -360 .. 360 deg, got 400"),
    ],
)
def test_bad_values_name_the_key_and_the_file(tmp_path: Path, text: str, key: str, words: str) -> None:
    path = tmp_path / "bad.cell.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_cell(path)
    message = str(info.value)
    assert message.startswith(f"{path}: key '{key}': ") and words in message


def test_toml_syntax_error_and_missing_file(tmp_path: Path) -> None:
    bad = tmp_path / "x.cell.toml"
    bad.write_text("[workpiece\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_cell(bad)
    with pytest.raises(UsageError, match="no such file"):
        load_cell(tmp_path / "missing.toml")


def test_overrides_are_toml_values_on_dotted_keys() -> None:
    assert parse_override("workpiece.stiffness=4") == ("workpiece.stiffness", 4)
    assert parse_override("force.adaptive=false") == ("force.adaptive", False)
    cell = load_cell(None, ["workpiece.stiffness=4", "force.adaptive=false", "sensor.noise=2", "seed=7"])
    assert (cell.workpiece.stiffness_n_per_mm, cell.force.adaptive, cell.sensor.noise_n, cell.seed) == (4, False, 2, 7)
    table = load_cell(None, command_line_overrides(["workpiece={stiffness = 3, width = 40}"]))
    assert (table.workpiece.stiffness_n_per_mm, table.workpiece.width_mm) == (3, 40)
    with pytest.raises(ConfigError, match="unknown key"):
        load_cell(None, ["workpiece.stiffnes=4"])
    with pytest.raises(UsageError, match="KEY=VALUE"):
        parse_override("workpiece.stiffness")


def test_cell_beside_the_program_and_explicit_cell(tmp_path: Path) -> None:
    program = tmp_path / "job.rrl"
    program.write_text("HOME\n")
    assert cell_path_for(program) is None
    beside = tmp_path / "job.cell.toml"
    beside.write_text("seed = 5\n")
    assert cell_for_program(program).seed == 5
    other = tmp_path / "other.toml"
    other.write_text("seed = 9\n")
    assert cell_for_program(program, other).seed == 9  # --cell wins over the file beside


def test_a_cells_inputs_replace_the_builtin_list(tmp_path: Path) -> None:
    path = tmp_path / "c.cell.toml"
    path.write_text("[[signals.input]]\nsignal = 5\nat_time = 2.0\n")
    (signal,) = load_cell(path).inputs
    assert (signal.signal, signal.on, signal.at_time_s, signal.workpiece_x_mm) == (5, True, 2.0, None)


# ------------------------------------------------------------------ issue 9, item 13

# (--set text, the key the error names, words of the allowed range or rule)
CRASHERS = [
    ("workpiece.stiffness=1e308", "workpiece.stiffness", "must be in 0.001 .. 100000 N/mm, got 1e+308"),
    ("workpiece.stiffness_gradient=nan", "workpiece.stiffness_gradient", "must be in -100 .. 100 N/mm per mm, got nan"),
    ("seed=-1", "seed", f"must be in 0 .. {MAX_SEED}, got -1"),
    ("seed=9223372036854775808", "seed", f"must be in 0 .. {MAX_SEED}, got 9223372036854775808"),
    ("limits.run_time=1e308", "limits.run_time", "must be in 0.01 .. 86400 s, got 1e+308"),
    ("limits.run_time=inf", "limits.run_time", "must be in 0.01 .. 86400 s, got inf"),
    ("tools.².mass=1", "tools.²", "tools are numbered from 1"),
    ("tools.0.mass=1", "tools.0", "tools are numbered from 1"),
    ("locations.²=[1, 2, 3, 0, 0, 0]", "locations.²", "a location is named by a number"),
    ('sensor.channels=["fy", "fy", "fy"]', "sensor.channels", "'fy' is measured by two channels"),
    ('sensor.channels=["fy", "fy", "mz"]', "sensor.channels", "'fy' is measured by two channels"),
    ("sensor.channels=[]", "sensor.channels", "needs 1 to 6 channels"),
    ("workpiece.profile=[[-1e20, 0], [1e20, 0]]", "workpiece.profile", "point 1: x must be in -2000 .. 2000 mm"),
    ("x=" + "[" * 1000 + "]" * 1000, "x", "nested deeper than 8"),
    ("sensor.noise=-1", "sensor.noise", "must be in 0 .. 100 N, got -1"),
    ("force.pi_zero=1", "force.pi_zero", "must be in 0 .. 0.999, got 1"),
    ("workpiece.width=5e-324", "workpiece.width", "must be in 1 .. 10000 mm, got 5e-324"),
    ("robot.home=[0, 0, 0, 0, 1e400, 0]", "robot.home", "element 5 must be in -360 .. 360 deg, got inf"),
]


@pytest.mark.parametrize("text, key, words", CRASHERS, ids=[c[0][:40] for c in CRASHERS])
def test_values_that_crashed_the_run_are_errors_naming_layer_key_and_range(text: str, key: str, words: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_cell(None, command_line_overrides([text]))
    assert str(info.value).startswith(f"--set: key '{key}': ")
    assert words in str(info.value)


@pytest.mark.parametrize("text, key, words", CRASHERS[:13], ids=[c[0][:40] for c in CRASHERS[:13]])
def test_the_same_values_in_a_cell_file_name_the_file(tmp_path: Path, text: str, key: str, words: str) -> None:
    dotted, _, value = text.partition("=")
    *tables, leaf = dotted.split(".")
    path = tmp_path / "bad.cell.toml"
    header = f"[{'.'.join(repr(t) if not t.isascii() else t for t in tables)}]\n" if tables else ""
    leaf = repr(leaf) if not leaf.isascii() else leaf
    path.write_text(f"{header}{leaf} = {value}\n", encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_cell(path)
    assert str(info.value).startswith(f"{path}: key '{key}': ")
    assert words in str(info.value)


def test_a_file_nested_1000_deep_is_an_error_before_parsing(tmp_path: Path) -> None:
    path = tmp_path / "deep.cell.toml"
    path.write_text("seed = 1\n[workpiece]\nprofile = " + "[" * 1000 + "]" * 1000 + "\n")
    with pytest.raises(ConfigError) as info:
        load_cell(path)
    assert str(info.value) == (f"{path}: line 3: tables and arrays nested deeper than 8 levels; "
                               "no cell value needs more than 4")  # fmt: skip
    # brackets inside strings and comments do not count
    fine = tmp_path / "fine.cell.toml"
    fine.write_text('# [[[[[[[[[[\n[locations]\n"[[[[[[[[[[" = [1, 2, 3, 0, 0, 0]\n')
    with pytest.raises(ConfigError, match="a location is named by"):
        load_cell(fine)
    dotted = tmp_path / "dotted.cell.toml"
    dotted.write_text("[locations]\n" + ".".join(["p"] * 1000) + " = 1\n")
    with pytest.raises(ConfigError, match="nested deeper than 8"):
        load_cell(dotted)


def test_an_api_value_that_contains_itself_is_an_error() -> None:
    loop: list[Any] = [1, 2]
    loop.append(loop)
    with pytest.raises(ConfigError, match=r"overrides=: key 'robot\.home': tables and arrays nested deeper"):
        load_cell(None, {"robot.home": loop})


def test_profile_extent_count_spacing_and_slope_are_bounded() -> None:
    def error(profile: str) -> str:
        with pytest.raises(ConfigError) as info:
            load_cell(None, command_line_overrides([f"workpiece.profile={profile}"]))
        return str(info.value)

    assert "needs 2 to 10000 points" in error("[" + ", ".join(f"[{i * 0.2}, 0]" for i in range(10001)) + "]")
    assert "needs 2 to 10000 points" in error("[[0, 0]]")
    assert "point 2: x must increase by at least 0.1 mm from point 1, got 5 then 5" in error("[[5, 0], [5, 1]]")
    assert "point 3: x must increase" in error("[[0, 0], [10, 0], [9, 0]]")
    assert "steeper than 10 mm per mm" in error("[[0, 0], [1, 11]]")
    assert "point 2: h must be in -500 .. 500 mm" in error("[[0, 0], [100, 600]]")
    cell = load_cell(None, command_line_overrides(["workpiece.profile=[[-2000, 0], [2000, 500]]"]))
    assert cell.workpiece.profile.points_mm == ((-2000.0, 0.0), (2000.0, 500.0))


# ------------------------------------------------------------------ issue 10, item 7: layers


def test_a_bad_set_value_is_blamed_on_set_not_on_the_built_in_cell() -> None:
    with pytest.raises(ConfigError) as info:
        load_cell(None, command_line_overrides(["sensor.noise=-1"]))
    assert str(info.value) == "--set: key 'sensor.noise': must be in 0 .. 100 N, got -1"
    assert DEFAULT_CELL_NAME not in str(info.value)


@pytest.mark.parametrize("overrides", [{"sensor.noise": -1}, [("sensor.noise", -1)], ["sensor.noise=-1"]])
def test_python_api_overrides_are_named_overrides_not_set(overrides: Any) -> None:
    with pytest.raises(ConfigError) as info:
        load_cell(None, overrides)
    assert str(info.value) == "overrides=: key 'sensor.noise': must be in 0 .. 100 N, got -1"


def test_rrl_run_names_the_layer_of_its_overrides(tmp_path: Path) -> None:
    import rrl

    program = tmp_path / "p.rrl"
    program.write_text("HOME\n")
    with pytest.raises(ConfigError, match=r"^overrides=: key 'seed': must be in 0 \.\. "):
        rrl.run(program, overrides={"seed": -1})


def test_a_value_from_the_file_is_blamed_on_the_file_under_a_later_set(tmp_path: Path) -> None:
    path = tmp_path / "c.cell.toml"
    path.write_text("[sensor]\nnoise = -2\n")
    with pytest.raises(ConfigError) as info:
        load_cell(path, command_line_overrides(["workpiece.stiffness=4"]))
    assert str(info.value).startswith(f"{path}: key 'sensor.noise': ")


def test_a_check_of_two_keys_blames_the_later_layer_and_names_both() -> None:
    with pytest.raises(ConfigError) as info:
        load_cell(None, command_line_overrides(['sensor.channels=["fy"]']))
    assert str(info.value) == (
        "--set: key 'sensor.channels': sensor.offset has 3 numbers (from <default cell>) for the 1 channel "
        "of sensor.channels (from --set): give one offset per channel"
    )
    with pytest.raises(ConfigError) as info:
        load_cell(None, command_line_overrides(["sensor.range=2"]))
    assert str(info.value).startswith("--set: key 'sensor.range': the offset of channel 1 (fy), 4 N "
                                      "(sensor.offset from <default cell>), is not inside its range")  # fmt: skip
    ok = load_cell(None, command_line_overrides(['sensor.channels=["fy"]', "sensor.offset=[1.5]"]))
    assert ok.sensor.channels == ("fy",) and ok.sensor.offset == (1.5,)


def test_set_on_the_command_line_is_named_by_rrl_run_and_check_names_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from rrl.cli import main

    program = tmp_path / "p.rrl"
    program.write_text("HOME\n")
    assert main(["run", str(program), "--set", "workpiece.stiffness_gradient=nan"]) == 1
    assert capsys.readouterr().err == (
        "rrl: error: --set: key 'workpiece.stiffness_gradient': must be in -100 .. 100 N/mm per mm, got nan\n"
    )
    cell = tmp_path / "c.cell.toml"
    cell.write_text('[sensor]\nchannels = ["fy", "fy", "mz"]\n')
    for command in ("check", "run"):
        assert main([command, str(program), "--cell", str(cell)]) == 1
        assert capsys.readouterr().err == (
            f"rrl: error: {cell}: key 'sensor.channels': 'fy' is measured by two channels: "
            "each channel measures a different component\n"
        )


# ------------------------------------------------------------------ issue 9, item 16


def test_tools_count_from_one_and_one_number_is_one_tool() -> None:
    with pytest.raises(ConfigError, match=r"^--set: key 'tools\.0': tools are numbered from 1 to 999999999"):
        load_cell(None, command_line_overrides(["tools.0.mass=1"]))
    two = load_cell(None, command_line_overrides(["tools.02.mass=3"]))
    assert two.tools[2].mass_kg == 3 and two.tools[2].pose == two.tools[1].pose  # the rest from tool 1
    with pytest.raises(ConfigError, match="'1' and '01' name the same tool 1"):
        load_cell(None, [("tools", {"1": {"mass": 1.0}, "01": {"mass": 2.0}})])
    with pytest.raises(ConfigError, match="tools are numbered"):
        load_cell(None, command_line_overrides(["tools.1234567890.mass=1"]))


def test_locations_follow_the_programs_naming() -> None:
    pose = "[1, 2, 3, 0, 0, 0]"
    cell = load_cell(None, command_line_overrides([f"locations.007={pose}", f"locations.p_1={pose}"]))
    assert {"7", "P_1"} <= set(cell.locations)
    for name in ("é", "1a", "a-b", "a b", "１"):  # a full-width digit is not a number of a program
        with pytest.raises(ConfigError, match="a location is named by a number"):
            load_cell(None, [(f"locations.{name}", [1, 2, 3, 0, 0, 0])])
    with pytest.raises(ConfigError, match="'start' and 'START' name the same location START"):
        load_cell(None, [("locations", {"start": [0] * 6, "START": [1] * 6})])


def test_a_cell_file_with_a_byte_order_mark_is_read_like_a_program(tmp_path: Path) -> None:
    path = tmp_path / "bom.cell.toml"
    path.write_bytes(b"\xef\xbb\xbf[workpiece]\nstiffness = 4\n")
    assert load_cell(path).workpiece.stiffness_n_per_mm == 4.0
    program = tmp_path / "bom.rrl"
    program.write_bytes(b"\xef\xbb\xbfHOME\n")
    from rrl.lang import parse, read_source

    parse(read_source(program))  # programs accept one too


def test_check_and_run_say_the_same_about_dev_null(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from rrl.cli import main

    with pytest.raises(UsageError, match="not a regular file"):
        load_cell("/dev/null")
    program = tmp_path / "p.rrl"
    program.write_text("HOME\n")
    said = []
    for command in ("check", "run"):
        assert main([command, str(program), "--cell", "/dev/null"]) == 2
        said.append(capsys.readouterr().err)
    assert said[0] == said[1] == "rrl: error: /dev/null: not a regular file (a pipe, a device or a socket); " \
                                 "give the cell file as a file\n"  # fmt: skip


# ------------------------------------------------------------------ issue 10, item 8: docs


def _default_leaves(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in tree.items():
        dotted = prefix + key
        if dotted == "tools":
            out.update({f"tools.N.{k}": v for k, v in value["1"].items()})
        elif dotted in ("locations", "signals.input"):
            out[dotted if dotted != "locations" else "locations.NAME"] = value
        elif isinstance(value, dict):
            out.update(_default_leaves(value, dotted + "."))
        else:
            out[dotted] = value
    return out


def _doc_rows() -> dict[str, list[str]]:
    section = DOCS.read_text(encoding="utf-8").split("\n## Keys\n")[1].split("\n## ")[0]
    rows = {}
    for line in section.splitlines():
        if line.startswith("| `"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            rows[cells[0].strip("`")] = cells
    return rows


def test_docs_give_every_key_with_the_built_in_default() -> None:
    defaults = _default_leaves(tomllib.loads(DEFAULT_TOML.read_text(encoding="utf-8")))
    rows = _doc_rows()
    assert set(defaults) <= set(rows), f"keys missing in docs/cell.md: {sorted(set(defaults) - set(rows))}"
    unknown = set(rows) - set(defaults) - set(BOUNDS)
    assert not unknown, f"docs/cell.md has keys the cell does not: {sorted(unknown)}"
    for key, value in defaults.items():
        written = rows[key][2]
        assert written.startswith("`") and written.endswith("`"), (key, written)
        assert tomllib.loads(f"v = {written.strip('`')}")["v"] == value, f"docs/cell.md: default of {key}"


def test_docs_give_every_range_as_the_code_checks_it() -> None:
    rows = _doc_rows()
    for key, bound in BOUNDS.items():
        assert key in rows, key
        assert f"`{bound.text()}`" in rows[key][3], f"docs/cell.md: range of {key}: {rows[key][3]!r}"
        if key.endswith("pose") or key == "locations.NAME":
            assert f"`{ANGLE.text()}`" in rows[key][3]


def test_every_default_lies_in_its_range() -> None:
    leaves = _default_leaves(default_cell().data)  # type: ignore[arg-type]
    for key, value in leaves.items():
        bound = BOUNDS.get(key)
        if bound is None or not isinstance(value, (int, float)) or isinstance(value, bool):
            continue
        assert bound.holds(value), key


# ------------------------------------------------------------------ ranges and the world


def _range_ends() -> list[tuple[str, float]]:
    ends = []
    for key, bound in BOUNDS.items():
        if key.startswith(("tools.N.", "locations.", "signals.", "robot.", "workpiece.pose", "sensor.offset")):
            continue  # lists and entries: covered by the fuzz family
        ends += [(key, bound.low), (key, bound.high)]
    return ends


@pytest.mark.parametrize("key, value", _range_ends())
def test_both_ends_of_every_range_make_a_world(key: str, value: float) -> None:
    from rrl.sim.world import build_sensor, build_workpiece

    cell = load_cell(None, [("sensor.offset", [0.0, 0.0, 0.0]), (key, int(value) if key == "seed" else value)])
    build_sensor(cell, cell.tools[1], np.random.default_rng(cell.seed)).sample()
    build_workpiece(cell, cell.tools[1]).contact(np.eye(4))
    bound = bound_for(key)
    assert bound is not None
    with pytest.raises(ConfigError, match=f"key '{key}': must be in {bound.text()}"):
        outside = value - 1 if value == BOUNDS[key].low else value + 1
        load_cell(None, [(key, int(outside) if key == "seed" else outside)])


def test_a_profile_from_the_cell_is_the_surface_of_the_workpiece() -> None:
    from rrl.sim.world import build_workpiece

    points = [[-40.0, 0.0], [0.0, 0.0], [30.0, 2.0], [80.0, -1.0], [120.0, -1.0]]
    cell = load_cell(None, [("workpiece.profile", points), ("workpiece.stiffness_gradient", 0.25)])
    work = build_workpiece(cell, cell.tools[1])
    W = np.array(cell.workpiece.pose[:3]) * 1e-3
    for x, h in points:  # the curve passes through every point (PCHIP interpolates)
        point = work.surface_point(x)
        assert point[2] - W[2] == pytest.approx(h * 1e-3, abs=1e-9)
        assert work.stiffness_n_per_mm(x) == pytest.approx(max(1.0 + 0.25 * x, 0.0), abs=1e-12)


def test_tables_and_lists_of_the_cell_have_bounded_counts() -> None:
    tools = {str(n): {"mass": 1.0} for n in range(1, 101)}  # with the built-in tool 1: 100
    assert len(load_cell(None, [("tools", tools)]).tools) == 100
    tools["101"] = {"mass": 1.0}
    with pytest.raises(ConfigError, match=r"^overrides=: key 'tools': more than 100 tools in the cell"):
        load_cell(None, [("tools", tools)])
    places = {f"P{n}": [0.0] * 6 for n in range(10_000)}
    with pytest.raises(ConfigError, match="more than 10000 locations"):
        load_cell(None, [("locations", places)])  # with the built-in location 1: 10001
    inputs = [{"signal": 1, "at_time": 1.0}] * 1001
    with pytest.raises(ConfigError, match="more than 1000 input signals"):
        load_cell(None, [("signals.input", inputs)])
    with pytest.raises(ConfigError, match=r"key 'signals.input\[0\].signal': must be an integer in 0 .. 999999999"):
        load_cell(None, [("signals.input", [{"signal": True, "at_time": 1.0}])])


@pytest.mark.parametrize("name", ["TO", "home", "Move", "until"])
def test_a_location_named_like_a_keyword_is_refused_naming_the_key(name: str) -> None:
    with pytest.raises(ConfigError) as caught:
        load_cell(None, [(f"locations.{name}", [450.0, 0.0, 300.0, -90.0, 0.0, 0.0])])
    assert str(caught.value) == (
        f"overrides=: key 'locations.{name}': {name.upper()} is an RRL keyword, so no program can refer to a "
        f"location of that name; rename the location (e.g. P_{name.upper()})"
    )
    assert "P_TO" in load_cell(None, [("locations.p_to", [0.0] * 6)]).locations  # a keyword inside a name is fine


def test_the_sensors_own_defaults_are_the_cells() -> None:
    from rrl.world.sensor import SensorParams

    cell = default_cell()
    assert SensorParams().channels == cell.sensor.channels == ("fy", "mx", "mz")
    assert SensorParams().cross_coupling == cell.sensor.cross_coupling == 0.002


# ------------------------------------------------------------------ writing a cell (SAVE)

_USER_CELL = """\
# job.cell.toml: the deburring task on a stiffer part   (the user's own words)
seed = 7   # a noise stream we know

[workpiece]    # measured 2026-11-30
stiffness = 4.0    # N/mm, from the press test

[locations]
# the start of the edge
start = [450.0, 0.0, 300.0, -90.0, 0.0, 0.0]   # on the surface

# the tool as mounted today
[tools.1]
mass = 2.5   # kg, with the new spindle
"""


def test_save_over_a_users_cell_keeps_its_comments_and_adds_the_taught_location(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from rrl.repl.commands import known_locations
    from rrl.repl.session import TeachSession

    monkeypatch.chdir(tmp_path)
    (tmp_path / "job.rrl").write_text("10 MOVE TO start\n")
    (tmp_path / "job.cell.toml").write_text(_USER_CELL)
    session = TeachSession("job.rrl")
    session.start()
    session.execute("JOG Z 40")
    session.execute("HERE above")
    assert session.execute("SAVE").startswith("saved job.rrl")
    text = (tmp_path / "job.cell.toml").read_text()
    assert text.startswith(_USER_CELL.split("\n# the tool as mounted today")[0])  # every line up to the new one
    # the new location after the last one, before the comment that introduces the next table
    assert re.search(r"\nABOVE = \[[-0-9., ]+\]\n\n# the tool as mounted today\n\[tools\.1\]\n", text)
    assert "mass = 2.5   # kg, with the new spindle" in text
    saved = load_cell(tmp_path / "job.cell.toml")
    assert saved.locations["ABOVE"] == pytest.approx(known_locations(session)["ABOVE"], abs=1e-6)
    assert (saved.seed, saved.workpiece.stiffness_n_per_mm, saved.tools[1].mass_kg) == (7, 4.0, 2.5)


def test_a_changed_value_is_written_in_place_and_its_comment_stays(tmp_path: Path) -> None:
    from rrl.cell import cell_toml

    path = tmp_path / "job.cell.toml"
    path.write_text(_USER_CELL)
    cell = load_cell(path, [("workpiece.stiffness", 2.5)])
    tools = {int(n): t for n, t in cell.data["tools"].items()}
    text = cell_toml(cell, dict(cell.locations), tools, tmp_path / "job.rrl")
    assert "stiffness = 2.5    # N/mm, from the press test\n" in text
    assert text.replace("stiffness = 2.5 ", "stiffness = 4.0 ") == _USER_CELL  # nothing else changed


def test_a_new_cell_holds_what_differs_from_the_built_in_one_every_tool_and_location(tmp_path: Path) -> None:
    from rrl.cell import cell_toml

    cell = load_cell(None, [("workpiece.stiffness", 4), ("locations.p", [1.5, 2, 3, 0, 0, 0])])
    tools = {int(n): t for n, t in cell.data["tools"].items()}
    text = cell_toml(cell, dict(cell.locations), tools, tmp_path / "new.rrl")
    assert tomllib.loads(text) == {
        # approach and face are written only when they are not the paper's tool's
        "tools": {"1": {k: v for k, v in default_cell().data["tools"]["1"].items() if k not in ("approach", "face")}},
        "locations": {"1": [450, 0, 300, -90, 0, 0], "P": [1.5, 2, 3, 0, 0, 0]},
        "workpiece": {"stiffness": 4},
    }
    assert text.startswith("# Cell of new.rrl, written by rrl repl SAVE")


# ------------------------------------------------------------------ the sections are the simulation's classes


def test_the_cells_sections_are_the_simulations_parameter_classes() -> None:
    from rrl.world.sensor import SensorParams
    from rrl.world.workpiece import WorkpieceParams

    cell = default_cell()
    assert isinstance(cell.sensor, SensorParams) and isinstance(cell.workpiece, WorkpieceParams)
    assert cell.sensor == SensorParams()  # the class's defaults are the built-in cell's, tool load included
    own = WorkpieceParams()
    assert (own.pose, own.stiffness_n_per_mm, own.width_mm, own.friction) == (
        cell.workpiece.pose,
        cell.workpiece.stiffness_n_per_mm,
        cell.workpiece.width_mm,
        cell.workpiece.friction,
    )
    assert own.profile.points_mm == cell.workpiece.profile.points_mm
    np.testing.assert_array_equal(cell.workpiece.frame[:3, 3], [0.45, 0.0, 0.3])  # mm in the cell, m in the frame


def test_the_sensor_carries_tool_one_and_its_weight() -> None:
    cell = load_cell(None, [("tools.1.mass", 3.5), ("tools.1.cog", [0.0, -100.0, 5.0])])
    assert (cell.sensor.tool_mass_kg, cell.sensor.tool_cog_mm) == (3.5, (0.0, -100.0, 5.0))


def test_workpiece_and_cell_agree_on_stiffness_zero() -> None:
    from rrl.world.workpiece import WorkpieceParams

    with pytest.raises(ValueError, match="workpiece stiffness must be > 0 N/mm"):
        WorkpieceParams(stiffness_n_per_mm=0.0)
    with pytest.raises(ConfigError, match=r"key 'workpiece\.stiffness': must be in 0\.001 \.\. 100000 N/mm, got 0"):
        load_cell(None, [("workpiece.stiffness", 0)])
    assert WorkpieceParams(stiffness_n_per_mm=BOUNDS["workpiece.stiffness"].low).stiffness_n_per_mm == 0.001


def test_a_value_the_ranges_let_through_but_the_simulation_refuses_names_its_layer(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from rrl.cell import Bound

    monkeypatch.setitem(BOUNDS, "workpiece.width", Bound(-10, 10_000, "mm"))  # a range too wide, on purpose
    with pytest.raises(ConfigError) as caught:
        load_cell(None, [("workpiece.width", -1.0)])
    assert str(caught.value) == (
        "overrides=: key 'workpiece': the simulated workpiece refuses this cell: workpiece width must be > 0 mm"
    )
