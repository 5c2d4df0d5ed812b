"""The controller's parts against their definitions: frame stepping, the PI law, faults."""

from __future__ import annotations

import numpy as np
import pytest

from rrl.cell import default_cell
from rrl.control.force import DIRECTION_COMPONENTS, HybridForceLaw, Selection, direction_to_twist, twist_to_direction
from rrl.control.servo import JointServos, paper_joint3
from rrl.errors import RobotFault
from rrl.lang.parser import parse_line
from rrl.sim.clock import AXIS_TICKS, MAIN_PERIOD_S, MAIN_TICKS, TICK_S
from rrl.sim.controller import Controller
from rrl.sim.frame import FrameStepper
from rrl.sim.interpreter import Interpreter


def test_clock_has_no_rounding_between_rates() -> None:
    assert pytest.approx(0.0016) == AXIS_TICKS * TICK_S and pytest.approx(0.01) == MAIN_TICKS * TICK_S
    events = [t for t in range(201) if t % AXIS_TICKS == 0 or t % MAIN_TICKS == 0]
    axis = [t for t in events if t % AXIS_TICKS == 0]
    main = [t for t in events if t % MAIN_TICKS == 0]
    assert len(axis) == 51 and len(main) == 9  # 80 ms: 50 axis and 8 main periods (+ t = 0)


def _step_by_step(servos: JointServos, start: int, q_a: np.ndarray, q_b: np.ndarray, tau: np.ndarray) -> None:
    """The axis computer and plant, one event at a time (the definition)."""
    tick, end = start, start + MAIN_TICKS
    while tick < end:
        if tick % AXIS_TICKS == 0:
            phase = (tick - start) / MAIN_TICKS
            servos.command(q_a + phase * (q_b - q_a), (q_b - q_a) / MAIN_PERIOD_S)
        nxt = min(tick + AXIS_TICKS - tick % AXIS_TICKS, end)
        servos.advance(nxt - tick, tau)
        tick = nxt


def test_frame_stepper_equals_step_by_step_stepping() -> None:
    rng = np.random.default_rng(3)
    a, b = JointServos(paper_joint3()), JointServos(paper_joint3())
    q0 = rng.uniform(-1, 1, 6)
    a.reset(q0)
    b.reset(q0)
    frames = FrameStepper(a)
    q_prev = q0.copy()
    for m in range(16):  # two full 80 ms patterns, every phase of the two rates
        q_next = q_prev + rng.uniform(-0.01, 0.01, 6)
        tau = rng.uniform(-5, 5, 6)
        frames.advance(m * MAIN_TICKS, q_prev, q_next, tau)
        _step_by_step(b, m * MAIN_TICKS, q_prev, q_next, tau)
        q_prev = q_next
        np.testing.assert_allclose(a.state_rows, b.state_rows, rtol=1e-9, atol=1e-12)


def _law(threshold: float = 1e9) -> HybridForceLaw:
    return HybridForceLaw(np.full(6, 1e-3), 0.9, np.full(6, 1.0), 0.01, threshold, 10.0)


def test_pi_law_is_equation_9_while_unlimited() -> None:
    """Without limits the increments are K (e(k) - zeta e(k-1)), eq. (9)."""
    law = _law(threshold=0.0)  # every translational direction 'in contact': contact limit only
    law.start(Selection((0, 1, 0, 0, 0, 0)), np.array([0, 50.0, 0, 0, 0, 0]))
    rng = np.random.default_rng(1)
    law.step(np.array([20.0, 0.0, 0.0]))  # contact sensed: the law takes over without a jump
    previous = 30.0
    for _ in range(50):
        measured = rng.uniform(0, 100)
        e = 50.0 - measured
        increment = law.step(np.array([measured, 0.0, 0.0]))  # FSEL 1 = channel 1
        assert increment[1] == pytest.approx(1e-3 * (e - 0.9 * previous), rel=1e-12, abs=1e-15)
        assert np.count_nonzero(increment) <= 1
        previous = e


