"""The service and the ``lcn`` command as a user meets them."""

from __future__ import annotations

import json
import subprocess
import time
import urllib.request
from pathlib import Path

import cv2
import pytest
from fastapi.testclient import TestClient

from app.cli import main
from app.config import Settings
from app.main import create_app
from tests.serving import LCN, free_port, run_lcn
from tests.waiting import HANG_S

REPO = Path(__file__).resolve().parent.parent


def test_health_and_index(tmp_path):
    with TestClient(create_app(Settings(data_dir=tmp_path)), base_url="http://127.0.0.1:8000") as client:
        health = client.get("/health")
        token = client.app.state.credentials.token
        page = client.get("/", headers={"Authorization": f"Bearer {token}"})
    assert (tmp_path / "registry.sqlite3").is_file()  # the embedded registry is created at start
    assert health.status_code == 200
    assert health.json()["status"] == "ok" and health.json()["simulator"] == "LCNSwimmer-v0"
    assert page.status_code == 200 and "lcn-lab" in page.text


@pytest.mark.slow
def test_help_lists_the_subcommands():
    done = run_lcn("--help")
    assert done.returncode == 0, done.stderr
    assert "serve" in done.stdout and "sim" in done.stdout


@pytest.mark.slow
def test_sim_prints_a_summary_and_draws_a_trajectory(tmp_path, capsys):
    png = tmp_path / "episode.png"
    assert main(["sim", "--stage", "4", "--episodes", "2000", "--render", str(png)]) == 0
    out = capsys.readouterr().out
    assert "episodes          2000" in out and "reached target" in out
    image = cv2.imread(str(png))
    assert image is not None and image.shape == (500, 500, 3)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["sim", "--episodes", "0"], "episodes: must be a whole number in [1, inf]"),
        (["sim", "--max-steps", "-3"], "max_steps: must be a whole number in [1, inf]"),
        (["sim", "--target", "0", "0"], "target: must lie inside the boundary circle"),
        (["sim", "--stage", "7"], "argument --stage: invalid choice"),
        (["sim", "--reward", "lots"], "argument --reward: invalid choice"),
        (["serve", "--port", "http"], "argument --port: invalid int value"),
    ],
)
@pytest.mark.slow
def test_bad_arguments_exit_2_with_a_message(argv, message):
    result = run_lcn(*argv)
    assert result.returncode == 2
    assert message in result.stderr


@pytest.mark.slow
def test_lcn_serve_answers_health_over_tcp(tmp_path):
    port = free_port()
    env = {"LCN_DATA_DIR": str(tmp_path / "data"), "PATH": "/usr/bin:/bin"}
    server = subprocess.Popen(
        [*LCN, "serve", "--port", str(port)],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    try:
        deadline = time.monotonic() + HANG_S
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=1) as reply:
                    assert json.load(reply)["status"] == "ok"
                    break
            except OSError:
                assert server.poll() is None, server.stdout.read().decode()
                assert time.monotonic() < deadline, "server did not answer within 30 s"
                time.sleep(0.2)
        assert (tmp_path / "data").is_dir()
    finally:
        server.terminate()
        server.wait(timeout=10)


def test_server_start_marks_runs_of_a_dead_server_interrupted(tmp_path):
    from app.db import repository
    from app.db.session import open_registry

    settings = Settings(data_dir=tmp_path)
    _, factory = open_registry(settings)
    with factory.begin() as session:
        run = repository.create_run(session, "train", "left running", {})
        repository.mark_running(session, run.id, "pid:999999")
    with TestClient(create_app(settings)):
        pass
    with factory.begin() as session:
        stored = repository.get_run(session, run.id)
        assert stored.status == "interrupted" and "server stopped" in stored.error


@pytest.mark.slow
def test_lcn_train_records_into_the_registry_and_runs_reads_it(tmp_path):
    env = {"LCN_DATA_DIR": str(tmp_path), "PATH": "/usr/bin:/bin"}
    train = subprocess.run(
        [
            *LCN,
            "train",
            "--preset",
            "thesis",
            "--stage",
            "1",
            "--episodes",
            "40",
            "--quiet",
            "--eval-every",
            "500",
            "--final-eval-episodes",
            "1000",
        ],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
    )
    assert train.returncode == 0, train.stderr
    assert "(registry run 1)" in train.stdout and (tmp_path / "runs" / "run-1" / "policy_final.pt").is_file()
    listed = run_lcn("runs", "list", env=env)
    assert listed.returncode == 0 and "succeeded" in listed.stdout and "      40  stage 1" in listed.stdout
    shown = run_lcn("runs", "show", "1", env=env)
    assert shown.returncode == 0, shown.stderr
    assert (
        "episodes recorded: 40" in shown.stdout and "policy final: runs/run-1/policy_final.pt" in shown.stdout
    )
    assert "evaluation policy_final.pt: success@20" in shown.stdout
    missing = run_lcn("runs", "show", "7", env=env)
    assert missing.returncode == 2 and "run_id: no run 7" in missing.stderr
