"""``lcn bend``: an analysis job's settings (app/jobs/specs/analysis.py) run here on a video, an
image folder or an angle CSV: the angles, the figures, the model fit, a plot."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from app.cli.options import add_spec_options, spec_from_args
from app.jobs.specs import AnalysisSettings


def add(commands: argparse._SubParsersAction) -> None:
    bend = commands.add_parser(
        "bend",
        help="bending-strip analysis: the angle per frame of a video (or a CSV), its figures, a model fit",
    )
    bend.add_argument("source", help="a video file, a folder of images, or an angle CSV from an earlier run")
    add_spec_options(
        bend,
        AnalysisSettings,
        aliases={"axis_deg": "--axis", "light_on_s": "--light-on", "light_off_s": "--light-off"},
    )
    bend.add_argument(
        "--predict",
        type=float,
        nargs=2,
        metavar=("ON", "OFF"),
        help="with the fit: the bend for this light period",
    )
    bend.add_argument("--csv", default="bending.csv", help="where to write the angles")
    bend.add_argument("--plot", default="bending.png", help="where to draw the curve")
    bend.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from app.jobs.analysis import analyse, measure
    from lcn_core.vision import bending

    settings = spec_from_args(AnalysisSettings, args)
    source = Path(args.source)
    series = measure(settings, source)
    if source.suffix.lower() != ".csv":
        series.write_csv(args.csv)
        print(f"{len(series.found)} frames, strip found in {int(series.found.sum())}; angles in {args.csv}")
    result = analyse(settings, series)
    report = {"figures": result.figures.to_dict()}
    if result.fit is not None:
        report["model"] = result.fit.to_dict()
        if args.predict:
            on, off = args.predict
            predicted = result.fit.model.angle(series.time_s, [(on, off)])
            report["prediction"] = {
                "schedule": [on, off],
                "peak_deg": float(abs(predicted - result.fit.model.baseline_deg).max()),
            }
    bending.plot_png(series, args.plot, result.figures, result.fit)
    print(json.dumps(report, indent=2))
    print(f"plot in {args.plot}")
    return 0
