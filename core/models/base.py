"""The model protocol: the one interface every sky model declares and implements.

A model class declares, as class attributes, everything a consumer (the
planner, the bake, ``skybake models``, the report, the add-on's model menu)
needs to know about it; nobody probes a model's constructor or methods:

* ``name``, ``label`` (display name), ``citation`` (full reference),
  ``summary`` (one line);
* ``capabilities`` (:class:`Capabilities`): what it supports; requests
  outside it raise :class:`UnsupportedCase`;
* ``options_spec`` (a tuple of :class:`Option`): every keyword the constructor
  takes, with type, range, default and one line of help. Unknown names and
  bad values raise :class:`OptionError` naming the allowed options/range;
* ``precompute`` (:class:`Precompute`): whether and how it builds
  sun-independent tables, and so whether it has a cache key
  (:meth:`SkyModel.cache_key`) and a disk cache;
* ``projection``: ``"tables"`` when radiance is linear in tables that the
  model projects to RGB before the per-pixel work
  (:meth:`SkyModel._radiance_projected`), ``"spectral"`` when the spectral
  result is projected per pixel.

Frames and units (docs/design.md, "Units and frames"): the observer stands
above the planet's north pole of a local frame, +Z up, +Y north, +X east;
``view_dirs`` (N, 3) and ``sun_dir`` (3,) are unit vectors in that frame,
the sun direction pointing towards the sun. ``altitude_m`` is the
observer's height above the ground. Radiance is spectral,
W m^-2 sr^-1 nm^-1, for the atmosphere's solar spectrum, and excludes the
direct solar disc (the sun is a separate lamp; see ``transmittance``).
Where a view ray hits the ground the radiance includes the light reflected
by the Lambertian ground (``ground=True``) or only the in-scattered light
in front of it (``ground=False``).
"""
from __future__ import annotations

import math
import numbers
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import numpy.typing as npt

from ..geometry import normalize
from ..medium import spectra

if TYPE_CHECKING:
    from ..medium.atmosphere import Atmosphere

DEFAULT_WAVELENGTHS_NM = (440.0, 550.0, 680.0)


class UnsupportedCase(ValueError):
    """A model was asked for a case it does not support (named in the message)."""


class OptionError(ValueError):
    """A model option is unknown or out of range (the message names the allowed ones)."""


@dataclass(frozen=True)
class Capabilities:
    """What a model supports; requests outside it raise UnsupportedCase.

    ``min_sun_elevation_deg`` and ``max_altitude_m`` are checked by the
    planner and by :meth:`SkyModel.radiance`; ``multiple_scattering`` says
    whether orders >= 2 are in the radiance; ``aerial_perspective`` whether
    :meth:`SkyModel.aerial` answers (transmittance and in-scatter between the
    camera and a point, :mod:`core.aerial`); ``notes`` is shown by
    ``skybake models``.
    """
    min_sun_elevation_deg: float = -90.0
    max_altitude_m: float = 1e7
    multiple_scattering: bool = False
    notes: str = ""
    aerial_perspective: bool = False


@dataclass(frozen=True)
class Precompute:
    """How a model precomputes.

    ``tables``: it builds sun-independent tables once per atmosphere,
    wavelength grid and (key) options (:meth:`SkyModel.prepare`), so a
    time-lapse pays for them once; ``disk_cache``: the tables are kept on
    disk by content hash (options ``use_cache`` and ``cache_dir``);
    ``altitude_slice``: it can build them for the camera's altitude only
    (option ``altitude_slice``), which the planner asks for.
    """
    tables: bool = False
    disk_cache: bool = False
    altitude_slice: bool = False

    def describe(self) -> str:
        if not self.tables:
            return "none (evaluated per call)"
        parts = ["sun-independent tables, once per atmosphere"]
        if self.disk_cache:
            parts.append("cached on disk")
        if self.altitude_slice:
            parts.append("camera altitude only")
        return ", ".join(parts)


_KINDS = ("int", "float", "bool", "str", "path", "choice", "object")


