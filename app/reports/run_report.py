"""A run as one self-contained HTML page for the lab notebook (``lcn report``,
``GET /api/runs/ID/report``): its settings, version and commit, the motion model it trained on,
the training curves, the evaluations with their intervals and the oracle's ceiling beside them,
recorded episodes drawn as the thesis's Figures 28-34, and for an analysis its angle curve,
figures and fitted model. Figures are inline SVG: the file opens offline, anywhere."""

from __future__ import annotations

import json
from html import escape
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from app.config import Settings
from app.db import repository
from app.db.models import Evaluation, Run
from app.jobs.analysis import stored_curves
from app.jobs.evaluate import oracle_ceiling
from app.jobs.specs import EvaluateSpec, from_registry
from app.jobs.specs.common import motion_model
from app.reports.svg import STYLE, Series, line_chart, trajectory_figure
from lcn_core.errors import ConfigError
from lcn_core.sim.motion import COMPONENTS, LEGS, MotionModel
from lcn_core.sim.params import DEFAULT_PARAMS

CURVE_POINTS = 1000  # the training curves' points (bucket means of a long run)
SMOOTHING_SHARE = 0.02  # the rolling mean spans this share of the run (at least 5 episodes)
TRAJECTORIES_SHOWN = 6
CEILING_EPISODES = 100_000  # starts the oracle's ceiling is taken over (what the evaluation used, at most)

PAGE_STYLE = """
body { font: 14px/1.45 system-ui, sans-serif; color: #1d2733; max-width: 1000px; margin: 24px auto;
  padding: 0 16px; }
h1 { font-size: 22px; } h2 { font-size: 17px; margin-top: 28px; border-bottom: 1px solid #dde3ea; }
table { border-collapse: collapse; margin: 8px 0; }
td, th { padding: 3px 10px; border-bottom: 1px solid #eceff2; }
th { text-align: left; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
pre { background: #f6f8fa; padding: 8px; overflow-x: auto; font-size: 12px; }
.muted { color: #6b7785; } .figures { display: flex; flex-wrap: wrap; gap: 8px; }
"""


def _relaxation(relaxation: dict | None) -> str:
    """The bending fit's choice of one relaxation time or two, with its evidence (docs/bending.md)."""
    if not relaxation:
        return ""
    times = "two times, a fast fall and a slow tail" if relaxation["time_scales"] == 2 else "one time"
    return (
        f" Relaxation: {times} (evidence for a second {relaxation['evidence']:.1f}, "
        f"needs {relaxation['threshold']:.1f})."
    )


def _snap(snap: dict | None) -> str:
    """The bending fit's choice of the snap onto the substrate, with its evidence (docs/bending.md)."""
    if not snap:
        return ""
    taken = "taken, the substrate pulls the strip in" if snap["taken"] else "not taken"
    return (
        f" Snap onto the substrate: {taken} (evidence {snap['evidence']:.1f}, needs {snap['threshold']:.1f})."
    )


def _table(head: list[str], rows: list[list[Any]], numeric_from: int = 1) -> str:
    header = "".join(f"<th>{escape(h)}</th>" for h in head)
    body = "".join(
        "<tr>"
        + "".join(
            f'<td class="num">{escape(str(c))}</td>' if i >= numeric_from else f"<td>{escape(str(c))}</td>"
            for i, c in enumerate(row)
        )
        + "</tr>"
        for row in rows
    )
    return f"<table><thead><tr>{header}</tr></thead><tbody>{body}</tbody></table>"


def _rate(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.2f} %"


def _rolling(values: np.ndarray, window: int) -> np.ndarray:
    """The mean of the last ``window`` points (fewer at the start), NaN-aware."""
    finite = np.isfinite(values)
    sums = np.concatenate([[0.0], np.cumsum(np.where(finite, values, 0.0))])
    counts = np.concatenate([[0], np.cumsum(finite)])
    index = np.arange(1, len(values) + 1)
    start = np.maximum(index - window, 0)
    n = counts[index] - counts[start]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, (sums[index] - sums[start]) / np.maximum(n, 1), np.nan)


def _nulls(values: np.ndarray) -> list[float | None]:
    return [float(v) if np.isfinite(v) else None for v in values]


