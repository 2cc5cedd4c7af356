"""Multiple scattering: the scattering density J_n and the order S_n it gives.

[Bruneton17] (2017, functions.glsl, "Multiple scattering"): ``ComputeScatteringDensity``
([Bruneton08], eq. 9, Algorithm 4.1 line 7) and
``ComputeMultipleScattering`` (2008 eq. 10, Algorithm 4.1 line 9).

* J_n at every (r, mu, mu_s, nu) node is a matrix product per sun angle:
  the previous order's radiance on a sun-centred direction quadrature
  (``DensityOperator``) times the phase function's weights, instead of
  2017's per-texel sampling of 16 x 32 directions.
* J_n is kept per phase group without its scattering coefficient
  sigma_g(r), which is applied at each ray sample's own altitude when J_n
  is integrated along a texel's ray (``gather_weights``).
* S_n integrates J_n along each texel's ray with nu exactly on its nodes
  (nu is constant along a ray), so only (r, mu, mu_s) are interpolated.

Radiance per unit solar irradiance (E_sun = 1), lengths in m.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ...geometry import distance_to_bottom, intersects_ground
from ...medium import phase as phase_mod
from ...medium.quadrature import gauss_legendre
from .mappings import blend_mu_s, lerp_index
from .parallel import for_each
from .transmittance import transmittance_to_ground

if TYPE_CHECKING:
    from ...medium.atmosphere import Atmosphere
    from ...medium.phase import PhaseFunction
    from .mappings import Grid
    from .transmittance import OpticalDepthTable


class DensityOperator:
    """J(target directions) = sum_g sigma_g(r) * K_g @ L(source directions).

    For one sun zenith cosine mu_s, source directions form a sun-centred
    product quadrature: cos(gamma) (angle to the sun) on Gauss-Legendre nodes
    graded towards the sun (``phase.gauss_legendre_peaked``) and azimuth
    around the sun on [0, pi] (the field is mirror-symmetric about the
    vertical plane through the sun). Targets are (mu, nu) nodes. Each row of
    K_g is normalised so that the discrete phase function integrates to
    exactly 1 (energy conserving). 2017 ``ComputeScatteringDensity``
    integrates the same quantity with 16 x 32 uniform samples per texel.
    """

    def __init__(self, mu_t: np.ndarray, nu_t: np.ndarray, mu_s: float,
                 phases: Sequence[PhaseFunction], n_theta: int, n_phi: int, peak_g: float) -> None:
        sin_s0 = np.sqrt(max(1 - mu_s * mu_s, 0.0))
        ct, wt = horizon_split_polar(peak_g, n_theta, sin_s0)
        st = np.sqrt(np.maximum(1 - ct * ct, 0))
        sin_s = np.sqrt(max(1 - mu_s * mu_s, 0.0))
        ph, wph = horizon_split_azimuths(ct, st, mu_s, sin_s, n_phi)        # (T, P) each
        sun = np.array([sin_s, 0.0, mu_s])
        e1 = np.array([mu_s, 0.0, -sin_s])
        e2 = np.array([0.0, 1.0, 0.0])
        dirs = (ct[:, None, None] * sun + (st[:, None] * np.cos(ph))[..., None] * e1 +
                (st[:, None] * np.sin(ph))[..., None] * e2).reshape(-1, 3)
        self.src_mu = np.clip(dirs[:, 2], -1, 1)
        self.src_nu = np.clip(dirs @ sun, -1, 1)
        self.src_w = (wt[:, None] * 2.0 * wph).reshape(-1)
        mu_t = np.asarray(mu_t, float)
        nu_t = np.asarray(nu_t, float)
        sin_t = np.sqrt(np.maximum(1 - mu_t ** 2, 0))
        den = sin_t * sin_s
        with np.errstate(divide="ignore", invalid="ignore"):
            cphi = np.where(den > 1e-12, (nu_t - mu_t * mu_s) / np.where(den > 1e-12, den, 1), 1.0)
        cphi = np.clip(cphi, -1, 1)
        tgt = np.stack([sin_t * cphi, sin_t * np.sqrt(1 - cphi ** 2), mu_t], axis=-1)
        c1 = np.clip(tgt @ dirs.T, -1, 1)
        c2 = np.clip(tgt @ (dirs * np.array([1.0, -1.0, 1.0])).T, -1, 1)
        half_w = 0.5 * self.src_w
        self.K = []
        self.raw_row_sums = []      # quadrature of the phase integral before normalising (ideal: 1)
        for ph_fn in phases:
            k = (ph_fn(c1) + ph_fn(c2)) * half_w[None, :]
            rs = k.sum(axis=1, keepdims=True)
            self.raw_row_sums.append(rs[:, 0].copy())
            k /= np.maximum(rs, 1e-300)
            self.K.append(k.astype(np.float32))     # J is float32: so is its product
        self.up_w = np.where(self.src_mu > 0, self.src_mu, 0.0) * self.src_w


def horizon_split_polar(g: float, n: int, sin_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Polar nodes cos(angle to the sun) on [-1, 1] and weights (sum 2), in pieces
    split at +-sin(sun zenith): the horizon's directions lie in that band (and on
    its middle for the sun overhead), so the steep sky-to-ground change sits on a
    piece boundary with nodes dense on both sides of it. The piece that holds
    the sun is graded towards it for a forward-peaked phase function (g >= 0.5)."""
    br = [-1.0]
    for b in (-sin_s, sin_s, 1.0):
        if b - br[-1] > 1e-6:
            br.append(b)
    br[-1] = 1.0
    lens = np.diff(br)
    k = len(lens)
    if n < 2 * k:
        return phase_mod.gauss_legendre_peaked(g, n)
    cnt = np.maximum(2, np.round(n * lens / 2.0).astype(int))
    cnt[int(np.argmax(cnt))] += n - int(cnt.sum())
    xs, ws = [], []
    for (a, b), m in zip(zip(br[:-1], br[1:], strict=True), cnt, strict=True):
        if b >= 1.0:                 # the sun's piece: graded for a peaked phase
            x, w = phase_mod.gauss_legendre_peaked(g, int(m), lower=a)
        else:
            x, w = gauss_legendre(int(m))
            x, w = a + (b - a) * 0.5 * (x + 1.0), w * (b - a) * 0.5
        xs.append(x)
        ws.append(w)
    return np.concatenate(xs), np.concatenate(ws)


