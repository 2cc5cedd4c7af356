"""The dataset manifest of a batch run: one row per finished bake, as CSV and JSON Lines.

Both files hold the same rows and columns (:data:`COLUMNS`), ordered as the
plan's bakes, with paths relative to the manifest's folder (``/``
separators). They are rewritten atomically (temporary file, then rename)
as bakes finish, at most every ``interval_s`` seconds and at the end, so an
interrupted run leaves a valid manifest of the bakes it finished. The CSV is
written before the JSON Lines file, so a run killed between the two renames
leaves a CSV at most one flush ahead: every row of either file stands for a
finished bake, and the JSON Lines rows are among the CSV's. The JSON
Lines file is the one read back on a rerun: a row whose ``param_hash``
matches the plan's bake and whose EXR (and PNG, if asked for) is still
there with the size written down is not baked again.
"""
from __future__ import annotations

import csv
import io
import json
import os
import time
from typing import Any

from ..fileio import atomic_write_text

__all__ = ["COLUMNS", "Manifest", "manifest_row"]

#: Columns of both manifest files. Angles in degrees, irradiance in W m^-2 on
#: the texture's radiometric scale (docs/design.md, "Units and frames"),
#: times in seconds; ``tables`` says where the model's tables came from.
COLUMNS = (
    "file", "png", "index", "entry", "place", "lat", "lon", "site_elevation_m",
    "time_utc", "time_local", "sun_elevation_deg", "sun_azimuth_deg",
    "sun_dir_x", "sun_dir_y", "sun_dir_z", "preset", "atmosphere_hash", "turbidity", "albedo",
    "model", "model_options", "width", "height", "colorspace", "exposure_ev",
    "sun_lamp_irradiance_w_m2", "sun_irradiance_w_m2", "sun_color_r", "sun_color_g",
    "sun_color_b", "sun_angle_rad", "sun_disc_in_texture", "param_hash", "tables",
    "total_s", "model_s", "sky_s", "write_s", "file_bytes", "worker", "finished_utc",
)


def manifest_row(unit: Any, result: Any, tables: str, worker: str) -> dict:
    """The manifest row of ``unit`` (:class:`core.batch.planfile.Unit`) from its
    :class:`core.pipeline.bake.BakeResult`; paths absolute (made relative on writing)."""
    r, p, s, t = unit.request, result.plan, result.sun, result.timings
    return {
        "file": os.path.abspath(result.exr_path),
        "png": os.path.abspath(result.png_path) if result.png_path else "",
        "index": unit.index, "entry": unit.label, "place": unit.place or "",
        "lat": r.latitude_deg, "lon": r.longitude_deg, "site_elevation_m": r.elevation_m,
        "time_utc": p.sun.when_utc or "", "time_local": unit.time_local or "",
        "sun_elevation_deg": p.sun.elevation_deg, "sun_azimuth_deg": p.sun.azimuth_deg,
        "sun_dir_x": s.direction[0], "sun_dir_y": s.direction[1], "sun_dir_z": s.direction[2],
        "preset": r.preset, "atmosphere_hash": unit.atmosphere_hash,
        "turbidity": p.turbidity if r.turbidity is None else r.turbidity,
        "albedo": p.ground_albedo if r.ground_albedo is None else r.ground_albedo,
        "model": r.model, "model_options": json.dumps(p.model_options, sort_keys=True,
                                                      default=repr),
        "width": p.width, "height": p.height, "colorspace": p.colorspace,
        "exposure_ev": r.exposure_ev, "sun_lamp_irradiance_w_m2": s.irradiance_w_m2,
        "sun_irradiance_w_m2": s.physical_irradiance_w_m2, "sun_color_r": s.color[0],
        "sun_color_g": s.color[1], "sun_color_b": s.color[2], "sun_angle_rad": s.angle_rad,
        "sun_disc_in_texture": int(s.in_texture), "param_hash": unit.param_hash,
        "tables": tables, "total_s": t.get("total_s"), "model_s": t.get("model_s"),
        "sky_s": t.get("sky_s"),
        "write_s": (t.get("write_exr_s") or 0.0) + (t.get("write_png_s") or 0.0),
        "file_bytes": os.path.getsize(result.exr_path), "worker": worker,
        "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


class Manifest:
    """Rows of one plan's bakes, kept in ``<stem>.csv`` and ``<stem>.jsonl``."""

    def __init__(self, stem: str, interval_s: float = 1.0) -> None:
        self.stem = os.path.abspath(stem)
        self.dir = os.path.dirname(self.stem)
        self.csv_path, self.jsonl_path = self.stem + ".csv", self.stem + ".jsonl"
        self.interval_s = interval_s
        self.rows: dict = {}          # unit index -> row (absolute paths)
        self._dirty = False
        self._last = 0.0

    # -- reading -----------------------------------------------------------------
    def previous(self) -> dict:
        """Rows of an earlier run by absolute EXR path (unreadable lines are skipped)."""
        out: dict[str, dict] = {}
        try:
            with open(self.jsonl_path, encoding="utf-8") as f:
                lines = f.readlines()
        except (FileNotFoundError, UnicodeDecodeError):
            return out
        for line in lines:
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(row, dict) and isinstance(row.get("file"), str):
                row = self._absolute(row)
                out[os.path.normcase(row["file"])] = row
        return out

    def _absolute(self, row: dict) -> dict:
        row = dict(row)
        for k in ("file", "png"):
            v = row.get(k)
            if v:
                row[k] = os.path.normpath(os.path.join(self.dir, v))
        return row

    @staticmethod
    def still_valid(row: dict, unit: Any) -> bool:
        """Whether ``row`` (of an earlier run) stands for ``unit``'s bake: same
        parameter hash, and its files are still there (the EXR with its size)."""
        r = unit.request
        if row.get("param_hash") != unit.param_hash:
            return False
        try:
            if os.path.getsize(r.output_exr) != row.get("file_bytes"):
                return False
        except OSError:
            return False
        return not r.output_png or os.path.isfile(r.output_png)

    # -- writing -----------------------------------------------------------------
    def add(self, index: int, row: dict) -> None:
        self.rows[index] = row
        self._dirty = True
        if time.monotonic() - self._last >= self.interval_s:
            self.flush()

    def _relative(self, row: dict) -> dict:
        row = dict(row)
        for k in ("file", "png"):
            v = row.get(k)
            if v:
                row[k] = os.path.relpath(v, self.dir).replace(os.sep, "/")
        return row

    def flush(self) -> None:
        """Rewrite both files (atomically) if a row was added since the last flush."""
        if not self._dirty:
            return
        rows = [self._relative(self.rows[i]) for i in sorted(self.rows)]
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=COLUMNS, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        os.makedirs(self.dir, exist_ok=True)
        atomic_write_text(self.csv_path, buf.getvalue())
        atomic_write_text(self.jsonl_path, "".join(
            json.dumps({k: row.get(k) for k in COLUMNS}) + "\n" for row in rows))
        self._dirty = False
        self._last = time.monotonic()
