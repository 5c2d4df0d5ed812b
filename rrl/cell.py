"""The cell file: the world a program runs in (TOML, schema in docs/cell.md).

A cell is read in layers: the built-in default cell (``rrl/data/default.cell.toml``),
then the user's file, then overrides: ``--set key=value`` on the command line or
``overrides=`` of the Python API. The default cell is also the schema: a key the
default does not have is unknown, and a value must have the type of the default's
value. :data:`BOUNDS` gives every number its allowed range; it is the one place those
ranges live (docs/cell.md shows them, tests/test_cell.py checks the page against it).
The tables ``tools``, ``locations`` and the array ``signals.input`` are open-ended and
checked entry by entry.

The sections are the simulation's own parameter classes: :data:`SECTIONS` maps each
section to its class (``[workpiece]`` is WorkpieceParams, ``[sensor]`` SensorParams)
and each key to its field, and one loop (``_Builder.section``) checks and fills them.
Writing a cell, the teach session's SAVE, is here too (:func:`cell_toml`, with tomlkit:
a user's file keeps its comments).

Every error is a ConfigError naming the layer the offending value came from (the
file's path, ``<default cell>``, ``--set`` or ``overrides=``), the key and what is
allowed. The tree is kept with the layer of every value so a value is blamed on the
layer that set it, not on the one read last.
"""

from __future__ import annotations

import copy
import difflib
import functools
import itertools
import math
import numbers
import re
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar, NamedTuple

import tomlkit
import tomlkit.exceptions

from rrl.control.force import APPROACH_AXES
from rrl.errors import ConfigError, RRLError, UsageError
from rrl.files import read_user_file
from rrl.lang.parser import KEYWORDS
from rrl.world.mesh import MeshFileError, MeshSurface, load_mesh_surface
from rrl.world.sensor import SensorParams
from rrl.world.workpiece import SurfaceProfile, WorkpieceParams, paper_profile

# ------------------------------------------------------------------ layers

DEFAULT_CELL_NAME = "<default cell>"
COMMAND_LINE_LAYER = "--set"
API_LAYER = "overrides="
# Later layers win; a check that involves two keys blames the later of their layers.
_RANK_DEFAULT, _RANK_FILE, _RANK_OVERRIDE = 0, 1, 2

_OPEN_TABLES = {"tools", "locations"}
_WRENCH_COMPONENTS = ("fx", "fy", "fz", "mx", "my", "mz")
_UTF8_BOM = b"\xef\xbb\xbf"

#: Deepest nesting of tables and arrays a layer may have. The deepest real value is a
#: profile point, [workpiece] -> profile -> list -> point; the bound is checked on the
#: text before TOML parses it (the parser recurses) and on every value before it is
#: walked.
MAX_NESTING = 8
#: Tool and location numbers are written as in a program: ASCII digits, at most this
#: many without leading zeros (the parser's integer literals, rrl/lang/parser.py).
MAX_NUMBER_DIGITS = 9
MAX_TOOLS = 100
MAX_LOCATIONS = 10_000
MAX_INPUTS = 1_000
MAX_PROFILE_POINTS = 10_000
#: Closest two profile points may be: two steps of the contact's height table
#: (0.05 mm, rrl/world/workpiece.py); closer detail is not represented.
MIN_PROFILE_SPACING_MM = 0.1
#: Steepest the profile may be between two points (84 deg): the flat-face contact
#: pushes along the surface normal with the spring force as its vertical part, so its
#: sideways part is slope times the spring force; a steeper flank is a wall the model
#: does not describe.
MAX_PROFILE_SLOPE = 10.0
#: numpy.random.default_rng takes any integer >= 0; the cell keeps to what a TOML
#: integer holds (64-bit signed), so every seed can be written back by SAVE.
MAX_SEED = 2**63 - 1


@dataclass(frozen=True)
class Bound:
    """The closed range ``low .. high`` of a number, in ``unit``."""

    low: float
    high: float
    unit: str = ""

    def holds(self, value: float) -> bool:
        return self.low <= value <= self.high

    def text(self) -> str:
        return f"{_number_text(self.low)} .. {_number_text(self.high)}" + (f" {self.unit}" if self.unit else "")


POSITION = Bound(-5000, 5000, "mm")  # the cell's extent: any place a RIKO 106 cell holds
ANGLE = Bound(-360, 360, "deg")
POSE_BOUNDS = (POSITION,) * 3 + (ANGLE,) * 3
PROFILE_X = Bound(-2000, 2000, "mm")
OFFSET = Bound(-100_000, 100_000, "N or Nm")  # and inside the channel's range (Builder.sensor)
PROFILE_H = Bound(-500, 500, "mm")
SIGNAL_NUMBER = Bound(0, 10**MAX_NUMBER_DIGITS - 1)

#: The allowed range of every number of the cell (list keys: of each element;
#: ``tools.N`` and ``locations.NAME`` stand for every tool and location). Physical
#: meaning and units: docs/cell.md.
BOUNDS: dict[str, Bound] = {
    "seed": Bound(0, MAX_SEED),
    "robot.home": ANGLE,
    "tools.N.pose": POSITION,  # x y z; roll pitch yaw: ANGLE (POSE_BOUNDS)
    "tools.N.mass": Bound(0, 100, "kg"),
    "tools.N.cog": POSITION,
    "tools.N.face_radius": Bound(0.1, 500, "mm"),
    "locations.NAME": POSITION,  # x y z; roll pitch yaw: ANGLE (POSE_BOUNDS)
    "workpiece.pose": POSITION,  # x y z; roll pitch yaw: ANGLE (POSE_BOUNDS)
    "workpiece.stiffness": Bound(0.001, 100_000, "N/mm"),
    "workpiece.stiffness_gradient": Bound(-100, 100, "N/mm per mm"),
    "workpiece.width": Bound(1, 10_000, "mm"),
    "workpiece.friction": Bound(0, 2),
    "sensor.offset": OFFSET,
    "sensor.noise": Bound(0, 100, "N"),
    "sensor.noise_torque": Bound(0, 10, "Nm"),
    "sensor.resolution": Bound(0, 100, "N"),
    "sensor.resolution_torque": Bound(0, 10, "Nm"),
    "sensor.range": Bound(1, 100_000, "N"),
    "sensor.range_torque": Bound(0.1, 10_000, "Nm"),
    "sensor.cross_coupling": Bound(0, 0.5),
    "sensor.filter_pole": Bound(1, 100_000, "rad/s"),
    "force.design_stiffness": Bound(0.001, 100_000, "N/mm"),
    # above 0.9 the root locus may hold no design gain: at 0.99, none for pi_zero 0.53125 or 0.6
    "force.damping": Bound(0.01, 0.9),
    "force.pi_zero": Bound(0, 0.999),
    "force.forgetting": Bound(0.01, 1),
    "force.speed_limit": Bound(0.1, 5000, "mm/s"),
    "force.speed_limit_rot": Bound(0.1, 1000, "deg/s"),
    "force.contact_threshold": Bound(0.01, 10_000, "N"),
    "force.contact_speed_limit": Bound(0.1, 10_000, "mm/s"),
    "force.max_contact_force": Bound(1, 100_000, "N"),
    "controller.calibrate_time": Bound(0.01, 60, "s"),
    "controller.max_tracking_error": Bound(0.1, 10_000, "mm"),
    "joints.coulomb_friction": Bound(0, 1000, "Nm"),
    "joints.backlash": Bound(0, 10, "deg"),
    "limits.ftrack_timeout": Bound(0.01, 86_400, "s"),
    "limits.run_time": Bound(0.01, 86_400, "s"),
    "limits.contact_lost_time": Bound(0.01, 86_400, "s"),
    "signals.input.signal": SIGNAL_NUMBER,
    "signals.input.at_time": Bound(0, 86_400, "s"),
    "signals.input.workpiece_x": PROFILE_X,
}