def test_free_space_limit_and_wiring() -> None:
    """In free space the increment is the speed limit; FSEL's sign and channel are used as wired."""
    law = HybridForceLaw(np.full(6, 1e-3), 0.9, np.full(6, 0.02), 0.01, 3.0, 1.0)
    law.start(Selection((0, -2, 0, 0, 0, 0)), np.array([0, 50.0, 0, 0, 0, 0]))
    increment = law.step(np.array([0.0, -1.0, 0.0]))  # channel 2 reversed: +1 N, free space
    assert increment[1] == pytest.approx(0.02 * 0.01)
    assert law.error(np.array([0.0, -1.0, 0.0]))[1] == pytest.approx(49.0)


def test_bumpless_gain_change() -> None:
    law = _law(threshold=0.0)
    law.start(Selection((0, 1, 0, 0, 0, 0)), np.array([0, 50.0, 0, 0, 0, 0]))
    for measured in (10.0, 20.0, 30.0, 30.0):
        steady = law.step(np.array([measured, 0.0, 0.0]))[1]
    law.set_gains(np.full(6, 0.25e-3))
    after = law.step(np.array([30.0, 0.0, 0.0]))[1]
    # no jump of the offset: with the error steady, the next increment is the new gain's
    # integral action alone, K_new (1 - zeta) e, as it was K_old (1 - zeta) e before
    assert steady == pytest.approx(1e-3 * 0.1 * 20.0)
    assert after == pytest.approx(0.25e-3 * 0.1 * 20.0)


def test_directions_map_rotations_from_the_approach_axis() -> None:
    # roll turns about the tool's approach axis y, pitch about x, yaw about z
    assert DIRECTION_COMPONENTS["y"] == (0, 1, 2, 4, 3, 5)
    d = np.arange(6.0)
    assert list(direction_to_twist(d)) == [0, 1, 2, 4, 3, 5]
    assert np.array_equal(twist_to_direction(direction_to_twist(d)), d)


def _execute(text: str, controller: Controller) -> None:
    line = parse_line(text)
    assert line is not None
    Interpreter(controller).execute(line.statement)


def test_ftrack_without_fsel_is_fault_e_no_fsel() -> None:
    """The checker refuses such programs; a statement typed alone can still do it."""
    c = Controller(default_cell())
    with pytest.raises(RobotFault) as info:
        _execute("FTRACK 0 10 0 0 0 0 UNTIL TIME 1", c)
    assert info.value.code == "E_NO_FSEL"


def test_diverging_state_is_fault_e_diverged() -> None:
    c = Controller(default_cell())
    c.servos.state_rows[:, 1] = np.nan
    with pytest.raises(RobotFault) as info:
        _execute("DELAY 0.1", c)
    assert info.value.code == "E_DIVERGED"
    assert all(np.all(np.isfinite(v)) for v in c.log_arrays().values())  # nothing non-finite logged


def test_holding_after_ftrack_keeps_contact() -> None:
    """After an FTRACK the robot holds its last commanded pose: a tool in contact stays."""
    c = Controller(default_cell())
    for text in (
        "APPRO TO 1 FOR 0 -10 0",
        "CALIBRATE FS",
        "FSEL 0 1 0 0 0 0",
        "FTRACK 0 40 0 0 0 0 UNTIL TIME 2",
        "DELAY 1",
    ):
        _execute(text, c)
    log = c.log_arrays()
    held = log["t"] > log["t"][-1] - 1.0
    assert log["contact"][held].min() == 1.0
    assert log["f_contact"][held].mean() == pytest.approx(40.0, rel=0.05)


def test_calibration_zeroes_offsets_and_gravity() -> None:
    c = Controller(default_cell())
    raw_before = c.raw.copy()
    _execute("CALIBRATE FS", c)
    _execute("DELAY 0.5", c)
    log = c.log_arrays()
    late = log["t"] > log["t"][-1] - 0.4
    assert abs(raw_before[0]) > 5.0  # offset and tool weight load channel 1 before
    assert abs(log["fy"][late].mean()) < 0.5  # N: calibrated reading at rest is zero-mean


