"""A spherical-shell Monte Carlo path tracer: an independent reference for the sky models.

It solves the same problem as every sky model (``core/models/base.py``): the
spectral radiance, W m^-2 sr^-1 nm^-1, that reaches an observer from each
view direction, the solar disc itself excluded, in a spherically symmetric
atmosphere over a Lambertian planet, with a standard error for every
direction and wavelength. It shares nothing with the Bruneton engine
(``core/models/bruneton08``) or the reference solver built on it but the
atmosphere description (``core.medium.atmosphere.Atmosphere``) and the ray/sphere
helpers of ``core.geometry``.

Method (docs/reference.md, "The Monte Carlo solver"):

* **Orders 1, deterministic**: single scattering along each view ray and the
  directly sunlit ground it ends on, by quadrature (``montecarlo_single``).
* **Orders >= 2, Monte Carlo**: paths traced backward from the camera
  (E. Veach, "Robust Monte Carlo methods for light transport simulation",
  PhD thesis, Stanford University, 1997, ch. 3-4). Free paths are sampled
  by inverting the optical depth along the ray, computed by quadrature of
  the density profiles (``montecarlo_optics.RaySegments``); the path weight
  carries the exact transmittance at the sampled point divided by the
  density the point was drawn from, so the estimate is unbiased whatever
  that density is. Rays that leave through the top are forced to collide
  before they do (weight 1 - T); rays that reach the ground reach it with
  the probability T. All wavelengths share the paths: the free path is
  drawn for one wavelength picked at random per path and the weights use
  the average of the wavelengths' densities (the balance heuristic of
  A. Wilkie et al., "Hero wavelength spectral sampling", Comput. Graph.
  Forum 33(4), 2014), so no wavelength's weight exceeds W times its own
  estimator's. At every vertex after the first: next-event estimation
  towards the sun with the optical depth of the shadow ray by quadrature to
  the top of the atmosphere, zero where the planet blocks it (the Earth's
  shadow, exactly); new directions from each constituent's phase function
  (``montecarlo_optics.PhaseSampler``) chosen in proportion to its share of
  the scattering, the one-sample mixture density in the weight, or
  cosine-weighted from the Lambertian ground (weight x albedo); Russian
  roulette once the path's weight falls below its weight after the first
  vertex (below 1 % of it with the sun below the horizon).
* Defensive mixtures (each sample's weight divides by the mixture's density,
  so they move samples, not the expectation): half of the vertices after
  the first are drawn from the pieces of their ray in proportion to the
  collision probability times a tabulated sun transmittance
  (``montecarlo_optics.SunlitTable``, a sampling density only); with the sun
  below the camera's horizon half of the first vertices in proportion to the
  collision probability times a tabulated in-scattering source, and at
  vertices in the planet's shadow half of the new directions from a table of
  where the twilight glow comes from (``montecarlo_guide.GlowGuide``); at
  sunlit vertices of an atmosphere with a forward-peaked phase function a
  quarter of the directions from the phase functions about the sun (the
  aureole).
* The sun is the uniform disc of the atmosphere's angular radius by
  default (``sun="disc"``: single scattering averages 32 points of the disc,
  each shadow ray a random point of it) or the point at its centre
  (``sun="point"``).

Paths are numpy arrays advanced one vertex per iteration; chunks of paths
get their own random streams from ``numpy.random.SeedSequence(seed)``, so
a result depends on the seed, the path count and ``chunk`` only, never on
the number of worker processes.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..core.geometry import intersects_ground, normalize
from .montecarlo_guide import GlowGuide
from .montecarlo_optics import (
    Medium,
    PhaseSampler,
    RaySegments,
    SunlitTable,
    boundary_distance,
    radius_along,
    rotate,
    sample_cone,
    sample_cosine_hemisphere,
    segment_columns,
    sun_optical_depth,
)
from .montecarlo_single import disc_quadrature, single_and_ground

#: Monte Carlo tallies: first vertex in the volume or on the ground, by scattering order.
CATEGORIES = ("volume_order2", "volume_order3", "volume_orders4+", "ground_order2",
              "ground_orders3+")
SUN_MODELS = ("disc", "point")
#: Share of the vertices after the first drawn towards sunlit pieces of their ray.
SUNLIT_SHARE = 0.5
#: Share of the new directions at shadowed vertices drawn from the tabulated
#: twilight glow (``montecarlo_guide.GlowGuide``).
GUIDE_SHARE = 0.5
#: Share of the new directions at sunlit vertices drawn about the sun when a phase
#: function is forward-peaked (g >= 0.5).
SUN_LOBE_SHARE = 0.25
#: A path plays Russian roulette once its weight falls below this share of its
#: weight after the first vertex, and survives with the ratio. With the sun below
#: the camera's horizon a lower threshold: there a path's weight falls as it heads
#: for the distant sunlit air, and the few survivors of a roulette at the first
#: vertex's weight were the heavy tail of the estimate (up to 1000 times the mean).
ROULETTE_WEIGHT = 1.0
TWILIGHT_ROULETTE_WEIGHT = 0.01


@dataclass
class MCResult:
    """Radiance (N, W) and its standard error (N, W), W m^-2 sr^-1 nm^-1.

    ``components``: name -> (N, W) radiance of each part (``single``,
    ``ground_direct``, the ``CATEGORIES``, and the sums ``multiple`` = orders
    >= 2 whose first vertex is in the atmosphere, ``ground`` = everything the
    ground seen in the view reflects); ``component_stderr`` the same for the
    Monte Carlo parts. ``paths``: per direction; ``vertices``: traced in all.
    """
    wavelengths_nm: np.ndarray
    radiance: np.ndarray
    stderr: np.ndarray
    components: dict
    component_stderr: dict
    paths: int
    seed: int
    seconds: float
    vertices: int = 0
    truncated: int = 0
    settings: dict = field(default_factory=dict)

    def relative_stderr(self) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.radiance > 0, self.stderr / self.radiance, 0.0)


class MonteCarloSolver:
    """Monte Carlo radiance of ``atmosphere`` on ``wavelengths_nm``.

    ``sun``: "disc" or "point"; ``max_order``: highest scattering order kept
    (None: all; 1: the deterministic part only); ``single_nodes``:
    Gauss-Legendre nodes per ray piece of single scattering; ``chunk``: paths
    per direction in one random stream; ``workers``: processes (1: this one).
    """

    def __init__(self, atmosphere, wavelengths_nm=(440.0, 550.0, 680.0), sun: str = "disc",
                 max_order: int | None = None, single_nodes: int = 8, chunk: int = 512,
                 workers: int = 1, max_vertices: int = 100000):
        if sun not in SUN_MODELS:
            raise ValueError(f"sun = {sun!r}: must be one of {', '.join(SUN_MODELS)}")
        if max_order is not None and not (isinstance(max_order, int) and max_order >= 1):
            raise ValueError(f"max_order = {max_order!r}: must be None or an integer >= 1")
        for name, v, lo in (("single_nodes", single_nodes, 2), ("chunk", chunk, 1),
                            ("workers", workers, 1), ("max_vertices", max_vertices, 2)):
            if not (isinstance(v, int) and v >= lo):
                raise ValueError(f"{name} = {v!r}: must be an integer >= {lo}")
        self.atmosphere = atmosphere
        self.medium = Medium.from_atmosphere(atmosphere, wavelengths_nm)
        self.sun, self.max_order, self.single_nodes = sun, max_order, single_nodes
        self.chunk, self.workers, self.max_vertices = chunk, workers, max_vertices
        self.samplers = {c: PhaseSampler(self.medium.phases[c]) for c in self.medium.scatterers}
        self._sunlit: SunlitTable | None = None
        self._guide: GlowGuide | None = None

    def sunlit_table(self) -> SunlitTable:
        if self._sunlit is None:
            self._sunlit = SunlitTable(self.medium)
        return self._sunlit

    def glow_guide(self) -> GlowGuide:
        if self._guide is None:
            self._guide = GlowGuide(self.medium, self.sunlit_table())
        return self._guide

    # -- geometry of the camera ---------------------------------------------------------
    def _start(self, view_dirs, altitude_m):
        """Start points (N, 3) of the view rays (the camera, or where a ray from a
        camera above the atmosphere enters it) and which rays reach the atmosphere."""
        med = self.medium
        v = normalize(np.asarray(view_dirs, float).reshape(-1, 3))
        alt = float(altitude_m)
        if not (np.isfinite(alt) and alt >= 0.0):
            raise ValueError(f"altitude_m = {altitude_m!r}: must be >= 0 m")
        r0 = med.bottom + alt
        cam = np.array([0.0, 0.0, r0])
        if r0 <= med.top:
            return np.broadcast_to(cam, v.shape).copy(), v, np.ones(v.shape[0], bool)
        b = v @ cam
        disc = b * b - (r0 * r0 - med.top * med.top)
        t = -b - np.sqrt(np.maximum(disc, 0.0))
        ok = (disc > 0) & (t >= 0)
        x = cam[None, :] + np.where(ok, t, 0.0)[:, None] * v
        x *= (med.top * (1 - 1e-12)) / np.sqrt(np.sum(x * x, axis=1))[:, None]
        return x, v, ok

    def _suns(self, sun_dir):
        s = normalize(np.asarray(sun_dir, float).reshape(3))
        if self.sun == "point":
            return s, np.ones(1), s[None, :]
        d, w = disc_quadrature(s, self.medium.sun_radius_rad)
        return s, w, d

    # -- the solver --------------------------------------------------------------------------
    def deterministic(self, view_dirs, sun_dir, altitude_m=0.0, ground=True):
        """(single scattering, directly sunlit ground) radiance, each (N, W)."""
        x0, v, ok = self._start(view_dirs, altitude_m)
        s, w, suns = self._suns(sun_dir)
        L1, Lg = single_and_ground(self.medium, x0[ok], v[ok], suns, w, self.single_nodes, ground)
        E = self.medium.solar[None, :]
        out1 = np.zeros((v.shape[0], self.medium.n_wavelengths))
        outg = np.zeros_like(out1)
        out1[ok], outg[ok] = L1 * E, Lg * E
        return out1, outg

    def radiance(self, view_dirs, sun_dir, altitude_m=0.0, paths: int = 4096, seed: int = 0,
                 ground: bool = True) -> MCResult:
        """Radiance and standard error for the view directions (N, 3) of a camera
        ``altitude_m`` above the ground, sun towards ``sun_dir``; ``paths`` per
        direction. ``ground=False`` leaves out the light of the ground seen in the
        view (as the models' ``ground=False``); the ground still lights the sky."""
        if not (isinstance(paths, (int, np.integer)) and paths >= 2):
            raise ValueError(f"paths = {paths!r}: must be an integer >= 2")
        t0 = time.perf_counter()
        x0, v, ok = self._start(view_dirs, altitude_m)
        s, w, _ = self._suns(sun_dir)
        L1, Lg = self.deterministic(view_dirs, sun_dir, altitude_m, ground)
        N, W, K = v.shape[0], self.medium.n_wavelengths, len(CATEGORIES)
        S1 = np.zeros((N, K, W))
        S2 = np.zeros((N, K, W))
        T2 = np.zeros((N, W))
        vertices = truncated = 0
        if self.max_order is None or self.max_order >= 2:
            self.glow_guide()                    # built once, before any worker forks
            n_chunks = -(-int(paths) // self.chunk)
            sizes = [min(self.chunk, int(paths) - i * self.chunk) for i in range(n_chunks)]
            seeds = np.random.SeedSequence(int(seed)).spawn(n_chunks)
            idx = np.nonzero(ok)[0]
            jobs = [(x0[idx], v[idx], s, n, sq, ground)
                    for n, sq in zip(sizes, seeds, strict=True)]
            for r1, r2, t2, nv, nt in self._map(jobs):
                S1[idx] += r1
                S2[idx] += r2
                T2[idx] += t2
                vertices += nv
                truncated += nt
        n = float(paths)
        mean = S1 / n
        var_k = np.maximum(S2 / n - mean ** 2, 0.0) / (n - 1.0)
        tot = mean.sum(axis=1)
        var = np.maximum(T2 / n - tot ** 2, 0.0) / (n - 1.0)
        comps = {"single": L1, "ground_direct": Lg}
        errs = {}
        for k, name in enumerate(CATEGORIES):
            comps[name] = mean[:, k]
            errs[name] = np.sqrt(var_k[:, k])
        comps["multiple"] = mean[:, :3].sum(axis=1)
        comps["ground"] = Lg + mean[:, 3:].sum(axis=1)
        return MCResult(wavelengths_nm=self.medium.wavelengths_nm.copy(),
                        radiance=L1 + Lg + tot, stderr=np.sqrt(var), components=comps,
                        component_stderr=errs, paths=int(paths), seed=int(seed),
                        seconds=time.perf_counter() - t0, vertices=int(vertices),
                        truncated=int(truncated),
                        settings={"sun": self.sun, "max_order": self.max_order,
                                  "single_nodes": self.single_nodes, "chunk": self.chunk})

    def _map(self, jobs):
        if self.workers == 1 or len(jobs) < 2:
            return [trace_chunk(self, *j) for j in jobs]
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(max_workers=min(self.workers, len(jobs)),
                                 mp_context=mp.get_context("fork"),
                                 initializer=_set_worker_solver, initargs=(self,)) as ex:
            return list(ex.map(_worker_chunk, jobs))


_WORKER_SOLVER: MonteCarloSolver | None = None


def _set_worker_solver(solver):
    global _WORKER_SOLVER
    _WORKER_SOLVER = solver


def _worker_chunk(job):
    assert _WORKER_SOLVER is not None                  # set by the pool's initializer
    return trace_chunk(_WORKER_SOLVER, *job)


def _free_flight(med: Medium, x, d, rng, rays=None, sunlit=None):
    """Sample the next vertex along rays x + t d (see the module docstring).

    ``rays``: (starts, directions, row of each path) when many paths share a
    few rays (the view rays), whose optical depth is then computed once.
    ``sunlit``: (table, sun direction): draw half of the vertices from the
    pieces of the ray in proportion to their collision probability times
    table(radius, mu_s) at the piece's middle (a defensive mixture with the
    free path): ``SunlitTable``'s sun transmittance for the vertices after the
    first (twilight light comes from the few sunlit pieces), the glow table's
    in-scattering source (``GlowGuide.source``) for the first vertex of a view
    ray with the sun below the horizon. Returns (t, ground,
    weight factor (P, W), alive): distance, whether the vertex is on the
    ground, exp(-tau(t)) / density for every wavelength, and False where no
    vertex can be drawn (a ray through empty space).
    """
    P, W = x.shape[0], med.n_wavelengths
    xs, ds, row = (x, d, np.arange(P)) if rays is None else rays
    r = np.sqrt(np.sum(xs * xs, axis=1))
    mu = np.clip(np.sum(xs * ds, axis=1) / r, -1.0, 1.0)
    D, hit = boundary_distance(med, r, mu)
    seg = RaySegments(med, r, mu, D)
    tau = seg.tau(med.ext)                                    # (R, M + 1, W)
    D, hit = D[row], hit[row]
    tauD = tau[row, -1, :]
    M = tau.shape[1] - 1
    ar = np.arange(P)
    k = rng.integers(W, size=P)
    tk = tau[row, :, k]                                       # (P, M + 1)
    tkD = tk[:, -1]
    u = rng.random(P)
    escape = -np.expm1(-tauD)                                 # (P, W): 1 - T(D)
    beta = np.zeros(P)
    if sunlit is not None:
        br = seg.breaks[row]
        table, sun = sunlit
        mid = 0.5 * (br[:, 1:] + br[:, :-1])
        rm = radius_along(seg.r[row, None], seg.mu[row, None], mid)
        mus = ((xs[row] @ sun)[:, None] + mid * (ds[row] @ sun)[:, None]) / rm
        Tb = np.mean(np.exp(-tau[row]), axis=2)                # (P, M + 1)
        mass = np.maximum(Tb[:, :-1] - Tb[:, 1:], 0.0) * table(rm, mus)
        cm = np.cumsum(mass, axis=1)
        tot = cm[:, -1]
        beta = np.where(tot > 0, SUNLIT_SHARE, 0.0)
        use_sun = rng.random(P) < beta
    else:
        use_sun = np.zeros(P, bool)
    tstar = np.where(hit, -np.log1p(-u), -np.log1p(-u * escape[ar, k]))
    ground = hit & (tstar >= tkD) & ~use_sun
    alive = hit | (tkD > 0) | use_sun
    fac = np.zeros((P, W))
    t = np.where(ground, D, 0.0)
    if np.any(ground):
        TD = np.exp(-tauD[ground])
        fac[ground] = TD / ((1.0 - beta[ground]) * np.mean(TD, axis=1))[:, None]
    vol = alive & ~ground
    if np.any(vol):
        iv = np.nonzero(vol)[0]
        rv = row[iv]
        n = iv.size
        j = np.minimum(np.sum(tk[iv, 1:] <= tstar[iv, None], axis=1), M - 1)
        if sunlit is not None:
            js = np.minimum(np.sum(cm[iv] <= (u * tot)[iv, None], axis=1), M - 1)
            j = np.where(use_sun[iv], js, j)
        b0 = seg.breaks[rv, j]
        b1 = seg.breaks[rv, j + 1]
        dl = np.maximum(b1 - b0, 1e-300)
        ta = tau[rv, j]                                       # (V, W) at the piece start
        sig = (tau[rv, j + 1] - ta) / dl[:, None]             # piecewise-constant sampling density
        kk = k[iv]
        sk = sig[np.arange(n), kk]
        tv = b0 + (tstar[iv] - ta[np.arange(n), kk]) / np.maximum(sk, 1e-300)
        if sunlit is not None:
            tv = np.where(use_sun[iv], b0 + rng.random(n) * (b1 - b0), tv)
        tv = np.clip(tv, b0, b1)
        norm = np.where(hit[iv, None], 1.0, escape[iv])
        with np.errstate(divide="ignore", invalid="ignore"):
            dens = np.mean(np.where(norm > 0, sig * np.exp(-(ta + sig * (tv - b0)[:, None]))
                                    / np.where(norm > 0, norm, 1.0), 0.0), axis=1)
            dens = (1.0 - beta[iv]) * dens
            if sunlit is not None:
                ps = np.where(tot[iv] > 0, mass[iv, j] / np.where(tot[iv] > 0, tot[iv], 1.0), 0.0)
                dens = dens + beta[iv] * ps / dl
        col = seg.cum[:, rv, j] + segment_columns(med, seg.r[rv], seg.mu[rv], b0, tv)
        fac[iv] = np.exp(-(col.T @ med.ext)) / np.maximum(dens, 1e-300)[:, None]
        t[iv] = tv
    return t, ground, fac, alive


def _scatter(solver, rho, x, xr, d, sun, rng):
    """New directions at volume vertices and the weight factors (V, W) sigma_s P / q.

    q is a one-sample mixture of three strategies: the constituents' phase
    functions about the incoming direction, in proportion to their share of
    the scattering; the same phase functions about the sun at sunlit vertices
    of an atmosphere with a forward-peaked phase function (``SUN_LOBE_SHARE``:
    the next vertex's sun estimate multiplies by the phase function about the
    sun, so paths into the aureole are drawn as often as they matter); and the
    tabulated twilight glow at vertices in the planet's shadow
    (``GUIDE_SHARE``, ``montecarlo_guide.GlowGuide``).
    """
    med = solver.medium
    V, W = d.shape[0], med.n_wavelengths
    sc = med.scatterers
    a = np.stack([rho[c] * med.sca[c].mean() for c in sc])            # (Cs, V)
    a /= np.maximum(a.sum(axis=0, keepdims=True), 1e-300)
    mus = np.clip(np.sum(x * sun[None, :], axis=1) / xr, -1.0, 1.0)
    shadow = intersects_ground(xr, mus, med.bottom)
    g = max([getattr(med.phases[c], "g", 0.0) for c in sc] + [0.0])
    share = np.where(shadow, GUIDE_SHARE, SUN_LOBE_SHARE if g >= 0.5 else 0.0)
    about_sun = ~shadow & (rng.random(V) < share)
    axis = np.where(about_sun[:, None], sun[None, :], d)
    pick = np.sum(rng.random(V)[None, :] > np.cumsum(a, axis=0)[:-1], axis=0)
    u = rng.random(V)
    cos_t = np.zeros(V)
    for ci, c in enumerate(sc):
        m = pick == ci
        if np.any(m):
            cos_t[m] = solver.samplers[c].sample(u[m])
    new = rotate(axis, cos_t, 2.0 * np.pi * rng.random(V))
    glow = shadow & (rng.random(V) < share)
    guide = solver.glow_guide() if np.any(shadow) else None
    if guide is not None and np.any(glow):
        new[glow] = guide.sample(x[glow], xr[glow], sun, rng)
    cos_t = np.clip(np.sum(new * d, axis=1), -1.0, 1.0)
    cos_s = np.clip(new @ sun, -1.0, 1.0)
    q = np.zeros(V)
    q_s = np.zeros(V)
    f = np.zeros((V, W))
    for ci, c in enumerate(sc):
        q += a[ci] * solver.samplers[c].pdf(cos_t)
        q_s += a[ci] * solver.samplers[c].pdf(cos_s)
        f += (rho[c] * med.phases[c](cos_t))[:, None] * med.sca[c][None, :]
    if guide is not None:
        q_s[shadow] = guide.pdf(x[shadow], xr[shadow], sun, new[shadow])
    q = (1.0 - share) * q + share * q_s
    return new, f / np.maximum(q, 1e-300)[:, None]


def trace_chunk(solver: MonteCarloSolver, x0, v, sun, n, seedseq, ground=True):
    """Trace ``n`` paths for each of the rays (x0, v); returns the per-direction sums
    (N, K, W) of the path tallies and of their squares, the sums (N, W) of the
    squared path totals, the vertex count and the paths cut at ``max_vertices``."""
    med = solver.medium
    rng = np.random.Generator(np.random.PCG64(seedseq))
    N, W, K = x0.shape[0], med.n_wavelengths, len(CATEGORIES)
    P = N * n
    acc = np.zeros((P, K, W))
    pid = np.arange(P)
    x = np.repeat(x0, n, axis=0)
    d = np.repeat(v, n, axis=0)
    w = np.ones((P, W))
    wref = np.ones(P)
    order = np.zeros(P, int)
    first_ground = np.zeros(P, bool)
    E = med.solar[None, :]
    max_order = solver.max_order or np.iinfo(np.int64).max
    alpha = med.sun_radius_rad if solver.sun == "disc" else 0.0
    sunlit = solver.sunlit_table()
    dusk = sun[2] < 0                            # the sun below the camera's horizon
    roulette = TWILIGHT_ROULETTE_WEIGHT if dusk else ROULETTE_WEIGHT
    vertices = 0
    for _gen in range(solver.max_vertices):
        if pid.size == 0:
            break
        vertices += pid.size
        rays = (x0, v, pid // n) if _gen == 0 else None
        mix = (sunlit, sun) if _gen > 0 else ((solver.glow_guide().source, sun) if dusk else None)
        t, on_ground, fac, alive = _free_flight(med, x, d, rng, rays, mix)
        w = w * fac
        x = x + t[:, None] * d
        xr = np.sqrt(np.sum(x * x, axis=1))
        x[on_ground] *= (med.bottom / xr[on_ground])[:, None]
        xr[on_ground] = med.bottom
        order = order + 1
        if _gen == 0:
            first_ground = on_ground.copy()
            if not ground:
                alive &= ~on_ground
        vol = alive & ~on_ground
        gnd = alive & on_ground
        nrm = x / xr[:, None]
        rho = med.densities(xr)                                   # (C, P)
        # next-event estimation towards the sun (orders >= 2)
        nee = alive & (order >= 2) & (order <= max_order)
        if np.any(nee):
            ie = np.nonzero(nee)[0]
            s = sample_cone(np.broadcast_to(sun, (ie.size, 3)), alpha, rng)
            tau_s, blocked = sun_optical_depth(med, x[ie], s)
            Ts = np.exp(-tau_s) * (~blocked)[:, None]
            f = np.zeros((ie.size, W))
            gv = gnd[ie]
            cos_g = np.sum(nrm[ie] * s, axis=1)
            f[gv] = med.albedo[None, :] / np.pi * np.maximum(cos_g[gv], 0.0)[:, None]
            vv = ~gv
            if np.any(vv):
                cs = np.sum(s[vv] * d[ie[vv]], axis=1)
                for c in med.scatterers:
                    f[vv] += (rho[c, ie[vv]] * med.phases[c](cs))[:, None] * med.sca[c][None, :]
            cat = np.where(first_ground[ie], np.where(order[ie] >= 3, 4, 3),
                           np.minimum(order[ie], 4) - 2)
            acc[pid[ie], cat] += w[ie] * f * Ts * E
        cont = alive & (order < max_order)
        # new directions: phase functions in the volume, cosine-weighted on the ground
        if np.any(gnd & cont):
            ig = np.nonzero(gnd & cont)[0]
            d[ig] = sample_cosine_hemisphere(nrm[ig], rng)
            w[ig] *= med.albedo[None, :]
        if np.any(vol & cont):
            iv = np.nonzero(vol & cont)[0]
            d[iv], ratio = _scatter(solver, rho[:, iv], x[iv], xr[iv], d[iv], sun, rng)
            w[iv] *= ratio
        wmax = np.max(w, axis=1)
        if _gen == 0:
            wref = np.maximum(wmax, 1e-300)
        else:
            p_s = np.minimum(1.0, wmax / (roulette * wref))
            survive = rng.random(pid.size) < p_s
            w = w / np.maximum(p_s, 1e-300)[:, None]
            cont &= survive
        keep = cont & (wmax > 0)
        pid, x, d, w, wref = pid[keep], x[keep], d[keep], w[keep], wref[keep]
        order, first_ground = order[keep], first_ground[keep]
    truncated = int(pid.size)
    acc = acc.reshape(N, n, K, W)
    tot = acc.sum(axis=2)
    return acc.sum(axis=1), (acc ** 2).sum(axis=1), (tot ** 2).sum(axis=1), vertices, truncated
