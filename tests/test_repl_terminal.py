"""The interactive path of `rrl repl` through prompt-toolkit's pipe input: completion,
validation before a line is accepted, Ctrl-C during a motion, Ctrl-D."""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from prompt_toolkit import PromptSession
from prompt_toolkit.completion import CompleteEvent
from prompt_toolkit.document import Document
from prompt_toolkit.history import InMemoryHistory
from prompt_toolkit.input import create_pipe_input
from prompt_toolkit.output import DummyOutput

from rrl.repl.session import TeachSession
from rrl.repl.terminal import RRLCompleter, RRLLexer, RRLValidator, run_terminal

ENTER = "\r"
TAB = "\t"
CTRL_D = "\x04"


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # the journal is written to the working directory


def _started() -> TeachSession:
    session = TeachSession()
    session.start()
    return session


def _complete(session: TeachSession, text: str) -> list[str]:
    completer = RRLCompleter(session)
    return [c.text for c in completer.get_completions(Document(text, len(text)), CompleteEvent())]


def _drive(keys: str, session: TeachSession | None = None, **kwargs: object) -> tuple[TeachSession, list[str]]:
    """Run the terminal loop on typed keys; the session and what it printed."""
    printed: list[str] = []
    session = session if session is not None else _started()
    with create_pipe_input() as pipe:
        pipe.send_text(keys)
        pipe.close()  # the keys end there: a session still asking gets end of input, never waits
        run_terminal(
            None,
            None,
            input=pipe,
            output=DummyOutput(),
            history=InMemoryHistory(),
            write=printed.append,
            session=session,
            **kwargs,
        )  # type: ignore[arg-type]
    return session, printed


def test_completion_offers_statements_commands_and_locations() -> None:
    session = _started()
    session.execute("POINT start = 450 0 350 -90 0 0")
    assert {"MOVE", "MOVES"} <= set(_complete(session, "MO"))
    assert "LISTL" in _complete(session, "LIS") and "LIST" in _complete(session, "LIS")
    assert "START" in _complete(session, "MOVE TO ")
    assert _complete(session, "MOVES TO st") == ["START"]
    assert "1" in _complete(session, "APPRO TO ")  # the cell's location
    assert _complete(session, "JOG RO") == ["ROLL"]
    assert "LIST" not in _complete(session, "10 LI")  # a program line holds statements only


def test_completion_offers_file_names_after_load(tmp_path: Path) -> None:
    (tmp_path / "cycle.rrl").write_text("HOME\n")
    session = _started()
    assert _complete(session, "LOAD cy") == ["cle.rrl"]  # the rest of the file name
    assert _complete(session, "save cy") == ["cle.rrl"]


def test_completion_offers_what_can_follow_the_words_typed() -> None:
    # Issue 10.10: after 'MOVE TO 1 ' it offered TO FOR UNTIL ...; nothing can follow.
    session = _started()
    session.execute("10 HOME")
    session.execute("20 HOME")
    assert _complete(session, "MOVE TO 1 ") == []
    assert _complete(session, "MOVE ") == ["TO"]
    assert _complete(session, "MOVE TO ") == ["1"]
    assert _complete(session, "APPRO TO 1 ") == ["FOR"]
    assert _complete(session, "APPRO TO 1 FOR ") == []
    assert _complete(session, "DEPART ") == ["FOR"]
    assert _complete(session, "CALIBRATE ") == ["FS"]
    assert _complete(session, "FTRACK 1 2 3 4 5 ") == []
    assert _complete(session, "FTRACK 1 2 3 4 5 6 ") == ["UNTIL"]
    assert _complete(session, "FTRACK 1 2 3 4 5 6 UNTIL ") == ["SIG", "TIME"]
    assert _complete(session, "WAIT ") == ["SIG"]
    assert _complete(session, "IF n < 2 ") == ["THEN"]
    assert _complete(session, "IF n < 2 THEN ") == ["GOTO"]
    assert _complete(session, "30 GOTO ") == ["10", "20"]  # the program's line numbers
    assert _complete(session, "POINT p ") == ["="]
    assert _complete(session, "HOME ") == []
    assert "MOVE" in _complete(session, "HELP MO")


def test_load_completes_programs_and_directories_not_cells(tmp_path: Path) -> None:
    (tmp_path / "test.rrl").write_text("HOME\n")
    (tmp_path / "test.cell.toml").write_text("")
    (tmp_path / "tests").mkdir()
    session = _started()
    assert sorted(_complete(session, "LOAD te")) == ["st.rrl", "sts"]
    assert sorted(_complete(session, "SAVE te")) == ["st.rrl", "sts"]


