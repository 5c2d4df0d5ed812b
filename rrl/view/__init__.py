"""Seeing the robot: the replay page of a run (``rrl run --html``) and the teach
session's live view (``rrl repl --view``). docs/view.md says what they show and why."""
