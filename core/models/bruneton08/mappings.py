"""The (r, mu, mu_s, nu) texture mappings of the Bruneton tables, each written once.

[Bruneton17] (2017, github.com/ebruneton/precomputed_atmospheric_scattering,
``atmosphere/functions.glsl``), sections "Transmittance / Precomputation"
(``GetTransmittanceTextureUvFromRMu`` and ``GetRMuFromTransmittanceTextureUv``)
and "Single scattering / Precomputation"
(``GetScatteringTextureUvwzFromRMuMuSNu`` and
``GetRMuMuSNuFromScatteringTextureUvwz``), written as maps between a
parameter and a unit coordinate x in [0, 1]; texel i of n sits at
x = i / (n - 1) (``GetUnitRangeFromTextureCoord`` at its centre). The same
functions give our node grids (``Grid``) and the exported 2017 textures
(:mod:`core.models.bruneton08.lut_export`). ``Grid`` adds the "angle" mappings of the orders >= 2
grid (see the package docstring). Lengths in m; rho = sqrt(r^2 - bottom^2),
H = rho at the top.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ...geometry import distance_to_top, horizon_mu

if TYPE_CHECKING:
    from ...medium.atmosphere import Atmosphere
    from .tables import TableSettings

#: cos(120 deg): twilight to 30 deg below the horizon (2017's float choice).
DEFAULT_MU_S_MIN = -0.5

#: View-zenith mappings of ``Grid`` (see ``Grid.mu_nodes``).
MU_MAPS = ("2017", "angle")
#: View-sun angle mappings of ``Grid`` (see ``Grid.nu_nodes``).
NU_MAPS = ("2017", "angle")
#: Sun-zenith mappings of ``Grid`` (see ``Grid.mu_s_nodes``).
MU_S_MAPS = ("2017", "angle", "twilight")

#: Linear share of the "angle" mu_s mapping (``Grid.mu_s_nodes``).
MU_S_ANGLE_C = 0.2


# -- unit coordinates, texels, interpolation --------------------------------------

def unit_to_index(x: np.ndarray | float, n: int) -> np.ndarray:
    """Continuous node index (0..n-1) of a unit coordinate, clamped to the grid."""
    return np.clip(x, 0.0, 1.0) * (n - 1)


def lerp_index(idx: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(lower node, fraction) of a continuous index on n nodes; fraction in [0, 1]."""
    i0 = np.clip(np.floor(idx).astype(np.int64), 0, max(n - 2, 0))
    f = idx - i0
    if n == 1:
        return i0 * 0, np.zeros_like(idx)
    return i0, np.clip(f, 0.0, 1.0)


def texel_unit(n: int) -> np.ndarray:
    """Unit coordinates of the texel centres 0..n-1 (2017
    ``GetUnitRangeFromTextureCoord((i + 0.5) / n, n)`` = i / (n - 1))."""
    return np.arange(n, dtype=np.float64) / (n - 1)


def texture_coord(x: np.ndarray | float, n: int) -> np.ndarray | float:
    """2017 ``GetTextureCoordFromUnitRange``: unit coordinate -> texture coordinate."""
    return 0.5 / n + x * (1.0 - 1.0 / n)


def horizon_distance(bottom: float, top: float) -> float:
    """H = sqrt(top^2 - bottom^2), m: the distance to the top along the ground's horizon."""
    return np.sqrt(top ** 2 - bottom ** 2)


# -- r -----------------------------------------------------------------------------

def rho_of_r(r: np.ndarray | float, bottom: float) -> np.ndarray:
    """rho = sqrt(r^2 - bottom^2) (m), 0 below the ground."""
    return np.sqrt(np.maximum(r * r - bottom ** 2, 0.0))


def r_of_unit(x: np.ndarray | float, bottom: float,
              H: float) -> tuple[np.ndarray, np.ndarray | float]:
    """(r, rho) at unit coordinate x_r = rho / H (2017, all textures)."""
    rho = x * H
    return np.sqrt(rho ** 2 + bottom ** 2), rho


# -- mu ----------------------------------------------------------------------------

