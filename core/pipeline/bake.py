"""Bake an equirectangular OpenEXR world texture and a matching sun lamp.

Pipeline (docs/design.md, "Data flow")::

    BakeRequest (core.pipeline.request) -> plan (core.pipeline.plan) -> sun -> atmosphere
      -> model (built once, cached; core.models) -> radiance on the equirect
         grid (core.equirect.directions, row 0 = zenith, chunked, no Python
         loop per pixel) -> colour (spectrum -> XYZ -> linear RGB of the
         working space) -> EXR (+ metadata) and PNG preview; Sun lamp
         parameters (core.pipeline.lamps); ground illuminance (core.colour.exposure)

Radiometric scale (one scale for sky and sun)
---------------------------------------------
Every texel is spectral radiance L(lambda) converted to scene-linear RGB of
the chosen working space by :func:`core.colour.spectral_to_rgb`: the RGB
triple's luminance Y equals ``integral L(lambda) ybar(lambda) dlambda``,
i.e. **luminance / 683 lm W^-1, in W m^-2 sr^-1** ("Blender watts"). The sun
lamp's ``irradiance_w_m2`` is the solar spectral irradiance on a plane
normal to the sun after atmospheric transmittance, ``E0(lambda) T(lambda)``,
converted the same way (:func:`core.colour.irradiance_spectrum_to_rgb`,
colour normalised to luminance 1): **illuminance / 683 lm W^-1, in W m^-2**.
Blender's world strength 1 emits the texel radiance and its Sun lamp emits
``colour * strength`` W m^-2, so world strength 1 and sun strength
``irradiance_w_m2`` reproduce the modelled sky and sun together. A request's
``exposure_ev`` multiplies *both* the texture and the lamp irradiance by
``2**exposure_ev`` (written to the EXR as ``skybake.scale_factor``) so they
never drift apart; absolute values are ``pixel / scale_factor``.

Sun disc. By default (``sun_disc=False``) the disc is *not* in the texture:
the Sun lamp carries the direct light, so there are never two suns (EEVEE's
world sun extraction sees no bright disc). With ``sun_disc=True`` the disc
is painted into the texture (:func:`core.pipeline.lamps.paint_disc`) so that
its integral equals the lamp irradiance exactly; the lamp's
``irradiance_w_m2`` is then 0 and ``SunLamp.in_texture`` is True.

Ground. ``'lit'``: the model's radiance including its Lambertian ground.
``'black'``: view rays that hit the planet are RGB 0 and are not
evaluated. ``'transparent'``: as black, and the EXR gets an alpha channel,
0 on those rays.

Sun distance. The preset's solar spectrum is for the mean distance (1 AU
for Earth); a sun placed by date on an Earth-sized planet scales sky and
lamp alike by (1 AU / d)^2, +-3.4 % over the year
(:func:`core.pipeline.plan.solar_irradiance_factor`).

Night (:mod:`core.pipeline.night`): the moonlit sky, the dark sky, the stars and the Moon
lamp or disc are added on the sun's scale where ``plan.night`` includes them.

Example: an 8 x 4 sky in memory (no file written, no table cache)::

    >>> from skybake.core.pipeline import bake
    >>> r = bake.bake(bake.BakeRequest(width=8, height=4, model="klassen87",
    ...                                use_cache=False))
    >>> r.image.shape, str(r.image.dtype), r.sun.irradiance_w_m2 > 0
    ((4, 8, 3), 'float32', True)
"""
from __future__ import annotations

import collections
import dataclasses
import datetime as _dt
import math
import os
import time
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any

import numpy as np

from . import output
from .lamps import (
    LIMB_DARKENING_U,
    SUN_ANGLE_DEG,
    MoonLamp,
    SunLamp,
    paint_disc,
    sun_lamp,
    sun_spectrum,
)
from .output import RADIOMETRIC_SCALE
from .render import make_grid, render_sky, span, weight_options
from .request import (
    DEFAULT_LATITUDE_DEG,
    DEFAULT_LONGITUDE_DEG,
    DEFAULT_MODEL,
    DEFAULT_WHEN,
    BakeRequest,
    RequestError,
)

