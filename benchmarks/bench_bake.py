"""Bake benchmark: Skybake's cold and cached bakes against Blender's own sky, in one run.

Run on demand (never from the tests)::

    .venv/bin/python benchmarks/bench_bake.py                  # the full run (~5 min)
    .venv/bin/python benchmarks/bench_bake.py --cases earth --repeats 1
    .venv/bin/python benchmarks/bench_bake.py --json
    .venv/bin/python benchmarks/bench_bake.py --timelapse --baseline REV --repeats 3

Every measurement is a whole process, as a user runs it, timed by this
script from start to exit, with that process's peak memory (its own
``ru_maxrss``):

* **cold**: ``skybake bake --no-cache`` with the CLI defaults (bruneton08, the
  default 12 wavelengths, 2048 x 1024, EXR written), for each case: the
  ``earth`` preset, ``earth --turbidity 3``, ``earth-hazy`` (turbidity 6) and
  ``earth --turbidity 4.3`` and ``earth --albedo 0.3`` (their orders >= 2
  from the turbidity atlas, ``core/models/bruneton08/atlas.py``), and those
  that compute them: ``earth-hazy`` with the atlas switched off,
  ``earth --altitude 1000`` and ``10000``, ``earth-hazy --altitude 1000``,
  ``earth-bodhaine``, a user's TOML
  atmosphere (``benchmarks/aerosol_hg075.toml``) and ``mars``;
* **cached**: the same bake of ``earth`` with its tables on disk from a
  previous run (a fresh cache folder, filled once before timing); and a bake
  5 km up into a cache folder filled by one bake 1 km up (a camera moved);
* **Blender**: Blender 5.0's Multiple Scattering sky (``ShaderNodeTexSky``,
  ``MULTIPLE_SCATTERING``) rendered by Cycles at 1 sample through a panoramic
  equirectangular camera at the same size, EXR written, through the bpy
  module in a process of its own. One Blender run goes before and one after
  each of ours; the ratio is ours over their mean, so that a machine that
  slows down or speeds up during the run affects both sides alike.

And, in one process: a **time-lapse** of ``--frames`` frames at 1024 x 512
from cached tables (``bake_timelapse``), the mean cost of a frame after the
first. ``--timelapse`` times only that, with this tree's EXRs at each
precision (half, float, auto) and, with ``--baseline REV``, the package as of
git revision REV (exported to a temporary folder and put first on
PYTHONPATH), the runs alternated so that the machine's load affects all
alike; it also reports each frame's EXR write and read time and size. Prints
a markdown table; wall-clock times depend on the machine and its load, the
ratios much less.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SUN_ELEVATION_DEG, SUN_AZIMUTH_DEG = 30.0, 135.0
SIZE = (2048, 1024)
TIMELAPSE_SIZE = (1024, 512)
#: The time-lapse's first frame (40 N 0 E: half an hour after sunrise) and its step.
TIMELAPSE_START = "2026-06-21T05:00:00+00:00"
TIMELAPSE_STEP_MIN = 30.0

#: name -> extra CLI arguments of the cold bakes
CASES = {
    "earth": ["--preset", "earth"],
    "earth-t3": ["--preset", "earth", "--turbidity", "3"],
    "earth-hazy": ["--preset", "earth-hazy"],          # turbidity 6
    # between the turbidity atlas's nodes (turbidity 4 and 4.5; albedo 0.1 and 1)
    "earth-t4.3": ["--preset", "earth", "--turbidity", "4.3"],
    "earth-albedo-0.3": ["--preset", "earth", "--albedo", "0.3"],
    # what the atlas does not hold, computed: its own switch off, cameras 1 and 10 km up,
    # the other shipped atmospheres and a user's own TOML (Rayleigh + aerosol + ozone)
    "earth-hazy-computed": ["--preset", "earth-hazy", "--model-option", "atlas=false"],
    "earth-1km": ["--preset", "earth", "--altitude", "1000"],
    "earth-10km": ["--preset", "earth", "--altitude", "10000"],
    "earth-hazy-1km": ["--preset", "earth-hazy", "--altitude", "1000"],
    "earth-bodhaine": ["--preset", "earth-bodhaine"],
    "user-toml": ["--preset", os.path.join(ROOT, "benchmarks", "aerosol_hg075.toml")],
    "mars": ["--preset", "mars"],
}

_BLENDER_SCRIPT = r'''
import math, sys, time
import bpy
W, H, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
el, az = float(sys.argv[4]), float(sys.argv[5])
bpy.ops.wm.read_homefile(use_empty=True)      # leaves scene.world = None
scene = bpy.context.scene
world = bpy.data.worlds.new("bench_sky")
scene.world = world
nt = world.node_tree
for n in list(nt.nodes):
    nt.nodes.remove(n)
sky = nt.nodes.new("ShaderNodeTexSky")
sky.sky_type = "MULTIPLE_SCATTERING"
sky.sun_elevation = math.radians(el)
sky.sun_rotation = math.radians(az)
bg = nt.nodes.new("ShaderNodeBackground")
wo = nt.nodes.new("ShaderNodeOutputWorld")
nt.links.new(sky.outputs["Color"], bg.inputs["Color"])
nt.links.new(bg.outputs["Background"], wo.inputs["Surface"])
cam = bpy.data.cameras.new("bench_cam")
cam.type = "PANO"
cam.panorama_type = "EQUIRECTANGULAR"
obj = bpy.data.objects.new("bench_cam", cam)
scene.collection.objects.link(obj)
scene.camera = obj
obj.rotation_euler = (math.pi / 2, 0.0, 0.0)
r = scene.render
r.engine = "CYCLES"
r.resolution_x, r.resolution_y, r.resolution_percentage = W, H, 100
scene.cycles.samples = 1
scene.cycles.device = "CPU"
scene.cycles.use_denoising = False
r.image_settings.file_format = "OPEN_EXR"
r.filepath = out
bpy.ops.render.render(write_still=True)
'''

# A process that runs ``argv`` as the skybake command and reports its own peak memory.
_SKYBAKE_LAUNCHER = r'''
import json, resource, sys
from skybake.core.cli import main
rc = main(sys.argv[1:])
print("BENCH_RSS " + json.dumps(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0),
      file=sys.stderr)
sys.exit(rc)
'''

_BLENDER_LAUNCHER = r'''
import json, resource, runpy, sys
sys.argv = sys.argv[1:]
runpy.run_path(sys.argv[0], run_name="__main__")
print("BENCH_RSS " + json.dumps(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0),
      file=sys.stderr)
'''


def _timed(cmd: list[str], env: dict | None = None, timeout: float = 3600.0) -> dict:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"{cmd[:4]}... failed (rc {r.returncode}):\n{r.stderr[-3000:]}")
    rss = [ln for ln in r.stderr.splitlines() if ln.startswith("BENCH_RSS ")]
    return {"wall_s": wall, "peak_mib": json.loads(rss[-1][10:]) if rss else None}


def _skybake(args: list[str], out_dir: str, cache_dir: str | None) -> dict:
    env = dict(os.environ)
    if cache_dir:
        env["SKYBAKE_CACHE_DIR"] = cache_dir
    cmd = [sys.executable, "-c", _SKYBAKE_LAUNCHER, "bake", "-q",
           "--sun-elevation", str(SUN_ELEVATION_DEG), "--sun-azimuth", str(SUN_AZIMUTH_DEG),
           "--width", str(SIZE[0]), "--height", str(SIZE[1]),
           "-o", os.path.join(out_dir, "ours.exr"), *args]
    if cache_dir is None:
        cmd.append("--no-cache")
    return _timed(cmd, env)


def _blender(out_dir: str) -> dict:
    script = os.path.join(out_dir, "blender_sky.py")
    with open(script, "w") as f:
        f.write(_BLENDER_SCRIPT)
    out = os.path.join(out_dir, "blender.exr")
    d = _timed([sys.executable, "-c", _BLENDER_LAUNCHER, script, str(SIZE[0]), str(SIZE[1]), out,
                str(SUN_ELEVATION_DEG), str(SUN_AZIMUTH_DEG)])
    if not os.path.isfile(out):
        raise RuntimeError("Blender wrote no EXR")
    return d


_TIMELAPSE = r'''
import datetime as dt, json, os, statistics, sys, time
from skybake.core import bake as bk
from skybake.core import exr
out, cache = sys.argv[1], sys.argv[2]
frames, W, H = int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
precision = sys.argv[6] if len(sys.argv) > 6 and sys.argv[6] != "-" else None
start = dt.datetime.fromisoformat(sys.argv[7])
times = [start + dt.timedelta(minutes=float(sys.argv[8]) * i) for i in range(frames)]
extra = {"exr_precision": precision} if precision else {}
req = bk.BakeRequest(when=times[0], latitude_deg=40.0, longitude_deg=0.0, width=W, height=H,
                     output_exr=os.path.join(out, "tl", "x.exr"), make_dirs=True, cache_dir=cache,
                     **extra)
bk.bake(bk.BakeRequest(when=times[0], width=64, height=32, cache_dir=cache))   # tables on disk
bk.clear_model_cache()
t0 = time.perf_counter()
rs = bk.bake_timelapse(req, times, "frame_{:04d}.exr")
wall = time.perf_counter() - t0
per = [r.timings["total_s"] for r in rs]
paths = [r.exr_path for r in rs[1:]]
t = time.perf_counter()
for p in paths:
    exr.read_exr(p)
read_s = (time.perf_counter() - t) / len(paths)
print("BENCH_JSON " + json.dumps({
    "first_s": per[0], "after_first_s": sum(per[1:]) / len(per[1:]),
    "median_after_first_s": statistics.median(per[1:]),
    "wall_after_first_s": (wall - per[0]) / len(per[1:]),
    "write_exr_s": statistics.mean(r.timings["write_exr_s"] for r in rs[1:]),
    "read_exr_s": read_s,
    "exr_bytes": float(statistics.mean(os.path.getsize(p) for p in paths)),
    "precision": sorted({r.metadata.get("skybake.exr_precision", "float") for r in rs})}))
'''


def _timelapse(out_dir: str, frames: int, precision: str | None = None,
               pythonpath: str | None = None, start: str = TIMELAPSE_START,
               step_min: float = TIMELAPSE_STEP_MIN) -> dict:
    cache = os.path.join(out_dir, "cache_tl")
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    r = subprocess.run([sys.executable, "-c", _TIMELAPSE, out_dir, cache, str(frames),
                        str(TIMELAPSE_SIZE[0]), str(TIMELAPSE_SIZE[1]), precision or "-",
                        start, str(step_min)],
                       capture_output=True, text=True, timeout=3600, env=env)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("BENCH_JSON ")]
    if r.returncode != 0 or not line:
        raise RuntimeError(f"time-lapse failed (rc {r.returncode}):\n{r.stderr[-3000:]}")
    return json.loads(line[-1][11:])


def _export(rev: str, tmp: str, name: str) -> str:
    """The package as of git revision ``rev``, importable as ``skybake`` from the
    returned directory (for PYTHONPATH)."""
    root = os.path.join(tmp, name)
    os.makedirs(os.path.join(root, "skybake"))
    archive = subprocess.run(["git", "-C", ROOT, "archive", rev], capture_output=True,
                             check=True).stdout
    subprocess.run(["tar", "-x", "-C", os.path.join(root, "skybake")], input=archive,
                   check=True)
    return root


def timelapse_main(a: argparse.Namespace) -> int:
    """``--timelapse``: the time-lapse alone, this tree at each EXR precision and,
    with ``--baseline REV``, those revisions, the runs alternated."""
    tmp = tempfile.mkdtemp(prefix="skybake-bench-tl-")
    variants = [("this tree, --exr-precision auto", "auto", None),
                ("this tree, --exr-precision half", "half", None),
                ("this tree, --exr-precision float", "float", None)]
    runs: dict[str, list[dict]] = {}
    try:
        for k, rev in enumerate(a.baseline or []):
            variants.insert(k, (f"{rev} (float EXR)", None, _export(rev, tmp, f"rev{k}")))
        for i in range(a.repeats):
            for name, precision, path in variants:
                print(f"[bench] time-lapse {i + 1}/{a.repeats}: {name} (load {_load()})",
                      file=sys.stderr, flush=True)
                runs.setdefault(name, []).append(_timelapse(tmp, a.frames, precision, path,
                                                            a.start, a.step_min))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    med = {n: {k: statistics.median(r[k] for r in rs) for k in rs[0]
               if isinstance(rs[0][k], float)} | {"precision": rs[0]["precision"]}
           for n, rs in runs.items()}
    ref = med[variants[0][0]]["after_first_s"]
    print(f"\nTime-lapse, {a.frames} frames at {TIMELAPSE_SIZE[0]}x{TIMELAPSE_SIZE[1]} from "
          f"cached tables, in one process each, EXRs written; medians of {a.repeats} "
          f"alternated runs; {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs; load {_load()} at the end\n")
    print(f"| variant | frame after the first | / {variants[0][0]} | with its plan | "
          "EXR write | EXR read | EXR size | stored as |")
    print("|---|---|---|---|---|---|---|---|")
    for name, m in med.items():
        print(f"| {name} | {m['after_first_s']:.3f} s | {m['after_first_s'] / ref:.2f} | "
              f"{m['wall_after_first_s']:.3f} s | {1e3 * m['write_exr_s']:.1f} ms | "
              f"{1e3 * m['read_exr_s']:.1f} ms | {m['exr_bytes'] / 2**20:.2f} MiB | "
              f"{', '.join(m['precision'])} |")
    if a.json:
        print(json.dumps(runs, indent=2))
    return 0


def _load() -> str:
    try:
        return " ".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", default=",".join(CASES),
                    help=f"comma-separated, of: {', '.join(CASES)}")
    ap.add_argument("--repeats", type=int, default=2, help="runs of each measurement (median)")
    ap.add_argument("--frames", type=int, default=24, help="time-lapse frames (0: none)")
    ap.add_argument("--json", action="store_true", help="also print all numbers as JSON")
    ap.add_argument("--start", default=TIMELAPSE_START,
                    help="time-lapse: first frame, ISO 8601 UTC (40 N 0 E; default 05:00 on "
                         "21 June, half an hour after sunrise)")
    ap.add_argument("--step-min", type=float, default=TIMELAPSE_STEP_MIN,
                    help="time-lapse: minutes between frames")
    ap.add_argument("--timelapse", action="store_true",
                    help="only the time-lapse, at each EXR precision (see --baseline)")
    ap.add_argument("--baseline", metavar="REV", action="append",
                    help="with --timelapse: also time git revision REV, alternated "
                         "(repeatable; the first is the reference of the ratios)")
    a = ap.parse_args(argv)
    if a.timelapse:
        return timelapse_main(a)
    names = [c.strip() for c in a.cases.split(",") if c.strip()]
    bad = [c for c in names if c not in CASES]
    if bad:
        ap.error(f"unknown case(s) {bad}; allowed: {', '.join(CASES)}")
    tmp = tempfile.mkdtemp(prefix="skybake-bench-")
    rows = []
    say = lambda m: print(f"[bench] {m} (load {_load()})", file=sys.stderr, flush=True)  # noqa: E731
    try:
        cached_dir = os.path.join(tmp, "cache_warm")
        say("filling the cache for the cached bake")
        _skybake(CASES["earth"], tmp, cached_dir)
        # another camera height after one bake above the ground (a slider, a sweep)
        moved_dir = os.path.join(tmp, "cache_moved")
        say("filling the cache with a bake 1 km up")
        _skybake(CASES["earth-1km"], tmp, moved_dir)
        todo = [(n, CASES[n], None) for n in names] + [
            ("earth, tables cached", CASES["earth"], cached_dir),
            ("earth-5km, after a 1 km bake", ["--preset", "earth", "--altitude", "5000"],
             moved_dir)]
        for name, args, cache in todo:
            ours, theirs = [], []
            for _ in range(a.repeats):
                say(f"Blender, then ours: {name}")
                theirs.append(_blender(tmp))
                ours.append(_skybake(args, tmp, cache))
            theirs.append(_blender(tmp))
            o = statistics.median(x["wall_s"] for x in ours)
            b = statistics.median(x["wall_s"] for x in theirs)
            rows.append({"case": name, "ours_s": o, "blender_s": b, "ratio": o / b,
                         "ours_peak_mib": max(x["peak_mib"] or 0 for x in ours),
                         "blender_peak_mib": max(x["peak_mib"] or 0 for x in theirs)})
        tl = None
        if a.frames > 1:
            say(f"time-lapse, {a.frames} frames at {TIMELAPSE_SIZE[0]}x{TIMELAPSE_SIZE[1]}")
            tl = _timelapse(tmp, a.frames, start=a.start, step_min=a.step_min)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    machine = (f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
               f"Python {platform.python_version()}; load {_load()} at the end")
    print(f"\nCold and cached bakes, whole processes, {SIZE[0]}x{SIZE[1]}, CLI defaults "
          f"(bruneton08, 12 wavelengths), sun {SUN_ELEVATION_DEG:g} deg; Blender 5.0 "
          f"Multiple Scattering sky, Cycles 1 spp, same size, EXR written; {machine}\n")
    print("| bake | ours | Blender | ours / Blender | our peak memory | Blender's peak |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['case']} | {r['ours_s']:.2f} s | {r['blender_s']:.2f} s | "
              f"**{r['ratio']:.2f}x** | {r['ours_peak_mib']:.0f} MiB | "
              f"{r['blender_peak_mib']:.0f} MiB |")
    if tl:
        print(f"\nTime-lapse, in one process, {TIMELAPSE_SIZE[0]}x{TIMELAPSE_SIZE[1]} from cached "
              f"tables: {tl['after_first_s']:.3f} s per frame after the first "
              f"(first {tl['first_s']:.2f} s).")
    if a.json:
        print(json.dumps({"rows": rows, "timelapse": tl, "machine": machine}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
