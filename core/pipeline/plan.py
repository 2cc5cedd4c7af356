"""Decide what a bake needs, and nothing more, before computing anything.

``plan(request)`` turns a :class:`core.pipeline.bake.BakeRequest` into a :class:`Plan`:
the atmosphere actually used (preset + turbidity + albedo, with constituents
of zero optical depth dropped so that no table is built for them), the
wavelength grid, the sun position, which view rays need the model at all,
the cache key, and a memory estimate. It raises the errors a bake would
raise late (unknown preset, a sun below what the model supports, ...) early,
so that ``skybake bake --dry-run`` is a cheap, complete check. A plan is
printable as text (``str(plan)``) and as JSON (``plan.to_json()``).

Default spectral grid
---------------------
12 wavelengths evenly spaced over 390-710 nm (29.1 nm apart). The samples
are treated as a piecewise-linear spectrum (the 'hat' weights of
:func:`core.colour.weights`). Measured when the default was chosen, against
a 1-nm integration of sky-like spectra -- the preset's ASTM G-173 solar
spectrum times lambda^p (p = -4..1), and sun and sky light through 1 to 38
air masses of the earth preset including ozone: 12 samples give CIEDE2000
at most 1.4 (mean 0.5); 10 samples 3.5, 8 samples 6.5, 6 samples 9.6, and
Bruneton 2017's three-wavelength method 29 (mean 7) -- the solar spectrum's
structure aliases onto sparse grids, and deep sunsets suffer most. A
3-wavelength request is still converted with Bruneton's method
(``colour.weights(method='bruneton')``, sky lambda^-3, sun lambda^0, solar
reference spectrum), which beats hat weights there. 390-710 nm holds 99.7 %
of the CIE ybar integral; outside it the spectrum is taken as zero. Models
cost time in proportion to the number of wavelengths (Bruneton's
precomputation takes ~3.5x longer at 12 than at 3), so the grid is as short
as the colour budget allows; ``wavelengths_nm=N`` gives N evenly spaced
samples over the same range and a list gives exactly those wavelengths.
"""
from __future__ import annotations

import collections
import contextlib
import dataclasses
import hashlib
import json
import os
from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..medium.atmosphere import Atmosphere
    from ..models.base import SkyModel
    from .request import BakeRequest

__all__ = ["Plan", "SunPlan", "CachePlan", "OutputPlan", "plan", "default_wavelengths",
           "DEFAULT_WAVELENGTH_COUNT",
           "WAVELENGTH_RANGE_NM", "cache_key", "reuse_atmospheres", "atmosphere_stats"]

#: Number of samples of the default spectral grid.
DEFAULT_WAVELENGTH_COUNT = 12
#: Range (nm) of the default and of ``wavelengths_nm=N`` grids.
WAVELENGTH_RANGE_NM = (390.0, 710.0)
#: Bytes held per pixel beside the model's own work: float64 directions (24),
#: float32 RGB(A) image (16), a copy for the preview/exposure (16).
_BYTES_PER_PIXEL = 56
#: Directions evaluated per model call (bounds the model's temporary arrays).
CHUNK_DIRECTIONS = 16384


def default_wavelengths(n: int = DEFAULT_WAVELENGTH_COUNT) -> np.ndarray:
    """``n`` wavelengths (nm) evenly spaced over :data:`WAVELENGTH_RANGE_NM`."""
    lo, hi = WAVELENGTH_RANGE_NM
    return np.linspace(lo, hi, int(n))


