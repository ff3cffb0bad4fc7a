"""Sweeps: one base training job and the points to vary, expanded into one child run per point.

A sweep spec::

    {"name": "rewards x seeds",
     "base": {"preset": "fast", "stage": 4, "steps": 20000},
     "grid": {"reward": ["thesis-code", "thesis-text"], "seed": [0, 1, 2]},
     "points": [{"dqn.lr": 0.001}, {"dqn.lr": 0.0003}]}

Every point of ``points`` (one empty point when none are given) is crossed with every
combination of the ``grid``, so the spec above makes 2 x 2 x 3 = 12 children. A key is a
training-job setting; dots reach inside one (``dqn.lr``, ``stage_overrides.0.episodes``). Every
child is validated before anything is queued, and an error names the spec field it came from.
"""

from __future__ import annotations

import copy
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from sqlalchemy.orm import Session, sessionmaker

from app.db.statuses import ACTIVE_STATUSES, RUN_STATUSES
from app.jobs.specs import TrainSpec, parse, registry_config
from app.jobs.specs.sweep import MAX_CHILDREN, SweepSpec
from lcn_core.errors import ConfigError

if TYPE_CHECKING:
    from app.db.models import Run

NOT_SWEPT = {"job", "resume_from_run", "resolved"}  # settings a sweep does not vary


@dataclass(frozen=True)
class SweepPlan:
    name: str
    spec: dict[str, Any]
    overrides: list[dict[str, Any]]  # one per child: the settings its point changed
    children: list[dict[str, Any]]  # one per child: its training job as the registry keeps it


def set_path(config: dict[str, Any], key: str, value: Any) -> None:
    """``config[a][b] = value`` for the key ``"a.b"``, making the objects on the way."""
    *parents, last = key.split(".")
    node = config
    for part in parents:
        child = node.get(part)
        if not isinstance(child, dict):
            child = node[part] = {}
        node = child
    node[last] = copy.deepcopy(value)


def child_label(override: dict[str, Any]) -> str:
    """``seed=0 reward=thesis-text``: what sets a child apart from its siblings."""
    return " ".join(f"{key}={value}" for key, value in override.items()) or "base"


def _check_key(field: str, key: str) -> str:
    if key.split(".")[0] in NOT_SWEPT:
        fixed = ", ".join(sorted(NOT_SWEPT))
        raise ConfigError(f"{field}.{key}", f"is not a setting a sweep varies ({fixed})")
    return key


def plan_sweep(spec: SweepSpec | dict[str, Any]) -> SweepPlan:
    """The children of a sweep spec, each validated; a ConfigError names the first bad field."""
    sweep = spec if isinstance(spec, SweepSpec) else parse(SweepSpec, spec)
    for key in sweep.grid:
        _check_key("grid", key)
    points = sweep.points or [{}]
    for index, point in enumerate(points):
        for key in point:
            _check_key(f"points[{index}]", key)
    base = sweep.base.model_dump(mode="json", exclude_unset=True)
    try:
        sweep.base.plan()
    except ConfigError as error:
        raise ConfigError(f"base.{error.field}", error.message) from None
    count = len(points) * math.prod(len(v) for v in sweep.grid.values())
    if count > MAX_CHILDREN:
        raise ConfigError("grid", f"makes {count} children; at most {MAX_CHILDREN} per sweep")

    overrides, children = [], []
    combos = list(itertools.product(*sweep.grid.values()))
    for index, point in enumerate(points):
        for combo in combos:
            override = {**point, **dict(zip(sweep.grid, combo, strict=True))}
            child = copy.deepcopy(base)
            for key, value in override.items():
                set_path(child, key, value)
            try:
                normalised = registry_config(parse(TrainSpec, child))
            except ConfigError as error:
                origin = _origin(error.field, point, index, sweep.grid)
                raise ConfigError(origin, f"{error.message} (child {child_label(override)})") from None
            overrides.append(override)
            children.append(normalised)
    name = sweep.name or f"sweep of {len(children)}"
    normalised_spec = {"job": "sweep", "name": name, "base": base, "grid": sweep.grid, "points": sweep.points}
    return SweepPlan(name, normalised_spec, overrides, children)


def _origin(field: str, point: dict[str, Any], index: int, grid: dict[str, Any]) -> str:
    """The spec field a child's bad setting came from: its grid axis, its point, or the base."""
    head = field.split(".")[0]
    for key in grid:
        if key.split(".")[0] == head:
            return f"grid.{key}"
    for key in point:
        if key.split(".")[0] == head:
            return f"points[{index}].{key}"
    return f"base.{field}"


