"""``skybake batch`` on the local engine: the manifest, reruns, failures, one
precompute per atmosphere, interruption, the dry-run estimate and the progress bar."""
from __future__ import annotations

import csv
import io
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import repo_paths
from batch_plans import sweep_plan, write_plan

from skybake.core.astro import sun
from skybake.core.batch import load_batch
from skybake.core.batch.estimate import EXR_BYTES_PER_PIXEL
from skybake.core.batch.manifest import COLUMNS
from skybake.core.batch.run import run_batch
from skybake.core.cli import commands as cli
from skybake.core.images import exr
from skybake.core.pipeline.plan import resolve_atmosphere
from skybake.core.progress import CountProgress, format_duration

ROOT = repo_paths.ROOT


def _manifest(stem):
    with open(stem + ".jsonl", encoding="utf-8") as f:
        rows = [json.loads(line) for line in f]
    with open(stem + ".csv", encoding="utf-8", newline="") as f:
        table = list(csv.DictReader(f))
    return rows, table


def _mtimes(paths):
    return {p: os.stat(p).st_mtime_ns for p in paths}


@pytest.mark.parametrize("workers", [1, 2])
def test_sweep_bakes_every_file_and_writes_the_manifest(tmp_path, workers):
    path = write_plan(tmp_path, sweep_plan())
    plan = load_batch(path)
    rep = run_batch(plan, workers=workers, progress=False)
    assert (rep.count("done"), rep.count("failed"), rep.count("skipped")) == (24, 0, 0)
    stem = str(tmp_path / "plan.manifest")
    rows, table = _manifest(stem)
    assert [r["index"] for r in rows] == list(range(24))
    assert list(table[0]) == list(COLUMNS)
    assert len(table) == 24
    # one table build per atmosphere (preset + turbidity): 2 x 2
    atms = {(u.request.preset, u.request.turbidity) for u in plan.units}
    hashes = {resolve_atmosphere(p, t).content_hash() for p, t in atms}
    assert len(hashes) == 4
    assert rep.tables_computed == 4
    assert {r["atmosphere_hash"] for r in rows} == hashes
    assert {r["tables"] for r in rows} <= {"disk", "memory"}
    timings = json.loads(open(stem + ".timings.json").read())
    assert sum(p["hit"] == "computed" for p in timings["precomputes"]) == 4
    for u, r, c in zip(plan.units, rows, table, strict=True):
        f = os.path.join(str(tmp_path), r["file"])
        assert os.path.abspath(f) == u.request.output_exr
        _, meta = exr.read_exr(f)
        # the row says what the file's header says, and the sun is where SPA puts it
        assert r["sun_lamp_irradiance_w_m2"] == pytest.approx(
            meta["skybake.sun_lamp_strength_w_m2"], rel=1e-6)
        assert [r["sun_color_r"], r["sun_color_g"], r["sun_color_b"]] == pytest.approx(
            meta["skybake.sun_lamp_color"], rel=1e-6)
        ref = sun.position(u.request.latitude_deg, u.request.longitude_deg, u.request.when)
        assert r["sun_elevation_deg"] == pytest.approx(ref.elevation_deg, abs=1e-9)
        assert r["sun_azimuth_deg"] == pytest.approx(ref.azimuth_deg, abs=1e-9)
        assert r["turbidity"] == u.request.turbidity and r["place"] == u.place
        assert r["time_local"] == u.time_local and r["file_bytes"] == os.path.getsize(f)
        assert (r["width"], r["height"], r["model"]) == (32, 16, "bruneton08")
        assert float(c["sun_lamp_irradiance_w_m2"]) == pytest.approx(
            r["sun_lamp_irradiance_w_m2"], rel=1e-12)
        assert c["file"] == r["file"] and c["param_hash"] == r["param_hash"] == u.param_hash


