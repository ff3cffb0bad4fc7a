"""The REST API against the real app: real workers, a real registry, real tokens and cookies."""

from __future__ import annotations

import hashlib
import json
import os
import re
import stat
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from app.cli import main
from app.config import Settings
from app.db import migrate, repository
from app.db.engine import make_engine
from app.main import create_app
from lcn_core.rl import load_policy
from lcn_core.sim.motion import thesis_model
from tests.budgets import QUICK
from tests.serving import free_port
from tests.waiting import HANG_S

REPO = Path(__file__).resolve().parent.parent
TOKEN = "test-token-0123456789abcdef"
BASE = "http://127.0.0.1:8000"


def client_for(settings: Settings, auth: bool = True) -> TestClient:
    headers = {"Authorization": f"Bearer {TOKEN}"} if auth else {}
    return TestClient(create_app(settings), base_url=BASE, headers=headers)


@pytest.fixture
def api(tmp_path):
    """The app with its job runner on the embedded SQLite registry."""
    with client_for(Settings(data_dir=tmp_path, token=TOKEN)) as client:
        yield client


@pytest.fixture
def queue_only(tmp_path):
    """The app with jobs left queued (``run_jobs=False``): for listing and state checks."""
    with client_for(Settings(data_dir=tmp_path, token=TOKEN, run_jobs=False)) as client:
        yield client


def wait_status(client: TestClient, run_id: int, statuses: tuple[str, ...], timeout: float = HANG_S) -> dict:
    deadline = time.monotonic() + timeout
    while True:
        run = client.get(f"/api/runs/{run_id}").json()
        if run["status"] in statuses:
            return run
        assert time.monotonic() < deadline, f"run {run_id} stayed {run['status']}"
        time.sleep(0.2)


def read_events(client: TestClient, run_id: int, last_event_id: str | None = None) -> list[tuple]:
    """(id, event, data) until the stream ends."""
    headers = {"Last-Event-ID": last_event_id} if last_event_id else {}
    events, current = [], {}
    with client.stream("GET", f"/api/runs/{run_id}/events", headers=headers, timeout=HANG_S) as stream:
        assert stream.status_code == 200
        assert stream.headers["content-type"].startswith("text/event-stream")
        for line in stream.iter_lines():
            if not line:
                if "event" in current:
                    events.append((current.get("id"), current["event"], json.loads(current["data"])))
                    if current["event"] == "end":
                        break
                current = {}
                continue
            field, _, value = line.partition(": ")
            current[field] = value
    return events