def queue_sweep(
    factory: sessionmaker[Session], spec: SweepSpec | dict[str, Any], tags: Sequence[str] = ()
) -> int:
    """Validate every child, then, in one transaction, the parent run (``running`` until the last
    child ends, see :func:`settled_status`) and one queued training run per child."""
    from app.db import repository

    plan = plan_sweep(spec)
    with factory.begin() as session:
        parent = repository.create_run(session, "sweep", plan.name, plan.spec, tags=tags, status="running")
        repository.mark_running(session, parent.id, "sweep")
        children = []
        for override, job in zip(plan.overrides, plan.children, strict=True):
            child = repository.create_run(
                session,
                "train",
                f"{plan.name} · {child_label(override)}",
                job,
                tags=tags,
                status="queued",
                parent_id=parent.id,
            )
            children.append({"run_id": child.id, "overrides": override})
        parent.config = {**plan.spec, "children": children}
        return parent.id


def rejoin_sweep(session: Session, sweep_id: int, old_id: int, new_id: int) -> None:
    """A resumed child takes its place in its sweep, with the same settings; a sweep that had
    ended runs again until the resumed child does."""
    from app.db import repository

    sweep = repository.get_run(session, sweep_id)
    if sweep is None or sweep.kind != "sweep":
        return
    children = list(sweep.config.get("children", []))
    overrides = next((c["overrides"] for c in children if c["run_id"] == old_id), {})
    sweep.config = {**sweep.config, "children": [*children, {"run_id": new_id, "overrides": overrides}]}
    if sweep.status != "running":
        sweep.status, sweep.finished_at, sweep.error, sweep.exit_code = "running", None, None, None


# -- the summary ----------------------------------------------------------------------------------
def summarise(session: Session, sweep: Run) -> dict[str, Any]:
    """The table across a sweep's children: status, what each varied, its final policy's success
    at 20 steps with the 95 % interval, ranked (and its best policy's, re-measured on the same
    episodes, alongside); and the same pooled over seeds."""
    from app.db import repository

    children = repository.children_of(session, sweep.id)
    ids = [c.id for c in children]
    overrides = {c["run_id"]: c["overrides"] for c in sweep.config.get("children", [])}
    evaluations = repository.evaluations_by_run(session, ids)
    steps = repository.env_steps_of(session, ids)
    rows = []
    for child in children:
        stored = evaluations.get(child.id, [])
        evaluation = stored[0] if stored else None
        best = next((e for e in stored[1:] if e.policy_ref == "policy_best.pt"), None)
        wall = None
        if child.started_at is not None and child.finished_at is not None:
            wall = (child.finished_at - child.started_at).total_seconds()
        rows.append(
            {
                "id": child.id,
                "label": child_label(overrides.get(child.id, {})),
                "overrides": overrides.get(child.id, {}),
                "status": child.status,
                "error": child.error,
                "env_steps": steps.get(child.id, 0),
                "wall_s": wall,
                "episodes_evaluated": None if evaluation is None else evaluation.episodes,
                "max_steps": None if evaluation is None else evaluation.max_steps,
                "success_rate": None if evaluation is None else evaluation.success_rate,
                "ci_low": None if evaluation is None else evaluation.ci_low,
                "ci_high": None if evaluation is None else evaluation.ci_high,
                "mean_steps_success": None if evaluation is None else evaluation.mean_steps_success,
                "best_success_rate": None if best is None else best.success_rate,
                "best_ci_low": None if best is None else best.ci_low,
                "best_ci_high": None if best is None else best.ci_high,
            }
        )
    counts = {status: 0 for status in RUN_STATUSES}
    for row in rows:
        counts[row["status"]] += 1
    return {"counts": counts, "children": rank_children(rows), "groups": group_by_setting(rows)}


