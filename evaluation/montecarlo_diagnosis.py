"""Bruneton 08 and the reference solver measured against the Monte Carlo solver.

The studies of docs/reference.md ("The Monte Carlo solver", "Diagnosis"),
run by ``benchmarks/bruneton_vs_reference.py --against montecarlo --study
NAME``. Camera on the ground; 36 sky directions (view zenith angles
``ZENITHS_DEG`` x azimuths from the sun ``AZIMUTHS_DEG``); the sun at azimuth
0 and the elevations ``ELEVATIONS_DEG``; wavelengths 440, 550, 680 nm.
Relative error of a direction: (L_model - L_mc) / L_mc; tables give its mean
(signed) and RMS over the directions, per wavelength and per view-zenith
band (``BANDS``), with the Monte Carlo standard error of the mean.

Studies: ``main`` (both engines at their defaults, split into single
scattering and orders >= 2), ``orders`` (orders 2, 3 and >= 4 apart),
``ground`` (albedo 0 against 0.3), ``density`` (the scattering-density
quadrature doubled), ``nu`` and ``mu_s`` (4 and 2 times the nodes of the
orders >= 2 grid in nu and mu_s), ``tail`` (16 orders without the geometric tail),
``twilight`` (sun elevations on and between the mu_s nodes of the orders >= 2
grid), ``performance`` (the Monte Carlo runs' time and standard error),
``transmittance`` (the engines' sun transmittance against quadrature).
Monte Carlo results are cached on disk (``cache_dir``).
"""
from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from ..core.models.bruneton08 import Bruneton08
from ..core.models.reference import Reference
from .montecarlo import CATEGORIES, MonteCarloSolver

ATMOSPHERES = ("rayleigh", "earth", "earth-hazy")
ELEVATIONS_DEG = (90.0, 60.0, 30.0, 10.0, 5.0, 2.0, 0.0, -2.0, -4.0, -6.0, -8.0, -10.0, -12.0)
WAVELENGTHS_NM = (440.0, 550.0, 680.0)
ZENITHS_DEG = (10.0, 30.0, 50.0, 65.0, 75.0, 80.0, 84.0, 86.0, 88.0)
AZIMUTHS_DEG = (0.0, 60.0, 120.0, 180.0)
BANDS = ((0.0, 30.0), (30.0, 60.0), (60.0, 80.0), (80.0, 88.0))
SEED = 20261217
#: Part of the cache key of the Monte Carlo results: bump when the solver's sampling changes.
MC_VERSION = 3


def atmosphere(name: str):
    """A preset, or "rayleigh": the earth preset's molecules alone (no aerosol, no ozone)."""
    from ..core.medium import presets
    if name == "rayleigh":
        return replace(presets.load("earth").without(kinds=("aerosol", "absorber")),
                       name="rayleigh", _hash=[])
    return presets.load(name)


def view_dirs(zeniths_deg: Sequence[float] = ZENITHS_DEG,
              azimuths_deg: Sequence[float] = AZIMUTHS_DEG) -> np.ndarray:
    """View directions (N, 3) on a grid of view zenith x azimuth from the sun's
    (deg; by default the 36 of the study)."""
    z, a = np.meshgrid(np.radians(zeniths_deg), np.radians(azimuths_deg), indexing="ij")
    z, a = z.ravel(), a.ravel()
    return np.stack([np.sin(z) * np.cos(a), np.sin(z) * np.sin(a), np.cos(z)], axis=1)


def sun_dir(elevation_deg: float) -> np.ndarray:
    e = np.radians(elevation_deg)
    return np.array([np.cos(e), 0.0, np.sin(e)])


def cache_dir() -> str:
    from ..core.cache import store as cache
    return os.path.join(os.environ.get("SKYBAKE_CACHE_DIR") or str(cache.default_dir()),
                        "montecarlo")


#: Paths per direction with the sun below the horizon, as a multiple of ``paths``: the
#: twilight estimate has heavier tails (docs/reference.md).
TWILIGHT_PATHS = 4


