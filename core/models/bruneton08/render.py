"""Rendering: the sky radiance along view rays from the precomputed tables.

[Bruneton17] (2017, functions.glsl, "Rendering"): ``GetSkyRadiance``
([Bruneton08], eq. 11): the radiance along a view ray is one table lookup,
E_sun x S(r, mu, mu_s, nu); a view ray that hits the ground adds the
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
from .azimuth import azimuth_index, azimuth_table, cos_azimuth
from .camera import AzimuthRows, ExactSingle
from .irradiance import direct_irradiance, sun_and_sky_irradiance_table
from .mappings import interp_mu_s, lerp_index, nu_range
from .tables import Tables
from .transmittance import transmittance_to_ground

if TYPE_CHECKING:
    from ...medium.atmosphere import Atmosphere
    from .mappings import Grid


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


def multiple_slice(tab: Tables, r0: float, mu_s: float) -> np.ndarray:
    """Orders >= 2 at one camera radius ``r0`` (m) and sun zenith cosine ``mu_s``
    on azimuth nodes (``azimuth``, as ``Tables.multiple_scattering``): (MU, A, W)
    float64, linear in r and ``interp_mu_s`` in mu_s with the weights that
    ``azimuth.lookup`` gives every ray of that camera."""
    mg = tab.mgrid
    m_az = azimuth_table(tab)
    mr_w = [(i, w) for i, w in _slice_weights(mg.r_index(np.asarray(r0)), mg.n_r) if w != 0.0]
    ms_w = _slice_weights(mg.mu_s_index(np.asarray(mu_s)), mg.n_mu_s)
    if len(ms_w) == 2:
        k, n_s = ms_w[0][0], mg.n_mu_s
        return interp_mu_s([_sliced_table(m_az, mr_w, [(min(max(k + d, 0), n_s - 1), 1.0)])
                            for d in (-1, 0, 1, 2)], ms_w[1][1], 1 <= k <= n_s - 3)
    return _sliced_table(m_az, mr_w, ms_w)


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


def lookup_mu_azimuth(grid: Grid, flat: np.ndarray, r0: float, mu: np.ndarray, mu_s: float,
                      nu: np.ndarray, dt: type = np.float64) -> np.ndarray:
    """Bilinear (mu, azimuth) lookup of a sliced orders >= 2 table ``flat``
    (MU*A, C) on azimuth nodes (``azimuth``): (N, C)."""
    A = flat.shape[0] // grid.n_mu
    _, i_m, f_m = grid.mu_cell(np.full_like(mu, r0), mu)
    i_a, f_a = lerp_index(azimuth_index(np.arccos(cos_azimuth(mu, mu_s, nu)), A), A)
    base = i_m * A + i_a
    idx = np.stack([base, base + 1, base + A, base + A + 1])
    w = np.stack([(1 - f_m) * (1 - f_a), (1 - f_m) * f_a, f_m * (1 - f_a), f_m * f_a])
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
    length = int(np.argmax(mu != mu[0])) or n      # where the first run ends
    if length < min_len or n % length:
        return 0
    m = mu.reshape(-1, length)
    if not (np.all(m == m[:, :1]) and np.all(m[1:, 0] != m[:-1, 0])):
        return 0
    return length


class _RowGeometry:
    """What the rows' mu and the camera radius fix, whatever the sun: the mu
    interpolation cells of both grids, the rows that hit the ground, their
    distance to it and, per albedo and projection, their T albedo / pi times
    the projection (W, K) in float32. Kept with the tables for the last few
    row sets (``row_geometry``), so that the frames of a time-lapse share it."""

    def __init__(self, g, mg, mu_rows, r0, bottom):
        rr = np.full_like(mu_rows, r0)
        self.mu_cells = {id(g): g.mu_cell(rr, mu_rows)[1:]}
        if mg is not None and id(mg) not in self.mu_cells:
            self.mu_cells[id(mg)] = mg.mu_cell(rr, mu_rows)[1:]
        self.hit = intersects_ground(rr, mu_rows, bottom)
        self.ground_rows = np.flatnonzero(self.hit)
        self.d_ground = np.zeros(mu_rows.size)
        self.d_ground[self.ground_rows] = distance_to_bottom(rr[self.ground_rows],
                                                             mu_rows[self.ground_rows], bottom)
        self._projected: dict[tuple, np.ndarray] = {}

    def ground_projection(self, depth, r0, mu_rows, bottom, albedo, P):
        """(rows, W, K) float32: T(camera -> ground) albedo / pi x ``P`` of every row
        (0 on the rows that do not hit the ground)."""
        key = (albedo.tobytes(), P.shape, P.tobytes())
        out = self._projected.get(key)
        if out is None:
            rows = self.ground_rows
            fac = np.zeros((mu_rows.size, albedo.size))
            if rows.size:
                fac[rows] = _ground_factor(depth, r0, mu_rows[rows], bottom, albedo)[1]
            out = (fac[:, :, None] * P[None]).astype(np.float32)
            if len(self._projected) >= 2:
                self._projected.pop(next(iter(self._projected)))
            self._projected[key] = out
        return out


def row_geometry(tab: Tables, mu_rows: np.ndarray, r0: float, bottom: float) -> _RowGeometry:
    """The :class:`_RowGeometry` of rows ``mu_rows`` seen from radius ``r0``, from
    the tables' memo when these rows were seen before (keyed by their values)."""
    memo = tab.__dict__.setdefault("_row_geometry", {})
    key = (float(r0), mu_rows.size, mu_rows.tobytes())
    hit = memo.get(key)
    if hit is None:
        hit = _RowGeometry(tab.grid, tab.mgrid, mu_rows, r0, bottom)
        if len(memo) >= 4:
            memo.pop(next(iter(memo)))
        memo[key] = hit
    return hit


