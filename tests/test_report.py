"""A run as one self-contained HTML page: ``GET /api/runs/ID/report`` and ``lcn report``, with
its settings, version, curves, evaluations beside the oracle's ceiling and recorded episodes."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from app.config import Settings
from tests.serving import run_lcn
from tests.test_api import TOKEN, client_for, wait_status

REPO = Path(__file__).resolve().parent.parent
SHORT_TRAINING = {
    "stage": 1,
    "steps": 2000,
    "eval_every": 1000,
    "eval_episodes": 200,
    "final_eval_episodes": 2000,
}


def _self_contained(page: str) -> None:
    """Opens offline: no scripts, stylesheets, images or fonts fetched from anywhere."""
    assert "<script" not in page and "<link" not in page and "<img" not in page
    assert set(re.findall(r"https?://[^\"' )]+", page)) <= {"http://www.w3.org/2000/svg"}


@pytest.fixture
def api(tmp_path):
    with client_for(Settings(data_dir=tmp_path / "data", token=TOKEN)) as client:
        yield client


@pytest.mark.slow
def test_a_training_and_an_evaluation_report_with_curves_ceiling_and_episodes(api, tmp_path):
    trained = api.post("/api/runs", json={**SHORT_TRAINING, "name": "notebook run"}).json()["id"]
    evaluated = api.post(
        "/api/evaluations", json={"baseline": "greedy", "episodes": 2000, "max_steps": [20, 50]}
    ).json()["id"]
    for run_id in (trained, evaluated):
        assert wait_status(api, run_id, ("succeeded", "failed"))["status"] == "succeeded"
    detail = api.get(f"/api/runs/{trained}").json()

    page = api.get(f"/api/runs/{trained}/report")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    html = page.text
    _self_contained(html)
    assert f"Run #{trained}: notebook run" in html
    assert detail["package_version"] in html and (detail["git_commit"] or "not recorded") in html
    assert 'aria-label="Training reward"' in html and 'aria-label="Training success rate"' in html
    assert "<polyline" in html and 'class="figure trajectory"' in html  # curves and a recorded episode
    # the evaluation beside the oracle's ceiling for stage 1 (the thesis: every target reachable)
    row = re.search(r"<td>policy_final\.pt</td>(.*?)</tr>", html).group(1)
    cells = re.findall(r'<td class="num">([^<]*)</td>', row)
    assert cells[0] == "20" and cells[4] == "100.00 %"  # step limit, ..., the ceiling
    assert '"steps": 2000' in html  # the settings, whole

    report = api.get(f"/api/runs/{evaluated}/report").text
    _self_contained(report)
    ceilings = re.findall(
        r"<td>greedy</td>(?:<td[^>]*>[^<]*</td>){4}<td class=\"num\">([\d.]+) %</td>", report
    )
    assert len(ceilings) == 2 and 97.0 < float(ceilings[0]) <= float(ceilings[1]) == 100.0  # at 20, 50 steps
    assert report.count('class="figure trajectory"') == 3  # the evaluation's replays, as Figures 28-34

    assert api.get("/api/runs/999/report").status_code == 404

    env = {"LCN_DATA_DIR": str(tmp_path / "data"), "PATH": "/usr/bin:/bin"}
    out = tmp_path / "notebook.html"
    done = run_lcn("report", trained, "--out", out, env=env)
    assert done.returncode == 0, done.stderr
    assert "self-contained" in done.stdout and out.read_text().startswith("<!doctype html>")
    missing = run_lcn("report", "999", env=env)
    assert missing.returncode == 2 and "run: no run 999 in this registry" in missing.stderr


def test_axis_labels_stay_distinct_on_any_range():
    from app.reports.svg import _fmt, _ticks

    for low, high in (
        (150_000, 250_000),
        (0, 400_000),
        (0, 2.4e6),
        (1_990_000, 2_010_000),
        (0, 1),
        (0, 2e-4),
    ):
        labels = [_fmt(t) for t in _ticks(low, high)]
        assert len(set(labels)) == len(labels) >= 2, (low, high, labels)
    assert [_fmt(t) for t in _ticks(150_000, 250_000)][:3] == ["160k", "180k", "200k"]