if TYPE_CHECKING:
    from ..models.base import SkyModel
    from .plan import CachePlan, Plan

__all__ = ["BakeRequest", "BakeResult", "SunLamp", "RequestError", "bake", "bake_timelapse",
           "timelapse_requests", "build_model", "ModelBuild", "clear_model_cache", "DEFAULT_MODEL",
           "DEFAULT_WHEN", "DEFAULT_LATITUDE_DEG", "DEFAULT_LONGITUDE_DEG", "SUN_ANGLE_DEG",
           "LIMB_DARKENING_U", "RADIOMETRIC_SCALE"]

# ---------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------

@dataclasses.dataclass
class BakeResult:
    """What ``bake`` produced. ``image`` is the (H, W, 3|4) float32 texture
    (None after a time-lapse frame has been written to disk)."""
    exr_path: str | None
    png_path: str | None
    sun: SunLamp
    timings: dict
    metadata: dict
    plan: Any
    image: np.ndarray | None = dataclasses.field(default=None, repr=False)
    stats: dict = dataclasses.field(default_factory=dict)
    moon: MoonLamp | None = None

    def to_dict(self) -> dict:
        return {"exr_path": self.exr_path, "png_path": self.png_path,
                "sun": self.sun.to_dict(), "moon": self.moon.to_dict() if self.moon else None,
                "timings": self.timings,
                "stats": self.stats, "metadata": self.metadata,
                "plan": self.plan.to_dict()}


# ---------------------------------------------------------------------------
# Model construction (built once per atmosphere/grid/options, reused)
# ---------------------------------------------------------------------------

_MODEL_CACHE: collections.OrderedDict[tuple, Any] = collections.OrderedDict()
_MODEL_CACHE_SIZE = 2


def clear_model_cache() -> None:
    """Forget the models kept in memory by earlier bakes (benchmarks call this)."""
    _MODEL_CACHE.clear()


@dataclasses.dataclass(frozen=True)
class ModelBuild:
    """What :func:`build_model` did: the ``model``, whether it was ``reused``
    from memory, and ``cache`` (the plan's :class:`core.pipeline.plan.CachePlan`
    with the model's own key, its status before building and ``hit``, where
    its tables came from: 'computed', 'disk', 'atlas', 'memory' or None)."""
    model: SkyModel
    reused: bool
    cache: CachePlan

    @property
    def tables(self) -> str | None:
        """Where the tables came from (``cache.hit``)."""
        return self.cache.hit


def build_model(plan: Plan, progress: Callable[[float, str], None] | None = None,
                prepare: bool = True) -> ModelBuild:
    """The model for ``plan``, precomputed, from memory if an earlier bake built it.

    Keyed by model name, atmosphere content hash, wavelength grid and
    options (``plan.model_kwargs``): the sun is not part of the key, so a
    time-lapse builds once. The plan is left as it is; the returned
    :class:`ModelBuild` says what happened. With ``prepare`` False (a night
    without the model's sky) no table is built now.
    """
    from .. import models
    cls = models.model_class(plan.model)
    opts = plan.model_kwargs
    key = (plan.model, plan.atmosphere_hash, tuple(plan.wavelengths_nm),
           repr(sorted((k, repr(v)) for k, v in opts.items())))
    reused = key in _MODEL_CACHE
    if reused:
        _MODEL_CACHE.move_to_end(key)
        model = _MODEL_CACHE[key]
    else:
        model = cls(plan.atmosphere, **opts)
    cache = dataclasses.replace(
        plan.cache, key=model.cache_key(plan.wavelengths_nm, plan.altitude_m) or plan.cache.key)
    if reused:
        cache = dataclasses.replace(cache, status="in memory (model reused from an earlier bake)")
    elif cls.precompute.tables:
        status = model.cache_status(plan.wavelengths_nm, plan.altitude_m)
        cache = dataclasses.replace(
            cache, status=status if cache.enabled or status == "atlas" else "disabled")
    # the tables now: the first frame is not charged for them, failures surface early; a
    # reused model keeps its last camera height's tables, and another height may need others
    hit = (model.prepare(plan.wavelengths_nm, plan.altitude_m, progress) if prepare
           else "memory" if reused and cls.precompute.tables else None)
    if hit is not None:
        cache = dataclasses.replace(cache, hit=hit)
    if not reused:
        _MODEL_CACHE[key] = model
        while len(_MODEL_CACHE) > _MODEL_CACHE_SIZE:
            _MODEL_CACHE.popitem(last=False)
    return ModelBuild(model, reused, cache)


