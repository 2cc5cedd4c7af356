"""Single scattering for one camera and one sun, exact in r, mu and mu_s.

[Bruneton08], eq. 7 (single scattering, sun transmittance
T(y, sun) along the sun ray from each point y, zero in the planet's shadow),
and [Bruneton17] (2017, ``ComputeSingleScattering``, ``GetTransmittanceToSun``). A bake has
one camera and one sun, so its single scattering needs no interpolation in
r or mu_s: it is integrated here along the view rays of the texture's rows
(their exact zenith cosines) at ``n_azimuth`` azimuths from the sun, per
phase group and without the phase (applied per pixel, as for the tables).

Twilight needs two things the 4-D table's (mu, nu) lookup cannot give:

* resolution in azimuth: with the sun below the horizon the sky changes by
  orders of magnitude from the sun's side to the Earth's shadow, which the
  table's 8 nu nodes (uniform in nu) cannot follow; here the nodes are
  uniform in azimuth;
* the solar disc: a point y sees the sun low over its horizon through an
  optical depth that changes by several units across the 0.53 deg disc, so
  the disc's mean transmittance exceeds its centre's (3-7 % of the sky with
  the sun at -6 to -10 deg). ``DiscTransmittance`` tabulates the mean over
  the visible part of a uniform disc.

Radiance per unit solar irradiance (E_sun = 1); lengths in m, angles in rad.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ...geometry import distance_to_bottom, distance_to_top, intersects_ground
from .parallel import for_each
from .single import graded_nodes, view_optical_depth
from .transmittance import DiscTransmittance

if TYPE_CHECKING:
    from ...medium.atmosphere import Atmosphere
    from .tables import Tables

def disc_transmittance(tab: Tables, sun_angular_radius: float) -> DiscTransmittance:
    """The tables' ``DiscTransmittance`` (built once, kept with them)."""
    memo = tab.__dict__.setdefault("_disc_transmittance", {})
    a = float(sun_angular_radius)
    if a not in memo:
        memo.clear()
        memo[a] = DiscTransmittance(tab.depth, a)
    return memo[a]