def bound_for(key: str) -> Bound | None:
    """The range of a dotted key as written (``tools.2.mass``, ``locations.P``)."""
    parts = key.split(".")
    if parts[0] == "tools" and len(parts) == 3:
        return BOUNDS.get(f"tools.N.{parts[2]}")
    if parts[0] == "locations" and len(parts) == 2:
        return BOUNDS["locations.NAME"]
    return BOUNDS.get(key)


class Setting(NamedTuple):
    """One override: a dotted key, its value and the layer it came from."""

    key: str
    value: Any
    layer: str


def command_line_overrides(texts: Iterable[str]) -> list[Setting]:
    """The ``--set KEY=VALUE`` options of the command line, as overrides that name
    ``--set`` in their errors (plain strings and pairs are ``overrides=`` of the API)."""
    return [Setting(*parse_override(text, COMMAND_LINE_LAYER), COMMAND_LINE_LAYER) for text in texts]


# ------------------------------------------------------------------ the typed cell
#
# The cell's sections are the classes the simulation runs on: [workpiece] is
# rrl.world.workpiece.WorkpieceParams, [sensor] is rrl.world.sensor.SensorParams (its
# tool load is the mounted tool's, [tools.1]); the other sections are the classes below.
# SECTIONS maps every key of a section to its field; _Builder.section walks it.


@dataclass(frozen=True)
class Tool:
    pose: tuple[float, ...]  # tool frame in the flange frame, mm / deg
    mass_kg: float
    cog_mm: tuple[float, float, float]  # in the tool frame
    face_radius_mm: float
    approach: str = "y"  # the tool axis the face looks along (rrl.control.force.APPROACH_AXES)
    face: str = "disc"  # TOOL_FACES: a flat disc of face_radius, or a ball of that radius


@dataclass(frozen=True)
class InputSignal:
    """An input the cell switches: at ``at_time_s`` or when the TCP passes ``workpiece_x_mm``."""

    signal: int
    on: bool
    at_time_s: float | None
    workpiece_x_mm: float | None


@dataclass(frozen=True)
class ForceConfig:
    adaptive: bool
    design_stiffness_n_per_mm: float
    damping: float
    pi_zero: float
    forgetting: float
    speed_limit_mm_s: float
    speed_limit_rot_deg_s: float
    contact_threshold_n: float
    contact_speed_limit_mm_s: float
    max_contact_force_n: float


@dataclass(frozen=True)
class ControllerConfig:
    calibrate_time_s: float
    max_tracking_error_mm: float
    fine_contact: bool  # contact and sensor filter on every plant step, not every 10 ms


@dataclass(frozen=True)
class JointsConfig:
    """Nonlinear gear effects of every joint, off (0) by default (docs/model.md, section 8)."""

    coulomb_friction_nm: float = 0.0  # Nm at the joint
    backlash_deg: float = 0.0  # total play, deg at the joint


@dataclass(frozen=True)
class LimitsConfig:
    ftrack_timeout_s: float
    run_time_s: float
    contact_lost_time_s: float = 0.2  # FTRACK without contact after having had it: E_CONTACT_LOST


#: Every section of the cell that is one object: its class and, per key of the file, the
#: field it fills (``section.key`` is the key of BOUNDS for a number).
SECTIONS: dict[str, tuple[type, tuple[tuple[str, str], ...]]] = {
    "workpiece": (WorkpieceParams, (
        ("pose", "pose"), ("profile", "profile"), ("stiffness", "stiffness_n_per_mm"),
        ("stiffness_gradient", "stiffness_gradient_n_per_mm_per_mm"), ("width", "width_mm"),
        ("friction", "friction"), ("mesh", "mesh"),
    )),
    "force": (ForceConfig, (
        ("adaptive", "adaptive"), ("design_stiffness", "design_stiffness_n_per_mm"), ("damping", "damping"),
        ("pi_zero", "pi_zero"), ("forgetting", "forgetting"), ("speed_limit", "speed_limit_mm_s"),
        ("speed_limit_rot", "speed_limit_rot_deg_s"), ("contact_threshold", "contact_threshold_n"),
        ("contact_speed_limit", "contact_speed_limit_mm_s"), ("max_contact_force", "max_contact_force_n"),
    )),
    "controller": (ControllerConfig, (
        ("calibrate_time", "calibrate_time_s"), ("max_tracking_error", "max_tracking_error_mm"),
        ("fine_contact", "fine_contact"),
    )),
    "limits": (LimitsConfig, (
        ("ftrack_timeout", "ftrack_timeout_s"), ("run_time", "run_time_s"),
        ("contact_lost_time", "contact_lost_time_s"),
    )),
    "joints": (JointsConfig, (("coulomb_friction", "coulomb_friction_nm"), ("backlash", "backlash_deg"))),
    "sensor": (SensorParams, (
        ("channels", "channels"), ("offset", "offset"), ("noise", "noise_n"), ("noise_torque", "noise_nm"),
        ("resolution", "resolution_n"), ("resolution_torque", "resolution_nm"), ("range", "range_n"),
        ("range_torque", "range_nm"), ("cross_coupling", "cross_coupling"), ("filter_pole", "filter_pole_rad_s"),
    )),
}  # fmt: skip
#: The keys of a tool table and the fields of Tool they fill.
TOOL_FIELDS = (("pose", "pose"), ("mass", "mass_kg"), ("cog", "cog_mm"), ("face_radius", "face_radius_mm"),
               ("approach", "approach"), ("face", "face"))  # fmt: skip
#: The tool faces of tools.N.face (rrl.world.workpiece.ToolFace.shape).
TOOL_FACES = ("disc", "ball")