# -- a run from launch to download, on SQLite and PostgreSQL ----------------------------------------
@pytest.mark.slow
def test_launch_follow_events_evaluate_and_download(tmp_path, database_url):
    settings = Settings(data_dir=tmp_path, database_url=database_url, token=TOKEN)
    migrate.upgrade(make_engine(database_url))  # PostgreSQL is migrated explicitly; SQLite at start
    with client_for(settings) as api:
        launched = api.post("/api/runs", json={**QUICK, "name": "quick one", "tags": ["api", "smoke"]})
        assert launched.status_code == 202, launched.text
        run = launched.json()
        assert run["status"] == "queued" and run["tags"] == ["api", "smoke"] and run["name"] == "quick one"

        events = read_events(api, run["id"])
        kinds = [kind for _, kind, _ in events]
        assert kinds[0] == "status" and kinds[-1] == "end"
        episodes = [data for _, kind, data in events if kind == "episode"]
        assert [e["index"] for e in episodes] == list(range(20))  # every episode once, in order
        assert [int(i) for i, kind, _ in events if kind == "episode"] == list(range(1, 21))
        assert events[-1][2]["status"] == "succeeded" and events[-1][2]["episodes"] == 20
        statuses = [data["status"] for _, kind, data in events if kind == "status"]
        assert statuses[-1] == "succeeded"

        resumed = read_events(api, run["id"], last_event_id="15")  # reconnect after episode 15
        assert [d["index"] for _, k, d in resumed if k == "episode"] == [15, 16, 17, 18, 19]

        detail = api.get(f"/api/runs/{run['id']}").json()
        assert detail["episode_count"] == 20 and detail["last_episode"]["index"] == 19
        assert detail["config"]["resolved"]["dqn"]["lr"] == 0.01  # the thesis preset, fully resolved
        assert {a["role"] for a in detail["artifacts"]} >= {"final", "checkpoint"}
        assert detail["summary"]["stages"][0]["episodes"] == 20

        series = api.get(f"/api/runs/{run['id']}/episodes", params={"max_points": 5}).json()
        assert series["bucket"] == 4 and [e["index"] for e in series["episodes"]] == [0, 4, 8, 12, 16]
        window = api.get(f"/api/runs/{run['id']}/episodes", params={"start": 18}).json()
        assert [e["index"] for e in window["episodes"]] == [18, 19] and window["total"] == 20

        policies = api.get("/api/policies", params={"run_id": run["id"]}).json()
        final = next(p for p in policies if p["role"] == "final")
        download = api.get(final["download"])
        assert download.status_code == 200
        assert hashlib.sha256(download.content).hexdigest() == final["sha256"] == download.headers["x-sha256"]
        saved = tmp_path / "downloaded.pt"
        saved.write_bytes(download.content)
        assert load_policy(saved).meta["episodes"] == 20
        checkpoint = api.get("/api/checkpoints", params={"run_id": run["id"]}).json()[0]
        assert api.get(checkpoint["download"]).status_code == 200

        evaluation = api.post(
            "/api/evaluations",
            json={
                "policy_id": final["id"],
                "stage": 1,
                "episodes": 300,
                "max_steps": [20, 50],
                "trajectories": 2,
            },
        )
        assert evaluation.status_code == 202, evaluation.text
        evaluation_id = evaluation.json()["id"]
        assert wait_status(api, evaluation_id, ("succeeded", "failed"))["status"] == "succeeded"
        report = api.get(f"/api/evaluations/{evaluation_id}").json()
        assert [r["max_steps"] for r in report["results"]] == [20, 50]
        for result in report["results"]:
            assert result["episodes"] == 300, result
            assert 0 <= result["ci_low"] <= result["success_rate"] <= result["ci_high"] <= 1, result
        assert "policy" not in report["request"]  # the server's file path is not shown
        assert len(report["trajectories"]) == 2
        replay = api.get(f"/api/evaluations/{evaluation_id}/trajectories/1").json()
        assert replay["target"] == [150.0, 400.0] and len(replay["poses"]) == replay["steps"] + 1 >= 2
        assert replay["poses"][0]["action"] is None and replay["poses"][1]["action"] in (0, 1, 2)
        missing = api.get(f"/api/evaluations/{evaluation_id}/trajectories/2")
        assert missing.status_code == 404 and "2 recorded trajectories" in missing.json()["message"]


@pytest.mark.slow
def test_baseline_evaluation_matches_the_cli(api, tmp_path):
    launched = api.post(
        "/api/evaluations", json={"baseline": "greedy", "stage": 4, "episodes": 2000, "max_steps": [20]}
    )
    assert launched.status_code == 202
    wait_status(api, launched.json()["id"], ("succeeded",))
    result = api.get(f"/api/evaluations/{launched.json()['id']}").json()["results"][0]
    from lcn_core.rl import evaluate
    from lcn_core.rl.policies import resolve_policy

    direct = evaluate(resolve_policy("greedy"), episodes=2000, max_steps=20, seed=7, stage=4)[20]
    assert result["success_rate"] == pytest.approx(direct.success_rate)


@pytest.mark.slow
def test_cancel_a_running_run_then_resume_it(api):
    long_run = {**QUICK, "episodes": 5000, "checkpoint_every": 200}
    run_id = api.post("/api/runs", json=long_run).json()["id"]
    deadline = time.monotonic() + HANG_S
    while api.get(f"/api/runs/{run_id}").json()["episode_count"] < 30:
        assert time.monotonic() < deadline
        time.sleep(0.2)
    cancel = api.post(f"/api/runs/{run_id}/cancel")
    assert cancel.status_code == 202 and cancel.json()["status"] == "cancelling"
    cancelled = wait_status(api, run_id, ("cancelled", "failed"))
    assert cancelled["status"] == "cancelled"
    again = api.post(f"/api/runs/{run_id}/cancel")
    assert again.status_code == 409 and "cancelled" in again.json()["message"]

    resumed = api.post(f"/api/runs/{run_id}/resume")
    assert resumed.status_code == 202, resumed.text
    new = resumed.json()
    assert new["resumed_from_id"] == run_id and new["name"].endswith("(resumed)")
    api.post(f"/api/runs/{new['id']}/cancel")  # no need to train 5,000 episodes here
    assert wait_status(api, new["id"], ("cancelled", "succeeded"))["status"] in ("cancelled", "succeeded")