def mu_of_top_distance(r: np.ndarray | float, rho: np.ndarray | float, d: np.ndarray | float,
                       H: float) -> np.ndarray:
    """Zenith cosine of the ray from radius r whose distance to the top is d (1 where d = 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(d > 0, (H ** 2 - rho ** 2 - d ** 2) / (2 * r * d), 1.0)


def transmittance_r_mu(x_r: np.ndarray, x_mu: np.ndarray, bottom: float,
                       top: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(r (n_r, 1), mu (n_r, n_mu), d (n_r, n_mu)) at unit coordinates x_r (n_r,), x_mu (n_mu,).

    2017 ``GetRMuFromTransmittanceTextureUv``: x_mu = (d - d_min) / (d_max -
    d_min), d the distance to the top, d_min = top - r, d_max = rho + H.
    """
    H = horizon_distance(bottom, top)
    r, rho = r_of_unit(np.asarray(x_r, dtype=np.float64)[:, None], bottom, H)
    d_min, d_max = top - r, rho + H
    d = d_min + np.asarray(x_mu, dtype=np.float64)[None, :] * (d_max - d_min)
    return r, np.clip(mu_of_top_distance(r, rho, d, H), -1.0, 1.0), d


def transmittance_unit(r: np.ndarray | float, mu: np.ndarray | float, bottom: float,
                       top: float) -> tuple[np.ndarray, np.ndarray]:
    """(x_r, x_mu) of (r, mu), not clamped: 2017 ``GetTransmittanceTextureUvFromRMu``
    before ``GetTextureCoordFromUnitRange``."""
    H = horizon_distance(bottom, top)
    rho = rho_of_r(r, bottom)
    d = distance_to_top(r, mu, top)
    d_min, d_max = top - r, rho + H
    return rho / H, (d - d_min) / np.maximum(d_max - d_min, 1e-9)


def scattering_mu(r: np.ndarray, rho: np.ndarray | float, bottom: float, top: float,
                  n_mu: int) -> np.ndarray:
    """(n_r, n_mu) zenith cosines of the mu texels at radii r, rho (n_r, 1).

    2017 ``GetRMuMuSNuFromScatteringTextureUvwz``: texels 0 .. n_mu/2 - 1 are
    ground rays from the horizon to the nadir, x linear in the distance to
    the ground between d_min = r - bottom and d_max = rho; texels n_mu/2 ..
    n_mu - 1 are sky rays from the zenith to the horizon, x linear in the
    distance to the top between top - r and rho + H.
    """
    H = horizon_distance(bottom, top)
    h = n_mu // 2
    xg = (h - 1 - np.arange(h)) / (h - 1)
    xs = np.arange(h) / (h - 1)
    d_min, d_max = r - bottom, rho
    d = d_min + xg[None, :] * (d_max - d_min)
    with np.errstate(divide="ignore", invalid="ignore"):
        mug = np.where(d > 0, -(rho ** 2 + d ** 2) / (2 * r * d), -1.0)
    d_min, d_max = top - r, rho + H
    d = d_min + xs[None, :] * (d_max - d_min)
    mus = mu_of_top_distance(r, rho, d, H)
    return np.clip(np.concatenate([mug, mus], axis=1), -1.0, 1.0)


def scattering_mu_unit(r: np.ndarray | float, mu: np.ndarray | float, bottom: float,
                       top: float) -> tuple[np.ndarray, np.ndarray]:
    """(x_ground, x_sky): the unit coordinates of (r, mu) in the ground half and
    in the sky half of the mu axis (2017 ``GetScatteringTextureUvwzFromRMuMuSNu``),
    not clamped; x = 1 on the horizon in both."""
    H = horizon_distance(bottom, top)
    rho = rho_of_r(r, bottom)
    rmu = r * mu
    disc = rmu * rmu - r * r + bottom ** 2
    dg = -rmu - np.sqrt(np.maximum(disc, 0.0))
    d_min, d_max = r - bottom, rho
    with np.errstate(divide="ignore", invalid="ignore"):
        span = np.where(d_max > d_min, d_max - d_min, 1.0)
        xg = np.where(d_max > d_min, (dg - d_min) / span, 0.0)
    ds = -rmu + np.sqrt(np.maximum(disc + H ** 2, 0.0))
    d_min, d_max = top - r, rho + H
    return xg, (ds - d_min) / (d_max - d_min)


# -- mu_s --------------------------------------------------------------------------