class _RowTables:
    """One table (MU*NU, C) at the mu of every row: values and differences along
    nu, channel by channel (C, R*NU), and the nu range each row allows. ``n``:
    the nodes per mu row where they are not the grid's nu nodes."""

    def __init__(self, grid, flat, mu_rows, mu_cells, mu_s, dt, n=None):
        NU, C = n or grid.n_nu, flat.shape[1]
        i_m, f_m = mu_cells
        T = flat.reshape(-1, NU, C)
        f = f_m.astype(dt)[:, None, None]
        rt = T[i_m] * (1 - f) + T[i_m + 1] * f                          # (R, NU, C)
        d = np.zeros_like(rt)
        d[:, :-1] = rt[:, 1:] - rt[:, :-1]
        self.value = np.ascontiguousarray(rt.reshape(-1, C).T)           # (C, R*NU)
        self.diff = np.ascontiguousarray(d.reshape(-1, C).T)
        self.grid, self.dt = grid, dt
        self.lo, self.hi = nu_range(mu_rows, mu_s)

    def cells(self, rows, nu):
        """Flat lower-node index (n,) into the rows' nodes and the fraction (n,)
        for the view-sun cosines ``nu`` (Rb, run) of rows ``rows`` (a slice)."""
        NU = self.grid.n_nu
        x = self.grid.nu_index(np.clip(nu, self.lo[rows, None], self.hi[rows, None]))
        i0 = np.minimum(x.astype(np.int32), NU - 2)
        f = (x - i0).astype(self.dt)
        i0 += (np.arange(rows.start, rows.stop, dtype=np.int32) * NU)[:, None]
        return i0.ravel(), f.ravel()


class _AzimuthRowTables(_RowTables):
    """``_RowTables`` of an orders >= 2 table on azimuth nodes (``azimuth``):
    per pixel the azimuth from the sun, from nu and the row's mu."""

    def __init__(self, grid, flat, n_az, mu_rows, mu_cells, mu_s, dt):
        super().__init__(grid, flat, mu_rows, mu_cells, mu_s, dt, n=n_az)
        self.n = n_az
        # cos(azimuth) = (nu - mu mu_s) / (sin_v sin_s) per row; 1 where undefined
        den = np.sqrt(np.maximum((1.0 - mu_rows * mu_rows) * (1.0 - mu_s * mu_s), 0.0))
        ok = den > 1e-12
        self.offset = np.where(ok, mu_rows * mu_s, 2.0).astype(np.float32)
        self.inv = np.where(ok, 1.0 / np.where(ok, den, 1.0), 0.0).astype(np.float32)

    def cells(self, rows, nu):
        A = self.n
        c = nu.astype(np.float32) - self.offset[rows, None]
        c *= self.inv[rows, None]
        np.clip(c, -1.0, 1.0, out=c)
        c = np.where(self.inv[rows, None] > 0, c, np.float32(1.0))
        x = np.sqrt(np.arccos(c) * np.float32(1.0 / np.pi)) * np.float32(A - 1)
        i0 = np.minimum(x.astype(np.int32), A - 2)
        f = (x - i0).astype(self.dt)
        i0 += (np.arange(rows.start, rows.stop, dtype=np.int32) * A)[:, None]
        return i0.ravel(), f.ravel()