class CameraRays:
    """The view rays from radius ``r0`` at zenith cosines ``mu_rows`` (rows,):
    ``n_samples`` quadrature nodes along each (graded towards its perigee, as
    the tables' rays), sigma_g exp(-tau_view) ds per phase group (G, rows, S,
    W) float32, and what the sun transmittance needs at each node: its radius
    terms, a_i = (r0 + s mu) / r_i and b_i = s sin(view zenith) / r_i, so that a
    sun at (mu_s, azimuth phi from the ray) has the zenith cosine
    (r0 mu_s + s nu) / r_i = mu_s a_i + sqrt(1 - mu_s^2) b_i cos(phi) at the node."""

    def __init__(self, atm: Atmosphere, r0: float, mu_rows: np.ndarray, ext: np.ndarray,
                 sca: np.ndarray, group_idx: Sequence[Sequence[int]], n_samples: int,
                 disc: DiscTransmittance) -> None:
        mu = np.asarray(mu_rows, dtype=np.float64)
        r = np.full_like(mu, float(r0))
        bottom, top = atm.bottom_radius_m, atm.top_radius_m
        hit = intersects_ground(r, mu, bottom)
        d = np.where(hit, distance_to_bottom(r, mu, bottom), distance_to_top(r, mu, top))
        d = np.where(np.isfinite(d), np.maximum(d, 0.0), 0.0)
        s, ws = graded_nodes(d, np.clip(-r * mu, 0.0, d), n_samples)            # (rows, S)
        ri = np.sqrt(np.maximum(s * s + 2 * r0 * mu[:, None] * s + r0 * r0, 0.0))
        ri = np.maximum(ri, bottom)
        tau_v = view_optical_depth(atm, ext, np.array([float(r0)]), mu[None, :], s[None])[0]
        rho = atm.densities(ri - bottom)                                          # (C, rows, S)
        sig = np.stack([np.einsum("crs,cw->rsw", rho[idx], sca[idx]) for idx in group_idx]) \
            if len(group_idx) else np.zeros((0,) + s.shape + (ext.shape[1],))
        self.base = (sig * (np.exp(-tau_v) * ws[..., None])[None]).astype(np.float32)
        self.base_t = np.ascontiguousarray(self.base.transpose(1, 3, 2, 0))      # (rows, W, S, G)
        self.a_i = (r0 + s * mu[:, None]) / ri
        self.b_i = s * np.sqrt(np.maximum(1.0 - mu * mu, 0.0))[:, None] / ri
        self.sun_rows = disc.rows(ri)
        self.mu_rows = mu
        self.live = d > 0.0

    def lit_azimuth(self, disc: DiscTransmittance, mu_s: float) -> np.ndarray:
        """Per row, the largest azimuth from the sun (rad) at which some node of
        the ray sees part of the solar disc: the node's sun zenith cosine
        mu_s a_i + sin_s b_i cos(phi) must exceed cos(theta_h + alpha) (0 for a
        row in the planet's shadow all along)."""
        sin_s = np.sqrt(max(1.0 - mu_s * mu_s, 0.0))
        need = self.sun_rows["c_edge"] - mu_s * self.a_i            # sin_s b_i cos(phi) > need
        den = sin_s * self.b_i
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.where(den > 0, need / np.where(den > 0, den, 1.0),
                         np.where(need < 0, -np.inf, np.inf))
        phi = np.where(k <= -1.0, np.pi, np.where(k >= 1.0, -1.0,
                                                    np.arccos(np.clip(k, -1.0, 1.0))))
        return np.maximum(phi.max(axis=1), 0.0)

    def single(self, disc: DiscTransmittance, mu_s: float, n_azimuth: int,
               block: int = 64) -> tuple[np.ndarray, np.ndarray]:
        """Single scattering (G, rows, n_azimuth, W) float32 without the phase for a
        sun at zenith cosine mu_s, and per row the lit azimuth range phi_max (rows,):
        node k of a row is at azimuth phi_max k / (n_azimuth - 1) from the sun, and
        beyond phi_max the row is dark (``lit_azimuth``)."""
        G, R, S, W = self.base.shape
        out = np.zeros((G, R, n_azimuth, W), dtype=np.float32)
        phi_max = np.where(self.live, self.lit_azimuth(disc, mu_s), 0.0)
        sin_s = np.sqrt(max(1.0 - mu_s * mu_s, 0.0))
        u = np.linspace(0.0, 1.0, n_azimuth)
        todo = np.flatnonzero(phi_max > 0.0)

        def one(a):
            sl = todo[a:a + block]
            cos_phi = np.cos(phi_max[sl, None] * u[None, :])                      # (b, A)
            mus = (mu_s * self.a_i[sl, None, :]
                   + sin_s * self.b_i[sl, None, :] * cos_phi[..., None])         # (b, A, S)
            shape = mus.shape
            # only the nodes that see part of the disc
            lit = np.flatnonzero(mus > self.sun_rows["c_edge"][sl, None, :])
            T = np.zeros((sl.size, W, n_azimuth, S), dtype=np.float32)
            if lit.size:
                ia, rest = np.divmod(lit, shape[1] * shape[2])
                ja, ks = np.divmod(rest, shape[2])
                rows = {k: v[sl][ia, ks] for k, v in self.sun_rows.items()}
                Tl = disc.transmittance(rows, mus.reshape(-1)[lit])                 # (n, W)
                T[ia, :, ja, ks] = Tl
            # sum over the nodes: (b, W, A, S) x (b, W, S, G) -> (b, W, A, G)
            acc = np.matmul(T, self.base_t[sl])
            out[:, sl] = acc.transpose(3, 0, 2, 1)

        for_each(one, range(0, todo.size, block))
        return out, phi_max


#: Azimuth nodes per row of the camera's single-scattering table (``CameraRays.single``).
N_AZIMUTH = 32
#: Rows whose ray is integrated at most (rows with a ray of zero length are free);
#: beyond, a subset (with every row from ``HORIZON_BAND`` below the camera's
#: horizon to ``HORIZON_BAND`` above the level among them).
MAX_ROWS = 256
#: Elevation band (rad) below the camera's horizon and above the level within which
#: rows are always integrated.
HORIZON_BAND = np.radians(2.0)
#: Sun elevations (deg) between which the bake's single scattering passes from this
#: module's (below) to the tables' camera slice (above), blended linearly: with the
#: sun higher the slice is within 0.05 % (earth) and 0.3 % (earth-hazy) at a
#: fraction of the cost (docs/reference.md, "Twilight single scattering").
BLEND_DEG = (4.0, 8.0)


