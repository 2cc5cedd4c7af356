"""What a batch worker runs: the tables of one atmosphere, and one bake.

Both functions take and return plain picklable values, so that a process
pool and a Dask worker run them alike. A bake's bad input (a ValueError:
the sun below what the model supports, an unknown option, ...) comes back
as a failed result; any other exception is raised, so that Dask can retry
the task (``retries``) on this or another worker.

A worker bakes many skies of few atmospheres, so its tasks run inside
:func:`core.pipeline.plan.reuse_atmospheres`: each atmosphere resolved once
(the preset file read and parsed, its turbidity and albedo applied, its
empty constituents dropped), the same frozen atmosphere every later bake of
it would have built again. :func:`limit_threads` keeps the workers that
share a machine's cores from each starting a core's worth of threads.
"""
from __future__ import annotations

import dataclasses
import os
import socket
import threading
import time
import traceback
from typing import Any

from ..pipeline.plan import atmosphere_stats, reuse_atmospheres

__all__ = ["precompute", "bake_unit", "worker_name", "install_tables", "reuse_atmospheres",
           "limit_threads", "thread_settings", "THREAD_VARS", "relax_malloc",
           "atmosphere_stats"]

# core.pipeline.bake keeps its models in one process-wide cache: one bake at a time per process.
_LOCK = threading.Lock()


#: Environment variables that size a process's thread pools: OpenMP and the BLAS
#: libraries (read when numpy loads them), and the models' own (core.models.bruneton08.parallel).
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
               "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS", "SKYBAKE_THREADS")


def limit_threads(threads: int, environ: Any = None) -> dict:
    """Set every :data:`THREAD_VARS` not already set in ``environ`` (``os.environ``)
    to ``threads``; returns the previous values of those it set (None: unset)."""
    env = os.environ if environ is None else environ
    if threads < 1:
        raise ValueError(f"threads = {threads}: must be >= 1")
    before = {}
    for v in THREAD_VARS:
        if not env.get(v):
            before[v] = env.get(v)
            env[v] = str(threads)
    return before


def threads_per_worker(workers: int) -> int:
    """Threads each of ``workers`` processes sharing this machine's cores may use (>= 1)."""
    return max(1, (os.cpu_count() or 1) // max(workers, 1))


def thread_settings() -> dict:
    """On a worker: its values of :data:`THREAD_VARS` (None: unset)."""
    return {v: os.environ.get(v) for v in THREAD_VARS}


# glibc's mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: Where a Dask nanny has fixed glibc's trim threshold (MALLOC_TRIM_THRESHOLD_, 64 KiB by
#: default), glibc stops adapting its mmap threshold: every numpy temporary above 128 KiB
#: is then mapped, zero-filled page by page and unmapped again, which made a bake's arrays
#: cost 3 to 5 times the CPU they cost elsewhere. These restore a heap for them.
MALLOC_MMAP_THRESHOLD_B = 32 * 2**20
MALLOC_TRIM_THRESHOLD_B = 64 * 2**20


def relax_malloc() -> bool:
    """In this process (glibc only): serve blocks up to :data:`MALLOC_MMAP_THRESHOLD_B`
    from the heap and keep up to :data:`MALLOC_TRIM_THRESHOLD_B` free at its top.
    Returns whether it was applied."""
    import ctypes
    import ctypes.util
    import sys
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False                         # not glibc (musl has no mallopt)
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MALLOC_MMAP_THRESHOLD_B)) and \
        bool(mallopt(_M_TRIM_THRESHOLD, MALLOC_TRIM_THRESHOLD_B))


def _dask_worker_setup() -> dict:
    """On a Dask worker (one thread each): one thread for the models too, as its
    nanny already sets for OpenMP and BLAS; and glibc's heap for the bakes' arrays
    where the nanny has fixed its trim threshold."""
    limit_threads(1)
    out = thread_settings()
    out["malloc_relaxed"] = bool(os.environ.get("MALLOC_TRIM_THRESHOLD_")) and relax_malloc()
    return out


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _local_cache_dir() -> str:
    from ..cache import store as cache
    return str(cache.default_dir())


