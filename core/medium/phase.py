"""Phase functions, normalised so that their integral over the sphere is 1 (sr^-1).

Arguments are ``cos_theta``, the cosine of the scattering angle between the
propagation direction of the incoming light and the scattered direction
(forward scattering at ``cos_theta = 1``).

"Seed paper": [Lopes] in docs/references.md, the survey whose models
Skybake implements; its equations are cited as "seed eq. N".
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from .quadrature import gauss_legendre

_INV_4PI = 1.0 / (4.0 * np.pi)


class PhaseFunction(Protocol):
    """What a constituent's phase function provides: values (sr^-1) at the cosines
    of the scattering angle, its asymmetry parameter and its preset spec."""

    def __call__(self, cos_theta: npt.ArrayLike) -> np.ndarray: ...

    @property
    def asymmetry(self) -> float: ...

    def spec(self) -> dict[str, Any]: ...


@dataclass(frozen=True)
class Rayleigh:
    """Rayleigh phase function, seed paper eq. 2: 3/(16 pi) (1 + cos^2)."""

    def __call__(self, cos_theta: npt.ArrayLike) -> np.ndarray:
        c = np.asarray(cos_theta, dtype=np.float64)
        return 3.0 / (16.0 * np.pi) * (1.0 + c * c)

    @property
    def asymmetry(self) -> float:
        """Mean cosine <cos theta> of the phase function (0 for Rayleigh)."""
        return 0.0

    def spec(self) -> dict[str, Any]:
        return {"type": "rayleigh"}


def _check_g(g):
    if not (np.isfinite(g) and -1.0 < g < 1.0):
        raise ValueError(f"phase function g = {g!r} is outside the allowed range (-1, 1)")


def _peak_denominator(g: float, cos_theta) -> np.ndarray:
    """1 + g^2 - 2 g cos as (1 - g)^2 + 2 g (1 - cos): no cancellation for g and cos near 1."""
    c = np.asarray(cos_theta, dtype=np.float64)
    return (1.0 - g) ** 2 + 2.0 * g * (1.0 - c)


@dataclass(frozen=True)
class HenyeyGreenstein:
    """Henyey-Greenstein (1941) phase function, seed paper eq. 3.

    ``(1 - g^2) / (4 pi (1 + g^2 - 2 g cos)^{3/2})``. The denominator is
    evaluated as ``(1 - g)^2 + 2 g (1 - cos)`` which stays accurate for g
    near 1 and cos near 1 (no cancellation), where the peak reaches
    ``(1 + g) / (4 pi (1 - g)^2)``.
    """
    g: float

    def __post_init__(self):
        _check_g(self.g)

    def __call__(self, cos_theta: npt.ArrayLike) -> np.ndarray:
        d = _peak_denominator(self.g, cos_theta)
        return _INV_4PI * (1.0 - self.g ** 2) / (d * np.sqrt(d))

    @property
    def asymmetry(self) -> float:
        return self.g

    def spec(self) -> dict[str, Any]:
        return {"type": "henyey-greenstein", "g": self.g}


@dataclass(frozen=True)
class CornetteShanks:
    """Cornette & Shanks (1992) phase function, as used by Bruneton 2017.

    ``3/(8 pi) (1 - g^2)/(2 + g^2) (1 + cos^2)/(1 + g^2 - 2 g cos)^{3/2}``.
    Its mean cosine is not g; ``asymmetry`` gives the true
    value, computed by quadrature.
    """
    g: float

    def __post_init__(self):
        _check_g(self.g)

    def __call__(self, cos_theta: npt.ArrayLike) -> np.ndarray:
        c = np.asarray(cos_theta, dtype=np.float64)
        g = self.g
        d = _peak_denominator(g, c)
        k = 3.0 / (8.0 * np.pi) * (1.0 - g * g) / (2.0 + g * g)
        return k * (1.0 + c * c) / (d * np.sqrt(d))

    @property
    def asymmetry(self) -> float:
        mu, w = gauss_legendre_peaked(self.g, 256)
        return float(2.0 * np.pi * np.sum(w * mu * self(mu)))

    def spec(self) -> dict[str, Any]:
        return {"type": "cornette-shanks", "g": self.g}


def gauss_legendre_peaked(g: float, n: int, lower: float = -1.0) -> tuple[np.ndarray, np.ndarray]:
    """Quadrature nodes/weights on mu in [lower, 1] that resolve a forward peak.

    Substitutes mu = 1 - (1-g)^2 ... via a geometric map so that the nodes
    cluster near mu = 1 with the peak width (1 - g); plain Gauss-Legendre,
    exact for polynomials, when g < 0.5. Returns ``(mu, w)`` with sum(w) =
    1 - lower (2 on [-1, 1]).
    """
    x, w = gauss_legendre(n)
    g = max(float(g), 0.0)
    if g < 0.5:
        if lower == -1.0:
            return x.copy(), w.copy()
        return lower + (1.0 - lower) * 0.5 * (x + 1.0), w * (1.0 - lower) * 0.5
    # t in [0, 1] -> s = log(1 - mu + eps) uniform: dense near mu = 1.
    eps = max((1.0 - g) ** 2, 1e-12)
    a, b = np.log(eps), np.log(1.0 - lower + eps)
    t = 0.5 * (x + 1.0)
    s = a + (b - a) * t
    one_minus_mu = np.exp(s) - eps
    mu = 1.0 - one_minus_mu
    jac = np.exp(s) * (b - a) * 0.5
    return mu, w * jac


def from_spec(spec: dict) -> PhaseFunction:
    """Build a phase function from its preset dictionary."""
    kind = spec.get("type")
    if kind == "rayleigh":
        return Rayleigh()
    if kind in ("henyey-greenstein", "hg"):
        return HenyeyGreenstein(float(spec["g"]))
    if kind in ("cornette-shanks", "cs"):
        return CornetteShanks(float(spec["g"]))
    raise ValueError(f"phase type {kind!r} is unknown; allowed: rayleigh, "
                     "henyey-greenstein, cornette-shanks")
