"""The precomputation: every table, phase by phase.

The phases and their order are those of [Bruneton17] (2017, ``model.cc``,
``Model::Precompute``, running the ``Compute*Texture`` functions of
functions.glsl) and of Algorithm 4.1 of [Bruneton08]:

1. ``compute_transmittance`` (Algorithm 4.1 line 1, eq. 5);
2. ``compute_direct_irradiance`` (line 2);
3. ``compute_single_scattering`` (line 3, eq. 7);
4. for each order n >= 2 (``successive_orders``, lines 6-11):
   ``compute_scattering_density`` (line 7, eq. 9) with the indirect
   irradiance of order n - 1 (line 8), ``compute_multiple_scattering``
   (line 9, eq. 10); after the last order ``compute_indirect_irradiance``
   and ``add_geometric_tail``.

Radiance per unit solar irradiance (E_sun = 1), lengths in m.
"""
from __future__ import annotations

import functools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from . import spectral
from .irradiance import direct_irradiance, ground_irradiance_function, indirect_irradiance
from .mappings import Grid
from .multiple import (
    FieldSampler,
    GatherPlan,
    GroundSampler,
    density_operators,
    gather,
    gather_weights,
    mu_j_nodes,
)
from .parallel import for_each
from .single import RaySamples, final_single_table, phase_groups, single_scattering_table
from .tables import Tables, TableSettings, multiple_r_nodes
from .transmittance import OpticalDepthTable

if TYPE_CHECKING:
    from ...medium.atmosphere import Atmosphere, Coefficients
    from ...medium.phase import PhaseFunction


def compute_transmittance(atm: Atmosphere, extinction: np.ndarray,
                          st: TableSettings) -> OpticalDepthTable:
    """The optical-depth table (2017 ``ComputeTransmittanceToTopAtmosphereBoundaryTexture``;
    2008 eq. 5, Algorithm 4.1 line 1)."""
    return OpticalDepthTable(atm, extinction, st.transmittance_r, st.transmittance_mu)


def compute_direct_irradiance(depth: OpticalDepthTable,
                              sun_angular_radius: float) -> Callable[[np.ndarray], np.ndarray]:
    """mu_s -> direct solar irradiance on the ground (..., W) per unit E_sun, the
    light the ground reflects into order 2 (2017 ``ComputeDirectIrradianceTexture``;
    2008 E[L0], Algorithm 4.1 line 2)."""
    return functools.partial(direct_irradiance, depth, sun_angular_radius=sun_angular_radius)


