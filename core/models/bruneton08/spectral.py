"""Orders >= 2 at fewer wavelengths than single scattering, read back at all of them.

Multiple scattering is spectrally smooth: light that has scattered twice or
more has been averaged over many paths. The orders >= 2 tables (and their
irradiance) are computed at K of the W wavelengths, and at every wavelength
log(table) is the least-squares combination of a few smooth functions of
wavelength fitted, per texel, through the K computed ones (``expand``). The
functions are 1, x, x^2, x^3 with x = ln(lambda / 550 nm) -- power laws and
their bending, which is how Rayleigh and aerosol optical depths vary -- and,
for each absorbing constituent, its absorption spectrum and that times x
(ozone's Chappuis band is not a power law). Measured against all W computed
(docs/bench_bruneton.md): 7 of the default 12 wavelengths put the full
radiance within 0.01-0.08 % for the sun above 10 deg (earth-hazy), 0.3-0.5 %
at -4 to -8 deg, where the model's own error is 1-8 %.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...medium.atmosphere import Atmosphere

__all__ = ["basis", "choose", "expand", "expansion_matrix"]

#: Relative singular value below which a basis function is dropped as redundant.
RANK_TOL = 1e-6


def basis(atm: Atmosphere, wavelengths_nm: np.ndarray) -> np.ndarray:
    """The smooth functions (W, F) of wavelength ``expand`` fits, redundant ones dropped
    (an absorber whose spectrum is a power law adds nothing to the powers of x)."""
    wl = np.asarray(wavelengths_nm, dtype=np.float64)
    x = np.log(wl / 550.0)
    cols = [np.ones_like(x), x, x * x, x ** 3]
    co = atm.coefficients(wl)
    for a in co.absorption:
        if np.ptp(a) > 0:
            a = a / np.max(np.abs(a))
            cols += [a, a * x]
    B = np.stack(cols, axis=1)
    # keep an independent set: greedy on the singular values of the columns so far
    keep: list[int] = []
    for j in range(B.shape[1]):
        if np.linalg.norm(B[:, j]) == 0.0:          # e.g. x itself on a grid of 550 nm only
            continue
        trial = B[:, keep + [j]]
        s = np.linalg.svd(trial / np.linalg.norm(trial, axis=0), compute_uv=False)
        if s[-1] > RANK_TOL * s[0]:
            keep.append(j)
    return B[:, keep]


def choose(n_wavelengths: int, n_functions: int, at_most: int) -> np.ndarray | None:
    """Indices of the wavelengths to compute orders >= 2 at: ``at_most`` spread evenly,
    both ends included, never fewer than the functions + 1 (a least-squares fit with
    one to spare); None where that is all of them."""
    k = max(int(at_most), n_functions + 1)
    if k >= n_wavelengths:
        return None
    return np.unique(np.round(np.linspace(0, n_wavelengths - 1, k)).astype(int))


def expansion_matrix(B: np.ndarray, index: np.ndarray) -> np.ndarray:
    """(W, K): log values at the wavelengths ``index`` -> their least-squares fit by
    the functions ``B`` (W, F) at all W wavelengths."""
    return B @ np.linalg.pinv(B[index])


def expand(table: np.ndarray, B: np.ndarray, index: np.ndarray,
           rows: Sequence[int] | None = None) -> np.ndarray:
    """``table`` (..., K) at the wavelengths ``index`` -> (..., W) at all of them: per
    texel, log(table) fitted by least squares with the functions ``B`` (W, F).
    NaN (texels not computed) stays NaN; values are floored at 1e-30 of the
    largest before the logarithm. ``rows``: the indices along the first axis
    that were computed; the others are all NaN and are not expanded. The fit
    goes one index of the first axis at a time, so that its float64
    temporaries are a row's, not the table's (a hazy table at every altitude:
    about 0.4 GiB of them at once)."""
    keep = list(range(table.shape[0])) if rows is None else sorted(set(rows))
    out = np.full(table.shape[:-1] + (B.shape[0],), np.nan, dtype=table.dtype)
    if not keep:
        return out
    kept = table if rows is None else table[keep]
    floor = 1e-30 * max(float(np.nanmax(kept)) if kept.size else 0.0, 1e-300)
    Mt = expansion_matrix(B, index).T
    with np.errstate(invalid="ignore"):
        for a in keep:
            t = np.asarray(table[a], dtype=np.float64)
            out[a] = np.exp(np.log(np.maximum(t, floor)) @ Mt)
    return out