def test_jogging_away_from_a_force_limit_is_allowed() -> None:
    """After E_FORCE_LIMIT and RESET the robot is still pressed beyond the limit: moving
    away is allowed, pressing deeper is the fault again."""
    from rrl.repl.session import TeachSession

    session = TeachSession()
    for text in ("APPRO TO 1 FOR 0 -10 0", "CALIBRATE FS", "FSEL 0 1 0 0 0 0"):
        session.execute(text)
    assert "E_FORCE_LIMIT" in session.execute("FTRACK 0 280 0 0 0 0 UNTIL TIME 5")
    session.execute("RESET")
    assert "fault" not in session.execute("JOG Y -20")  # tool y points into the work
    assert session.controller.contact.normal_force_n < 250.0
    session.execute("RESET")
    assert "E_FORCE_LIMIT" in session.execute("JOG Y 40")


def test_fast_solve_seeds_from_the_last_step_and_survives_a_bad_prediction() -> None:
    from rrl.robot.kinematics import Arm
    from rrl.robot.pose import offset_in_tool, pose_error

    c = Controller(default_cell(), Arm())  # an arm of its own: the test replaces its ik_step
    tool = c.tool
    path = [offset_in_tool(c.T_cmd, [0.1 * k, 0.0, 0.05 * k, 0.0, 0.01 * k, 0.0]) for k in range(1, 6)]
    for target in path:
        c.q_cmd = c.solve(target, fast=True)
        assert np.linalg.norm(pose_error(target, c.arm.tcp(c.q_cmd, tool))) < 1e-7
    last = c.last_fast_solve
    assert last is not None and last.q is c.q_cmd and last.target is path[-1]
    # a prediction far off (a corrupted J^-1) must not change the answer, only the speed
    ik_step = c.arm.ik_step
    bad = 1e3 * np.ones((6, 6))
    c.arm.ik_step = lambda target, tool, seed: ik_step(target, tool, seed)._replace(jacobian_inverse=bad)
    c.q_cmd = c.solve(offset_in_tool(path[-1], [0.05, 0.0, 0.0, 0.0, 0.0, 0.0]), fast=True)
    c.arm.ik_step = ik_step
    assert c.last_fast_solve is not None and c.last_fast_solve.jacobian_inverse is bad
    target = offset_in_tool(path[-1], [0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    q = c.solve(target, fast=True)
    assert np.linalg.norm(pose_error(target, c.arm.tcp(q, tool))) < 1e-7
    assert np.max(np.abs(q - c.q_cmd)) < 1e-2
    # a set point from elsewhere (here a copy, as a joint move makes) is not predicted from
    seeds = []
    ik_step = c.arm.ik_step
    c.arm.ik_step = lambda target, tool, seed: seeds.append(seed.copy()) or ik_step(target, tool, seed)
    c.q_cmd = q
    c.solve(offset_in_tool(target, [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]), fast=True)
    assert not np.array_equal(seeds[-1], q)  # predicted
    c.q_cmd = c.q_cmd.copy()
    c.solve(offset_in_tool(target, [0.2, 0.0, 0.0, 0.0, 0.0, 0.0]), fast=True)
    np.testing.assert_array_equal(seeds[-1], c.q_cmd)  # the plain seed


def test_restarted_keeps_the_robots_settings_and_starts_clock_and_calibration_afresh() -> None:
    class Watched(Controller):
        pass

    c = Watched(default_cell())
    interpreter = Interpreter(c)
    for text in ("SPEED = 40", "TCP 2 = 0 300 0 0 0 0", "APPRO TO 1 FOR 0 -30 0", "CALIBRATE FS", "SIGNAL 2", "HERE 7"):
        interpreter.execute(parse_line(text).statement)
    assert c.calibrated and c.time_s > 0.0
    new = c.restarted()
    assert type(new) is Watched and new.arm is c.arm
    np.testing.assert_allclose(new.servos.q, c.servos.q, atol=1e-12)  # holds where it stopped
    np.testing.assert_allclose(new.T_act, c.T_act, atol=1e-12)
    assert new.tool_number == 2 and np.array_equal(new.tool, c.tool)
    assert new.speed_percent == 40.0 and new.outputs == {2: True}
    assert set(new.locations) == set(c.locations) and new.locations["7"] is not c.locations["7"]
    assert new.time_s == 0.0 and not new.calibrated and len(new.log_rows) == 0
    np.testing.assert_array_equal(new.home_q, c.home_q)  # HOME stays the cell's home


def test_restarted_in_contact_with_another_tool_starts_with_that_tools_contact() -> None:
    """A controller restarted while the program's tool 2 presses on the work starts with
    the contact at tool 2's TCP (the sensor and the joint torques in that state), not at
    the cell's tool 1, whose TCP here is 18 mm above the surface."""
    c = Controller(default_cell())
    interpreter = Interpreter(c)
    for text in ("TCP 2 = 0 370 0 0 0 0", "APPRO TO 1 FOR 0 2 0"):  # 2 mm into the work
        interpreter.execute(parse_line(text).statement)
    assert c.contact.in_contact and c.contact.normal_force_n > 1.0
    new = c.restarted()
    assert new.contact.in_contact
    assert new.contact.normal_force_n == pytest.approx(c.contact.normal_force_n, rel=0.02)
    np.testing.assert_allclose(new.T_act, c.T_act, atol=1e-9)


def _log_row(i: int) -> tuple:
    T = np.eye(4)
    T[0, 3] = i * 1e-3
    return (i * MAIN_TICKS, 1, 1, T, np.full(6, float(i)), np.array([float(i), 0.0, 0.0]), float(i), True, np.zeros(6))


def test_log_store_is_bounded_and_covers_the_whole_run() -> None:
    import tracemalloc

    from rrl.sim.log import LogStore

    def fill(samples: int) -> tuple[LogStore, int]:
        store = LogStore(3, max_rows=2_048, chunk_rows=256)
        tracemalloc.start()
        for i in range(samples):
            store.append(_log_row(i))
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        return store, peak

    short, peak_short = fill(20_000)
    long, peak_long = fill(80_000)  # four times the run
    for store, samples in ((short, 20_000), (long, 80_000)):
        rows = store.array()
        assert len(rows) <= 2_048 and len(store) == len(rows)
        ticks = rows[:, 0] / MAIN_TICKS
        assert ticks[0] == 0 and samples - 1 - ticks[-1] < store.interval  # start to end
        assert np.all(np.diff(ticks) == store.interval)  # evenly spaced, 10 ms x 2^k
        np.testing.assert_array_equal(rows[:, 15], ticks)  # the row is the sample's own
    assert long.interval == 4 * short.interval
    # memory is the store's bound, not the run's length: while it packs, two copies of its
    # 2048 + 256 rows of `width` floats, and 256 pending rows of references
    bound = 2 * (2_048 + 256) * long.width * 8 + 256 * 2_000
    assert peak_long < 1.3 * peak_short and peak_long < bound


def test_long_delay_logs_the_whole_run_within_the_bound(monkeypatch: pytest.MonkeyPatch) -> None:
    from rrl.sim.log import LogStore

    monkeypatch.setattr(LogStore, "MAX_ROWS", 512)
    monkeypatch.setattr(LogStore, "CHUNK_ROWS", 128)
    c = Controller(default_cell())
    _execute("DELAY 30", c)  # 3000 samples
    log = c.log_arrays()
    assert len(log["t"]) <= 512 and c.log_rows.interval == 8
    assert log["t"][0] == pytest.approx(0.01) and log["t"][-1] == pytest.approx(30.0, abs=8 * 0.01)
    assert np.allclose(np.diff(log["t"]), 0.08)


def test_a_force_loop_the_designer_cannot_place_is_the_cells_error_naming_the_force_keys() -> None:
    import dataclasses

    from rrl.errors import ConfigError

    cell = default_cell()
    # damping 1.0 is outside rrl.cell's range; built directly, it reaches the designer
    cell = dataclasses.replace(cell, force=dataclasses.replace(cell.force, damping=1.0))
    with pytest.raises(ConfigError) as caught:
        Controller(cell)
    message = str(caught.value)
    assert "key 'force'" in message and "the force loop cannot be designed for this cell" in message
    assert "damping must lie in (0, 1), got 1.0" in message
    assert "force.design_stiffness, force.damping, force.pi_zero" in message
    assert caught.value.exit_code == 1


def test_watch_calls_back_after_every_10_ms_step_until_unwatched() -> None:
    from rrl.sim import motions

    c = Controller(default_cell())
    seen: list[float] = []
    c.watch(lambda controller: seen.append(controller.time_s))
    c.run(motions.Hold(0.1))
    assert seen == pytest.approx([MAIN_PERIOD_S * k for k in range(1, 11)], abs=1e-12)
    c.watch(None)
    c.run(motions.Hold(0.1))
    assert len(seen) == 10


def test_restarted_is_a_fresh_controller_with_a_copy_of_the_program_state() -> None:
    c = Controller(default_cell())
    interpreter = Interpreter(c)
    for text in ("MAXSP = 120 30", "FSEL 0 1 0 0 0 0", "SIGNAL 3", "POINT 9 = 500 0 300 0 0 0"):
        interpreter.execute(parse_line(text).statement)
    new = c.restarted()
    assert new.program is not c.program and new.program.locations is not c.program.locations
    assert (new.max_speed_mm_s, new.max_speed_deg_s) == (120.0, 30.0)
    assert new.selection is c.selection and new.outputs == {3: True}
    new.program.outputs[3] = False  # the old controller's state is its own
    assert c.outputs == {3: True}


def test_put_location_sets_and_forgets_a_program_location() -> None:
    c = Controller(default_cell())
    pose = np.eye(4)
    c.put_location("P9", pose)
    assert c.locations["P9"] is pose and c.program.locations["P9"] is pose
    c.put_location("P9", None)
    assert "P9" not in c.locations
    c.put_location("P9", None)  # forgetting an unknown location is no error
    assert "P9" not in c.locations


@pytest.mark.parametrize(
    "change, code, words",
    [
        (lambda q, limits: q.__setitem__(2, np.nan), "E_DIVERGED", "the commanded joint set point is not finite"),
        (lambda q, limits: q.__setitem__(1, limits.upper_rad[1] + 1e-6), "E_JOINT_LIMIT", "joint 2 would reach"),
        (lambda q, limits: q.__setitem__(0, limits.lower_rad[0] - 1e-6), "E_JOINT_LIMIT", "joint 1 would reach"),
        (lambda q, limits: q.__setitem__(5, q[5] + 1.01 * limits.velocity_rad_s[5] * MAIN_PERIOD_S), "E_SPEED_LIMIT",
         "joint 6 would move at"),
        (lambda q, limits: q.__setitem__(3, q[3] - 1.01 * limits.velocity_rad_s[3] * MAIN_PERIOD_S), "E_SPEED_LIMIT",
         "joint 4 would move at"),
    ],
)  # fmt: skip
def test_a_set_point_past_a_joint_check_is_refused_with_its_fault(change, code: str, words: str) -> None:
    """The end of a main-CPU period checks the new set point in one pass over the joints;
    each kind of bad set point still gets its own fault, and a joint exactly at its
    speed limit passes (a joint move at 100 %)."""
    c = Controller(default_cell())
    c.q_cmd = np.array(c._previous_setpoint) + c.arm.limits.velocity_rad_s * MAIN_PERIOD_S  # at the limit
    c._main_cpu_end()
    q = c.q_cmd.copy()
    change(q, c.arm.limits)
    c.q_cmd = q
    with pytest.raises(RobotFault) as info:
        c._main_cpu_end()
    assert info.value.code == code and words in info.value.message