def test_rerun_skips_what_is_done_and_bakes_what_changed(tmp_path, capsys):
    path = write_plan(tmp_path, sweep_plan(presets=["earth"], turbidities=[2.0]))
    assert cli.main(["batch", path, "-q"]) == 0
    plan = load_batch(path)
    outs = [u.request.output_exr for u in plan.units]
    before = _mtimes(outs)
    capsys.readouterr()
    assert cli.main(["batch", path, "-q", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert [(r["done"], r["skipped"]) for r in res] == [(0, 6)]
    assert res[0]["ok"] and len(res[0]["sun"]) == 6 and sorted(res[0]["outputs"]) == sorted(outs)
    assert _mtimes(outs) == before
    # a damaged file and a changed parameter are baked again; the rest stay
    with open(outs[1], "r+b") as f:
        f.truncate(100)
    write_plan(tmp_path, sweep_plan(presets=["earth"], turbidities=[2.0]).replace(
        'times = ["08:00", "12:00", "16:00"]', 'times = ["08:00", "12:00", "16:00"]\n'
        'exposure = 0.0'))
    rep = run_batch(load_batch(path), progress=False)
    assert rep.count("done") == 1 and rep.count("skipped") == 5
    after = _mtimes(outs)
    assert [after[p] != before[p] for p in outs] == [False, True, False, False, False, False]
    path2 = write_plan(tmp_path, sweep_plan(presets=["earth"], turbidities=[2.0]).replace(
        'width = 32', 'width = 32\nexposure = 1.0'))
    rep = run_batch(load_batch(path2), progress=False)
    assert rep.count("done") == 6                      # every bake's parameters changed
    rows, _ = _manifest(str(tmp_path / "plan.manifest"))
    assert [r["exposure_ev"] for r in rows] == [1.0] * 6
    rep = run_batch(load_batch(path2), progress=False, force=True)
    assert rep.count("done") == 6


def test_a_failing_bake_is_reported_and_the_others_finish(tmp_path, capsys):
    path = write_plan(tmp_path, """
[[sweep]]
output = "out/{sun_elevation}.exr"
model = "preetham99"
turbidity = 3
width = 16
sun_elevations = [30, -5, 60]
sun_azimuths = [180]
""")
    rc = cli.main(["batch", path])
    out, err = capsys.readouterr()
    assert rc == 2                                   # the one failure is bad input
    assert "sweep[0] #1: FAILED" in err and "-5" in err and "preetham99" in err
    assert "2 done, 0 skipped, 1 failed of 3" in out
    assert sorted(os.listdir(tmp_path / "out")) == ["30.exr", "60.exr"]
    rows, _ = _manifest(str(tmp_path / "plan.manifest"))
    assert [r["file"] for r in rows] == ["out/30.exr", "out/60.exr"]


def test_a_killed_run_leaves_a_valid_manifest_and_the_rerun_finishes(tmp_path):
    path = write_plan(tmp_path, sweep_plan(presets=["earth"], turbidities=[2.0],
                                           times=[f"{h:02d}:00" for h in range(8, 17)],
                                           width=128))
    stem = str(tmp_path / "plan.manifest")
    p = subprocess.Popen([sys.executable, "-m", "skybake", "batch", path, "-q"], cwd=ROOT,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60 and p.poll() is None:
            if os.path.exists(stem + ".jsonl"):
                break
            time.sleep(0.02)
        p.send_signal(signal.SIGKILL)
    finally:
        p.wait(30)
    rows, table = _manifest(stem)
    plan = load_batch(path)
    # the CSV is renamed first: killed between the two renames, it is one flush ahead
    assert 0 < len(rows) <= len(table) < len(plan)
    assert {r["file"] for r in rows} <= {t["file"] for t in table}
    for r in table:           # every row stands for a finished file
        assert os.path.getsize(os.path.join(str(tmp_path), r["file"])) == int(r["file_bytes"])
    rep = run_batch(plan, progress=False)
    assert rep.count("skipped") == len(rows)
    assert rep.count("done") == len(plan) - len(rows) and rep.count("failed") == 0
    assert len(_manifest(stem)[0]) == len(plan)


def test_dry_run_counts_atmospheres_and_estimates(tmp_path, capsys):
    path = write_plan(tmp_path, sweep_plan(width=64))
    assert cli.main(["batch", path, "--dry-run", "--json", "--workers", "2"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert (d["bakes"], d["to_do"], d["skipped"]) == (24, 24, 0)
    assert sorted(a["hash"] for a in d["atmospheres"]) == sorted(
        {resolve_atmosphere(p, t).content_hash()
         for p in ("earth", "earth-hazy") for t in (2.0, 3.0)})
    assert [a["bakes"] for a in d["atmospheres"]] == [6, 6, 6, 6]
    est = d["estimate"]
    assert est["tables_to_compute"] == 4 and est["tables_cached"] == 0
    assert est["disk_bytes"] == int(24 * 64 * 32 * EXR_BYTES_PER_PIXEL)
    assert est["wall_s"] == pytest.approx(est["cpu_s"] / 2)
    assert d["entries"][0]["frames"] == 24 and d["entries"][0]["plan"]["width"] == 64
    assert not (tmp_path / "out").exists()
    assert cli.main(["batch", path, "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert "24 bakes" in text and "atmospheres: 4 distinct" in text and "estimate:" in text
    run_batch(load_batch(path), progress=False)
    assert cli.main(["batch", path, "--dry-run", "--json", "--calibrate"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert (d["to_do"], d["skipped"]) == (0, 24) and d["estimate"]["cpu_s"] == 0.0


def test_calibration_measures_this_machine(tmp_path, capsys):
    path = write_plan(tmp_path, sweep_plan(presets=["earth"], turbidities=[2.0], width=64))
    assert cli.main(["batch", path, "--dry-run", "--json", "--calibrate"]) == 0
    est = json.loads(capsys.readouterr().out)["estimate"]
    assert est["calibrated"] and est["cpu_s"] > 0 and est["disk_bytes"] > 0
    assert not (tmp_path / "out").exists()


def test_count_progress_line_rate_and_eta():
    s = io.StringIO()
    p = CountProgress(10, stream=s, width=10, log_every_s=0.0)
    p.t0 = 100.0
    p.update(skipped=2)
    p.update(done=3)
    p.update(failed=1)
    assert p.finished == 6
    assert p.rate(now=102.0) == pytest.approx(2.0)              # 4 run in 2 s
    assert p.eta_s(now=102.0) == pytest.approx(2.0)             # 4 left at 2/s
    line = p.line(now=102.0)
    assert line.startswith("[######----] 6/10 bakes")
    assert "3 done" in line and "2 skipped" in line and "1 failed" in line
    assert "2.00/s" in line and "ETA 0:02" in line
    assert len(s.getvalue().splitlines()) == 3                  # not a terminal: lines
    assert CountProgress(3, stream=io.StringIO()).eta_s() is None
    assert format_duration(3725) == "1:02:05" and format_duration(59.6) == "1:00"


_WITHOUT_DASK = ("import sys, json; sys.modules['dask'] = sys.modules['distributed'] = None\n"
                 "from skybake.core.cli import main\n"
                 "rc = main(json.loads(sys.argv[1]))\n"
                 "sys.exit(rc)\n")


def _without_dask(args, cwd):
    return subprocess.run([sys.executable, "-c", _WITHOUT_DASK, json.dumps(args)], cwd=cwd,
                          capture_output=True, text=True, timeout=300, check=False)


def test_the_local_engine_needs_no_dask(tmp_path):
    path = write_plan(tmp_path, sweep_plan(presets=["earth"], turbidities=[2.0],
                                           times=["12:00"]))
    for args in (["batch", path, "-q"], ["batch", path, "--workers", "2", "-q", "--force"],
                 ["batch", path, "--dry-run"]):
        r = _without_dask(args, tmp_path)
        assert r.returncode == 0, r.stderr
    assert len(os.listdir(tmp_path / "out" / "earth")) == 2
    r = _without_dask(["batch", path, "--engine", "dask", "--force"], tmp_path)
    assert r.returncode == 2
    assert "pip install 'skybake[cluster]'" in r.stderr


def test_an_unwritable_manifest_stops_before_any_bake(tmp_path, capsys):
    path = write_plan(tmp_path, sweep_plan(presets=["earth"], turbidities=[2.0]))
    (tmp_path / "a_file").write_text("x")
    rc = cli.main(["batch", path, "-q", "--manifest", str(tmp_path / "a_file" / "m")])
    assert rc == 2 and "manifest" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_camera_heights_above_the_ground_share_one_table_build(tmp_path):
    """A sweep over camera heights: the ground has its slice, every height above
    it reads one table set for every altitude (one precompute, not one per height)."""
    entries = "".join(f"""
[[sweep]]
output = "out/h{alt}_{{time:%H%M}}.exr"
presets = ["earth"]
places = [{{ name = "munich", lat = 48.14, lon = 11.58, timezone = "Europe/Berlin" }}]
dates = [2026-06-21]
times = ["09:00", "15:00"]
width = 32
altitude = {alt}
""" for alt in (0.0, 500.0, 3000.0, 12000.0))
    from batch_plans import DEFAULTS
    path = write_plan(tmp_path, DEFAULTS + 'cache_dir = "cache"\n' + entries)
    plan = load_batch(path)
    assert sorted({u.request.altitude_m for u in plan.units}) == [0.0, 500.0, 3000.0, 12000.0]
    rep = run_batch(plan, workers=1, progress=False)
    assert (rep.count("done"), rep.count("failed")) == (8, 0)
    assert rep.tables_computed == 2
    rows, _ = _manifest(str(tmp_path / "plan.manifest"))
    for r in rows:                          # each texture is its own height's sky
        assert os.path.getsize(os.path.join(str(tmp_path), r["file"])) == r["file_bytes"]
    skies = {}
    for u in plan.units:
        img, _ = exr.read_exr(u.request.output_exr)
        skies[(u.request.altitude_m, u.time_local)] = img
    t = sorted({k[1] for k in skies})[0]
    for lo, hi in ((500.0, 3000.0), (3000.0, 12000.0)):
        assert not np.allclose(skies[(lo, t)], skies[(hi, t)], rtol=1e-3)
