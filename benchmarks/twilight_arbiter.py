"""How well the Monte Carlo arbiter sees into twilight: standard error per view band
against run time, and its convergence.

Run on demand (never from the tests)::

    .venv/bin/python benchmarks/twilight_arbiter.py                    # -8, -12 deg, 4096 paths
    .venv/bin/python benchmarks/twilight_arbiter.py --elevations=-8 --paths 262144
    .venv/bin/python benchmarks/twilight_arbiter.py --convergence      # n and 4n, two seeds
    .venv/bin/python benchmarks/twilight_arbiter.py --engines m8.json,m12.json   # judge the engines
    PYTHONPATH=/path/to/other/tree .venv/bin/python benchmarks/twilight_arbiter.py   # another tree

Camera on the ground, the diagnosis's 36 directions (view zenith 10-88 deg x
azimuth 0, 60, 120, 180 deg from the sun; bands 0-30, (30, 60], (60, 80],
(80, 88] deg), 440 / 550 / 680 nm, sun as a disc, ``--workers`` processes
(``evaluation/montecarlo_diagnosis.py``). Per sun elevation: wall time,
vertices, the median and largest standard error of a direction, the standard
error of each band's mean relative radiance (sqrt(sum (s_i / L_i)^2) / n, the
uncertainty of a band mean in the diagnosis's tables), and the paths and
minutes the worst band needs for ``--goal`` per cent at this rate.

``--engines FILE[,FILE...]``: instead of running, bruneton08 and the reference
(default settings) against the saved runs (``--save``), runs of one sun
elevation combined by inverse variance, in the diagnosis's table format.

``--order2 SETTINGS[,SETTINGS...]``: instead of running, bruneton08's order 2
alone (``max_orders`` 2) with orders >= 2 settings changed (``n_r=32``,
``density_phi=24``, ``n_r=32;n_mu=128``; "" for the defaults) against the
Monte Carlo's order 2 of the diagnosis's cached runs
(``montecarlo_diagnosis.mc_result``, ``--paths`` times 4 per direction), at
``--elevations``; ``--twilight-phi-factor 1`` gives the twilight mu_s nodes
the same density azimuths as the others (engine version 7).

``--convergence``: the same at ``--paths`` and four times as many with another
seed; the standard errors' ratio (2 for 1 / sqrt(n)) and how many combined
standard errors the two estimates differ by (seed independence).
docs/reference.md, "Twilight: what the arbiter can see".
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

GOALS = {-8.0: 0.5, -12.0: 1.0}


def run(name, elevation, paths, seed, workers):
    from skybake.evaluation import montecarlo_diagnosis as md
    from skybake.evaluation.montecarlo import MonteCarloSolver
    mc = MonteCarloSolver(md.atmosphere(name), md.WAVELENGTHS_NM, workers=workers)
    t0 = time.perf_counter()
    res = mc.radiance(md.view_dirs(), md.sun_dir(elevation), 0.0, paths=paths, seed=seed)
    dt = time.perf_counter() - t0
    rel = res.stderr / res.radiance
    bands = np.array([np.sqrt(np.sum(rel[m] ** 2, axis=0)) / m.sum() for m in md.band_masks()])
    return {"elevation": elevation, "paths": paths, "seed": seed, "seconds": dt,
            "vertices": int(res.vertices), "radiance": res.radiance.tolist(),
            "stderr": res.stderr.tolist(), "median": np.median(rel, axis=0).tolist(),
            "largest": rel.max(axis=0).tolist(), "bands": bands.tolist()}


def _pct(xs):
    return " / ".join(f"{100 * x:.2f}" for x in xs)


def report(r, goal):
    from skybake.evaluation import montecarlo_diagnosis as md
    worst = float(np.max(r["bands"]))
    need = r["paths"] * (worst / (goal / 100.0)) ** 2
    minutes = r["seconds"] * need / r["paths"] / 60.0
    print(f"sun {r['elevation']:+g} deg, {r['paths']} paths, seed {r['seed']}: "
          f"{r['seconds']:.1f} s, {r['vertices']} vertices")
    print(f"  direction s.e. 440 / 550 / 680 nm (%): median {_pct(r['median'])}, "
          f"largest {_pct(r['largest'])}")
    for (lo, hi), b in zip(md.BANDS, r["bands"], strict=True):
        print(f"  band ({lo:g}, {hi:g}] deg: s.e. of the band mean {_pct(b)} %")
    print(f"  worst band {100 * worst:.2f} %: {goal:g} % needs about {need:.3g} paths, "
          f"{minutes:.1f} min at this rate")


def engines(files, name):
    """bruneton08 and the reference against the saved runs, per sun elevation."""
    from skybake.evaluation import montecarlo_diagnosis as md
    by_el: dict = {}
    for f in files:
        with open(f) as fh:
            for r in json.load(fh)["runs"]:
                by_el.setdefault(r["elevation"], []).append(r)
    atm = md.atmosphere(name)
    models = md._engines(atm)
    print(md.HEADER.format(first="engine, sun"))
    for el in sorted(by_el, reverse=True):
        w = [1.0 / np.array(r["stderr"]) ** 2 for r in by_el[el]]
        R = sum(wi * np.array(r["radiance"]) for wi, r in zip(w, by_el[el], strict=True)) / sum(w)
        S = 1.0 / np.sqrt(sum(w))
        paths = sum(r["paths"] for r in by_el[el])
        for mname, model in models.items():
            L, _ = md.engine_parts(model, atm, el)
            print(md.stats_row(f"{mname}, {el:g} deg ({paths} paths)", md.error_stats(L, R, S)))


def order2(variants, name, elevations, paths):
    """bruneton08's order 2 with changed orders >= 2 settings against the Monte Carlo's."""
    from dataclasses import replace

    from skybake.core import models
    from skybake.core.models.bruneton08 import default_multiple_settings
    from skybake.evaluation import montecarlo_diagnosis as md
    atm = md.atmosphere(name)
    base = default_multiple_settings(atm)
    print("| settings | sun | order 2, mean of itself 440 / 550 / 680 nm (%) |\n|---|---|---|")
    for v in variants:
        kw = {}
        for item in filter(None, v.split(";")):
            key, val = item.split("=")
            kw[key] = type(getattr(base, key))(val)
        m2 = models.get("bruneton08", atm, multiple_settings=replace(base, **kw),
                        settings=dict(max_orders=2, order_tolerance=0.0), use_cache=False)
        for el in elevations:
            mc = md.mc_result(atm, el, paths)
            _, o2 = md.engine_parts(m2, atm, el)
            e = md.error_stats(o2, mc["c_volume_order2"], mc["e_volume_order2"])
            signed = " / ".join(md._fmt(x) for x in e["mean_wl"])
            print(f"| {v or 'default'} | {el:g} deg | {signed} |", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--atmosphere", default="earth")
    ap.add_argument("--elevations", default="-8,-12", help="sun elevations, deg")
    ap.add_argument("--paths", type=int, default=4096, help="paths per direction")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--goal", type=float, default=None,
                    help="per cent standard error per band (default 0.5 at -8, 1 at -12, else 1)")
    ap.add_argument("--convergence", action="store_true")
    ap.add_argument("--save", help="write the runs as JSON")
    ap.add_argument("--engines", help="saved runs (comma-separated JSON files) to judge the "
                    "engines against, instead of running")
    ap.add_argument("--order2", help="orders >= 2 settings to try (see the docstring)")
    ap.add_argument("--twilight-phi-factor", type=int, default=None,
                    help="with --order2: multiple.TWILIGHT_PHI_FACTOR (1: engine version 7)")
    a = ap.parse_args(argv)
    if a.twilight_phi_factor is not None:
        from skybake.core.models.bruneton08 import multiple
        multiple.TWILIGHT_PHI_FACTOR = a.twilight_phi_factor
    if a.order2 is not None:
        order2(a.order2.split(","), a.atmosphere,
               [float(x) for x in a.elevations.split(",")], a.paths)
        return
    if a.engines:
        engines(a.engines.split(","), a.atmosphere)
        return
    runs = []
    for el in (float(x) for x in a.elevations.split(",")):
        goal = a.goal if a.goal is not None else GOALS.get(el, 1.0)
        r = run(a.atmosphere, el, a.paths, a.seed, a.workers)
        report(r, goal)
        runs.append(r)
        if a.convergence:
            r4 = run(a.atmosphere, el, 4 * a.paths, a.seed + 1, a.workers)
            report(r4, goal)
            runs.append(r4)
            s1, s4 = np.array(r["stderr"]), np.array(r4["stderr"])
            z = (np.array(r["radiance"]) - np.array(r4["radiance"])) / np.hypot(s1, s4)
            print(f"  convergence: s.e. ratio (n / 4n) median {np.median(s1 / s4):.2f} "
                  f"(1 / sqrt(n): 2), mean {np.mean(s1 / s4):.2f}; difference in combined "
                  f"s.e.: mean {np.mean(z):+.2f}, RMS {np.sqrt(np.mean(z * z)):.2f}, "
                  f"largest |z| {np.max(np.abs(z)):.2f} over {z.size}")
        print(flush=True)
    if a.save:
        with open(a.save, "w") as f:
            json.dump({"atmosphere": a.atmosphere, "runs": runs}, f)


if __name__ == "__main__":
    main()
