"""Aerial perspective of bruneton08 against the independent march, and the sky at the end.

Run on demand::

    python benchmarks/aerial_accuracy.py --preset earth-hazy --suns 90,30,5
    python benchmarks/aerial_accuracy.py --preset earth --suns=-3,-6
    python benchmarks/aerial_accuracy.py --preset earth-hazy --suns 30 --arbiter \\
        --views=-0.9,-0.5,0.5,5,40 --paths 262144
    python benchmarks/aerial_accuracy.py --preset earth-hazy --suns 30,5 --tie \\
        [--ray-samples 48]
    python benchmarks/aerial_accuracy.py --preset earth --suns=30,5,-6 --density

The sweep is the slow test's (``tests/core/aerial/test_aerial_physics.py``:
a 1 km camera, views -10..90 deg at azimuth 30 deg, the sun at azimuth 180 deg,
100 m - 300 km, the default tables), with that file's oracle (a dense march
stopping at the top of the atmosphere, its scattering density a sphere
quadrature of the model's own sky); each case's signed error of S at 440 / 550
/ 680 nm, its single-scattering part, and of T, is printed, ``*`` past 1 % (S)
or 0.1 % (T). ``--arbiter`` instead sets three radiances of whole rays from the
camera beside the Monte Carlo solver (``evaluation.montecarlo``): the sky the
model renders, the march through J alone (the tie to the tables' orders >= 2
switched off), and the aerial in-scatter at the top of the atmosphere.
``--tie`` prints, for rays from cameras at 0, 1 and 3 km just above their
horizon, the tables' orders >= 2 over the march's (the tie factor; 1 where the
tables' precompute resolves the ray), on tables computed here (the atlas off;
``--ray-samples`` sets the orders >= 2 precompute's nodes per ray).
``--density`` sets the march's scattering density J (at its own nodes: the
ground, a whole-degree sun, the test's four node directions) beside the oracle's sphere
quadrature of the same sky, for the precompute's source nodes and the march's.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tests", "core", "aerial"))
sys.path.insert(0, os.path.join(ROOT, "tests", "helpers"))

import test_aerial_physics as oracle  # noqa: E402  (the test's oracle, after sys.path)

from skybake.core import models  # noqa: E402
from skybake.core.medium import presets  # noqa: E402
from skybake.core.models.bruneton08 import aerial as ap  # noqa: E402

ALT_M = 1000.0
VIEW_AZ, SUN_AZ = 30.0, 180.0


def _pct(x: np.ndarray) -> str:
    return "[" + " ".join(f"{100 * v:+6.2f}" for v in np.ravel(x)) + "]"


def sweep(m, suns: list[float], views: list[float]) -> float:
    """Print each case; return the worst |S error|."""
    worst = 0.0
    for el in views:
        for sun_el in suns:
            D, (T, S, S1), (T_o, S_o, S1_o) = oracle._sweep_case(m, el, sun_el, ALT_M)
            for i, d in enumerate(D):
                eS = S[i] / np.maximum(S_o[i], 1e-30) - 1
                e1 = np.where(S1_o[i] > 0, S1[i] / np.maximum(S1_o[i], 1e-300) - 1, 0.0)
                eT = np.abs(T[i] / T_o[i] - 1).max()
                worst = max(worst, float(np.abs(eS).max()))
                flag = "*" if np.abs(eS).max() > 0.01 or eT > 1e-3 else " "
                print(f"{flag} view {el:6.1f} sun {sun_el:5.1f} D {d:9.0f} m  S {_pct(eS)}  "
                      f"single {_pct(e1)}  T {100 * eT:.3f} %", flush=True)
    return worst


def against_arbiter(m, atm, sun_el: float, views: list[float], paths: int, seed: int) -> None:
    from skybake.evaluation.montecarlo import MonteCarloSolver
    v = np.array([oracle._dir(e, VIEW_AZ) for e in views])
    s = oracle._dir(sun_el, SUN_AZ)
    sky = m.radiance(v, s, ALT_M, oracle.WL, ground=False)
    _, tied, _ = m.aerial(v, [1.0e7], s, ALT_M, oracle.WL)
    ratio = ap.table_ratio
    try:
        ap.table_ratio = lambda tab, r0, mu, mus, nu, g, st, marched: np.ones_like(marched)
        _, march, _ = m.aerial(v, [1.0e7], s, ALT_M, oracle.WL)
    finally:
        ap.table_ratio = ratio
    t0 = time.perf_counter()
    mc = MonteCarloSolver(atm, oracle.WL, workers=2).radiance(v, s, ALT_M, paths=paths,
                                                              seed=seed, ground=False)
    print(f"Monte Carlo: {paths} paths per view, {time.perf_counter() - t0:.0f} s; "
          f"signed % against it at 440 / 550 / 680 nm")
    for i, e in enumerate(views):
        L = mc.radiance[i]
        print(f"view {e:6.2f}: sky {_pct(sky[i] / L - 1)}  march through J "
              f"{_pct(march[i, 0] / L - 1)}  aerial to the top {_pct(tied[i, 0] / L - 1)}  "
              f"MC s.e. {_pct(mc.stderr[i] / L)}", flush=True)


def tie(m, suns: list[float]) -> None:
    """The tie factor (tables / march, orders >= 2 of the whole ray) near the horizon."""
    rec: dict = {}
    ratio = ap.table_ratio

    def spy(*args):
        rec["f"] = ratio(*args)
        return rec["f"]
    ap.table_ratio = spy
    try:
        for alt in (0.0, 1000.0, 3000.0):
            r0 = m.atmosphere.bottom_radius_m + alt
            hor = -np.degrees(np.arccos(m.atmosphere.bottom_radius_m / r0))
            above = np.array([0.02, 0.1, 0.2, 0.4, 0.8, 1.0, 1.2, 2.0, 5.0])
            v = np.array([oracle._dir(hor + e, VIEW_AZ) for e in above])
            for sun_el in suns:
                m.aerial(v, [1.0e7], oracle._dir(sun_el, SUN_AZ), alt, oracle.WL)
                f = rec["f"]                                # one block of rays: (N, W)
                worst = np.abs(f - 1).max(axis=1).argmax()
                per_view = " ".join(f"{e:.2f}:{100 * (x - 1):+.1f}"
                                    for e, x in zip(above, f[:, 0], strict=True))
                print(f"camera {alt:5.0f} m, sun {sun_el:5.1f}: largest |tables/march - 1| "
                      f"{_pct(np.abs(f - 1).max(axis=0))} at {above[worst]:.2f} deg above "
                      f"the horizon; at 440 nm by degrees above it {per_view}", flush=True)
    finally:
        ap.table_ratio = ratio


def density(m, suns: list[float]) -> None:
    """Worst signed error of J at the test's node directions, per source quadrature."""
    st_m = m.multiple_settings or m.settings
    for sun_el in suns:
        for src in ((st_m.density_theta, st_m.density_phi), ap.density_sources(st_m)):
            e = oracle._density_errors(m, sun_el, src)
            worst = e[np.abs(e).argmax(axis=0), np.arange(e.shape[1])]
            print(f"sun {sun_el:5.1f} deg, sources {src[0]} x {src[1]}: worst J error "
                  f"{_pct(worst)}", flush=True)


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x.strip()]


