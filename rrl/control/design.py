"""Design of the force loop by discrete root locus (paper section 2.1, Fig. 2).

The open loop of position-based force control in one direction, sampled at T_s::

    x_f ─► FOH(T_s) ─► G1(s) ─► k (x − x_c) ─► a/(s + a) ─► sample ─► z^-d ─► C(z) ─► x_f
           interp.     servo    environment    anti-alias            delay   PI, eq. (9)

The hold is first order because the axis computer interpolates the set points linearly
(see :func:`servo_force_plant_z`); the physical model therefore needs ``d >= 1``.

with ``C(z) = K (z − ζ)/(z − 1)``, i.e. the law ``x_f(k) = x_f(k−1) + K (e(k) − ζ e(k−1))``.
``G1(s)`` is the closed position loop of :mod:`rrl.control.servo` (analog, as the paper
assumes). The gain enters only as the product ``L = K k`` (K in m/N, k in N/m), the
dimensionless *loop gain*; the design is therefore done once in L and converted:
``K [mm/N] = L / k [N/mm]`` for a translation, ``K [rad/N] = L / K_se [N/rad]`` for the
joint case (``K_se = k r``, the paper's 350 N/rad is 1 N/mm at r = 0.35 m).

``model="paper"`` replaces ``k · ZOH · G1 · filter`` by the paper's printed G(z) (its
eq. 7), whose units the scan does not show; its gains are then in "printed-G units"
at 1 N/mm, and L = K_printed · stiffness.

The critical loop gain is where the closed loop first touches the unit circle; it is
found from the crossings of the unit circle (Im L(e^{jω}) = 0) and checked on the
closed-loop poles. The design gain gives the dominant (slowest) complex pole pair the
damping ζ_d, with ``s = ln(z) / T_s``.
"""

from __future__ import annotations

import functools
import json
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from rrl import cache
from rrl.control.servo import ServoParams, paper_joint3, position_loop_ss

if TYPE_CHECKING:
    from scipy import signal

SAMPLE_S = 0.01
FILTER_POLE_RAD_S = 50.0
LEVER_M = 0.35  # the paper's K_se = 350 N/rad is 1 N/mm at the tool, 350 mm from the joint
PAPER_PI_ZERO = 0.997
PAPER_G_NUM = (0.0, 0.0221, -0.0180, -0.0029, -0.00007)  # z^0 .. z^-4
PAPER_G_DEN = (1.0, -1.4488, 0.4738, -0.0008, -0.00004)
MODELS = ("physical", "paper")


@dataclass(frozen=True)
class ForceLoopDesign:
    """Result of a root-locus design for one direction at one environment stiffness.

    Loop gains are dimensionless (L = K k); ``*_mm_per_n`` are K for a translational
    direction at ``stiffness_n_per_mm``; ``*_rad_per_n`` are K for the joint case with
    ``joint_stiffness_n_per_rad`` (K_se). ``poles``/``zeros`` are those of the open loop
    per unit loop gain, including the PI controller and the delay, in the z-plane.
    """

    stiffness_n_per_mm: float
    damping: float
    pi_zero: float
    delay_samples: int
    model: str
    critical_loop_gain: float
    design_loop_gain: float
    critical_gain_mm_per_n: float
    design_gain_mm_per_n: float
    poles: tuple[complex, ...]
    zeros: tuple[complex, ...]
    units: str
    sample_s: float = SAMPLE_S
    filter_pole_rad_s: float = FILTER_POLE_RAD_S
    joint_stiffness_n_per_rad: float = 350.0
    critical_gain_rad_per_n: float = math.nan
    design_gain_rad_per_n: float = math.nan
    design_poles: tuple[complex, ...] = field(default=())

    @property
    def design_gain_m_per_n(self) -> float:
        """K of the design for a translation, m/N (what the force law multiplies by)."""
        return self.design_gain_mm_per_n / 1000.0

    def to_dict(self) -> dict:
        """JSON-ready: complex numbers as [re, im]."""

        def cplx(values: tuple[complex, ...]) -> list[list[float]]:
            return [[float(v.real), float(v.imag)] for v in values]

        return {
            "model": self.model,
            "stiffness_n_per_mm": self.stiffness_n_per_mm,
            "zeta": self.damping,
            "pi_zero": self.pi_zero,
            "delay_samples": self.delay_samples,
            "sample_s": self.sample_s,
            "filter_pole_rad_s": _finite_or_none(self.filter_pole_rad_s),
            "critical_loop_gain": self.critical_loop_gain,
            "design_loop_gain": self.design_loop_gain,
            "critical_gain": self.critical_gain_mm_per_n,
            "design_gain": self.design_gain_mm_per_n,
            "joint_stiffness_n_per_rad": self.joint_stiffness_n_per_rad,
            "critical_gain_rad_per_n": _finite_or_none(self.critical_gain_rad_per_n),
            "design_gain_rad_per_n": _finite_or_none(self.design_gain_rad_per_n),
            "units": self.units,
            "open_loop_poles": cplx(self.poles),
            "open_loop_zeros": cplx(self.zeros),
            "design_closed_loop_poles": cplx(self.design_poles),
        }


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


