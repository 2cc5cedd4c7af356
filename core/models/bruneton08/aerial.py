"""Aerial perspective from the tables: T and S between the camera and a point.

For a camera at x and a point p at distance d along a view ray,
[Bruneton08] (section 4, "rendering": eq. 11 with the point's own term)
writes the in-scattered radiance as the difference of two table lookups,
S(x -> p) = S(x) - T(x, p) S(p), and [Bruneton17] ``GetSkyRadianceToPoint``
does the same. Both terms are long rays, so where they nearly cancel (a
short distance, a near-horizontal ray, whose lookups at x and p sit in mu
cells of different widths on either side of its horizon, a long ray that
grazes the ground) the difference of two interpolated values is mostly
interpolation error: the horizon line of 2017 and negative in-scatter near
the camera. Here instead:

* **T(x, p)** by Gauss-Legendre quadrature of the extinction along the
  segment itself (seed eq. 1), never a ratio of table values;
* **single scattering** exactly (the integral of [Bruneton08] eq. 7 along
  the segment): T(x, y) sum_g sigma_g(y) P_g(nu) T_sun(y) E_sun at the
  same quadrature nodes, with the solar disc's mean transmittance
  (``camera.DiscTransmittance``) that the sky's own single scattering uses;
* **orders >= 2** marched through the scattering density at the same nodes,
  S_m = int T(x, y) J(y) dy ([Bruneton08] eq. 10 along the segment), with
  J = sum_g sigma_g int P_g L dw' formed from the sky the model renders at
  the orders >= 2 grid's r nodes (all orders and the lit ground,
  ``DensityField``) at three sun angles around the camera's; the march's
  total for the whole ray is tied to the tables' orders >= 2 (what the sky
  shows) by a factor that grows as the square of the share of the ray
  reached (``table_ratio``), so a point at the top of the atmosphere gives
  the sky, and points near the camera, where the difference form cancels,
  keep the march (whose ratio to the tables differs between rays that end
  on the ground and rays that leave the atmosphere: applied near the camera
  it would put a step at the horizon).

The quadrature cuts each ray at a geometric ladder of distances from the
camera (so a 100 m point and a 300 km one are both resolved), at every
requested distance, at the ray's perigee, where it crosses a kink of a
density profile (ozone's tent corners: a piece across one put T 0.3 % off
at 300 km) and where it leaves the atmosphere or meets the ground, with
``GL_NODES`` Gauss-Legendre nodes per piece (T within 1e-4 of
``core.medium.transmittance.column_along`` for earth, earth-hazy and mars);
a requested distance beyond the ray's end is read at that end (the
ground, or the top of the atmosphere, beyond which nothing scatters).
Radiance in W m^-2 sr^-1 nm^-1 (E_sun included), distances in m.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ...geometry import distance_to_bottom, distance_to_top, intersects_ground, point_along
from ...medium.quadrature import gauss_legendre
from .azimuth import lookup as azimuth_lookup
from .camera import blend_weight, disc_transmittance
from .irradiance import direct_irradiance
from .mappings import blend_mu_s, lerp_index, r_of_unit, rho_of_r, unit_to_index
from .multiple import DensityOperator
from .parallel import for_each
from .render import lookup_mu_azimuth, multiple_slice
from .single import phase_groups
from .transmittance import transmittance_to_ground

if TYPE_CHECKING:
    from ...medium.atmosphere import Atmosphere, Coefficients
    from .tables import Tables, TableSettings

#: The sky radiance (N, W), E_sun included, of directions (N, 3) for a sun (3,) seen
#: from an altitude (m): the model's own (its exact single scattering), or None for
#: the plain 4-D lookups (``render.render``).
SkyFunction = Callable[[np.ndarray, np.ndarray, float], np.ndarray]

#: Gauss-Legendre nodes per piece of a ray (and per piece of its optical depth).
GL_NODES = 4
#: Target directions of the scattering density: zenith angles x azimuths from the sun.
J_MU, J_PHI = 33, 13
#: Source quadrature of the scattering density, polar angles x azimuths about the
#: sun, at most: twice the precompute's polar nodes and three times its azimuths
#: (``density_sources``). The precompute's own 32 x 12 put J up to 2.8 % off at
#: 680 nm (earth, sun 30, 5 and -6 deg, against a sphere quadrature of the same
#: sky split at the horizon; ``benchmarks/aerial_accuracy.py --density``): the
#: sky changes fast along each ring about the sun where it crosses the horizon's
#: glow; 64 x 36 is within 0.2 % (earth and earth-hazy).
J_THETA_SOURCES, J_PHI_SOURCES = 64, 36
J_SOURCES = (J_THETA_SOURCES, J_PHI_SOURCES)
#: Radial nodes of the scattering density (at least the orders >= 2 grid's), on its
#: mapping (rho = sqrt(r^2 - bottom^2) uniform): linear interpolation of J between
#: 16 such nodes was 5-10 % off at 500-1000 m in haze, 33 nodes are within 1 %.
J_R = 33
#: Phase asymmetry from which J is formed from the model's own sky at every sun.
PEAKED_G = 0.5
#: The ladder of cuts along every ray: distances from the camera, m (ratio 1.5).
LADDER_M = np.geomspace(1.0, 2.0e7, int(np.ceil(np.log(2.0e7) / np.log(1.5))) + 1)


@dataclass
class SegmentParts:
    """Spectral aerial perspective of (N rays, M distances): ``transmittance``,
    ``inscatter`` (all orders), ``inscatter_single``, each (N, M, W)."""
    transmittance: np.ndarray
    inscatter: np.ndarray
    inscatter_single: np.ndarray


def ray_span(r0: float, mu: np.ndarray, bottom: float, top: float) -> tuple[np.ndarray, ...]:
    """(start, end, ground) per ray: where it is inside the atmosphere (m from
    the camera; start > 0 for a camera above it) and whether it ends on the
    ground. A ray that misses the atmosphere has start = end = 0."""
    mu = np.asarray(mu, dtype=np.float64)
    r = np.full_like(mu, r0)
    ground = intersects_ground(r, mu, bottom)
    d_ground = np.where(ground, distance_to_bottom(r, mu, bottom), np.inf)
    if r0 <= top:
        start = np.zeros_like(mu)
        end = np.minimum(distance_to_top(r, mu, top), d_ground)
        return start, end, ground
    disc = (r0 * mu) ** 2 - (r0 - top) * (r0 + top)
    sq = np.sqrt(np.maximum(disc, 0.0))
    hit = (disc > 0.0) & (mu < 0.0)
    start = np.where(hit, -r0 * mu - sq, 0.0)
    end = np.where(hit, np.minimum(-r0 * mu + sq, d_ground), 0.0)
    return start, end, ground & hit


_INTEGRATION: dict[int, np.ndarray] = {}
_GL = {GL_NODES: gauss_legendre(GL_NODES)}


def _spectra(atm: Atmosphere, tab: Tables) -> tuple[Coefficients, np.ndarray]:
    """The atmosphere's coefficients and solar spectrum at the tables' wavelengths
    (kept with the tables: every block of rays reads them)."""
    memo = tab.__dict__.setdefault("_aerial_spectra", {})
    key = atm.content_hash()
    if key not in memo:
        memo.clear()
        wl = tab.wavelengths_nm
        memo[key] = (atm.coefficients(wl),
                     np.asarray(atm.solar_irradiance(wl), dtype=np.float64))
    return memo[key]


def integration_matrix(n: int) -> np.ndarray:
    """A (n, n): int_{-1}^{x_k} f = sum_j A[k, j] f(x_j) for the n Gauss-Legendre
    nodes x, exact for polynomials of degree < n (the optical depth from a piece's
    start to each of its nodes, from the extinction at the nodes alone)."""
    if n in _INTEGRATION:
        return _INTEGRATION[n]
    x, _ = np.polynomial.legendre.leggauss(n)
    A = np.empty((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = 1.0
        c = np.polynomial.polynomial.polyint(np.polynomial.polynomial.polyfit(x, e, n - 1))
        A[:, j] = np.polynomial.polynomial.polyval(x, c) - \
            np.polynomial.polynomial.polyval(-1.0, c)
    _INTEGRATION[n] = A
    return A


def _cuts(D: np.ndarray, start: np.ndarray, end: np.ndarray,
          extra: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The sorted cuts (N, K) of each ray and the cut index (N, M) of each distance.

    The ladder (``LADDER_M``), thinned where the requested distances are already
    within a ratio of 1.25 of its rungs, the distances, the ``extra`` cuts (N, E)
    of each ray (its perigee, its crossings of the profiles' kinks), the ray's
    start and end; everything clipped to [start, end]."""
    lg = np.log(np.maximum(D, 1e-9))
    keep = np.abs(np.log(LADDER_M)[:, None] - lg[None, :]).min(axis=1) >= np.log(1.25)
    ladder = LADDER_M[keep]
    N, M = start.size, D.size
    cuts = np.concatenate([np.broadcast_to(D, (N, M)), np.broadcast_to(ladder, (N, ladder.size)),
                           extra, start[:, None], end[:, None]], axis=1)
    cuts = np.clip(cuts, start[:, None], end[:, None])
    order = np.argsort(cuts, axis=1, kind="stable")
    where = np.empty_like(order)
    np.put_along_axis(where, order, np.arange(order.shape[1])[None, :], axis=1)
    bp = np.take_along_axis(cuts, order, axis=1)
    # cuts past every ray's end add nothing: keep up to the first that reaches it
    last = int(np.max(np.argmax(bp >= end[:, None], axis=1))) + 1
    return bp[:, :max(last, 2)], np.minimum(where[:, :M], max(last, 2) - 1)