def rank_children(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Children best first by evaluation success (then the interval's low end); unevaluated last.

    Each row gains ``rank`` and ``tied_with_best``: whether its 95 % interval overlaps the best
    child's, i.e. whether the evaluation can tell it apart from the best at all.
    """

    def order(row: dict[str, Any]) -> tuple:
        unevaluated = row["success_rate"] is None
        return unevaluated, -(row["success_rate"] or 0.0), -(row["ci_low"] or 0.0), row["id"]

    ordered = sorted(rows, key=order)
    best = ordered[0] if ordered and ordered[0]["success_rate"] is not None else None
    for rank, row in enumerate(ordered, start=1):
        row["rank"] = rank if row["success_rate"] is not None else None
        row["tied_with_best"] = (
            best is not None and row["success_rate"] is not None and row["ci_high"] >= best["ci_low"]
        )
    return ordered


def group_by_setting(rows: list[dict[str, Any]], pooled: str = "seed") -> list[dict[str, Any]]:
    """Children that differ only in ``pooled`` (the seed) as one configuration: the mean success
    over its evaluated children with a 95 % t interval across them (seed-to-seed spread, which is
    what decides whether one setting beats another), best first."""
    from scipy import stats

    groups: dict[str, dict[str, Any]] = {}
    for row in rows:
        setting = {k: v for k, v in row["overrides"].items() if k != pooled}
        label = child_label(setting)
        group = groups.setdefault(label, {"label": label, "overrides": setting, "runs": [], "rates": []})
        group["runs"].append(row["id"])
        if row["success_rate"] is not None:
            group["rates"].append(row["success_rate"])
    out = []
    for group in groups.values():
        rates = group.pop("rates")
        n = len(rates)
        mean = sum(rates) / n if n else None
        low = high = mean
        if n >= 2:
            sd = math.sqrt(sum((r - mean) ** 2 for r in rates) / (n - 1))
            half = stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n)
            low, high = max(0.0, mean - half), min(1.0, mean + half)
        out.append({**group, "evaluated": n, "mean_success": mean, "ci_low": low, "ci_high": high})
    return sorted(out, key=lambda g: (g["mean_success"] is None, -(g["mean_success"] or 0.0)))


def settled_status(statuses: list[str]) -> tuple[str, str | None] | None:
    """A sweep's own end state once every child has ended (None while any is queued or running):
    failed if any child failed, succeeded if any succeeded, else cancelled or interrupted."""
    if not statuses or any(s in ACTIVE_STATUSES for s in statuses):
        return None
    failed = statuses.count("failed")
    if failed:
        return "failed", f"{failed} of {len(statuses)} children failed"
    if "succeeded" in statuses:
        return "succeeded", None
    if "interrupted" in statuses:
        return "interrupted", "no child finished: the server stopped while they ran"
    return "cancelled", None


def load_spec(path: str) -> dict[str, Any]:
    """A sweep spec from a JSON or TOML file; a ConfigError names the file and the problem."""
    import json
    import tomllib
    from pathlib import Path

    file = Path(path)
    try:
        text = file.read_text()
    except OSError as error:
        raise ConfigError("SPEC", f"cannot read {path}: {error.strerror or error}") from None
    try:
        return tomllib.loads(text) if file.suffix.lower() == ".toml" else json.loads(text)
    except (ValueError, tomllib.TOMLDecodeError) as error:
        raise ConfigError(
            "SPEC", f"{path} is not valid {file.suffix.lstrip('.') or 'JSON'}: {error}"
        ) from None


def table(summary: dict[str, Any]) -> str:
    """The ranked children and the seed-pooled settings as text (``lcn sweep``, the benchmark)."""

    def share(value: float | None) -> str:
        return "-" if value is None else f"{value:6.2%}"

    head = f"{'rank':>4} {'run':>5} {'status':<10} {'success@20':>10} {'95% interval':>17} {'best':>7}"
    lines = [f"{head} {'steps':>8}  child"]
    for row in summary["children"]:
        interval = "-" if row["ci_low"] is None else f"[{row['ci_low']:.2%}, {row['ci_high']:.2%}]"
        lines.append(
            f"{row['rank'] or '-':>4} {row['id']:>5} {row['status']:<10} {share(row['success_rate']):>10} "
            f"{interval:>17} {share(row['best_success_rate']):>7} {row['env_steps']:>8}  {row['label']}"
            f"{'  *' if row['tied_with_best'] else ''}"
        )
    lines.append("  best: the run's best periodic policy, re-measured")
    lines.append("  *: the interval overlaps the top child's")
    if any(len(group["runs"]) > 1 for group in summary["groups"]):
        lines.append("")
        lines.append(f"{'seeds':>5} {'mean success':>12} {'95% t interval':>17}  setting")
        for group in summary["groups"]:
            interval = "-" if group["evaluated"] < 2 else f"[{group['ci_low']:.2%}, {group['ci_high']:.2%}]"
            lines.append(
                f"{group['evaluated']:>5} {share(group['mean_success']):>12} {interval:>17}  {group['label']}"
            )
    return "\n".join(lines)