# -- listing, states and deletion ---------------------------------------------------------------------
@pytest.mark.slow
def test_list_filter_paginate_cancel_and_delete(queue_only):
    api = queue_only
    ids = []
    for name, tags in [("alpha sweep", ["sweep"]), ("Beta", ["sweep", "b"]), ("gamma", [])]:
        response = api.post("/api/runs", json={**QUICK, "name": name, "tags": tags})
        assert response.status_code == 202
        ids.append(response.json()["id"])
    everything = api.get("/api/runs").json()
    assert everything["total"] == 3 and [r["id"] for r in everything["items"]] == ids[::-1]
    assert [r["name"] for r in api.get("/api/runs", params={"tag": "sweep"}).json()["items"]] == [
        "Beta",
        "alpha sweep",
    ]
    assert api.get("/api/runs", params={"tag": "swee"}).json()["total"] == 0  # a whole tag, not a prefix
    assert [r["name"] for r in api.get("/api/runs", params={"q": "BET"}).json()["items"]] == ["Beta"]
    page = api.get("/api/runs", params={"limit": 2, "offset": 2}).json()
    assert page["total"] == 3 and [r["id"] for r in page["items"]] == [ids[0]]
    assert api.get("/api/runs", params={"status": "queued", "kind": "train"}).json()["total"] == 3
    assert api.get("/api/jobs").json()["queued"] == ids

    running = api.delete(f"/api/runs/{ids[0]}")
    assert running.status_code == 409 and "cancel it" in running.json()["message"]
    assert api.post(f"/api/runs/{ids[0]}/cancel").json() == {"run_id": ids[0], "status": "cancelled"}
    assert api.get("/api/runs", params={"status": "cancelled"}).json()["total"] == 1
    no_checkpoint = api.post(f"/api/runs/{ids[0]}/resume")
    assert no_checkpoint.status_code == 409 and "no checkpoint" in no_checkpoint.json()["message"]
    assert api.post(f"/api/runs/{ids[1]}/resume").status_code == 409  # queued: nothing to resume

    assert api.get(f"/api/runs/{ids[0]}").status_code == 200  # cached as a finished run ...
    assert api.delete(f"/api/runs/{ids[0]}").status_code == 204
    assert api.get(f"/api/runs/{ids[0]}").status_code == 404  # ... and forgotten when deleted
    assert api.get(f"/api/runs/{ids[0]}/episodes").status_code == 404
    assert api.get("/api/runs").json()["total"] == 2


def test_validate_and_describe_curricula(queue_only):
    api = queue_only
    assert {p["name"] for p in api.get("/api/presets").json()} == {"fast", "thesis", "thorough"}
    assert api.get("/api/presets/thesis").json()["config"]["gamma"] == 0.9
    assert api.get("/api/presets/thorough").json()["config"]["gradient_steps"] == 4
    assert {p["name"]: p["reward"] for p in api.get("/api/presets").json()} == {
        "fast": "potential",
        "thesis": "thesis-code",
        "thorough": "potential",
    }
    assert [s["stage"] for s in api.get("/api/curricula/thesis").json()["stages"]] == [1, 2, 3, 4]
    assert api.get("/api/curricula/nope").status_code == 404
    schema = api.get("/api/runs/schema").json()
    assert "curriculum_spec" in schema["properties"] and "StageSpec" in schema["$defs"]

    spec = {
        "curriculum_spec": {
            "name": "two step",
            "stages": [{"stage": 1, "episodes": 50}, {"stage": 3, "env_steps": 2000, "target": "random"}],
        },
        "dqn": {"lr": 0.002, "network": {"hidden": [32]}},
    }
    checked = api.post("/api/runs/validate", json=spec).json()
    assert checked["valid"] and checked["resolved"]["dqn"]["lr"] == 0.002
    assert checked["resolved"]["dqn"]["network"] == {"kind": "mlp", "hidden": [32], "normalize_obs": True}
    assert [s["stage"] for s in checked["resolved"]["curriculum"]["stages"]] == [1, 3]

    overridden = api.post(
        "/api/runs/validate", json={"curriculum": "thesis", "stage_overrides": {"0": {"episodes": 7}}}
    ).json()
    assert [s["episodes"] for s in overridden["resolved"]["curriculum"]["stages"]] == [7, 1200, 2000, 4500]

    def rewards(body):
        resolved = api.post("/api/runs/validate", json=body).json()["resolved"]
        return [s["reward"] for s in resolved["curriculum"]["stages"]]

    # one stage learns from its preset's reward; a curriculum names its own; `reward` overrides both
    assert rewards({"preset": "fast", "stage": 1}) == ["potential"]
    assert rewards({"preset": "thesis", "stage": 1}) == ["thesis-code"]
    assert rewards({"preset": "fast"}) == ["potential"]
    assert rewards({"preset": "thesis"}) == ["thesis-code"] * 4
    assert rewards({"preset": "fast", "stage": 2, "reward": "thesis-text"}) == ["thesis-text"]
    assert api.get("/api/runs").json()["total"] == 0  # validation queues nothing


