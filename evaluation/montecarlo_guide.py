"""Where twilight light comes from: a tabulated sampling density for new directions
at vertices in the planet's shadow (``montecarlo._scatter``).

With the sun below the horizon nearly all the light seen from the ground is
scattered at least twice, and a vertex in the shadow is lit mostly by the single
scattering of a thin sunlit band far towards the sun, a few degrees above its
local horizon and tens of degrees wide in azimuth. A path that picks its next
direction from the phase function finds that band rarely; one that picks it
from this table finds it about as often as it matters.

The table holds a rough single-scattering radiance L(h, sun elevation; view
elevation, azimuth from the sun) arriving at a point: a midpoint march along
each ray with the wavelength-mean coefficients and ``SunlitTable``'s sun
transmittance. It is a sampling density only, never a value in an estimate
(the solver divides each sample's weight by the density it was drawn from),
so its roughness costs variance, not bias. Directions are drawn from cells
uniform in (sin elevation, azimuth) in proportion to L at the cell centre
times the cell's solid angle, mirrored in azimuth (the field is symmetric
about the sun's vertical plane); a vertex reads the slice of the nearest
altitude and sun-elevation nodes.
"""
from __future__ import annotations

import numpy as np

from .montecarlo_optics import Medium, SunlitTable, boundary_distance, radius_along

#: Share of each slice's probability spread uniformly over the sphere, so that the
#: table alone never gives a direction zero density.
FLOOR = 0.02
#: Sun-elevation nodes (deg): a shadowed vertex has the sun below its horizontal.
SUN_ELEVATIONS_DEG = tuple(np.linspace(-32.0, 0.0, 17))


def _graded(n: int, power: float) -> np.ndarray:
    """n + 1 edges on [-1, 1] (odd power: dense about 0)."""
    x = np.linspace(-1.0, 1.0, n + 1)
    return np.sign(x) * np.abs(x) ** power