# ---------------------------------------------------------------------------
# Preview exposure
# ---------------------------------------------------------------------------

#: Preview key value: the sky's solid-angle-weighted log-average luminance maps here.
PREVIEW_KEY = 0.3


def _preview_ev(rgb_sky, grid, space) -> float:
    """Automatic PNG exposure (EV) that maps the upper hemisphere's log-average
    luminance to :data:`PREVIEW_KEY` (Reinhard et al. 2002, eq. 1 'key')."""
    from ..colour import convert as colour
    H, W = grid.height, grid.width
    up = grid.dirs.reshape(H, W, 3)[:, 0, 2] > 0.0        # rows above the horizon
    if not up.any():
        return 0.0
    rows = span(np.flatnonzero(up))
    y = colour.rgb_luminance(rgb_sky.reshape(H, W, -1)[rows, :, :3], space).astype(np.float64)
    np.maximum(y, 0.0, out=y)
    if not np.any(y > 0):
        return 0.0
    floor = max(float(y.max()) * 1e-6, 1e-30)
    w = grid.solid_angle_row[rows]
    log_rows = np.log(np.maximum(y, floor)).sum(axis=1)
    key = math.exp(float(w @ log_rows) / (float(np.sum(w)) * W))
    return float(np.clip(math.log2(PREVIEW_KEY / key), -40.0, 40.0))


# ---------------------------------------------------------------------------
# Bake
# ---------------------------------------------------------------------------