# -- errors -------------------------------------------------------------------------------------------
ADVANCE = "model.legs.middle.advance"


def model_with_advance(**advance: object) -> dict:
    """The thesis's stage-4 model as JSON, its middle leg's advance replaced."""
    model = thesis_model(4).to_dict()
    model["legs"]["middle"]["advance"] = advance
    return model


@pytest.mark.parametrize(
    ("path", "body", "field", "allowed"),
    [
        ("/api/runs", {"seed": -1}, "seed", ">= 0"),
        ("/api/runs", {"preset": "turbo"}, "preset", "'thesis', 'fast' or 'thorough'"),
        ("/api/runs", {"stage": 1, "episodes": 0}, "episodes", ">= 1"),
        ("/api/runs", {"tags": ["no spaces"]}, "tags.0", "matches ^[A-Za-z0-9_.:-]+$"),
        ("/api/runs", {"bogus": 1}, "bogus", None),
        ("/api/runs", {"dqn": {"lr": -1}}, "dqn.lr", "in (0, 1]"),
        ("/api/runs", {"dqn": {"warp": 9}}, "dqn.warp", None),
        ("/api/runs", {"stage": 1, "curriculum": "thesis"}, "curriculum", None),
        ("/api/runs", {"stage_overrides": {"3": {"episodes": 5}}}, "stage_overrides", None),
        (
            "/api/runs",
            {"model": model_with_advance(kind="normal", mean=12, sd=-1)},
            ADVANCE + ".sd",
            "[0, inf)",
        ),
        ("/api/runs", {"model": model_with_advance(kind="gauss")}, ADVANCE, "point, uniform, triangular"),
        ("/api/evaluations", {"baseline": "greedy", "model": {"legs": {}}}, "model.legs.left", "required"),
        ("/api/evaluations", {"baseline": "greedy", "episodes": 0}, "episodes", ">= 1"),
        ("/api/evaluations", {"baseline": "greedy", "max_steps": []}, "max_steps", "at least 1 long"),
        ("/api/evaluations", {}, "policy_id", None),
        ("/api/rig/fire", {"leg": 4}, "leg", "1, 2 or 3"),
        ("/api/rig/goto", {"x_mm": 500, "y_mm": 1}, "x_mm", "<= 100"),
    ],
)
@pytest.mark.slow
def test_bad_input_is_a_422_naming_the_field(queue_only, path, body, field, allowed):
    response = queue_only.post(path, json=body)
    assert response.status_code == 422, response.text
    error = response.json()
    assert error["status"] == 422 and error["error"] == "invalid" and field in error["message"]
    named = next(f for f in error["fields"] if f["field"] == field)
    if allowed is not None:
        assert allowed in (named["allowed"] or named["message"])
    assert queue_only.get("/api/runs").json()["total"] == 0  # nothing was queued


@pytest.mark.slow
def test_unknown_ids_conflicts_and_missing_parts_share_one_format(queue_only):
    api = queue_only
    for path in [
        "/api/runs/999",
        "/api/runs/999/episodes",
        "/api/evaluations/999",
        "/api/policies/9",
        "/api/checkpoints/9/download",
        "/api/runs/999/trajectories/0",
        "/api/nowhere",
    ]:
        response = api.get(path)
        assert response.status_code == 404, path
        assert (
            set(response.json()) == {"status", "error", "message", "fields"}
            and response.json()["error"] == "not_found"
        )
    assert api.post("/api/runs/999/cancel").status_code == 404
    assert api.get("/api/runs/0").status_code == 422  # ids start at 1
    unknown_policy = api.post("/api/evaluations", json={"policy_id": 5})
    assert unknown_policy.status_code == 404 and "no policy 5" in unknown_policy.json()["message"]
    for command in ["arm", "home", "reset"]:  # controlling the rig needs its lease
        response = api.post(f"/api/rig/{command}")
        assert response.status_code == 409 and "take the rig lease first" in response.json()["message"]
    assert api.post("/api/rig/fire", json={"leg": 2}).status_code == 409  # valid, but not allowed
    for command in ["disarm", "stop", "estop"]:  # making it safe never does
        assert api.post(f"/api/rig/{command}").status_code == 200


