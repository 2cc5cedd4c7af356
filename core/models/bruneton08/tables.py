"""The precomputed tables, their settings, their lookups and their cache form.

Lookups follow E. Bruneton, "Precomputed Atmospheric Scattering: a New
Implementation" (2017, functions.glsl): ``GetScattering`` (4-D
interpolation of the scattering tables), ``GetIrradiance``; here every
lookup stays inside the ray's half of the mu axis (no interpolation across
the horizon), clamps nu to the values possible for (mu, mu_s), and reads
orders >= 2 geometrically in mu_s (``blend_mu_s``). Radiance per unit
solar irradiance (E_sun = 1), lengths in m.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .azimuth import lookup as azimuth_lookup
from .irradiance import ground_irradiance_function
from .mappings import DEFAULT_MU_S_MIN, Grid, interp_mu_s, lerp_index, nu_range
from .single import phase_groups
from .transmittance import OpticalDepthTable

if TYPE_CHECKING:
    from ...medium.atmosphere import Atmosphere

#: Part of every table cache key: bump when a change alters table values.
ENGINE_VERSION = 8


@dataclass
class TableSettings:
    """Resolutions and sample counts of the precompute (defaults: Bruneton 2017)."""
    n_r: int = 32
    n_mu: int = 128
    n_mu_s: int = 32
    n_nu: int = 8
    transmittance_r: int = 64
    transmittance_mu: int = 256
    ray_samples: int = 32          # Gauss-Legendre nodes along each texel's ray
    density_theta: int = 24        # sun-centred quadrature for J: polar nodes
    density_phi: int = 12          # ... azimuth nodes over [0, pi] (mirror-symmetric)
    max_orders: int = 4            # orders of scattering, single included
    order_tolerance: float = 0.0   # stop when an order adds < tol of the running total (0: never)
    extrapolate_tail: bool = True  # add the geometric tail of the orders not computed
    mu_s_min: float = DEFAULT_MU_S_MIN
    mu_map: str = "2017"           # view-zenith mapping of the grid (``Grid.mu_nodes``)
    nu_map: str = "2017"           # view-sun angle mapping (``Grid.nu_nodes``)
    mu_s_map: str = "2017"         # sun-zenith mapping (``Grid.mu_s_nodes``)
    # orders >= 2 at this many of the wavelengths at most, the rest fitted (``spectral``;
    # 0: at every wavelength); read from the orders >= 2 settings
    multiple_wavelengths: int = 0
    dtype: str = "float32"
    # the sun's transmittance in the single-scattering tables (the source of order 2):
    # "smoothstep", 2017's disc centre times a smoothstep of its visible part; "mean",
    # its mean over the disc (``transmittance.DiscTransmittance``)
    sun_disc: str = "smoothstep"

    def __post_init__(self) -> None:
        if self.sun_disc not in SUN_DISCS:
            raise ValueError(f"sun_disc {self.sun_disc!r} is not one of {list(SUN_DISCS)}")

    def key(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        if d["sun_disc"] == "smoothstep":       # keys from before the field stay valid
            del d["sun_disc"]
        return d


#: ``TableSettings.sun_disc`` values.
SUN_DISCS = ("smoothstep", "mean")


#: (lower node, fraction) per axis (r, mu, mu_s, nu), then the ray's ground flag.
Cells = tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray],
              tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray], npt.ArrayLike]


def corners(g: Grid, r: np.ndarray | float, mu: np.ndarray | float, mu_s: np.ndarray | float,
            nu: np.ndarray | float, r_values: np.ndarray | None = None,
            ground: npt.ArrayLike | None = None,
            clamp_nu: bool = True) -> Cells:
    """Interpolation cells of (r, mu, mu_s, nu) on grid ``g``:
    ((i_r, f_r), (i_mu, f_mu), (i_s, f_s), (i_nu, f_nu), ground).

    ``r_values``: the table holds these radii only (altitude slices), in
    place of the grid's r nodes. ``ground``: which half of the mu axis each
    ray is in (default: whether it hits the ground). ``clamp_nu``: clamp nu
    to the range possible for (mu, mu_s), as the tables store it.
    """
    ground, i_mu, f_mu = g.mu_cell(r, mu, ground)
    if r_values is None:
        ir = g.r_index(r)
        n_r = g.n_r
    else:
        ir = np.interp(r, r_values, np.arange(len(r_values))) if len(r_values) > 1 \
            else np.zeros_like(r)
        n_r = len(r_values)
    i_r, f_r = lerp_index(ir, n_r)
    i_s, f_s = lerp_index(g.mu_s_index(mu_s), g.n_mu_s)
    if clamp_nu:
        nu = np.clip(nu, *nu_range(mu, mu_s))
    i_n, f_n = lerp_index(g.nu_index(nu), g.n_nu)
    return (i_r, f_r), (i_mu, f_mu), (i_s, f_s), (i_n, f_n), ground


def quadlinear(table: np.ndarray, c: tuple[Any, ...]) -> np.ndarray:
    """Value (..., W) of a [r, mu, mu_s, nu, W] table at the cells ``c`` of ``corners``."""
    (i_r, f_r), (i_m, f_m), (i_s, f_s), (i_n, f_n), _ = c
    out: Any = 0.0                                        # an array after the first term
    r_steps = ((0, 1 - f_r), (1, f_r)) if table.shape[0] > 1 else ((0, 1.0 + 0 * f_r),)
    for dr, wr in r_steps:
        for dm, wm in ((0, 1 - f_m), (1, f_m)):
            for ds, ws in ((0, 1 - f_s), (1, f_s)):
                w3 = wr * wm * ws
                for dn, wn in ((0, 1 - f_n), (1, f_n)):
                    out = out + (w3 * wn)[..., None] * table[i_r + dr, i_m + dm, i_s + ds, i_n + dn]
    return out


def multiple_lookup(table: np.ndarray, c: tuple[Any, ...]) -> np.ndarray:
    """Orders >= 2 (..., W) at the cells ``c`` of ``corners``: per (mu, nu) corner,
    linear in r, then ``interp_mu_s`` over the four mu_s nodes around."""
    (i_r, f_r), (i_m, f_m), (i_s, f_s), (i_n, f_n), _ = c
    n_s = table.shape[2]
    # on an r node only that node: an altitude slice's table is NaN at the others
    r_steps = ((0, 1 - f_r), (1, f_r)) if table.shape[0] > 1 and np.any(f_r != 0) else \
        ((0, 1.0 + 0 * f_r),)
    fs = f_s[..., None]
    inner = ((i_s >= 1) & (i_s + 2 <= n_s - 1))[..., None]
    out: Any = 0.0                                        # an array after the first term
    for dm, wm in ((0, 1 - f_m), (1, f_m)):
        for dn, wn in ((0, 1 - f_n), (1, f_n)):
            at = []
            for ds in (-1, 0, 1, 2):
                js = np.clip(i_s + ds, 0, n_s - 1)
                v: Any = 0.0
                for dr, wr in r_steps:
                    node = table[i_r + dr, i_m + dm, js, i_n + dn]
                    v = v + wr[..., None] * np.asarray(node, dtype=np.float64)
                at.append(v)
            out = out + (wm * wn)[..., None] * interp_mu_s(at, fs, inner)
    return out


_SINGLE_LOCK = threading.Lock()


@dataclass
class Tables:
    """The precomputed tables and what is needed to look them up."""
    grid: Grid
    wavelengths_nm: np.ndarray
    depth: OpticalDepthTable
    phase_groups: list                   # phase functions of the single-scattering groups
    # (G, R, MU, MUS, NU, W), no phase, E_sun = 1; None with ``single_pending``
    single: np.ndarray = field(repr=False, compare=False)
    multiple: np.ndarray | None          # (R, MU, MUS, NU, W) orders >= 2, phase included
    irradiance: np.ndarray               # (R, MUS, W) indirect irradiance (sky light, orders >= 1)
    orders_used: int = 1
    order_energy: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    r_values: np.ndarray | None = None   # radii of the single-table slices
    # grid of ``multiple`` and ``irradiance``; precompute and tables_from_arrays always set it
    mgrid: Grid = None  # type: ignore[assignment]
    #: computes ``single`` where it is first read: a camera inside the atmosphere
    #: renders from its own exact slice (``model.Bruneton08.camera_single``) and
    #: never reads the 4-D table, which is most of a cold precompute
    single_pending: Callable[[], np.ndarray] | None = field(default=None, repr=False,
                                                            compare=False)

    def __post_init__(self) -> None:
        if self.single is None and self.single_pending is not None:
            del self.__dict__["single"]              # ``__getattr__`` computes it

    def __getattr__(self, name: str) -> Any:
        pending = self.__dict__.get("single_pending")
        if name != "single" or pending is None:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        with _SINGLE_LOCK:
            if "single" not in self.__dict__:
                t0 = time.perf_counter()
                self.__dict__["single"] = pending()
                self.timings["single_final_s"] = time.perf_counter() - t0
                self.single_pending = None
        return self.__dict__["single"]

    @property
    def single_ready(self) -> bool:
        """Whether the single-scattering table is computed (not pending)."""
        return "single" in self.__dict__

    def scattering(self, r: np.ndarray | float, mu: np.ndarray | float, mu_s: np.ndarray | float,
                   nu: np.ndarray | float) -> np.ndarray:
        """In-scattered radiance (..., W) per unit solar irradiance, all orders."""
        r, mu, mu_s, nu = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64)
                                                for a in (r, mu, mu_s, nu)))
        return self.single_scattering(r, mu, mu_s, nu) + self.multiple_scattering(r, mu, mu_s, nu)

    def single_scattering(self, r: np.ndarray | float, mu: np.ndarray | float,
                          mu_s: np.ndarray | float, nu: np.ndarray | float) -> np.ndarray:
        """Single-scattering part (..., W), phase functions applied."""
        if self.r_values is not None:
            lo, hi = self.r_values[0], self.r_values[-1]
            if np.any(r < lo - 1.0) or np.any(r > hi + 1.0):
                b = self.grid.bottom
                raise ValueError(f"these tables hold altitudes {lo - b:g}-{hi - b:g} m only; got "
                                 f"{np.min(r) - b:g}-{np.max(r) - b:g} m")
        c = corners(self.grid, r, mu, mu_s, nu, self.r_values)
        out = np.zeros(np.shape(r) + (self.single.shape[-1],))
        for gi, ph in enumerate(self.phase_groups):
            out += ph(nu)[..., None] * quadlinear(self.single[gi], c)
        return out

    def multiple_scattering(self, r: np.ndarray | float, mu: np.ndarray | float,
                            mu_s: np.ndarray | float, nu: np.ndarray | float) -> np.ndarray:
        """Orders >= 2 (..., W), phase included; zero without multiple scattering.

        Interpolated linearly in r, by ``interp_mu_s`` in mu_s (below the horizon
        the sky falls by an order of magnitude every few degrees of sun
        elevation), then linearly in mu and the azimuth from the sun, each
        table row read at its own nu (``azimuth.lookup``): the order in which a
        camera slice (``render.render_sliced``) gives the same numbers.
        """
        if self.multiple is None:
            return np.zeros(np.shape(r) + (self.wavelengths_nm.size,))
        return azimuth_lookup(self.multiple, self.mgrid, r, mu, mu_s, nu)

    def ground_irradiance(self, mu_s: npt.ArrayLike) -> np.ndarray:
        """Indirect (sky) irradiance on the ground (..., W) per unit solar irradiance."""
        return ground_irradiance_function(self.mgrid, self.irradiance[0])(np.asarray(mu_s, float))

    def irradiance_at(self, r: np.ndarray | float, mu_s: np.ndarray | float) -> np.ndarray:
        """Indirect irradiance (..., W) on a horizontal plane at radius r, per unit E_sun."""
        g = self.mgrid
        i_r, f_r = lerp_index(g.r_index(np.asarray(r, float)), g.n_r)
        i_s, f_s = lerp_index(g.mu_s_index(np.asarray(mu_s, float)), g.n_mu_s)
        E = self.irradiance
        fr, fs = f_r[..., None], f_s[..., None]
        return ((1 - fr) * ((1 - fs) * E[i_r, i_s] + fs * E[i_r, i_s + 1]) +
                fr * ((1 - fs) * E[i_r + 1, i_s] + fs * E[i_r + 1, i_s + 1]))


# -- disk cache form ------------------------------------------------------------------

#: Layout of ``tables_to_arrays``: entries of another layout do not fit.
CACHE_FORMAT = 2


def multiple_r_nodes(mgrid: Grid, r_values: npt.ArrayLike | None) -> tuple[int, int]:
    """First and last r node of an orders >= 2 table on ``mgrid`` that lookups at
    the radii ``r_values`` read (all nodes for None); a node either side when a
    radius falls within 1e-6 of a node, as rounding then decides between two cells."""
    n = mgrid.n_r
    if r_values is None or n < 2:
        return 0, n - 1
    x = mgrid.r_index(np.asarray(r_values, float))
    lo = int(np.clip(np.floor(np.min(x) - 1e-6), 0, n - 2))
    hi = int(np.clip(np.ceil(np.max(x) + 1e-6), lo + 1, n - 1))
    return lo, hi


def _multiple_r_nodes(t: Tables) -> tuple[int, int]:
    assert t.mgrid is not None
    return multiple_r_nodes(t.mgrid, t.r_values)


def tables_to_arrays(t: Tables) -> dict[str, np.ndarray]:
    """The arrays of ``t`` to store (``tables_from_arrays`` reads them back).

    What the renderer reads and no more: the single-scattering table in its
    own dtype (float32 by default) where it was computed (``Tables.single_pending``);
    orders >= 2 too, and with altitude slices
    (``r_values``) only at the r nodes next to those altitudes, the only ones
    lookups there read; the irradiance as float32; the optical depths as
    constituent columns and their extinction where there are fewer
    constituents than wavelengths (what lookups use), else ``tau``.
    """
    a: dict[str, np.ndarray] = {"format": np.array(CACHE_FORMAT),
         "irradiance": np.asarray(t.irradiance, np.float32),
         "orders_used": np.array(t.orders_used), "order_energy": np.array(t.order_energy, float),
         "wavelengths_nm": t.wavelengths_nm}
    if t.single_ready:                  # a pending one is computed again where it is read
        a["single"] = t.single
    if t.multiple is not None:
        lo, hi = _multiple_r_nodes(t)
        a["multiple"] = t.multiple[lo:hi + 1]
        a["multiple_r_nodes"] = np.array([lo, hi])
    if t.r_values is not None:
        a["r_values"] = t.r_values
    if t.depth.columns is not None and t.depth.extinction is not None:
        a["depth_columns"] = t.depth.columns
        a["depth_extinction"] = t.depth.extinction
    else:
        a["tau"] = t.depth.tau
    return a


def _multiple_from_arrays(a: Mapping[str, np.ndarray], mst: TableSettings,
                          W: int) -> np.ndarray | None:
    """The stored orders >= 2 on the full r axis of ``mst`` (NaN at the r nodes
    not stored); ValueError when they do not fit ``mst``."""
    if "multiple" not in a:
        return None
    m = a["multiple"]
    lo, hi = (int(v) for v in a["multiple_r_nodes"])
    if (m.shape[1:] != (mst.n_mu, mst.n_mu_s, mst.n_nu, W) or not 0 <= lo < hi < mst.n_r
            or m.shape[0] != hi - lo + 1):
        raise ValueError("orders >= 2 do not fit the settings")
    if (lo, hi) == (0, mst.n_r - 1):
        return m
    full = np.full((mst.n_r,) + m.shape[1:], np.nan, dtype=m.dtype)
    full[lo:hi + 1] = m
    return full


def tables_from_arrays(a: Mapping[str, np.ndarray], atm: Atmosphere, wavelengths_nm: npt.ArrayLike,
                       settings: TableSettings,
                       multiple_settings: TableSettings | None) -> Tables | None:
    """Tables of ``atm`` from stored arrays, or None when they do not fit
    ``wavelengths_nm`` and the settings (orders >= 2 on ``multiple_settings``,
    default ``settings``), are of another ``CACHE_FORMAT`` or are incomplete.
    Orders >= 2 of altitude slices hold NaN away from the slices' altitudes."""
    try:
        if int(a["format"]) != CACHE_FORMAT:
            return None
        wl = np.asarray(wavelengths_nm, float)
        if a["wavelengths_nm"].shape != wl.shape or not np.allclose(a["wavelengths_nm"], wl):
            return None
        W = wl.size
        st = settings
        mst = multiple_settings or st
        cols, ext = a.get("depth_columns"), a.get("depth_extinction")
        tau = a["tau"] if cols is None or ext is None else np.einsum("rmc,cw->rmw", cols, ext)
        if tau.shape != (st.transmittance_r, st.transmittance_mu, W):
            return None
        depth = OpticalDepthTable.from_arrays(atm, tau, cols, ext)
        irradiance = np.asarray(a["irradiance"], np.float64)
        if irradiance.shape != (mst.n_r, mst.n_mu_s, W):
            return None
        groups = phase_groups(atm)
        grid = Grid.from_settings(atm, st)
        single = a.get("single")
        pending = None
        if single is None:
            if a.get("r_values") is not None:
                return None
            from .single import final_single_table
            pending = final_single_table(atm, atm.coefficients(wl), [g[1] for g in groups],
                                         depth, grid, st)
        elif single.shape != (len(groups), (len(a["r_values"]) if "r_values" in a
                                            else st.n_r), st.n_mu, st.n_mu_s, st.n_nu, W):
            return None
        t = Tables(grid=grid, wavelengths_nm=wl,
                   depth=depth, phase_groups=[g[0] for g in groups],
                   single=single,  # type: ignore[arg-type]   # None: pending
                   multiple=_multiple_from_arrays(a, mst, W), irradiance=irradiance,
                   orders_used=int(a["orders_used"]), order_energy=list(a["order_energy"]),
                   r_values=a.get("r_values"), mgrid=Grid.from_settings(atm, mst),
                   single_pending=pending)
        if (t.multiple is None) == (st.max_orders >= 2 and bool(groups)):
            return None
        return t
    except (KeyError, ValueError, IndexError, TypeError):
        return None
