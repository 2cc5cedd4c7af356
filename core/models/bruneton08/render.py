"""Rendering: the sky radiance along view rays from the precomputed tables.

E. Bruneton, "Precomputed Atmospheric Scattering: a New Implementation"
(2017, functions.glsl, "Rendering"): ``GetSkyRadiance`` (E. Bruneton, F.
Neyret, "Precomputed Atmospheric Scattering", Comput. Graph. Forum
27(4):1079-1086, 2008, eq. 11): the radiance along a view ray is one table
lookup, E_sun x S(r, mu, mu_s, nu); a view ray that hits the ground adds the
Lambertian ground, T x albedo / pi x (E_direct + E_indirect) (2017
``GetSunAndSkyIrradiance``). Cameras above the atmosphere are moved to where
the view ray enters it (``geometry.enter_atmosphere``).

``render`` evaluates the 4-D lookups directly; ``render_sliced``, for a
camera inside the atmosphere, slices the tables at the camera's (r, mu_s)
first and, for the rows of an equirect texture, does the per-pixel work
per row (``_RowContext``). Radiance in W m^-2 sr^-1 nm^-1.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...geometry import distance_to_bottom, enter_atmosphere, intersects_ground
from .irradiance import direct_irradiance, sun_and_sky_irradiance_table
from .mappings import lerp_index, nu_range
from .tables import Tables, interp_mu_s
from .transmittance import transmittance_to_ground

if TYPE_CHECKING:
    from ...atmosphere import Atmosphere


def render(atm: Atmosphere, tab: Tables, view_dirs: np.ndarray, sun_dir: np.ndarray,
           altitude_m: float, ground: bool = True, chunk: int = 1 << 16) -> np.ndarray:
    """Radiance (N, W) from precomputed tables; see the module docstring."""
    wl = tab.wavelengths_nm
    E_sun = atm.solar_irradiance(wl)
    bottom, top = atm.bottom_radius_m, atm.top_radius_m
    r0 = bottom + float(altitude_m)
    s = np.asarray(sun_dir, float)
    N = view_dirs.shape[0]
    out = np.zeros((N, wl.size))
    for a in range(0, N, chunk):
        v = view_dirs[a:a + chunk]
        nu = np.clip(v @ s, -1, 1)
        r, mu, mu_s, valid = enter_atmosphere(r0, np.clip(v[:, 2], -1, 1), s[2], nu, top)
        L = tab.scattering(r, mu, mu_s, nu) * E_sun[None, :]
        if ground:
            hit = intersects_ground(r, mu, bottom) & valid
            if np.any(hit):
                rh, muh, mush, nuh = r[hit], mu[hit], mu_s[hit], nu[hit]
                d = distance_to_bottom(rh, muh, bottom)
                T = transmittance_to_ground(tab.depth, rh, muh, d)
                mus_g = np.clip((rh * mush + d * nuh) / bottom, -1, 1)
                direct = direct_irradiance(tab.depth, mus_g, atm.sun_angular_radius_rad)
                Eg = (direct + tab.ground_irradiance(mus_g)) * E_sun[None, :]
                albedo = atm.ground_albedo(wl)
                L[hit] += T * albedo[None, :] / np.pi * Eg
        L[~valid] = 0.0
        out[a:a + chunk] = L
    return out


def _slice_weights(table_axis_index, n):
    """[(node, weight), ...] of a linear interpolation at one continuous index."""
    idx, frac = lerp_index(np.asarray(float(table_axis_index)), n)
    i, f = int(idx), float(frac)
    return [(i, 1.0 - f), (i + 1, f)] if n > 1 else [(0, 1.0)]


def _sliced_table(table, r_w, s_w):
    """Table (R, MU, MUS, NU, C) at one (r, mu_s): (MU, NU, C), float64."""
    out = 0.0
    for ir, wr in r_w:
        for js, ws in s_w:
            if wr * ws != 0.0:
                out = out + (wr * ws) * np.asarray(table[ir, :, js], dtype=np.float64)
    return out if not np.isscalar(out) else np.zeros(table.shape[1:2] + table.shape[3:])


def _mu_nu_corners(grid, r0, mu, mu_s, nu):
    """Flat (mu, nu) corner indices (4, N) and weights (4, N) on one r slice.

    The same index arithmetic as ``tables.corners`` (no interpolation across
    the horizon; nu clamped to the values possible for (mu, mu_s)).
    """
    _, i_m, f_m = grid.mu_cell(np.full_like(mu, r0), mu)
    i_n, f_n = lerp_index(grid.nu_index(np.clip(nu, *nu_range(mu, mu_s))), grid.n_nu)
    NU = grid.n_nu
    base = i_m * NU + i_n
    idx = np.stack([base, base + 1, base + NU, base + NU + 1])
    w = np.stack([(1 - f_m) * (1 - f_n), (1 - f_m) * f_n, f_m * (1 - f_n), f_m * f_n])
    return idx, w


def _bilinear(flat, idx, w, dtype):
    """sum_c w_c * flat[idx_c]: (N, C)."""
    out = np.take(flat, idx[0], axis=0) * w[0][:, None].astype(dtype)
    for c in range(1, 4):
        out += np.take(flat, idx[c], axis=0) * w[c][:, None].astype(dtype)
    return out


def _lookup_mu_nu(grid, flat, r0, mu, mu_s, nu, dt):
    """Bilinear (mu, nu) lookup of a sliced table ``flat`` (MU*NU, C): (N, C)."""
    idx, w = _mu_nu_corners(grid, r0, mu, mu_s, nu)
    return _bilinear(flat, idx, w, dt)


def _ground_factor(depth, r0, mu, bottom, albedo):
    """For view zenith cosines ``mu`` (U,) that hit the ground from radius r0:
    distance to the ground (U,) and T(camera -> ground) albedo / pi (U, W)."""
    rr = np.full_like(mu, r0)
    d = distance_to_bottom(rr, mu, bottom)
    return d, transmittance_to_ground(depth, rr, mu, d) * (albedo / np.pi)[None, :]


def _equal_runs(mu, min_len=8):
    """Length of the runs of equal mu when ``mu`` is a sequence of equal-length
    runs of constant mu (the rows of an equirect texture), else 0."""
    n = mu.size
    if n < min_len:
        return 0
    starts = np.flatnonzero(mu[1:] != mu[:-1]) + 1
    k = starts.size + 1
    length = n // k
    if length < min_len or length * k != n:
        return 0
    if not np.array_equal(starts, np.arange(1, k) * length):
        return 0
    return int(length)


class _RowContext:
    """Per-pixel work of ``render_sliced`` for whole texture rows.

    A row has one mu: the tables' mu interpolation, the nu range allowed for
    (mu, mu_s), the ground distance and transmittance are per row; per pixel
    only nu is interpolated, once for single and multiple scattering together
    when their nu nodes coincide. The ground irradiance table, linear in the
    wavelengths, is projected per row (times the row's transmittance and
    albedo) over the mu_s range the row visits. The same numbers as the
    general path, in a different order.
    """

    def __init__(self, g, mg, single_flat, multi_flat, phases, K, r0, mu_s, dt, depth, bottom,
                 albedo, E_tab, P):
        self.g, self.mg = g, mg
        self.single_flat, self.multi_flat = single_flat, multi_flat
        self.phases, self.K, self.r0, self.mu_s, self.dt = phases, K, r0, mu_s, dt
        self.depth, self.bottom, self.albedo, self.E_tab = depth, bottom, albedo, E_tab
        self.P = P
        self.shared_nu = (multi_flat is not None and mg.n_nu == g.n_nu and mg.nu_map == g.nu_map)

    def _row_tables(self, grid, flat, mu_u):
        """(R, NU, C) tables at each row's mu and their differences along nu."""
        NU = grid.n_nu
        _, i_m, f_m = grid.mu_cell(np.full_like(mu_u, self.r0), mu_u)
        T = flat.reshape(-1, NU, flat.shape[1])
        f = f_m.astype(self.dt)[:, None, None]
        rt = T[i_m] * (1 - f) + T[i_m + 1] * f
        d = np.zeros_like(rt)
        d[:, :-1] = rt[:, 1:] - rt[:, :-1]
        return rt, d

    def _nu_cells(self, grid, nu, mu_u):
        """Flat lower-node index (R, n) into (R * NU) rows and the fraction."""
        NU = grid.n_nu
        lo, hi = nu_range(mu_u, self.mu_s)
        x = grid.nu_index(np.clip(nu, lo[:, None], hi[:, None]))
        i0 = np.minimum(x.astype(np.int32), NU - 2)
        f = (x - i0).astype(self.dt)
        i0 += (np.arange(mu_u.size, dtype=np.int32) * NU)[:, None]
        return i0, f

    @staticmethod
    def _lerp(rt, d, idx, f):
        C = rt.shape[-1]
        v = np.take(rt.reshape(-1, C), idx, axis=0)
        v += f[..., None] * np.take(d.reshape(-1, C), idx, axis=0)
        return v

    def render(self, mu_u, nu, ground):
        """Radiance (R, n, K) for rows of view zenith cosines ``mu_u`` (R,) and nu (R, n)."""
        K, dt = self.K, self.dt
        G = len(self.phases)
        parts = []
        if G:
            parts.append(self._row_tables(self.g, self.single_flat, mu_u))
        if self.multi_flat is not None:
            mt = self._row_tables(self.mg, self.multi_flat, mu_u)
            if self.shared_nu and G:
                parts[0] = tuple(np.concatenate([a, b], axis=-1)
                                 for a, b in zip(parts[0], mt, strict=True))
            else:
                parts.append(mt)
        L = np.zeros(nu.shape + (K,), dtype=dt)
        vals = []
        for k, (rt, d) in enumerate(parts):
            grid = self.g if (k == 0 and G) else self.mg
            idx, f = self._nu_cells(grid, nu, mu_u)
            vals.append(self._lerp(rt, d, idx, f))
        if G:                                    # G = len(self.phases)
            A = vals[0]
            for k, ph in enumerate(self.phases):
                L += np.asarray(ph(nu), dtype=dt)[..., None] * A[..., k * K:(k + 1) * K]
        if self.multi_flat is not None:
            L += vals[0][..., G * K:] if (self.shared_nu and G) else vals[-1]
        if ground:
            self._ground(L, mu_u, nu)
        return L.reshape(-1, K)

    def _ground(self, L, mu_u, nu):
        r0, bottom = self.r0, self.bottom
        hit = intersects_ground(np.full_like(mu_u, r0), mu_u, bottom)
        rows = np.flatnonzero(hit)
        if rows.size == 0:
            return
        d_u, fac = _ground_factor(self.depth, r0, mu_u[rows], bottom, self.albedo)   # (Rg, W)
        E = self.E_tab
        n_e = E.shape[0]
        mus_g = np.clip((r0 * self.mu_s + d_u[:, None] * nu[rows]) / bottom, -1, 1)
        x = (mus_g + 1.0) * (0.5 * (n_e - 1))
        i0 = np.minimum(x.astype(np.int32), n_e - 2)
        f = (x - i0).astype(np.float32)
        lo, hi = i0.min(axis=1), i0.max(axis=1) + 2
        tabs, off = [], np.zeros(rows.size, dtype=np.int32)
        pos = 0
        for q in range(rows.size):
            M = (fac[q][:, None] * self.P).astype(np.float32)                   # (W, K)
            tabs.append(E[lo[q]:hi[q]] @ M)
            off[q] = pos - lo[q]
            pos += hi[q] - lo[q]
        Tg = np.concatenate(tabs, axis=0)
        Dg = np.zeros_like(Tg)
        Dg[:-1] = Tg[1:] - Tg[:-1]
        idx = i0 + off[:, None]
        Eg = np.take(Tg, idx, axis=0)
        Eg += f[..., None] * np.take(Dg, idx, axis=0)
        L[rows] += Eg.astype(self.dt)


