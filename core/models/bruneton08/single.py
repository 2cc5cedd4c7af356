"""Single scattering: the table S1(r, mu, mu_s, nu) per phase group.

[Bruneton17] (2017, functions.glsl, "Single scattering"): ``ComputeSingleScatteringIntegrand``
and ``ComputeSingleScattering``, with the Rayleigh and Mie parts kept
apart (here: one table per phase function) and the phase function applied
at lookup; [Bruneton08], eq. 7 and Algorithm 4.1 line 3.
Along each texel's ray the quadrature nodes are graded towards its perigee
(``graded_nodes``); the view transmittance is a nested quadrature along the
ray, the sun transmittance comes from the optical-depth table. Radiance per
unit solar irradiance (E_sun = 1), lengths in m.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ...geometry import distance_to_bottom, distance_to_top, intersects_ground
from ...medium.quadrature import gauss_legendre
from .parallel import for_each
from .transmittance import DiscTransmittance, SunPaths

if TYPE_CHECKING:
    from ...medium.atmosphere import Atmosphere, Coefficients
    from ...medium.phase import PhaseFunction
    from .mappings import Grid
    from .tables import TableSettings
    from .transmittance import OpticalDepthTable

#: Quadrature along each (r, mu) texel ray: (s, ws, ri, mui, hit, d or tau_v) of
#: :func:`ray_samples` and :func:`single_scattering_table`.
RaySamples = tuple[np.ndarray, ...]


def phase_groups(atm: Atmosphere) -> list[tuple[PhaseFunction, list[int]]]:
    """Group scattering constituents by phase function: [(phase, [indices])]."""
    groups: list[tuple[PhaseFunction, list[int]]] = []
    for i, c in enumerate(atm.constituents):
        if c.phase is None:
            continue
        for ph, idx in groups:
            if ph == c.phase:
                idx.append(i)
                break
        else:
            groups.append((c.phase, [i]))
    return groups


def _graded_piece(lo, hi, m, toward_hi):
    """m Gauss-Legendre nodes and weights on [lo, hi], dense at hi or at lo:
    s = hi - L (1 - u)^2 or s = lo + L u^2 (ds/du = 0 at the dense end)."""
    x, w = gauss_legendre(m)
    u = 0.5 * (x + 1.0)                            # 0..1, ascending
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    L = (hi - lo)[..., None]
    if toward_hi:
        return hi[..., None] - L * (1.0 - u) ** 2, 2.0 * L * (1.0 - u) * 0.5 * w
    return lo[..., None] + L * u ** 2, 2.0 * L * u * 0.5 * w


def graded_nodes(d: np.ndarray, s_p: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadrature nodes and weights (..., n) on [0, d], dense at the perigee s_p.

    The ray is split at its lowest point s_p (where the air is densest), and
    each piece gets half the nodes, graded towards the perigee; a ray whose
    perigee is one of its ends (an upward ray: its start; a ray down to the
    ground: its end) gets all n nodes on its one piece. A grazing ray 900 km
    long then has nodes where its first hundred km are: with uniform nodes
    the horizon seen from 1 m up came out 55 % too dark
    (docs/bruneton_accuracy.md).
    """
    d = np.asarray(d, dtype=np.float64)
    s_p = np.broadcast_to(np.asarray(s_p, dtype=np.float64), d.shape)
    n1 = n // 2
    zero = np.zeros_like(d)
    a_s, a_w = _graded_piece(zero, s_p, n1, True)
    b_s, b_w = _graded_piece(s_p, d, n - n1, False)
    s_split = np.concatenate([a_s, b_s], axis=-1)
    w_split = np.concatenate([a_w, b_w], axis=-1)
    up_s, up_w = _graded_piece(zero, d, n, False)          # perigee at the start
    dn_s, dn_w = _graded_piece(zero, d, n, True)           # perigee at the end
    at_start = (s_p <= 0.0)[..., None]
    at_end = ((s_p >= d) & (d > 0.0))[..., None]
    s = np.where(at_start, up_s, np.where(at_end, dn_s, s_split))
    w = np.where(at_start, up_w, np.where(at_end, dn_w, w_split))
    return s, w