def density_sources(settings: TableSettings) -> tuple[int, int]:
    """(polar, azimuth) source nodes of the aerial scattering density for tables
    whose orders >= 2 were computed with ``settings`` (``J_THETA_SOURCES``)."""
    return (min(2 * settings.density_theta, J_THETA_SOURCES),
            min(3 * settings.density_phi, J_PHI_SOURCES))


@dataclass
class _Geometry:
    """What a ray's march needs that depends on its zenith cosine alone, for
    distinct ``mu`` (U,): ``span`` (start, end, ground), the cuts ``bp`` (U, K) and
    each distance's cut ``at_D`` (U, M), the nodes' distances ``t`` and radii ``ri``
    (U, P, n), the constituents' densities ``rho_l`` (U, P, n, C), the optical
    depth at the cuts ``tau_cut`` (U, K, W) and ``T_node`` (U, P, n, W), float32:
    T(x, node) times the node's quadrature weight."""
    span: tuple[np.ndarray, np.ndarray, np.ndarray]
    bp: np.ndarray
    at_D: np.ndarray
    t: np.ndarray
    ri: np.ndarray
    rho_l: np.ndarray
    tau_cut: np.ndarray
    T_node: np.ndarray


def _segment_geometry(atm: Atmosphere, co: Coefficients, r0: float, mu: np.ndarray,
                      D: np.ndarray) -> _Geometry:
    """The :class:`_Geometry` of rays of zenith cosines ``mu`` from radius ``r0``."""
    bottom, top = atm.bottom_radius_m, atm.top_radius_m
    N, W = mu.size, co.extinction.shape[-1]
    start, end, ground = ray_span(r0, mu, bottom, top)
    # where the ray crosses a kink of a density profile (ozone's tent corners, a
    # layer's top): quadrature pieces must not straddle one
    kinks = [np.clip(-r0 * mu, start, end)]
    for hk in sorted({float(b) for c in atm.constituents for b in c.density.breaks_m
                      if 0.0 < b < atm.thickness_m}):
        rk = bottom + hk
        dk = (r0 * mu) ** 2 - (r0 - rk) * (r0 + rk)
        sq = np.sqrt(np.maximum(dk, 0.0))
        for root in (-r0 * mu - sq, -r0 * mu + sq):
            kinks.append(np.where(dk > 0, np.clip(root, start, end), start))
    bp, at_D = _cuts(D, start, end, np.stack(kinks, axis=1))
    a, half = bp[:, :-1], 0.5 * (bp[:, 1:] - bp[:, :-1])                 # (N, P)
    x, w = _GL[GL_NODES]
    frac = 0.5 * (x + 1.0)
    t = a[..., None] + (2.0 * half)[..., None] * frac                   # (N, P, n)
    ri, _ = point_along(r0, mu[:, None, None], t)
    rho = atm.densities(np.maximum(ri - bottom, 0.0))                   # (C, N, P, n)
    rho_l = np.moveaxis(rho, 0, -1)
    sig_t = rho_l @ co.extinction                                       # (N, P, n, W)
    tau_piece = (w @ sig_t) * half[..., None]
    tau_cut = np.concatenate([np.zeros((N, 1, W)), np.cumsum(tau_piece, axis=1)], axis=1)
    tau_in = (integration_matrix(GL_NODES) @ sig_t) * half[..., None, None]
    T_node = np.exp(-(tau_cut[:, :-1, None, :] + tau_in).astype(np.float32))
    T_node *= (w[:, None] * half[..., None, None]).astype(np.float32)
    return _Geometry(span=(start, end, ground), bp=bp, at_D=at_D, t=t, ri=ri, rho_l=rho_l,
                     tau_cut=tau_cut, T_node=T_node)


