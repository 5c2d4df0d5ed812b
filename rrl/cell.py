"""The cell file: the world a program runs in (TOML, schema in docs/cell.md).

A cell is read in three layers: the built-in default cell (``rrl/data/default.cell.toml``),
then the user's file, then ``--set key=value`` overrides. The default cell is also the
schema: a key the default does not have is unknown, and a value must have the type of
the default's value. The tables ``tools``, ``locations`` and the array
``signals.input`` are open-ended and checked entry by entry.
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Iterable, Mapping

from rrl.errors import ConfigError, UsageError
from rrl.files import read_user_file

DEFAULT_CELL_NAME = "<default cell>"
_OPEN_TABLES = {"tools", "locations"}
_WRENCH_COMPONENTS = ("fx", "fy", "fz", "mx", "my", "mz")


@dataclass(frozen=True)
class Tool:
    pose: tuple[float, ...]  # tool frame in the flange frame, mm / deg
    mass_kg: float
    cog_mm: tuple[float, float, float]  # in the tool frame
    face_radius_mm: float


@dataclass(frozen=True)
class InputSignal:
    """An input the cell switches: at ``at_time_s`` or when the TCP passes ``workpiece_x_mm``."""

    signal: int
    on: bool
    at_time_s: float | None
    workpiece_x_mm: float | None


@dataclass(frozen=True)
class WorkpieceConfig:
    pose: tuple[float, ...]  # workpiece frame in the base frame, mm / deg
    profile: str | tuple[tuple[float, float], ...]  # "paper" or (x_mm, h_mm) points
    stiffness_n_per_mm: float
    stiffness_gradient_n_per_mm_per_mm: float
    width_mm: float
    friction: float


@dataclass(frozen=True)
class SensorConfig:
    channels: tuple[str, ...]
    offset: tuple[float, ...]
    noise_n: float
    noise_nm: float
    resolution_n: float
    resolution_nm: float
    range_n: float
    range_nm: float
    cross_coupling: float
    filter_pole_rad_s: float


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


@dataclass(frozen=True)
class Cell:
    """A validated cell. ``source`` is the file it came from, or ``<default cell>``."""

    source: str
    seed: int
    home_deg: tuple[float, ...]
    tools: Mapping[int, Tool]
    locations: Mapping[str, tuple[float, ...]]  # upper-case names / digit strings
    workpiece: WorkpieceConfig
    sensor: SensorConfig
    force: ForceConfig
    controller: ControllerConfig
    limits: LimitsConfig
    inputs: tuple[InputSignal, ...]
    data: Mapping[str, Any]  # the merged TOML tree, for `rrl repl` SAVE
    joints: JointsConfig = JointsConfig()


# ------------------------------------------------------------------ loading


def _default_tree() -> dict[str, Any]:
    text = resources.files("rrl").joinpath("data/default.cell.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def _read_toml(path: Path) -> dict[str, Any]:
    raw = read_user_file(path, "cell file")
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not UTF-8 text (byte {exc.start})", file=str(path)) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {exc}", file=str(path)) from None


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


def _same_kind(default: Any, value: Any) -> bool:
    if isinstance(default, bool) or isinstance(value, bool):
        return isinstance(default, bool) and isinstance(value, bool)
    if isinstance(default, (int, float)):
        return isinstance(value, (int, float)) and (not isinstance(default, int) or isinstance(value, int))
    return isinstance(value, type(default)) or (isinstance(default, str) and isinstance(value, list))


def _merge(base: dict[str, Any], layer: Mapping[str, Any], file: str, prefix: str = "") -> None:
    """Merge ``layer`` into ``base`` in place, checking keys and types against ``base``."""
    for key, value in layer.items():
        dotted = f"{prefix}{key}"
        if prefix == "" and key in _OPEN_TABLES:
            if not isinstance(value, dict):
                raise ConfigError(f"must be a table, got {_type_name(value)}", file=file, key=dotted)
            if key == "tools":
                for name, tool in value.items():
                    if not isinstance(tool, dict):
                        raise ConfigError("must be a table", file=file, key=f"tools.{name}")
                    merged = copy.deepcopy(base["tools"].get(name, base["tools"]["1"]))
                    _merge(merged, tool, file, f"tools.{name}.")
                    base["tools"][name] = merged
            else:
                base[key].update(value)
            continue
        if dotted == "signals.input":
            if not isinstance(value, list):
                raise ConfigError("must be an array of tables [[signals.input]]", file=file, key=dotted)
            base["input"] = value  # base is the [signals] table here
            continue
        if key not in base:
            known = ", ".join(sorted(base))
            raise ConfigError(f"unknown key (known here: {known})", file=file, key=dotted)
        default = base[key]
        if isinstance(default, dict):
            if not isinstance(value, dict):
                raise ConfigError(f"must be a table, got {_type_name(value)}", file=file, key=dotted)
            _merge(default, value, file, dotted + ".")
            continue
        if not _same_kind(default, value):
            wanted = "a number" if isinstance(default, float) else _type_name(default)
            raise ConfigError(f"must be {wanted}, got {_type_name(value)} ({value!r})", file=file, key=dotted)
        base[key] = value


def _set_dotted(tree: dict[str, Any], dotted: str, value: Any) -> dict[str, Any]:
    """A one-key layer ``{a: {b: value}}`` for the override ``a.b=value``."""
    layer: dict[str, Any] = {}
    node = layer
    parts = dotted.split(".")
    if not all(parts):
        raise ConfigError("empty part in a dotted key", file="--set", key=dotted)
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = value
    return layer


def parse_override(text: str) -> tuple[str, Any]:
    """``key=value`` of ``--set``: the value is read as TOML (``true``, ``4``, ``[1, 2]``),
    or as a bare string when it is not valid TOML."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise UsageError(f"--set {text!r}: expected KEY=VALUE, e.g. --set workpiece.stiffness=4")
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return key, parsed