def _model_table(model: MotionModel) -> str:
    rows = []
    for leg in LEGS:
        for part in COMPONENTS:
            d = model.leg(leg).component(part)
            if d.kind == "point" and d.a == 0.0:
                continue
            rows.append([leg, part, d.kind, f"{d.mean:.3g}", f"{d.sd:.3g}"])
    return f"<p>{escape(model.name)}</p>" + _table(["Leg", "Part", "Distribution", "Mean", "SD"], rows, 3)


def _training_model(run: Run) -> MotionModel | None:
    data = run.config.get("model") if run.kind in ("train", "evaluate", "deploy") else None
    return None if data is None else MotionModel.from_dict(data)


def _curves(session: Session, run_id: int) -> str:
    last = repository.last_episode(session, run_id)
    if last is None:
        return '<p class="muted">No episodes recorded.</p>'
    total = last.index + 1
    bucket = max(1, -(-total // CURVE_POINTS))
    rows = (
        repository.episode_rows(session, run_id, 0, total)
        if bucket == 1
        else repository.episode_buckets(session, run_id, 0, total, bucket)
    )
    x = [float(r["index"]) for r in rows]
    steps = [float(r["env_steps"] or 0) for r in rows]
    reward = np.array([np.nan if r["episode_return"] is None else r["episode_return"] for r in rows], float)
    success = np.array([float(r["success"]) for r in rows])
    q0 = np.array([np.nan if r.get("q0") is None else r["q0"] for r in rows], float)
    window_episodes = max(5, int(SMOOTHING_SHARE * total))
    window = max(1, round(window_episodes / bucket))
    note = f"{total:,} episodes" + (f", {bucket} to a point" if bucket > 1 else "")
    return (
        f'<p class="muted">{note}; rolling means over {window_episodes:,} episodes.</p><div class="figures">'
        + line_chart(
            [
                Series("reward", x, _nulls(reward), faint=True),
                Series("reward (rolling mean)", x, _nulls(_rolling(reward, window))),
                Series("Q0 (rolling mean)", x, _nulls(_rolling(q0, window)), dashed=True),
            ],
            "episode",
            "reward / Q0",
            "Training reward",
        )
        + line_chart(
            [Series("success (rolling)", steps, _nulls(_rolling(success, window)))],
            "env steps",
            "success rate",
            "Training success rate",
            y_range=(0.0, 1.0),
        )
        + "</div>"
    )


def _ceiling(run: Run, evaluation: Evaluation) -> float | None:
    """The oracle's ceiling for an evaluation's environment: as recorded, else solved now (the
    simulated runs; a rig's episodes have no known model)."""
    recorded = (evaluation.env_config or {}).get("ceiling")
    if recorded is not None:
        return float(recorded)
    try:
        if run.kind == "evaluate":
            spec = from_registry(run.config)
            assert isinstance(spec, EvaluateSpec)
            env = (spec.stage, spec.env_target(), spec.forward_noise, motion_model(spec.model), spec.seed)
            episodes = min(spec.episodes, CEILING_EPISODES)
        elif run.kind == "train":
            last = (run.config.get("resolved") or {}).get("curriculum", {}).get("stages", [{}])[-1]
            env = (
                last["stage"],
                last.get("target"),
                last.get("forward_noise", "after"),
                _training_model(run),
                0,
            )
            episodes = min(evaluation.episodes, CEILING_EPISODES)
        else:
            return None
    except (ConfigError, KeyError, IndexError, TypeError, ValueError):
        return None
    stage, target, forward_noise, model, seed = env
    return oracle_ceiling(stage, target, forward_noise, model, episodes, seed, evaluation.max_steps)


EVALUATION_COLUMNS = [
    "Policy",
    "Step limit",
    "Episodes",
    "Success",
    "95 % interval",
    "Oracle ceiling",
    "Mean steps",
]


def _evaluations(session: Session, run: Run) -> str:
    rows = []
    for e in repository.evaluations_of(session, run.id):
        top = _ceiling(run, e)
        rows.append(
            [
                e.policy_ref,
                e.max_steps,
                f"{e.episodes:,}",
                _rate(e.success_rate),
                f"{_rate(e.ci_low)} – {_rate(e.ci_high)}",
                _rate(top),
                "–" if e.mean_steps_success is None else f"{e.mean_steps_success:.1f}",
            ]
        )
    if not rows:
        return '<p class="muted">No evaluations.</p>'
    if run.kind == "deploy":
        rows_note = (
            '<p class="muted">No oracle ceiling for a closed loop: its episodes start where the rig\'s robot '
            "is, not from a distribution the oracle can be solved over.</p>"
        )
        return _table(EVALUATION_COLUMNS, rows) + rows_note
    head = EVALUATION_COLUMNS
    if run.config.get("model_samples"):
        rows_note = (
            '<p class="muted">This training evaluated on its plausible robots (one per episode); the '
            "ceiling is the fitted model's.</p>"
        )
    else:
        rows_note = ""
    return (
        _table(head, rows)
        + rows_note
        + (
            '<p class="muted">The oracle ceiling is the best success any controller can reach within the '
            "step limit from the same start distribution (dynamic programming on the motion model).</p>"
        )
    )


def _changes(session: Session, run_id: int) -> str:
    """An adaptive closed loop's alarms and re-plans, from the audit log (docs/adaptation.md)."""
    entries = repository.deploy_audit(session, run_id, ("robot-changed", "re-plan"))
    if not entries:
        return "<p>No change noticed: the robot moved as the plan it started with expected.</p>"
    rows = []
    for entry in entries:
        a = entry.arguments
        if entry.command == "robot-changed":
            what = f"{a['leg']} {a['part']} {a['direction']}: {a['was']:.2f} → {a['now']:.2f}"
            rows.append(
                [a["fire"], "alarm", what, f"from about fire {a['began']}; CUSUM {a['evidence']:.1f}"]
            )
        else:
            rows.append(
                [a["fire"], "re-plan", f"plan {a['version']} in use", f"asked at fire {a['asked_at']}"]
            )
    return _table(["Fire", "", "What", "Evidence"], rows, numeric_from=9)


def _ageing(session: Session, run_id: int) -> str:
    """Each moving part of each leg against the fire count: the estimate's mean with its 95 %
    band and the model in use, from the run's snapshots (docs/adaptation.md)."""
    series: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for row in repository.estimates_of(session, run_id):
        if row["in_use"]["mean"] != 0.0 or row["in_use"]["sd"] != 0.0:  # a part that moves
            series.setdefault((row["leg"], row["part"]), []).append(row)
    if not series:
        return '<p class="muted">No estimate kept (the run fired too few times).</p>'
    figures = []
    for (leg, part), rows in series.items():
        fires = [r["fire"] for r in rows]
        figures.append(
            line_chart(
                [
                    Series("estimate", fires, [r["mean"] for r in rows]),
                    Series("95 % low", fires, [r["ci_low"] for r in rows], faint=True),
                    Series("95 % high", fires, [r["ci_high"] for r in rows], faint=True),
                    Series("model in use", fires, [r["in_use"]["mean"] for r in rows], dashed=True),
                ],
                "fire",
                part,
                f"{leg} leg: {part}",
            )
        )
    return "".join(figures)


def _trajectories(session: Session, run_id: int) -> str:
    count = len(repository.trajectories_of(session, run_id))
    if not count:
        return '<p class="muted">No recorded episodes.</p>'
    circle = DEFAULT_PARAMS.circle
    mission = repository.get_run(session, run_id).config.get("mission")  # a mission's flights: its course
    figures = []
    for index in range(min(count, TRAJECTORIES_SHOWN)):
        replay = repository.trajectory_replay(session, run_id, index)
        poses = [(p["x"], p["y"], p["a"]) for p in replay["poses"]]
        title = f"episode {index}: {replay['outcome']} after {replay['steps']} steps"
        figures.append(
            trajectory_figure(
                poses,
                tuple(replay["target"]),
                (circle.cx, circle.cy, circle.radius),
                title,
                DEFAULT_PARAMS.proximity,
                mission,
            )
        )
    more = (
        f'<p class="muted">{count - TRAJECTORIES_SHOWN} more recorded.</p>'
        if count > TRAJECTORIES_SHOWN
        else ""
    )
    return f'<div class="figures">{"".join(figures)}</div>{more}'


def _analysis(settings: Settings, run: Run) -> str:
    summary = (settings.run_summary(run.id) or {}).get("analysis")
    if summary is None:
        return '<p class="muted">The analysis has not finished.</p>'
    series, curve = stored_curves(settings.run_dir(run.id), summary)
    parts = []
    if series is not None:
        lines = [Series("measured angle", series["time_s"], series["angle_deg"])]
        if curve is not None:
            lines.append(Series("fitted model", series["time_s"], curve, dashed=True))
        parts.append(line_chart(lines, "time (s)", "angle (deg)", "Strip angle"))
    figures = summary.get("figures") or {}
    parts.append(_table(["Figure", "Value"], [[k, v] for k, v in figures.items()]))
    model = summary.get("model")
    if model:

        def end(x: float | None, open_as: str) -> str:
            return open_as if x is None else f"{x:.4g}"

        rows = [
            [
                name,
                f"{p['value']:.4g}" if p["determined"] else "not determined",
                f"{end(p['ci95'][0], '-inf')} – {end(p['ci95'][1], 'inf')}",
            ]
            for name, p in model.get("intervals", {}).items()
        ]
        parts.append(
            "<h3>Fitted model</h3>"
            + _table(["Parameter", "Value", "95 % interval (profile likelihood)"], rows)
            + f"<p>RMS error {model['rms_deg']:.2f} degrees (frame noise {model.get('noise_deg', 0):.2f}); "
            f"light off {model.get('light_off_s', 0):.2f} s.{_relaxation(model.get('relaxation'))}"
            f"{_snap(model.get('snap'))}</p>"
            + "".join(f'<p class="muted">{escape(w)}</p>' for w in model.get("warnings", []))
        )
    return "".join(parts)


def run_report(session: Session, settings: Settings, run: Run) -> str:
    """The HTML page (see the module docstring)."""
    facts = [
        ["Kind", run.kind],
        ["Status", run.status],
        ["Created", run.created_at],
        ["Started", run.started_at or "–"],
        ["Finished", run.finished_at or "–"],
        ["lcn-lab version", run.package_version],
        ["Commit", run.git_commit or "not recorded"],
    ]
    if run.kind == "deploy":  # a closed loop: on which rig, by what, for which robot
        controller = run.config.get("baseline") or f"policy {run.config.get('policy_id')}"
        planned_for = _training_model(run)
        robot = f"{planned_for.name} (the oracle's plan)" if planned_for is not None else "the rig's stage"
        facts += [
            ["Rig", run.config.get("rig", "not recorded")],
            ["Controller", controller],
            ["Robot model", robot],
        ]
    sections = [
        f"<h1>Run #{run.id}: {escape(run.name)}</h1>",
        _table(["", ""], facts, numeric_from=9),
    ]
    model = _training_model(run)
    if model is not None:
        sections.append(f"<h2>The motion model it {'trained' if run.kind == 'train' else 'ran'} on</h2>")
        sections.append(_model_table(model))
        samples = run.config.get("model_samples") or 0
        if samples:
            sections.append(
                f"<p>Each episode moved by one of {samples} plausible robots drawn from its intervals.</p>"
            )
    if run.kind == "train":
        sections.append("<h2>Training curves</h2>" + _curves(session, run.id))
    if run.kind == "analysis":
        sections.append("<h2>Bending analysis</h2>" + _analysis(settings, run))
    if run.kind == "deploy" and run.config.get("adaptive"):
        sections.append("<h2>The robot's ageing</h2>" + _ageing(session, run.id))
        sections.append("<h2>The robot's changes</h2>" + _changes(session, run.id))
    if run.kind in ("train", "evaluate", "deploy"):
        sections.append("<h2>Evaluations</h2>" + _evaluations(session, run))
        sections.append("<h2>Recorded episodes</h2>" + _trajectories(session, run.id))
    sections.append(
        f"<h2>Settings</h2><pre>{escape(json.dumps(run.config, indent=2, default=str), quote=False)}</pre>"
    )
    return (
        '<!doctype html><html lang="en"><head><meta charset="utf-8">'
        f"<title>lcn-lab run {run.id}: {escape(run.name)}</title><style>{PAGE_STYLE}{STYLE}</style></head>"
        f"<body>{''.join(sections)}</body></html>"
    )