def compute_single_scattering(atm: Atmosphere, co: Coefficients, group_idx: Sequence[Sequence[int]],
                              depth: OpticalDepthTable, mgrid: Grid, fgrid: Grid, st: TableSettings,
                              mst: TableSettings, altitudes_m: Sequence[float] | None,
                              need_multiple: bool,
                              timings: dict[str, float],
                              multiple_at: tuple[Coefficients, OpticalDepthTable] | None = None
                              ) -> tuple[np.ndarray | None, RaySamples | None,
                                         np.ndarray | Callable[[], np.ndarray],
                                         np.ndarray | None]:
    """Single scattering (2017 ``ComputeSingleScatteringTexture``; 2008 eq. 7,
    Algorithm 4.1 line 3), on up to two grids.

    Returns (single_m, geo, single_f, r_values): float32 single scattering on
    the orders >= 2 grid with its ray geometry (the input of order 2; None
    when not needed), the final table on the settings' grid (at the radii
    ``r_values`` only with ``altitudes_m``; the same table when both grids
    are the same; at every r node, a function that computes it when called,
    for ``Tables.single_pending``). ``multiple_at``: the coefficients and optical depths of the
    wavelengths orders >= 2 are computed at, where they are fewer (``spectral``).
    """
    ext, sca = co.extinction, co.scattering
    co_m, depth_m = multiple_at if multiple_at is not None else (co, depth)
    dt = np.dtype(st.dtype)
    same = (mst is st) and altitudes_m is None and multiple_at is None
    single_m: np.ndarray | None = None
    geo: RaySamples | None = None
    r_values: np.ndarray | None = None
    t0 = time.perf_counter()
    if need_multiple or same:
        single_m, geo = single_scattering_table(atm, mgrid, mgrid.r_nodes(), depth_m,
                                                co_m.extinction, co_m.scattering, group_idx,
                                                mst.ray_samples, np.float32,
                                                sun_disc=mst.sun_disc)
    timings["single_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    single_f: np.ndarray | Callable[[], np.ndarray]
    if altitudes_m is not None:
        r_values = np.unique(atm.bottom_radius_m + np.asarray(altitudes_m, float))
        single_f, _ = single_scattering_table(atm, fgrid, r_values, depth, ext, sca, group_idx,
                                              st.ray_samples, dt, sun_disc=st.sun_disc)
    elif not same:
        single_f = final_single_table(atm, co, group_idx, depth, fgrid, st)
    else:
        assert single_m is not None                      # computed above when same
        single_f = single_m.astype(dt)
    if not callable(single_f):
        timings["single_final_s"] = time.perf_counter() - t0
    return single_m, geo, single_f, r_values


#: Nodes of J's mu axis per node of the orders >= 2 grid's mu axis.
MU_J_PER_MU = 0.5


@dataclass
class Orders:
    """What every order >= 2 shares: the orders >= 2 grid and its r nodes, the
    density operators (one per mu_s node), J's mu axis, the gather plan and weights."""
    depth: OpticalDepthTable
    albedo: np.ndarray
    phases: list
    mgrid: Grid
    m_r: np.ndarray
    ops: list
    n_muj: int
    gplan: GatherPlan
    tview32: np.ndarray
    fields: list[FieldSampler]           # per mu_s node: the field at the operator's sources
    grounds: list[GroundSampler]         # per mu_s node: the ground's light towards them


def prepare_orders(atm: Atmosphere, co: Coefficients, depth: OpticalDepthTable, mgrid: Grid,
                   mst: TableSettings, groups: Sequence[tuple[PhaseFunction, list[int]]],
                   geo: tuple[np.ndarray, ...], timings: dict[str, float]) -> Orders:
    """Density operators and gather plan of the orders >= 2 (shared by every order)."""
    phases = [g[0] for g in groups]
    group_idx = [g[1] for g in groups]
    peak_g = max([getattr(p, "g", 0.0) for p in phases] + [0.0])
    n_muj = max(int(round(mst.n_mu * MU_J_PER_MU)), 16)
    mu_j = mu_j_nodes(n_muj)
    t0 = time.perf_counter()
    ops = density_operators(mu_j, mgrid, phases, mst.density_theta, mst.density_phi, peak_g)
    timings["operator_s"] = time.perf_counter() - t0
    m_r = mgrid.r_nodes()
    mus_n = mgrid.mu_s_nodes()
    fields = [FieldSampler(mgrid, m_r, k, op.src_mu, op.src_nu, phases) for k, op in enumerate(ops)]
    grounds = [GroundSampler(depth, co.ground_albedo, m_r, op.src_mu, op.src_nu, mus_n[k], mgrid)
               for k, op in enumerate(ops)]
    return Orders(depth=depth, albedo=co.ground_albedo, phases=phases, mgrid=mgrid, m_r=m_r,
                  ops=ops, n_muj=n_muj,
                  gplan=GatherPlan(mu_j, mgrid, m_r, geo, mgrid.n_mu_s, mgrid.n_nu),
                  tview32=gather_weights(atm, co.scattering, group_idx, geo),
                  fields=fields, grounds=grounds)


def compute_scattering_density(o: Orders, prev: np.ndarray,
                               E_ground: Callable[[np.ndarray], np.ndarray]
                               ) -> tuple[np.ndarray, np.ndarray]:
    """J_n from the previous order's radiance ``prev`` and ground irradiance
    ``E_ground(mu_s)`` (2017 ``ComputeScatteringDensityTexture``; 2008 eq. 9,
    Algorithm 4.1 line 7), and the sky irradiance of ``prev`` (2017
    ``ComputeIndirectIrradianceTexture``, line 8), which integrates the same
    incident field.

    Returns J (R, MU_j, MUS, NU, G * W) float32, per phase group without its
    scattering coefficient, and the irradiance (R, MUS, W).
    """
    mg, G_ = o.mgrid, len(o.phases)
    R_, MUS_, NU_ = mg.n_r, mg.n_mu_s, mg.n_nu
    W = o.albedo.shape[0]
    J = np.zeros((R_, o.n_muj, MUS_, NU_, G_ * W), dtype=np.float32)
    E_new = np.zeros((R_, MUS_, W))

    def density(k):
        op = o.ops[k]
        Lsky = o.fields[k](prev)                                             # (R, S, W)
        Ls = Lsky + o.grounds[k](E_ground)
        S_ = Ls.shape[1]
        Lm = np.ascontiguousarray(Ls.transpose(1, 0, 2), dtype=np.float32).reshape(S_, R_ * W)
        for g in range(G_):
            Jg = (op.K[g] @ Lm).reshape(o.n_muj * NU_, R_, W).transpose(1, 0, 2)
            J[:, :, k, :, g * W:(g + 1) * W] = Jg.reshape(R_, o.n_muj, NU_, W)
        # sky irradiance from the previous order's light (upper hemisphere only)
        E_new[:, k] = indirect_irradiance(op.up_w, Lsky)

    for_each(density, range(MUS_))
    return J, E_new


def compute_indirect_irradiance(o: Orders, table: np.ndarray) -> np.ndarray:
    """Sky irradiance (R, MUS, W) from the radiance of ``table`` (2017
    ``ComputeIndirectIrradianceTexture``; 2008 E[S_n], Algorithm 4.1 line 8)."""
    E = np.zeros((o.mgrid.n_r, o.mgrid.n_mu_s, o.albedo.shape[0]))
    for k, op in enumerate(o.ops):
        E[:, k] = indirect_irradiance(op.up_w, o.fields[k](table))
    return E


def compute_multiple_scattering(o: Orders, J: np.ndarray,
                                slices: Sequence[int] | None = None) -> np.ndarray:
    """S_n (R, MU, MUS, NU, W) float32 from J_n (2017 ``ComputeMultipleScatteringTexture``;
    2008 eq. 10, Algorithm 4.1 line 9), at the r nodes ``slices`` only if given
    (NaN elsewhere). The gather runs in float32, which halves its memory
    traffic (its cost). Orders are summed in float32 too (rounding 1e-7 after 16
    orders); float64 doubled a hazy precompute's peak memory."""
    return gather(J, o.gplan, o.tview32, np.float32, groups=len(o.phases),
                  slices=slices)


def add_geometric_tail(multiple: np.ndarray, irradiance: np.ndarray, last: np.ndarray,
                       E_last: np.ndarray, last_ratio: float,
                       timings: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """Add the orders beyond the last one computed: each is q times the previous
    (q -> the spectral radius of the scattering operator), so their sum is
    last * q / (1 - q) per wavelength. Exact for the dominant mode; it turns the
    truncation error of a 4-order precompute into a small shape error."""
    q = np.clip(last_ratio, 0.0, 0.95)
    tail = q / (1.0 - q)
    timings["tail_ratio"] = q.tolist()
    multiple += last * tail.astype(multiple.dtype)        # in place: no second table
    return multiple, irradiance + E_last * tail


def successive_orders(o: Orders, single_m: np.ndarray, E_direct: Callable[[np.ndarray], np.ndarray],
                      irradiance: np.ndarray, st: TableSettings, say: Callable[[float, str], None],
                      timings: dict[str, float], last_slices: Sequence[int] | None = None
                      ) -> tuple[np.ndarray | None, np.ndarray, list[float], int]:
    """Orders 2, 3, ... (2008 Algorithm 4.1 lines 6-11) until one adds less than
    ``st.order_tolerance`` of the running total or ``st.max_orders`` is reached.

    ``last_slices``: the r nodes the caller reads (a camera's, the ground's).
    The last order feeds no further order, so it is gathered at those nodes
    only (the rest of the table and of the irradiance are NaN): an order is
    the last when the scattering density predicts it adds less than the
    tolerance (its J relative to the previous order's J), or it is the
    highest allowed. Adds the sky irradiance of every order to
    ``irradiance`` (R, MUS, W) in place. Returns (multiple, irradiance,
    order_energy, orders_used).
    """
    prev, E_ground = single_m, E_direct
    total = float(np.sum(single_m, dtype=np.float64))
    multiple: np.ndarray | None = None
    order_energy: list[float] = []
    orders_used, last_ratio = 1, None
    e_prev, j_prev = total, None
    for order in range(2, st.max_orders + 1):
        t0 = time.perf_counter()
        J, E_new = compute_scattering_density(o, prev, E_ground)
        timings["density_s"] += time.perf_counter() - t0
        irradiance += E_new
        E_ground = ground_irradiance_function(o.mgrid, E_new[0].copy())
        j_sum = float(np.sum(J, dtype=np.float64))
        predicted: float | None = e_prev * j_sum / j_prev if j_prev else None
        last = order == st.max_orders or (
            predicted is not None and st.order_tolerance > 0
            and predicted / max(total, 1e-300) < st.order_tolerance)
        slices = last_slices if last else None
        t0 = time.perf_counter()
        Sn = compute_multiple_scattering(o, J, slices)
        timings["gather_s"] += time.perf_counter() - t0
        if slices is None:
            e = float(np.sum(Sn, dtype=np.float64))
            prev_sum = np.sum(prev, axis=tuple(range(prev.ndim - 1)), dtype=np.float64)
            s_sum = np.sum(Sn, axis=(0, 1, 2, 3), dtype=np.float64)
        else:                         # the kept nodes only, for the tail's ratio
            e = predicted if predicted is not None else float(np.nansum(Sn, dtype=np.float64))
            keep = sorted(set(slices))
            kept_prev = prev[:, keep] if prev.ndim == 6 else prev[keep]    # (G,) R, ...
            prev_sum = np.sum(kept_prev, axis=tuple(range(prev.ndim - 1)), dtype=np.float64)
            s_sum = np.sum(Sn[keep], axis=(0, 1, 2, 3), dtype=np.float64)
        order_energy.append(e / max(total, 1e-300))
        total += e
        if multiple is None:
            multiple = Sn.copy()
        else:
            multiple += Sn
        last_ratio = s_sum / np.maximum(prev_sum, 1e-300) if order > 2 else None
        prev, e_prev, j_prev = Sn, e, j_sum
        orders_used = order
        say(0.3 + 0.65 * (order - 1) / max(st.max_orders - 1, 1), f"scattering order {order}")
        if last or (st.order_tolerance > 0 and order_energy[-1] < st.order_tolerance):
            break
    E_last = compute_indirect_irradiance(o, prev)          # irradiance due to the last order
    irradiance += E_last
    if st.extrapolate_tail and last_ratio is not None:
        assert multiple is not None                      # order 3 or more was computed
        multiple, irradiance = add_geometric_tail(multiple, irradiance, prev, E_last, last_ratio,
                                                  timings)
    return multiple, irradiance, order_energy, orders_used


def precompute(atm: Atmosphere, wavelengths_nm: npt.ArrayLike,
               settings: TableSettings | None = None, altitudes_m: Sequence[float] | None = None,
               multiple_settings: TableSettings | None = None,
               progress: Callable[[float, str], None] | None = None,
               basis_atmosphere: Atmosphere | None = None) -> Tables:
    """Compute all tables for ``atm`` on ``wavelengths_nm`` (E_sun = 1).

    ``settings`` sets the single-scattering table (the one that needs full
    resolution); ``multiple_settings`` (default: the same) sets the grid on
    which orders >= 2 are computed -- they are smooth, so a coarser grid is
    enough. ``altitudes_m``: compute the single-scattering table only at
    these camera altitudes (orders >= 2 still need every altitude).
    ``progress(fraction, message)`` is called between steps.
    ``basis_atmosphere``: the atmosphere whose absorbers choose the spectral
    basis of orders >= 2 (``spectral.basis``; default ``atm``).
    """
    st = settings or TableSettings()
    mst = multiple_settings or st
    say = progress or (lambda f, m: None)
    t_all = time.perf_counter()
    timings = {}
    co = atm.coefficients(wavelengths_nm)
    W = co.wavelengths_nm.size
    groups = phase_groups(atm)

    t0 = time.perf_counter()
    depth = compute_transmittance(atm, co.extinction, st)
    timings["transmittance_s"] = time.perf_counter() - t0
    say(0.05, "transmittance")

    mgrid = Grid.from_settings(atm, mst)
    fgrid = Grid.from_settings(atm, st)
    need_multiple = st.max_orders >= 2 and bool(groups)
    # orders >= 2 at fewer wavelengths where the settings ask (``spectral``)
    wl = co.wavelengths_nm
    B = (spectral.basis(basis_atmosphere or atm, wl)
         if need_multiple and 0 < mst.multiple_wavelengths < W else None)
    sub = (spectral.choose(W, B.shape[1], mst.multiple_wavelengths) if B is not None else None)
    co_m, depth_m = co, depth
    if sub is not None:
        co_m, depth_m = atm.coefficients(wl[sub]), depth.at_wavelengths(sub)
    single_m, geo, single_f, r_values = compute_single_scattering(
        atm, co, [g[1] for g in groups], depth, mgrid, fgrid, st, mst, altitudes_m, need_multiple,
        timings, None if sub is None else (co_m, depth_m))
    say(0.3, "single scattering")

    irradiance = np.zeros((mgrid.n_r, mgrid.n_mu_s, co_m.wavelengths_nm.size))
    multiple: np.ndarray | None = None
    order_energy: list[float] = []
    orders_used = 1
    timings.update(operator_s=0.0, density_s=0.0, gather_s=0.0)
    if need_multiple:
        assert single_m is not None and geo is not None  # computed when multiple is needed
        o = prepare_orders(atm, co_m, depth_m, mgrid, mst, groups, geo, timings)
        last_slices = None
        if r_values is not None:      # a camera's altitudes: only their r nodes and the ground's
            lo, hi = multiple_r_nodes(mgrid, r_values)
            last_slices = [0, *range(lo, hi + 1)]
        multiple, irradiance, order_energy, orders_used = successive_orders(
            o, single_m, compute_direct_irradiance(depth_m, atm.sun_angular_radius_rad),
            irradiance, st, say, timings, last_slices)
        if sub is not None:
            assert B is not None and multiple is not None
            # a last order gathered at ``last_slices`` only left the other r nodes NaN
            rows = [a for a in range(multiple.shape[0]) if not np.isnan(multiple[a]).all()]
            multiple = spectral.expand(multiple, B, sub, rows)
            irradiance = spectral.expand(irradiance, B, sub, rows)
    timings["total_s"] = time.perf_counter() - t_all
    say(1.0, "done")
    dt = np.dtype(st.dtype)
    pending = single_f if callable(single_f) else None
    return Tables(grid=fgrid, wavelengths_nm=co.wavelengths_nm, depth=depth,
                  phase_groups=[g[0] for g in groups],
                  single=None if pending is not None else single_f,  # type: ignore[arg-type]
                  single_pending=pending,
                  multiple=None if multiple is None else multiple.astype(dt),
                  irradiance=irradiance, orders_used=orders_used, order_energy=order_energy,
                  timings=timings, r_values=r_values, mgrid=mgrid)
