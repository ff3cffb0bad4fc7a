"""Sweeps: launch one (a parent run and one training child per point), list them, and the table
that ranks the children."""

from __future__ import annotations

from fastapi import APIRouter

from app.api.deps import PageLimit, PageOffset, Registry, RunId, Runner, visible_run
from app.api.errors import responses
from app.api.schemas.runs import RunPage, RunStatus
from app.api.schemas.sweeps import SweepDetail, SweepLaunch
from app.api.views import run_out, run_page
from app.jobs.sweep import summarise

router = APIRouter(prefix="/api/sweeps", tags=["sweeps"], responses=responses(401, 422))


@router.post("", status_code=202, response_model=SweepDetail)
async def launch_sweep(body: SweepLaunch, runner: Runner) -> SweepDetail:
    """Validate every child, then queue them all; the sweep ends when its last child does."""
    sweep_id = runner.submit_sweep(body.spec(), tags=body.tags)
    with runner.session() as session:
        return sweep_detail(session, sweep_id)


@router.get("", response_model=RunPage)
async def list_sweeps(
    session: Registry,
    status: RunStatus | None = None,
    limit: PageLimit = 50,
    offset: PageOffset = 0,
) -> RunPage:
    """Newest first; a sweep's children are runs of kind ``train`` with its ``parent_id``."""
    return run_page(session, limit, offset, status=status, kind="sweep")


@router.get("/{run_id}", response_model=SweepDetail, responses=responses(404))
async def get_sweep(run_id: RunId, session: Registry) -> SweepDetail:
    """The children ranked by their final policy's success at 20 steps, and pooled over seeds.
    Cancel a sweep (and its children) with ``POST /api/runs/{id}/cancel``."""
    return sweep_detail(session, run_id)


def sweep_detail(session, run_id: int) -> SweepDetail:
    sweep = visible_run(session, run_id, kind="sweep")
    spec = {k: v for k, v in sweep.config.items() if k != "children"}
    return SweepDetail(run=run_out(sweep), spec=spec, **summarise(session, sweep))