class GlowGuide:
    """Direction sampler for shadowed vertices; ``sample`` and ``pdf`` per vertex.

    ``n_h`` altitude nodes (dense at the ground), ``sun_elevations_deg`` the
    sun-elevation nodes (a vertex in the shadow has its sun below its horizontal),
    ``n_el`` x ``n_az`` direction cells (elevation dense about the horizontal,
    azimuth on [0, pi] dense towards the sun), ``n_t`` march nodes per ray.
    """

    def __init__(self, medium: Medium, sunlit: SunlitTable, n_h: int = 12,
                 sun_elevations_deg=SUN_ELEVATIONS_DEG, n_el: int = 48,
                 n_az: int = 24, n_t: int = 64):
        self.medium = medium
        thick = medium.top - medium.bottom
        self.h = thick * np.linspace(0.0, 1.0, n_h) ** 2
        self.el_s = np.radians(np.asarray(sun_elevations_deg, float))
        self.sin_edges = np.sin(0.5 * np.pi * _graded(n_el, 2.0))
        self.az_edges = np.pi * np.linspace(0.0, 1.0, n_az + 1) ** 1.5
        s_mid = 0.5 * (self.sin_edges[1:] + self.sin_edges[:-1])
        a_mid = 0.5 * (self.az_edges[1:] + self.az_edges[:-1])
        cell = np.outer(np.diff(self.sin_edges), np.diff(self.az_edges))     # solid angle / 2
        S, A = np.meshgrid(s_mid, a_mid, indexing="ij")
        c = np.sqrt(1.0 - S * S)
        om = np.stack([c * np.cos(A), c * np.sin(A), S], axis=-1).reshape(-1, 3)
        prob = np.empty((n_h, self.el_s.size, om.shape[0]))
        self.total = np.empty((n_h, self.el_s.size))
        for i, h in enumerate(self.h):
            for j, es in enumerate(self.el_s):
                L = self._radiance(sunlit, medium.bottom + h, es, om, n_t)
                p = L * cell.reshape(-1)
                tot = p.sum()
                self.total[i, j] = 2.0 * tot
                p = p / tot if tot > 0 else cell.reshape(-1) / cell.sum()
                prob[i, j] = (1.0 - FLOOR) * p + FLOOR * cell.reshape(-1) / cell.sum()
        self.shape = (n_el, n_az)
        self.prob = prob
        self.cdf = np.cumsum(prob, axis=2)
        self.cdf[..., -1] = 1.0
        self.density = prob / (2.0 * cell.reshape(-1))[None, None, :]        # per sr

    def _radiance(self, sunlit, r, el_s, om, n_t):
        """Rough single scattering (wavelength mean, per unit irradiance) arriving at
        radius r along -om for each direction om (K, 3) in the frame with the zenith
        z and the sun in the x-z plane at elevation el_s."""
        med = self.medium
        mu = om[:, 2]
        D, _ = boundary_distance(med, np.full(mu.size, r), mu)
        u = ((np.arange(n_t) + 0.5) / n_t) ** 2
        du = np.diff(np.concatenate([[0.0], ((np.arange(1, n_t + 1)) / n_t) ** 2]))
        t = D[:, None] * u[None, :]
        dt = D[:, None] * du[None, :]
        rr = radius_along(r, mu[:, None], t)
        s = np.array([np.cos(el_s), 0.0, np.sin(el_s)])
        mus = (r * s[2] + t * (om @ s)[:, None]) / np.maximum(rr, 1.0)
        rho = med.densities(rr)                                              # (C, K, n_t)
        ext = med.ext.mean(axis=1)
        tau = np.cumsum(np.einsum("ckn,c->kn", rho, ext) * dt, axis=1)
        nu = om @ s
        src = np.zeros_like(t)
        for c in med.scatterers:
            src += rho[c] * med.sca[c].mean() * med.phases[c](nu)[:, None]
        return np.sum(src * np.exp(-tau) * sunlit(rr, mus) * dt, axis=1)

    def source(self, r, mu_s):
        """The rough radiance integrated over all directions (sr, per unit irradiance)
        at radii r with the sun at mu_s, bilinear on the nodes and clamped to them: a
        sampling density for where the first vertex of a twilight view ray goes."""
        fh = np.interp(r - self.medium.bottom, self.h, np.arange(self.h.size))
        fe = np.interp(np.arcsin(np.clip(mu_s, -1.0, 1.0)), self.el_s, np.arange(self.el_s.size))
        i = np.minimum(fh.astype(int), self.h.size - 2)
        j = np.minimum(fe.astype(int), self.el_s.size - 2)
        a, b = fh - i, fe - j
        T = self.total
        return ((1 - a) * ((1 - b) * T[i, j] + b * T[i, j + 1]) +
                a * ((1 - b) * T[i + 1, j] + b * T[i + 1, j + 1]))

    def _frame(self, x, xr, sun):
        up = x / xr[:, None]
        mus = np.clip(up @ sun, -1.0, 1.0)
        e1 = sun[None, :] - mus[:, None] * up
        n1 = np.sqrt(np.sum(e1 * e1, axis=1))
        fallback = np.cross(up, np.array([1.0, 0.0, 0.0]))
        fallback = np.where(np.sum(fallback * fallback, axis=1)[:, None] > 1e-12, fallback,
                            np.cross(up, np.array([0.0, 1.0, 0.0])))
        e1 = np.where(n1[:, None] > 1e-9, e1 / np.maximum(n1, 1e-300)[:, None], fallback)
        e1 /= np.sqrt(np.sum(e1 * e1, axis=1))[:, None]
        e2 = np.cross(up, e1)
        i = np.clip(np.rint(np.interp(xr - self.medium.bottom, self.h, np.arange(self.h.size))),
                    0, self.h.size - 1).astype(int)
        j = np.clip(np.rint(np.interp(np.arcsin(mus), self.el_s, np.arange(self.el_s.size))),
                    0, self.el_s.size - 1).astype(int)
        return up, e1, e2, i, j

    def sample(self, x, xr, sun, rng):
        """Directions (V, 3) for vertices x (V, 3) at radii xr (V,), sun ``sun`` (3,)."""
        up, e1, e2, i, j = self._frame(x, xr, sun)
        V = x.shape[0]
        cell = np.sum(self.cdf[i, j] < rng.random(V)[:, None], axis=1)
        cell = np.minimum(cell, self.prob.shape[2] - 1)
        ke, ka = np.divmod(cell, self.shape[1])
        se = self.sin_edges[ke] + rng.random(V) * (self.sin_edges[ke + 1] - self.sin_edges[ke])
        az = self.az_edges[ka] + rng.random(V) * (self.az_edges[ka + 1] - self.az_edges[ka])
        az = np.where(rng.random(V) < 0.5, az, -az)
        ce = np.sqrt(np.maximum(1.0 - se * se, 0.0))
        out = ((ce * np.cos(az))[:, None] * e1 + (ce * np.sin(az))[:, None] * e2
               + se[:, None] * up)
        return out / np.sqrt(np.sum(out * out, axis=1))[:, None]

    def pdf(self, x, xr, sun, om):
        """Density per steradian of ``sample`` at directions om (V, 3)."""
        up, e1, e2, i, j = self._frame(x, xr, sun)
        se = np.clip(np.sum(om * up, axis=1), -1.0, 1.0)
        az = np.abs(np.arctan2(np.sum(om * e2, axis=1), np.sum(om * e1, axis=1)))
        ke = np.clip(np.searchsorted(self.sin_edges, se, side="right") - 1, 0, self.shape[0] - 1)
        ka = np.clip(np.searchsorted(self.az_edges, az, side="right") - 1, 0, self.shape[1] - 1)
        return self.density[i, j, ke * self.shape[1] + ka]