@dataclass(frozen=True)
class Cell:
    """A validated cell. ``source`` is the file it came from, or ``<default cell>``."""

    source: str
    seed: int
    home_deg: tuple[float, ...]
    tools: Mapping[int, Tool]
    locations: Mapping[str, tuple[float, ...]]  # upper-case names / digit strings
    workpiece: WorkpieceParams
    sensor: SensorParams
    force: ForceConfig
    controller: ControllerConfig
    limits: LimitsConfig
    inputs: tuple[InputSignal, ...]
    data: Mapping[str, Any]  # the merged TOML tree, for `rrl repl` SAVE
    joints: JointsConfig = JointsConfig()


# ------------------------------------------------------------------ showing values


def _number_text(value: float) -> str:
    """A bound or a value as a user writes it: 100000, 0.001, 1e-05, -0.5."""
    if isinstance(value, int) and not isinstance(value, bool):
        if abs(value) < 10**20:
            return str(value)
        return f"{'-' if value < 0 else ''}an integer of {value.bit_length()} bits"
    if math.isfinite(value) and value == int(value) and abs(value) < 1e15:
        return str(int(value))
    return repr(float(value))


def _show(value: Any, depth: int = 0) -> str:
    """A short TOML-like rendering of a value for a message (never huge, never recursing
    more than two levels)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return _number_text(value)
    if isinstance(value, str):
        return repr(value if len(value) <= 40 else value[:40] + "...")
    if isinstance(value, list):
        if depth >= 2:
            return "[...]"
        items = [_show(v, depth + 1) for v in value[:6]]
        return "[" + ", ".join(items + (["..."] if len(value) > 6 else [])) + "]"
    if isinstance(value, dict):
        return "{...}"
    return type(value).__name__


def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "true/false"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a table"
    return type(value).__name__


# ------------------------------------------------------------------ reading layers


def _default_tree() -> dict[str, Any]:
    """The built-in cell's keys, a copy the caller may change (merging lays layers into it)."""
    return copy.deepcopy(_parsed_default_tree())


