"""Atmosphere description: planet, constituents, density profiles, spectra.

An ``Atmosphere`` is an immutable value. Models read it through
``coefficients(wavelengths_nm)`` which evaluates every spectral quantity once
on the grid a scene needs. Its ``content_hash()`` keys the on-disk caches of
precomputed tables.

Density profiles follow Bruneton's 2017 reference implementation
(``DensityProfileLayer``): altitude ``h`` (m) maps to
``clamp(exp_term * exp(exp_scale * h) + linear_term * h + constant_term, 0, 1)``
in up to two layers, the first one below ``width`` and the second above.

"Seed paper": [Lopes] in docs/references.md, the survey whose models
Skybake implements; its equations are cited as "seed eq. N".
"""
from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Collection
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import numpy.typing as npt

from . import phase as _phase
from . import spectra
from .quadrature import gauss_legendre

#: Allowed (Linke-Preetham) turbidity T = (tau_molecules + tau_aerosol) / tau_molecules
#: at the reference wavelength: 1 is a sky without aerosols. The one home of
#: this range (requests, presets, the command line and the add-on import it).
TURBIDITY_RANGE = (1.0, 64.0)

if TYPE_CHECKING:
    from .phase import PhaseFunction
    from .spectra import Spectrum


@dataclass(frozen=True)
class DensityLayer:
    """One layer of a Bruneton 2017 density profile (all lengths in m)."""
    width_m: float = 0.0
    exp_term: float = 0.0
    exp_scale_per_m: float = 0.0
    linear_per_m: float = 0.0
    constant: float = 0.0

    def __call__(self, h_m: np.ndarray | float) -> np.ndarray:
        h = np.asarray(h_m, dtype=np.float64)
        d = self.constant + self.linear_per_m * h
        if self.exp_term != 0.0:
            d = d + self.exp_term * np.exp(self.exp_scale_per_m * h)
        return np.clip(d, 0.0, 1.0)

    def spec(self) -> dict[str, float]:
        return {"width_m": self.width_m, "exp_term": self.exp_term,
                "exp_scale_per_m": self.exp_scale_per_m,
                "linear_per_m": self.linear_per_m, "constant": self.constant}


@dataclass(frozen=True)
class DensityProfile:
    """Relative density (0..1) against altitude, one or two layers.

    ``breaks_m`` lists altitudes where the profile has a kink (layer
    boundaries, tent corners), so that quadratures can split there.
    """
    layers: tuple
    breaks_m: tuple = ()
    scale_height_m: float | None = None   # set for pure exponentials

    def __call__(self, h_m: np.ndarray | float) -> np.ndarray:
        h = np.asarray(h_m, dtype=np.float64)
        if len(self.layers) == 1:
            return self.layers[0](h)
        lower, upper = self.layers[0], self.layers[1]
        return np.where(h < lower.width_m, lower(h), upper(h))

    def column_m(self, bottom_m: float, top_m: float, n: int = 64) -> float:
        """Vertical integral of the density from ``bottom_m`` to ``top_m``, in m.

        Gauss-Legendre on each interval between kinks, and on an exponential
        grid when a scale height is known: exact to ~1e-12 for these
        profiles (tested against the closed forms).
        """
        edges = [bottom_m] + [b for b in sorted(self.breaks_m) if bottom_m < b < top_m] + [top_m]
        x, w = gauss_legendre(n)
        total = 0.0
        for a, b in itertools.pairwise(edges):
            # Split long exponential spans into pieces of a few scale heights.
            H = self.scale_height_m
            pieces = 1 if not H else int(min(64, max(1, np.ceil((b - a) / (2.0 * H)))))
            for k in range(pieces):
                lo = a + (b - a) * k / pieces
                hi = a + (b - a) * (k + 1) / pieces
                hm, hr = 0.5 * (hi + lo), 0.5 * (hi - lo)
                total += hr * float(np.sum(w * self(hm + hr * x)))
        return total

    def spec(self) -> dict[str, Any]:
        return {"layers": [layer.spec() for layer in self.layers]}