def horizon_split_azimuths(ct: np.ndarray, st: np.ndarray, mu_s: float, sin_s: float,
                           n_phi: int) -> tuple[np.ndarray, np.ndarray]:
    """Azimuths (T, P) around the sun on [0, pi] and their weights (sum pi per ring).

    A ring at angle acos(ct) from the sun crosses the horizon at the azimuth
    where ct mu_s = st sin_s cos(phi). The radiance changes abruptly there (sky
    to ground, and the sky brightens towards the horizon), so each ring that
    crosses gets Gauss-Legendre nodes on each side of its crossing (dense on
    both sides of it); the others uniform midpoints.
    """
    T = ct.size
    ph = np.tile((np.arange(n_phi) + 0.5) * np.pi / n_phi, (T, 1))
    w = np.full((T, n_phi), np.pi / n_phi)
    if n_phi < 4:
        return ph, w
    den = st * sin_s
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(den > 1e-12, ct * mu_s / np.where(den > 1e-12, den, 1.0), 2.0)
    for i in np.flatnonzero(np.abs(c) < 1.0 - 1e-9):
        a = float(np.arccos(c[i]))
        n1 = int(np.clip(round(n_phi * a / np.pi), 2, n_phi - 2))
        x1, w1 = gauss_legendre(n1)
        x2, w2 = gauss_legendre(n_phi - n1)
        ph[i] = np.concatenate([0.5 * a * (x1 + 1), a + 0.5 * (np.pi - a) * (x2 + 1)])
        w[i] = np.concatenate([0.5 * a * w1, 0.5 * (np.pi - a) * w2])
    return ph, w


