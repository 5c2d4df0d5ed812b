"""Location expressions and components (issue 12, items 2 and 3): HERE, SHIFT, a:b,
INVERSE and DX DY DZ ROLL PITCH YAW -- parsing, checking, and running against geometry."""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rrl_text import check_messages, one, syntax_errors  # tests/rrl_text.py

from rrl.cell import default_cell
from rrl.errors import RobotFault, Source, Span
from rrl.lang import ast, parse
from rrl.lang.parser import MAX_DEPTH
from rrl.repl.session import TeachSession
from rrl.robot.pose import matrix_to_pose, pose_to_matrix
from rrl.sim.controller import Controller
from rrl.sim.interpreter import PRINT_ARROW, Interpreter
from rrl.sim.run import run_text

ROOT = Path(__file__).resolve().parents[1]
MM_TOL = 1e-9  # mm
DEG_TOL = 1e-9  # deg


def printed(text: str) -> list[str]:
    result = run_text(text)
    assert result.ok, result.faults
    return [row.split(PRINT_ARROW)[1] for row in result.trace if PRINT_ARROW in row]


# ---------------------------------------------------------------- parsing


def test_every_statement_that_reads_a_location_takes_a_location_expression() -> None:
    move = one("MOVE TO part:p1")
    assert isinstance(move, ast.Move) and isinstance(move.target, ast.Compound)
    assert move.target.frame.name == "PART" and move.target.relative.name == "P1"  # type: ignore[union-attr]
    moves = one("MOVES TO SHIFT(1 BY 0, 0, -5)")
    assert isinstance(moves, ast.Move) and moves.straight and isinstance(moves.target, ast.Shift)
    appro = one("APPRO TO a:b FOR 0 -10 0")
    assert isinstance(appro, ast.Appro) and isinstance(appro.target, ast.Compound) and len(appro.offset) == 3
    point = one("POINT rel = INVERSE(frame):p")
    assert isinstance(point, ast.Point) and point.pose is None and isinstance(point.copy_of, ast.Compound)
    assert isinstance(point.copy_of.frame, ast.Inverse)
    here = one("POINT now = HERE")
    assert isinstance(here, ast.Point) and isinstance(here.copy_of, ast.CurrentPose)
    assert one("HERE p") == ast.Here(ast.LocationRef("P", Span(1, 6, 1, 7)), Span(1, 1, 1, 7))  # still the statement


def test_a_compound_chain_groups_left_to_right_and_parentheses_group_a_compound() -> None:
    chain = one("MOVE TO a:b:c")
    assert isinstance(chain, ast.Move) and isinstance(chain.target, ast.Compound)
    assert isinstance(chain.target.frame, ast.Compound) and chain.target.relative.name == "C"  # type: ignore[union-attr]
    grouped = one("MOVE TO a:(b:c)")
    assert isinstance(grouped, ast.Move) and isinstance(grouped.target, ast.Compound)
    assert isinstance(grouped.target.relative, ast.Compound)
    for grouped_form in ("MOVE TO (HERE)", "MOVE TO ((a:b))", "MOVE TO (SHIFT(a BY 1, 2, 3)):(INVERSE(b))"):
        assert isinstance(one(grouped_form), ast.Move)
    spaced = one("MOVE TO a : b")
    assert isinstance(spaced, ast.Move) and isinstance(spaced.target, ast.Compound)


def test_shift_offsets_are_expressions_separated_by_commas() -> None:
    shift = one("MOVE TO SHIFT(p BY n * 40, -2, (3))")
    assert isinstance(shift, ast.Move) and isinstance(shift.target, ast.Shift)
    dx, dy, dz = shift.target.offset
    assert isinstance(dx, ast.Binary) and dx.op == "*"
    assert dy == ast.Number(-2.0, dy.span) and dz == ast.Number(3.0, dz.span)


