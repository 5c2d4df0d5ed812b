"""``rrl repl``: the interactive teach session of the virtual RIKO 106 (docs/repl.md).

- :mod:`rrl.repl.session`: the engine, :class:`TeachSession` (no terminal code);
- :mod:`rrl.repl.commands`: the monitor commands (LIST, RUN, JOG, SAVE, ...);
- :mod:`rrl.repl.journal`: the autosave journal, the rescue copy, leftovers of a killed save;
- :mod:`rrl.repl.terminal`: the prompt-toolkit front end;
- :mod:`rrl.repl.cli`: the ``rrl repl`` command, and the reader for piped input.
"""

from __future__ import annotations

from rrl.repl.session import TeachSession

__all__ = ["TeachSession"]