def mu_s_A_legacy(bottom: float, top: float, mu_s_min: float) -> float:
    """The mu_s mapping constant of the original 2017 release: A = (D - d_min) /
    (d_max - d_min), D the distance to the top from the ground along mu_s_min."""
    H = horizon_distance(bottom, top)
    d_min, d_max = top - bottom, H
    return float((distance_to_top(bottom, mu_s_min, top) - d_min) / (d_max - d_min))


def mu_s_A(bottom: float, top: float, mu_s_min: float) -> float:
    """The mu_s mapping constant of the current 2017 code:
    A = -2 mu_s_min bottom / (d_max - d_min)."""
    H = horizon_distance(bottom, top)
    return -2.0 * mu_s_min * bottom / (H - (top - bottom))


def mu_s_min_2017(bottom_m: float, top_m: float, mu_s_min_legacy: float) -> float:
    """The current-2017 ``mu_s_min`` that names the same mu_s texels as the
    original release's A does with ``mu_s_min_legacy``: equal A <=>
    mu_s_min = -(D - d_min) / (2 bottom)."""
    D = float(distance_to_top(bottom_m, mu_s_min_legacy, top_m))
    return -(D - (top_m - bottom_m)) / (2.0 * bottom_m)


def mu_s_of_unit(x: np.ndarray | float, A: float, bottom: float, top: float) -> np.ndarray:
    """Sun zenith cosine at unit coordinate x (2017 ``GetRMuMuSNuFromScatteringTextureUvwz``):
    dense around the horizon; d = d_min + min(a, A) (d_max - d_min), a = (A - x A) / (1 + x A)."""
    H = horizon_distance(bottom, top)
    d_min, d_max = top - bottom, H
    a = (A - x * A) / (1.0 + x * A)
    d = d_min + np.minimum(a, A) * (d_max - d_min)
    with np.errstate(divide="ignore", invalid="ignore"):
        mus = np.where(d > 0, (H ** 2 - d ** 2) / (2 * bottom * d), 1.0)
    return np.clip(mus, -1.0, 1.0)


def mu_s_unit(mu_s: np.ndarray | float, A: float, bottom: float, top: float) -> np.ndarray:
    """Unit coordinate of mu_s, the inverse of ``mu_s_of_unit`` (not clamped above 1)."""
    H = horizon_distance(bottom, top)
    d_min, d_max = top - bottom, H
    d = distance_to_top(bottom, np.clip(mu_s, -1, 1), top)
    a = (d - d_min) / (d_max - d_min)
    return np.maximum(1.0 - a / A, 0.0) / (1.0 + a)


def _mus_y_of(e_deg):
    """Inverse of e = 90 (c y + (1 - c) y |y|) (deg) for the "angle" mu_s map."""
    c = MU_S_ANGLE_C
    t = np.abs(np.asarray(e_deg, dtype=np.float64)) / 90.0
    y = (-c + np.sqrt(c * c + 4.0 * (1.0 - c) * t)) / (2.0 * (1.0 - c))
    return np.sign(e_deg) * y


#: "twilight" mu_s map: uniform cells of sun elevation over this band (deg), growing
#: linearly with the distance from it outside (growth lengths in deg, above and below).
TWILIGHT_BAND = (-12.0, 3.0)
TWILIGHT_GROWTH = (10.0, 3.0)


def _twilight_x(e: npt.ArrayLike, d0: float = 1.0) -> np.ndarray:
    """Continuous index coordinate (up to an offset) of sun elevation ``e`` (deg) for
    the base cell size ``d0`` (deg): x' = 1 / cell size(e)."""
    lo, hi = TWILIGHT_BAND
    a, b = TWILIGHT_GROWTH
    e = np.asarray(e, dtype=np.float64)
    mid = np.clip(e, lo, hi) - lo
    up = a * np.log1p(np.maximum(e - hi, 0.0) / a)
    down = b * np.log1p(np.maximum(lo - e, 0.0) / b)
    return (mid + up - down) / d0


def _twilight_d0(e_min: float, n: int) -> float:
    return float(_twilight_x(90.0) - _twilight_x(e_min)) / (n - 1)