# -- authentication, cookies, CSRF, Host and CORS ---------------------------------------------------------
def concrete_routes(app) -> list[tuple[str, str]]:
    paths = app.openapi()["paths"]
    routes = []
    for path, operations in paths.items():
        concrete = re.sub(r"\{[^}]+\}", "1", path)
        routes += [(method.upper(), concrete) for method in operations]
    return [*routes, ("GET", "/"), ("GET", "/docs"), ("GET", "/openapi.json")]


@pytest.mark.slow
def test_every_endpoint_but_health_and_login_needs_the_token(tmp_path):
    settings = Settings(data_dir=tmp_path, token=TOKEN, run_jobs=False)
    with client_for(settings, auth=False) as anonymous:
        routes = concrete_routes(anonymous.app)
        assert len(routes) > 30
        for method, path in routes:
            if (method, path) in {("GET", "/health"), ("POST", "/api/session")}:
                continue
            for headers in (
                {},
                {"Authorization": "Bearer wrong-token-xxxxxxxxxx"},
                {"Cookie": "lcn_session=forged"},
            ):
                response = anonymous.request(method, path, headers=headers, json={}, follow_redirects=False)
                assert response.status_code == 401, (method, path, headers, response.status_code)
                assert response.json()["error"] == "unauthorized"
        assert anonymous.get("/health").status_code == 200
        assert anonymous.get("/login").status_code == 200 and "Access token" in anonymous.get("/login").text
        page = anonymous.get("/", headers={"Accept": "text/html"}, follow_redirects=False)
        assert page.status_code == 303 and page.headers["location"] == "/login?next=%2F"


@pytest.mark.slow
def test_cookie_session_needs_csrf_for_changes(tmp_path):
    settings = Settings(data_dir=tmp_path, token=TOKEN, run_jobs=False)
    with client_for(settings, auth=False) as browser:
        assert browser.post("/api/session", json={"token": "wrong"}).status_code == 401
        login = browser.post("/api/session", json={"token": TOKEN})
        assert login.status_code == 204
        cookies = login.headers.get_list("set-cookie")
        session_cookie = next(c for c in cookies if c.startswith("lcn_session="))
        assert "HttpOnly" in session_cookie and "SameSite=Strict" in session_cookie
        assert TOKEN not in session_cookie  # a derived value, not the token itself
        assert browser.get("/api/runs").status_code == 200
        info = browser.get("/api/session").json()
        assert info["via"] == "cookie" and info["csrf_token"] == browser.cookies["lcn_csrf"]

        refused = browser.post("/api/runs", json=QUICK)
        assert refused.status_code == 403 and refused.json()["error"] == "csrf"
        wrong = browser.post("/api/runs", json=QUICK, headers={"X-CSRF-Token": "guess"})
        assert wrong.status_code == 403
        accepted = browser.post("/api/runs", json=QUICK, headers={"X-CSRF-Token": info["csrf_token"]})
        assert accepted.status_code == 202
        assert browser.get("/api/runs").json()["total"] == 1  # only the request with the header queued a run

        assert browser.delete("/api/session", headers={"X-CSRF-Token": info["csrf_token"]}).status_code == 204
        assert browser.get("/api/runs").status_code == 401  # logged out


@pytest.mark.slow
def test_the_printed_url_logs_in_and_drops_the_token(tmp_path):
    with client_for(Settings(data_dir=tmp_path, token=TOKEN, run_jobs=False), auth=False) as browser:
        bad = browser.get("/?token=nope", follow_redirects=False)
        assert bad.status_code == 303 and bad.headers["location"].startswith("/login?error=1")
        good = browser.get(f"/?token={TOKEN}", follow_redirects=False)
        assert good.status_code == 303 and good.headers["location"] == "/"
        assert browser.get("/").status_code == 200 and "lcn-lab" in browser.get("/").text
        assert browser.get(f"/api/runs?token={TOKEN}").status_code == 200  # by the cookie now
    with client_for(Settings(data_dir=tmp_path, token=TOKEN), auth=False) as fresh:
        assert fresh.get(f"/api/runs?token={TOKEN}").status_code == 401  # API URLs never take a token