@functools.cache
def _parsed_default_tree() -> dict[str, Any]:
    # read and parsed once per process: a sweep loads a cell for every run
    text = resources.files("rrl").joinpath("data/default.cell.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


# Strings, comments and brackets of TOML text, in the order they start; the nesting of
# brackets outside strings and comments is the nesting of the values.
_TOML_TOKENS = re.compile(
    r'"""(?:\\.|[^\\])*?"""|\'\'\'.*?\'\'\'|"(?:\\.|[^"\\\n])*"|\'[^\'\n]*\'|#[^\n]*|[\[\]{}]', re.S
)


def _check_text_nesting(text: str, layer: str, key: str | None = None) -> None:
    depth = 0
    for token in _TOML_TOKENS.finditer(text):
        c = token.group()
        if c in "[{":
            depth += 1
            if depth > MAX_NESTING:
                line = text.count("\n", 0, token.start()) + 1
                where = f"line {line}: " if key is None else ""
                raise ConfigError(f"{where}tables and arrays nested deeper than {MAX_NESTING} levels; "
                                  "no cell value needs more than 4", file=layer, key=key)  # fmt: skip
        elif c in "]}":
            depth = max(depth - 1, 0)


def _read_toml(path: Path) -> dict[str, Any]:
    name = str(path)
    raw = read_user_file(path, "cell file")
    if raw.startswith(_UTF8_BOM):  # as programs: editors on Windows write one
        raw = raw[len(_UTF8_BOM) :]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not UTF-8 text (byte {exc.start})", file=name) from None
    _check_text_nesting(text, name)
    try:
        tree = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {exc}", file=name) from None
    except RecursionError:  # the text check above bounds the nesting; kept as a last guard
        raise ConfigError(f"nested deeper than {MAX_NESTING} levels", file=name) from None
    return _plain(tree, name, "")


def _plain(value: Any, layer: str, key: str, depth: int = 0) -> Any:
    """The value as plain TOML data (dict with string keys, list, str, bool, int, float),
    nested at most MAX_NESTING deep: API overrides may hold tuples, numpy numbers, or a
    list that contains itself."""
    if depth > MAX_NESTING:
        raise ConfigError(f"tables and arrays nested deeper than {MAX_NESTING} levels", file=layer, key=key or None)
    if isinstance(value, (bool, str, int, float)):
        return value
    if isinstance(value, Mapping):
        out: dict[str, Any] = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise ConfigError(f"table keys are strings, got {_show(k)}", file=layer, key=key or None)
            out[k] = _plain(v, layer, f"{key}.{k}" if key else k, depth + 1)
        return out
    if isinstance(value, (list, tuple)):
        return [_plain(v, layer, key, depth + 1) for v in value]
    if isinstance(value, numbers.Integral) and not _is_boolish(value):
        return int(value)
    if isinstance(value, numbers.Real) and not _is_boolish(value):
        return float(value)
    if _is_boolish(value):
        return bool(value)
    return value  # dates and times of TOML: refused by the type check with their name


def _is_boolish(value: Any) -> bool:
    return isinstance(value, bool) or type(value).__name__ == "bool_"  # numpy.bool_


def _same_kind(default: Any, value: Any) -> bool:
    if isinstance(default, bool) or isinstance(value, bool):
        return isinstance(default, bool) and isinstance(value, bool)
    if isinstance(default, (int, float)):
        return isinstance(value, (int, float)) and (not isinstance(default, int) or isinstance(value, int))
    return isinstance(value, type(default)) or (isinstance(default, str) and isinstance(value, list))


def _wanted(key: str, default: Any) -> str:
    if key == "workpiece.profile":
        return 'must be "paper" or a list of [x, h] points in mm'
    if key == "workpiece.mesh":
        return 'must be the name of a mesh file (STL or OBJ, mm), or "" for none'
    bound = bound_for(key)
    if isinstance(default, bool):
        return "must be true or false"
    if isinstance(default, int):
        return "must be an integer" + (f" in {bound.text()}" if bound else "")
    if isinstance(default, float):
        return "must be a number" + (f" in {bound.text()}" if bound else "")
    return f"must be {_type_name(default)}"


class _Origins:
    """The layer every value of the merged tree came from."""

    def __init__(self) -> None:
        self._of: dict[str, tuple[int, str]] = {}
        self.spelled: dict[str, str] = {}  # "locations.P" -> "locations.p" as the layer wrote it

    def as_written(self, key: str) -> str:
        head, _, rest = key.partition(".")
        name, dot, tail = rest.partition(".")
        written = self.spelled.get(f"{head}.{name}")
        return key if written is None else written + dot + tail

    def set(self, key: str, rank: int, layer: str) -> None:
        self._of[key] = (rank, layer)

    def layer(self, key: str) -> str:
        return self._of.get(key, (_RANK_DEFAULT, DEFAULT_CELL_NAME))[1]

    def latest(self, *keys: str) -> str:
        """Of several keys, the one set by the latest layer (the first on a tie)."""
        return max(keys, key=lambda k: self._of.get(k, (_RANK_DEFAULT, ""))[0])

    def note_tree(self, prefix: str, tree: Mapping[str, Any], rank: int, layer: str) -> None:
        for k, v in tree.items():
            if isinstance(v, dict):
                self.note_tree(f"{prefix}{k}.", v, rank, layer)
            else:
                self.set(f"{prefix}{k}", rank, layer)


def _tool_number(name: str, layer: str) -> int:
    digits = name.lstrip("0")
    if not (name.isascii() and name.isdigit()) or not digits or len(digits) > MAX_NUMBER_DIGITS:
        raise ConfigError(f"tools are numbered from 1 to {10**MAX_NUMBER_DIGITS - 1}, as TCP n of a program: "
                          "[tools.1], [tools.2], ...", file=layer, key=f"tools.{name}")  # fmt: skip
    return int(digits)


def _location_name(name: str, layer: str) -> str:
    """The name a program uses for the location: a number without leading zeros, or an
    identifier in upper case (programs are case-insensitive)."""
    if name.isascii() and name.isdigit():
        digits = name.lstrip("0") or "0"
        if len(digits) <= MAX_NUMBER_DIGITS:
            return digits
    elif re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        if name.upper() in KEYWORDS:  # MOVE TO TO does not parse: no program could name it
            raise ConfigError(f"{name.upper()} is an RRL keyword, so no program can refer to a location of that "
                              "name; rename the location (e.g. P_" + name.upper() + ")",
                              file=layer, key=f"locations.{name}")  # fmt: skip
        return name.upper()
    raise ConfigError(f"a location is named by a number of at most {MAX_NUMBER_DIGITS} digits or an identifier "
                      "(ASCII letters, digits and _, not starting with a digit), as in a program",
                      file=layer, key=f"locations.{name}")  # fmt: skip


def _merge_open_table(
    base: dict[str, Any], key: str, value: Any, rank: int, layer: str, origins: _Origins, template: dict[str, Any]
) -> None:
    if not isinstance(value, dict):
        raise ConfigError(f"must be a table, got {_type_name(value)}", file=layer, key=key)
    seen: dict[str, str] = {}
    for name, entry in value.items():
        canonical = str(_tool_number(name, layer)) if key == "tools" else _location_name(name, layer)
        if canonical in seen:
            raise ConfigError(f"'{seen[canonical]}' and '{name}' name the same {key[:-1]} {canonical}",
                              file=layer, key=f"{key}.{name}")  # fmt: skip
        seen[canonical] = name
        dotted = f"{key}.{canonical}"
        origins.spelled[dotted] = f"{key}.{name}"
        if key == "tools":
            if not isinstance(entry, dict):
                raise ConfigError(f"must be a table, got {_type_name(entry)}", file=layer, key=dotted)
            if canonical not in base[key]:  # a new tool: tool 1 of the built-in cell
                base[key][canonical] = copy.deepcopy(template)
            _merge(base[key][canonical], entry, rank, layer, origins, dotted + ".")
        else:
            base[key][canonical] = entry
            origins.set(dotted, rank, layer)
    limit = MAX_TOOLS if key == "tools" else MAX_LOCATIONS
    if len(base[key]) > limit:
        raise ConfigError(f"more than {limit} {key} in the cell", file=layer, key=key)


def _merge(base: dict[str, Any], layer_tree: Mapping[str, Any], rank: int, layer: str, origins: _Origins,
           prefix: str = "", template: dict[str, Any] | None = None) -> None:  # fmt: skip
    """Merge one layer into ``base`` in place, checking keys and types against ``base``."""
    for key, value in layer_tree.items():
        dotted = f"{prefix}{key}"
        if prefix == "" and key in _OPEN_TABLES:
            _merge_open_table(base, key, value, rank, layer, origins, template or {})
            continue
        if dotted == "signals.input":
            if not isinstance(value, list):
                raise ConfigError("must be an array of tables [[signals.input]]", file=layer, key=dotted)
            if len(value) > MAX_INPUTS:
                raise ConfigError(f"more than {MAX_INPUTS} input signals", file=layer, key=dotted)
            base["input"] = value  # base is the [signals] table here
            origins.set(dotted, rank, layer)
            continue
        if key not in base:
            known = ", ".join(sorted(base))
            close = difflib.get_close_matches(key, list(base), n=1)
            hint = f"did you mean '{prefix}{close[0]}'? " if close else ""
            raise ConfigError(f"unknown key; {hint}(known here: {known})", file=layer, key=dotted)
        default = base[key]
        if isinstance(default, dict):
            if not isinstance(value, dict):
                raise ConfigError(f"must be a table, got {_type_name(value)}", file=layer, key=dotted)
            _merge(default, value, rank, layer, origins, dotted + ".", template)
            continue
        if not _same_kind(default, value):
            raise ConfigError(f"{_wanted(dotted, default)}, got {_type_name(value)} ({_show(value)})",
                              file=layer, key=dotted)  # fmt: skip
        base[key] = value
        origins.set(dotted, rank, layer)


def _set_dotted(dotted: str, value: Any, layer: str) -> dict[str, Any]:
    """A one-key layer ``{a: {b: value}}`` for the override ``a.b=value``."""
    layer_tree: dict[str, Any] = {}
    node = layer_tree
    parts = dotted.split(".")
    if not all(parts):
        raise ConfigError("empty part in a dotted key", file=layer, key=dotted)
    if len(parts) > MAX_NESTING:
        raise ConfigError(f"more than {MAX_NESTING} parts; no cell key has more than 3", file=layer, key=dotted)
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = value
    return layer_tree


def parse_override(text: str, layer: str = COMMAND_LINE_LAYER) -> tuple[str, Any]:
    """``key=value`` of ``--set``: the value is read as TOML (``true``, ``4``, ``[1, 2]``),
    or as a bare string when it is not valid TOML."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        if layer == COMMAND_LINE_LAYER:
            raise UsageError(f"--set {_show(text)}: expected KEY=VALUE, e.g. --set workpiece.stiffness=4")
        raise UsageError(
            f"{layer} {_show(text)}: expected 'KEY=VALUE', e.g. 'workpiece.stiffness=4', or a (key, value) pair"
        )
    _check_text_nesting(value, layer, key)
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    except RecursionError:
        raise ConfigError(f"nested deeper than {MAX_NESTING} levels", file=layer, key=key) from None
    return key, parsed


# ------------------------------------------------------------------ typed view


class _Builder:
    """Turns the merged tree into a Cell, every error naming the key's layer."""

    def __init__(self, tree: dict[str, Any], origins: _Origins) -> None:
        self.tree = tree
        self.origins = origins

    def error(self, key: str, message: str, *, layer_of: str | None = None) -> ConfigError:
        return ConfigError(message, file=self.origins.layer(layer_of or key), key=self.origins.as_written(key))

    def number(self, key: str, value: Any, bound: Bound | None = None, *, layer_of: str | None = None) -> float:
        bound = bound or bound_for(layer_of or key)
        assert bound is not None, key
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, f"must be a number in {bound.text()}, got {_type_name(value)} ({_show(value)})",
                             layer_of=layer_of)  # fmt: skip
        if not bound.holds(value):  # NaN holds nowhere; a huge integer compares exactly
            raise self.error(key, f"must be in {bound.text()}, got {_show(value)}", layer_of=layer_of)
        return float(value)

    def integer(self, key: str, value: Any, bound: Bound, *, layer_of: str | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"must be an integer in {bound.text()}, got {_type_name(value)} ({_show(value)})",
                             layer_of=layer_of)  # fmt: skip
        if not bound.holds(value):
            raise self.error(key, f"must be in {bound.text()}, got {_show(value)}", layer_of=layer_of)
        return value

    def numbers(
        self, key: str, value: Any, bounds: tuple[Bound, ...], *, what: str = "numbers",
        names: tuple[str, ...] = (), prefix: str = "", layer_of: str | None = None,
    ) -> tuple[float, ...]:  # fmt: skip
        if not isinstance(value, list):
            raise self.error(key, f"must be a list of {len(bounds)} {what}, got {_type_name(value)} ({_show(value)})",
                             layer_of=layer_of)  # fmt: skip
        if len(value) != len(bounds):
            raise self.error(key, f"must have {len(bounds)} {what}, got {len(value)}", layer_of=layer_of)
        out = []
        for i, (v, bound) in enumerate(zip(value, bounds, strict=True)):
            name = prefix + (names[i] if names else f"element {i + 1}")
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise self.error(key, f"{name} must be a number in {bound.text()}, got {_type_name(v)} ({_show(v)})",
                                 layer_of=layer_of)  # fmt: skip
            if not bound.holds(v):
                raise self.error(key, f"{name} must be in {bound.text()}, got {_show(v)}", layer_of=layer_of)
            out.append(float(v))
        return tuple(out)

    def pose(self, key: str, value: Any) -> tuple[float, ...]:
        return self.numbers(
            key,
            value,
            POSE_BOUNDS,
            what="numbers (x y z mm, roll pitch yaw deg)",
            names=("x", "y", "z", "roll", "pitch", "yaw"),
        )

    # -- sections

    def approach(self, key: str, value: Any) -> str:
        """tools.N.approach: the tool axis the face looks along, with its sign."""
        if value not in APPROACH_AXES:
            names = ", ".join(f'"{a}"' for a in APPROACH_AXES)
            raise self.error(key, f"must be one of {names} (the tool axis the face looks along), got {_show(value)}")
        return str(value)

    def face(self, key: str, value: Any) -> str:
        """tools.N.face: the shape of the tool's face."""
        if value not in TOOL_FACES:
            names = ", ".join(f'"{f}"' for f in TOOL_FACES)
            raise self.error(key, f"must be one of {names} (a flat disc or a ball of radius face_radius), "
                                  f"got {_show(value)}")  # fmt: skip
        return str(value)

    def cog(self, key: str, value: Any) -> tuple[float, ...]:
        return self.numbers(key, value, (POSITION,) * 3, what="numbers (x y z mm)", names=("x", "y", "z"))

    def profile(self, key: str, value: Any) -> SurfaceProfile:
        if isinstance(value, str):
            if value != "paper":
                raise self.error(key, f'must be "paper" or a list of [x, h] points in mm, got {_show(value)}')
            return paper_profile()
        if not 2 <= len(value) <= MAX_PROFILE_POINTS:
            raise self.error(key, f"needs 2 to {MAX_PROFILE_POINTS} points [x, h] in mm, got {len(value)}")
        points = [
            self.numbers(key, p, (PROFILE_X, PROFILE_H), what="numbers [x, h] in mm", names=("x", "h"),
                         prefix=f"point {i}: ")
            for i, p in enumerate(value, start=1)
        ]  # fmt: skip
        for i, ((x0, h0), (x1, h1)) in enumerate(itertools.pairwise(points), start=2):
            if x1 - x0 < MIN_PROFILE_SPACING_MM:
                raise self.error(key, f"point {i}: x must increase by at least {MIN_PROFILE_SPACING_MM:g} mm "
                                      f"from point {i - 1}, got {x0:g} then {x1:g}")  # fmt: skip
            if abs(h1 - h0) > MAX_PROFILE_SLOPE * (x1 - x0):
                raise self.error(key, f"points {i - 1} to {i} rise {h1 - h0:g} mm over {x1 - x0:g} mm: steeper than "
                                      f"{MAX_PROFILE_SLOPE:g} mm per mm (84 deg), which the contact model does not "
                                      "describe; spread the step over more x")  # fmt: skip
        return SurfaceProfile.from_points(points)

    def mesh(self, key: str, value: Any) -> MeshSurface | None:
        """workpiece.mesh: "" is none; a file name is relative to the cell file that
        gives it (to the current directory for --set and overrides=)."""
        if value == "":
            return None
        for other in ("workpiece.profile", "workpiece.width"):
            if self.origins.layer(other) != DEFAULT_CELL_NAME:
                raise self.error(self.origins.latest(key, other),
                                 f"workpiece.mesh (from {self.origins.layer(key)}) and {other} (from "
                                 f"{self.origins.layer(other)}) both shape the workpiece: a mesh has its own "
                                 f"surface and extent; give one of them")  # fmt: skip
        path = _named_file(value, self.origins.layer(key))
        try:
            return load_mesh_surface(path, value)
        except UsageError as exc:
            where = " (relative to the cell file)" if path != Path(value) else ""
            raise self.error(key, f"{exc}{where}") from None
        except MeshFileError as exc:
            raise self.error(key, f"{path}: {exc}") from None

    def channels(self, key: str, channels: Any) -> tuple[str, ...]:
        if not 1 <= len(channels) <= len(_WRENCH_COMPONENTS):
            raise self.error(key, f"needs 1 to 6 channels of {', '.join(_WRENCH_COMPONENTS)}, got {len(channels)}")
        for c in channels:
            if not isinstance(c, str) or c not in _WRENCH_COMPONENTS:
                raise self.error(key, f"channel {_show(c)} is not one of {', '.join(_WRENCH_COMPONENTS)}")
        repeated = sorted({c for c in channels if channels.count(c) > 1})
        if repeated:
            raise self.error(key, f"{repeated[0]!r} is measured by two channels: each channel "
                                  "measures a different component")  # fmt: skip
        return tuple(channels)

    def offsets(self, sensor: Mapping[str, Any]) -> tuple[float, ...]:
        """sensor.offset, checked against the channels and their ranges (values of ``sensor``)."""
        channels, offsets = sensor["channels"], sensor["offset"]
        if isinstance(offsets, list) and len(offsets) != len(channels):
            key = self.origins.latest("sensor.offset", "sensor.channels")
            raise self.error(
                key,
                f"sensor.offset has {len(offsets)} numbers "
                f"(from {self.origins.layer('sensor.offset')}) for the {len(channels)} "
                f"channel{'s' if len(channels) != 1 else ''} of sensor.channels "
                f"(from {self.origins.layer('sensor.channels')}): give one offset per channel",
            )
        offset = self.numbers("sensor.offset", offsets, (OFFSET,) * len(channels))
        for i, (c, v) in enumerate(zip(channels, offset, strict=True), start=1):
            range_key, full_scale, unit = ("sensor.range", sensor["range_n"], "N") if c[0] == "f" else \
                ("sensor.range_torque", sensor["range_nm"], "Nm")  # fmt: skip
            if abs(v) >= full_scale:
                raise self.error(self.origins.latest("sensor.offset", range_key),
                                 f"the offset of channel {i} ({c}), {v:g} {unit} "
                                 f"(sensor.offset from {self.origins.layer('sensor.offset')}), is not inside its "
                                 f"range, {range_key} = {full_scale:g} {unit} (from {self.origins.layer(range_key)}): "
                                 "the channel would read full scale from the start")  # fmt: skip
        return offset

    #: Keys with a rule of their own (generic key: tools.N stands for every tool); every
    #: other number is checked against BOUNDS, every true/false by its type alone (_merge).
    RULES: ClassVar[Mapping[str, str]] = {
        "tools.N.pose": "pose", "tools.N.cog": "cog", "workpiece.pose": "pose", "workpiece.profile": "profile",
        "workpiece.mesh": "mesh", "sensor.channels": "channels", "sensor.offset": "later",
        "tools.N.approach": "approach", "tools.N.face": "face",
    }  # fmt: skip

    def value(self, key: str, value: Any, rule_key: str) -> Any:
        """One key's value, checked by its rule: as a number in its range by default."""
        rule = self.RULES.get(rule_key)
        if rule == "later":
            return value  # checked with the section's other values (offsets)
        if rule is not None:
            return getattr(self, rule)(key, value)
        if isinstance(value, bool):
            return value
        return self.number(key, value)

    def section(self, name: str, **extra: Any) -> Any:
        """The object of one section of SECTIONS, every key checked by :meth:`value`."""
        cls, fields = SECTIONS[name]
        table = self.tree[name]
        values = {field: self.value(f"{name}.{key}", table[key], f"{name}.{key}") for key, field in fields}
        if name == "sensor":
            values["offset"] = self.offsets(values)
        try:
            return cls(**values, **extra)
        except ValueError as exc:  # a value the ranges let through: BOUNDS needs tightening
            latest = self.origins.latest(*(f"{name}.{key}" for key, _ in fields))
            raise ConfigError(f"the simulated {name} refuses this cell: {exc}", file=self.origins.layer(latest),
                              key=name) from None  # fmt: skip

    def tools(self) -> dict[int, Tool]:
        return {
            int(name): Tool(**{field: self.value(f"tools.{name}.{key}", t[key], f"tools.N.{key}")
                               for key, field in TOOL_FIELDS})
            for name, t in self.tree["tools"].items()
        }  # fmt: skip

    def input_signal(self, index: int, entry: Any) -> InputSignal:
        key = f"signals.input[{index}]"
        layer = "signals.input"
        if not isinstance(entry, dict):
            raise self.error(key, "must be a table with 'signal' and 'at_time' or 'workpiece_x'", layer_of=layer)
        unknown = set(entry) - {"signal", "on", "at_time", "workpiece_x"}
        if unknown:
            raise self.error(key, f"unknown key {sorted(unknown)[0]!r} (known: signal, on, at_time, workpiece_x)",
                             layer_of=layer)  # fmt: skip
        if "signal" not in entry:
            raise self.error(key, "needs 'signal', the input number", layer_of=layer)
        signal = self.integer(f"{key}.signal", entry["signal"], SIGNAL_NUMBER, layer_of=layer)
        on = entry.get("on", True)
        if not isinstance(on, bool):
            raise self.error(f"{key}.on", "must be true or false", layer_of=layer)
        at_time = entry.get("at_time")
        at_x = entry.get("workpiece_x")
        if (at_time is None) == (at_x is None):
            raise self.error(key, "give exactly one of 'at_time' (s) or 'workpiece_x' (mm)", layer_of=layer)
        return InputSignal(
            signal=signal,
            on=on,
            at_time_s=None if at_time is None else self.number(
                f"{key}.at_time", at_time, BOUNDS["signals.input.at_time"], layer_of=layer),
            workpiece_x_mm=None if at_x is None else self.number(
                f"{key}.workpiece_x", at_x, BOUNDS["signals.input.workpiece_x"], layer_of=layer),
        )  # fmt: skip

    def build(self, source: str) -> Cell:
        tree = self.tree
        seed = self.integer("seed", tree["seed"], BOUNDS["seed"])
        tools = self.tools()
        locations = {name: self.pose(f"locations.{name}", v) for name, v in tree["locations"].items()}
        sections = {name: self.section(name) for name in SECTIONS if name != "sensor"}
        inputs = tuple(self.input_signal(i, e) for i, e in enumerate(tree.get("signals", {}).get("input", [])))
        home = self.numbers("robot.home", tree["robot"]["home"], (ANGLE,) * 6)
        # the sensor carries the mounted tool, tool 1: its weight loads the channels
        sensor = self.section("sensor", tool_mass_kg=tools[1].mass_kg, tool_cog_mm=tools[1].cog_mm)
        return Cell(
            source=source,
            seed=seed,
            home_deg=home,
            tools=tools,
            locations=locations,
            sensor=sensor,
            inputs=inputs,
            data=tree,
            **sections,
        )