def test_tab_completes_a_location_name_in_the_prompt(monkeypatch: pytest.MonkeyPatch) -> None:
    from rrl.repl import terminal

    prompts: list[PromptSession[str]] = []
    make = terminal.make_prompt
    monkeypatch.setattr(terminal, "make_prompt", lambda *a, **k: prompts.append(make(*a, **k)) or prompts[-1])
    session = _started()
    session.execute("POINT above = 450 0 400 -90 0 0")
    printed: list[str] = []

    def text_is(pipe_text: str, timeout_s: float = 5.0) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if prompts and prompts[0].default_buffer.text == pipe_text:
                return True
            time.sleep(0.02)
        return False

    with create_pipe_input() as pipe:

        def type_keys() -> None:
            # Completion while typing runs asynchronously: Tab goes in once the typed
            # text is there (again if a Tab raced the completion), Enter once it completed.
            text_is("MOVE TO ab")
            for _ in range(20):
                pipe.send_text(TAB)
                if text_is("MOVE TO ABOVE", 0.25):
                    break
            pipe.send_text(ENTER + "EXIT" + ENTER + "y" + ENTER)

        typist = threading.Thread(target=type_keys)
        pipe.send_text("MOVE TO ab")
        typist.start()
        run_terminal(
            None,
            None,
            input=pipe,
            output=DummyOutput(),
            history=InMemoryHistory(),
            write=printed.append,
            session=session,
        )
        typist.join()
    reached = [line.split()[1:4] for text in printed for line in text.splitlines() if line.startswith("at ")]
    assert reached, printed
    assert np.allclose([float(v) for v in reached[0]], [450, 0, 400], atol=0.5)


def test_validator_rejects_a_bad_line_and_reports_the_column() -> None:
    session = _started()
    validator = RRLValidator(session)
    from prompt_toolkit.validation import ValidationError

    with pytest.raises(ValidationError) as info:
        validator.validate(Document("FSEL 0 1 0 0 2"))
    assert info.value.cursor_position == 5
    assert info.value.message == "column 6: error: FSEL takes 6 values, got 5"
    with pytest.raises(ValidationError) as info:
        validator.validate(Document("30 MOVE TO"))
    assert info.value.message.startswith("column ")
    with pytest.raises(ValidationError) as info:
        validator.validate(Document("JOG Q 5"))
    assert info.value.cursor_position == 4 and "JOG axis 'Q'" in info.value.message
    validator.validate(Document("MOVE TO 1"))  # good lines pass
    validator.validate(Document("10 FSEL 0 1 0 0 2 3"))


def test_enter_on_a_bad_line_reports_it_and_gives_a_fresh_prompt() -> None:
    # Issue 10.9: Enter used to keep the bad line and the next keys landed in front of
    # it ("WHEREFTRAK 1 2 3"). Enter sends the line, the error comes back with its
    # caret, and what is typed next is a new line.
    session, printed = _drive(
        "FTRAK 1 2 3" + ENTER + "WHERE" + ENTER + "10 HOME" + ENTER + "EXIT" + ENTER + "y" + ENTER
    )
    text = "\n".join(printed)
    assert "<input>:1:1: error: 'FTRAK' is not a statement or a monitor command" in text
    assert "    1 | FTRAK 1 2 3\n      | ^^^^^" in text
    assert "joints" in text and "WHEREFTRAK" not in text  # WHERE ran as a line of its own
    assert session.buffer == {10: "HOME"}


def test_the_line_being_typed_shows_its_error_underlined_and_in_the_toolbar() -> None:
    from rrl.repl.terminal import error_message

    session = _started()
    fragments = RRLLexer(session).lex_document(Document("FSEL 0 1"))(0)
    underlined = "".join(text for style, text in fragments if "class:error" in style)
    assert underlined == "0 1"  # the span of the values, as rrl check puts its carets
    assert error_message(session, "FSEL 0 1") == "column 6: error: FSEL takes 6 values, got 2"
    assert error_message(session, "FSEL 0 1 0 0 2 3") == ""


def test_ctrl_c_during_a_long_motion_returns_to_the_prompt_with_the_robot_stopped() -> None:
    session = _started()
    session.execute("SPEED = 10")
    session.execute("POINT far = 450 200 350 -90 0 0")
    presses: list[str] = []

    def press_ctrl_c(line: str) -> None:  # the first progress report: the motion is running
        if not presses:
            presses.append(line)
            signal.raise_signal(signal.SIGINT)

    keys = "MOVE TO far" + ENTER + "WHERE" + ENTER + "EXIT" + ENTER + "y" + ENTER
    session, printed = _drive(keys, session, progress=press_ctrl_c)
    text = "\n".join(printed)
    assert presses, "the motion never reported progress"
    assert "stopped (Ctrl-C) after 1.000 s" in text
    assert "joints" in text  # the prompt came back: WHERE ran
    c = session.controller
    assert np.max(np.abs(c.servos.qdot)) < 1e-3  # at rest
    pose = c.T_act[:3, 3] * 1000
    assert abs(pose[1] - 200) > 20  # far from the target: the motion did not finish
    assert session.fault is None  # a user stop is not a fault
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_ctrl_d_quits_and_asks_about_unsaved_work() -> None:
    session, printed = _drive("HERE p" + ENTER + CTRL_D + "n" + ENTER + "EXIT" + ENTER + "y" + ENTER)
    assert session.finished
    assert any("taught locations stay in the journal" in t for t in printed)