#: J's view-zenith axis (``mu_j_nodes``): "angle", zenith angle uniform on [0, pi];
#: "uniform", mu uniform on [-1, 1] (engine version 6).
MU_J_MAP = "angle"


def mu_j_nodes(n: int) -> np.ndarray:
    """The ``n`` view zenith cosines (-1 .. 1) on which J is stored.

    J is interpolated between them at fixed nu, and a node whose nu range
    (``mappings.nu_range``) does not hold a sample's nu holds J at the end
    of its range: the error grows with the angle between neighbouring
    nodes. Uniform in mu the first cell spans zenith angles 0-17 deg
    (48 nodes), where a forward-peaked aerosol makes J change by several
    per cent per degree of angle from the sun; uniform in angle it spans
    180 / (n - 1) deg everywhere (docs/bruneton_accuracy.md, "Direction").
    """
    if MU_J_MAP == "uniform":
        return np.linspace(-1.0, 1.0, n)
    mu = np.cos(np.linspace(np.pi, 0.0, n))
    mu[0], mu[-1] = -1.0, 1.0
    return mu


def density_operators(mu_j: np.ndarray, grid: Grid, phases: Sequence[PhaseFunction], n_theta: int,
                      n_phi: int, peak_g: float) -> list[DensityOperator]:
    """One ``DensityOperator`` per mu_s node of ``grid``, with targets on the
    (mu_j, nu node) product (nu clamped to the range possible for (mu_j, mu_s)).

    They depend on the grid's angles and the phase functions only, not on the
    amounts of the constituents: the last set is kept, so that another
    turbidity or albedo of the same atmosphere reuses it.
    """
    key = (tuple(np.round(mu_j, 12)), tuple(np.round(grid.mu_s_nodes(), 12)),
           tuple(np.round(grid.nu_nodes(), 12)), tuple(phases), n_theta, n_phi, float(peak_g),
           EXTEND_NU, MAX_EXTENSION, TWILIGHT_MU_S, TWILIGHT_PHI_FACTOR)
    if _LAST_OPERATORS and _LAST_OPERATORS[0] == key:
        return _LAST_OPERATORS[1]
    nu_n = grid.nu_nodes()
    mt = np.repeat(mu_j, grid.n_nu)
    ops = []
    for mu_s in grid.mu_s_nodes():
        sq = np.sqrt(np.maximum((1 - mt ** 2) * (1 - mu_s ** 2), 0))
        nt = np.clip(np.tile(nu_n, len(mu_j)), mt * mu_s - sq, mt * mu_s + sq)
        n_phi_k = n_phi * TWILIGHT_PHI_FACTOR if mu_s < TWILIGHT_MU_S else n_phi
        op = DensityOperator(mt, nt, mu_s, phases, n_theta, n_phi_k, peak_g)
        if EXTEND_NU:             # J is linear in the rows of K: extend the rows
            j2, a = nu_extension(nt.reshape(len(mu_j), -1), nu_n)
            rows = (np.arange(len(mu_j))[:, None] * grid.n_nu + j2).ravel()
            a32 = a.reshape(-1, 1).astype(np.float32)
            op.K = [k + a32 * (k[rows] - k) for k in op.K]
        ops.append(op)
    _LAST_OPERATORS[:] = [key, ops]
    return ops


#: Sun zenith cosines below which (sun elevation < 2 deg) the density quadrature
#: has ``TWILIGHT_PHI_FACTOR`` times the azimuths: with the sun down, a point's
#: light comes from a glow a few degrees above its horizon towards the sun, whose
#: brightness changes fast along each ring about the sun, and 12 azimuths over
#: [0, pi] made order 2 4.6 % too bright at 550 nm with the sun 8 deg down (24: 2.1 %;
#: docs/reference.md, "Twilight judged again").
TWILIGHT_MU_S = float(np.sin(np.radians(2.0)))
TWILIGHT_PHI_FACTOR = 2

#: [key, operators] of the last ``density_operators`` call.
_LAST_OPERATORS: list = []