def aerial_segments(atm: Atmosphere, tab: Tables, view_dirs: np.ndarray, distances_m: np.ndarray,
                    sun_dir: np.ndarray, altitude_m: float,
                    sky: SkyFunction | None = None, sky_always: bool = False,
                    sources: tuple[int, int] = J_SOURCES) -> SegmentParts:
    """T, S and single-scattered S from the camera to each distance along each ray.

    ``view_dirs`` (N, 3) unit vectors, ``distances_m`` (M,) >= 0, ``sun_dir``
    (3,) unit vector, towards the sun; ``sky``, ``sky_always``, ``sources``: see
    :class:`DensityStack`; see the module docstring for the method.
    """
    wl = tab.wavelengths_nm
    co, E_sun = _spectra(atm, tab)
    r0 = atm.bottom_radius_m + float(altitude_m)
    v = np.asarray(view_dirs, dtype=np.float64)
    s = np.asarray(sun_dir, dtype=np.float64)
    D = np.asarray(distances_m, dtype=np.float64).reshape(-1)
    N, W = v.shape[0], wl.size
    mu = np.clip(v[:, 2], -1.0, 1.0)
    nu = np.clip(v @ s, -1.0, 1.0)
    mu_s0 = float(np.clip(s[2], -1.0, 1.0))
    # everything but the sun's part depends on the ray's zenith angle alone: made
    # once per distinct mu (a row of the volume's grid), then read per ray
    mu_u, inv = np.unique(mu, return_inverse=True)
    geo = _segment_geometry(atm, co, r0, mu_u, D)
    start, ground = geo.span[0][inv], geo.span[2][inv]
    bp, at_D, t, ri, T_node = (a[inv] for a in (geo.bp, geo.at_D, geo.t, geo.ri, geo.T_node))
    frac = 0.5 * (_GL[GL_NODES][0] + 1.0)
    # single scattering at the nodes: sun transmittance over the disc, phase per group
    mus = np.clip((r0 * mu_s0 + t * nu[:, None, None]) / ri, -1.0, 1.0)
    disc = disc_transmittance(tab, atm.sun_angular_radius_rad)
    n_node = geo.ri[0].size
    rows_d = {k: np.reshape(a, (mu_u.size, n_node))[inv].reshape(-1)
              for k, a in disc.rows(geo.ri.reshape(-1)).items()}
    Ts = disc.transmittance(rows_d, mus.reshape(-1)).reshape(ri.shape + (W,))
    groups = phase_groups(atm)
    rho32 = geo.rho_l.astype(np.float32)
    sig_g = [(rho32[..., idx] @ co.scattering[idx].astype(np.float32))[inv]
             for _, idx in groups]
    src = sum(sg * np.asarray(ph(nu), dtype=np.float32)[:, None, None, None]
              for sg, (ph, _) in zip(sig_g, groups, strict=True))
    Ts *= src
    piece = np.einsum("npkw,npkw->npw", T_node, Ts).astype(np.float64) * E_sun
    S1_cut = np.concatenate([np.zeros((N, 1, W)), np.cumsum(piece, axis=1)], axis=1)
    rows = np.arange(N)[:, None]
    S1 = S1_cut[rows, at_D]                                             # (N, M, W)
    T = np.exp(-geo.tau_cut[np.arange(mu_u.size)[:, None], geo.at_D])[inv]
    if tab.multiple is None or not groups:
        return SegmentParts(transmittance=T, inscatter=S1, inscatter_single=S1)
    # orders >= 2: T(x, y) J(y) at the same nodes. J_g (without sigma_g) is smooth
    # along a ray: looked up at the cuts, linear between them, sigma_g at each node
    rc, muc = (a[inv] for a in point_along(r0, mu_u[:, None], geo.bp))
    musc = np.clip((r0 * mu_s0 + bp * nu[:, None]) / rc, -1.0, 1.0)
    Jc = density_stack(atm, tab, mu_s0, sky, sky_always, sources).at(rc, muc, musc, nu)
    dJ = Jc[:, 1:] - Jc[:, :-1]
    fr = frac.astype(np.float32)[:, None]
    J = np.zeros_like(T_node)
    for k, sg in enumerate(sig_g):
        Jg = Jc[:, :-1, None, k] + dJ[:, :, None, k] * fr               # (N, P, n, W)
        Jg *= sg
        J += Jg
    piece_m = np.einsum("npkw,npkw->npw", T_node, J).astype(np.float64)
    Sm_cut = np.concatenate([np.zeros((N, 1, W)), np.cumsum(piece_m, axis=1)], axis=1)
    f = table_ratio(tab, r0, mu, mu_s0, nu, ground, start, Sm_cut[:, -1] / E_sun)
    Sm = Sm_cut[rows, at_D]
    # the tables' total is reached at the ray's end, the march kept near the camera:
    # the correction grows as (share of the ray's J)^2, so the ratio, which differs
    # between rays that end on the ground and rays that leave the atmosphere, puts
    # no step at the horizon into nearby points
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(Sm_cut[:, -1:] > 0, Sm / np.where(Sm_cut[:, -1:] > 0, Sm_cut[:, -1:], 1.0),
                     0.0)
    Sm = Sm * (1.0 + (f[:, None, :] - 1.0) * np.clip(u, 0.0, 1.0) ** 2)
    return SegmentParts(transmittance=T, inscatter=S1 + Sm, inscatter_single=S1)