def _add_lerp(out, value, diff, idx, w, wf, tmp):
    """out += w value[idx] + wf diff[idx], channel by channel (value, diff: (C, M))."""
    for c in range(out.shape[0]):
        np.take(value[c], idx, out=tmp)
        if w is not None:
            tmp *= w
        out[c] += tmp
        np.take(diff[c], idx, out=tmp)
        tmp *= wf
        out[c] += tmp


class _RowContext:
    """Per-pixel work of ``render_sliced`` for whole texture rows.

    A row has one mu: the tables' mu interpolation, the nu range allowed for
    (mu, mu_s), the ground distance and transmittance are done per row, for
    every row at once; per pixel only nu (single scattering) and the azimuth
    from the sun (orders >= 2, ``azimuth``) are interpolated. Tables and
    results are laid out channel by channel, so that the per-pixel work runs
    on contiguous arrays (float32 with a projection). The ground irradiance
    table, linear in the wavelengths, is projected per row (times the row's
    transmittance and albedo) over the mu_s range the row visits. The same
    numbers as the general path, in a different order.
    """

    def __init__(self, mu_rows, geo, g, mg, single_flat, multi_flat, phases, K, r0, mu_s, dt,
                 depth, bottom, albedo, E_tab, P, exact=None):
        self.phases, self.K, self.r0, self.mu_s, self.dt = phases, K, r0, mu_s, dt
        self.bottom, self.E_tab = bottom, E_tab
        self.single = (_RowTables(g, single_flat, mu_rows, geo.mu_cells[id(g)], mu_s, dt)
                       if phases and single_flat.shape[1] else None)
        self.exact = exact
        self.multi = (_AzimuthRowTables(mg, multi_flat, multi_flat.shape[0] // mg.n_mu, mu_rows,
                                        geo.mu_cells[id(mg)], mu_s, dt)
                      if multi_flat is not None else None)
        self.hit = np.zeros(mu_rows.size, dtype=bool)
        if E_tab is not None:
            self.hit = geo.hit
            self.d_ground = geo.d_ground
            self.M = geo.ground_projection(depth, r0, mu_rows, bottom, albedo, P)

    def render(self, rows, nu):
        """Radiance (K, Rb * run), channel by channel, of rows ``rows`` (a slice of
        Rb rows) for their view-sun cosines ``nu`` (Rb, run)."""
        K, dt = self.K, self.dt
        out = np.zeros((K, nu.size), dtype=dt)
        tmp = np.empty(nu.size, dtype=dt)
        if self.single is not None:
            idx, f = self.single.cells(rows, nu)
            flat = nu.ravel()
            for k, ph in enumerate(self.phases):
                w = np.asarray(ph(flat), dtype=dt)
                _add_lerp(out, self.single.value[k * K:(k + 1) * K],
                          self.single.diff[k * K:(k + 1) * K], idx, w, w * f, tmp)
        if self.exact is not None:
            ex = self.exact
            i_x, f_x = ex.cells(rows, nu)
            flat = nu.ravel()
            for k, ph in enumerate(self.phases):
                w = np.asarray(ph(flat), dtype=dt)
                _add_lerp(out, ex.value[k * K:(k + 1) * K], ex.diff[k * K:(k + 1) * K], i_x, w,
                          w * f_x, tmp)
        if self.multi is not None:
            idx, f = self.multi.cells(rows, nu)
            _add_lerp(out, self.multi.value, self.multi.diff, idx, None, f, tmp)
        if self.E_tab is not None:
            self._ground(out.reshape(K, *nu.shape), rows, nu)
        return out

    def _ground(self, out, rows, nu):
        """out (K, Rb, run) += the Lambertian ground of the rows that hit it."""
        sel = np.flatnonzero(self.hit[rows])
        if sel.size == 0:
            return
        q = sel + rows.start
        r0, bottom, E = self.r0, self.bottom, self.E_tab
        n_e = E.shape[0]
        mus_g = np.clip((r0 * self.mu_s + self.d_ground[q][:, None] * nu[sel]) / bottom, -1, 1)
        x = (mus_g + 1.0) * (0.5 * (n_e - 1))
        i0 = np.minimum(x.astype(np.int32), n_e - 2)
        f = (x - i0).astype(np.float32).ravel()
        lo, hi = i0.min(axis=1), i0.max(axis=1) + 2
        tabs, off = [], np.zeros(sel.size, dtype=np.int32)
        pos = 0
        for j in range(sel.size):
            tabs.append(E[lo[j]:hi[j]] @ self.M[q[j]])
            off[j] = pos - lo[j]
            pos += hi[j] - lo[j]
        Tg = np.concatenate(tabs, axis=0)
        Dg = np.zeros_like(Tg)
        Dg[:-1] = Tg[1:] - Tg[:-1]
        idx = (i0 + off[:, None]).ravel()
        Eg = np.zeros((self.K, idx.size), dtype=np.float32)
        _add_lerp(Eg, np.ascontiguousarray(Tg.T), np.ascontiguousarray(Dg.T), idx, None, f,
                  np.empty(idx.size, dtype=np.float32))
        span = slice(sel[0], sel[-1] + 1) if sel[-1] - sel[0] + 1 == sel.size else sel
        out[:, span] += Eg.reshape(self.K, sel.size, -1).astype(self.dt)