# ------------------------------------------------------------------ typed view


def _numbers(value: Any, n: int | None, file: str, key: str) -> tuple[float, ...]:
    if not isinstance(value, list) or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
        raise ConfigError(f"must be a list of numbers, got {value!r}", file=file, key=key)
    if n is not None and len(value) != n:
        raise ConfigError(f"must have {n} numbers, got {len(value)}", file=file, key=key)
    if not all(math.isfinite(v) for v in value):
        raise ConfigError("numbers must be finite", file=file, key=key)
    return tuple(float(v) for v in value)


def _positive(value: float, file: str, key: str, *, allow_zero: bool = False) -> float:
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"must be {bound}, got {value}", file=file, key=key)
    return float(value)


def _location_name(name: str, file: str) -> str:
    text = name.strip().upper()
    if text.isdigit():
        return str(int(text))
    if not text or not (text[0].isalpha() or text[0] == "_") or not all(c.isalnum() or c == "_" for c in text):
        raise ConfigError("a location is named by a number or an identifier", file=file, key=f"locations.{name}")
    return text


def _build(tree: dict[str, Any], file: str) -> Cell:
    seed = tree["seed"]
    tools: dict[int, Tool] = {}
    for name, t in tree["tools"].items():
        if not name.isdigit():
            raise ConfigError("tools are numbered: [tools.1], [tools.2], ...", file=file, key=f"tools.{name}")
        tools[int(name)] = Tool(
            pose=_numbers(t["pose"], 6, file, f"tools.{name}.pose"),
            mass_kg=_positive(t["mass"], file, f"tools.{name}.mass", allow_zero=True),
            cog_mm=_numbers(t["cog"], 3, file, f"tools.{name}.cog"),  # type: ignore[arg-type]
            face_radius_mm=_positive(t["face_radius"], file, f"tools.{name}.face_radius"),
        )
    locations = {
        _location_name(name, file): _numbers(v, 6, file, f"locations.{name}") for name, v in tree["locations"].items()
    }
    w = tree["workpiece"]
    profile = w["profile"]
    if isinstance(profile, str):
        if profile != "paper":
            raise ConfigError('must be "paper" or a list of [x, h] points in mm', file=file, key="workpiece.profile")
        profile_value: str | tuple[tuple[float, float], ...] = profile
    else:
        points = [_numbers(p, 2, file, "workpiece.profile") for p in profile]
        if len(points) < 2 or any(b[0] <= a[0] for a, b in zip(points, points[1:])):
            raise ConfigError("needs at least 2 points with increasing x", file=file, key="workpiece.profile")
        profile_value = tuple((p[0], p[1]) for p in points)
    workpiece = WorkpieceConfig(
        pose=_numbers(w["pose"], 6, file, "workpiece.pose"),
        profile=profile_value,
        stiffness_n_per_mm=_positive(w["stiffness"], file, "workpiece.stiffness"),
        stiffness_gradient_n_per_mm_per_mm=float(w["stiffness_gradient"]),
        width_mm=_positive(w["width"], file, "workpiece.width"),
        friction=_positive(w["friction"], file, "workpiece.friction", allow_zero=True),
    )
    s = tree["sensor"]
    channels = tuple(s["channels"])
    for c in channels:
        if c not in _WRENCH_COMPONENTS:
            raise ConfigError(f"channel {c!r} is not one of {', '.join(_WRENCH_COMPONENTS)}", file=file, key="sensor.channels")
    sensor = SensorConfig(
        channels=channels,
        offset=_numbers(s["offset"], len(channels), file, "sensor.offset"),
        noise_n=_positive(s["noise"], file, "sensor.noise", allow_zero=True),
        noise_nm=_positive(s["noise_torque"], file, "sensor.noise_torque", allow_zero=True),
        resolution_n=_positive(s["resolution"], file, "sensor.resolution", allow_zero=True),
        resolution_nm=_positive(s["resolution_torque"], file, "sensor.resolution_torque", allow_zero=True),
        range_n=_positive(s["range"], file, "sensor.range"),
        range_nm=_positive(s["range_torque"], file, "sensor.range_torque"),
        cross_coupling=_positive(s["cross_coupling"], file, "sensor.cross_coupling", allow_zero=True),
        filter_pole_rad_s=_positive(s["filter_pole"], file, "sensor.filter_pole"),
    )
    f = tree["force"]
    damping = float(f["damping"])
    if not 0 < damping < 1:
        raise ConfigError(f"must be between 0 and 1, got {damping}", file=file, key="force.damping")
    forgetting = float(f["forgetting"])
    if not 0 < forgetting <= 1:
        raise ConfigError(f"must be in (0, 1], got {forgetting}", file=file, key="force.forgetting")
    pi_zero = float(f["pi_zero"])
    if not 0 <= pi_zero < 1:
        raise ConfigError(f"must be in [0, 1), got {pi_zero}", file=file, key="force.pi_zero")
    force = ForceConfig(
        adaptive=f["adaptive"],
        design_stiffness_n_per_mm=_positive(f["design_stiffness"], file, "force.design_stiffness"),
        damping=damping,
        pi_zero=pi_zero,
        forgetting=forgetting,
        speed_limit_mm_s=_positive(f["speed_limit"], file, "force.speed_limit"),
        speed_limit_rot_deg_s=_positive(f["speed_limit_rot"], file, "force.speed_limit_rot"),
        contact_threshold_n=_positive(f["contact_threshold"], file, "force.contact_threshold"),
        contact_speed_limit_mm_s=_positive(f["contact_speed_limit"], file, "force.contact_speed_limit"),
        max_contact_force_n=_positive(f["max_contact_force"], file, "force.max_contact_force"),
    )
    c = tree["controller"]
    controller = ControllerConfig(
        calibrate_time_s=_positive(c["calibrate_time"], file, "controller.calibrate_time"),
        max_tracking_error_mm=_positive(c["max_tracking_error"], file, "controller.max_tracking_error"),
        fine_contact=c["fine_contact"],
    )
    lim = tree["limits"]
    limits = LimitsConfig(
        ftrack_timeout_s=_positive(lim["ftrack_timeout"], file, "limits.ftrack_timeout"),
        run_time_s=_positive(lim["run_time"], file, "limits.run_time"),
    )
    j = tree["joints"]
    joints = JointsConfig(
        coulomb_friction_nm=_positive(j["coulomb_friction"], file, "joints.coulomb_friction", allow_zero=True),
        backlash_deg=_positive(j["backlash"], file, "joints.backlash", allow_zero=True),
    )
    inputs = tuple(_input_signal(i, entry, file) for i, entry in enumerate(tree.get("signals", {}).get("input", [])))
    return Cell(
        source=file,
        seed=seed,
        home_deg=_numbers(tree["robot"]["home"], 6, file, "robot.home"),
        tools=tools,
        locations=locations,
        workpiece=workpiece,
        sensor=sensor,
        force=force,
        controller=controller,
        limits=limits,
        inputs=inputs,
        data=tree,
        joints=joints,
    )