def _bake_one(request, plan, model, grid, progress, keep_image=True, p0=0.1) -> BakeResult:
    """Everything after the model is built: sky, sun, outputs."""
    from ..colour import exposure
    timings = {}
    t = time.perf_counter()
    sun_dir = np.asarray(plan.sun.direction, dtype=np.float64)
    rgb, alpha, stats = render_sky(model, plan, grid, sun_dir, progress, p0=p0,
                                    evaluate_model=plan.night is None or
                                    plan.night.sun_sky.included)
    e_sun = sun_spectrum(model, plan, sun_dir)
    f_sun = plan.sun.solar_irradiance_factor
    if f_sun != 1.0 and not model.absolute_photometry:
        # Earth-Sun distance of a dated sun: sky and sun alike (not for the
        # daylight skies, whose luminance is absolute already)
        rgb *= np.float32(f_sun)
        e_sun = e_sun * f_sun
    timings["sky_s"] = time.perf_counter() - t

    t = time.perf_counter()
    scale = 2.0 ** request.exposure_ev
    moon = None
    if plan.night is not None:
        from . import night
        moon, night_stats = night.add_night(model, plan, grid, rgb, alpha, scale)
        stats.update(night_stats)
    timings["night_s"] = time.perf_counter() - t

    t = time.perf_counter()
    negative = rgb < 0.0
    stats["rgb_negative_clipped"] = int(negative.sum())  # out-of-gamut spectra
    np.maximum(rgb, 0.0, out=rgb)
    preview_ev = _preview_ev(rgb, grid, plan.colorspace) + request.exposure_ev
    lamp = sun_lamp(plan, e_sun, sun_dir, scale, in_texture=plan.sun_disc,
                    weight_options=weight_options(plan, "sun"))
    if plan.sun_disc:
        e_rgb = np.maximum(np.asarray(lamp.color) * lamp.physical_irradiance_w_m2 / scale, 0.0)
        atm = plan.atmosphere
        stats["sun_disc_pixels"] = paint_disc(
            rgb, alpha, e_rgb, sun_dir, grid.width, grid.height,
            float(atm.sun_angular_radius_rad), atm.bottom_radius_m + plan.altitude_m,
            atm.bottom_radius_m)
    stats.update(exposure.meter_stats(rgb, grid.width, grid.height, plan.colorspace,
                                      (("sun", lamp), ("moon", moon)), scale))
    if scale != 1.0:
        rgb *= np.float32(scale)
    if alpha is not None:
        rgb[alpha == 0.0] = 0.0
        image = np.concatenate([rgb, alpha[:, None]], axis=1)
    else:
        image = rgb
    image = image.reshape(grid.height, grid.width, -1)
    timings["sun_s"] = time.perf_counter() - t

    meta = output.metadata(plan, request, lamp, scale, preview_ev, moon, stats)
    header = getattr(model, "header_fields", None)      # a daylight sky's photometry
    if header is not None:
        meta.update(header(sun_dir))
    if progress:
        progress(0.9, "writing")
    output.write(request, plan, image, meta, stats, preview_ev, timings)
    if progress:
        progress(1.0, "done")
    return BakeResult(exr_path=request.output_exr, png_path=request.output_png, sun=lamp,
                      timings=timings, metadata=meta, plan=plan,
                      image=image if keep_image else None, stats=stats, moon=moon)


def bake(request: BakeRequest, progress: Callable[[float, str], None] | None = None) -> BakeResult:
    """Bake one world texture (and sun lamp) for ``request``.

    ``progress(fraction, stage)`` is called now and then (fraction in [0, 1]).
    Everything cheap -- request, preset, model range, both output paths -- is
    checked before anything is computed; files are written only after the
    texture is complete, each atomically (an existing file is replaced whole
    or left untouched).

    Raises
    ------
    ValueError (RequestError, PresetError, UnsupportedCase, OutputPathError)
        Bad request, unknown preset/model, unsupported case, unwritable output.
    """
    from .plan import plan as make_plan
    t_all = time.perf_counter()
    if progress:
        progress(0.0, "plan")
    t = time.perf_counter()
    p = make_plan(request, probe_cache=False)
    output.preflight(request)
    t_plan = time.perf_counter() - t
    if progress:
        progress(0.02, "model")
    t = time.perf_counter()
    computed = []

    def pre(frac, stage=""):
        computed.append(frac)
        if progress:
            progress(0.02 + 0.48 * float(frac), f"precompute {stage}".strip())
    built = build_model(p, pre, prepare=p.night is None or p.night.needs_model_sky)
    model, reused, p = built.model, built.reused, dataclasses.replace(p, cache=built.cache)
    t_model = time.perf_counter() - t
    grid = make_grid(p.width, p.height, p.atmosphere, p.altitude_m)
    p0 = 0.5 if computed else 0.1
    if progress:
        progress(p0, "sky")
    res = _bake_one(request, p, model, grid, progress, p0=p0)
    res.timings = {"plan_s": t_plan, "model_s": t_model, "model_reused": reused,
                   **res.timings, "total_s": time.perf_counter() - t_all}
    return res


