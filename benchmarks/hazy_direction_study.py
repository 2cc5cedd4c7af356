r"""bruneton08 per view direction against the Monte Carlo solver, hazy skies, sun up.

Run on demand::

    .venv/bin/python benchmarks/hazy_direction_study.py --mc            # Monte Carlo, cached
    .venv/bin/python benchmarks/hazy_direction_study.py --save after.json
    .venv/bin/python benchmarks/hazy_direction_study.py --compare before.json after.json

Camera on the ground, 550 nm, view zenith angles ``ZENITHS_DEG`` x azimuths
from the sun ``AZIMUTHS_DEG`` (0: towards the sun), sun elevations
``ELEVATIONS_DEG``; atmospheres earth-hazy (turbidity 6), earth at turbidity
3, ``aerosol_hg075.toml`` (optical depth 0.1, Henyey-Greenstein g 0.75,
black ground) and mars. bruneton08 at its default settings, tables computed at 550 nm
(no cache, no atlas). Monte Carlo: ``PATHS`` paths per direction (the
atmosphere's entry), cached on disk by content. Prints per direction the
relative error (%) of bruneton08's radiance and of its orders >= 2 (as a
share of the total), with the Monte Carlo standard error, and per sun
elevation the RMS over the directions, the RMS beyond the Monte Carlo noise
and the largest band mean (docs/bruneton_accuracy.md, "Direction").

``--variant NAME`` runs bruneton08 with one engine switch changed
(``VARIANTS``), the way the diagnosis was made.
"""
from __future__ import annotations

import argparse
import hashlib
import importlib
import json
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

ZENITHS_DEG = (10.0, 15.0, 30.0, 45.0, 60.0, 80.0)
AZIMUTHS_DEG = (0.0, 45.0, 90.0, 135.0, 180.0)
ELEVATIONS_DEG = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0)
WAVELENGTH_NM = 550.0
SEED = 20270101
#: atmosphere -> Monte Carlo paths per direction (earth-hazy is the noisiest)
PATHS = {"earth-hazy": 32768, "earth@3": 16384, "aerosol": 16384, "mars": 16384,
         "earth-hazy/black": 32768}
ATMOSPHERES = tuple(PATHS)[:4]
#: view-zenith bands (deg) of the band means
BANDS = ((0.0, 20.0), (20.0, 50.0), (50.0, 90.0))


def atmosphere(name: str):
    from skybake.core.medium import presets
    if name == "aerosol":
        return presets.load(os.path.join(ROOT, "benchmarks", "aerosol_hg075.toml"))
    name, black, _ = name.partition("/black")     # "earth-hazy/black": ground albedo 0
    preset, _, turb = name.partition("@")
    atm = presets.load(preset)
    atm = atm.with_turbidity(float(turb)) if turb else atm
    return atm.with_ground_albedo(0.0) if black else atm


def view_dirs() -> np.ndarray:
    from skybake.evaluation.montecarlo_diagnosis import view_dirs as grid
    return grid(ZENITHS_DEG, AZIMUTHS_DEG)


def sun_dir(elevation_deg: float) -> np.ndarray:
    from skybake.evaluation.montecarlo_diagnosis import sun_dir as towards
    return towards(elevation_deg)


def _cache_dir() -> str:
    from skybake.evaluation.montecarlo_diagnosis import cache_dir
    return cache_dir()


def mc_result(name: str, elevation_deg: float, max_order: int | None = None,
              workers: int = 2) -> dict:
    """Monte Carlo radiance, its standard error and its orders >= 2 on ``view_dirs``."""
    from skybake.evaluation.montecarlo import MonteCarloSolver
    atm = atmosphere(name)
    paths = PATHS[name]
    dirs = view_dirs()
    key = hashlib.sha256(json.dumps([atm.content_hash(), elevation_deg, paths, SEED, max_order,
                                     dirs.round(12).tolist(), WAVELENGTH_NM]).encode()
                         ).hexdigest()[:20]
    path = os.path.join(_cache_dir(), f"hazy-{key}.npz")
    if os.path.isfile(path):
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    mc = MonteCarloSolver(atm, (WAVELENGTH_NM,), workers=workers, max_order=max_order)
    res = mc.radiance(dirs, sun_dir(elevation_deg), 0.0, paths=paths, seed=SEED)
    out = {"radiance": res.radiance[:, 0], "stderr": res.stderr[:, 0],
           "single": res.components["single"][:, 0], "seconds": np.array(res.seconds)}
    os.makedirs(_cache_dir(), exist_ok=True)
    np.savez(path + ".tmp.npz", **out)
    os.replace(path + ".tmp.npz", path)
    return out