def test_components_are_values_in_expressions_and_in_argument_lists() -> None:
    assign = one("z = DZ(p) - 5")
    assert isinstance(assign, ast.Assign) and isinstance(assign.value, ast.Binary)
    assert assign.value.left == ast.Component("DZ", ast.LocationRef("P", Span(1, 8, 1, 9)), Span(1, 5, 1, 10))
    appro = one("APPRO TO 1 FOR 0 DZ(p) (DZ(p) - 5)")
    assert isinstance(appro, ast.Appro) and isinstance(appro.offset[1], ast.Component)
    assert isinstance(appro.offset[2], ast.Binary)
    signed = one("APPRO TO 1 FOR 0 -DZ(p) 0")
    assert isinstance(signed, ast.Appro) and isinstance(signed.offset[1], ast.Negate)
    assert [c.name for c in (one(f"x = {n}(HERE)").value for n in ast.COMPONENTS)] == list(ast.COMPONENTS)  # type: ignore[union-attr]


def test_component_names_stay_variable_names_unless_a_parenthesis_follows_at_once() -> None:
    assert one("dx = 5") == ast.Assign("DX", ast.Number(5.0, Span(1, 6, 1, 7)), Span(1, 1, 1, 7))
    three = one("APPRO TO 1 FOR dx (dy) yaw")
    assert isinstance(three, ast.Appro)
    assert [type(v) for v in three.offset] == [ast.Variable, ast.Variable, ast.Variable]
    assert syntax_errors("x = DX (p)") == [
        ("unexpected '(': a function is written without a blank before '('", "write DX(p), not DX (p)", 8)
    ]


def test_shift_by_and_inverse_are_keywords() -> None:
    for word in ("shift", "by", "inverse"):
        assert syntax_errors(f"{word} = 1")[0][0] == f"'{word}' cannot start a statement"


@pytest.mark.parametrize(
    ("text", "message", "column"),
    [
        ("POINT q = SHIFT(p BY 1, 2)", "SHIFT takes 3 offsets (dx, dy, dz in mm), got 2", 22),
        ("POINT q = SHIFT(p 1 2 3)", "SHIFT needs BY between the location and its offsets", 11),
        ("POINT q = SHIFT(p BY 1 2 3)", "SHIFT's offsets are separated by commas", 24),
        ("MOVE TO a:", "unexpected end of line, expected a location after ':'", 11),
        ("x = DX()", "DX takes one location, got 0 values", 7),
        ("x = DX(p q)", "DX takes one location, got 2 values", 8),
        ("x = DX(3 + 4)", "DX(...) takes a location, not arithmetic: "
         "a name, a number, HERE, SHIFT(p BY dx, dy, dz), a:b or INVERSE(p)", 10),
        ("x = DX((3 + 4))", "DX: a location is named by a number or a name, got '(3 + 4)'", 8),
        ("x = INVERSE(p)", "INVERSE is a location, not a value", 5),
        ("MOVE TO 1.5:p", "a location is named by a number or a name, got '1.5'", 9),
        ("MOVE TO DX(p)", "MOVE TO: a location is named by a number or a name, got 'DX(p)'", 9),
        ("POINT q = 1 2 3 a:b 5 6", "POINT: 'a:b' is a location, not a value", 17),
        ("MOVE TO a b:c", "MOVE TO takes one location, got 2 values", 9),
        ("x = DX(p", "unexpected end of line: DX(...) is not closed", 9),
        ("x = DX(p, q)", "unexpected ',': DX(...) takes one location", 9),
        ("MOVE TO SHIFT 1", "unexpected '1', expected '('", 15),
    ],
)  # fmt: skip
def test_a_location_form_of_the_wrong_shape_is_an_error_at_it(text: str, message: str, column: int) -> None:
    (error,) = syntax_errors(text)
    assert (error[0], error[2]) == (message, column)
    assert error[1] is not None or "got '" in message  # every shape error says what to write


# ---------------------------------------------------------------- checking


def test_every_location_a_statement_reads_must_be_defined_on_every_path() -> None:
    assert check_messages("POINT a = 1 2 3 0 0 0\nMOVE TO a:b") == ["location b is used but never defined"]
    assert check_messages("x = DZ(q)\nPOINT q = HERE") == ["location q is used before it is defined"]
    assert check_messages("PRINT DX(SHIFT(INVERSE(f):g BY 1, 2, 3))", locations=("F",)) == [
        "location g is used but never defined"
    ]
    assert check_messages("MOVE TO HERE\nPOINT h = HERE\nPRINT DX(h), YAW(HERE)") == []


def test_a_location_and_a_variable_of_one_name_are_reported_apart() -> None:
    assert sorted(check_messages("PRINT DX(p) + p")) == [
        "location p is used but never defined",
        "variable p is used but never given a value",
    ]