def exponential_profile(scale_height_m: float) -> DensityProfile:
    """exp(-h / H): seed paper section 2.1, rho(h) = exp(-h / H_den)."""
    if not (np.isfinite(scale_height_m) and scale_height_m > 0):
        raise ValueError(f"scale height {scale_height_m!r} m must be > 0")
    return DensityProfile((DensityLayer(0.0, 1.0, -1.0 / scale_height_m, 0.0, 0.0),),
                          scale_height_m=float(scale_height_m))


def tent_profile(bottom_m: float, peak_m: float, top_m: float) -> DensityProfile:
    """Piecewise-linear tent: 0 below ``bottom_m``, 1 at ``peak_m``, 0 above ``top_m``.

    Bruneton 2017's ozone layer is tent(10 km, 25 km, 40 km).
    """
    if not (0 <= bottom_m < peak_m < top_m):
        raise ValueError(f"tent profile needs 0 <= bottom < peak < top, got "
                         f"{bottom_m}, {peak_m}, {top_m} m")
    up = 1.0 / (peak_m - bottom_m)
    down = 1.0 / (top_m - peak_m)
    lower = DensityLayer(peak_m, 0.0, 0.0, up, -bottom_m * up)
    upper = DensityLayer(0.0, 0.0, 0.0, -down, top_m * down)
    return DensityProfile((lower, upper), breaks_m=(bottom_m, peak_m, top_m))


def constant_profile(top_m: float) -> DensityProfile:
    """Density 1 below ``top_m`` and 0 above (Klassen 87's homogeneous layers)."""
    if not (top_m > 0):
        raise ValueError(f"constant profile top {top_m!r} m must be > 0")
    return DensityProfile((DensityLayer(top_m, 0.0, 0.0, 0.0, 1.0),
                           DensityLayer(0.0, 0.0, 0.0, 0.0, 0.0)), breaks_m=(top_m,))


@dataclass(frozen=True)
class StretchedExponentialProfile(DensityProfile):
    """exp(-coefficient (h / length_m)^exponent), h the altitude in m.

    Blender 5.0's Multiple Scattering sky uses it for air, with h in km:
    exp(-0.07771971 h^1.16364243) (intern/sky/source/sky_multiple_scattering.cpp,
    ``get_molecular_scattering_coefficient``). ``scale_height_m`` stays None
    (it promises a pure exponential); 0.001, 0.01, 0.1 and 1..10 times the 1/e
    altitude ``e_folding_m`` are declared as kinks so that quadratures resolve
    the profile (its derivative is singular at h = 0 for exponents above 1).
    """
    coefficient: float = 1.0
    exponent: float = 1.0
    length_m: float = 1000.0

    def __call__(self, h_m: np.ndarray | float) -> np.ndarray:
        h = np.maximum(np.asarray(h_m, dtype=np.float64), 0.0)
        return np.exp(-self.coefficient * (h / self.length_m) ** self.exponent)

    @property
    def e_folding_m(self) -> float:
        """Altitude (m) where the density is 1/e: length_m coefficient^(-1/exponent)."""
        return float(self.length_m * self.coefficient ** (-1.0 / self.exponent))

    def spec(self) -> dict[str, Any]:
        return {"type": "stretched-exponential", "coefficient": self.coefficient,
                "exponent": self.exponent, "length_m": self.length_m}


@dataclass(frozen=True)
class LogNormalProfile(DensityProfile):
    """Log-normal layer: (m/h) exp(-ln(h/m)^2 / (2 sigma^2)) scaled to a maximum of 1.

    m = ``median_m``; the maximum lies at h = m exp(-sigma^2). Blender 5.0's
    Multiple Scattering sky describes its ozone this way, h in km:
    exp(-(ln h - 3.22261)^2 x 5.55555555 - ln h), i.e. m = exp(3.22261) km,
    sigma = 0.3 (``get_molecular_absorption_coefficient``).
    """
    median_m: float = 25_000.0
    sigma: float = 0.3

    def __call__(self, h_m: np.ndarray | float) -> np.ndarray:
        h = np.asarray(h_m, dtype=np.float64)
        x = np.log(np.maximum(h, 1e-3) / self.median_m)
        # log of the profile minus log of its maximum, 0 at x = -sigma^2
        return np.exp(-(x + self.sigma ** 2) ** 2 / (2.0 * self.sigma ** 2))

    def spec(self) -> dict[str, Any]:
        return {"type": "log-normal", "median_m": self.median_m, "sigma": self.sigma}