def render_sliced(atm: Atmosphere, tab: Tables, view_dirs: np.ndarray, sun_dir: np.ndarray,
                  altitude_m: float, ground: bool = True, projection: np.ndarray | None = None,
                  chunk: int = 1 << 18, single_camera: np.ndarray | None = None) -> np.ndarray:
    """``render`` for a camera inside the atmosphere, from tables sliced at its (r, mu_s).

    With the camera radius r and the sun's mu_s fixed, every 4-D lookup of
    ``Tables.scattering`` (quadrilinear in r, mu, mu_s, nu) is a bilinear
    lookup in (mu, nu) of the table pre-interpolated in (r, mu_s) with the
    same weights: the same numbers as ``render`` at a fraction of the cost.
    ``projection`` (W, K), e.g. spectral -> RGB, is applied to the sliced
    tables and the ground term before the per-pixel work, which then runs on
    K channels in float32; returns (N, K) (or (N, W) spectral radiance,
    float64, without a projection). ``single_camera`` (G, 1, MU, 1, NU, W):
    single scattering at exactly this camera radius and sun, used instead of
    ``tab.single`` (see ``model.Bruneton08.camera_single``).
    """
    wl = tab.wavelengths_nm
    E_sun = np.asarray(atm.solar_irradiance(wl), dtype=np.float64)
    bottom = atm.bottom_radius_m
    r0 = bottom + float(altitude_m)
    s = np.asarray(sun_dir, float)
    mu_s = float(np.clip(s[2], -1.0, 1.0))
    P = np.diag(E_sun) if projection is None else E_sun[:, None] * np.asarray(projection, float)
    K = P.shape[1]
    dt = np.float64 if projection is None else np.float32
    g, mg = tab.grid, tab.mgrid
    # single scattering: slice each phase group at (r0, mu_s), then project
    single_tab = tab.single
    if single_camera is not None:
        single_tab = single_camera
        r_w = [(0, 1.0)]
    elif tab.r_values is None:
        r_w = _slice_weights(g.r_index(np.asarray(r0)), g.n_r)
    else:
        rv = tab.r_values
        if r0 < rv[0] - 1.0 or r0 > rv[-1] + 1.0:
            raise ValueError(f"these tables hold altitudes {rv[0] - bottom:g}-"
                             f"{rv[-1] - bottom:g} m only; got {altitude_m:g} m")
        r_w = _slice_weights(np.interp(r0, rv, np.arange(len(rv))) if len(rv) > 1 else 0.0,
                             len(rv))
    s_w = [(0, 1.0)] if single_camera is not None else \
        _slice_weights(g.mu_s_index(np.asarray(mu_s)), g.n_mu_s)
    G = len(tab.phase_groups)
    single = np.concatenate([_sliced_table(single_tab[k], r_w, s_w) @ P for k in range(G)],
                            axis=-1) if G else np.zeros((g.n_mu, g.n_nu, 0))
    single_flat = np.ascontiguousarray(single.reshape(-1, G * K), dtype=dt)
    multi_flat = None
    if tab.multiple is not None:
        mr_w = _slice_weights(mg.r_index(np.asarray(r0)), mg.n_r)
        ms_w = _slice_weights(mg.mu_s_index(np.asarray(mu_s)), mg.n_mu_s)
        if len(ms_w) == 2:      # as Tables.multiple_scattering
            k, n_s = ms_w[0][0], mg.n_mu_s
            sl = interp_mu_s([_sliced_table(tab.multiple, mr_w, [(min(max(k + d, 0), n_s - 1),
                                                                  1.0)])
                              for d in (-1, 0, 1, 2)], ms_w[1][1], 1 <= k <= n_s - 3)
        else:
            sl = _sliced_table(tab.multiple, mr_w, ms_w)
        multi_flat = np.ascontiguousarray((sl @ P).reshape(-1, K), dtype=dt)
    # ground: Lambertian, T(camera -> ground) albedo / pi (E_direct + E_indirect)(ground mu_s)
    albedo = np.asarray(atm.ground_albedo(wl), dtype=np.float64)
    a_sun = atm.sun_angular_radius_rad
    N = view_dirs.shape[0]
    out = np.empty((N, K), dtype=dt)
    E_tab = None
    run = _equal_runs(view_dirs[:, 2])
    if run:
        # rows of an equirect texture: per-row tables, per-pixel work only in nu
        E_tab = sun_and_sky_irradiance_table(tab, a_sun) if ground else None
        ctx = _RowContext(g, mg, single_flat, multi_flat, tab.phase_groups, K, r0, mu_s, dt,
                          depth=tab.depth, bottom=bottom, albedo=albedo, E_tab=E_tab, P=P)
        step = max(1, chunk // run) * run
        for a in range(0, N, step):
            v = view_dirs[a:a + step]
            out[a:a + step] = ctx.render(np.clip(v[::run, 2], -1.0, 1.0),
                                         np.clip(v @ s, -1.0, 1.0).reshape(-1, run), ground)
        return out
    for a in range(0, N, chunk):
        v = view_dirs[a:a + chunk]
        mu = np.clip(v[:, 2], -1.0, 1.0)
        nu = np.clip(v @ s, -1.0, 1.0)
        L: np.ndarray = np.zeros((mu.size, K), dtype=dt)
        if G:
            A = _lookup_mu_nu(g, single_flat, r0, mu, mu_s, nu, dt)
            for k, ph in enumerate(tab.phase_groups):
                L += np.asarray(ph(nu), dtype=dt)[:, None] * A[:, k * K:(k + 1) * K]
        if multi_flat is not None:
            L += _lookup_mu_nu(mg, multi_flat, r0, mu, mu_s, nu, dt)
        if ground:
            hit = intersects_ground(np.full_like(mu, r0), mu, bottom)
            if np.any(hit):
                muh, nuh = mu[hit], nu[hit]
                # directions often share mu: the mu-only factors once per value
                uniq, inv = np.unique(muh, return_inverse=True)
                d_u, fac = _ground_factor(tab.depth, r0, uniq, bottom, albedo)   # (U, W)
                mus_g = np.clip((r0 * mu_s + d_u[inv] * nuh) / bottom, -1, 1)
                if E_tab is None:
                    E_tab = sun_and_sky_irradiance_table(tab, a_sun)
                x = (mus_g + 1.0) * (0.5 * (E_tab.shape[0] - 1))
                i0 = np.minimum(x.astype(np.int64), E_tab.shape[0] - 2)
                f = (x - i0).astype(np.float32)[:, None]
                Eg = (np.take(E_tab, i0, axis=0) * (1 - f) + np.take(E_tab, i0 + 1, axis=0) * f)
                Eg *= fac[inv].astype(np.float32)
                L[hit] += (Eg @ P.astype(np.float32)).astype(dt)
        out[a:a + chunk] = L
    return out