def test_shift_offsets_are_values_checked_as_appro_offsets() -> None:
    assert check_messages("MOVE TO SHIFT(1 BY 0, n, 0)", locations=("1",)) == [
        "variable n is used but never given a value"
    ]
    (message,) = check_messages("MOVE TO SHIFT(1 BY 2e5, 0, 0)", locations=("1",))
    assert message.startswith("SHIFT offset dx 200000 mm is out of range: it must lie between -100000 and 100000 mm")
    assert check_messages("x = DZ(SHIFT(1 BY 0, 0, 1 / 0))", locations=("1",)) == ["division by zero: 1 / 0"]


# ---------------------------------------------------------------- running: geometry

poses = st.tuples(
    st.floats(-600, 600), st.floats(-600, 600), st.floats(-600, 600),
    st.floats(-179, 179), st.floats(-80, 80), st.floats(-179, 179),
)  # fmt: skip


@functools.cache
def _robot() -> Interpreter:
    """One interpreter for the geometry tests: POINT takes no robot time, and every test
    defines the locations it reads (building a controller per example would cost more
    than the examples)."""
    return Interpreter(Controller(default_cell()))


def _interpreter(**locations: tuple[float, ...]) -> Interpreter:
    interpreter = _robot()
    for name, pose in locations.items():
        interpreter.execute(one(f"POINT {name} = " + " ".join(repr(v) for v in pose)))
    return interpreter


def _components(interpreter: Interpreter, location: str) -> np.ndarray:
    return np.array([interpreter.value(one(f"x = {n}({location})").value) for n in ast.COMPONENTS])  # type: ignore[union-attr]


def _pose_of(interpreter: Interpreter, location: str) -> np.ndarray:
    interpreter.execute(one(f"POINT result_ = {location}"))
    return interpreter.c.locations["RESULT_"]


def _same_pose(a: np.ndarray, b: np.ndarray) -> None:
    assert np.abs(a[:3, 3] - b[:3, 3]).max() <= MM_TOL * 1e-3  # m
    assert np.abs(a[:3, :3] - b[:3, :3]).max() <= 1e-12


@settings(max_examples=25, deadline=None)
@given(poses, st.tuples(st.floats(-500, 500), st.floats(-500, 500), st.floats(-500, 500)))
def test_shift_moves_a_location_by_its_offsets_along_the_base_axes_and_keeps_its_orientation(
    pose: tuple[float, ...], offset: tuple[float, float, float]
) -> None:
    interpreter = _interpreter(p=pose)
    shifted = "SHIFT(p BY " + ", ".join(repr(v) for v in offset) + ")"
    before, after = _components(interpreter, "p"), _components(interpreter, shifted)
    assert np.allclose(after[:3] - before[:3], offset, rtol=0, atol=1e-9)
    assert np.allclose(after[3:], before[3:], rtol=0, atol=DEG_TOL)


