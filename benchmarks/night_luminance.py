"""Zenith and horizon luminance of the baked sky over 24 hours, on a log scale.

Run on demand (never from the tests)::

    .venv/bin/python benchmarks/night_luminance.py                  # docs/night_luminance.png
    .venv/bin/python benchmarks/night_luminance.py --width 256 --out /tmp/n.png

Bakes ``bake_timelapse`` frames every ``--step`` minutes for 24 hours at
one place (default: latitude 40 N, longitude 0, from 2026-01-08 12:00 UTC:
a January night with a half Moon rising after midnight) with the default
model and grid, and plots the luminance (cd m^-2) of the zenith (the top
row's mean) and of the horizon (the azimuth mean of the row nearest 1 deg
elevation). The stars are left out of the curves (point sources); the dark
sky, the Moon's sky and the sun's are in. Vertical ticks mark the sun at 0,
-6, -12 and -18 deg and the Moon's rise and set. Drawn with numpy into a
PNG (core.images.png), labels in core.images.contact_sheet's font. Prints the frames'
luminances as a table and checks the time-lapse rule of the tests (no frame-to-frame
step beyond the sky's own change there plus 2 %; exit 1 if one is).
"""
from __future__ import annotations

import argparse
import datetime as dt
import math
import os
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# Plot layout (pixels) and colours.
_W, _H, _LEFT, _RIGHT, _TOP, _BOTTOM = 1200, 640, 90, 30, 50, 70
_BG, _GRID, _AXIS, _TEXT = (255, 255, 255), (225, 225, 225), (60, 60, 60), (20, 20, 20)
_ZENITH, _HORIZON, _SUN, _MOON = (30, 90, 200), (220, 110, 20), (200, 40, 40), (110, 110, 110)
_DECADES = (-6, 5)                      # log10 cd/m^2 range of the plot


def bake_series(lat: float, lon: float, start: dt.datetime, hours: float, step_min: float,
                width: int, cache_dir: str | None) -> dict:
    """Luminance of the zenith and the horizon per frame, and what each frame held."""
    from skybake.core.colour import convert as colour
    from skybake.core.images import exr
    from skybake.core.pipeline import bake
    times = [start + dt.timedelta(minutes=step_min * i)
             for i in range(int(round(hours * 60 / step_min)) + 1)]
    with tempfile.TemporaryDirectory() as tmp:
        req = bake.BakeRequest(when=times[0], latitude_deg=lat, longitude_deg=lon, width=width,
                               stars="off", cache_dir=cache_dir,
                               output_exr=os.path.join(tmp, "frame.exr"))
        t0 = time.perf_counter()
        results = bake.bake_timelapse(req, times, "f_{:04d}.exr")
        seconds = time.perf_counter() - t0
        h = width // 2
        elev = 90.0 - 180.0 * (np.arange(h) + 0.5) / h
        row = int(np.argmin(np.abs(elev - 1.0)))
        zen, hor = [], []
        for r in results:
            img = exr.read_exr(r.exr_path)[0][..., :3].astype(np.float64)
            y = colour.rgb_luminance(img, r.plan.colorspace) * colour.K_M_LM_PER_W
            zen.append(float(y[0].mean()))
            hor.append(float(y[row].mean()))
    return {"times": times, "zenith": np.array(zen), "horizon": np.array(hor),
            "sun": np.array([r.plan.sun.elevation_deg for r in results]),
            "moon": np.array([r.plan.night.moon.elevation_deg if r.plan.night.moon else np.nan
                              for r in results]),
            "horizon_elevation_deg": float(elev[row]), "seconds": seconds}