def ray_samples(grid: Grid, r_nodes: np.ndarray, mu_nodes: np.ndarray,
                n: int) -> RaySamples:
    """Quadrature points along each (r, mu) texel ray, to the ground or the top.

    Returns (s, ws, ri, mui, hit, d): distances (R, MU, S) and weights (m),
    radius and zenith cosine at each point, whether the ray hits the ground,
    the ray length (R, MU).
    """
    r = r_nodes[:, None]
    mu = mu_nodes
    hit = intersects_ground(r, mu, grid.bottom)
    d = np.where(hit, distance_to_bottom(r, mu, grid.bottom), distance_to_top(r, mu, grid.top))
    d = np.where(np.isfinite(d), d, 0.0)
    s, ws = graded_nodes(d, np.clip(-r * mu, 0.0, d), n)         # (R, MU, S)
    r3 = r[..., None]
    ri = np.sqrt(np.maximum(s * s + 2 * r3 * mu[..., None] * s + r3 ** 2, 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        mui = np.clip((r3 * mu[..., None] + s) / ri, -1, 1)
    return s, ws, ri, mui, hit, d


def view_optical_depth(atm: Atmosphere, ext: np.ndarray, r: np.ndarray, mu: np.ndarray,
                       s: np.ndarray, n_sub: int = 6) -> np.ndarray:
    """Optical depth (R, MU, S, W) from the texel origin to each sample, by nested quadrature."""
    R_, M_, S_ = s.shape
    edges = np.concatenate([np.zeros((R_, M_, 1)), s], axis=-1)
    x, w = gauss_legendre(n_sub)
    lo, hi = edges[..., :-1], edges[..., 1:]
    hm, hr = 0.5 * (lo + hi), 0.5 * (hi - lo)
    pts = hm[..., None] + hr[..., None] * x                      # (R, MU, S, n)
    r4 = r[:, None, None, None]
    rr = np.sqrt(np.maximum(pts ** 2 + 2 * r4 * mu[..., None, None] * pts + r4 ** 2, 0))
    rho = atm.densities(rr - atm.bottom_radius_m)                # (C, R, MU, S, n)
    seg = np.einsum("crmsn,n->crms", rho, w) * hr[None]
    cum = np.cumsum(seg, axis=-1)
    return np.einsum("crms,cw->rmsw", cum, ext)


def single_scattering_table(atm: Atmosphere, grid: Grid, r_nodes: np.ndarray,
                            depth: OpticalDepthTable, ext: np.ndarray, sca: np.ndarray,
                            group_idx: Sequence[Sequence[int]], n_samples: int, dt: npt.DTypeLike,
                            mu_s_values: npt.ArrayLike | None = None,
                            geometry: SingleGeometry | None = None, sun_disc: str = "smoothstep"
                            ) -> tuple[np.ndarray, RaySamples]:
    """Single scattering per phase group, (G, R, MU, MUS, NU, W), E_sun = 1, without the phase.

    2017 ``ComputeSingleScattering``: the sum over the ray's quadrature
    points y of sigma_g(y) T(x, y) T(y, sun) w, with T(y, sun) from the
    optical-depth table times the visible fraction of the solar disc
    (``sun_visibility``). ``r_nodes`` (R,) are the radii to compute at,
    ``mu_s_values`` (default: the grid's nodes) the sun zenith cosines.
    Also returns the ray geometry (s, ws, ri, mui, hit, tau_v) for the
    gather of orders >= 2. ``geometry``: :func:`single_scattering_geometry` of
    these arguments, when the caller keeps it for several suns. ``sun_disc``:
    ``TableSettings.sun_disc``.
    """
    geo = geometry or single_scattering_geometry(atm, grid, r_nodes, depth, ext, sca, group_idx,
                                                 n_samples, sun_disc)
    W = ext.shape[1]
    mu_n, r0, base32, sun = geo.mu_n, geo.r0, geo.base32, geo.sun
    s, ri = geo.samples[0], geo.samples[2]
    mus_n = grid.mu_s_nodes() if mu_s_values is None else np.asarray(mu_s_values, float).ravel()
    nu_n = grid.nu_nodes()
    G = len(group_idx)
    out = np.zeros((G, len(r_nodes), grid.n_mu, len(mus_n), grid.n_nu, W), dtype=dt)
    if sun is None or base32 is None:          # no phase group
        return out, geo.samples

    def one(k):
        mu_s = mus_n[k]
        sq = np.sqrt(np.maximum((1 - mu_n ** 2) * (1 - mu_s ** 2), 0))    # (R, MU)
        nu = np.clip(nu_n[None, None, :], (mu_n * mu_s - sq)[..., None],
                     (mu_n * mu_s + sq)[..., None])
        mus_i = np.clip((r0 * mu_s + s[:, :, None, :] * nu[..., None]) / ri[:, :, None, :], -1, 1)
        tsun = sun.transmittance(mus_i)                                  # (R, MU, NU, S, W)
        out[:, :, :, k, :, :] = np.einsum("grmsw,rmnsw->grmnw", base32, tsun)

    for_each(one, range(len(mus_n)))
    return out, geo.samples


class SingleGeometry:
    """What single scattering at radii ``r_nodes`` needs whatever the sun: the
    view zenith nodes ``mu_n``, the ray samples (s, ws, ri, mui, hit, tau_v),
    sigma_g exp(-tau_v) ws per phase group in float32 (``base32``) and the
    sun paths from every sample (``sun``)."""

    def __init__(self, mu_n: np.ndarray, r0: np.ndarray, samples: RaySamples,
                 base32: np.ndarray | None, sun: SunPaths | None) -> None:
        self.mu_n, self.r0, self.samples, self.base32, self.sun = mu_n, r0, samples, base32, sun


def single_scattering_geometry(atm: Atmosphere, grid: Grid, r_nodes: np.ndarray,
                               depth: OpticalDepthTable, ext: np.ndarray, sca: np.ndarray,
                               group_idx: Sequence[Sequence[int]],
                               n_samples: int, sun_disc: str = "smoothstep") -> SingleGeometry:
    """The sun-independent part of :func:`single_scattering_table`."""
    mu_n = grid.mu_nodes(r_nodes)
    s, ws, ri, mui, hit, _ = ray_samples(grid, r_nodes, mu_n, n_samples)
    tau_v = view_optical_depth(atm, ext, r_nodes, mu_n, s)            # (R, MU, S, W)
    samples = (s, ws, ri, mui, hit, tau_v)
    r0 = r_nodes[:, None, None, None]
    if not len(group_idx):
        return SingleGeometry(mu_n, r0, samples, None, None)
    rho = atm.densities(ri - atm.bottom_radius_m)                       # (C, R, MU, S)
    sig = np.stack([np.einsum("crms,cw->rmsw", rho[idx], sca[idx]) for idx in group_idx])
    base = sig * (np.exp(-tau_v) * ws[..., None])[None]               # (G, R, MU, S, W)
    alpha = atm.sun_angular_radius_rad
    disc = DiscTransmittance(depth, alpha) if sun_disc == "mean" else None
    sun = SunPaths(depth, ri[:, :, None, :], alpha, disc)                   # (R, MU, 1, S)
    return SingleGeometry(mu_n, r0, samples, base.astype(np.float32), sun)


def final_single_table(atm: Atmosphere, co: Coefficients, group_idx: Sequence[Sequence[int]],
                       depth: OpticalDepthTable, grid: Grid,
                       st: TableSettings) -> Callable[[], np.ndarray]:
    """A function computing the single-scattering table on ``grid`` at all its r
    nodes (``single_scattering_table`` with the settings ``st``: ray samples,
    dtype) from the coefficients ``co``: what
    ``Tables.single_pending`` holds until the table is read."""
    def compute() -> np.ndarray:
        table, _ = single_scattering_table(atm, grid, grid.r_nodes(), depth, co.extinction,
                                           co.scattering, group_idx, st.ray_samples,
                                           np.dtype(st.dtype), sun_disc=st.sun_disc)
        return table
    return compute