def test_a_terminal_whose_input_ends_at_a_question_ends_the_session_keeping_the_program(tmp_path: Path) -> None:
    """The input ending while the session asks (a closed terminal, Ctrl-D at the
    question) answered nothing: the session must neither wait for an answer that cannot
    come nor throw the program away. Before, it asked again and again, for ever."""
    session, printed = _drive("10 HOME" + ENTER + "NEW" + ENTER)  # ends at the 'Discard it?' question
    text = "\n".join(printed)
    assert "the program is not saved. Discard it? -> no (the input ended)" in text
    assert "Quit without saving? -> yes (the input ended)" in text
    assert session.finished and session.buffer == {10: "HOME"}  # NEW did not discard it
    assert (tmp_path / "untitled.rescue.rrl").read_text() == "10 HOME\n"


def test_ctrl_d_at_the_quit_question_quits_keeping_the_program(tmp_path: Path) -> None:
    session, printed = _drive("10 HOME" + ENTER + CTRL_D + CTRL_D)
    assert session.finished
    assert "a copy of the program is in untitled.rescue.rrl" in "\n".join(printed)
    assert (tmp_path / "untitled.rescue.rrl").read_text() == "10 HOME\n"


def test_lexer_colours_keywords_commands_numbers_and_locations() -> None:
    session = _started()
    styles = dict((text, style) for style, text in RRLLexer(session).fragments("MOVE TO 1"))
    assert styles["MOVE"] == "class:keyword" and styles["1"] == "class:number"
    styles = dict((text, style) for style, text in RRLLexer(session).fragments("LISTL"))
    assert styles["LISTL"] == "class:command"
    frags = RRLLexer(session).fragments("10 * a comment")
    assert frags[0] == ("class:linenumber", "10") and frags[-1] == ("class:comment", "* a comment")


def test_lexer_colours_every_keyword_of_the_parser() -> None:
    """Issue 11: the terminal keeps no keyword list of its own: every word the parser
    reserves (rrl.lang.parser.KEYWORDS) is coloured as a keyword, in upper or lower case."""
    from rrl.lang.parser import KEYWORDS

    session = _started()
    for word in sorted(KEYWORDS):
        for typed in (word, word.lower()):
            styles = dict((text, style) for style, text in RRLLexer(session).fragments(f"10 {typed}"))
            assert styles[typed] == "class:keyword", typed


def test_ctrl_c_during_run_then_proceed_on_the_terminal_finishes_the_program() -> None:
    session = _started()
    for row in ("10 SPEED = 10", "20 POINT far = 450 200 350 -90 0 0", "30 MOVE TO far", "40 x = 1"):
        session.execute(row)
    pressed: list[float] = []

    def press_ctrl_c(c: object) -> None:  # a real SIGINT once the motion has run 0.5 s
        if not pressed and session.controller.time_s >= 0.5 - 1e-9:
            pressed.append(session.controller.time_s)
            signal.raise_signal(signal.SIGINT)

    session.on_tick = press_ctrl_c
    keys = "RUN" + ENTER + "WHERE" + ENTER + "PROCEED" + ENTER + "LISTR" + ENTER + "EXIT" + ENTER + "y" + ENTER
    session, printed = _drive(keys, session)
    text = "\n".join(printed)
    assert pressed == [0.5]
    assert "stopped (Ctrl-C) after 0.500 s" in text
    assert "PROCEED runs line 30 again from its beginning: MOVE TO far" in text
    assert "joints" in text  # WHERE while stopped
    assert text.count("line   30  MOVE TO far") == 2 and "robot time" in text
    assert "X = 1" in text  # the program ran to its end
    assert np.allclose(session.controller.T_act[:3, 3] * 1000, [450, 200, 350], atol=0.1)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_completion_and_colouring_know_the_debugging_commands() -> None:
    session = _started()
    session.execute("10 HOME")
    session.execute("20 x = 1")
    assert {"BREAK", "PROCEED"} <= set(_complete(session, "")) and _complete(session, "UNBR") == ["UNBREAK"]
    assert _complete(session, "BREAK ") == ["10", "20"]  # the program's line numbers
    assert _complete(session, "UNBREAK ") == ["10", "20"]
    assert _complete(session, "STEP ") == []
    for word in ("BREAK", "UNBREAK", "STEP", "PROCEED", "LISTR"):
        fragments = RRLLexer(session).lex_document(Document(f"{word}"))(0)
        assert fragments[0] == ("class:command", word)