def _line(img: np.ndarray, x0: float, y0: float, x1: float, y1: float, colour, width: int = 2):
    n = int(max(abs(x1 - x0), abs(y1 - y0)) * 2) + 2
    xs = np.linspace(x0, x1, n)
    ys = np.linspace(y0, y1, n)
    for dx in range(-(width // 2), width - width // 2):
        for dy in range(-(width // 2), width - width // 2):
            xi = np.clip(np.round(xs + dx).astype(int), 0, img.shape[1] - 1)
            yi = np.clip(np.round(ys + dy).astype(int), 0, img.shape[0] - 1)
            img[yi, xi] = colour


def _crossings(hours: np.ndarray, values: np.ndarray, level: float) -> list[tuple[float, bool]]:
    """(hour, rising) where ``values`` crosses ``level``."""
    out = []
    for i in range(values.size - 1):
        a, b = values[i] - level, values[i + 1] - level
        if np.isfinite(a) and np.isfinite(b) and a * b < 0:
            out.append((float(hours[i] + (hours[i + 1] - hours[i]) * a / (a - b)), b > a))
    return out


def plot(series: dict, title: str) -> np.ndarray:
    """The figure as an (H, W, 3) uint8 array."""
    from skybake.core.images.contact_sheet import draw_text, text_width
    img = np.full((_H, _W, 3), _BG, dtype=np.uint8)
    t = series["times"]
    hours = np.array([(x - t[0]).total_seconds() / 3600.0 for x in t])
    lo, hi = _DECADES

    def x_of(hr: float) -> float:
        return _LEFT + (_W - _LEFT - _RIGHT) * hr / hours[-1]

    def y_of(lg: float) -> float:
        return _TOP + (_H - _TOP - _BOTTOM) * (hi - lg) / (hi - lo)
    for d in range(lo, hi + 1):
        y = y_of(d)
        _line(img, _LEFT, y, _W - _RIGHT, y, _GRID, 1)
        label = f"1e{d:+d}"
        draw_text(img, _LEFT - 8 - text_width(label), int(y) - 8, label, _TEXT)
    for hr in range(0, int(hours[-1]) + 1, 3):
        x = x_of(hr)
        _line(img, x, _TOP, x, _H - _BOTTOM, _GRID, 1)
        clock = (t[0] + dt.timedelta(hours=hr)).strftime("%H:%M")
        draw_text(img, int(x) - text_width(clock) // 2, _H - _BOTTOM + 8, clock, _TEXT)
    _line(img, _LEFT, _TOP, _LEFT, _H - _BOTTOM, _AXIS, 2)
    _line(img, _LEFT, _H - _BOTTOM, _W - _RIGHT, _H - _BOTTOM, _AXIS, 2)
    for level, name in ((0.0, "sun 0"), (-6.0, "-6"), (-12.0, "-12"), (-18.0, "-18")):
        for hr, _ in _crossings(hours, series["sun"], level):
            x = x_of(hr)
            _line(img, x, _H - _BOTTOM - 14, x, _H - _BOTTOM, _SUN, 2)
            draw_text(img, int(x) - text_width(name) // 2, _H - _BOTTOM - 34, name, _SUN)
    for hr, rising in _crossings(hours, series["moon"], 0.0):
        x = x_of(hr)
        _line(img, x, _TOP, x, _TOP + 14, _MOON, 2)
        label = "Moon rises" if rising else "Moon sets"
        draw_text(img, int(x) - (text_width(label) + 4 if x > _W / 2 else -4), _TOP + 2, label,
                  _MOON)
    for key, col in (("zenith", _ZENITH), ("horizon", _HORIZON)):
        lg = np.log10(np.maximum(series[key], 10.0 ** lo))
        for i in range(hours.size - 1):
            _line(img, x_of(hours[i]), y_of(lg[i]), x_of(hours[i + 1]), y_of(lg[i + 1]), col, 3)
    draw_text(img, _LEFT, 12, title, _TEXT)
    legend = [("zenith", _ZENITH),
              (f"horizon ({series['horizon_elevation_deg']:.1f} deg up, azimuth mean)", _HORIZON)]
    x = int(x_of(hours[-1] * 0.38))
    for k, (s, col) in enumerate(legend):
        y = int(y_of(2.0)) + 22 * k
        _line(img, x, y + 8, x + 22, y + 8, col, 3)
        draw_text(img, x + 30, y, s, _TEXT)
    draw_text(img, 8, _TOP - 24, "luminance, cd/m^2", _TEXT)
    axis = "time (UTC), 10-minute frames"
    draw_text(img, (_W - text_width(axis)) // 2, _H - 30, axis, _TEXT)
    return img


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--lat", type=float, default=40.0)
    p.add_argument("--lon", type=float, default=0.0)
    p.add_argument("--start", default="2026-01-08T12:00+00:00", help="ISO 8601 with offset")
    p.add_argument("--hours", type=float, default=24.0)
    p.add_argument("--step", type=float, default=10.0, help="minutes between frames")
    p.add_argument("--width", type=int, default=1024, help="texture width (height = width/2)")
    p.add_argument("--cache-dir", default=None)
    p.add_argument("--out", default=os.path.join(ROOT, "docs", "night_luminance.png"))
    a = p.parse_args(argv)
    from skybake.core.images import png
    from skybake.core.pipeline.request import parse_time
    start = parse_time(a.start, "--start")
    s = bake_series(a.lat, a.lon, start, a.hours, a.step, a.width, a.cache_dir)
    title = (f"Skybake: zenith and horizon luminance over {a.hours:g} h at {a.lat:g} N "
             f"{a.lon:g} E from {start.isoformat()} (bruneton08, {a.width}x{a.width // 2}, "
             "dark sky and Moon, no stars)")
    png.write_png(a.out, plot(s, title))
    print(f"wrote {a.out} ({len(s['times'])} frames in {s['seconds']:.0f} s)")
    print("time (UTC)         sun deg  moon deg   zenith cd/m2  horizon cd/m2")
    for t, su, mo, z, h in zip(s["times"], s["sun"], s["moon"], s["zenith"], s["horizon"],
                               strict=True):
        moon = f"{mo:8.2f}" if math.isfinite(mo) else "       -"
        print(f"{t:%Y-%m-%d %H:%M}  {su:7.2f}  {moon}  {z:13.4g}  {h:13.4g}")
    # the time-lapse rule of the tests (tests/helpers/continuity.py): no step beyond the
    # sky's own change there plus 2 %
    sys.path.insert(0, os.path.join(ROOT, "tests", "helpers"))
    from continuity import continuity_violations, worst_excess
    bad = 0
    for name in ("zenith", "horizon"):
        v = continuity_violations(s[name])
        i, m = worst_excess(s[name])
        bad += len(v)
        print(f"continuity, {name}: {len(v)} step(s) beyond the sky's own change + 2 %; "
              f"the largest departure beyond its own change {100 * (m + 0.02):+.2f} % "
              f"(frame {i}, {s['times'][i]:%H:%M} UTC, sun {s['sun'][i]:.1f} deg)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