def stretched_exponential_profile(coefficient: float, exponent: float,
                                  length_m: float = 1000.0) -> StretchedExponentialProfile:
    """exp(-coefficient (h / length_m)^exponent); see :class:`StretchedExponentialProfile`."""
    for name, v in (("coefficient", coefficient), ("exponent", exponent),
                    ("length_m", length_m)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"stretched exponential profile: {name} = {v!r} must be > 0")
    H = length_m * coefficient ** (-1.0 / exponent)
    kinks = (1e-3, 1e-2, 0.1) + tuple(float(k) for k in range(1, 11))
    return StretchedExponentialProfile(layers=(), breaks_m=tuple(k * H for k in kinks),
                                       coefficient=float(coefficient),
                                       exponent=float(exponent), length_m=float(length_m))


def log_normal_profile(median_m: float, sigma: float) -> LogNormalProfile:
    """Log-normal layer of median ``median_m`` and log-width ``sigma``; see
    :class:`LogNormalProfile`. Kinks are declared at the maximum and at
    e^(+-2 sigma) around the median, so that quadratures resolve the layer."""
    if not (np.isfinite(median_m) and median_m > 0):
        raise ValueError(f"log-normal profile: median_m = {median_m!r} must be > 0")
    if not (np.isfinite(sigma) and 0 < sigma <= 3):
        raise ValueError(f"log-normal profile: sigma = {sigma!r} must be in (0, 3]")
    breaks = tuple(float(median_m * np.exp(k)) for k in (-2 * sigma, -sigma * sigma, 2 * sigma))
    return LogNormalProfile(layers=(), breaks_m=breaks, median_m=float(median_m),
                            sigma=float(sigma))


@dataclass(frozen=True)
class Constituent:
    """One kind of particle: density profile, spectra at density 1, phase.

    ``scattering`` and ``absorption`` are callables of wavelength (nm)
    returning m^-1 at relative density 1. ``kind`` is one of
    ``molecules``, ``aerosol``, ``absorber``: turbidity scales aerosols
    against molecules.
    """
    name: str
    kind: str
    density: DensityProfile
    scattering: Spectrum
    absorption: Spectrum
    phase: PhaseFunction | None

    def spec(self) -> dict[str, Any]:
        return {"name": self.name, "kind": self.kind, "density": self.density.spec(),
                "scattering": self.scattering.spec(), "absorption": self.absorption.spec(),
                "phase": self.phase.spec() if self.phase is not None else None}

    def scaled(self, factor: float) -> Constituent:
        """Same constituent with ``factor`` times the particle amount."""
        return replace(self, scattering=spectra.Scaled(self.scattering, factor),
                       absorption=spectra.Scaled(self.absorption, factor))


@dataclass(frozen=True)
class Coefficients:
    """Spectral coefficients of an atmosphere on one wavelength grid.

    ``scattering`` and ``absorption`` are (C, W) arrays in m^-1 at relative
    density 1, one row per constituent, in ``Atmosphere.constituents`` order.
    """
    wavelengths_nm: np.ndarray
    scattering: np.ndarray
    absorption: np.ndarray
    solar_irradiance: np.ndarray   # (W,) W m^-2 nm^-1 at top of atmosphere
    ground_albedo: np.ndarray      # (W,)

    @property
    def extinction(self) -> np.ndarray:
        return self.scattering + self.absorption