@pytest.mark.slow
def test_host_allow_list_and_no_cors(tmp_path):
    settings = Settings(data_dir=tmp_path, token=TOKEN, run_jobs=False, allowed_hosts="lab-pc.local")
    with client_for(settings) as api:
        for host in ["evil.example", "127.0.0.1.evil.example", "attacker:8000"]:
            response = api.get("/health", headers={"Host": host})
            assert response.status_code == 400 and response.json()["error"] == "bad_host", host
        for host in ["127.0.0.1:8000", "localhost:8000", "[::1]:8000", "lab-pc.local:8000"]:
            assert api.get("/api/runs", headers={"Host": host}).status_code == 200, host

        evil = {"Origin": "http://evil.example"}
        read = api.get("/api/runs", headers=evil)
        assert "access-control-allow-origin" not in read.headers
        preflight = api.options("/api/runs", headers={**evil, "Access-Control-Request-Method": "POST"})
        assert "access-control-allow-origin" not in preflight.headers
        write = api.post("/api/runs", json=QUICK, headers=evil)
        assert write.status_code == 403 and api.get("/api/runs").json()["total"] == 0
        same_origin = api.post("/api/runs", json=QUICK, headers={"Origin": BASE})
        assert same_origin.status_code == 202


@pytest.mark.slow
def test_token_is_generated_once_with_mode_0600(tmp_path):
    with client_for(Settings(data_dir=tmp_path, run_jobs=False), auth=False) as first:
        token = first.app.state.credentials.token
    path = tmp_path / "token"
    assert path.read_text().strip() == token and len(token) >= 32
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    with client_for(Settings(data_dir=tmp_path, run_jobs=False), auth=False) as second:
        assert second.app.state.credentials.token == token  # kept across restarts
        assert second.get("/api/runs", headers={"Authorization": f"Bearer {token}"}).status_code == 200


def test_serve_refuses_other_interfaces_without_a_chosen_token(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("LCN_DATA_DIR", str(tmp_path))
    monkeypatch.delenv("LCN_TOKEN", raising=False)
    assert main(["serve", "--host", "0.0.0.0"]) == 2
    err = capsys.readouterr().err
    assert "warning: listening on 0.0.0.0" in err and "set LCN_TOKEN" in err
    assert not (tmp_path / "registry.sqlite3").exists()  # refused before anything started
    monkeypatch.setenv("LCN_TOKEN", "short")
    with pytest.raises(SystemExit) as exit_info:
        main(["serve"])
    assert exit_info.value.code == 2
    assert "LCN_TOKEN: Value error, must be at least 16 characters" in capsys.readouterr().err


# -- the real server ------------------------------------------------------------------------------------
@pytest.mark.slow
def test_lcn_serve_prints_a_login_url_and_serves_the_api(tmp_path):
    port = free_port()
    env = {**os.environ, "LCN_DATA_DIR": str(tmp_path), "PYTHONPATH": str(REPO)}
    env.pop("LCN_TOKEN", None)
    server = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--port", str(port)],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        url = None
        deadline = time.monotonic() + HANG_S
        while url is None and time.monotonic() < deadline:
            line = server.stdout.readline()
            found = re.search(r"open (http://127\.0\.0\.1:\d+/\?token=(\S+))", line)
            url = found and found.group(1)
        assert url, "lcn serve printed no login URL"
        token = url.rsplit("=", 1)[1]
        assert token == (tmp_path / "token").read_text().strip()
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=2) as reply:
                    assert json.loads(reply.read())["status"] == "ok"
                    break
            except OSError:
                assert time.monotonic() < deadline
                time.sleep(0.2)
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/api/runs", timeout=5)
        assert refused.value.code == 401
        request = urllib.request.Request(
            f"http://127.0.0.1:{port}/api/runs", headers={"Authorization": f"Bearer {token}"}
        )
        with urllib.request.urlopen(request, timeout=5) as reply:
            assert json.loads(reply.read())["total"] == 0
    finally:
        server.terminate()
        server.wait(timeout=30)
    assert server.returncode in (0, -15)


