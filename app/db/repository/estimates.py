"""The online estimator's snapshots: each deploy run's view of its robot over the fires, and
every run's together (how a robot has aged), docs/adaptation.md."""

from __future__ import annotations

from collections.abc import Iterable
from datetime import datetime
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db.models import EstimateSnapshot

ESTIMATE_FIELDS = ("fire", "plan", "leg", "part", "mean", "sd", "ci_low", "ci_high", "weight")


def add_estimates(session: Session, run_id: int, snapshots: Iterable[tuple[int, dict[str, Any]]]) -> int:
    """Keep ``snapshots`` (the plan in use, ``OnlineEstimator.snapshot()``) of run ``run_id``,
    a row per leg and part; how many rows."""
    rows = []
    for plan, snapshot in snapshots:
        for leg, parts in snapshot["legs"].items():
            for part, estimate in parts.items():
                low, high = estimate["mean_ci95"] or (None, None)
                rows.append(
                    EstimateSnapshot(
                        run_id=run_id,
                        fire=snapshot["fires"],
                        plan=plan,
                        leg=leg,
                        part=part,
                        mean=estimate["mean"],
                        sd=estimate["sd"],
                        ci_low=low,
                        ci_high=high,
                        weight=estimate["weight"],
                        in_use_mean=estimate["in_use"]["mean"],
                        in_use_sd=estimate["in_use"]["sd"],
                    )
                )
    session.add_all(rows)
    return len(rows)


def _row(estimate: EstimateSnapshot) -> dict[str, Any]:
    return {
        "run_id": estimate.run_id,
        "at": estimate.at,
        **{name: getattr(estimate, name) for name in ESTIMATE_FIELDS},
        "in_use": {"mean": estimate.in_use_mean, "sd": estimate.in_use_sd},
    }


def estimates_of(session: Session, run_id: int) -> list[dict[str, Any]]:
    """A run's snapshots, oldest first, a row per leg and part."""
    query = select(EstimateSnapshot).where(EstimateSnapshot.run_id == run_id).order_by(EstimateSnapshot.id)
    return [_row(e) for e in session.scalars(query)]


def estimate_history(
    session: Session,
    leg: str | None = None,
    part: str | None = None,
    since: datetime | None = None,
    until: datetime | None = None,
    limit: int = 10_000,
) -> list[dict[str, Any]]:
    """Every deploy run's snapshots of ``leg``'s ``part`` (None: all) between ``since`` and
    ``until``, oldest first: a robot's ageing across its runs."""
    query = select(EstimateSnapshot)
    if leg is not None:
        query = query.where(EstimateSnapshot.leg == leg)
    if part is not None:
        query = query.where(EstimateSnapshot.part == part)
    if since is not None:
        query = query.where(EstimateSnapshot.at >= since)
    if until is not None:
        query = query.where(EstimateSnapshot.at <= until)
    query = query.order_by(EstimateSnapshot.at, EstimateSnapshot.id).limit(limit)
    return [_row(e) for e in session.scalars(query)]


def latest_estimate(session: Session) -> dict[str, Any] | None:
    """The newest snapshot any deploy run kept, in :meth:`OnlineEstimator.snapshot`'s shape
    (``legs`` -> part -> mean, sd, mean_ci95, weight, in_use) with its run, fire, plan and time;
    None when no run kept one."""
    newest = session.scalars(select(EstimateSnapshot).order_by(EstimateSnapshot.id.desc()).limit(1)).first()
    if newest is None:
        return None
    query = select(EstimateSnapshot).where(
        EstimateSnapshot.run_id == newest.run_id, EstimateSnapshot.fire == newest.fire
    )
    legs: dict[str, dict[str, Any]] = {}
    for row in session.scalars(query.order_by(EstimateSnapshot.id)):  # the last taken at that fire wins
        legs.setdefault(row.leg, {})[row.part] = {
            "mean": row.mean,
            "sd": row.sd,
            "mean_ci95": None if row.ci_low is None else [row.ci_low, row.ci_high],
            "weight": row.weight,
            "in_use": {"mean": row.in_use_mean, "sd": row.in_use_sd},
        }
    return {"run_id": newest.run_id, "fires": newest.fire, "plan": newest.plan, "at": newest.at, "legs": legs}
