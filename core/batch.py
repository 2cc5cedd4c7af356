"""Batch plans: many bakes from one TOML file (``skybake batch``).

Batch plan (TOML)::

    [defaults]              # optional; any key of a [[bake]] entry
    preset = "earth"
    width = 1024

    [[bake]]
    output = "out/noon.exr" # required (or output_exr)
    png = "out/noon.png"    # optional (or output_png)
    lat = 48.1              # or latitude_deg; likewise lon, elevation,
    lon = 11.6              # time (TOML offset datetime or ISO 8601 string),
    time = 2026-06-21T12:00:00+02:00   # sun_elevation/sun_azimuth, ...

    [[bake]]                # a time-lapse entry: times + output_pattern
    output = "out/day/frame.exr"       # directory for the frames
    times = [2026-06-21T06:00:00Z, 2026-06-21T07:00:00Z]
    output_pattern = "frame_{:04d}.exr"

Keys are BakeRequest field names or the CLI names (lat, lon, elevation, time,
sun_elevation, sun_azimuth, north_offset, altitude, exposure, albedo,
output, png), e.g. ``exr_precision = "half"`` ("half", "float" or "auto", the
default; as ``skybake bake --exr-precision``). Relative paths are relative to
the plan file's directory.
"""
from __future__ import annotations

import os
import time
from typing import TYPE_CHECKING, Any

from .request import UsageError, parse_time

if TYPE_CHECKING:
    import datetime as _dt

    from .request import BakeRequest

#: One batch entry: the request, its instants (a time-lapse) or None, its output pattern.
Job = tuple["BakeRequest", "list[_dt.datetime] | None", "str | None"]

__all__ = ["load_batch", "run_job", "ALIASES"]


ALIASES = {
    "lat": "latitude_deg", "latitude": "latitude_deg", "lon": "longitude_deg",
    "longitude": "longitude_deg", "elevation": "elevation_m", "time": "when",
    "sun_elevation": "sun_elevation_deg", "sun_azimuth": "sun_azimuth_deg",
    "north_offset": "north_offset_deg", "altitude": "altitude_m", "exposure": "exposure_ev",
    "albedo": "ground_albedo", "output": "output_exr", "exr": "output_exr",
    "png": "output_png", "wavelengths": "wavelengths_nm",
}
_BATCH_ONLY = ("times", "output_pattern")


def _entry_request(entry: dict, where: str, base_dir: str) -> Job:
    """One plan entry -> (BakeRequest, times or None, output_pattern or None)."""
    import dataclasses

    from .bake import BakeRequest
    fields = {f.name for f in dataclasses.fields(BakeRequest)} - {"make_dirs"}
    kw, times, pattern = {}, None, None
    for k, v in entry.items():
        name = ALIASES.get(k, k)
        if k == "times":
            if not isinstance(v, list) or not v:
                raise UsageError(f"{where}.times must be a non-empty list of date-times")
            times = [parse_time(t, f"{where}.times[{i}]") for i, t in enumerate(v)]
            continue
        if k == "output_pattern":
            pattern = v
            continue
        if name not in fields:
            raise UsageError(f"{where}: unknown key {k!r}; allowed: "
                             f"{', '.join(sorted(fields | set(ALIASES) | set(_BATCH_ONLY)))}")
        if name in kw:
            raise UsageError(f"{where}: {k!r} given twice (as {name})")
        if name == "when":
            v = parse_time(v, f"{where}.{k}")
        if name in ("output_exr", "output_png", "cache_dir") and isinstance(v, str):
            v = v if os.path.isabs(v) else os.path.join(base_dir, v)
        if name == "preset" and isinstance(v, str) and (v.endswith(".toml") or "/" in v) \
                and not os.path.isabs(v):
            v = os.path.join(base_dir, v)
        kw[name] = v
    if not kw.get("output_exr"):
        raise UsageError(f"{where}: 'output' (the EXR path) is required")
    if times is not None and kw.get("when") is not None:
        raise UsageError(f"{where}: give 'time' or 'times', not both")
    if pattern is not None and times is None:
        raise UsageError(f"{where}: 'output_pattern' needs 'times'")
    try:
        req = BakeRequest(make_dirs=True, **kw)
    except (TypeError, ValueError) as e:
        raise UsageError(f"{where}: {e}") from None
    return req, times, pattern


def load_batch(path: str) -> list[Job]:
    """Parse and validate a batch plan; UsageError naming the bad entry."""
    import tomllib
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise UsageError(f"batch plan {path!r} does not exist") from None
    except tomllib.TOMLDecodeError as e:
        raise UsageError(f"{path}: malformed TOML: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise UsageError(f"{path}: cannot read: {e}") from None
    extra = set(data) - {"defaults", "bake"}
    if extra:
        raise UsageError(f"{path}: unknown top-level key(s) {sorted(extra)}; "
                         "allowed: [defaults], [[bake]]")
    defaults = data.get("defaults", {})
    if not isinstance(defaults, dict):
        raise UsageError(f"{path}: [defaults] must be a table")
    entries = data.get("bake")
    if not isinstance(entries, list) or not entries:
        raise UsageError(f"{path}: no [[bake]] entries")
    base = os.path.dirname(os.path.abspath(path))
    jobs = []
    for i, entry in enumerate(entries):
        where = f"{os.path.basename(path)}: bake[{i}]"
        if not isinstance(entry, dict):
            raise UsageError(f"{where} must be a table")
        jobs.append(_entry_request({**defaults, **entry}, where, base))
    outs: dict[str, int] = {}
    for i, (req, times, _) in enumerate(jobs):
        if times is None:
            assert req.output_exr is not None          # a single bake names its output
            o = os.path.abspath(req.output_exr)
            if o in outs:
                raise UsageError(f"{os.path.basename(path)}: bake[{i}] writes {req.output_exr}, "
                                 f"as bake[{outs[o]}] does")
            outs[o] = i
    return jobs


def run_job(job: Job) -> dict[str, Any]:
    """Worker: one bake or time-lapse; returns a JSON-ready summary (never raises)."""
    from . import bake as bk
    req, times, pattern = job
    t0 = time.perf_counter()
    try:
        if times is None:
            r = bk.bake(req)
            return {"ok": True, "outputs": [r.exr_path] + ([r.png_path] if r.png_path else []),
                    "sun": r.sun.to_dict(), "seconds": time.perf_counter() - t0}
        rs = bk.bake_timelapse(req, times, pattern or "frame_{:04d}.exr")
        return {"ok": True, "outputs": [r.exr_path for r in rs],
                "sun": [r.sun.to_dict() for r in rs], "seconds": time.perf_counter() - t0}
    except ValueError as e:
        return {"ok": False, "usage": True, "error": f"{type(e).__name__}: {e}"}
    except Exception as e:  # noqa: BLE001 - reported per entry, batch goes on
        return {"ok": False, "usage": False, "error": f"{type(e).__name__}: {e}"}


