"""Batch throughput: 200 bakes at 512 x 256 over two atmospheres, one worker against two.

Runs the plan of :func:`plan_text` (Bruneton 08 with small tables, about 2 s
to precompute; earth at turbidity 2 and 4, 100 suns each) through
``skybake.core.batch.run.run_batch`` on fresh output and cache folders
(the plan's and SKYBAKE_CACHE_DIR) each time:

- the Dask engine on a LocalCluster of 1 and of 2 single-threaded workers
  (started before the clock runs), tables through the shared cache folder;
- 2 workers again with the tables sent through the scheduler ('scatter');
- the Dask engine on ``dask scheduler`` and 1 or 2 ``dask worker`` processes,
  each worker in a session of its own: where the kernel shares the CPU
  fairly between sessions (Linux autogroup) and other sessions are busy, a
  LocalCluster's workers, all in this session, share one session's part;
- the local engine (process pool) with 1 and 2 workers.

It prints bakes/s, the speed-up of two workers over one, the number of
table builds, and the CPU time the workers used (``cpu/wall/w``: the share
of a core each worker got; on an idle machine near 1), and checks the
scaling goals: N workers >= 0.85 N times one worker on each engine, a Dask
worker within 1.3x of a local one (local 1 worker / Dask 1 worker <= 1.3),
and table builds == distinct atmospheres (2) in every run. Every run is a
fresh Python process, as a ``skybake batch`` command is. The figures are
noisy while other work runs on the machine: the load average is printed
beside each run.

``--baseline DIR`` runs every configuration twice in turn, with this
checkout's code and with the package checked out at DIR (a worktree of an
older commit), so before and after see the same load; the goals are judged
on this checkout's runs and both are printed.

    python benchmarks/bench_batch.py [--bakes 200] [--repeat 3] [--json out.json]
    python benchmarks/bench_batch.py --engines dask,local --baseline ../wt-main
    python benchmarks/bench_batch.py --calibrate      # core.batch.estimate.COSTS
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

# one BLAS thread per worker process, as Dask's nanny sets for its workers
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

SETTINGS = "{ n_r = 16, n_mu = 64, n_mu_s = 16, n_nu = 4, max_orders = 4 }"


def plan_text(bakes: int = 200, width: int = 512) -> str:
    per = bakes // 2
    n_az = 10 if per % 10 == 0 else 1
    els = [round(2.0 + 86.0 * i / max(per // n_az - 1, 1), 3) for i in range(per // n_az)]
    azs = [36.0 * i for i in range(n_az)]
    return f"""
[defaults]
model = "bruneton08"
model_options = {{ multiple_settings = "same", settings = {SETTINGS} }}
cache_dir = "cache"