# ------------------------------------------------------------------ public


def default_cell() -> Cell:
    """The built-in cell: the paper's deburring task."""
    return load_cell()


Override = str | tuple[str, Any] | Setting


def load_cell(path: str | Path | None = None, overrides: Iterable[Override] | Mapping[str, Any] = ()) -> Cell:
    """The default cell, overlaid with the file at ``path`` (if any), then ``overrides``:
    :class:`Setting` (the layer named in it, ``--set`` from :func:`command_line_overrides`),
    or ``"key=value"`` strings and ``(key, value)`` pairs, which are ``overrides=`` of the
    Python API.

    The one way a cell is read: ``rrl check``, ``rrl run``, ``rrl repl`` and ``rrl.run``
    all come here (through :func:`cell_for_program`). Raises ConfigError (exit 1) for a
    bad value, naming its layer, key and allowed range; UsageError (exit 2) for a file
    that cannot be read."""
    tree, origins = _layered_tree(path, overrides)
    return _Builder(tree, origins).build(DEFAULT_CELL_NAME if path is None else str(path))


def _layered_tree(
    path: str | Path | None, overrides: Iterable[Override] | Mapping[str, Any]
) -> tuple[dict[str, Any], _Origins]:
    """The layers of :func:`load_cell` merged into one tree of plain values, and which
    layer gave each key; nothing built or range-checked yet."""
    tree = _default_tree()
    origins = _Origins()
    origins.note_tree("", tree, _RANK_DEFAULT, DEFAULT_CELL_NAME)
    template = copy.deepcopy(tree["tools"]["1"])
    if path is not None:
        _merge(tree, _read_toml(Path(path)), _RANK_FILE, str(path), origins, template=template)
    items = list(overrides.items()) if isinstance(overrides, Mapping) else overrides
    for item in items:
        if isinstance(item, Setting):
            key, value, layer = item
        elif isinstance(item, str):
            key, value = parse_override(item, API_LAYER)
            layer = API_LAYER
        elif isinstance(item, (tuple, list)) and len(item) == 2 and isinstance(item[0], str):
            (key, value), layer = item, API_LAYER
        else:
            raise UsageError(f"{API_LAYER} {_show(item)}: an override is 'KEY=VALUE' or a (key, value) pair "
                             "with a dotted key, e.g. ('workpiece.stiffness', 4)")  # fmt: skip
        plain = _plain(value, layer, key)
        _merge(tree, _set_dotted(key, plain, layer), _RANK_OVERRIDE, layer, origins, template=template)
    return tree, origins