#: name -> (module, attribute, value): one engine switch changed
VARIANTS: dict[str, tuple[str, str, object]] = {
    # J on mu uniform in [-1, 1] (engine version 6)
    "mu_j_uniform": ("skybake.core.models.bruneton08.multiple", "MU_J_MAP", "uniform"),
    # tables held at the end of each row's nu range (engine version 6)
    "nu_clamped": ("skybake.core.models.bruneton08.multiple", "EXTEND_NU", False),
    # twice the nodes on J's mu axis
    "mu_j_x2": ("skybake.core.models.bruneton08.precompute", "MU_J_PER_MU", 1.0),
}


#: name -> overrides of the default orders >= 2 settings
SETTINGS_VARIANTS: dict[str, dict] = {"nu12": {"n_nu": 12}, "nu16": {"n_nu": 16},
                                      "nu48": {"n_nu": 48}, "mu192": {"n_mu": 192},
                                      "mus80": {"n_mu_s": 80}, "rays32": {"ray_samples": 32},
                                      "r32": {"n_r": 32}, "r32_mu192": {"n_r": 32, "n_mu": 192},
                                      "density2": {"density_theta": 64, "density_phi": 24},
                                      "phi24": {"density_phi": 24}}


def engine(name: str, elevations, max_orders: int | None = None,
           overrides: dict | None = None) -> dict:
    """bruneton08 radiance and its orders >= 2 (W m^-2 sr^-1 nm^-1) per elevation."""
    from dataclasses import replace

    from skybake.core import models
    from skybake.core.models.bruneton08 import default_multiple_settings
    atm = atmosphere(name)
    opts: dict = {"use_cache": False}
    if max_orders is not None:
        opts["settings"] = {"max_orders": max_orders, "order_tolerance": 0.0}
        opts["multiple_settings"] = replace(default_multiple_settings(atm), max_orders=max_orders,
                                            order_tolerance=0.0)
    if overrides:
        ms = opts.get("multiple_settings", default_multiple_settings(atm))
        opts["multiple_settings"] = replace(ms, **overrides)
    m = models.get("bruneton08", atm, **opts)
    t0 = time.perf_counter()
    tab = m.tables([WAVELENGTH_NM])
    t_pre = time.perf_counter() - t0
    dirs = view_dirs()
    E = float(atm.solar_irradiance(np.array([WAVELENGTH_NM]))[0])
    out: dict = {"precompute_s": t_pre}
    for el in elevations:
        s = sun_dir(el)
        L = m.radiance(dirs, s, 0.0, [WAVELENGTH_NM])[:, 0]
        r = np.full(dirs.shape[0], atm.bottom_radius_m)
        Lm = tab.multiple_scattering(r, dirs[:, 2], np.full_like(r, s[2]), dirs @ s)[:, 0] * E
        out[str(el)] = {"total": L.tolist(), "multiple": Lm.tolist()}
    return out


def stats(err: np.ndarray, se: np.ndarray) -> dict:
    zen = np.repeat(ZENITHS_DEG, len(AZIMUTHS_DEG))
    rms, noise = float(np.sqrt(np.mean(err ** 2))), float(np.sqrt(np.mean(se ** 2)))
    bands = [float(np.mean(err[(zen > lo) & (zen <= hi)])) for lo, hi in BANDS]
    return {"rms": rms, "noise": noise, "beyond": float(np.sqrt(max(rms ** 2 - noise ** 2, 0))),
            "max_abs": float(np.max(np.abs(err))),
            "worst_band": max(bands, key=abs)}