def test_settings_come_from_a_toml_file_below_the_environment(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in ("LCN_PORT", "LCN_CONFIG_FILE", "LCN_ALLOWED_HOSTS", "LCN_RUN_JOBS"):
        monkeypatch.delenv(name, raising=False)
    (tmp_path / "lcn.toml").write_text('port = 8123\nallowed_hosts = ["lab-pc"]\nrun_jobs = false\n')
    settings = Settings()
    assert (settings.port, settings.allowed_hosts, settings.run_jobs) == (8123, ["lab-pc"], False)
    monkeypatch.setenv("LCN_PORT", "9000")
    monkeypatch.setenv("LCN_ALLOWED_HOSTS", "a.lab, b.lab")
    assert Settings().port == 9000 and Settings().allowed_hosts == ["a.lab", "b.lab"]
    other = tmp_path / "elsewhere.toml"
    other.write_text("port = 7000\n")
    monkeypatch.delenv("LCN_PORT")
    monkeypatch.setenv("LCN_CONFIG_FILE", str(other))
    assert Settings().port == 7000


def test_answers_about_live_runs_expire_and_finished_ones_stay():
    import time as clock

    from app.api.cache import RunAnswerCache

    cache = RunAnswerCache(max_entries=3, live_ttl_s=0.05)
    cache.put(1, "detail", "running", b"live")
    cache.put(2, "detail", "succeeded", b"final")
    assert cache.get(1, "detail") == b"live" and cache.get(2, "detail") == b"final"
    clock.sleep(0.08)
    assert cache.get(1, "detail") is None and cache.get(2, "detail") == b"final"
    for run_id in (3, 4, 5):
        cache.put(run_id, "detail", "failed", b"x")
    assert cache.get(2, "detail") is None  # the least recently used went first
    cache.forget(5)
    assert cache.get(5, "detail") is None and cache.get(4, "detail") == b"x"


def test_an_artifact_path_outside_the_data_directory_is_never_served(tmp_path):
    from app.db.models import Artifact

    outside = tmp_path.parent / f"{tmp_path.name}-secret.txt"
    outside.write_text("not for download")
    with client_for(Settings(data_dir=tmp_path / "data", token=TOKEN, run_jobs=False)) as api:
        with api.app.state.factory.begin() as session:
            run = repository.create_run(session, "train", "planted", {"job": "train"})
            for path in (str(outside), f"../{outside.name}"):
                session.add(
                    Artifact(
                        run_id=run.id, kind="policy", role="final", path=path, sha256="0" * 64, size_bytes=1
                    )
                )
        policies = [p["id"] for p in api.get("/api/policies").json()]
        assert len(policies) == 2
        for policy_id in policies:
            answer = api.get(f"/api/policies/{policy_id}/download")
            assert answer.status_code == 404 and "outside the data directory" in answer.json()["message"]
            assert "not for download" not in answer.text


def test_logout_revokes_the_session_on_the_server_and_redirects_stay_on_this_site(tmp_path):
    from app.api.security import safe_next

    with client_for(Settings(data_dir=tmp_path, token=TOKEN, run_jobs=False), auth=False) as browser:
        assert browser.post("/api/session", json={"token": TOKEN}).status_code == 204
        stolen = browser.cookies["lcn_session"]
        csrf = browser.get("/api/session").json()["csrf_token"]
        assert browser.delete("/api/session", headers={"X-CSRF-Token": csrf}).status_code == 204
        browser.cookies.set("lcn_session", stolen)  # the cookie kept from before the logout
        replayed = browser.get("/api/runs")
        assert replayed.status_code == 401  # the old cookie is dead, not only cleared in the browser
        for evil in ("//evil.example/", "/\\evil.example/", "https://evil.example/", "/\r\nx"):
            assert safe_next(evil) == "/"
        assert safe_next("/#/run/3") == "/#/run/3"
        landed = browser.get(f"/%5Cevil.example/?token={TOKEN}", follow_redirects=False)
        assert landed.status_code == 303 and landed.headers["location"] == "/"


def test_the_public_login_route_reads_only_a_small_body(tmp_path):
    with client_for(Settings(data_dir=tmp_path, token=TOKEN, run_jobs=False), auth=False) as browser:
        huge = browser.post("/api/session", content=b'{"token": "' + b"x" * 200_000 + b'"}')
        assert huge.status_code == 413 and "larger than 4096 bytes" in huge.json()["message"]
        assert len(huge.content) < 500  # the input is not echoed back
        assert browser.post("/api/session", json={"token": TOKEN}).status_code == 204