# --- open loop --------------------------------------------------------------------


def _check(model: str, pi_zero: float, delay_samples: int, sample_s: float) -> None:
    if model not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
    if delay_samples < 0:
        raise ValueError(f"delay_samples must be >= 0, got {delay_samples}")
    if model == "physical" and delay_samples < 1:
        # The interpolated set point reaches the plant within the sample it is computed
        # for: with no delay the force at k would depend on the force at k.
        raise ValueError("the physical model needs a delay of at least 1 sample (the set point of tick k acts after k)")
    if not sample_s > 0.0:
        raise ValueError(f"sample_s must be > 0, got {sample_s}")
    if not -1.0 < pi_zero < 1.0:
        raise ValueError(f"pi_zero must lie in (-1, 1), got {pi_zero}")


def _trim(p: np.ndarray) -> np.ndarray:
    """Drop leading coefficients that are zero to rounding."""
    p = np.atleast_1d(np.asarray(p, dtype=float))
    scale = np.max(np.abs(p)) if p.size else 0.0
    i = 0
    while i < p.size - 1 and abs(p[i]) <= 1e-13 * scale:
        i += 1
    return p[i:]


def servo_force_plant_z(
    params: ServoParams | None = None,
    *,
    sample_s: float = SAMPLE_S,
    filter_pole_rad_s: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) in z, descending powers, of hold → G1(s) → a/(s+a) → sample, per unit k.

    The hold is the axis computer's: it interpolates the set points linearly, so the
    input of G1 runs in a straight line from one sample to the next (first-order hold,
    the ramp-invariant transform, exact for that input: scipy's ``foh``). Its output at
    sample k already depends on the input sample k (the end of the ramp), which is why
    the 2 samples of the loop's delay (rrl.sim.controller: a set point computed at tick m
    is interpolated from m+1 to m+2) come on top of it without a hidden third.
    ``filter_pole_rad_s = inf`` leaves the filter out.
    """
    p = params if params is not None else paper_joint3()
    a = FILTER_POLE_RAD_S if filter_pole_rad_s is None else filter_pole_rad_s
    a_cl, b_cl, c_cl = position_loop_ss(p)
    if math.isfinite(a):
        if not a > 0.0:
            raise ValueError(f"filter pole must be > 0 rad/s, got {a}")
        # filter state y: y' = a (q - y); output y
        ac = np.zeros((4, 4))
        ac[:3, :3] = a_cl
        ac[3, :3] = a * c_cl
        ac[3, 3] = -a
        bc = np.r_[b_cl, 0.0][:, None]
        cc = np.array([[0.0, 0.0, 0.0, 1.0]])
    else:
        ac, bc, cc = a_cl, b_cl[:, None], c_cl[None, :]
    # scipy.signal (with the scipy.stats it pulls in, half a second) only when a design is
    # computed: a start-up takes its design from the cache (see "the design cache" below).
    from scipy import signal

    phi, gam, c_d, d_d, _ = signal.cont2discrete((ac, bc, cc, np.zeros((1, 1))), sample_s, method="foh")
    zn, zd = signal.ss2tf(phi, gam, c_d, d_d)
    return _trim(zn[0]), _trim(zd)


def open_loop(
    *,
    delay_samples: int | None = None,
    model: str = "physical",
    pi_zero: float = PAPER_PI_ZERO,
    params: ServoParams | None = None,
    sample_s: float = SAMPLE_S,
    filter_pole_rad_s: float | None = None,
) -> signal.dlti:
    """The force loop's open loop per unit loop gain L (PI, delay and plant), as a dlti.

    ``delay_samples=None`` is the model's default: 2 samples (the paper's 0.02 s) for
    the physical model, 0 extra samples for the printed G(z), which has its delay inside.
    """
    from scipy import signal  # only for the callers that want a dlti

    num, den = open_loop_polys(delay_samples, model, pi_zero, params, sample_s, filter_pole_rad_s)
    return signal.dlti(num, den, dt=sample_s)


def _default_delay(model: str, delay_samples: int | None) -> int:
    if delay_samples is not None:
        return int(delay_samples)
    return 2 if model == "physical" else 0


def open_loop_polys(
    delay_samples: int | None,
    model: str,
    pi_zero: float,
    params: ServoParams | None,
    sample_s: float,
    filter_pole_rad_s: float | None,
) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) in z, descending powers, of the open loop per unit loop gain: what
    :func:`open_loop` wraps in a dlti (which needs scipy.signal). Arguments as there."""
    d = _default_delay(model, delay_samples)
    _check(model, pi_zero, d, sample_s)
    if model == "paper":
        gn = np.array(PAPER_G_NUM)  # z^-k coefficients = descending powers of z^4
        gd = np.array(PAPER_G_DEN)
    else:
        gn, gd = servo_force_plant_z(params, sample_s=sample_s, filter_pole_rad_s=filter_pole_rad_s)
    num = np.asarray(np.polymul([1.0, -pi_zero], gn))  # an ndarray already: asarray is for the type
    den = np.asarray(np.polymul(np.polymul([1.0, -1.0], gd), np.r_[1.0, np.zeros(d)]))
    return _trim(num), _trim(den)


