"""Tables for every altitude against the camera's own slice: the sky each gives.

A camera above the ground reads tables that hold every altitude
(``Bruneton08._altitudes``); before, it had a slice at its own altitude. This
compares the two at default settings, 12 wavelengths, no cache, no atlas,
for each preset, camera height and sun elevation: over 6000 random
directions, the views at least 1 % as bright as the brightest per
wavelength, the RMS and largest relative difference (%), what each
precompute cost (the fastest of ``--repeat``, the two rules alternated) and
the size of each one's disk-cache entry (and of a ground camera's).

    .venv/bin/python benchmarks/altitude_tables.py
    .venv/bin/python benchmarks/altitude_tables.py --presets earth-hazy --altitudes 1000,8000
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from skybake.core.cache import store as cache
from skybake.core.medium import presets
from skybake.core.models.bruneton08.model import Bruneton08
from skybake.core.models.bruneton08.tables import tables_to_arrays
from skybake.core.pipeline.plan import default_wavelengths

SUNS_DEG = (90.0, 60.0, 30.0, 15.0, 5.0, 0.0, -4.0, -8.0)


def _sky(m: Bruneton08, v: np.ndarray, alt: float, wl: np.ndarray) -> list[np.ndarray]:
    out = []
    for e in SUNS_DEG:
        s = np.array([np.cos(np.radians(e)), 0.0, np.sin(np.radians(e))])
        out.append(np.asarray(m.radiance(v, s, alt, wavelengths_nm=wl)))
    return out


def _entry_mib(tab) -> float:
    """Size (MiB) of the disk-cache entry of tables ``tab``, as a bake stores it."""
    name = "size-" + cache.key("entry")
    with tempfile.TemporaryDirectory() as d:
        cache.save(name, tables_to_arrays(tab), d)
        return os.path.getsize(os.path.join(d, name + ".npz")) / 2 ** 20


def _model(atm, former: bool) -> Bruneton08:
    m = Bruneton08(atm, atlas=False, use_cache=False, altitude_slice=True)
    if former:                                   # the former rule: the camera's own slice
        m._altitudes = lambda a: [float(min(a, atm.thickness_m))]
    return m


def compare(preset: str, alt: float, n_dirs: int = 6000, repeat: int = 2) -> dict:
    atm = presets.load(preset)
    wl = default_wavelengths()
    v = np.random.default_rng(1).normal(size=(n_dirs, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    times: dict[str, float] = {}
    sizes: dict[str, float] = {}
    built: dict[str, Bruneton08] = {}
    for i in range(repeat):                      # alternated, the fastest of each kept
        for name in (("own", "every") if i % 2 == 0 else ("every", "own")):
            m = _model(atm, name == "own")
            t0 = time.perf_counter()
            tab = m.tables(wl, alt)
            times[name] = min(times.get(name, np.inf), time.perf_counter() - t0)
            assert (tab.r_values is None) == (name == "every")
            sizes[name], built[name] = _entry_mib(tab), m
    every, own = built["every"], built["own"]
    rows = []
    for e, a, b in zip(SUNS_DEG, _sky(every, v, alt, wl), _sky(own, v, alt, wl), strict=True):
        bright = b > 0.01 * b.max(axis=0)
        rel = (a - b)[bright] / b[bright]
        rows.append((e, float(np.sqrt(np.mean(rel ** 2))) * 100, float(np.abs(rel).max()) * 100))
    sizes["ground"] = _entry_mib(own.tables(wl, 0.0))      # a ground camera's slice
    return {"preset": preset, "altitude_m": alt, "seconds": times, "rows": rows,
            "entry_mib": sizes}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--presets", default="earth,earth-hazy,mars")
    ap.add_argument("--altitudes", default="1000", help="camera heights (m), comma-separated")
    ap.add_argument("--repeat", type=int, default=2, help="precomputes of each rule, alternated")
    a = ap.parse_args(argv)
    print("| preset | camera | tables: every altitude / own slice | cache entry: every / own"
          " / ground camera | "
          + " | ".join(f"sun {e:g} deg" for e in SUNS_DEG) + " |")
    print("|---|---|---|---|" + "---|" * len(SUNS_DEG))
    for p in a.presets.split(","):
        for alt in (float(x) for x in a.altitudes.split(",")):
            r = compare(p.strip(), alt, repeat=a.repeat)
            cells = " | ".join(f"{rms:.3f} / {mx:.2f} %" for _, rms, mx in r["rows"])
            mib = r["entry_mib"]
            print(f"| {p} | {alt:g} m | {r['seconds']['every']:.1f} / {r['seconds']['own']:.1f} s"
                  f" | {mib['every']:.1f} / {mib['own']:.1f} / {mib['ground']:.1f} MiB"
                  f" | {cells} |", flush=True)
    print("\n(RMS / largest relative difference over the views at least 1 % as bright as the "
          "brightest)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