def direction_table(name: str, el: float, runs: dict[str, dict], mc: dict) -> str:
    """Per direction: error (%) of each run's total and orders >= 2 share, MC s.e."""
    ref, se = mc["radiance"], mc["stderr"]
    mref = ref - mc["single"]
    labels = list(runs)
    head = (f"\n{name}, sun {el:g} deg up, 550 nm: error (%) of the radiance [orders >= 2 "
            "part, as a share of the total]\n\n| view zenith | azimuth from sun | MC s.e. (%) | "
            "MC orders >= 2 share (%) | " + " | ".join(labels) + " |\n|"
            + "---|" * (4 + len(labels)))
    rows = [head]
    k = 0
    for z in ZENITHS_DEG:
        for a in AZIMUTHS_DEG:
            cells = []
            for lab in labels:
                L = np.asarray(runs[lab][str(el)]["total"])
                Lm = np.asarray(runs[lab][str(el)]["multiple"])
                cells.append(f"{100 * (L[k] - ref[k]) / ref[k]:+.2f} "
                             f"[{100 * (Lm[k] - mref[k]) / ref[k]:+.2f}]")
            rows.append(f"| {z:g} | {a:g} | {100 * se[k] / ref[k]:.2f} | "
                        f"{100 * mref[k] / ref[k]:.0f} | " + " | ".join(cells) + " |")
            k += 1
    return "\n".join(rows)


def summary_table(name: str, runs: dict[str, dict], mcs: dict[float, dict]) -> str:
    labels = list(runs)
    rows = [f"\n{name}, 550 nm, {len(view_dirs())} directions: RMS / RMS beyond MC noise / "
            "largest band mean (%) \n\n| sun elevation | MC noise RMS | " + " | ".join(labels)
            + " |\n|" + "---|" * (2 + len(labels))]
    for el, mc in mcs.items():
        ref, se = mc["radiance"], mc["stderr"]
        cells = []
        noise = 0.0
        for lab in labels:
            L = np.asarray(runs[lab][str(el)]["total"])
            st = stats(100 * (L - ref) / ref, 100 * se / ref)
            noise = st["noise"]
            cells.append(f"{st['rms']:.2f} / {st['beyond']:.2f} / {st['worst_band']:+.2f}")
        rows.append(f"| {el:g} deg | {noise:.2f} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--atmospheres", default=",".join(ATMOSPHERES))
    p.add_argument("--elevations", default=",".join(f"{e:g}" for e in ELEVATIONS_DEG))
    p.add_argument("--mc", action="store_true", help="compute the Monte Carlo results only")
    p.add_argument("--save", help="write bruneton08's values to this JSON file (and stop)")
    p.add_argument("--compare", nargs="+", help="JSON files of --save to tabulate")
    p.add_argument("--variant", choices=sorted(VARIANTS) + sorted(SETTINGS_VARIANTS),
                   help="one engine switch or orders >= 2 setting changed")
    p.add_argument("--max-orders", type=int, help="orders kept (2: order 2 alone; MC too)")
    p.add_argument("--directions", action="store_true", help="print the per-direction tables")
    a = p.parse_args(argv)
    names = a.atmospheres.split(",")
    els = [float(e) for e in a.elevations.split(",")]
    mc_order = a.max_orders
    if a.mc:
        for name in names:
            for el in els:
                t0 = time.perf_counter()
                mc_result(name, el, mc_order)
                print(f"{name} sun {el:g}: {time.perf_counter() - t0:.0f} s", flush=True)
        return 0
    if a.variant in VARIANTS:
        mod, attr, val = VARIANTS[a.variant]
        setattr(importlib.import_module(mod), attr, val)
    runs: dict[str, dict] = {}
    if a.compare:
        for f in a.compare:
            with open(f) as fh:
                runs[os.path.splitext(os.path.basename(f))[0]] = json.load(fh)
    else:
        runs["bruneton08"] = {n: engine(n, els, a.max_orders,
                                          SETTINGS_VARIANTS.get(a.variant or ""))
                             for n in names}
        if a.save:
            with open(a.save, "w") as fh:
                json.dump(runs["bruneton08"], fh)
            return 0
    for name in names:
        for lab in runs:
            if "precompute_s" in runs[lab].get(name, {}):
                print(f"{name} {lab}: precompute {runs[lab][name]['precompute_s']:.1f} s")
        mcs = {el: mc_result(name, el, mc_order) for el in els}
        per = {lab: runs[lab][name] for lab in runs}
        print(summary_table(name, per, mcs))
        if a.directions:
            for el in els:
                print(direction_table(name, el, per, mcs[el]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
