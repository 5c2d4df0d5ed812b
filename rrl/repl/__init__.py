"""``rrl repl``: the interactive teach session of the virtual RIKO 106 (docs/repl.md).

Imports go one way: terminal, cli -> commands -> session -> journal.

- :mod:`rrl.repl.session`: the engine, :class:`TeachSession` (no terminal code): the
  program buffer, the robot, what was taught; every change of its state is one of its
  methods. It dispatches command lines to a :class:`~rrl.repl.session.Monitor` and never
  imports the commands;
- :mod:`rrl.repl.commands`: the monitor commands (LIST, RUN, JOG, SAVE, ...): parse the
  arguments, call the session's methods; it registers its table with the session when
  imported (this package imports it, so every session has its commands);
- :mod:`rrl.repl.journal`: the autosave journal, the rescue copy, the files of a SAVE and
  the leftovers of a killed one;
- :mod:`rrl.repl.terminal`: the prompt-toolkit front end;
- :mod:`rrl.repl.cli`: the ``rrl repl`` command, and the reader for piped input.
"""

from __future__ import annotations

from rrl.repl import commands as _commands  # registers the monitor commands with every session
from rrl.repl.session import TeachSession

del _commands

__all__ = ["TeachSession"]