def mc_result(atm, elevation_deg: float, paths: int, seed: int = SEED, workers: int = 2,
              **opts) -> dict:
    """Monte Carlo radiance and parts on the study's directions (cached by content);
    ``paths`` per direction, ``TWILIGHT_PATHS`` times as many for a sun below the horizon."""
    dirs = view_dirs()
    if elevation_deg < 0:
        paths *= TWILIGHT_PATHS
    key = hashlib.sha256(json.dumps([MC_VERSION, atm.content_hash(), elevation_deg, paths, seed,
                                     opts,
                                     dirs.round(12).tolist(), WAVELENGTHS_NM],
                                    sort_keys=True).encode()).hexdigest()[:20]
    path = os.path.join(cache_dir(), f"mc-{key}.npz")
    if os.path.isfile(path):
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    mc = MonteCarloSolver(atm, WAVELENGTHS_NM, workers=workers, **opts)
    res = mc.radiance(dirs, sun_dir(elevation_deg), 0.0, paths=paths, seed=seed)
    out = {"radiance": res.radiance, "stderr": res.stderr, "seconds": np.array(res.seconds),
           "vertices": np.array(res.vertices)}
    for k, v in res.components.items():
        out["c_" + k] = v
    for k, v in res.component_stderr.items():
        out["e_" + k] = v
    os.makedirs(cache_dir(), exist_ok=True)
    tmp = path + ".tmp.npz"
    np.savez(tmp, **out)
    os.replace(tmp, path)
    return out


