"""Batch plans: many bakes from one TOML file (``skybake batch``).

Batch plan (TOML)::

    [defaults]              # optional; any key of a [[bake]] or [[sweep]] entry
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

    [[sweep]]               # a grid: every combination of the lists
    output = "out/{preset}/{place}_{date}_{time:%H%M}_t{turbidity}.exr"
    png = "out/{preset}/{place}_{date}_{time:%H%M}_t{turbidity}.png"   # optional
    presets = ["earth", "earth-hazy"]
    turbidities = [2.0, 4.0]
    places = [{ name = "munich", lat = 48.14, lon = 11.58, timezone = "Europe/Berlin" },
              { name = "quito", lat = -0.18, lon = -78.47, utc_offset = -5 }]
    dates = [2026-03-20, 2026-06-21]   # local dates ...
    times = [07:00:00, "12:00", "17:30"]   # ... and local times of day
    models = ["bruneton08"]
    resolutions = [1024, [2048, 1024]]      # width, [width, height] or "WxH"

Keys are BakeRequest field names or the CLI names (lat, lon, elevation, time,
sun_elevation, sun_azimuth, north_offset, altitude, exposure, albedo,
output, png). Relative paths are relative to the plan file's directory.

Sweeps
------
A sweep's axes are lists; it bakes their product, nested in this order
(the first outermost): ``presets``, ``turbidities``, ``albedos``,
``models``, ``resolutions``, ``exposures``, ``places``, then the time axis
-- ``dates`` x ``times`` (local times of day in each place's zone), or
``times`` alone as instants with a UTC offset, or ``sun_elevations`` x
``sun_azimuths`` (degrees) instead of places in time. A place is a table
``{name, lat, lon, elevation?, utc_offset? | timezone?}`` (``utc_offset``
in hours or '+HH:MM', ``timezone`` an IANA name; a sweep-level
``utc_offset``/``timezone`` is the default; else UTC). Any other key of a
[[bake]] is one value for the whole sweep, and an axis may not be given
with the key it replaces (``presets`` and ``preset``).

``output`` (and ``png``) name each file with Python format fields:
``{preset}`` (the preset's name or file stem), ``{turbidity}``,
``{albedo}``, ``{model}``, ``{width}``, ``{height}``, ``{resolution}``
(WxH), ``{exposure}``, ``{place}``, ``{lat}``, ``{lon}``, ``{elevation}``,
``{date}`` (YYYY-MM-DD), ``{time}`` (the local date-time: ``{time:%H%M}``),
``{sun_elevation}``, ``{sun_azimuth}`` and ``{index}`` (the bake's number in
the sweep). Numbers print as ``%g`` unless given a format (``{turbidity:.1f}``).
An unknown field, a field the bake has no value for, or two bakes of the
plan writing one file is an error naming them.

Runs
----
:func:`core.batch.run.run_batch` bakes the units still to do on an engine
(:mod:`core.batch.engines`: ``local`` or ``dask``), one precompute per
group of bakes sharing tables (:mod:`core.batch.groups`), and keeps the
dataset manifest (:mod:`core.batch.manifest`) up to date; a rerun skips the
bakes whose outputs exist and match their parameters.
"""
from __future__ import annotations

from .planfile import ALIASES, BatchPlan, Unit, load_batch, param_hash

__all__ = ["ALIASES", "BatchPlan", "Unit", "load_batch", "param_hash"]