@dataclass(frozen=True)
class Option:
    """One declared model option.

    ``kind``: ``int``, ``float`` (range ``lo``..``hi``, ends inclusive unless
    ``lo_open``/``hi_open``), ``bool``, ``str``, ``path`` (a str or
    os.PathLike, kept as str), ``choice`` (one of
    ``choices``) or ``object`` (converted and checked by ``convert``, which
    raises ValueError or TypeError for a bad value; ``allowed`` describes what
    it accepts). ``nullable``: None is allowed (and means what ``help`` says).
    ``key``: the value changes the model's tables (part of the cache key);
    False for options such as ``cache_dir`` that only say where things go.
    """
    name: str
    kind: str
    default: Any
    help: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple = ()
    nullable: bool = False
    key: bool = True
    convert: Callable[[Any], Any] | None = field(default=None, compare=False)
    allowed: str = ""

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise ValueError(f"option {self.name}: kind {self.kind!r} is not one of {_KINDS}")
        if self.kind == "object" and self.convert is None:
            raise ValueError(f"option {self.name}: an 'object' option needs convert")

    def describe(self) -> str:
        """What values are allowed, e.g. 'an integer in [2, 4096]'."""
        if self.allowed:
            text = self.allowed
        elif self.kind in ("int", "float"):
            word = "an integer" if self.kind == "int" else "a number"
            if self.lo is None and self.hi is None:
                text = word
            else:
                lo = "-inf" if self.lo is None else f"{self.lo:g}"
                hi = "inf" if self.hi is None else f"{self.hi:g}"
                text = (f"{word} in {'(' if self.lo_open or self.lo is None else '['}{lo}, "
                        f"{hi}{')' if self.hi_open or self.hi is None else ']'}")
        elif self.kind == "bool":
            text = "true or false"
        elif self.kind == "choice":
            text = "one of " + ", ".join(repr(c) for c in self.choices)
        elif self.kind == "path":
            text = "a file or folder path"
        else:
            text = "a string"
        return text + (" or null" if self.nullable else "")

    def check(self, model: str, value: Any) -> Any:
        """``value`` converted to the option's type, or OptionError naming the range."""
        if value is None and self.nullable:
            return None
        bad = OptionError(f"{model}: option {self.name} = {value!r} must be {self.describe()}")
        if self.kind == "object" and self.convert is not None:   # __post_init__: it has one
            try:
                return self.convert(value)
            except (TypeError, ValueError) as e:
                raise OptionError(f"{model}: option {self.name} = {value!r} must be "
                                  f"{self.describe()} ({e})") from None
        if self.kind == "bool":
            if isinstance(value, (bool, np.bool_)):
                return bool(value)
            raise bad
        if self.kind == "path":
            if not isinstance(value, (str, os.PathLike)):
                raise bad
            return os.fspath(value)
        if self.kind in ("str", "choice"):
            if not isinstance(value, str) or (self.kind == "choice" and value not in self.choices):
                raise bad
            return value
        if isinstance(value, bool) or not isinstance(value, numbers.Real) \
                or not math.isfinite(value):
            raise bad
        if self.kind == "int":
            if int(value) != value:  # type: ignore[call-overload]  # a finite Real
                raise bad
            value = int(value)  # type: ignore[call-overload]
        else:
            value = float(value)
        if self.lo is not None and (value < self.lo or (self.lo_open and value == self.lo)):
            raise bad
        if self.hi is not None and (value > self.hi or (self.hi_open and value == self.hi)):
            raise bad
        return value


def cache_options(altitude_slice: bool = False) -> tuple[Option, ...]:
    """The options of a model with on-disk tables (``Precompute.disk_cache``)."""
    out: tuple[Option, ...] = (
        Option("use_cache", "bool", True, "read and write the on-disk table cache", key=False),
        Option("cache_dir", "path", None, "table cache folder (null: the default, "
               "SKYBAKE_CACHE_DIR or the user cache folder)", nullable=True, key=False))
    if altitude_slice:
        out += (Option("altitude_slice", "bool", False, "build single-scattering tables "
                       "at the camera altitude only (the planner sets this for one camera)"),)
    return out


