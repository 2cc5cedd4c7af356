"""Tables for every altitude against the camera's own slice: the sky each gives.

A camera above the ground reads tables that hold every altitude
(``Bruneton08._altitudes``); before, it had a slice at its own altitude. This
compares the two at default settings, 12 wavelengths, no cache, no atlas,
for each preset, camera height and sun elevation: over 6000 random
directions, the views at least 1 % as bright as the brightest per
wavelength, the RMS and largest relative difference (%), and what each
precompute cost.

    .venv/bin/python benchmarks/altitude_tables.py
    .venv/bin/python benchmarks/altitude_tables.py --presets earth-hazy --altitudes 1000,8000
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from skybake.core.medium import presets
from skybake.core.models.bruneton08.model import Bruneton08
from skybake.core.pipeline.plan import default_wavelengths

SUNS_DEG = (90.0, 60.0, 30.0, 15.0, 5.0, 0.0, -4.0, -8.0)


def _sky(m: Bruneton08, v: np.ndarray, alt: float, wl: np.ndarray) -> list[np.ndarray]:
    out = []
    for e in SUNS_DEG:
        s = np.array([np.cos(np.radians(e)), 0.0, np.sin(np.radians(e))])
        out.append(np.asarray(m.radiance(v, s, alt, wavelengths_nm=wl)))
    return out


def compare(preset: str, alt: float, n_dirs: int = 6000) -> dict:
    atm = presets.load(preset)
    wl = default_wavelengths()
    v = np.random.default_rng(1).normal(size=(n_dirs, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    every = Bruneton08(atm, atlas=False, use_cache=False, altitude_slice=True)
    own = Bruneton08(atm, atlas=False, use_cache=False, altitude_slice=True)
    own._altitudes = lambda a: [float(min(a, atm.thickness_m))]   # the former rule
    times = {}
    for name, m in (("every", every), ("own", own)):
        t0 = time.perf_counter()
        tab = m.tables(wl, alt)
        times[name] = time.perf_counter() - t0
        assert (tab.r_values is None) == (name == "every")
    rows = []
    for e, a, b in zip(SUNS_DEG, _sky(every, v, alt, wl), _sky(own, v, alt, wl), strict=True):
        bright = b > 0.01 * b.max(axis=0)
        rel = (a - b)[bright] / b[bright]
        rows.append((e, float(np.sqrt(np.mean(rel ** 2))) * 100, float(np.abs(rel).max()) * 100))
    return {"preset": preset, "altitude_m": alt, "seconds": times, "rows": rows}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--presets", default="earth,earth-hazy,mars")
    ap.add_argument("--altitudes", default="1000", help="camera heights (m), comma-separated")
    a = ap.parse_args(argv)
    print("| preset | camera | tables: every altitude / own slice | "
          + " | ".join(f"sun {e:g} deg" for e in SUNS_DEG) + " |")
    print("|---|---|---|" + "---|" * len(SUNS_DEG))
    for p in a.presets.split(","):
        for alt in (float(x) for x in a.altitudes.split(",")):
            r = compare(p.strip(), alt)
            cells = " | ".join(f"{rms:.3f} / {mx:.2f} %" for _, rms, mx in r["rows"])
            print(f"| {p} | {alt:g} m | {r['seconds']['every']:.1f} / {r['seconds']['own']:.1f} s"
                  f" | {cells} |", flush=True)
    print("\n(RMS / largest relative difference over the views at least 1 % as bright as the "
          "brightest)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
