"""The live preview's stand-in against the exact preview it replaces, in one run.

Run on demand: ``.venv/bin/python benchmarks/bench_preview.py [--width 512]``.

For atmospheres and cameras whose bruneton08 tables are not at hand (a fresh
cache folder), a live preview is baked by ``core.pipeline.preview.stand_in``
(hillaire20) instead of the exact bake, which would first compute the
tables. Per case: the stand-in preview's time, the exact preview's (tables
included), and how far the stand-in's sky is from the exact one (mean
absolute difference over the upper hemisphere, relative to its mean).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings

import numpy as np

CASES = (("earth-bodhaine", 0.0), ("earth", 1000.0), ("earth-hazy", 1000.0), ("mars", 0.0))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=512, help="preview width (height = width / 2)")
    ap.add_argument("--sun-elevation", type=float, default=25.0)
    a = ap.parse_args(argv)
    if a.width < 8:
        print(f"--width must be >= 8, got {a.width}", file=sys.stderr)
        return 2
    from skybake.core.pipeline import bake, preview
    from skybake.core.pipeline.request import BakeRequest
    print(f"{'case':22s} {'stand-in':>9s} {'exact':>8s} {'ratio':>6s} {'sky off by':>10s}")
    with tempfile.TemporaryDirectory() as tmp:
        for preset, alt in CASES:
            req = BakeRequest(preset=preset, altitude_m=alt, sun_elevation_deg=a.sun_elevation,
                              sun_azimuth_deg=140.0, width=a.width, height=a.width // 2,
                              cache_dir=os.path.join(tmp, "cache"),
                              output_exr=os.path.join(tmp, "sky.exr"))
            fast = preview.stand_in(req)
            if fast is None:
                print(f"{preset + f' @ {alt:g} m':22s} no stand-in (tables at hand)")
                continue
            t = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                approx = bake.bake(fast)
            t_fast = time.perf_counter() - t
            t = time.perf_counter()
            exact = bake.bake(req)
            t_exact = time.perf_counter() - t
            up = slice(0, a.width // 4)
            x = approx.image[up, :, :3].astype(np.float64)
            y = exact.image[up, :, :3].astype(np.float64)
            off = float(np.abs(x - y).mean() / y.mean())
            print(f"{preset + f' @ {alt:g} m':22s} {t_fast:8.2f}s {t_exact:7.2f}s "
                  f"{t_fast / t_exact:6.2f} {100 * off:9.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