def blend_weight(mu_s: float) -> float:
    """Share of this module's single scattering for a sun at zenith cosine mu_s."""
    e = float(np.degrees(np.arcsin(np.clip(mu_s, -1.0, 1.0))))
    lo, hi = BLEND_DEG
    return float(np.clip((hi - e) / (hi - lo), 0.0, 1.0))


def node_rows(mu: np.ndarray, length: np.ndarray, mu_horizon: float,
              max_rows: int = MAX_ROWS) -> np.ndarray:
    """Which of the ascending zenith cosines ``mu`` (with ray lengths ``length``) get
    their own ray: all of them when at most ``max_rows`` rays have a length, else
    an evenly spread subset of those, every row from just below the camera's
    horizon to just above the level, and both ends."""
    keep = np.ones(mu.size, dtype=bool)
    live = np.flatnonzero(length > 0)
    if live.size > max_rows:
        keep[live] = False
        keep[live[np.round(np.linspace(0, live.size - 1, max_rows)).astype(np.int64)]] = True
        el = np.arcsin(np.clip(mu, -1, 1))
        el_h = np.arcsin(np.clip(mu_horizon, -1, 1))
        # from the band below the camera's horizon to the band above the level: an
        # elevated camera's horizon lies below the level, and the sky changes fastest
        # on the rays between (they graze the lower atmosphere)
        keep |= (el > el_h - HORIZON_BAND) & (el < max(el_h, 0.0) + HORIZON_BAND)
    return np.flatnonzero(keep)


class CameraTable:
    """Single scattering of one camera and sun on its rows: zenith cosines
    ``mu`` (M,) ascending, lit azimuth range ``phi_max`` (M,), values ``S``
    (G, M, A, W) without the phase (``CameraRays.single``)."""

    def __init__(self, mu: np.ndarray, phi_max: np.ndarray, S: np.ndarray) -> None:
        self.mu, self.phi_max, self.S = mu, phi_max, S


class ExactSingle:
    """Single scattering for the camera at radius ``r0`` and a sun at zenith cosine
    ``mu_s``, integrated on the rows asked for (``table``); rays and tables kept
    with ``tab`` for the last few cameras, rows and suns. ``weight``: its share
    of the bake's single scattering (``blend_weight``), the tables' camera
    slice the rest."""

    def __init__(self, atm: Atmosphere, tab: Tables, r0: float, mu_s: float, n_samples: int,
                 n_azimuth: int = N_AZIMUTH, max_rows: int = MAX_ROWS) -> None:
        self.atm, self.tab, self.r0, self.mu_s = atm, tab, float(r0), float(mu_s)
        self.n_samples, self.n_azimuth, self.max_rows = n_samples, n_azimuth, max_rows
        self.weight = blend_weight(mu_s)

    def table(self, mu_values: np.ndarray) -> CameraTable:
        """The ``CameraTable`` covering the zenith cosines ``mu_values``."""
        atm, tab, r0 = self.atm, self.tab, self.r0
        mu = np.unique(np.clip(np.asarray(mu_values, dtype=np.float64), -1.0, 1.0))
        memo = tab.__dict__.setdefault("_exact_single", {})
        key = (r0, self.mu_s, self.n_samples, self.n_azimuth, mu.size, mu.tobytes())
        hit = memo.get(key)
        if hit is not None:
            return hit
        bottom, top = atm.bottom_radius_m, atm.top_radius_m
        rr = np.full_like(mu, r0)
        hit_g = intersects_ground(rr, mu, bottom)
        length = np.where(hit_g, distance_to_bottom(rr, mu, bottom), distance_to_top(rr, mu, top))
        mu_h = -np.sqrt(max(1.0 - (bottom / r0) ** 2, 0.0))
        nodes = mu[node_rows(mu, np.nan_to_num(length), mu_h, self.max_rows)]
        disc = disc_transmittance(tab, atm.sun_angular_radius_rad)
        rays_memo = tab.__dict__.setdefault("_exact_rays", {})
        rkey = (r0, self.n_samples, nodes.size, nodes.tobytes())
        rays = rays_memo.get(rkey)
        if rays is None:
            from .single import phase_groups
            co = atm.coefficients(tab.wavelengths_nm)
            rays = CameraRays(atm, r0, nodes, co.extinction, co.scattering,
                              [g[1] for g in phase_groups(atm)], self.n_samples, disc)
            while len(rays_memo) >= 2:
                rays_memo.pop(next(iter(rays_memo)))
            rays_memo[rkey] = rays
        S, phi_max = rays.single(disc, self.mu_s, self.n_azimuth)
        out = CameraTable(nodes, phi_max, S)
        while len(memo) >= 4:
            memo.pop(next(iter(memo)))
        memo[key] = out
        return out


