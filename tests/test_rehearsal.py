"""The newcomer's rehearsal on the twin (issue: from a new robot to a fitted controller): each
finding, reproduced through the API as the panel meets it."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from app.config import Settings
from app.main import create_app
from tests.waiting import eventually

TOKEN = "rehearsal-token-0123456789"


@pytest.fixture
def rig_api(tmp_path):
    settings = Settings(data_dir=tmp_path, token=TOKEN, run_jobs=False, rig_time_scale=20.0, viser=False)
    with TestClient(create_app(settings), base_url="http://127.0.0.1:8000") as api:
        api.headers["Authorization"] = f"Bearer {TOKEN}"
        api.headers["X-Rig-Lease"] = api.post("/api/rig/lease", json={"holder": "lab"}).json()["lease_id"]
        assert api.post("/api/rig/arm").status_code == 200
        yield api


def test_every_baseline_lcn_eval_takes_deploys_and_a_bad_one_gets_one_error(rig_api):
    launch = {"episodes": 1, "max_steps": 2, "fire_duration_s": 0.01, "frame_period_s": 5.0}
    bad = rig_api.post("/api/rig/runs", json={**launch, "baseline": "greedy:200"})
    assert bad.status_code == 422
    fields = bad.json()["fields"]
    assert [f["field"] for f in fields] == ["baseline"], fields  # not also "give exactly one of ..."
    assert "greedy:DEGREES with a threshold in [0, 180]" in fields[0]["message"]
    started = rig_api.post("/api/rig/runs", json={**launch, "baseline": "greedy:30"})
    assert started.status_code == 202, started.text
    run = started.json()
    assert "greedy:30" in run["name"]
    eventually(lambda: rig_api.get(f"/api/runs/{run['id']}").json()["status"] != "running")
    detail = rig_api.get(f"/api/runs/{run['id']}").json()
    assert detail["status"] == "succeeded" and detail["config"]["baseline"] == "greedy:30", detail