def timelapse_requests(request: BakeRequest, times: Iterable[_dt.datetime],
                       output_pattern: str = "frame_{:04d}.exr") -> list[BakeRequest]:
    """The frames :func:`bake_timelapse` bakes: one request per instant, named
    and placed as it describes (RequestError for a bad pattern or instant)."""
    if request.sun_elevation_deg is not None:
        raise RequestError("bake_timelapse moves the sun by time: give a request without "
                           "sun_elevation_deg/sun_azimuth_deg")
    times = list(times)
    if not times:
        raise RequestError("times must list at least one instant")
    if not isinstance(output_pattern, str) or not output_pattern.lower().endswith(".exr"):
        raise RequestError(f"output_pattern = {output_pattern!r} must be a str ending in .exr")
    try:
        names = [output_pattern.format(i) for i in range(len(times))]
    except (IndexError, KeyError, ValueError) as e:
        raise RequestError(f"output_pattern = {output_pattern!r} is not a format with one "
                           f"index field (e.g. 'frame_{{:04d}}.exr'): {e}") from None
    if len(set(names)) != len(names):
        raise RequestError(f"output_pattern = {output_pattern!r} gives the same name to "
                           "several frames; include {} for the frame index")
    base = os.path.dirname(request.output_exr) if request.output_exr else ""
    frames = []
    for i, (t_i, name) in enumerate(zip(times, names, strict=True)):
        path = name if os.path.dirname(name) else os.path.join(base, name)
        png = (os.path.splitext(path)[0] + ".png") if request.output_png else None
        try:
            r = dataclasses.replace(request, when=t_i, output_exr=path, output_png=png)
        except RequestError as e:
            raise RequestError(f"times[{i}]: {e}") from None
        frames.append(r)
    return frames


def bake_timelapse(request: BakeRequest, times: Iterable[_dt.datetime],
                   output_pattern: str = "frame_{:04d}.exr",
                   progress: Callable[[float, str], None] | None = None) -> list[BakeResult]:
    """Bake one frame per instant in ``times`` (aware datetimes) with one model.

    The model (and its precomputed tables), the direction grid and the
    ground mask are built once; each frame only moves the sun. Frame ``i``
    is written to ``output_pattern.format(i)``; a pattern without a
    directory goes into ``request.output_exr``'s directory (or the current
    one). If ``request.output_png`` is set, a PNG goes beside each EXR with
    the same stem. Every frame's plan is checked (sun within the model's
    range, paths writable) before the first is computed. Results keep no
    image once written (``image`` None) to bound memory.
    """
    from .plan import plan as make_plan
    frames = timelapse_requests(request, times, output_pattern)
    plans = []
    for i, r in enumerate(frames):
        try:
            plans.append(make_plan(r, probe_cache=False))
            output.preflight(r)
        except ValueError as e:
            raise type(e)(f"times[{i}] ({r.when.isoformat() if r.when else ''}): {e}") from None

    def precompute_progress(f: float, m: str = "") -> None:
        if progress is not None:
            progress(0.0, f"precompute {m}".strip())

    t = time.perf_counter()
    built = build_model(plans[0], precompute_progress if progress else None,
                        prepare=any(p.night is None or p.night.needs_model_sky for p in plans))
    model, reused = built.model, built.reused
    plans[0] = dataclasses.replace(plans[0], cache=built.cache)
    t_model = time.perf_counter() - t
    grid = make_grid(plans[0].width, plans[0].height, plans[0].atmosphere, plans[0].altitude_m)
    results = []
    n = len(frames)
    for i, (r, p) in enumerate(zip(frames, plans, strict=True)):
        def sub(frac, stage, i=i):
            if progress:
                progress((i + frac) / n, f"frame {i + 1}/{n} {stage}")
        t0 = time.perf_counter()
        res = _bake_one(r, p, model, grid, sub, keep_image=not (r.output_exr or r.output_png))
        res.timings = {"model_s": t_model if i == 0 else 0.0,
                       "model_reused": reused or i > 0, **res.timings,
                       "total_s": time.perf_counter() - t0 + (t_model if i == 0 else 0.0)}
        results.append(res)
    return results