#: Sun zenith angles at which J is computed: a fixed grid (rad), so that the frames
#: of a moving sun share most of them, and the half-width of the band around the
#: camera's sun that a stack holds (a 170 km ray turns the local sun by 1.5 deg).
J_SUN_STEP_RAD = np.radians(1.0)
J_SUN_HALF_RAD = np.radians(1.5)


class DensityStack:
    """The scattering density of orders >= 2 around one sun: J_g(sun, r, mu, phi) per
    phase group without its scattering coefficient, E_sun included, at the sun
    zenith angles of the ``J_SUN_STEP_RAD`` grid within ``J_SUN_HALF_RAD`` of the
    camera's (clamped beyond), the orders >= 2 grid's r nodes, ``J_MU`` zenith
    angles and ``J_PHI`` azimuths from the sun's vertical; trilinear in
    (r, mu, phi), geometric between sun angles (``mappings.blend_mu_s``: twilight
    falls exponentially with the sun), float32. ``sky_always``: ``sky`` at every
    sun (the reference model, whose own single scattering is exact).

    J_g = int P_g(w . w') L(y, w') dw' ([Bruneton08] eq. 9 summed over orders):
    L is the sky the model renders at y (all orders, the lit ground included;
    ``sky`` for a low sun, else the tables' 4-D lookups), so J holds every order
    >= 2. The quadrature is the precompute's (``multiple.DensityOperator``:
    sun-centred, split at the horizon, each phase integrating to 1) on
    ``sources`` = (polar, azimuth) nodes.
    """

    def __init__(self, atm: Atmosphere, tab: Tables, mu_s0: float,
                 sky: SkyFunction | None = None, sky_always: bool = False,
                 sources: tuple[int, int] = J_SOURCES) -> None:
        th0 = float(np.arccos(np.clip(mu_s0, -1.0, 1.0)))
        lo = int(np.floor(max(th0 - J_SUN_HALF_RAD, 0.0) / J_SUN_STEP_RAD))
        hi = int(np.ceil(min(th0 + J_SUN_HALF_RAD, np.pi) / J_SUN_STEP_RAD))
        nodes = list(range(lo, max(hi, lo + 1) + 1))
        self.ths = np.minimum(np.array(nodes) * J_SUN_STEP_RAD, np.pi)
        self.grid = tab.mgrid
        G, W = len(tab.phase_groups), tab.wavelengths_nm.size
        self.G = G
        memo = tab.__dict__.setdefault("_aerial_density", {})
        J = []
        for k, th in zip(nodes, self.ths, strict=True):
            key = (k, sky is None, sky_always, tuple(sources))
            if key not in memo:
                while len(memo) >= 12:
                    memo.pop(next(iter(memo)))
                memo[key] = np.asarray(_density_nodes(atm, tab, float(np.cos(th)), sky,
                                                      sky_always, sources), dtype=np.float32)
            J.append(memo[key])
        self.flat = np.ascontiguousarray(np.stack(J).reshape(-1, G * W))
        self.n_r = n_r = density_radii(tab).size
        self.strides = (n_r * J_MU * J_PHI, J_MU * J_PHI, J_PHI, 1)

    def at(self, r: np.ndarray, mu: np.ndarray, mu_s: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """J_g (..., G, W) at points of radii ``r``, zenith cosines ``mu`` and local
        sun zenith cosines ``mu_s`` (...) on rays of view-sun cosine ``nu`` (first axis)."""
        shape = r.shape
        nu_b = np.broadcast_to(nu.reshape(nu.shape + (1,) * (r.ndim - 1)), shape)
        st = np.sqrt(np.maximum(1.0 - mu * mu, 0.0))
        ss = np.sqrt(np.maximum(1.0 - mu_s * mu_s, 0.0))
        den = st * ss
        with np.errstate(divide="ignore", invalid="ignore"):
            cphi = np.where(den > 1e-9, (nu_b - mu * mu_s) / np.where(den > 1e-9, den, 1.0), 1.0)
        phi = np.arccos(np.clip(cphi, -1.0, 1.0))
        th = np.arccos(np.clip(mu_s, -1.0, 1.0))
        n_f = self.ths.size
        i_f, f_f = lerp_index(np.interp(th, self.ths, np.arange(n_f)), n_f)
        x_r = rho_of_r(r, self.grid.bottom) / self.grid.H
        i_r, f_r = lerp_index(unit_to_index(x_r, self.n_r), self.n_r)
        x_m = (np.pi - np.arccos(np.clip(mu, -1.0, 1.0))) / np.pi * (J_MU - 1)
        i_m, f_m = lerp_index(x_m, J_MU)
        i_p, f_p = lerp_index(phi / np.pi * (J_PHI - 1), J_PHI)
        sf, sr, sm, sp = self.strides
        base = (i_f * sf + i_r * sr + i_m * sm + i_p * sp).reshape(-1)
        at_sun = []
        for df in (0, 1):
            out = np.zeros((base.size, self.flat.shape[1]), dtype=np.float32)
            for dr, wr in ((0, 1 - f_r), (1, f_r)):
                for dm, wm in ((0, 1 - f_m), (1, f_m)):
                    w2 = wr * wm
                    for dp, wp in ((0, 1 - f_p), (1, f_p)):
                        off = df * sf + dr * sr + dm * sm + dp * sp
                        wt = (w2 * wp).reshape(-1, 1).astype(np.float32)
                        out += np.take(self.flat, base + off, axis=0) * wt
            at_sun.append(out)
        J = blend_mu_s(at_sun[0], at_sun[1], f_f.reshape(-1, 1).astype(np.float32))
        return np.asarray(J, dtype=np.float32).reshape(shape + (self.G, -1))


def density_radii(tab: Tables) -> np.ndarray:
    """Radii (m) of the scattering density's nodes: ``max(J_R, n_r)`` of the orders
    >= 2 grid's mapping, uniform in rho / H (dense near the ground, where haze is)."""
    g = tab.mgrid
    return r_of_unit(np.linspace(0.0, 1.0, max(J_R, g.n_r)), g.bottom, g.H)[0]


def _density_nodes(atm: Atmosphere, tab: Tables, mu_s: float, sky: SkyFunction | None,
                   sky_always: bool = False,
                   sources: tuple[int, int] = J_SOURCES) -> np.ndarray:
    """J_g (R, J_MU, J_PHI, G, W) for one sun zenith cosine (``DensityStack``)."""
    phases = list(tab.phase_groups)
    peak_g = max([float(getattr(p, "g", 0.0)) for p in phases] + [0.0])
    sin_s = float(np.sqrt(max(1.0 - mu_s * mu_s, 0.0)))
    theta = np.linspace(np.pi, 0.0, J_MU)
    phi = np.linspace(0.0, np.pi, J_PHI)
    mt = np.repeat(np.cos(theta), J_PHI)
    st = np.sqrt(np.maximum(1.0 - mt * mt, 0.0))
    nt = np.clip(mt * mu_s + st * sin_s * np.tile(np.cos(phi), J_MU), -1.0, 1.0)
    op = DensityOperator(mt, nt, mu_s, phases, int(sources[0]), int(sources[1]), peak_g)
    sm, sn = op.src_mu, op.src_nu
    sx = np.where(sin_s > 1e-9, (sn - sm * mu_s) / max(sin_s, 1e-9),
                  np.sqrt(np.maximum(1.0 - sm * sm, 0.0)))
    sx = np.clip(sx, -1.0, 1.0)
    sy = np.sqrt(np.maximum(1.0 - sm * sm - sx * sx, 0.0))
    src = np.stack([sx, sy, sm], axis=1)
    src /= np.linalg.norm(src, axis=1, keepdims=True)
    sun = np.array([sin_s, 0.0, mu_s])
    W = tab.wavelengths_nm.size
    radii = density_radii(tab)
    heights = radii - atm.bottom_radius_m
    # the model's own sky where its exact single scattering differs from the 4-D
    # lookups (a low sun, camera.blend_weight > 0; a forward-peaked aerosol, whose
    # aureole the lookups' few nu nodes smear: J 1-2.5 % off near the sun in haze),
    # else the lookups, all r at once
    cp = np.tile(np.cos(phi), J_MU)
    tgt = np.stack([st * cp, st * np.sqrt(np.maximum(1.0 - cp * cp, 0.0)), mt], axis=1)
    dirs = np.concatenate([src, tgt])
    if sky is not None and (sky_always or blend_weight(mu_s) > 0.0 or peak_g >= PEAKED_G):
        L_all = np.stack([sky(dirs, sun, float(h)) for h in heights])    # (R, S + T, W)
    else:
        L_all = _sky_lookup(atm, tab, heights, dirs, sun)
    L, L_t = L_all[:, :src.shape[0]], L_all[:, src.shape[0]:]
    out = np.zeros((radii.size, J_MU, J_PHI, len(phases), W))
    for k, Kk in enumerate(op.K):
        # singularity subtraction: int P (L - L(w)) dw' + L(w) int P dw', with the
        # exact int P = 1; the coarse sources then integrate a function that vanishes
        # at the phase's forward peak instead of the peak itself
        rs = np.asarray(op.raw_row_sums[k], np.float64)[:, None]
        Kr = np.asarray(Kk, np.float64) * rs
        Jk = np.matmul(Kr, L) + (1.0 - rs) * L_t
        out[:, :, :, k] = Jk.reshape(radii.size, J_MU, J_PHI, W)
    return out


def _sky_lookup(atm: Atmosphere, tab: Tables, heights: np.ndarray, dirs: np.ndarray,
                sun: np.ndarray) -> np.ndarray:
    """``render.render`` (E_sun included, the lit ground added) for the local
    directions ``dirs`` (S, 3) at every altitude of ``heights`` (R,) inside the
    atmosphere at once: (R, S, W)."""
    wl = tab.wavelengths_nm
    E_sun = atm.solar_irradiance(wl)
    bottom = atm.bottom_radius_m
    R, S = heights.size, dirs.shape[0]
    r = np.broadcast_to((bottom + heights)[:, None], (R, S)).ravel()
    mu = np.broadcast_to(np.clip(dirs[:, 2], -1.0, 1.0), (R, S)).ravel()
    nu = np.broadcast_to(np.clip(dirs @ sun, -1.0, 1.0), (R, S)).ravel()
    mu_s = np.full_like(r, float(sun[2]))
    L = tab.scattering(r, mu, mu_s, nu) * E_sun[None, :]
    hit = intersects_ground(r, mu, bottom)
    if np.any(hit):
        rh, muh, nuh = r[hit], mu[hit], nu[hit]
        d = distance_to_bottom(rh, muh, bottom)
        T = transmittance_to_ground(tab.depth, rh, muh, d)
        mus_g = np.clip((rh * mu_s[hit] + d * nuh) / bottom, -1, 1)
        Eg = (direct_irradiance(tab.depth, mus_g, atm.sun_angular_radius_rad) +
              tab.ground_irradiance(mus_g)) * E_sun[None, :]
        L[hit] += T * atm.ground_albedo(wl)[None, :] / np.pi * Eg
    return L.reshape(R, S, -1)


def density_stack(atm: Atmosphere, tab: Tables, mu_s0: float,
                  sky: SkyFunction | None = None, sky_always: bool = False,
                  sources: tuple[int, int] = J_SOURCES) -> DensityStack:
    """The tables' :class:`DensityStack` for this sun (the last one kept with them)."""
    memo = tab.__dict__.setdefault("_aerial_stack", {})
    key = (round(float(mu_s0), 12), sky is None, sky_always, tuple(sources))
    if key not in memo:
        memo.clear()
        memo[key] = DensityStack(atm, tab, float(mu_s0), sky, sky_always, sources)
    return memo[key]


#: Rays per block of the march (its temporaries stay in the processor caches).
AERIAL_CHUNK = 256


def aerial_blocks(atm: Atmosphere, tab: Tables, view_dirs: np.ndarray, distances_m: np.ndarray,
                  sun_dir: np.ndarray, altitude_m: float, sky: SkyFunction | None = None,
                  sky_always: bool = False,
                  sources: tuple[int, int] = J_SOURCES,
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`aerial_segments` over blocks of ``AERIAL_CHUNK`` rays on the thread
    pool (``parallel.for_each``): (transmittance, inscatter, inscatter_single),
    each (N, M, W). The density field is built first, once."""
    density_stack(atm, tab, float(np.clip(sun_dir[2], -1.0, 1.0)), sky, sky_always, sources)
    parts = for_each(lambda a: aerial_segments(atm, tab, view_dirs[a:a + AERIAL_CHUNK],
                                               distances_m, sun_dir, altitude_m, sky,
                                               sky_always, sources),
                     range(0, view_dirs.shape[0], AERIAL_CHUNK))
    T, S, S1 = (np.concatenate([getattr(p, k) for p in parts], axis=0)
                for k in ("transmittance", "inscatter", "inscatter_single"))
    return T, S, S1


def _camera_multiple(tab: Tables, r0: float, mu_s0: float) -> np.ndarray:
    """``render.multiple_slice`` at (r0, mu_s0) as (MU*A, W), the last one kept with
    the tables (every block of a frame's rays reads it)."""
    memo = tab.__dict__.setdefault("_aerial_mslice", {})
    key = (float(r0), float(mu_s0), id(tab.multiple))
    flat = memo.get(key)
    if flat is None:
        sl = multiple_slice(tab, r0, mu_s0)
        flat = np.ascontiguousarray(sl.reshape(-1, sl.shape[-1]))
        memo.clear()
        memo[key] = flat
    return flat


def table_ratio(tab: Tables, r0: float, mu: np.ndarray, mu_s0: float, nu: np.ndarray,
                ground: np.ndarray, start: np.ndarray, marched: np.ndarray) -> np.ndarray:
    """Per ray (N, W): the tables' orders >= 2 for the whole ray from its start
    (what the sky shows, [Bruneton08] eq. 11's lookup) over the same marched
    through J, clipped to [0.25, 4] (1 where either is 0, and on rays that end
    on the ground, whose end is hidden by the scene): the march gives the
    shape along the ray, the tables its total, so that a point at the top of
    the atmosphere gives the sky itself."""
    if tab.multiple is None:
        return np.ones_like(marched)
    if not np.any(start):
        # a camera inside the atmosphere: every ray starts at (r0, mu_s0), the same
        # numbers from the orders >= 2 sliced there once (as the sky renders them)
        S = lookup_mu_azimuth(tab.mgrid, _camera_multiple(tab, r0, mu_s0), r0, mu, mu_s0, nu)
    else:
        rs, mus_ = point_along(r0, mu, start)
        mus_s = np.clip((r0 * mu_s0 + start * nu) / rs, -1.0, 1.0)
        S = azimuth_lookup(tab.multiple, tab.mgrid, rs, mus_, mus_s, nu, ground=ground)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where((marched > 0) & (S > 0), S / np.where(marched > 0, marched, 1.0), 1.0)
    # a ray that ends on the ground is seen through the scene, not as sky: the march
    f[ground] = 1.0
    return np.clip(f, 0.25, 4.0)