def _input_signal(index: int, entry: Any, file: str) -> InputSignal:
    key = f"signals.input[{index}]"
    if not isinstance(entry, dict):
        raise ConfigError("must be a table with 'signal' and 'at_time' or 'workpiece_x'", file=file, key=key)
    unknown = set(entry) - {"signal", "on", "at_time", "workpiece_x"}
    if unknown:
        raise ConfigError(f"unknown key {sorted(unknown)[0]!r} (known: signal, on, at_time, workpiece_x)", file=file, key=key)
    signal = entry.get("signal")
    if isinstance(signal, bool) or not isinstance(signal, int) or signal < 0:
        raise ConfigError("'signal' must be an input number >= 0", file=file, key=key)
    on = entry.get("on", True)
    if not isinstance(on, bool):
        raise ConfigError("'on' must be true or false", file=file, key=key)
    at_time = entry.get("at_time")
    at_x = entry.get("workpiece_x")
    if (at_time is None) == (at_x is None):
        raise ConfigError("give exactly one of 'at_time' (s) or 'workpiece_x' (mm)", file=file, key=key)
    for name, v in (("at_time", at_time), ("workpiece_x", at_x)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)):
            raise ConfigError(f"'{name}' must be a number", file=file, key=key)
    return InputSignal(
        signal=signal,
        on=on,
        at_time_s=None if at_time is None else float(at_time),
        workpiece_x_mm=None if at_x is None else float(at_x),
    )


# ------------------------------------------------------------------ public


def default_cell() -> Cell:
    """The built-in cell: the paper's deburring task."""
    return _build(_default_tree(), DEFAULT_CELL_NAME)


def load_cell(path: str | Path | None = None, overrides: Iterable[str | tuple[str, Any]] = ()) -> Cell:
    """The default cell, overlaid with the file at ``path`` (if any), then ``overrides``
    (``"key=value"`` strings or ``(key, value)`` pairs)."""
    tree = _default_tree()
    name = DEFAULT_CELL_NAME
    if path is not None:
        name = str(path)
        _merge(tree, _read_toml(Path(path)), name)
    for item in overrides:
        key, value = parse_override(item) if isinstance(item, str) else item
        _merge(tree, _set_dotted(tree, key, value), "--set")
    return _build(tree, name)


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
    program: str | Path | None, cell: str | Path | None = None, overrides: Iterable[str | tuple[str, Any]] = ()
) -> Cell:
    return load_cell(cell_path_for(program, cell), overrides)