@settings(max_examples=25, deadline=None)
@given(poses)
def test_the_components_of_a_point_are_the_six_numbers_it_was_written_with(pose: tuple[float, ...]) -> None:
    interpreter = _interpreter(p=pose)
    assert np.allclose(_components(interpreter, "p"), pose, rtol=0, atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(poses, poses)
def test_a_location_composed_with_its_inverse_is_the_identity_and_inverse_undoes_a_frame(
    frame: tuple[float, ...], point: tuple[float, ...]
) -> None:
    interpreter = _interpreter(f=frame, p=point)
    for identity in ("f:INVERSE(f)", "INVERSE(f):f"):
        values = _components(interpreter, identity)
        assert np.abs(values[:3]).max() <= MM_TOL and np.abs(values[3:]).max() <= DEG_TOL
    back = _pose_of(interpreter, "INVERSE(f):(f:p)")
    assert np.allclose(matrix_to_pose(back), point, rtol=0, atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(poses, poses)
def test_a_compound_is_the_product_of_the_two_transformations(
    frame: tuple[float, ...], point: tuple[float, ...]
) -> None:
    interpreter = _interpreter(f=frame, p=point)
    expected = pose_to_matrix(frame) @ pose_to_matrix(point)
    _same_pose(_pose_of(interpreter, "f:p"), expected)


def test_a_pattern_taught_in_a_frame_turns_with_the_frame() -> None:
    # the same pattern (three points 40 mm apart along the frame's x) in a frame and in
    # that frame turned by 90 deg about z: each point's offset from the frame turns too
    part, turned = (450.0, 0.0, 300.0, 0.0, 0.0, 0.0), (450.0, 0.0, 300.0, 0.0, 0.0, 90.0)
    interpreter = _interpreter(part=part, turned=turned, first=(0.0, 10.0, 0.0, -90.0, 0.0, 0.0))
    for k in range(3):
        pattern = f"SHIFT(first BY {40 * k}, 0, 0)"
        a = _components(interpreter, f"part:{pattern}") - np.array(part)
        b = _components(interpreter, f"turned:{pattern}") - np.array(turned)
        assert np.allclose(a[:3], (40.0 * k, 10.0, 0.0), rtol=0, atol=1e-9)
        assert np.allclose(b[:3], (-a[1], a[0], a[2]), rtol=0, atol=1e-9)  # Rz(90) (x, y, z) = (-y, x, z)
        # the tool's approach axis (its y) points down in both; turned, its x turns with the part
        R = _pose_of(interpreter, f"turned:{pattern}")[:3, :3]
        assert np.allclose(R[:, 1], (0.0, 0.0, -1.0), atol=1e-12) and np.allclose(R[:, 0], (0.0, 1.0, 0.0), atol=1e-12)


def test_here_after_a_move_is_the_target_and_here_p_records_the_same_pose() -> None:
    shown = printed(
        "POINT t = 500 40 350 -90 0 0\nMOVE TO t\nDELAY 1\nHERE h\n"
        "PRINT DX(HERE) - DX(t), DY(HERE) - DY(t), DZ(HERE) - DZ(t), ROLL(HERE) - ROLL(t), YAW(HERE) - YAW(t)\n"
        "PRINT DX(h) - DX(HERE), DZ(h) - DZ(HERE)"
    )
    # after the servo has settled (1 s), the actual pose is the target within 1 um and 1e-4 deg
    differences = [float(v) for v in shown[0].split()]
    assert max(abs(v) for v in differences[:3]) < 1e-3 and max(abs(v) for v in differences[3:]) < 1e-4
    assert shown[1] == "0 0"


def test_components_print_without_the_rounding_of_the_matrix_products() -> None:
    assert printed("POINT f = 100 20 30 10 20 30\nPRINT DX(f:INVERSE(f)), DZ(f:INVERSE(f)), ROLL(f:INVERSE(f))") == [
        "0 0 0"
    ]


def test_a_shift_offset_computed_out_of_range_is_fault_e_program_at_it() -> None:
    result = run_text("POINT p = 450 0 300 -90 0 0\nd = 1e6\nPOINT q = SHIFT(p BY 0, d, 0)")
    assert [f.code for f in result.faults] == ["E_PROGRAM"]
    fault = result.faults[0]
    assert "SHIFT offset dy 1e+06 mm is out of range" in str(fault)
    assert fault.span is not None and (fault.span.line, fault.span.column) == (3, 25)


def test_a_point_computed_absurdly_far_is_e_program_and_one_out_of_reach_is_e_unreachable_when_moved_to() -> None:
    far = run_text("POINT p = 90000 0 0 0 0 0\nPOINT q = SHIFT(p BY 90000, 0, 0)")
    assert [f.code for f in far.faults] == ["E_PROGRAM"]
    assert "POINT x 180000 mm is out of range" in str(far.faults[0])
    away = run_text("POINT p = 450 0 300 -90 0 0\nPOINT q = SHIFT(p BY 5000, 0, 0)\nMOVE TO q")
    assert [f.code for f in away.faults] == ["E_UNREACHABLE"]
    assert away.faults[0].span is not None and away.faults[0].span.line == 3


def test_the_teach_session_computes_a_point_and_prints_its_components(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    session = TeachSession()
    session.start()
    session.execute("POINT a = 450 0 300 -90 0 0")
    shown = session.execute("POINT b = SHIFT(a BY 10, 0, -5)")
    assert shown == "B = 460.00 0.00 295.00 -90.00 0.00 0.00"
    assert session.execute("PRINT DX(b), DZ(b)").strip() == "460 295"


def test_the_pattern_press_program_carries_its_pattern_onto_a_part_moved_and_turned() -> None:
    # the part moved and turned 90 deg about z in the cell, and the program's part frame
    # taught there: the same pattern presses the part at the same four points along it
    text = (ROOT / "programs/pattern_press.rrl").read_text(encoding="utf-8")
    taught = text.replace("POINT part = 450 0 300 0 0 0", "POINT part = 400 -60 300 0 0 90")
    assert taught != text
    result = run_text(taught, overrides={"workpiece.pose": [400.0, -60.0, 300.0, 0.0, 0.0, 90.0]})
    assert result.ok and len(result.ftracks) == 4
    rows = [row for row in result.trace if "pressed at x =" in row]
    along = [float(row.split("x = ")[1].split()[0]) for row in rows]
    assert np.allclose(along, [0.0, 40.0, 80.0, 120.0], rtol=0, atol=0.01)
    # 30 N on the default part (1 N/mm) presses it about 30 mm below its top face, and
    # every press found the part (a pattern that did not turn would press beside it)
    depths = [float(row.split("z = ")[1].split()[0]) for row in rows]
    assert all(-31.0 < z < -27.0 for z in depths)
    for summary in result.ftracks:
        assert summary.settled_s is not None and abs(summary.directions[0].mean - 30.0) < 0.05 * 30.0


def test_reading_a_missing_location_in_a_component_is_fault_e_program_without_the_check() -> None:
    interpreter = Interpreter(Controller(default_cell()))
    with pytest.raises(RobotFault) as info:
        interpreter.run_program(parse(Source("t.rrl", "x = DX(nowhere)")))
    assert info.value.code == "E_PROGRAM" and "location NOWHERE is not defined" in str(info.value)
    assert math.isfinite(interpreter.c.time_s)


def test_the_example_of_docs_language_md_locations_prints_what_the_docs_say() -> None:
    section = (ROOT / "docs/language.md").read_text(encoding="utf-8").split("## Locations\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"((?:\n    [^\n]+)+)", section)
    program, trace = ("\n".join(row[4:] for row in b.strip("\n").split("\n")) for b in blocks[:2])
    assert run_text(program).trace == trace.split("\n")


def test_location_forms_count_toward_the_nesting_limit_and_a_chain_within_it_runs() -> None:
    assert syntax_errors("MOVE TO " + ":".join(["a"] * (MAX_DEPTH + 2)))[0][0] == (
        f"expression nested too deeply (more than {MAX_DEPTH} levels)"
    )
    deep = "x = DX(" + "INVERSE(" * (MAX_DEPTH - 1) + "a" + ")" * MAX_DEPTH
    chain = ":".join(["a"] * (MAX_DEPTH + 1))
    # a: 10 mm along x, turned 90 deg about z. INVERSE taken 99 times is INVERSE(a), whose
    # x is -R^T p = (0, 10, 0): DX 0. A chain of 101 a's is a^101 = a, since a^4 is the
    # identity (four quarter turns about one fixed axis).
    result = printed(f"POINT a = 10 0 0 0 0 90\n{deep}\nPOINT b = {chain}\nPRINT x, DX(b), DY(b), YAW(b)")
    assert result == ["0 10 0 90"]


def test_components_are_values_of_an_argument_list_when_the_statement_runs() -> None:
    # location 1 has the tool's y (approach) axis pointing down: -10 along tool y is 10 mm up
    shown = printed(
        "POINT top = SHIFT(1 BY 0, 0, 10)\nAPPRO TO 1 FOR 0 (DZ(1) - DZ(top)) 0\nDELAY 1\nPRINT DZ(HERE) - DZ(top)"
    )
    assert abs(float(shown[0])) < 1e-3  # mm, the servo settled


def test_help_answers_the_location_forms_and_functions_with_their_chapters(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    session = TeachSession()
    session.start()
    locations = session.execute("HELP shift")
    assert locations.startswith("Locations\n") and "SHIFT(p BY dx, dy, dz)" in locations
    assert session.execute("HELP INVERSE") == locations
    functions = session.execute("HELP yaw")
    assert functions.startswith("Functions\n") and "DX(p), DY(p), DZ(p) (mm)" in functions
    assert "Conventions chosen" not in functions  # one chapter, not the rest of the text
    assert session.execute("HELP FORCE") == functions and "FORCE(d)" in functions  # the chapter's other function
    assert "no help for 'dxx'" in session.execute("HELP dxx")
