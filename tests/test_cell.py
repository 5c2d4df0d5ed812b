"""The cell file: defaults, layering, overrides and errors that name the key and file."""

from __future__ import annotations

from pathlib import Path

import pytest

from rrl.cell import cell_for_program, cell_path_for, default_cell, load_cell, parse_override
from rrl.errors import ConfigError, UsageError


def test_default_cell_is_the_paper_task() -> None:
    cell = default_cell()
    assert cell.source == "<default cell>"
    assert "1" in cell.locations
    assert cell.tools[1].pose == (0.0, 350.0, 0.0, 0.0, 0.0, 0.0)
    assert cell.sensor.channels == ("fy", "mx", "mz")
    assert cell.workpiece.stiffness_n_per_mm == 1.0
    assert cell.force.adaptive is True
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
        ("[workpiece]\nstifness = 4\n", "workpiece.stifness", "unknown key"),
        ("[workpiece]\nstiffness = true\n", "workpiece.stiffness", "must be a number"),
        ("seed = 1.5\n", "seed", "must be an integer"),
        ("[sensor]\nchannels = ['fq']\noffset = [0]\n", "sensor.channels", "not one of"),
        ("[locations]\np = [1, 2]\n", "locations.p", "6 numbers"),
        ("[workpiece]\nstiffness = -1\n", "workpiece.stiffness", "> 0"),
        ("[[signals.input]]\nsignal = 1\n", "signals.input[0]", "exactly one of"),
        ("[force]\ndamping = 1.5\n", "force.damping", "between 0 and 1"),
    ],
)
def test_bad_values_name_the_key_and_the_file(tmp_path: Path, text: str, key: str, words: str) -> None:
    path = tmp_path / "bad.cell.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_cell(path)
    message = str(info.value)
    assert str(path) in message and f"'{key}'" in message and words in message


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
    with pytest.raises(ConfigError, match="--set"):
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