def cache_key(model_name: str, atmosphere_hash: str, wavelengths_nm: Iterable[float],
              options: dict) -> str:
    """SHA-256 (16 hex) of what a model's precomputed tables depend on.

    The sun, the view directions and the texture size are not part of it:
    a time-lapse reuses one precomputation.
    """
    blob = json.dumps({"model": model_name, "atmosphere": atmosphere_hash,
                       "wavelengths_nm": [round(float(w), 6) for w in wavelengths_nm],
                       "options": {k: repr(v) for k, v in sorted(options.items())}},
                      sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


@dataclasses.dataclass(frozen=True)
class SunPlan:
    """Where the sun is. Angles in degrees; ``direction`` a unit 3-vector (z up)."""
    source: str
    when_utc: str | None
    elevation_deg: float
    azimuth_deg: float
    direction: tuple[float, float, float]
    earth_sun_distance_au: float | None
    solar_irradiance_factor: float
    north_offset_deg: float


#: cache status -> how the tables are made (the dry run's "tables" line)
_TABLE_PATHS = {
    "atlas": "fast path: orders >= 2 from the shipped turbidity atlas; optical depths and "
             "single scattering at the camera computed",
    "miss": "general path: the orders >= 2 precompute runs for this atmosphere, then its "
            "tables are cached",
    "disabled": "general path: the orders >= 2 precompute runs for this atmosphere "
                "(cache off)",
    "disk": "from the disk cache",
    "memory": "already in memory",
    "not checked": "not checked (cache status unknown)",
}


@dataclasses.dataclass(frozen=True)
class CachePlan:
    """The model's precomputed tables: cache key, folder, status; ``hit``
    ('computed', 'disk', 'atlas', 'memory') once a bake has built the model."""
    key: str | None
    enabled: bool
    dir: str
    status: str
    hit: str | None = None

    @property
    def path(self) -> str | None:
        """Which way the tables come, in words (None: the model has none)."""
        return _TABLE_PATHS.get(self.status, f"status {self.status}") \
            if self.status != "nothing to precompute" else None

    def to_dict(self) -> dict:
        d = {"key": self.key, "enabled": self.enabled, "dir": self.dir, "status": self.status,
             "path": self.path}
        if self.hit is not None:
            d["hit"] = self.hit
        return d


@dataclasses.dataclass(frozen=True)
class OutputPlan:
    """The files a bake writes (None: not written)."""
    exr: str | None
    png: str | None

    def to_dict(self) -> dict:
        return {"exr": self.exr, "png": self.png}


@dataclasses.dataclass(frozen=True)
class Plan:
    """What one bake will compute. Angles in degrees, lengths in metres.

    Grouped: ``sun`` (:class:`SunPlan`), ``cache`` (:class:`CachePlan`),
    ``outputs`` (:class:`OutputPlan`), ``night`` (a
    :class:`core.pipeline.night.NightPlan` or None). ``model_kwargs`` are the
    model constructor's options, resolved once (:func:`model_options`);
    ``model_options`` the subset the tables depend on, as reported.
    ``atmosphere`` (the :class:`core.medium.atmosphere.Atmosphere` object
    actually passed to the model) and ``model_kwargs`` are not part of
    ``to_dict``; ``atmosphere_hash`` is. A bake that builds its model
    returns ``dataclasses.replace(plan, cache=...)`` with the tables' fate.
    """
    model: str
    model_citation: str
    preset: str
    atmosphere_name: str
    atmosphere_hash: str
    constituents: list
    dropped_constituents: list
    aerosols_needed: bool
    turbidity: float | None
    ground_albedo: float | None
    wavelengths_nm: list
    wavelength_reason: str
    colour_method: str
    colorspace: str
    sun: SunPlan
    altitude_m: float
    altitudes_needed_m: Any
    multiple_scattering: bool
    scattering_orders: str | None
    width: int
    height: int
    ground: str
    sun_disc: bool
    model_rays: str
    chunk_directions: int
    estimated_memory_bytes: int
    cache: CachePlan
    model_options: dict
    outputs: OutputPlan
    model_kwargs: dict = dataclasses.field(default_factory=dict, repr=False, compare=False)
    atmosphere: Any = dataclasses.field(default=None, repr=False, compare=False)
    night: Any = None           # core.pipeline.night.NightPlan

    def to_dict(self) -> dict:
        """JSON-ready dict (no numpy types, no Atmosphere object), flat as printed
        by ``skybake bake --dry-run --json``."""
        s = self.sun
        d = {"model": self.model, "model_citation": self.model_citation,
             "preset": self.preset, "atmosphere_name": self.atmosphere_name,
             "atmosphere_hash": self.atmosphere_hash, "constituents": self.constituents,
             "dropped_constituents": self.dropped_constituents,
             "aerosols_needed": self.aerosols_needed, "turbidity": self.turbidity,
             "ground_albedo": self.ground_albedo, "wavelengths_nm": self.wavelengths_nm,
             "wavelength_reason": self.wavelength_reason, "colour_method": self.colour_method,
             "colorspace": self.colorspace,
             "sun_source": s.source, "when_utc": s.when_utc,
             "sun_elevation_deg": s.elevation_deg, "sun_azimuth_deg": s.azimuth_deg,
             "sun_direction": list(s.direction),
             "earth_sun_distance_au": s.earth_sun_distance_au,
             "solar_irradiance_factor": s.solar_irradiance_factor,
             "north_offset_deg": s.north_offset_deg,
             "altitude_m": self.altitude_m, "altitudes_needed_m": self.altitudes_needed_m,
             "multiple_scattering": self.multiple_scattering,
             "scattering_orders": self.scattering_orders, "width": self.width,
             "height": self.height, "ground": self.ground, "sun_disc": self.sun_disc,
             "model_rays": self.model_rays, "chunk_directions": self.chunk_directions,
             "estimated_memory_bytes": self.estimated_memory_bytes,
             "cache": self.cache.to_dict(),
             "model_options": {k: _jsonable(v) for k, v in self.model_options.items()},
             "outputs": self.outputs.to_dict(),
             "night": self.night.to_dict() if self.night is not None else None}
        return json.loads(json.dumps(d, default=_jsonable))

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    def __str__(self) -> str:
        wl, s, c = self.wavelengths_nm, self.sun, self.cache
        outs = self.outputs.to_dict()
        lines = [
            f"model        {self.model}  ({self.model_citation or 'no citation'})",
            (f"atmosphere   {self.atmosphere_name} from preset {self.preset!r}, "
             f"hash {self.atmosphere_hash}"),
            f"constituents {', '.join(self.constituents) or 'none'}"
            + (f"  (dropped, zero optical depth: {', '.join(self.dropped_constituents)})"
               if self.dropped_constituents else ""),
            f"aerosols     {'needed' if self.aerosols_needed else 'none: no aerosol tables'}"
            + (f", turbidity {self.turbidity:g}" if self.turbidity is not None else ""),
            (f"wavelengths  {len(wl)}: {wl[0]:g}-{wl[-1]:g} nm ({self.wavelength_reason}); "
             f"colour: {self.colour_method} -> {self.colorspace}"),
            f"sun          elevation {s.elevation_deg:.4f} deg, azimuth "
            f"{s.azimuth_deg:.4f} deg ({s.source}"
            + (f", {s.when_utc}" if s.when_utc else "") + ")"
            + (f", north offset {s.north_offset_deg:g} deg" if s.north_offset_deg else "")
            + (f"; Earth-Sun distance {s.earth_sun_distance_au:.5f} AU, solar irradiance "
               f"x {s.solar_irradiance_factor:.4f}"
               if s.solar_irradiance_factor != 1.0 else ""),
            f"camera       altitude {self.altitude_m:g} m; tables at "
            + (f"{', '.join(f'{a:g}' for a in self.altitudes_needed_m)} m only (altitude slice)"
               if isinstance(self.altitudes_needed_m, list) else str(self.altitudes_needed_m)),
            f"scattering   {'multiple' if self.multiple_scattering else 'single'}"
            + (f", orders {self.scattering_orders}" if self.scattering_orders is not None else ""),
            (f"texture      {self.width} x {self.height}, ground {self.ground}, sun disc "
             + ("in texture (lamp strength 0)" if self.sun_disc else "off (use the sun lamp)")),
            f"model rays   {self.model_rays}",
            (f"memory       ~{self.estimated_memory_bytes / 2**20:.0f} MiB beside the model's "
             f"tables (chunks of {self.chunk_directions} directions)"),
            f"cache        key {c.key}, "
            + ("disabled" if not c.enabled else f"dir {c.dir}, status {c.status}"),
            *([f"tables       {c.path}"] if c.path else []),
            "outputs      " + ", ".join(f"{k} {v}" for k, v in outs.items() if v)
            if any(outs.values()) else "outputs      none (in-memory)",
        ]
        if self.night is not None:
            lines += self.night.lines()
        return "\n".join(lines)


def _jsonable(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (str, int, float, bool, type(None), list, dict)):
        return v
    return repr(v)


def resolve_atmosphere(preset: str | os.PathLike[str], turbidity: float | None = None,
                       ground_albedo: float | None = None) -> Atmosphere:
    """A preset (name or file), then a turbidity, then a ground albedo (None: the preset's)."""
    from ..medium import presets
    atm = presets.load(preset)
    if turbidity is not None:
        atm = atm.with_turbidity(turbidity)
    if ground_albedo is not None:
        atm = atm.with_ground_albedo(ground_albedo)
    return atm


# -- atmospheres remembered inside reuse_atmospheres() (a batch worker's many bakes) ------
_ATM_MEMO: collections.OrderedDict[tuple, Any] = collections.OrderedDict()
_ATM_MEMO_SIZE = 16
_ATM_STATS = {"resolved": 0, "reused": 0}
_reuse_depth = 0


@contextlib.contextmanager
def reuse_atmospheres() -> Iterator[None]:
    """Within: each atmosphere is resolved once in this process and handed again to
    later plans of it (a batch worker bakes many skies of few atmospheres).

    Keys: the preset file's SHA-256 (an edited file is read again), turbidity
    and albedo; then that atmosphere's content hash and the wavelengths' bytes
    for the dropping of empty constituents. A preset that fails to load is not
    remembered (its error is raised as before). Outside, every plan resolves its
    own. Not for concurrent threads: batch tasks hold one lock per process.
    """
    global _reuse_depth
    _reuse_depth += 1
    try:
        yield
    finally:
        _reuse_depth -= 1


def atmosphere_stats() -> dict:
    """How many atmospheres were ``resolved`` and how many plans ``reused`` one
    inside :func:`reuse_atmospheres`, in this process."""
    return dict(_ATM_STATS)


def _remember(key: tuple, make) -> Any:
    if key in _ATM_MEMO:
        _ATM_MEMO.move_to_end(key)
        _ATM_STATS["reused"] += 1
        return _ATM_MEMO[key]
    value = make()
    _ATM_STATS["resolved"] += 1
    _ATM_MEMO[key] = value
    while len(_ATM_MEMO) > _ATM_MEMO_SIZE:
        _ATM_MEMO.popitem(last=False)
    return value


def _atmosphere(request):
    """The atmosphere the model gets: preset, then turbidity, then albedo."""
    def make():
        return resolve_atmosphere(request.preset, request.turbidity, request.ground_albedo)
    if not _reuse_depth:
        return make()
    from ..medium import presets
    try:
        path = presets.path_of(request.preset)
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
    except (OSError, ValueError):
        return make()                   # raises the preset's own error, or resolves it
    return _remember(("atm", str(path), digest, request.turbidity, request.ground_albedo), make)


def _wavelengths(request):
    w = request.wavelengths_nm
    if w is None:
        return default_wavelengths(), (f"default: {DEFAULT_WAVELENGTH_COUNT} samples "
                                       "over 390-710 nm, Delta E 2000 <= 1.4")
    if isinstance(w, (int, np.integer)):
        return default_wavelengths(int(w)), f"{int(w)} samples over 390-710 nm, as requested"
    return np.asarray(w, dtype=np.float64), "as requested"


def _drop_empty(atm, wl):
    """Drop constituents whose vertical optical depth is zero at every wavelength."""
    def make():
        empty = [c.name for c in atm.constituents
                 if not np.any(atm.vertical_optical_depth(wl, names=(c.name,)) > 0.0)]
        return (atm.without(names=tuple(empty)) if empty else atm), empty
    if not _reuse_depth:
        return make()
    w = np.ascontiguousarray(wl, dtype=np.float64)
    return _remember(("drop", atm.content_hash(), w.tobytes()), make)


def _sun(request):
    """(elevation_deg, azimuth_deg, direction (3,), source, when_utc or None,
    Earth-Sun distance in AU or None)."""
    from ..astro import sun
    if request.sun_elevation_deg is not None:
        el, az = float(request.sun_elevation_deg), float(request.sun_azimuth_deg) % 360.0
        source, when, r_au = "given angles", None, None
    else:
        p = sun.position(request.latitude_deg, request.longitude_deg, request.resolved_when,
                         elevation_m=request.elevation_m)
        el, az = p.elevation_deg, p.azimuth_deg
        source, when, r_au = "NREL SPA from place and time", p.when.isoformat(), \
            float(p.earth_sun_distance_au)
    d = np.asarray(sun.direction_from_angles(el, az, request.north_offset_deg), dtype=np.float64)
    return el, az, d / np.linalg.norm(d), source, when, r_au


#: Planet radii (m) treated as the Earth's, for the Earth-Sun distance of a dated sun.
_EARTH_RADIUS_RANGE_M = (6.30e6, 6.45e6)


def solar_irradiance_factor(atm: Atmosphere, earth_sun_distance_au: float | None) -> float:
    """(1 AU / d)^2 for an Earth atmosphere and a dated sun, else 1.

    Preset solar spectra are for the mean distance (1 AU); the real one
    changes by +-3.4 % over the year (perihelion in early January). Only a
    sun placed by date and place (NREL SPA, an Earth ephemeris) has a
    distance, and only an Earth-sized planet gets it.
    """
    lo, hi = _EARTH_RADIUS_RANGE_M
    if earth_sun_distance_au is None or not (lo <= atm.bottom_radius_m <= hi):
        return 1.0
    return float(1.0 / earth_sun_distance_au ** 2)


def model_options(cls: type[SkyModel], request: BakeRequest,
                  cache_dir: str | os.PathLike[str]) -> dict:
    """Keyword options for ``cls(atmosphere, **options)``: the request's
    ``model_options``, validated against the model's declaration (OptionError
    naming the allowed options or range), plus what the model's
    ``precompute`` declaration says the planner decides: tables at the
    camera altitude only (one camera needs no other; for Bruneton 08 the
    precomputation is ~3.5x faster) and the disk cache settings. Options the
    request sets itself win."""
    opts = dict(request.model_options or {})
    cls.resolve_options(opts)
    pc = cls.precompute
    if pc.altitude_slice:
        opts.setdefault("altitude_slice", True)
    if pc.disk_cache:
        opts.setdefault("use_cache", bool(request.use_cache))
        if request.use_cache:
            opts.setdefault("cache_dir", cache_dir)
    return opts


def default_cache_dir() -> str:
    """The table cache folder (:func:`core.cache.default_dir`)."""
    from ..cache import store as cache
    return str(cache.default_dir())


def plan(request: BakeRequest, model: SkyModel | None = None,
         probe_cache: bool = True) -> Plan:
    """Plan one bake (see the module docstring); validates everything cheap.

    Parameters
    ----------
    request : core.pipeline.bake.BakeRequest
    model : optional SkyModel already built for this request. Otherwise, with
        ``probe_cache``, one is built (constructors are cheap: tables are
        built on demand) so that the plan reports the model's own cache key,
        cache status and scattering orders, and the model's own checks of
        its options run now.

    Raises
    ------
    ValueError (PresetError, UnsupportedCase) for anything the bake would
    reject: unknown preset, turbidity beyond the preset's reach, a sun below
    the model's lowest supported elevation, an altitude above its limit.
    """
    from .. import models
    from ..colour import convert as colour
    from ..medium import spectra
    from ..models.base import UnsupportedCase
    from . import night_plan as night

    request.validate()
    cls = models.model_class(request.model)
    wl, reason = _wavelengths(request)
    wl = spectra.check_wavelengths(wl)
    atm0 = _atmosphere(request)
    atm, dropped = _drop_empty(atm0, wl)
    el, az, d, source, when, r_au = _sun(request)

    cap = cls.capabilities
    night_plan = night.plan_night(request, request.model, cap.min_sun_elevation_deg, el,
                                  request.north_offset_deg)
    if request.altitude_m > cap.max_altitude_m:
        raise UnsupportedCase(
            f"model {request.model!r} supports camera altitudes up to {cap.max_altitude_m:g} m, "
            f"got altitude_m = {request.altitude_m:g}")

    aerosols = any(c.kind == "aerosol" for c in atm.constituents)
    turb = None
    if any(c.kind == "molecules" for c in atm.constituents):
        try:
            turb = atm.turbidity()
        except ValueError:
            turb = None
    albedo = float(np.mean(np.asarray(atm.ground_albedo(wl), dtype=float)))

    cache_dir = request.cache_dir or default_cache_dir()
    opts = model_options(cls, request, cache_dir)
    probe = model
    if probe is None and probe_cache:
        probe = cls(atm, **opts)      # constructors are cheap; tables are built on demand
    key_opts = probe.key_options() if probe is not None else \
        {o.name: opts.get(o.name, o.default) for o in cls.options_spec if o.key}
    key = (probe.cache_key(wl, request.altitude_m) if probe is not None else None) or \
        cache_key(request.model, atm.content_hash(), wl, key_opts)
    if not cls.precompute.tables:
        status = "nothing to precompute"
    elif not request.use_cache:          # shipped tables (the turbidity atlas) still serve
        status = ("atlas" if probe is not None and
                  probe.cache_status(wl, request.altitude_m) == "atlas" else "disabled")
    elif probe is not None:
        status = probe.cache_status(wl, request.altitude_m)
    else:
        status = "not checked"

    model_rays = ("every pixel" if request.ground == "lit"
                  else "pixels whose rays miss the ground (the rest are 0)")
    orders = probe.scattering_orders() if probe is not None else \
        (None if cap.multiple_scattering else "1")

    sliced = bool(opts.get("altitude_slice"))
    held = (probe.table_altitudes(request.altitude_m) if probe is not None else
            ([float(request.altitude_m)] if sliced else None))
    altitudes: list[float] | str = held if held is not None else (
        "every altitude (one table set serves any camera height)" if sliced and
        cls.precompute.tables else "all (the model's full altitude range)")
    n_pix = request.width * request.resolved_height
    mem = n_pix * _BYTES_PER_PIXEL + CHUNK_DIRECTIONS * wl.size * 8 * 4
    sun_plan = SunPlan(source=source, when_utc=when, elevation_deg=float(el),
                       azimuth_deg=float(az), direction=(float(d[0]), float(d[1]), float(d[2])),
                       earth_sun_distance_au=r_au,
                       solar_irradiance_factor=solar_irradiance_factor(atm, r_au),
                       north_offset_deg=float(request.north_offset_deg))
    return Plan(
        model=request.model, model_citation=cls.citation or cls.name,
        preset=str(request.preset), atmosphere_name=atm.name,
        atmosphere_hash=atm.content_hash(),
        constituents=[c.name for c in atm.constituents], dropped_constituents=dropped,
        aerosols_needed=aerosols, turbidity=turb, ground_albedo=albedo,
        wavelengths_nm=[float(w) for w in wl], wavelength_reason=reason,
        colour_method="bruneton (3 wavelengths)" if wl.size == 3 else "hat (piecewise-linear)",
        colorspace=colour.canonical_space(request.colorspace), sun=sun_plan,
        altitude_m=float(request.altitude_m), altitudes_needed_m=altitudes,
        multiple_scattering=bool(cap.multiple_scattering), scattering_orders=orders,
        width=request.width, height=request.resolved_height, ground=request.ground,
        sun_disc=bool(request.sun_disc), model_rays=model_rays,
        chunk_directions=CHUNK_DIRECTIONS,
        estimated_memory_bytes=int(mem),
        cache=CachePlan(key=key, enabled=bool(request.use_cache), dir=str(cache_dir),
                        status=status),
        model_options=key_opts,
        outputs=OutputPlan(exr=str(request.output_exr) if request.output_exr else None,
                           png=str(request.output_png) if request.output_png else None),
        model_kwargs=opts, atmosphere=atm, night=night_plan,
    )