def precompute(spec: dict) -> dict:
    """Build (or load) the tables of one group of bakes; never raises.

    ``spec``: ``request`` (a BakeRequest of the group), ``mode`` ('shared':
    the tables go to the request's cache folder, which every worker sees;
    'scatter': to this worker's own cache folder, and the table files come
    back in ``files`` so the scheduler can hand them to the bakes' workers).
    Returns ``key`` (the model's cache key), ``hit`` ('computed', 'disk',
    'memory'), ``seconds``, ``worker``, and ``error`` if it failed.
    """
    from ..pipeline.bake import build_model
    from ..pipeline.plan import plan as make_plan
    req = dataclasses.replace(spec["request"], output_exr=None, output_png=None, when=None,
                              sun_elevation_deg=45.0, sun_azimuth_deg=180.0)
    if spec.get("mode") == "scatter":
        req = dataclasses.replace(req, cache_dir=_local_cache_dir())
    out = {"group": spec.get("group"), "worker": worker_name(), "mode": spec.get("mode")}
    t0 = time.perf_counter()
    try:
        with _LOCK, reuse_atmospheres():
            p = make_plan(req, probe_cache=False)
            built = build_model(p)
        out.update(key=built.cache.key, hit=built.tables or "none")
        if spec.get("mode") == "scatter":
            d = req.cache_dir or _local_cache_dir()
            names = [f"{built.cache.key}{ext}" for ext in (".npz", ".json")]
            if all(os.path.isfile(os.path.join(d, n)) for n in names):
                files = {}
                for n in names:          # the arrays first, then their record
                    with open(os.path.join(d, n), "rb") as fh:
                        files[n] = fh.read()
                out["files"] = files
    except Exception as e:  # noqa: BLE001 - the bakes compute the tables themselves
        out["error"] = f"{type(e).__name__}: {e}"
    out["seconds"] = time.perf_counter() - t0
    return out


def install_tables(files: dict, directory: str) -> None:
    """Write table files handed over by the scheduler into ``directory`` (atomically)."""
    from ..fileio import atomic_write_bytes
    os.makedirs(directory, exist_ok=True)
    for name, data in files.items():
        path = os.path.join(directory, os.path.basename(name))
        if not os.path.isfile(path) or os.path.getsize(path) != len(data):
            atomic_write_bytes(path, data)


def _tables_hit(res) -> str:
    if res.timings.get("model_reused"):
        return "memory"
    return res.plan.cache.hit or "none"


def bake_unit(unit: Any, tables: dict | None = None) -> dict:
    """Bake one :class:`core.batch.planfile.Unit`; returns ``{"index", "ok", ...}``.

    ``tables``: what :func:`precompute` returned for the unit's group (None:
    no precompute); in 'scatter' mode the bake uses this worker's own cache
    folder, and the table files handed over are installed there first. On
    success the result has the manifest ``row`` and the Sun lamp (``sun``);
    on bad input ``ok`` False and ``error``.
    """
    from ..pipeline.bake import bake
    from .manifest import manifest_row
    req = unit.request
    if tables and tables.get("mode") == "scatter":
        d = _local_cache_dir()
        install_tables(tables.get("files") or {}, d)
        req = dataclasses.replace(req, cache_dir=d)
    try:
        with _LOCK, reuse_atmospheres():
            res = bake(req)
    except ValueError as e:
        return {"index": unit.index, "ok": False, "usage": True,
                "error": f"{type(e).__name__}: {e}"}
    row = manifest_row(unit, res, _tables_hit(res), worker_name())
    return {"index": unit.index, "ok": True, "row": row, "sun": res.sun.to_dict()}


def failure(unit: Any, exc: BaseException) -> dict:
    """The failed result of a unit whose task raised ``exc`` (after any retries)."""
    tb = "".join(traceback.format_exception_only(type(exc), exc)).strip()
    return {"index": unit.index, "ok": False, "usage": False, "error": tb}