def cell_path_for(program: str | Path | None, cell: str | Path | None = None) -> Path | None:
    """The cell a program runs in: ``--cell`` if given, else ``P.cell.toml`` beside ``P.rrl``."""
    if cell is not None:
        return Path(cell)
    if program is None:
        return None
    p = Path(program)
    beside = p.with_name(p.name[: -len(p.suffix)] + ".cell.toml" if p.suffix else p.name + ".cell.toml")
    return beside if beside.is_file() else None


def cell_for_program(
    program: str | Path | None, cell: str | Path | None = None, overrides: Iterable[Override] | Mapping[str, Any] = ()
) -> Cell:
    """The cell ``rrl check`` and ``rrl run`` use for ``program``: :func:`cell_path_for`,
    read by :func:`load_cell`. Callers make no checks of their own on the path, so both
    commands say the same about a missing file, a directory or /dev/null."""
    return load_cell(cell_path_for(program, cell), overrides)


# ------------------------------------------------------------------ writing a cell (SAVE)

#: Decimals a taught location keeps in the cell file: those of a pose in a program
#: (rrl/repl/session.py, exact_number): 1 um and 1 udeg, below the robot's repeatability.
LOCATION_DECIMALS = 6


def _pose_number(value: float) -> str:
    text = f"{round(float(value), LOCATION_DECIMALS) + 0.0:.{LOCATION_DECIMALS}f}".rstrip("0").rstrip(".")
    return "0" if text in ("", "-0") else text