class SkyModel:
    """Base class of every sky model; subclasses declare the class attributes
    described in the module docstring and implement ``_radiance``.

    ``self.options`` holds every declared option, validated, with defaults
    filled in. ``timings`` records the last precompute and evaluation times (s).
    """
    name: ClassVar[str] = "base"
    label: ClassVar[str] = ""
    citation: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    capabilities: ClassVar[Capabilities] = Capabilities()
    options_spec: ClassVar[tuple[Option, ...]] = ()
    precompute: ClassVar[Precompute] = Precompute()
    projection: ClassVar[str] = "spectral"
    #: Replace non-finite and negative radiance by 0 before returning it.
    sanitize: ClassVar[bool] = False
    #: The radiance is absolute photometry (a daylighting standard or measured
    #: irradiances), not relative to the atmosphere's solar spectrum: the bake
    #: does not rescale it by the Earth-Sun distance of a dated sun.
    absolute_photometry: ClassVar[bool] = False

    def __init__(self, atmosphere: Atmosphere, **options: Any) -> None:
        self.atmosphere = atmosphere
        self.options: dict[str, Any] = self.resolve_options(options)
        self.timings = {"precompute_s": 0.0, "evaluate_s": 0.0}
        self._precompute_this_call = 0.0

    # -- declarations ------------------------------------------------------------
    @classmethod
    def option(cls, name: str) -> Option:
        for o in cls.options_spec:
            if o.name == name:
                return o
        raise KeyError(name)

    @classmethod
    def option_names(cls) -> list[str]:
        return [o.name for o in cls.options_spec]

    @classmethod
    def allowed_options_text(cls) -> str:
        if not cls.options_spec:
            return "none (this model takes no options)"
        return "; ".join(f"{o.name}: {o.describe()}" for o in cls.options_spec)

    @classmethod
    def resolve_options(cls, given: Mapping[str, Any] | None) -> dict[str, Any]:
        """Every declared option, ``given`` ones checked, others at their defaults.

        Raises OptionError for an unknown name (listing the allowed options and
        their ranges) or a bad value (naming its range).
        """
        given = dict(given or {})
        unknown = sorted(set(given) - set(cls.option_names()))
        if unknown:
            raise OptionError(f"{cls.name}: unknown option {unknown[0]!r}; allowed: "
                              f"{cls.allowed_options_text()}")
        return {o.name: (o.check(cls.name, given[o.name]) if o.name in given else o.default)
                for o in cls.options_spec}

    @classmethod
    def describe(cls) -> dict[str, Any]:
        """JSON-ready declaration (``skybake models --json``, the add-on's menu)."""
        cap = cls.capabilities
        return {
            "name": cls.name, "label": cls.label, "citation": cls.citation,
            "summary": cls.summary,
            "capabilities": {"min_sun_elevation_deg": cap.min_sun_elevation_deg,
                             "max_altitude_m": cap.max_altitude_m,
                             "multiple_scattering": cap.multiple_scattering,
                             "aerial_perspective": cap.aerial_perspective,
                             "notes": cap.notes},
            "precompute": {"tables": cls.precompute.tables,
                           "disk_cache": cls.precompute.disk_cache,
                           "altitude_slice": cls.precompute.altitude_slice,
                           "text": cls.precompute.describe()},
            "projection": cls.projection,
            "options": [{"name": o.name, "kind": o.kind, "default": _plain(o.default),
                         "allowed": o.describe(), "help": o.help, "key": o.key}
                        for o in cls.options_spec],
        }

    def key_options(self) -> dict[str, Any]:
        """The options that change the model's tables (``Option.key``)."""
        return {o.name: self.options[o.name] for o in self.options_spec if o.key}

    # -- precompute protocol -------------------------------------------------------
    def prepare(self, wavelengths_nm: npt.ArrayLike, altitude_m: float = 0.0,
                progress: Callable[[float, str], None] | None = None) -> str | None:
        """Build (or load) the sun-independent tables for this grid now, so that
        the first frame is not charged for them. Returns where they came from
        ('memory', 'disk', 'atlas' or 'computed'); None for models without tables."""
        return None

    def cache_key(self, wavelengths_nm: npt.ArrayLike, altitude_m: float = 0.0) -> str | None:
        """Content key of the tables ``prepare`` builds (None: the model has none)."""
        return None

    def cache_status(self, wavelengths_nm: npt.ArrayLike, altitude_m: float = 0.0) -> str:
        """'memory', 'disk', 'atlas' or 'miss' for models with tables; 'none' otherwise."""
        return "none"

    def table_altitudes(self, altitude_m: float = 0.0) -> list[float] | None:
        """The camera altitudes (m) that the tables for a camera at ``altitude_m``
        hold: the camera's own with the ``altitude_slice`` option, else None (every
        altitude, or no tables)."""
        return [float(altitude_m)] if self.options.get("altitude_slice") else None

    def scattering_orders(self) -> str | None:
        """The scattering orders the radiance holds, as text (None: unspecified)."""
        return None if self.capabilities.multiple_scattering else "1"

    # -- public API -----------------------------------------------------------
    def radiance(self, view_dirs: npt.ArrayLike, sun_dir: npt.ArrayLike, altitude_m: float = 0.0,
                 wavelengths_nm: npt.ArrayLike = DEFAULT_WAVELENGTHS_NM,
                 ground: bool = True, unit_dirs: bool = False) -> np.ndarray:
        """Spectral sky radiance (N, W) in W m^-2 sr^-1 nm^-1.

        ``unit_dirs``: ``view_dirs`` are unit vectors already (e.g.
        ``core.equirect.directions``) and are used as they are, not renormalised."""
        v, s, alt, wl = self._check(view_dirs, sun_dir, altitude_m, wavelengths_nm,
                                    unit_dirs=unit_dirs)
        t0 = time.perf_counter()
        self._precompute_this_call = 0.0
        out = self._radiance(v, s, alt, wl, ground)
        self.timings["evaluate_s"] = time.perf_counter() - t0 - self._precompute_this_call
        return _sanitized(out) if self.sanitize else out

    def radiance_projected(self, view_dirs: npt.ArrayLike, sun_dir: npt.ArrayLike,
                           altitude_m: float = 0.0,
                           wavelengths_nm: npt.ArrayLike = DEFAULT_WAVELENGTHS_NM,
                           ground: bool = True,
                           projection: npt.ArrayLike | None = None,
                           unit_dirs: bool = False) -> np.ndarray:
        """``radiance(...) @ projection``, (N, K), for a (W, K) linear map such as
        spectral -> RGB (``core.colour.spectral_to_rgb_matrix``).

        ``projection = "tables"`` models project their tables first and do the
        per-pixel work on K channels (float32); the others project their
        spectral result. Non-finite values are not reported here. ``unit_dirs``:
        as for :meth:`radiance`.
        """
        P = np.asarray(projection, dtype=np.float64)
        v, s, alt, wl = self._check(view_dirs, sun_dir, altitude_m, wavelengths_nm,
                                    unit_dirs=unit_dirs)
        if P.ndim != 2 or P.shape[0] != wl.size:
            raise ValueError(f"projection must have shape ({wl.size}, K), got {P.shape}")
        t0 = time.perf_counter()
        self._precompute_this_call = 0.0
        if self.projection == "tables":
            out = self._radiance_projected(v, s, alt, wl, ground, P)
        else:
            out = self._radiance(v, s, alt, wl, ground)
            out = (_sanitized(out) if self.sanitize else out) @ P
        self.timings["evaluate_s"] = time.perf_counter() - t0 - self._precompute_this_call
        return out

    def transmittance(self, sun_dir: npt.ArrayLike, altitude_m: float = 0.0,
                      wavelengths_nm: npt.ArrayLike = DEFAULT_WAVELENGTHS_NM) -> np.ndarray:
        """Transmittance (W,) from the top of the atmosphere to the observer along sun_dir.

        Zero when the sun's centre is below the planet's geometric horizon.
        """
        _, s, alt, wl = self._check(np.array([[0.0, 0.0, 1.0]]), sun_dir, altitude_m,
                                    wavelengths_nm, check_sun=False)
        from ..medium.transmittance import transmittance_to_top
        r = self.atmosphere.bottom_radius_m + alt
        return transmittance_to_top(self.atmosphere, r, s[2], wl)

    def aerial(self, view_dirs: npt.ArrayLike, distances_m: npt.ArrayLike,
               sun_dir: npt.ArrayLike, altitude_m: float = 0.0,
               wavelengths_nm: npt.ArrayLike = DEFAULT_WAVELENGTHS_NM,
               unit_dirs: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Aerial perspective between the camera and points along its view rays:
        (transmittance, inscatter, inscatter_single), each (N, M, W), for
        ``view_dirs`` (N, 3) and ``distances_m`` (M,) >= 0; in-scatter in
        W m^-2 sr^-1 nm^-1 on the scale of :meth:`radiance` (a point at the top
        of the atmosphere gives the sky's radiance without the ground).

        Raises UnsupportedCase naming the model where
        ``capabilities.aerial_perspective`` is off. ``core.aerial.aerial``
        adds the RGB of a bake to it.
        """
        if not self.capabilities.aerial_perspective:
            raise UnsupportedCase(f"{self.name}: aerial perspective is not supported by this "
                                  "model (models with it: see 'skybake models', "
                                  "capabilities.aerial_perspective)")
        v, s, alt, wl = self._check(view_dirs, sun_dir, altitude_m, wavelengths_nm,
                                    unit_dirs=unit_dirs)
        d = np.asarray(distances_m, dtype=np.float64).reshape(-1)
        if d.size == 0 or not np.all(np.isfinite(d)) or np.any(d < 0.0):
            raise ValueError(f"distances_m = {np.asarray(distances_m).tolist()!r}: must be "
                             "finite and >= 0 m (at least one)")
        t0 = time.perf_counter()
        self._precompute_this_call = 0.0
        out = self._aerial(v, d, s, alt, wl)
        self.timings["evaluate_s"] = time.perf_counter() - t0 - self._precompute_this_call
        return out

    def solar_irradiance(self,
                         wavelengths_nm: npt.ArrayLike = DEFAULT_WAVELENGTHS_NM) -> np.ndarray:
        """Top-of-atmosphere solar spectral irradiance (W,), W m^-2 nm^-1."""
        return self.atmosphere.solar_irradiance(spectra.check_wavelengths(wavelengths_nm))

    # -- for subclasses ---------------------------------------------------------
    def _radiance(self, view_dirs: np.ndarray, sun_dir: np.ndarray, altitude_m: float,
                  wavelengths_nm: np.ndarray, ground: bool) -> np.ndarray:
        raise NotImplementedError

    def _aerial(self, view_dirs: np.ndarray, distances_m: np.ndarray, sun_dir: np.ndarray,
                altitude_m: float,
                wavelengths_nm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError(f"{self.name} declares aerial_perspective but does not "
                                  "implement _aerial")

    def _radiance_projected(self, view_dirs: np.ndarray, sun_dir: np.ndarray, altitude_m: float,
                            wavelengths_nm: np.ndarray, ground: bool,
                            projection: np.ndarray) -> np.ndarray:
        raise NotImplementedError(f"{self.name} declares projection = 'tables' but does "
                                  "not implement _radiance_projected")

    def _check(self, view_dirs: npt.ArrayLike, sun_dir: npt.ArrayLike, altitude_m: float,
               wavelengths_nm: npt.ArrayLike, check_sun: bool = True,
               unit_dirs: bool = False) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
        v = np.asarray(view_dirs, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 3:
            raise ValueError(f"view_dirs must have shape (N, 3), got {v.shape}")
        if not unit_dirs:
            v = normalize(v)
        s = np.asarray(sun_dir, dtype=np.float64).reshape(-1)
        if s.shape != (3,):
            raise ValueError(f"sun_dir must be a 3-vector, got shape {s.shape}")
        s = normalize(s)
        alt = float(altitude_m)
        cap = self.capabilities
        if not np.isfinite(alt) or alt < 0.0:
            raise ValueError(f"altitude_m = {altitude_m!r}: must be >= 0 m")
        if alt > cap.max_altitude_m:
            raise UnsupportedCase(f"{self.name}: altitude_m = {alt:g} m is above this model's "
                                  f"limit of {cap.max_altitude_m:g} m")
        wl = spectra.check_wavelengths(wavelengths_nm)
        if check_sun:
            el = np.degrees(np.arcsin(np.clip(s[2], -1, 1)))
            if el < cap.min_sun_elevation_deg - 1e-9:
                raise UnsupportedCase(f"{self.name}: sun elevation {el:.3g} deg is below this "
                                      f"model's limit of {cap.min_sun_elevation_deg:g} deg")
        return v, s, alt, wl


def _sanitized(out: np.ndarray) -> np.ndarray:
    return np.maximum(np.nan_to_num(out, nan=0.0, posinf=0.0), 0.0)


def _plain(v: Any) -> Any:
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return repr(v)


def local_angles(view_dirs: np.ndarray,
                 sun_dir: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """(mu, mu_s, nu): cosines of view zenith, sun zenith, and view-sun angle."""
    mu = np.clip(view_dirs[:, 2], -1.0, 1.0)
    mu_s = float(np.clip(sun_dir[2], -1.0, 1.0))
    nu = np.clip(view_dirs @ sun_dir, -1.0, 1.0)
    return mu, mu_s, nu