def main(argv: list[str] | None = None) -> int:
    ap_ = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap_.add_argument("--preset", default="earth")
    ap_.add_argument("--suns", default="90,30,5", help="sun elevations, deg (use --suns=-3,-6)")
    ap_.add_argument("--views", default=",".join(str(e) for e in oracle.SWEEP_ELS),
                     help="view elevations, deg")
    ap_.add_argument("--arbiter", action="store_true",
                     help="whole rays against the Monte Carlo solver (first sun only)")
    ap_.add_argument("--paths", type=int, default=65536)
    ap_.add_argument("--seed", type=int, default=3)
    ap_.add_argument("--tie", action="store_true",
                     help="tables / march near the horizon, tables computed here")
    ap_.add_argument("--density", action="store_true",
                     help="the march's scattering density against the oracle's quadrature")
    ap_.add_argument("--ray-samples", type=int, default=None,
                     help="with --tie: the orders >= 2 precompute's nodes per ray")
    a = ap_.parse_args(argv)
    atm = presets.load(a.preset)
    t0 = time.perf_counter()
    if a.tie:
        kw: dict = {"use_cache": False, "atlas": False}
        if a.ray_samples:
            from dataclasses import replace

            from skybake.core.models.bruneton08.model import default_multiple_settings
            kw["multiple_settings"] = replace(default_multiple_settings(atm),
                                              ray_samples=a.ray_samples)
        m = models.get("bruneton08", atm, **kw)
    else:
        m = models.get("bruneton08", atm)
    m.prepare(oracle.WL, 0.0)
    print(f"{a.preset}: tables {time.perf_counter() - t0:.1f} s; camera {ALT_M:.0f} m, "
          f"view azimuth {VIEW_AZ:.0f}, sun azimuth {SUN_AZ:.0f} deg; "
          f"J sources {ap.density_sources(m.multiple_settings or m.settings)}")
    if a.density:
        density(m, _floats(a.suns))
    elif a.tie:
        tie(m, _floats(a.suns))
    elif a.arbiter:
        against_arbiter(m, atm, _floats(a.suns)[0], _floats(a.views), a.paths, a.seed)
    else:
        worst = sweep(m, _floats(a.suns), _floats(a.views))
        print(f"worst |S error| {100 * worst:.2f} % ({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