class FieldSampler:
    """The radiance of a scattering table at every r node, mu_s node ``k`` and the
    source directions of that node's density operator: the (mu, nu) cells and
    weights are the same for every order, so they are found once.

    Tables are (G, R, MU, MUS, NU, W) single scattering (the phase functions
    applied here) or (R, MU, MUS, NU, W) orders >= 2; ``__call__`` returns
    (R, S, W). Bilinear in (mu, nu) on the r node, never across the horizon.
    """

    def __init__(self, grid: Grid, r_nodes: np.ndarray, k: int, src_mu: np.ndarray,
                 src_nu: np.ndarray, phases: Sequence[PhaseFunction]) -> None:
        R_, S_ = len(r_nodes), src_mu.size
        r = r_nodes[:, None] * np.ones_like(src_mu)[None, :]
        mu = np.broadcast_to(src_mu[None, :], r.shape)
        _, i_m, f_m = grid.mu_cell(r, mu)
        mu_s = grid.mu_s_nodes()[k]
        sq = np.sqrt(np.maximum((1 - mu ** 2) * (1 - mu_s ** 2), 0))
        nu = np.clip(np.broadcast_to(src_nu[None, :], r.shape), mu * mu_s - sq, mu * mu_s + sq)
        i_n, f_n = lerp_index(grid.nu_index(nu), grid.n_nu)
        NU = grid.n_nu
        base = (np.arange(R_)[:, None] * grid.n_mu + i_m) * NU + i_n      # into table[:, :, k]
        self.idx = np.stack([base, base + 1, base + NU, base + NU + 1]).reshape(4, -1)
        self.w = np.stack([(1 - f_m) * (1 - f_n), (1 - f_m) * f_n, f_m * (1 - f_n),
                           f_m * f_n]).reshape(4, -1, 1)
        self.k, self.shape = k, (R_, S_)
        self.phase_values = [ph(src_nu)[None, :, None] for ph in phases]

    def _interp(self, t: np.ndarray) -> np.ndarray:
        flat = t[:, :, self.k].reshape(-1, t.shape[-1])
        out = np.take(flat, self.idx[0], axis=0) * self.w[0]
        for c in range(1, 4):
            out += np.take(flat, self.idx[c], axis=0) * self.w[c]
        return out.reshape(self.shape + (t.shape[-1],))

    def __call__(self, table: np.ndarray) -> np.ndarray:
        if table.ndim == 6:
            out: Any = 0.0                                # an array after the first group
            for g, pv in enumerate(self.phase_values):
                out = out + pv * self._interp(table[g])
            return out
        return self._interp(table)