def engine_parts(model, atm, elevation_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """(total, orders >= 2) radiance (N, W) of a Bruneton-engine model (bruneton08 or
    reference) on the study's sky directions; orders >= 2 from its table lookup."""
    dirs = view_dirs()
    s = sun_dir(elevation_deg)
    L = model.radiance(dirs, s, 0.0, WAVELENGTHS_NM)
    tab = model.tables(WAVELENGTHS_NM)
    r = np.full(dirs.shape[0], atm.bottom_radius_m)
    Lm = tab.multiple_scattering(r, dirs[:, 2], np.full_like(r, s[2]), dirs @ s)
    return L, Lm * atm.solar_irradiance(np.asarray(WAVELENGTHS_NM))[None, :]


def band_masks() -> list[np.ndarray]:
    """Which directions are in each view-zenith band (lo, hi], the first [0, hi]."""
    zen = np.degrees(np.arccos(np.clip(view_dirs()[:, 2], -1, 1)))
    return [((zen > lo + 1e-9) | (lo <= 0.0)) & (zen <= hi + 1e-9) for lo, hi in BANDS]


def error_stats(L, ref, ref_se, scale=None) -> dict:
    """Mean signed and RMS relative error (%) of L against ref, per wavelength and band,
    and the standard error (%) of the all-direction mean. ``scale``: divide the
    differences by this (N, W) instead of ref (for parts expressed as a share of
    the total)."""
    den = ref if scale is None else scale
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.where(den > 0, (L - ref) / den, 0.0) * 100.0
        se = np.where(den > 0, ref_se / den, 0.0) * 100.0
    rms, noise = float(np.sqrt(np.mean(e ** 2))), float(np.sqrt(np.mean(se ** 2)))
    out = {"mean_wl": e.mean(axis=0), "rms": rms,
           # the RMS the Monte Carlo noise alone would give, and the RMS beyond it
           "rms_noise": noise, "rms_beyond_noise": float(np.sqrt(max(rms ** 2 - noise ** 2, 0.0))),
           "mean": float(e.mean()), "se_mean": float(np.sqrt(np.sum(se ** 2)) / se.size),
           "mean_band": [float(e[m].mean()) for m in band_masks()]}
    return out


def _fmt(x):
    return f"{x:+.2f}"


def stats_row(label: str, st: dict) -> str:
    return (f"| {label} | " + " / ".join(_fmt(v) for v in st["mean_wl"]) + " | "
            + " / ".join(_fmt(v) for v in st["mean_band"]) + f" | {st['rms']:.2f} | "
            f"{st['rms_beyond_noise']:.2f} | {st['se_mean']:.2f} |")


HEADER = ("| {first} | mean 440 / 550 / 680 nm (%) | mean by view zenith 0-30 / 30-60 / 60-80 / "
          "80-88 deg (%) | RMS (%) | RMS beyond MC noise (%) | MC s.e. of mean (%) |\n"
          "|---|---|---|---|---|---|")


def _engines(atm, which=("bruneton08", "reference"), **bru_opts):
    from ..core import models
    out = {}
    for name in which:
        opts = bru_opts if name == "bruneton08" else {}
        out[name] = models.get(name, atm, **opts)
    return out


def study_main(names, paths, elevations, log=print) -> str:
    """Both engines at their defaults; total, single scattering and orders >= 2
    (the parts as shares of the Monte Carlo total)."""
    lines = []
    for name in names:
        atm = atmosphere(name)
        eng = _engines(atm)
        for mname, model in eng.items():
            lines += [(f"\n**{mname}, {name}**: total / single scattering / orders >= 2 "
                      "(parts: difference as a share of the total)\n"),
                      HEADER.format(first="sun elev., part")]
            for el in elevations:
                t0 = time.perf_counter()
                mc = mc_result(atm, el, paths)
                L, Lm = engine_parts(model, atm, el)
                R = mc["radiance"]
                tot = error_stats(L, R, mc["stderr"])
                one = error_stats(L - Lm, mc["c_single"], 0 * R, scale=R)
                mul = error_stats(Lm, mc["c_multiple"], _msum(mc), scale=R)
                lines += [stats_row(f"{el:g} deg total", tot),
                          stats_row(f"{el:g} deg single", one),
                          stats_row(f"{el:g} deg orders >= 2", mul)]
                log(f"{name} {mname} sun {el:g}: total {tot['mean']:+.2f} % (rms "
                    f"{tot['rms']:.2f}), single {one['mean']:+.2f}, orders>=2 {mul['mean']:+.2f}"
                    f" [{time.perf_counter() - t0:.0f} s]")
    return "\n".join(lines) + "\n"


def _msum(mc, cats=CATEGORIES[:3]):
    return np.sqrt(sum(mc["e_" + c] ** 2 for c in cats))


def study_orders(names, paths, elevations, log=print) -> str:
    """Orders 2, 3 and >= 4 of bruneton08 (max_orders = 2 and 3, no tail) against the
    Monte Carlo orders, as shares of the Monte Carlo total and of the order itself."""
    from ..core import models
    lines = []
    for name in names:
        atm = atmosphere(name)
        m2 = models.get("bruneton08", atm, settings=dict(max_orders=2, order_tolerance=0.0),
                        use_cache=True)
        m3 = models.get("bruneton08", atm, settings=dict(max_orders=3, order_tolerance=0.0,
                                                         extrapolate_tail=False), use_cache=True)
        md = models.get("bruneton08", atm)
        lines += [(f"\n**bruneton08 orders apart, {name}** (difference as a share of the "
                  "total; in brackets, of the order itself)\n"),
                  ("| sun elev. | order 2 | order 3 | orders >= 4 | order 2 share of total "
                  "(MC) |\n|---|---|---|---|---|")]
        for el in elevations:
            mc = mc_result(atm, el, paths)
            R = mc["radiance"]
            _, o2 = engine_parts(m2, atm, el)
            _, o23 = engine_parts(m3, atm, el)
            _, oall = engine_parts(md, atm, el)
            parts = ((o2, mc["c_volume_order2"]), (o23 - o2, mc["c_volume_order3"]),
                     (oall - o23, mc["c_volume_orders4+"]))
            cells = []
            for eng, ref in parts:
                a = error_stats(eng, ref, 0 * R, scale=R)["mean"]
                b = error_stats(eng, ref, 0 * R)["mean"]
                cells.append(f"{a:+.2f} % ({b:+.1f} %)")
            share = float(np.mean(mc["c_volume_order2"] / R) * 100)
            lines.append(f"| {el:g} deg | " + " | ".join(cells) + f" | {share:.1f} % |")
            log(lines[-1])
    return "\n".join(lines) + "\n"


def study_variant(names, paths, elevations, variant, log=print) -> str:
    """bruneton08 at its defaults and with one change (``variant``) against Monte Carlo:
    the mean signed error (%) of orders >= 2 as a share of the total."""
    from ..core import models
    from ..core.models.bruneton08 import default_multiple_settings
    lines = []
    for name in names:
        atm = atmosphere(name)
        base = default_multiple_settings(atm)
        if variant == "density":
            label = f"density quadrature {2 * base.density_theta} x {2 * base.density_phi}"
            other = models.get("bruneton08", atm, multiple_settings=replace(
                base, density_theta=2 * base.density_theta, density_phi=2 * base.density_phi))
        elif variant in ("nu", "mu_s"):
            field = "n_" + variant
            n = 4 * getattr(base, field) if variant == "nu" else 2 * getattr(base, field)
            label = f"{n} {variant} nodes"
            other = models.get("bruneton08", atm, multiple_settings=replace(base, **{field: n}))
        elif variant == "tail":
            label = "16 orders, no geometric tail"
            other = models.get("bruneton08", atm, settings=dict(
                max_orders=16, order_tolerance=0.0, extrapolate_tail=False))
        else:
            raise ValueError(f"variant {variant!r}: must be density, nu, mu_s or tail")
        md = models.get("bruneton08", atm)
        lines += [(f"\n**bruneton08, {name}: default against {label}** (orders >= 2, "
                  "difference from Monte Carlo as a share of the total)\n"),
                  "| sun elev. | default | " + label + " |\n|---|---|---|"]
        for el in elevations:
            mc = mc_result(atm, el, paths)
            R = mc["radiance"]
            cells = []
            for m in (md, other):
                _, Lm = engine_parts(m, atm, el)
                st = error_stats(Lm, mc["c_multiple"], _msum(mc), scale=R)
                cells.append(" / ".join(_fmt(v) for v in st["mean_wl"]) + " %")
            lines.append(f"| {el:g} deg | " + " | ".join(cells) + " |")
            log(lines[-1])
    return "\n".join(lines) + "\n"


def study_ground(names, paths, elevations, log=print) -> str:
    """bruneton08 and Monte Carlo with ground albedo 0 and 0.3: the part of the bias
    that the ground adds."""
    from ..core import models
    lines = []
    for name in names:
        base = atmosphere(name)
        lines += [(f"\n**bruneton08, {name}: ground albedo 0 and 0.3** (mean signed error of "
                  "the total, 440 / 550 / 680 nm)\n"),
                  "| sun elev. | albedo 0 | albedo 0.3 | MC s.e. |\n|---|---|---|---|"]
        for el in elevations:
            cells, se = [], 0.0
            for alb in (0.0, 0.3):
                atm = base.with_ground_albedo(alb)
                mc = mc_result(atm, el, paths)
                L, _ = engine_parts(models.get("bruneton08", atm), atm, el)
                st = error_stats(L, mc["radiance"], mc["stderr"])
                cells.append(" / ".join(_fmt(v) for v in st["mean_wl"]) + " %")
                se = max(se, st["se_mean"])
            lines.append(f"| {el:g} deg | " + " | ".join(cells) + f" | {se:.2f} % |")
            log(lines[-1])
    return "\n".join(lines) + "\n"


def study_twilight(names, paths, elevations, log=print) -> str:
    """Orders >= 2 with the sun on a mu_s node of bruneton08's orders >= 2 grid and
    half-way between nodes (the geometric mu_s blend), for the nodes between the
    lowest and highest of ``elevations`` (default -12 to 0 deg)."""
    from ..core import models
    lines = []
    for name in names:
        atm = atmosphere(name)
        md = models.get("bruneton08", atm)
        assert isinstance(md, Bruneton08)
        tab = md.tables(WAVELENGTHS_NM)
        nodes = np.degrees(np.arcsin(tab.mgrid.mu_s_nodes()))
        lo, hi = (min(elevations), max(elevations)) if elevations else (-12.0, 0.0)
        sel = nodes[(nodes >= lo - 0.5) & (nodes <= hi + 0.5)]
        els = []
        for a, b in zip(sel[:-1], sel[1:], strict=False):
            els += [(round(float(a), 4), "node"), (round(float(0.5 * (a + b)), 4), "mid")]
        lines += [(f"\n**bruneton08, {name}: sun on and between mu_s nodes** (orders >= 2, "
                  "share of the total, 440 / 550 / 680 nm)\n"),
                  "| sun elev. | where | orders >= 2 | total |\n|---|---|---|---|"]
        for el, where in els:
            mc = mc_result(atm, el, paths)
            R = mc["radiance"]
            L, Lm = engine_parts(md, atm, el)
            a = error_stats(Lm, mc["c_multiple"], _msum(mc), scale=R)
            b = error_stats(L, R, mc["stderr"])
            lines.append(f"| {el:.2f} deg | {where} | " + " / ".join(_fmt(v) for v in a["mean_wl"])
                         + " % | " + " / ".join(_fmt(v) for v in b["mean_wl"]) + " % |")
            log(lines[-1])
    return "\n".join(lines) + "\n"


def study_performance(names, paths, elevations, log=print) -> str:
    """The Monte Carlo runs of the main study: paths, time, relative standard error
    (median over the directions) per wavelength, and the time that 0.1 % would take
    at the same rate (standard error ~ 1 / sqrt(paths))."""
    lines = [("| atmosphere | sun elev. | paths per direction | time (s) | median s.e. "
             "440 / 550 / 680 nm (%) | largest s.e. (%) | time for 0.1 % median s.e. (min) |"),
             "|---|---|---|---|---|---|---|"]
    for name in names:
        atm = atmosphere(name)
        for el in elevations:
            mc = mc_result(atm, el, paths)
            with np.errstate(divide="ignore", invalid="ignore"):
                rel = np.where(mc["radiance"] > 0, mc["stderr"] / mc["radiance"], 0.0) * 100
            med = np.median(rel, axis=0)
            n = paths * (TWILIGHT_PATHS if el < 0 else 1)
            t = float(mc["seconds"])
            need = t * (float(np.max(med)) / 0.1) ** 2 / 60.0
            lines.append(f"| {name} | {el:g} deg | {n} | {t:.0f} | "
                         + " / ".join(f"{v:.2f}" for v in med) + f" | {np.max(rel):.2f} | "
                         f"{need:.1f} |")
            log(lines[-1])
    return "\n".join(lines) + "\n"


def study_transmittance(names, paths=None, elevations=None, log=print) -> str:
    """The engines' transmittance to the sun (the optical-depth table of bruneton08 and
    of the reference's engine, bilinear) against the quadrature of the Monte Carlo
    solver, at several altitudes and low sun elevations: relative error of T at
    440 / 550 / 680 nm."""
    from ..core import models
    from .montecarlo_optics import Medium, sun_optical_depth
    alts = (0.0, 1000.0, 5000.0, 15000.0, 30000.0)
    els = (10.0, 5.0, 2.0, 1.0, 0.0, -1.0, -2.0, -4.0)
    lines = []
    for name in names:
        atm = atmosphere(name)
        med = Medium.from_atmosphere(atm, WAVELENGTHS_NM)
        for mname in ("bruneton08", "reference"):
            engine = models.get(mname, atm)
            assert isinstance(engine, (Bruneton08, Reference))
            tab = engine.tables(WAVELENGTHS_NM)
            lines += [(f"\n**{mname}, {name}: transmittance to the sun, table against quadrature** "
                      "(relative error of T, 440 / 550 / 680 nm, %; blank: the sun's centre "
                      "is below that altitude's horizon)\n"),
                      "| altitude | " + " | ".join(f"{e:g} deg" for e in els) + " |",
                      "|---|" + "---|" * len(els)]
            for h in alts:
                r = atm.bottom_radius_m + h
                cells = []
                for e in els:
                    s = np.array([[np.cos(np.radians(e)), 0.0, np.sin(np.radians(e))]])
                    tau, blocked = sun_optical_depth(med, np.array([[0.0, 0.0, r]]), s)
                    if blocked[0]:
                        cells.append("")
                        continue
                    t_tab = tab.depth.lookup(np.array([r]), np.array([s[0, 2]]))[0]
                    rel = (np.exp(-t_tab) / np.exp(-tau[0]) - 1.0) * 100.0
                    cells.append(" / ".join(f"{v:+.2f}" for v in rel))
                lines.append(f"| {h / 1000:g} km | " + " | ".join(cells) + " |")
                log(lines[-1])
    return "\n".join(lines) + "\n"


STUDIES = ("main", "orders", "ground", "density", "nu", "mu_s", "tail", "twilight",
           "performance", "transmittance")


def run_study(study: str, names, paths: int = 4096, elevations=None, log=print) -> str:
    """Markdown of one study (``STUDIES``) for the atmospheres ``names``."""
    els = list(ELEVATIONS_DEG if elevations is None else elevations)
    if study == "main":
        return study_main(names, paths, els, log)
    if study == "orders":
        return study_orders(names, paths, els, log)
    if study == "ground":
        return study_ground(names, paths, els, log)
    if study in ("density", "tail", "nu", "mu_s"):
        return study_variant(names, paths, els, study, log)
    if study == "twilight":
        return study_twilight(names, paths, None if elevations is None else els, log)
    if study == "performance":
        return study_performance(names, paths, els, log)
    if study == "transmittance":
        return study_transmittance(names, paths, els, log)
    raise ValueError(f"study {study!r}: must be one of {', '.join(STUDIES)}")