def _exact_single_at(exact, phases, mu, nu, mu_s, P, dt):
    """Single scattering (n, K) of ``exact`` (``camera.ExactSingle``) at directions
    of zenith cosines ``mu`` and view-sun cosines ``nu`` (n,), one table row per
    distinct mu."""
    uniq, inv = np.unique(mu, return_inverse=True)
    az = AzimuthRows(exact.table(uniq), uniq, mu_s, P, dt)
    idx, f = az.cells_at(inv.reshape(-1), nu)
    K = P.shape[1]
    out = np.zeros((K, nu.size), dtype=dt)
    tmp = np.empty(nu.size, dtype=dt)
    for k, ph in enumerate(phases):
        w = np.asarray(ph(nu), dtype=dt)
        _add_lerp(out, az.value[k * K:(k + 1) * K], az.diff[k * K:(k + 1) * K], idx, w, w * f,
                  tmp)
    return out.T


def _ground_irradiance_table(tab, sun_angular_radius):
    """``sun_and_sky_irradiance_table``, kept with the tables (it depends on nothing else)."""
    memo = tab.__dict__.setdefault("_ground_irradiance", {})
    if sun_angular_radius not in memo:
        memo.clear()
        memo[sun_angular_radius] = sun_and_sky_irradiance_table(tab, sun_angular_radius)
    return memo[sun_angular_radius]


#: Pixels per block of the per-row path (its temporaries stay in the CPU caches).
_ROW_BLOCK = 1 << 16