def twilight_index(e: npt.ArrayLike, e_min: float, n: int) -> np.ndarray:
    """Node index (0..n-1) of sun elevation ``e`` (deg): ``n`` nodes from ``e_min`` to 90."""
    d0 = _twilight_d0(e_min, n)
    return _twilight_x(e, d0) - _twilight_x(e_min, d0)


def twilight_elevation(i: npt.ArrayLike, e_min: float, n: int) -> np.ndarray:
    """Inverse of ``twilight_index``: sun elevation (deg) at node index ``i``."""
    lo, hi = TWILIGHT_BAND
    a, b = TWILIGHT_GROWTH
    d0 = _twilight_d0(e_min, n)
    x = np.asarray(i, dtype=np.float64) * d0 + float(_twilight_x(e_min))   # d0 = 1 units
    span = hi - lo
    return np.where(x < 0, lo - b * np.expm1(-x / b),
                    np.where(x > span, hi + a * np.expm1((x - span) / a), lo + x))


# -- nu ----------------------------------------------------------------------------

def nu_unit(nu: npt.ArrayLike) -> np.ndarray:
    """Unit coordinate of the view-sun cosine, uniform (2017): (nu + 1) / 2."""
    return (np.asarray(nu) + 1.0) * 0.5


def nu_of_unit(x: np.ndarray | float) -> np.ndarray | float:
    """The view-sun cosine at unit coordinate x (2017): 2 x - 1."""
    return 2.0 * x - 1.0