[[sweep]]
output = "out/t{{turbidity}}/el{{sun_elevation}}_az{{sun_azimuth}}.exr"
presets = ["earth"]
turbidities = [2.0, 4.0]
resolutions = [[{width}, {width // 2}]]
sun_elevations = {json.dumps(els)}
sun_azimuths = {json.dumps(azs)}
"""


def one_run(engine: str, workers: int, tables: str = "shared", bakes: int = 200) -> dict:
    from skybake.core.batch import load_batch
    from skybake.core.batch.run import run_batch
    with tempfile.TemporaryDirectory(prefix="skybake-bench-batch-") as d:
        path = os.path.join(d, "plan.toml")
        with open(path, "w", encoding="utf-8") as f:
            f.write(plan_text(bakes))
        plan = load_batch(path)
        atmospheres = len({u.atmosphere_hash for u in plan.units})
        # every worker's own cache folder is fresh too ('scatter' writes there)
        os.environ["SKYBAKE_CACHE_DIR"] = os.path.join(d, "worker-cache")
        cluster = None
        kw = {}
        if engine == "dask-procs":
            cluster = _Processes(workers, d)
            kw = {"scheduler": cluster.scheduler_address, "tables": tables}
        elif engine == "dask":
            import logging

            import dask
            import distributed
            with dask.config.set({"distributed.worker.profile.enabled": False}):
                cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
                                                   processes=True, dashboard_address=None,
                                                   silence_logs=logging.ERROR)
            kw = {"scheduler": cluster.scheduler_address, "tables": tables}
        try:
            load0 = os.getloadavg()[0]
            cpu0 = _cpu_s(cluster)
            t0 = time.perf_counter()
            rep = run_batch(plan, engine=engine.split("-")[0], workers=workers, progress=False,
                            **kw)
            wall = time.perf_counter() - t0
            cpu = _cpu_s(cluster) - cpu0
        finally:
            if cluster is not None:
                cluster.close()
        assert rep.count("done") == len(plan), rep.summary()
        return {"engine": engine, "workers": workers, "tables": rep.tables_mode,
                "bakes": len(plan), "wall_s": wall, "bakes_per_s": len(plan) / wall,
                "tables_computed": rep.tables_computed, "atmospheres": atmospheres,
                "load_avg_1min": load0, "cpu_s": cpu, "cpu_share": cpu / (wall * workers)}


class _Processes:
    """``dask scheduler`` and ``dask worker`` processes, each worker in a session
    of its own (as workers started from their own shells or services run)."""

    def __init__(self, n: int, directory: str):
        import subprocess

        import distributed
        exe = os.path.join(os.path.dirname(sys.executable), "dask")
        info = os.path.join(directory, "scheduler.json")
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        self.procs = [subprocess.Popen([exe, "scheduler", "--host", "127.0.0.1", "--port", "0",
                                        "--no-dashboard", "--scheduler-file", info], **quiet)]
        t0 = time.monotonic()
        while not os.path.exists(info) and time.monotonic() - t0 < 60:
            time.sleep(0.05)
        time.sleep(0.2)
        with open(info, encoding="utf-8") as f:
            self.scheduler_address = json.load(f)["address"]
        for _ in range(n):
            self.procs.append(subprocess.Popen(
                [exe, "worker", self.scheduler_address, "--nthreads", "1", "--no-dashboard",
                 "--memory-limit", "0"], start_new_session=True, cwd=directory,
                env={**os.environ, "DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED": "False"},
                **quiet))
        with distributed.Client(self.scheduler_address) as c:
            c.wait_for_workers(n, timeout=120)

    def close(self):
        for p in reversed(self.procs):
            p.terminate()
            p.wait(30)


def _cpu_s(cluster) -> float:
    """CPU seconds used so far by the workers: the Dask workers' processes, or this
    process and its finished children (the local engine's pool)."""
    if cluster is not None:
        import distributed
        with distributed.Client(getattr(cluster, "scheduler_address", cluster)) as c:
            return float(sum(c.run(time.process_time).values()))
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def calibrate() -> None:
    from skybake.core import models
    from skybake.core.batch.estimate import measure
    from skybake.core.pipeline.request import BakeRequest
    for m in models.names():
        if m == "reference":        # minutes of precompute: not measured
            continue
        r = measure(BakeRequest(model=m, turbidity=3.0, use_cache=False))
        print(f'    "{m}": ({r["bake_s"]:.3f}, {r["per_mpix_s"]:.3g}, {r["precompute_s"]:.3g}),'
              f'  # EXR {r["exr_bytes_per_pixel"]:.2f} B/px, PNG {r["png_bytes_per_pixel"]:.2f}',
              flush=True)
    print(f"load average {os.getloadavg()}")


def _in_process(code: str | None, engine: str, workers: int, tables: str, bakes: int) -> dict:
    """One run in a fresh Python process: this checkout's package (``code`` None) or the
    one checked out at ``code`` (put first on the path as ``skybake``)."""
    env = dict(os.environ)
    tmp = None
    if code is not None:
        tmp = tempfile.mkdtemp(prefix="skybake-baseline-")
        os.symlink(os.path.abspath(code), os.path.join(tmp, "skybake"))
        env["PYTHONPATH"] = tmp + os.pathsep + env.get("PYTHONPATH", "")
    try:
        out = subprocess.run([sys.executable, os.path.abspath(__file__), "--one", engine,
                              str(workers), tables, str(bakes)], env=env, check=True,
                             capture_output=True, text=True, cwd=tmp or os.getcwd()).stdout
    finally:
        if tmp is not None:
            os.unlink(os.path.join(tmp, "skybake"))
            os.rmdir(tmp)
    return json.loads(out.strip().splitlines()[-1])


def _judge(rates: dict, label: str) -> bool:
    """Print the scaling goals for one code version's runs; True if all are met."""
    def median(k2, k1):
        q = sorted(x / y for x, y in zip(rates[k2], rates[k1], strict=True))
        return q[len(q) // 2]
    ok = True
    for engine in ("dask", "dask-procs", "local"):
        if (engine, 1, "shared") in rates and (engine, 2, "shared") in rates:
            s = median((engine, 2, "shared"), (engine, 1, "shared"))
            good = s >= 0.85 * 2
            ok &= good
            print(f"{label}{engine}: two workers / one = {s:.2f}x "
                  f"({'ok' if good else 'BELOW'} >= 1.70x)")
    for engine in ("dask", "dask-procs"):
        if (engine, 1, "shared") in rates and ("local", 1, "shared") in rates:
            s = median(("local", 1, "shared"), (engine, 1, "shared"))
            good = s <= 1.3
            ok &= good
            print(f"{label}one local worker / one {engine} worker = {s:.2f}x "
                  f"({'ok' if good else 'ABOVE'} <= 1.30x)")
    if ("dask", 2, "scatter") in rates and ("dask", 2, "shared") in rates:
        print(f"{label}dask, 2 workers: scatter / shared = "
              f"{median(('dask', 2, 'scatter'), ('dask', 2, 'shared')):.2f}x")
    return ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bakes", type=int, default=200)
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--calibrate", action="store_true",
                    help="measure the per-model costs of core.batch.estimate instead")
    ap.add_argument("--skip-local", action="store_true", help="Dask engine runs only")
    ap.add_argument("--engines", default="dask,dask-procs,local", metavar="LIST",
                    help="which of dask, dask-procs, local to run (default all)")
    ap.add_argument("--repeat", type=int, default=1, metavar="N",
                    help="run the whole sequence N times (alternating 1 and 2 workers) and "
                         "judge the median speed-up: steadier on a busy machine")
    ap.add_argument("--baseline", metavar="DIR",
                    help="also run the package checked out at DIR, interleaved run by run")
    ap.add_argument("--one", nargs=4, metavar=("ENGINE", "WORKERS", "TABLES", "BAKES"),
                    help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.calibrate:
        calibrate()
        return 0
    if a.one:
        print(json.dumps(one_run(a.one[0], int(a.one[1]), a.one[2], int(a.one[3]))))
        return 0
    runs = [("dask", 1, "shared"), ("dask", 2, "shared"), ("dask", 2, "scatter"),
            ("dask-procs", 1, "shared"), ("dask-procs", 2, "shared")]
    if not a.skip_local:
        runs += [("local", 1, "shared"), ("local", 2, "shared")]
    runs = [r for r in runs if r[0] in a.engines.split(",")]
    out = []
    versions = [("", None)] + ([("before ", a.baseline)] if a.baseline else [])
    print(f"{'code':<8}{'engine':<11}{'workers':>8}{'tables':>9}{'bakes':>7}{'wall s':>9}"
          f"{'bakes/s':>9}{'built':>7}{'load':>6}{'cpu s':>8}{'cpu/wall/w':>11}")
    rates: dict = {label: {} for label, _ in versions}
    for _ in range(max(a.repeat, 1)):
        for engine, w, tables in runs:
            for label, code in versions:
                # a fresh process per run, as ``skybake batch`` is: a LocalCluster leaves
                # its client's threads running in the process that started it, and the
                # local engine's CPU time (this process and its pool) counted them
                r = _in_process(code, engine, w, tables, a.bakes)
                r["code"] = label.strip() or "after"
                out.append(r)
                rates[label].setdefault((engine, w, tables), []).append(r["bakes_per_s"])
                print(f"{r['code']:<8}{r['engine']:<11}{r['workers']:>8}{r['tables']:>9}"
                      f"{r['bakes']:>7}{r['wall_s']:>9.2f}{r['bakes_per_s']:>9.2f}"
                      f"{r['tables_computed']:>7}{r['load_avg_1min']:>6.2f}{r['cpu_s']:>8.1f}"
                      f"{r['cpu_share']:>11.2f}", flush=True)
    ok = True
    for label, _ in reversed(versions):
        good = _judge(rates[label], label)
        ok &= good or bool(label)       # the goals are this checkout's
    builds = all(r["tables_computed"] == r["atmospheres"] for r in out)
    ok &= builds
    print(f"table builds == distinct atmospheres ({out[0]['atmospheres']}) in every run: "
          f"{'yes' if builds else 'NO'}")
    print(f"load average now {os.getloadavg()}")
    if a.json:
        with open(a.json, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=2)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