def render_sliced(atm: Atmosphere, tab: Tables, view_dirs: np.ndarray, sun_dir: np.ndarray,
                  altitude_m: float, ground: bool = True, projection: np.ndarray | None = None,
                  chunk: int = 1 << 18, single_camera: np.ndarray | None = None,
                  exact_single: ExactSingle | None = None) -> np.ndarray:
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
    ``tab.single`` (see ``model.Bruneton08.camera_single``). ``exact_single``:
    single scattering integrated for this camera and sun on the rows drawn
    (:mod:`.camera`), used instead of either (it needs no interpolation in
    r, mu or mu_s, and resolves the twilight's azimuths).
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
    # the 4-D table only where no camera slice stands in (it may be pending)
    single_tab: np.ndarray | None = single_camera
    if single_camera is not None:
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
    w_ex = 0.0 if exact_single is None else exact_single.weight
    G = len(tab.phase_groups) if w_ex < 1.0 else 0
    P_tab, P_ex = P * (1.0 - w_ex), P * w_ex      # the blend of the two single scatterings
    if G:
        s_tab = tab.single if single_tab is None else single_tab
        single = np.concatenate([_sliced_table(s_tab[k], r_w, s_w) @ P_tab for k in range(G)],
                                axis=-1)
    else:
        single = np.zeros((g.n_mu, g.n_nu, 0))
    single_flat = np.ascontiguousarray(single.reshape(g.n_mu * g.n_nu, G * K), dtype=dt)
    multi_flat = None
    if tab.multiple is not None:
        multi_flat = np.ascontiguousarray((multiple_slice(tab, r0, mu_s) @ P).reshape(-1, K),
                                          dtype=dt)
    # ground: Lambertian, T(camera -> ground) albedo / pi (E_direct + E_indirect)(ground mu_s)
    albedo = np.asarray(atm.ground_albedo(wl), dtype=np.float64)
    a_sun = atm.sun_angular_radius_rad
    N = view_dirs.shape[0]
    out = np.empty((N, K), dtype=dt)
    E_tab = None
    run = _equal_runs(view_dirs[:, 2])
    if run:
        # rows of an equirect texture: per-row tables, per-pixel work only in nu
        E_tab = _ground_irradiance_table(tab, a_sun) if ground else None
        mu_rows = np.clip(view_dirs[::run, 2], -1.0, 1.0)
        geo = row_geometry(tab, mu_rows, r0, bottom)
        rows_single = None
        if exact_single is not None and w_ex > 0.0 and tab.phase_groups:
            rows_single = AzimuthRows(exact_single.table(mu_rows), mu_rows, mu_s, P_ex, dt)
        ctx = _RowContext(mu_rows, geo, g, mg, single_flat, multi_flat, tab.phase_groups, K, r0,
                          mu_s, dt, depth=tab.depth, bottom=bottom, albedo=albedo, E_tab=E_tab,
                          P=P, exact=rows_single)
        nr = max(1, _ROW_BLOCK // run)
        for i in range(0, N // run, nr):
            rows = slice(i, min(i + nr, N // run))
            v = view_dirs[rows.start * run:rows.stop * run]
            nu = np.clip(v @ s, -1.0, 1.0).reshape(-1, run)
            out[rows.start * run:rows.stop * run] = ctx.render(rows, nu).T
        return out
    for a in range(0, N, chunk):
        v = view_dirs[a:a + chunk]
        mu = np.clip(v[:, 2], -1.0, 1.0)
        nu = np.clip(v @ s, -1.0, 1.0)
        L: np.ndarray = np.zeros((mu.size, K), dtype=dt)
        if exact_single is not None and w_ex > 0.0 and tab.phase_groups:
            L += _exact_single_at(exact_single, tab.phase_groups, mu, nu, mu_s, P_ex, dt)
        if G:
            A = _lookup_mu_nu(g, single_flat, r0, mu, mu_s, nu, dt)
            for k, ph in enumerate(tab.phase_groups):
                L += np.asarray(ph(nu), dtype=dt)[:, None] * A[:, k * K:(k + 1) * K]
        if multi_flat is not None:
            L += lookup_mu_azimuth(mg, multi_flat, r0, mu, mu_s, nu, dt)
        if ground:
            hit = intersects_ground(np.full_like(mu, r0), mu, bottom)
            if np.any(hit):
                muh, nuh = mu[hit], nu[hit]
                # directions often share mu: the mu-only factors once per value
                uniq, inv = np.unique(muh, return_inverse=True)
                d_u, fac = _ground_factor(tab.depth, r0, uniq, bottom, albedo)   # (U, W)
                mus_g = np.clip((r0 * mu_s + d_u[inv] * nuh) / bottom, -1, 1)
                if E_tab is None:
                    E_tab = _ground_irradiance_table(tab, a_sun)
                x = (mus_g + 1.0) * (0.5 * (E_tab.shape[0] - 1))
                i0 = np.minimum(x.astype(np.int64), E_tab.shape[0] - 2)
                f = (x - i0).astype(np.float32)[:, None]
                Eg = (np.take(E_tab, i0, axis=0) * (1 - f) + np.take(E_tab, i0 + 1, axis=0) * f)
                Eg *= fac[inv].astype(np.float32)
                L[hit] += (Eg @ P.astype(np.float32)).astype(dt)
        out[a:a + chunk] = L
    return out