class AzimuthRows:
    """A ``CameraTable`` at the zenith cosines ``mu_rows`` (R,) of the rows to draw,
    projected: values and differences along azimuth channel by channel (C, R*A),
    C = G K, as ``render._RowTables``; rows between two table rows are the blend
    of both, resampled to the wider of their lit azimuth ranges."""

    def __init__(self, ct: CameraTable, mu_rows: np.ndarray, mu_s: float, P: np.ndarray,
                 dt: npt.DTypeLike) -> None:
        G, M, A, W = ct.S.shape
        K = P.shape[1]
        Sp = (np.ascontiguousarray(ct.S.transpose(1, 2, 0, 3)) @ P).reshape(M, A, G * K)
        mu_rows = np.clip(np.asarray(mu_rows, dtype=np.float64), -1.0, 1.0)
        j = np.clip(np.searchsorted(ct.mu, mu_rows) - 1, 0, max(M - 2, 0))
        if M == 1:
            j, f = np.zeros(mu_rows.size, np.int64), np.zeros(mu_rows.size)
        else:
            f = np.clip((mu_rows - ct.mu[j]) / (ct.mu[j + 1] - ct.mu[j]), 0.0, 1.0)
        j1 = np.minimum(j + 1, M - 1)
        p0, p1 = ct.phi_max[j], ct.phi_max[j1]
        phi = np.where(f <= 0.0, p0, np.where(f >= 1.0, p1, np.maximum(p0, p1)))
        phi = np.where(phi > 0.0, phi, np.pi)
        u = np.linspace(0.0, 1.0, A)
        rt = np.zeros((mu_rows.size, A, G * K))
        for node, w in ((j, 1.0 - f), (j1, f)):
            sel = np.flatnonzero(w > 0.0)
            if not sel.size:
                continue
            pn = ct.phi_max[node[sel]]
            x = np.clip(u[None, :] * (phi[sel] / np.where(pn > 0, pn, 1.0))[:, None] * (A - 1),
                        0.0, A - 1)
            x = np.where(pn[:, None] > 0, x, A - 1)              # a dark node: 0 everywhere
            i0 = np.minimum(x.astype(np.int64), A - 2)
            fx = (x - i0)[..., None]
            src = Sp[node[sel]]                                   # (n, A, C)
            a_ = np.take_along_axis(src, i0[..., None], axis=1)
            b_ = np.take_along_axis(src, i0[..., None] + 1, axis=1)
            rt[sel] += w[sel, None, None] * (a_ * (1.0 - fx) + b_ * fx)
        d = np.zeros_like(rt)
        d[:, :-1] = rt[:, 1:] - rt[:, :-1]
        self.value = np.ascontiguousarray(rt.reshape(-1, G * K).T, dtype=dt)
        self.diff = np.ascontiguousarray(d.reshape(-1, G * K).T, dtype=dt)
        self.A, self.dt = A, dt
        self.scale = (A - 1) / phi
        self.mu_s = float(mu_s)
        self.mu_rows = mu_rows
        self.sin_v = np.sqrt(np.maximum(1.0 - mu_rows * mu_rows, 0.0))

    def cells_at(self, row: np.ndarray, nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat lower-node index and fraction (n,) for view-sun cosines ``nu`` on rows
        ``row`` (int arrays of one shape): the azimuth from the sun, from nu."""
        A = self.A
        ss = np.sqrt(max(1.0 - self.mu_s * self.mu_s, 0.0))
        den = self.sin_v[row] * ss
        with np.errstate(divide="ignore", invalid="ignore"):
            c = np.where(den > 0, (nu - self.mu_rows[row] * self.mu_s) / np.where(den > 0, den, 1),
                         1.0)
        x = np.minimum(np.arccos(np.clip(c, -1.0, 1.0)) * self.scale[row], A - 1)
        i0 = np.minimum(x.astype(np.int32), A - 2)
        f = (x - i0).astype(self.dt)
        return (i0 + row.astype(np.int32) * A).ravel(), f.ravel()

    def cells(self, rows: slice, nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``cells_at`` for the rows ``rows`` (a slice) of ``nu`` (Rb, run)."""
        row = np.broadcast_to(np.arange(rows.start, rows.stop)[:, None], nu.shape)
        return self.cells_at(row, nu)