def _pose_item(pose: Iterable[float]) -> Any:
    """A location's TOML array, its numbers written as a program writes them (450, not 450.0)."""
    return tomlkit.parse(f"v = [{', '.join(_pose_number(v) for v in pose)}]\n")["v"]


def _differences(data: Mapping[str, Any], default: Mapping[str, Any]) -> dict[str, Any]:
    """The keys of ``data`` whose values differ from ``default`` (tables compared key by key)."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        base = default.get(key)
        if isinstance(value, dict) and isinstance(base, dict):
            sub = _differences(value, base)
            if sub:
                out[key] = sub
        elif value != base:
            out[key] = value
    return out


def _fresh_cell(settings: Mapping[str, Any], default: Mapping[str, Any], tools: Mapping[int, Mapping[str, Any]],
                locations: Mapping[str, Iterable[float]], header: list[str]) -> Any:  # fmt: skip
    """A new cell document: the settings that differ from the built-in cell, every tool and
    every location, in the built-in cell's order of sections."""
    doc = tomlkit.document()
    for line in header:
        doc.add(tomlkit.comment(line))
    diff = _differences(settings, default)
    for key, value in diff.items():
        if not isinstance(value, dict):
            doc.add(key, value)
    for key in default:
        if key == "tools":
            tables = tomlkit.table(is_super_table=True)
            for number, table in tools.items():
                tables.add(str(number), tomlkit.item(_tool_table(table, default["tools"]["1"])))
            doc.add(tomlkit.nl())
            doc.add("tools", tables)
        elif key == "locations":
            places = tomlkit.table()
            for name, pose in locations.items():
                places.add(name, _pose_item(pose))
            doc.add(tomlkit.nl())
            doc.add("locations", places)
        elif isinstance(diff.get(key), dict):
            doc.add(tomlkit.nl())
            doc.add(key, diff[key])
    return doc


#: Tool keys a new cell file writes only when they differ from the built-in tool's: the
#: paper's tool (approach y, a disc) reads as it did before the keys existed.
_TOOL_KEYS_WHEN_CHANGED = ("approach", "face")


def _tool_table(table: Mapping[str, Any], built_in: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in table.items() if k not in _TOOL_KEYS_WHEN_CHANGED or v != built_in.get(k)}


def _matching_key(table: Any, canonical: str, section: str) -> str | None:
    """The key of ``table`` as the user wrote it that names ``canonical`` (``01`` is 1, ``p`` is P)."""
    for written in table:
        name = str(_tool_number(written, "")) if section == "tools" else _location_name(written, "")
        if name == canonical:
            return str(written)
    return None


def _append_in_place(table: Any, key: str, item: Any) -> None:
    """Add ``key`` after the last key of ``table``: tomlkit's add puts it after the blank
    lines and comments that end the table, which belong to the next one."""
    container = getattr(table, "value", None)
    body = getattr(container, "body", None)
    insert_at = getattr(container, "_insert_at", None)  # tomlkit has no public insert
    keyed = [i for i, (k, _) in enumerate(body or []) if k is not None]
    if insert_at is None or not keyed or keyed[-1] + 1 >= len(body or []):  # nothing after the last key
        table.add(key, item)
        return
    insert_at(keyed[-1] + 1, key, item)