# --- closed loop ------------------------------------------------------------------


def _closed_loop_poles(num: np.ndarray, den: np.ndarray, gain: float) -> np.ndarray:
    return np.roots(np.polyadd(den, gain * num))


def _max_pole_magnitude(num: np.ndarray, den: np.ndarray, gain: float) -> float:
    return float(np.max(np.abs(_closed_loop_poles(num, den, gain))))


def _dominant_damping(poles: np.ndarray, sample_s: float) -> float:
    """Damping of the slowest complex pair (nan if none); s = ln(z)/T."""
    cplx = poles[poles.imag > 1e-9 * max(1.0, float(np.max(np.abs(poles))))]
    if cplx.size == 0:
        return math.nan
    z = cplx[np.argmax(np.abs(cplx))]
    s = np.log(z) / sample_s
    return float(-s.real / abs(s))


def critical_loop_gain(num: np.ndarray, den: np.ndarray) -> float:
    """Smallest L > 0 at which a closed-loop pole of the open loop num/den (from
    :func:`open_loop_polys`) reaches the unit circle."""

    def g(w: float | np.ndarray) -> np.ndarray:
        z = np.exp(1j * np.asarray(w))
        return np.polyval(num, z) / np.polyval(den, z)

    from scipy import optimize  # only when a design is computed (a cache miss)

    # Dense near ω = 0, where the PI pole/zero pair at 1 / ζ turns the phase quickly.
    w = np.unique(np.r_[np.geomspace(1e-6, 0.1, 4000), np.linspace(0.1, math.pi, 20000)])
    im = g(w).imag
    candidates = []
    for i in np.nonzero(np.sign(im[:-1]) * np.sign(im[1:]) < 0)[0]:
        wc = optimize.brentq(lambda x: float(g(x).imag), w[i], w[i + 1], xtol=1e-15, rtol=1e-15)
        re = float(g(wc).real)
        if re < 0.0:
            candidates.append(-1.0 / re)
    re_pi = float(g(math.pi).real)  # z = -1: Im is zero there by symmetry
    if re_pi < 0.0:
        candidates.append(-1.0 / re_pi)
    candidates = sorted(c for c in candidates if c > 0.0)
    for c in candidates:
        if _max_pole_magnitude(num, den, c * (1.0 - 1e-6)) < 1.0:
            return float(c)
    raise ValueError("the force loop has no stable gain range (no critical gain found)")