@dataclass(frozen=True)
class Atmosphere:
    """A planet's atmosphere (SI units).

    Attributes: ``bottom_radius_m`` (planet), ``top_radius_m`` (top of the
    atmosphere), ``constituents``, ``ground_albedo`` and ``solar_irradiance``
    (spectra of wavelength in nm; irradiance in W m^-2 nm^-1 at the top of the
    atmosphere, normal to the sun), ``sun_angular_radius_rad``.
    """
    name: str
    bottom_radius_m: float
    top_radius_m: float
    constituents: tuple[Constituent, ...]
    ground_albedo: Spectrum
    solar_irradiance: Spectrum
    sun_angular_radius_rad: float = np.radians(0.545) / 2.0
    description: str = ""
    sources: tuple = ()
    turbidity_reference_nm: float = 550.0
    _hash: list = field(default_factory=list, repr=False, compare=False)

    def __post_init__(self):
        if not (0 < self.bottom_radius_m < self.top_radius_m):
            raise ValueError(f"need 0 < bottom_radius_m < top_radius_m, got "
                             f"{self.bottom_radius_m} and {self.top_radius_m}")
        names = [c.name for c in self.constituents]
        if len(set(names)) != len(names):
            raise ValueError(f"constituent names must be unique, got {names}")

    # -- geometry -------------------------------------------------------------
    @property
    def thickness_m(self) -> float:
        return self.top_radius_m - self.bottom_radius_m

    # -- spectral evaluation --------------------------------------------------
    def coefficients(self, wavelengths_nm: npt.ArrayLike) -> Coefficients:
        wl = spectra.check_wavelengths(wavelengths_nm)
        C = len(self.constituents)
        sca = np.zeros((C, wl.size))
        ab = np.zeros((C, wl.size))
        for i, c in enumerate(self.constituents):
            sca[i] = c.scattering(wl)
            ab[i] = c.absorption(wl)
        return Coefficients(wl, sca, ab, np.asarray(self.solar_irradiance(wl), float),
                            np.asarray(self.ground_albedo(wl), float))

    def densities(self, h_m: np.ndarray | float) -> np.ndarray:
        """Relative densities (C, ...) of every constituent at altitudes ``h_m``."""
        h = np.asarray(h_m, dtype=np.float64)
        return np.stack([c.density(h) for c in self.constituents]) if self.constituents \
            else np.zeros((0,) + h.shape)

    def extinction(self, h_m: np.ndarray | float, wavelengths_nm: npt.ArrayLike) -> np.ndarray:
        """Total extinction coefficient (..., W) at altitudes ``h_m``, m^-1."""
        co = self.coefficients(wavelengths_nm)
        rho = self.densities(h_m)
        return np.tensordot(np.moveaxis(rho, 0, -1), co.extinction, axes=(-1, 0))

    def vertical_optical_depth(self, wavelengths_nm: npt.ArrayLike, bottom_m: float = 0.0,
                               kinds: Collection[str] | None = None,
                               names: Collection[str] | None = None) -> np.ndarray:
        """Extinction optical depth (W,) of a vertical path from ``bottom_m`` to the top.

        ``kinds``/``names`` select constituents (default: all).
        """
        co = self.coefficients(wavelengths_nm)
        tau = np.zeros(co.wavelengths_nm.size)
        for i, c in enumerate(self.constituents):
            if kinds is not None and c.kind not in kinds:
                continue
            if names is not None and c.name not in names:
                continue
            tau += c.density.column_m(bottom_m, self.thickness_m) * co.extinction[i]
        return tau

    # -- derived atmospheres --------------------------------------------------
    def turbidity(self) -> float:
        """Preetham 99 turbidity T = (tau_molecules + tau_haze) / tau_molecules.

        Optical depths are vertical, from the ground, extinction, at
        ``turbidity_reference_nm`` (550 nm).
        """
        wl = [self.turbidity_reference_nm]
        tm = self.vertical_optical_depth(wl, kinds=("molecules",))[0]
        ta = self.vertical_optical_depth(wl, kinds=("aerosol",))[0]
        if tm <= 0:
            raise ValueError(f"atmosphere {self.name!r} has no molecules: turbidity is undefined")
        return float((tm + ta) / tm)

    def with_turbidity(self, turbidity: float) -> Atmosphere:
        """Scale the aerosols so that ``turbidity()`` equals ``turbidity``.

        One definition for every model: the panel's turbidity slider means
        the same aerosol optical depth whatever model renders it.
        """
        T = float(turbidity)
        lo, hi = TURBIDITY_RANGE
        if not (np.isfinite(T) and lo <= T <= hi):
            raise ValueError(f"turbidity {turbidity!r} is outside the allowed range "
                             f"{lo:g}-{hi:g}")
        wl = [self.turbidity_reference_nm]
        tm = self.vertical_optical_depth(wl, kinds=("molecules",))[0]
        ta = self.vertical_optical_depth(wl, kinds=("aerosol",))[0]
        if tm <= 0:
            raise ValueError(f"atmosphere {self.name!r} has no molecules: turbidity is undefined")
        want = (T - 1.0) * tm
        if ta <= 0:
            if want == 0:
                return self
            raise ValueError(f"atmosphere {self.name!r} has no aerosol constituent to "
                             f"reach turbidity {T:g}")
        return self.with_scaled(kinds=("aerosol",), factor=want / ta)

    def with_scaled(self, factor: float, kinds: Collection[str] | None = None,
                    names: Collection[str] | None = None) -> Atmosphere:
        """Multiply the amount of the selected constituents by ``factor`` (>= 0)."""
        if not (np.isfinite(factor) and factor >= 0):
            raise ValueError(f"density scale {factor!r} must be a finite number >= 0")
        cs = tuple(c.scaled(factor) if ((kinds is None or c.kind in kinds) and
                                        (names is None or c.name in names)) else c
                   for c in self.constituents)
        return replace(self, constituents=cs, _hash=[])

    def without(self, kinds: Collection[str] | None = None,
                names: Collection[str] | None = None) -> Atmosphere:
        """Drop the selected constituents."""
        cs = tuple(c for c in self.constituents
                   if not ((kinds is None or c.kind in kinds)
                           and (names is None or c.name in names)))
        return replace(self, constituents=cs, _hash=[])

    def with_ground_albedo(self, albedo: Spectrum | float) -> Atmosphere:
        if np.isscalar(albedo):
            a = float(cast(float, albedo))
            if not (0.0 <= a <= 1.0):
                raise ValueError(f"ground albedo {albedo!r} is outside the allowed range 0-1")
            return replace(self, ground_albedo=spectra.Constant(a), _hash=[])
        return replace(self, ground_albedo=cast("Spectrum", albedo), _hash=[])

    def with_solar_irradiance(self, spectrum: Spectrum) -> Atmosphere:
        return replace(self, solar_irradiance=spectrum, _hash=[])

    # -- identity -------------------------------------------------------------
    def spec(self) -> dict:
        return {"bottom_radius_m": self.bottom_radius_m, "top_radius_m": self.top_radius_m,
                "constituents": [c.spec() for c in self.constituents],
                "ground_albedo": self.ground_albedo.spec(),
                "solar_irradiance": self.solar_irradiance.spec(),
                "sun_angular_radius_rad": self.sun_angular_radius_rad}

    def content_hash(self) -> str:
        """SHA-256 (hex, 16 chars) of everything that changes the physics."""
        if not self._hash:
            blob = json.dumps(self.spec(), sort_keys=True, default=float).encode()
            self._hash.append(hashlib.sha256(blob).hexdigest()[:16])
        return self._hash[0]

    def phase_functions(self) -> list[PhaseFunction | None]:
        return [c.phase for c in self.constituents]


def make_constituent(name: str, kind: str, density: DensityProfile,
                     scattering: Spectrum | None = None, absorption: Spectrum | None = None,
                     phase: PhaseFunction | None = None) -> Constituent:
    """Convenience constructor with zero spectra for missing parts."""
    zero = spectra.Constant(0.0)
    return Constituent(name, kind, density, scattering or zero, absorption or zero, phase)


__all__ = ["Atmosphere", "Coefficients", "Constituent", "DensityLayer", "DensityProfile",
           "LogNormalProfile", "StretchedExponentialProfile", "constant_profile",
           "exponential_profile", "log_normal_profile", "stretched_exponential_profile",
           "tent_profile", "make_constituent", "_phase"]