def _update_cell(doc: Any, settings: Mapping[str, Any], default: Mapping[str, Any],
                 tools: Mapping[int, Mapping[str, Any]], locations: Mapping[str, Iterable[float]]) -> None:  # fmt: skip
    """Bring the user's cell document to the session's values, changing only what differs:
    their comments, order and number spelling stay where the value stays."""

    def sync(table: Any, values: Mapping[str, Any], defaults: Mapping[str, Any]) -> None:
        for key, value in values.items():
            if isinstance(value, dict):
                if key in table:
                    sync(table[key], value, defaults.get(key, {}))
                elif _differences(value, defaults.get(key, {})):
                    table[key] = _differences(value, defaults.get(key, {}))
            elif key in table:
                if table[key].unwrap() != value:
                    table[key] = value
            elif value != defaults.get(key):
                table[key] = value

    sync(doc, settings, default)
    if "tools" not in doc:
        doc["tools"] = tomlkit.table(is_super_table=True)
    template = default["tools"]["1"]
    kept_tools = set()
    for number, table in tools.items():
        written = _matching_key(doc["tools"], str(number), "tools")
        if written is None and dict(table) == default["tools"].get(str(number)):
            continue  # the built-in cell's tool, untouched: the file need not repeat it
        if written is None:
            doc["tools"][str(number)] = _tool_table(table, template)
            kept_tools.add(str(number))
        else:
            sync(doc["tools"][written], table, template)
            kept_tools.add(written)
    for written in [k for k in doc["tools"] if k not in kept_tools]:
        del doc["tools"][written]
    if "locations" not in doc:
        doc["locations"] = tomlkit.table()
    places = doc["locations"]
    built_in = {_location_name(k, ""): v for k, v in default["locations"].items()}
    kept = set()
    for name, pose in locations.items():
        written = _matching_key(places, name, "locations")
        item = _pose_item(pose)
        if written is None and built_in.get(name) == item.unwrap():
            continue  # the built-in cell's location, untouched
        if written is None:
            _append_in_place(places, name, item)
            kept.add(name)
        else:
            if places[written].unwrap() != item.unwrap():
                places[written] = item
            kept.add(written)
    for written in [k for k in places if k not in kept]:
        del places[written]


def _meaning(text: str) -> dict[str, Any]:
    """The merged tree a cell text gives over the built-in cell (for comparing two texts)."""
    tree = _default_tree()
    _merge(tree, tomllib.loads(text), _RANK_FILE, "", _Origins(), template=copy.deepcopy(tree["tools"]["1"]))
    return tree


def _user_cell_text(cell: Cell, program: Path) -> str | None:
    """The text of the user's cell file a SAVE of ``program`` writes over, else of the file
    the session's cell came from; None when neither is a readable cell file."""
    for path in (cell_path_for(program), None if cell.source == DEFAULT_CELL_NAME else Path(cell.source)):
        if path is None or not path.is_file():
            continue
        try:
            return read_user_file(path, "cell file").decode("utf-8-sig")
        except (RRLError, UnicodeDecodeError):
            continue  # not readable as a cell: SAVE writes a new one, as over a missing file
    return None


def cell_toml(cell: Cell, locations: Mapping[str, Iterable[float]], tools: Mapping[int, Mapping[str, Any]],
              program: Path) -> str:  # fmt: skip
    """The cell file the teach session's SAVE writes beside ``program``: the settings of
    ``cell``, every tool of ``tools`` (tables of the cell file's keys) and every location
    of ``locations`` (mm, deg).

    Over a cell file the user wrote (the one beside ``program``, else the one the session's
    cell came from) the user's text is kept — comments, order, the spelling of keys and
    numbers — and only what differs is changed, added or removed, as a text editor would.
    Without one, or when it cannot be kept (a layout tomlkit cannot change in place), a new
    file: the settings that differ from the built-in cell, every tool and every location."""
    return cell_text(cell, locations, tools, program, _user_cell_text(cell, program))


def cell_text(cell: Cell, locations: Mapping[str, Iterable[float]], tools: Mapping[int, Mapping[str, Any]],
              program: Path, existing: str | None) -> str:  # fmt: skip
    """:func:`cell_toml` over the given text of the user's cell (None: a new file)."""
    default = _default_tree()
    settings = {k: v for k, v in cell.data.items() if k not in _OPEN_TABLES}
    header = [
        f"Cell of {program.name}, written by rrl repl SAVE: the settings of the session's cell",
        f"({cell.source}) that differ from the built-in cell, every tool and every location",
        "the session knows (mm, deg). See docs/cell.md.",
    ]
    fresh = tomlkit.dumps(_fresh_cell(settings, default, tools, locations, header))
    if existing is None:
        return fresh
    try:
        doc = tomlkit.parse(existing)
        _update_cell(doc, settings, default, tools, locations)
        kept = tomlkit.dumps(doc)
        if _meaning(kept) == _meaning(fresh):  # the kept file says what the session holds
            return kept
    except (tomlkit.exceptions.TOMLKitError, tomllib.TOMLDecodeError, ConfigError, TypeError, ValueError,
            KeyError, AttributeError):  # fmt: skip
        pass  # a layout tomlkit cannot change in place (dotted keys, inline tables): a new file
    return fresh


def files_of_cell(
    path: str | Path | None = None, overrides: Iterable[Override] | Mapping[str, Any] = ()
) -> list[tuple[str, str, str, Path]]:
    """The files :func:`load_cell` reads for ``path`` and ``overrides`` besides the cell
    file, without reading them: ``(key, layer, value, file)`` for each key whose value names
    a file (``workpiece.mesh``, :meth:`_Builder.mesh`; a new such key is added to
    ``file_keys``): the layer that gave the value (the cell file's path as given, ``--set``,
    ...), the value as written, and the path load_cell opens, by load_cell's rule (a
    relative name is relative to the cell file that gives it, to the working directory for
    the command line and the API). ``rrl sweep`` sends these files' bytes to its workers.
    The layers are merged as load_cell merges them (and raise as it does); nothing else is
    checked."""
    file_keys = ("workpiece.mesh",)
    tree, origins = _layered_tree(path, overrides)
    found = []
    for key in file_keys:
        section, name = key.split(".")
        value = tree.get(section, {}).get(name)
        if not isinstance(value, str) or value == "":
            continue
        layer = origins.layer(key)
        found.append((key, layer, value, _named_file(value, layer)))
    return found


def _named_file(value: str, layer: str) -> Path:
    """The file a cell key's value names: a relative name is relative to the cell file of
    the layer that gives it, to the working directory for --set and overrides=."""
    path = Path(value)
    if not path.is_absolute() and layer not in (DEFAULT_CELL_NAME, COMMAND_LINE_LAYER, API_LAYER):
        path = Path(layer).parent / path
    return path
