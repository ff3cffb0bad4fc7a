"""The fire log: every fire of a leg, with the pose before and after, for identification."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from sqlalchemy import func, or_, select
from sqlalchemy.orm import Session

from app.db.models import FireRecord
from lcn_core.identification.fires import Fire

FIRE_FIELDS = ("leg", "x0", "y0", "a0", "x1", "y1", "a1", "on_time_s", "power_w")


def add_fires(
    session: Session, fires: Iterable[Fire], source: str, run_id: int | None = None, hit: str | None = None
) -> int:
    """Keep ``fires``; how many."""
    rows = [
        FireRecord(
            run_id=run_id, source=source[:100], hit=hit, **{name: getattr(f, name) for name in FIRE_FIELDS}
        )
        for f in fires
    ]
    session.add_all(rows)
    return len(rows)


def fires_of(session: Session, run_ids: Sequence[int] = (), by_hand: bool = False) -> list[Fire]:
    """The fires of these runs (closed loops, imports), and with ``by_hand`` those fired outside
    any run (the panel, the console, the API), oldest first."""
    conditions = []
    if run_ids:
        conditions.append(FireRecord.run_id.in_(list(run_ids)))
    if by_hand:
        conditions.append(FireRecord.run_id.is_(None))
    if not conditions:
        return []
    query = select(FireRecord).where(or_(*conditions)).order_by(FireRecord.id)
    return [Fire(**{name: getattr(row, name) for name in FIRE_FIELDS}) for row in session.scalars(query)]


def fire_counts(session: Session, run_ids: Sequence[int]) -> dict[int, int]:
    """Per run, its fires in the log (what an explore run reports instead of a success rate)."""
    if not run_ids:
        return {}
    query = (
        select(FireRecord.run_id, func.count())
        .where(FireRecord.run_id.in_(run_ids))
        .group_by(FireRecord.run_id)
    )
    return dict(session.execute(query).all())
