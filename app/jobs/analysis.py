"""Running an analysis spec: the strip's angle per frame (from a video, an image folder or an
angle CSV), the thesis's figures, and the photothermal model fitted to the curve. ``lcn bend``
and the analysis worker both run it from here."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from app.jobs.specs import AnalysisSettings
from lcn_core.errors import ConfigError
from lcn_core.vision import bending, strip_model


@dataclass(frozen=True)
class Analysis:
    series: bending.AngleSeries
    figures: bending.BendFigures
    fit: strip_model.ModelFit | None

    def summary(self) -> dict:
        """What the registry and summary.json keep of it."""
        return {
            "frames": len(self.series.found),
            "found": int(self.series.found.sum()),
            "figures": self.figures.to_dict(),
            "model": None if self.fit is None else self.fit.to_dict(),
        }


def measure(settings: AnalysisSettings, source: Path) -> bending.AngleSeries:
    """The angle curve: read from a CSV, or measured frame by frame from a video or images."""
    if source.suffix.lower() == ".csv":
        return bending.AngleSeries.read_csv(source)
    if settings.base is None:
        raise ConfigError("base", "a video needs the strip's fixed base point (x, y) in pixels")
    frames, video_fps = bending.read_frames(source)
    fps = settings.fps or video_fps
    if fps is None:
        raise ConfigError("fps", "images carry no frame rate: give fps")
    return bending.measure_angles(frames, tuple(settings.base), settings.axis_deg, fps)


def analyse(settings: AnalysisSettings, series: bending.AngleSeries) -> Analysis:
    """The figures (light on and off found from the curve unless given) and, with ``fit``, the
    model; its light-off is the one given, or fitted (the curve's plateau end only bounds it: a
    strip held at the substrate leaves it after the light went off)."""
    figures = bending.analyse(series, settings.light_on_s, settings.light_off_s)
    fit = None
    if settings.fit:
        found = series.found
        fit = strip_model.fit_model(
            series.time_s[found],
            series.angle_deg[found],
            figures.light_on_s,
            settings.light_off_s,
            contact=settings.contact,
            plateau_end_s=figures.light_off_s,
        )
    return Analysis(series, figures, fit)


def stored_curves(run_dir: Path, summary: dict | None) -> tuple[dict | None, list[float] | None]:
    """A finished analysis's angle series (``angles.csv``: time, angle or None where the strip
    was not found) and its fitted model's curve at the same times, for the API and the report."""
    angles = run_dir / "angles.csv"
    if not angles.is_file():
        return None, None
    measured = bending.AngleSeries.read_csv(angles)
    series = {
        "time_s": measured.time_s.tolist(),
        "angle_deg": [
            None if not ok else float(a) for a, ok in zip(measured.angle_deg, measured.found, strict=True)
        ],
        "found": measured.found.tolist(),
    }
    curve = None
    if summary and summary.get("model"):
        model = strip_model.StripModel(**summary["model"]["parameters"])
        curve = model.angle(measured.time_s, summary["model"]["schedule"]).tolist()
    return series, curve