class GroundSampler:
    """Light reflected by the Lambertian ground towards the source directions that
    hit it, for an r node set and one density operator: radiance (R, S, W) =
    T(x, ground) * albedo / pi * E(ground point), with E the ground irradiance
    of the previous order (``E_ground(mu_s_ground)``). The geometry and the
    transmittance are the same for every order, so they are found once."""

    def __init__(self, depth: OpticalDepthTable, albedo: np.ndarray, r_nodes: np.ndarray,
                 src_mu: np.ndarray, src_nu: np.ndarray, mu_s: float, grid: Grid) -> None:
        r = r_nodes[:, None] * np.ones_like(src_mu)[None, :]
        mu = np.broadcast_to(src_mu[None, :], r.shape)
        hit = intersects_ground(r, mu, grid.bottom)
        d = np.where(hit, distance_to_bottom(r, mu, grid.bottom), 0.0)
        d = np.where(np.isfinite(d), d, 0.0)
        T = transmittance_to_ground(depth, r, mu, d)
        self.factor = np.where(hit[..., None], T * albedo[None, None, :] / np.pi, 0.0)
        self.mus_g = np.clip((r * mu_s + d * src_nu[None, :]) / grid.bottom, -1, 1)

    def __call__(self, E_ground: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        return self.factor * E_ground(self.mus_g)


def gather_weights(atm: Atmosphere, sca: np.ndarray, group_idx: Sequence[Sequence[int]],
                   geo: tuple[np.ndarray, ...]) -> np.ndarray:
    """Weights (R, MU, S, G * W), float32, of J along each texel's ray: T(x, y_k) w_k
    times each phase group's scattering coefficient sigma_g(y_k) at the sample's own
    altitude. Applying sigma_g here rather than inside J keeps the 1.2 km aerosol
    layer sharp: interpolating J itself in r smeared it over the r cells
    (docs/bruneton_accuracy.md)."""
    s, ws, ri, mui, hit, tau_v = geo
    tview = np.exp(-tau_v) * ws[..., None]                                # (R, MU, S, W)
    rho_s = atm.densities(ri - atm.bottom_radius_m)                       # (C, R, MU, S)
    return np.concatenate([tview * np.einsum("crms,cw->rmsw", rho_s[idx], sca[idx])
                           for idx in group_idx], axis=-1).astype(np.float32)


#: Extend tables past the nu range of each (mu, mu_s) linearly (``nu_extension``) rather
#: than holding the range's end value (off: it overshoots where the next node is far).
EXTEND_NU = False
#: Largest extension, in units of the nu step it is extrapolated from.
MAX_EXTENSION = 4.0


def nu_extension(c: np.ndarray, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear extension of a table past the nu range of its (mu, mu_s) row.

    ``c`` (..., NU): the nu nodes ``nodes`` clamped to each row's range
    (nondecreasing along the last axis). Returns (j2, a), each c.shape: the
    value at node j becomes v[j] + a (v[j2] - v[j]), v the values at the
    clamped nu; a = 0 inside the range. Outside it, v[j] is the value at the
    range's end and v[j2] the one at the nearest other distinct nu (the next
    node inside, or the other end), so a extrapolates with their slope.

    Why: lookups interpolate at fixed nu between mu nodes, and a node whose
    range does not reach the lookup's nu held its end value, a first-order
    error in the angle from the sun; on the sun's vertical plane every
    lookup meets one. Over a forward-peaked aerosol the sky changes by
    several per cent per degree of that angle (docs/bruneton_accuracy.md,
    "Direction"). A smooth field on the sphere is linear in nu near the ends
    of the range, so the extension is right to first order.
    """
    NU = c.shape[-1]
    j = np.broadcast_to(np.arange(NU), c.shape)
    tol = 1e-12
    low_end = (np.abs(c - c[..., :1]) <= tol).sum(axis=-1, keepdims=True) - 1
    high_start = NU - (np.abs(c - c[..., -1:]) <= tol).sum(axis=-1, keepdims=True)
    width = c[..., -1:] - c[..., :1]
    lo_next = np.where(low_end + 1 < high_start, low_end + 1, high_start)
    hi_next = np.where(high_start - 1 > low_end, high_start - 1, low_end)
    low, high = j < low_end, j > high_start
    j2 = np.where(low, lo_next, np.where(high, hi_next, j))
    c2 = np.take_along_axis(c, j2, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where((low | high) & (width > tol), (nodes - c) / (c2 - c), 0.0)
    a = np.clip(np.nan_to_num(a, nan=0.0, posinf=0.0, neginf=0.0), -MAX_EXTENSION, 0.0)
    return np.broadcast_to(j2, c.shape).copy(), a


#: Gather each run of nu nodes clamped to one value once (see ``GatherPlan.slice``).
CLAMPED_COPY = True


def _clamped_representatives(c: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """For nu nodes clamped to a (mu, mu_s) range, ``c`` (MUS, NU) nondecreasing per
    row: the node each one copies, its run's node nearest the range (the low
    run's last, the high run's first; the nearest to the value where one run is
    the whole row)."""
    NU = c.shape[-1]
    j = np.broadcast_to(np.arange(NU), c.shape)
    low_end = (np.abs(c - c[:, :1]) <= 1e-12).sum(axis=-1, keepdims=True) - 1
    high_start = NU - (np.abs(c - c[:, -1:]) <= 1e-12).sum(axis=-1, keepdims=True)
    rep = np.where(j <= low_end, low_end, np.where(j >= high_start, high_start, j))
    whole = (low_end[:, 0] == NU - 1)
    if np.any(whole):
        rep[whole] = np.argmin(np.abs(nodes[None, :] - c[whole]), axis=-1)[:, None]
    return rep


class GatherPlan:
    """Interpolation weights of ``gather``, shared by every order.

    Per r slice, texel mu row and ray sample: the four rows of J (flattened
    over (r, mu_j)) around the sample and their bilinear (r, mu_j) weights;
    and per sample, mu_s node and nu node the flat index of the lower
    mu_s neighbour in the row's (S, MUS, NU) slab with its weight. Kept only
    while small (``max_bytes``); recomputed per order otherwise.
    """

    def __init__(self, mu_j: np.ndarray, grid_m: Grid, r_nodes: np.ndarray,
                 geo: tuple[np.ndarray, ...], n_mus: int, n_nu: int,
                 max_bytes: int = 320 << 20) -> None:
        self.mu_j, self.grid_m, self.r_nodes, self.geo = mu_j, grid_m, r_nodes, geo
        self.n_mus, self.n_nu = n_mus, n_nu
        s = geo[0]
        R_, MU_, S_ = s.shape
        per_slice = MU_ * S_ * n_mus * n_nu * 8                  # int32 + float32
        self.keep = per_slice * R_ <= max_bytes
        self._cache: dict[int, tuple] = {}

    def slice(self, a: int) -> tuple:
        if a in self._cache:
            return self._cache[a]
        s, ws, ri, mui, hit, _ = self.geo
        grid_m, r_nodes, MUS_, NU_ = self.grid_m, self.r_nodes, self.n_mus, self.n_nu
        MUJ = len(self.mu_j)
        _, MU_, S_ = s.shape
        i_r, f_r = lerp_index(grid_m.r_index(ri[a]), grid_m.n_r)            # (MU, S)
        i_m, f_m = lerp_index(np.interp(mui[a], self.mu_j, np.arange(MUJ)), MUJ)
        rows = np.stack([(i_r + dr) * MUJ + (i_m + dm) for dr in (0, 1) for dm in (0, 1)])
        wts = np.stack([wr * wm for wr in (1 - f_r, f_r) for wm in (1 - f_m, f_m)])
        # per texel mu row and sample: its four rows of J and their weights (MU, S, 4)
        blocks = (np.ascontiguousarray(rows.transpose(1, 2, 0), dtype=np.intp),
                  np.ascontiguousarray(wts.transpose(1, 2, 0), dtype=np.float32))
        mus_n = grid_m.mu_s_nodes()
        nu_n = grid_m.nu_nodes()
        mu_t = grid_m.mu_nodes(r_nodes[a:a + 1])[0]                          # (MU,)
        sq = np.sqrt(np.maximum((1 - mu_t[:, None] ** 2) * (1 - mus_n[None, :] ** 2), 0))
        nu = np.clip(nu_n[None, None, :], (mu_t[:, None] * mus_n[None, :] - sq)[..., None],
                     (mu_t[:, None] * mus_n[None, :] + sq)[..., None])     # (MU, MUS, NU)
        mus_i = np.clip((r_nodes[a] * mus_n[None, None, :, None] +
                         s[a][:, :, None, None] * nu[:, None, :, :]) / ri[a][:, :, None, None],
                        -1, 1)                                             # (MU, S, MUS, NU)
        i_s, f_s = lerp_index(grid_m.mu_s_index(mus_i), MUS_)
        # index into one mu row's (S, MUS, NU) slab
        local = (np.arange(S_)[None, :, None, None] * MUS_ + i_s) * NU_ + np.arange(NU_)
        # Texels whose nu lies outside what (mu, mu_s) allows hold the clamped value's
        # sky: the same as the nearest node inside, gathered once (CLAMPED_COPY).
        rows_u = []
        ext = []
        for m in range(MU_):
            j2, ea = nu_extension(nu[m], nu_n)                          # (MUS, NU)
            ext.append(((np.arange(MUS_)[:, None] * NU_ + j2).ravel().astype(np.int32),
                        ea.reshape(-1, 1).astype(np.float32)) if EXTEND_NU and np.any(ea)
                       else None)
            if not CLAMPED_COPY:
                rows_u.append((local[m].reshape(S_, -1), f_s[m].reshape(S_, -1, 1), None))
                continue
            c = nu[m]                                                   # (MUS, NU)
            rep = _clamped_representatives(c, nu_n)
            keyed = (np.arange(MUS_)[:, None] * NU_ + rep).ravel()
            uniq, inverse = np.unique(keyed, return_inverse=True)
            lu = local[m].reshape(S_, MUS_ * NU_)[:, uniq]
            # the representative reads J at its own node: keep local's nu column as is
            fu = f_s[m].reshape(S_, MUS_ * NU_)[:, uniq]
            rows_u.append((lu.astype(np.int32), fu[..., None].astype(np.float32),
                           inverse.astype(np.int32)))
        out = (blocks, rows_u, ext)
        if self.keep:
            self._cache[a] = out
        return out


def gather(J: np.ndarray, plan: GatherPlan, tview: np.ndarray, dt: npt.DTypeLike,
           groups: int = 1, slices: Sequence[int] | None = None) -> np.ndarray:
    """S_n(r, mu, mu_s, nu) = sum_k T(x, y_k) J(y_k, ...) w_k (2017 ``ComputeMultipleScattering``).

    J is stored on (r node, mu_j node (``mu_j_nodes``), mu_s node, nu node) and,
    with ``groups`` > 1, per phase group along its last axis (G * W) without
    the group's scattering coefficient, which ``tview`` (..., G * W) carries at
    each sample's own altitude (``gather_weights``); the groups are summed here.
    nu is constant along a ray, so only (r, mu, mu_s) are interpolated. The
    work goes one texel mu row at a time, so that J at the row's samples
    (S x MUS x NU x G * W, about 1 MB) stays in the processor's cache while it
    is interpolated in mu_s and summed. ``slices``: gather only these r nodes
    (the others are NaN).
    """
    s = plan.geo[0]
    R_, MU_, S_ = s.shape
    MUS_, NU_, W = J.shape[2], J.shape[3], J.shape[4]
    Jrows = J.reshape(-1, MUS_ * NU_ * W)
    out = np.zeros((R_, MU_, MUS_, NU_, W // groups), dtype=dt)
    if slices is not None:
        out[[a for a in range(R_) if a not in set(slices)]] = np.nan

    def one(a):
        (rows, wts), rows_u, ext = plan.slice(a)
        tv = tview[a]
        for m in range(MU_):
            local, f_s, inverse = rows_u[m]
            # J at the row's samples: four rows of J each, weighted (a gather, not a
            # matrix product: the interpolation matrix has four entries per sample, and
            # a small BLAS product is slower, much slower with BLAS threads in this pool)
            corners = np.take(Jrows, rows[m].reshape(-1), axis=0).reshape(S_, 4, -1)
            slab = np.einsum("skc,sk->sc", corners, wts[m]).reshape(-1, W)   # (S*MUS*NU, W)
            U = local.shape[1]
            lo = np.take(slab, local.reshape(-1), axis=0)
            hi = np.take(slab, local.reshape(-1) + NU_, axis=0)
            lo = blend_mu_s(lo, hi, f_s.reshape(-1, 1))
            lo = lo.reshape(S_, U, W)
            lo *= tv[m][:, None, :]
            row = lo.sum(axis=0)
            if inverse is not None:
                row = row[inverse]
            if ext[m] is not None:                  # past the nu range: extended linearly
                j2, ea = ext[m]
                row = np.maximum(row + ea * (row[j2] - row), 0.0)
            out[a, m] = (row.reshape(MUS_, NU_, groups, W // groups).sum(axis=2) if groups > 1
                         else row.reshape(MUS_, NU_, W))

    for_each(one, range(R_) if slices is None else sorted(set(slices)))
    return out