class DampingUnreachable(ValueError):
    """The root locus holds no gain below the critical one that gives the asked dominant
    damping (a damping in its allowed range that this loop never has)."""

    def __init__(self, damping: float) -> None:
        super().__init__(f"no gain below the critical one gives dominant damping {damping}")
        self.damping = damping


def _design_gain(num: np.ndarray, den: np.ndarray, critical: float, damping: float, sample_s: float) -> float:
    """Loop gain in (0, critical) at which the dominant complex pair has ``damping``."""

    from scipy import optimize  # only when a design is computed (a cache miss)

    def f(gain: float) -> float:
        return _dominant_damping(_closed_loop_poles(num, den, gain), sample_s) - damping

    gains = np.geomspace(critical * 1e-4, critical * (1.0 - 1e-9), 300)
    values = np.array([f(x) for x in gains])
    for i in range(len(gains) - 1):
        a, b = values[i], values[i + 1]
        if np.isfinite(a) and np.isfinite(b) and a > 0.0 >= b:
            g = optimize.brentq(f, gains[i], gains[i + 1], xtol=1e-14, rtol=1e-13)
            if abs(f(g)) < 1e-6:
                return float(g)
    raise DampingUnreachable(damping)


def root_locus(
    gains: np.ndarray | None = None,
    *,
    delay_samples: int | None = None,
    model: str = "physical",
    pi_zero: float = PAPER_PI_ZERO,
    params: ServoParams | None = None,
    sample_s: float = SAMPLE_S,
    filter_pole_rad_s: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(loop gains, closed-loop poles) with poles[i] the roots at gains[i], branches matched."""
    num, den = open_loop_polys(delay_samples, model, pi_zero, params, sample_s, filter_pole_rad_s)
    if gains is None:
        crit = critical_loop_gain(num, den)
        gains = np.r_[0.0, np.geomspace(crit * 1e-4, crit * 2.0, 800)]
    gains = np.asarray(gains, dtype=float)
    out = np.empty((gains.size, len(den) - 1), dtype=complex)
    prev = None
    for i, k in enumerate(gains):
        r = _closed_loop_poles(num, den, k)
        if prev is not None:  # follow each branch: nearest root to its previous position
            order = []
            free = list(range(r.size))
            for p in prev:
                j = min(free, key=lambda m: abs(r[m] - p))
                order.append(j)
                free.remove(j)
            r = r[order]
        out[i] = r
        prev = r
    return gains, out


def closed_loop(
    loop_gain: float,
    *,
    delay_samples: int | None = None,
    model: str = "physical",
    pi_zero: float = PAPER_PI_ZERO,
    params: ServoParams | None = None,
    sample_s: float = SAMPLE_S,
    filter_pole_rad_s: float | None = None,
) -> signal.dlti:
    """Measured (filtered) force per desired force, F/F_d, at loop gain L (a reference model)."""
    from scipy import signal  # only for the callers that want a dlti

    num, den = open_loop_polys(delay_samples, model, pi_zero, params, sample_s, filter_pole_rad_s)
    return signal.dlti(loop_gain * num, np.polyadd(den, loop_gain * num), dt=sample_s)


def _as_tuple(values: np.ndarray) -> tuple[complex, ...]:
    values = np.asarray(values, dtype=complex)
    order = np.lexsort((values.imag, -np.abs(values)))
    return tuple(complex(v) for v in values[order])


def design_force_loop(
    stiffness_n_per_mm: float = 1.0,
    damping: float = 0.5,
    *,
    delay_samples: int | None = None,
    model: str = "physical",
    pi_zero: float = PAPER_PI_ZERO,
    params: ServoParams | None = None,
    sample_s: float = SAMPLE_S,
    filter_pole_rad_s: float | None = None,
    lever_m: float = LEVER_M,
) -> ForceLoopDesign:
    """Critical and design gains of the force loop at one environment stiffness.

    ``delay_samples=None``: 2 samples (0.02 s) for the physical model, none beyond the
    printed G(z) for the paper model. Raises ValueError for values out of range.
    """
    if not stiffness_n_per_mm > 0.0:
        raise ValueError(f"stiffness must be > 0 N/mm, got {stiffness_n_per_mm}")
    if not 0.0 < damping < 1.0:
        raise ValueError(f"damping must lie in (0, 1), got {damping}")
    if not lever_m > 0.0:
        raise ValueError(f"lever must be > 0 m, got {lever_m}")
    return _design_cached(
        DesignInputs(
            stiffness_n_per_mm=float(stiffness_n_per_mm),
            damping=float(damping),
            delay_samples=_default_delay(model, delay_samples),
            model=model,
            pi_zero=float(pi_zero),
            servo=params if params is not None else paper_joint3(),
            sample_s=float(sample_s),
            filter_pole_rad_s=FILTER_POLE_RAD_S if filter_pole_rad_s is None else float(filter_pole_rad_s),
            lever_m=float(lever_m),
        )
    )


class DesignInputs(NamedTuple):
    """Everything a design's numbers depend on besides this module's code (the cache
    file is named by both), in the units of design_force_loop's arguments."""

    stiffness_n_per_mm: float
    damping: float
    delay_samples: int
    model: str
    pi_zero: float
    servo: ServoParams
    sample_s: float
    filter_pole_rad_s: float
    lever_m: float


@functools.lru_cache(maxsize=64)
def _design_cached(inputs: DesignInputs) -> ForceLoopDesign:
    path = design_cache_path(inputs)
    stored = _load_design(path, inputs) if path is not None else None
    if stored is not None:
        return stored
    design = _compute_design(inputs)
    if path is not None:
        _store_design(path, inputs, design)
    return design


def _compute_design(inputs: DesignInputs) -> ForceLoopDesign:
    stiffness, damping, delay, model, pi_zero, params, sample_s, filter_pole, lever = inputs
    num, den = open_loop_polys(delay, model, pi_zero, params, sample_s, filter_pole)
    critical = critical_loop_gain(num, den)
    design = _design_gain(num, den, critical, damping, sample_s)
    k_se = stiffness * 1000.0 * lever  # N/rad
    if model == "paper":
        units = (
            "loop gain = K_printed * stiffness[N/mm]; printed G(z) units are not shown in the "
            "paper, so the mm/N figures are printed-G units, not physical; no rad/N"
        )
    else:
        units = "loop gain = K*k (dimensionless); K in mm/N at stiffness N/mm; K in rad/N at K_se N/rad"
    return ForceLoopDesign(
        stiffness_n_per_mm=stiffness,
        damping=damping,
        pi_zero=pi_zero,
        delay_samples=delay,
        model=model,
        critical_loop_gain=critical,
        design_loop_gain=design,
        critical_gain_mm_per_n=critical / stiffness,
        design_gain_mm_per_n=design / stiffness,
        poles=_as_tuple(np.roots(den)),
        zeros=_as_tuple(np.roots(num)),
        units=units,
        sample_s=sample_s,
        filter_pole_rad_s=filter_pole if model == "physical" else math.nan,
        joint_stiffness_n_per_rad=k_se,
        critical_gain_rad_per_n=critical / k_se if model == "physical" else math.nan,
        design_gain_rad_per_n=design / k_se if model == "physical" else math.nan,
        design_poles=_as_tuple(_closed_loop_poles(num, den, design)),
    )


# --- the design cache -------------------------------------------------------------
#
# A design costs some 300 root-finds of the closed loop and needs scipy.signal,
# scipy.optimize and scipy.linalg, whose imports are most of a start-up: `rrl run` takes
# its design from the user's cache (rrl.cache: the directory, names and ownership rules)
# instead. A design's file is JSON (data, never code), named by a digest of the inputs and
# of the source of this module and of rrl.control.servo, the Python, numpy and scipy
# versions. A file that is not the user's own, damaged or for other inputs is not used;
# the design is then computed (and the file replaced when it is the user's).

_CACHE_FORMAT = 1


def _made_of() -> str:
    """What, beside the inputs, a design's numbers depend on (the cache files' names)."""
    servo_source = str(sys.modules[position_loop_ss.__module__].__file__)
    return f"format {_CACHE_FORMAT}\n" + cache.code_versions(__file__, servo_source)


def _inputs_text(inputs: tuple) -> str:
    return repr(tuple(inputs))  # floats by repr are exact; ServoParams' repr lists every field


def design_cache_path(inputs: tuple) -> Path | None:
    """The cache file of the design for ``inputs`` (the arguments of the computation, in
    their order), or None when there is no cache."""
    return cache.cache_file("design", _made_of() + "\n" + _inputs_text(inputs), "json")


def _encode(value: object) -> object:
    if isinstance(value, complex):
        return {"re": repr(value.real), "im": repr(value.imag)}
    if isinstance(value, float):
        return repr(value)  # nan and inf too; JSON numbers would lose them
    if isinstance(value, tuple):
        return [_encode(v) for v in value]
    return value


def _decode_like(example: object, value: object) -> object:
    """``value`` (from JSON) as the type of ``example``; raises on anything else."""
    if isinstance(example, complex):
        if not (isinstance(value, dict) and set(value) == {"re", "im"}):
            raise ValueError("a complex number is stored as {re, im}")
        return complex(float(value["re"]), float(value["im"]))
    if isinstance(example, float):
        if not isinstance(value, str):
            raise ValueError("a float is stored as its repr")
        return float(value)
    if isinstance(example, (bool, int, str)):
        if type(value) is not type(example):
            raise ValueError(f"expected {type(example).__name__}, got {type(value).__name__}")
        return value
    raise TypeError(f"no decoding for {type(example).__name__}")


def _load_design(path: Path, inputs: tuple) -> ForceLoopDesign | None:
    """The design stored at ``path`` for ``inputs``, or None (missing, foreign, damaged)."""
    data = cache.read(path, "design cache", 1 << 16)
    if data is None:
        return None
    try:
        stored = json.loads(data.decode("utf-8"))
        if stored.get("inputs") != _inputs_text(inputs):
            return None
        values = stored["design"]
        kwargs: dict[str, object] = {}
        for f in fields(ForceLoopDesign):
            value = values[f.name]
            if f.name in ("poles", "zeros", "design_poles"):
                kwargs[f.name] = tuple(_decode_like(0j, v) for v in value)
            else:
                kwargs[f.name] = _decode_like(_FIELD_EXAMPLES[f.name], value)
        return ForceLoopDesign(**kwargs)  # type: ignore[arg-type]  # each value checked against its field
    except (ValueError, TypeError, KeyError, AttributeError, UnicodeDecodeError):
        return None


_FIELD_EXAMPLES: dict[str, object] = {
    "stiffness_n_per_mm": 0.0, "damping": 0.0, "pi_zero": 0.0, "delay_samples": 0, "model": "",
    "critical_loop_gain": 0.0, "design_loop_gain": 0.0, "critical_gain_mm_per_n": 0.0,
    "design_gain_mm_per_n": 0.0, "units": "", "sample_s": 0.0, "filter_pole_rad_s": 0.0,
    "joint_stiffness_n_per_rad": 0.0, "critical_gain_rad_per_n": 0.0, "design_gain_rad_per_n": 0.0,
}  # fmt: skip


def _store_design(path: Path, inputs: tuple, design: ForceLoopDesign) -> None:
    record = {
        "inputs": _inputs_text(inputs),
        "design": {f.name: _encode(getattr(design, f.name)) for f in fields(ForceLoopDesign)},
    }
    cache.write(path, json.dumps(record, indent=1, sort_keys=True) + "\n")


def cached_arrays(kind: str, inputs: tuple, compute: Callable[[], tuple[np.ndarray, ...]]) -> tuple[np.ndarray, ...]:
    """``compute()`` (float arrays) through :func:`rrl.cache.cached_arrays`, its files
    named also by this module's and rrl.control.servo's code: the servo's step maps, whose
    matrix exponentials need scipy.linalg. The arrays come back as computed, to the bit."""
    return cache.cached_arrays(kind, _made_of(), inputs, compute)


def clear_design_memory() -> None:
    """Forget the designs this process has made (the cache files stay): the next design is
    read from the cache or computed."""
    _design_cached.cache_clear()
    default_design.cache_clear()


@functools.lru_cache(maxsize=1)
def default_design() -> ForceLoopDesign:
    """Physical model, 1 N/mm, ζ_d = 0.5, 2 samples delay, the paper's PI zero 0.997.

    The simulator designs with its cell's ``force.pi_zero`` (0.9 in the built-in cell).
    """
    return design_force_loop()