def nu_range(mu: np.ndarray | float, mu_s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """(lowest, highest) view-sun cosine possible for view and sun zenith cosines mu, mu_s."""
    sq = np.sqrt(np.maximum((1 - mu * mu) * (1 - mu_s * mu_s), 0.0))
    return mu * mu_s - sq, mu * mu_s + sq


# -- irradiance (the 2017 irradiance texture) ---------------------------------------

def irradiance_r_mu_s(x_r: np.ndarray | float, x_mu_s: np.ndarray | float, bottom: float,
                      top: float) -> tuple[np.ndarray | float, np.ndarray | float]:
    """(r, mu_s) at unit coordinates (2017 ``GetRMuSFromIrradianceTextureUv``):
    x_r = (r - bottom) / (top - bottom), x_mu_s = (mu_s + 1) / 2."""
    return bottom + x_r * (top - bottom), 2.0 * x_mu_s - 1.0


def irradiance_unit(r: npt.ArrayLike, mu_s: npt.ArrayLike, bottom: float,
                    top: float) -> tuple[np.ndarray, np.ndarray]:
    """(x_r, x_mu_s) of (r, mu_s), the inverse of ``irradiance_r_mu_s``."""
    return (np.asarray(r, dtype=np.float64) - bottom) / (top - bottom), \
        np.asarray(mu_s, dtype=np.float64) * 0.5 + 0.5


@dataclass
class Grid:
    """The (r, mu, mu_s, nu) parameterisation of a table on a node grid.

    Node j of n sits at unit coordinate j / (n - 1). ``r_nodes`` may be a
    subset (a single camera altitude); the mapping of r is then the
    identity on that list.
    """
    bottom: float
    top: float
    n_r: int
    n_mu: int
    n_mu_s: int
    n_nu: int
    mu_s_min: float = DEFAULT_MU_S_MIN
    mu_map: str = "2017"
    nu_map: str = "2017"
    mu_s_map: str = "2017"

    def __post_init__(self):
        if self.mu_s_map not in MU_S_MAPS:
            raise ValueError(f"mu_s mapping {self.mu_s_map!r} is not one of {sorted(MU_S_MAPS)}")
        if self.mu_map not in MU_MAPS:
            raise ValueError(f"mu mapping {self.mu_map!r} is not one of {sorted(MU_MAPS)}")
        if self.nu_map not in NU_MAPS:
            raise ValueError(f"nu mapping {self.nu_map!r} is not one of {sorted(NU_MAPS)}")
        if self.n_mu % 2 or self.n_mu < 4:
            raise ValueError(f"mu resolution {self.n_mu} must be even and >= 4")
        for nm, v in (("r", self.n_r), ("mu_s", self.n_mu_s), ("nu", self.n_nu)):
            if v < 2:
                raise ValueError(f"{nm} resolution {v} must be >= 2")
        self.H = horizon_distance(self.bottom, self.top)
        self.half = self.n_mu // 2

    @classmethod
    def from_settings(cls, atm: Atmosphere, st: TableSettings) -> Grid:
        """The grid of a ``TableSettings`` for this atmosphere."""
        return cls(atm.bottom_radius_m, atm.top_radius_m, st.n_r, st.n_mu, st.n_mu_s, st.n_nu,
                   st.mu_s_min, st.mu_map, st.nu_map, st.mu_s_map)

    # -- r ----------------------------------------------------------------------
    def r_nodes(self) -> np.ndarray:
        return r_of_unit(np.linspace(0.0, 1.0, self.n_r), self.bottom, self.H)[0]

    def r_index(self, r: np.ndarray | float) -> np.ndarray:
        return unit_to_index(rho_of_r(r, self.bottom) / self.H, self.n_r)

    # -- mu ---------------------------------------------------------------------
    # Two mappings of each half of the mu axis to x in [0, 1] (x = 1 on the horizon):
    # "2017": ``scattering_mu``. Seen from the ground it puts few nodes
    #   overhead: with a 60 km atmosphere the first sky cell spans zenith
    #   angles 0-39 deg at 48 nodes per half.
    # "angle": the angle from the horizon direction, a = A (1 - x)^2, with A the
    #   half's angular range at r: the cell at the horizon spans A / (n - 1)^2,
    #   the one at the zenith (or nadir) about 2 A / (n - 1), for n nodes per half.
    def _horizon_angle(self, r):
        """Zenith angle of the horizon direction at radius r (rad), pi/2 on the ground."""
        return np.pi - np.arcsin(np.clip(self.bottom / np.maximum(r, self.bottom), -1.0, 1.0))

    def mu_nodes(self, r: np.ndarray) -> np.ndarray:
        """(n_r, n_mu) view zenith cosines; first half ground rays, second sky."""
        if self.mu_map == "angle":
            return self._mu_nodes_angle(r)
        r = np.asarray(r, dtype=np.float64)[:, None]
        mu = scattering_mu(r, rho_of_r(r, self.bottom), self.bottom, self.top, self.n_mu)
        # The nodes at x = 1 (j = 0 and j = n_mu - 1) sit exactly on the horizon,
        # where a ray is tangent to the ground; nudge every node to its own side
        # (a sky node classified as a ground ray would lose its whole path).
        return self._nudge(r[:, 0], mu)

    def _nudge(self, r, mu):
        """Move each half's nodes 1e-9 off the horizon onto their own side."""
        h = self.half
        hz = horizon_mu(r, self.bottom)
        eps = 1e-9
        mu[:, :h] = np.minimum(mu[:, :h], (hz - eps)[:, None])
        mu[:, h:] = np.maximum(mu[:, h:], (hz + eps)[:, None])
        return np.clip(mu, -1.0, 1.0)

    def _mu_nodes_angle(self, r):
        r = np.asarray(r, dtype=np.float64)
        th = self._horizon_angle(r)[:, None]
        h = self.half
        xg = (h - 1 - np.arange(h)) / (h - 1)            # ground half: j=0 horizon .. h-1 nadir
        xs = np.arange(h) / (h - 1)                      # sky half: zenith .. horizon
        mug = np.cos(th + (np.pi - th) * (1.0 - xg[None, :]) ** 2)
        mus = np.cos(th - th * (1.0 - xs[None, :]) ** 2)
        return self._nudge(r, np.concatenate([mug, mus], axis=1))

    def _mu_index_angle(self, r, mu, ground):
        th = self._horizon_angle(r)
        theta = np.arccos(np.clip(mu, -1.0, 1.0))
        h = self.half
        with np.errstate(divide="ignore", invalid="ignore"):
            ag = np.clip((theta - th) / (np.pi - th), 0.0, 1.0)
            as_ = np.clip((th - theta) / th, 0.0, 1.0)
        ig = (h - 1) * np.sqrt(ag)                       # 1 - x = sqrt(a / A)
        isk = h + (h - 1) * (1.0 - np.sqrt(as_))
        return np.where(ground, ig, isk)

    def mu_index(self, r: np.ndarray | float, mu: np.ndarray | float,
                 ground: npt.ArrayLike) -> np.ndarray:
        """Continuous index along the full mu axis, staying within the ray's half."""
        if self.mu_map == "angle":
            return self._mu_index_angle(r, mu, ground)
        xg, xs = scattering_mu_unit(r, mu, self.bottom, self.top)
        h = self.half
        ig = (h - 1) * (1.0 - np.clip(xg, 0.0, 1.0))
        isk = h + (h - 1) * np.clip(xs, 0.0, 1.0)
        return np.where(ground, ig, isk)

    def mu_cell(self, r: np.ndarray | float, mu: np.ndarray | float,
                ground: npt.ArrayLike | None = None
                ) -> tuple[npt.ArrayLike, np.ndarray, np.ndarray]:
        """(ground, lower mu node, fraction): the interpolation cell along the mu
        axis, kept inside the ray's half (never across the horizon)."""
        if ground is None:
            ground = (mu < 0.0) & (r * r * (mu * mu - 1.0) + self.bottom ** 2 >= 0.0)
        im = self.mu_index(r, mu, ground)
        h = self.half
        lo = np.where(ground, 0, h)
        hi = np.where(ground, h - 1, self.n_mu - 1)
        i_m = np.clip(np.floor(im), lo, hi - 1).astype(np.int64)
        return ground, i_m, np.clip(im - i_m, 0.0, 1.0)

    # -- mu_s -------------------------------------------------------------------
    # "2017": ``mu_s_of_unit`` (original release's A), dense around the horizon,
    #   but with 24 nodes a single cell spans sun elevations 40-90 deg.
    # "angle": sun elevation e = 90 deg (c y + (1 - c) y |y|), c = MU_S_ANGLE_C,
    #   y linear in x from y(e_min) to 1: cells grow from ~1.5 deg at the
    #   horizon to ~10 deg overhead (24 nodes, e_min = -30 deg).
    def _mus_y(self):
        return float(_mus_y_of(np.degrees(np.arcsin(np.clip(self.mu_s_min, -1.0, 1.0)))))

    def mu_s_nodes(self) -> np.ndarray:
        if self.mu_s_map == "twilight":
            e0 = np.degrees(np.arcsin(np.clip(self.mu_s_min, -1.0, 1.0)))
            nodes = np.sin(np.radians(twilight_elevation(np.arange(self.n_mu_s), e0,
                                                         self.n_mu_s)))
            nodes[-1] = 1.0
            return nodes
        if self.mu_s_map == "angle":
            y = np.linspace(self._mus_y(), 1.0, self.n_mu_s)
            c = MU_S_ANGLE_C
            e = np.radians(90.0 * (c * y + (1.0 - c) * y * np.abs(y)))
            nodes = np.sin(e)
            nodes[-1] = 1.0
            return nodes
        A = mu_s_A_legacy(self.bottom, self.top, self.mu_s_min)
        return mu_s_of_unit(np.linspace(0.0, 1.0, self.n_mu_s), A, self.bottom, self.top)

    def mu_s_index(self, mu_s: np.ndarray | float) -> np.ndarray:
        if self.mu_s_map == "twilight":
            e0 = np.degrees(np.arcsin(np.clip(self.mu_s_min, -1.0, 1.0)))
            e = np.degrees(np.arcsin(np.clip(mu_s, -1.0, 1.0)))
            return np.clip(twilight_index(e, e0, self.n_mu_s), 0.0, self.n_mu_s - 1)
        if self.mu_s_map == "angle":
            y = _mus_y_of(np.degrees(np.arcsin(np.clip(mu_s, -1.0, 1.0))))
            y0 = self._mus_y()
            return unit_to_index((y - y0) / (1.0 - y0), self.n_mu_s)
        A = mu_s_A_legacy(self.bottom, self.top, self.mu_s_min)
        return unit_to_index(mu_s_unit(mu_s, A, self.bottom, self.top), self.n_mu_s)

    # -- nu ---------------------------------------------------------------------
    # "2017": uniform in nu. "angle": view-sun angle gamma = 180 deg (1 - x)^2,
    # dense around the sun, where the aerosols' forward lobe makes the sky vary
    # fastest: at 16 nodes the cells span 0.8, 2.4, 4 ... deg from the sun and
    # 23 deg at the antisun (uniform nu: the first cell spans 0-30 deg).
    def nu_nodes(self) -> np.ndarray:
        if self.nu_map == "angle":
            nodes = np.cos(np.pi * (1.0 - np.linspace(0.0, 1.0, self.n_nu)) ** 2)
            nodes[0], nodes[-1] = -1.0, 1.0
            return nodes
        return np.linspace(-1.0, 1.0, self.n_nu)

    def nu_index(self, nu: np.ndarray | float) -> np.ndarray:
        if self.nu_map == "angle":
            x = 1.0 - np.sqrt(np.arccos(np.clip(nu, -1.0, 1.0)) / np.pi)
            return unit_to_index(x, self.n_nu)
        return unit_to_index(nu_unit(nu), self.n_nu)


# -- interpolation between sun-zenith nodes ---------------------------------------

def interp_mu_s(v: Sequence[npt.ArrayLike], f: np.ndarray | float,
                inner: npt.ArrayLike = True) -> np.ndarray:
    """Orders >= 2 between mu_s nodes k and k + 1 from the values ``v`` at nodes
    k - 1 .. k + 2: cubic Lagrange in log radiance on the node index (``f`` the
    fraction from node k), kept between the values at k and k + 1; where one
    of the four is not positive, or the stencil leaves the grid (``inner``
    False), ``blend_mu_s`` of the two. The sky's logarithm bends with the sun's
    elevation (it flattens as the sun rises), which a two-node geometric blend
    misses by up to 2 % half-way between 1.4 deg nodes (docs/bruneton_accuracy.md)."""
    vm, v0, v1, v2 = (np.asarray(x, dtype=np.float64) for x in v)
    f = np.asarray(f, dtype=np.float64)
    two = blend_mu_s(v0, v1, f)
    ok = np.asarray(inner) & (vm > 0) & (v0 > 0) & (v1 > 0) & (v2 > 0)
    if not np.any(ok):
        return two
    w = (-f * (f - 1) * (f - 2) / 6, (f + 1) * (f - 1) * (f - 2) / 2,
         -(f + 1) * f * (f - 2) / 2, (f + 1) * f * (f - 1) / 6)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        lg = sum(wi * np.log(np.where(ok, x, 1.0)) for wi, x in zip(w, (vm, v0, v1, v2),
                                                                   strict=True))
        cub = np.clip(np.exp(lg), np.minimum(v0, v1), np.maximum(v0, v1))
    return np.where(ok, cub, two)


def blend_mu_s(lo: npt.ArrayLike, hi: npt.ArrayLike, f: np.ndarray | float) -> np.ndarray:
    """Interpolate multiple scattering between two mu_s nodes: lo^(1-f) hi^f where
    both are positive (exact for a sky that falls exponentially with the sun's
    elevation, as in twilight), linear elsewhere (docs/bruneton_accuracy.md).

    Computed as lo (hi / lo)^f in one buffer: one logarithm instead of two (the
    gather of every order >= 2 calls this for each ray sample). Where that is not a
    positive finite number (a node not positive, or a ratio past the dtype's
    range), linearly, or from the two logarithms where both nodes are positive."""
    lo = np.asarray(lo)
    hi = np.asarray(hi)
    f = np.asarray(f, dtype=lo.dtype if lo.dtype.kind == "f" else np.float64)
    out = np.empty(np.broadcast_shapes(lo.shape, hi.shape, f.shape),
                   dtype=np.result_type(lo, hi, f))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        np.divide(hi, lo, out=out)
        np.log(out, out=out)
        np.multiply(out, f, out=out)
        np.exp(out, out=out)
        np.multiply(out, lo, out=out)
        if out.size == 0 or (out.min() > 0 and out.max() < np.inf):   # NaN fails both
            return out
        odd = out > 0
        odd &= out < np.inf
        np.logical_not(odd, out=odd)
        lin = hi - lo
        lin = lin * f
        lin += lo
        np.copyto(out, lin, where=odd)
        odd &= lo > 0
        odd &= hi > 0
        if odd.any():                        # both positive, the ratio out of range
            lo_o, hi_o, f_o = (np.broadcast_to(x, out.shape)[odd] for x in (lo, hi, f))
            out[odd] = np.exp((1 - f_o) * np.log(lo_o) + f_o * np.log(hi_o))
    return out
