"""Sweeps: the spec and its children, the summary, and running them through the local executor
and a real local Ray instance."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

from app.config import Settings
from app.db import migrate, repository
from app.db.session import open_registry
from app.db.statuses import FINISHED_STATUSES
from app.jobs.runner import JobRunner
from app.jobs.sweep import group_by_setting, plan_sweep, rank_children, settled_status, summarise
from lcn_core.errors import ConfigError
from tests.waiting import HANG_S

TINY = {
    "preset": "thesis",
    "stage": 1,
    "episodes": 12,
    "eval_every": 100_000,
    "eval_episodes": 100,
    "final_eval_episodes": 2_000,
}
# validation accepts any buffer size (the limit is the machine's memory), allocating this one raises
TOO_BIG_BUFFER = 10**13


def test_grid_and_points_expand_into_validated_children():
    plan = plan_sweep(
        {
            "name": "lr x seeds",
            "base": TINY,
            "grid": {"seed": [0, 1, 2], "reward": ["thesis-code", "thesis-text"]},
            "points": [{"dqn.lr": 0.01}, {"dqn.lr": 0.001, "stage_overrides.0.episodes": 8}],
        }
    )
    assert len(plan.children) == 2 * 3 * 2
    first, last = plan.children[0], plan.children[-1]
    assert first["dqn"] == {"lr": 0.01} and first["seed"] == 0 and first["reward"] == "thesis-code"
    assert last["dqn"] == {"lr": 0.001} and last["seed"] == 2 and last["reward"] == "thesis-text"
    assert last["stage_overrides"] == {"0": {"episodes": 8}}
    assert last["resolved"]["dqn"]["lr"] == 0.001  # each child is a normalised training job
    assert last["resolved"]["curriculum"]["stages"][0]["episodes"] == 8
    assert last["resolved"]["curriculum"]["stages"][0]["reward"] == "thesis-text"
    assert plan.overrides[1] == {"dqn.lr": 0.01, "seed": 0, "reward": "thesis-text"}
    assert plan.spec["job"] == "sweep" and plan.name == "lr x seeds"


@pytest.mark.parametrize(
    ("spec", "field", "message"),
    [
        ({"base": {"preset": "turbo"}}, "base.preset", "must be one of"),
        ({"base": TINY, "grid": {"seed": [0, -1]}}, "grid.seed", "child seed=-1"),
        ({"base": TINY, "grid": {"seed": []}}, "grid.seed", "non-empty list"),
        ({"base": TINY, "points": [{}, {"dqn.lr": -1}]}, "points[1].dqn.lr", "child dqn.lr=-1"),
        ({"base": TINY, "grid": {"resume_from_run": [1]}}, "grid.resume_from_run", "not a setting"),
        ({"base": TINY, "grid": {"seed": list(range(1001))}}, "grid", "at most 1000"),
        ({"base": TINY, "grdi": {}}, "grdi", "not a sweep setting"),
    ],
)
def test_bad_sweeps_name_the_spec_field(spec, field, message):
    with pytest.raises(ConfigError, match=message) as caught:
        plan_sweep(spec)
    assert caught.value.field == field


def _row(run_id, rate, low, high, **overrides):
    return {"id": run_id, "success_rate": rate, "ci_low": low, "ci_high": high, "overrides": overrides}


def test_summary_ranks_by_success_and_pools_seeds():
    rows = [
        _row(1, 0.50, 0.45, 0.55, lr=1, seed=0),
        _row(2, 0.90, 0.88, 0.92, lr=2, seed=0),
        _row(3, 0.89, 0.87, 0.91, lr=2, seed=1),
        _row(4, None, None, None, lr=1, seed=1),
    ]
    ranked = rank_children(rows)
    assert [r["id"] for r in ranked] == [2, 3, 1, 4]
    assert [r["rank"] for r in ranked] == [1, 2, 3, None]
    assert [r["tied_with_best"] for r in ranked] == [True, True, False, False]
    groups = group_by_setting(rows)
    assert [g["label"] for g in groups] == ["lr=2", "lr=1"]
    best = groups[0]
    assert best["evaluated"] == 2 and best["runs"] == [2, 3]
    assert best["mean_success"] == pytest.approx(0.895)
    # t interval with 1 degree of freedom: 12.706 * sd / sqrt(2), sd = 0.00707
    assert best["ci_high"] - best["mean_success"] == pytest.approx(12.706 * 0.0070711 / 2**0.5, rel=1e-3)
    assert groups[1]["evaluated"] == 1 and groups[1]["ci_low"] == groups[1]["mean_success"] == 0.5


def test_a_sweep_ends_with_its_last_child():
    assert settled_status(["succeeded", "running"]) is None
    assert settled_status(["succeeded", "cancelled"]) == ("succeeded", None)
    assert settled_status(["succeeded", "failed", "failed"]) == ("failed", "2 of 3 children failed")
    assert settled_status(["cancelled", "cancelled"]) == ("cancelled", None)
    assert settled_status(["cancelled", "interrupted"])[0] == "interrupted"


def _runner(tmp_path, database_url, **settings) -> JobRunner:
    values = {"data_dir": tmp_path, "database_url": database_url, "cancel_grace_s": 20, **settings}
    engine, factory = open_registry(Settings(**values))
    migrate.upgrade(engine)
    return JobRunner(Settings(**values), factory, poll_interval=0.2)


def _wait_settled(runner: JobRunner, sweep_id: int, timeout: float = HANG_S) -> str:
    return runner.wait_for(sweep_id, FINISHED_STATUSES, timeout=timeout)


def _children(runner: JobRunner, sweep_id: int):
    with runner.factory.begin() as session:
        return [
            (c.id, c.status, c.error, repository.episode_count(session, c.id))
            for c in repository.children_of(session, sweep_id)
        ]


def test_a_sweep_outlives_a_server_restart_and_takes_back_a_resumed_child(tmp_path, database_url):
    runner = _runner(tmp_path, database_url, run_jobs=False)
    sweep_id = runner.submit_sweep({"base": TINY, "grid": {"seed": [0, 1, 2]}})
    first, second, third = (c[0] for c in _children(runner, sweep_id))
    with runner.factory.begin() as session:
        repository.mark_running(session, first, "local:pid:1")
    with runner.factory.begin() as session:  # what the next server start does
        assert repository.mark_interrupted(session) == [first]
    runner.tick()
    assert [c[1] for c in _children(runner, sweep_id)] == ["interrupted", "queued", "queued"]
    with runner.factory.begin() as session:
        assert repository.get_run(session, sweep_id).status == "running"  # its queued children go on
        repository.finish_run(session, second, "succeeded")
        repository.finish_run(session, third, "cancelled")
    runner.tick()
    with runner.factory.begin() as session:
        assert repository.get_run(session, sweep_id).status == "succeeded"

    # resuming the interrupted child (from its checkpoint) puts the sweep back to work
    (tmp_path / "runs" / f"run-{first}").mkdir(parents=True)
    (tmp_path / "runs" / f"run-{first}" / "checkpoint.pt").write_bytes(b"a checkpoint")
    resumed = runner.resume(first)
    with runner.factory.begin() as session:
        sweep = repository.get_run(session, sweep_id)
        assert sweep.status == "running" and repository.get_run(session, resumed).parent_id == sweep_id
        summary = summarise(session, sweep)
    row = next(r for r in summary["children"] if r["id"] == resumed)
    assert row["label"] == "seed=0" and row["status"] == "queued"


@pytest.mark.slow
def test_a_sweep_runs_on_the_local_executor(tmp_path):
    runner = _runner(tmp_path, f"sqlite:///{tmp_path / 'registry.sqlite3'}", max_parallel_jobs=1)
    base = {**TINY, "eval_every": 100}  # two periodic evaluations: a best policy to report too
    sweep_id = runner.submit_sweep({"name": "seeds", "base": base, "grid": {"seed": [0, 1]}})
    assert _wait_settled(runner, sweep_id) == "succeeded"
    children = _children(runner, sweep_id)
    assert [status for _, status, _, _ in children] == ["succeeded", "succeeded"]
    assert all(count == 12 for *_, count in children)
    with runner.factory.begin() as session:
        summary = summarise(session, repository.get_run(session, sweep_id))
    assert summary["counts"]["succeeded"] == 2
    assert {row["label"] for row in summary["children"]} == {"seed=0", "seed=1"}
    assert all(row["episodes_evaluated"] == 2_000 and row["rank"] for row in summary["children"])
    assert all(row["best_success_rate"] is not None for row in summary["children"])


# -- Ray ------------------------------------------------------------------------------------------
# the Ray tests run on one test worker (scripts/test.sh hands out tests by group): each worker that
# ran one started its own Ray instance, and three of them at once cost the suite half a minute
ON_RAY = pytest.mark.xdist_group("ray")


@pytest.fixture(scope="module")
def ray_instance():
    """One real local Ray instance, with 2 CPUs, for this module's tests, started as the executor
    starts its own."""
    ray = pytest.importorskip("ray", reason="the ray extra is not installed (pip install 'lcn-lab[ray]')")
    from app.jobs.ray_executor import local_instance_options

    ray.init(**local_instance_options(Settings(), num_cpus=2))
    yield
    ray.shutdown()


@pytest.fixture
def ray_runner(ray_instance, tmp_path, database_url):
    runner = _runner(tmp_path, database_url, executor="ray")
    assert type(runner.executor).__name__ == "RayExecutor" and runner.executor.capacity() == 2
    yield runner
    for run_id in runner.executor.active():
        runner.executor.kill(run_id)


@ON_RAY
@pytest.mark.slow
def test_a_sweep_of_four_runs_completes_on_ray(ray_runner, tmp_path):
    sweep_id = ray_runner.submit_sweep({"name": "on ray", "base": TINY, "grid": {"seed": [0, 1, 2, 3]}})
    assert _wait_settled(ray_runner, sweep_id) == "succeeded"
    children = _children(ray_runner, sweep_id)
    assert [status for _, status, _, _ in children] == ["succeeded"] * 4
    for child_id, _, _, count in children:
        history = (tmp_path / "runs" / f"run-{child_id}" / "history.csv").read_text().splitlines()
        assert count == len(history) - 1 == 12  # every episode the worker trained is in the registry
    with ray_runner.factory.begin() as session:
        handles = {repository.get_run(session, c[0]).executor_handle for c in children}
        summary = summarise(session, repository.get_run(session, sweep_id))
    assert all(handle.startswith("ray:") for handle in handles) and len(handles) == 4
    assert summary["counts"]["succeeded"] == 4 and [r["rank"] for r in summary["children"]] == [1, 2, 3, 4]


@ON_RAY
@pytest.mark.slow
def test_ray_children_cancel_and_fail_alone(ray_runner):
    long = {"stage_overrides.0.episodes": 100_000, "checkpoint_every": 200}
    sweep_id = ray_runner.submit_sweep(
        {
            "name": "faults",
            "base": TINY,
            "points": [long, {"dqn.buffer_size": TOO_BIG_BUFFER}, {"seed": 5}],
        }
    )
    cancelled_id, failing_id, fine_id = (c[0] for c in _children(ray_runner, sweep_id))
    deadline = time.monotonic() + HANG_S
    while _children(ray_runner, sweep_id)[0][3] < 20:  # the long child is training
        assert time.monotonic() < deadline, "the long child never started training"
        ray_runner.tick()
        time.sleep(0.2)
    assert ray_runner.cancel(cancelled_id) == "cancelling"
    assert _wait_settled(ray_runner, sweep_id) == "failed"
    statuses = {child_id: (status, error) for child_id, status, error, _ in _children(ray_runner, sweep_id)}
    assert statuses[cancelled_id][0] == "cancelled"
    assert statuses[failing_id][0] == "failed" and "MemoryError" in statuses[failing_id][1]
    assert statuses[fine_id] == ("succeeded", None)
    with ray_runner.factory.begin() as session:
        sweep = repository.get_run(session, sweep_id)
        assert sweep.error == "1 of 3 children failed"
        cancelled = repository.get_run(session, cancelled_id)
        assert repository.episode_count(session, cancelled_id) >= 20 and cancelled.exit_code == 0


# -- the API --------------------------------------------------------------------------------------
def test_sweeps_through_the_api(tmp_path):
    from tests.test_api import TOKEN, client_for

    with client_for(Settings(data_dir=tmp_path, token=TOKEN, run_jobs=False)) as client:
        bad = client.post("/api/sweeps", json={"base": TINY, "grid": {"seed": [0, -1]}})
        assert bad.status_code == 422, bad.text
        assert bad.json()["fields"][0]["field"] == "grid.seed" and "seed=-1" in bad.json()["message"]
        bad = client.post("/api/sweeps", json={"base": {"preset": "turbo"}, "grid": {"seed": [0]}})
        assert bad.status_code == 422 and bad.json()["fields"][0]["field"] == "base.preset"
        assert client.get("/api/runs").json()["total"] == 0  # nothing queued by a refused sweep

        reply = client.post("/api/sweeps", json={"name": "api", "base": TINY, "grid": {"seed": [0, 1, 2]}})
        assert reply.status_code == 202, reply.text
        sweep = reply.json()
        sweep_id = sweep["run"]["id"]
        assert sweep["run"]["kind"] == "sweep" and sweep["run"]["status"] == "running"
        assert sweep["counts"]["queued"] == 3 and sweep["spec"]["grid"] == {"seed": [0, 1, 2]}
        assert sorted(c["label"] for c in sweep["children"]) == ["seed=0", "seed=1", "seed=2"]
        child_id = sweep["children"][0]["id"]
        child = client.get(f"/api/runs/{child_id}").json()
        assert child["parent_id"] == sweep_id and child["config"]["final_eval_episodes"] == 2_000
        assert [r["id"] for r in client.get("/api/sweeps").json()["items"]] == [sweep_id]
        assert client.get(f"/api/sweeps/{child_id}").status_code == 404  # a child is not a sweep

        assert client.post(f"/api/runs/{sweep_id}/cancel").json()["status"] == "cancelled"
        after = client.get(f"/api/sweeps/{sweep_id}").json()
        assert after["run"]["status"] == "cancelled" and after["counts"]["cancelled"] == 3
        assert client.delete(f"/api/runs/{sweep_id}").status_code == 204
        assert client.get("/api/runs").json()["total"] == 0  # the sweep went with its children


@ON_RAY
@pytest.mark.slow
def test_the_dashboard_runs_a_sweep_on_ray_when_configured(ray_instance, tmp_path):
    from tests.test_api import TOKEN, client_for

    with client_for(Settings(data_dir=tmp_path, token=TOKEN, executor="ray")) as client:
        jobs = client.get("/api/jobs").json()
        assert jobs["executor"] == "ray" and jobs["max_parallel_jobs"] == 2  # the instance's 2 CPUs
        sweep_id = client.post("/api/sweeps", json={"base": TINY, "grid": {"seed": [3, 4]}}).json()["run"][
            "id"
        ]
        deadline = time.monotonic() + HANG_S
        while (detail := client.get(f"/api/sweeps/{sweep_id}").json())["run"]["status"] == "running":
            assert time.monotonic() < deadline, detail["counts"]
            time.sleep(0.3)
    assert detail["run"]["status"] == "succeeded"
    assert [c["rank"] for c in detail["children"]] == [1, 2]
    assert all(c["episodes_evaluated"] == 2_000 and c["env_steps"] == 240 for c in detail["children"])


def test_lcn_sweep_checks_the_spec_and_queues_it(tmp_path, monkeypatch, capsys):
    import json

    from app.cli import main

    monkeypatch.setenv("LCN_DATA_DIR", str(tmp_path / "data"))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"base": TINY, "grid": {"seed": "0, 1"}}))
    with pytest.raises(SystemExit) as exited:
        main(["sweep", str(bad)])
    assert exited.value.code == 2 and "grid.seed: must be a list of values" in capsys.readouterr().err
    assert not (tmp_path / "data").exists()  # refused before anything was written
    spec = tmp_path / "sweep.toml"
    spec.write_text(
        'name = "cli"\n[base]\npreset = "thesis"\nstage = 1\nepisodes = 12\n[grid]\nseed = [4, 5]\n'
    )
    assert main(["sweep", str(spec), "--queue", "--tag", "nightly"]) == 0
    assert "2 children queued" in capsys.readouterr().out
    _, factory = open_registry(Settings(data_dir=tmp_path / "data"))
    with factory.begin() as session:
        (sweep,) = repository.list_runs(session, kind="sweep")
        children = repository.children_of(session, sweep.id)
        assert sweep.tags == ["nightly"] and [c.config["seed"] for c in children] == [4, 5]
        assert {c.status for c in children} == {"queued"}


def _parent_of(pid: int) -> int:
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])


def _descends_from_this_process(pid: int) -> bool:
    """This test process started the Ray instance, whose raylet starts the workers: another
    test's (or benchmark's) Ray instance on the machine is not ours."""
    while pid > 1:
        pid = _parent_of(pid)
        if pid == os.getpid():
            return True
    return False


def _ray_task_pids() -> list[int]:
    """This Ray instance's processes running a job (Ray names a worker after its task,
    ``ray::ray_job``)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if (entry / "cmdline").read_bytes().startswith(
                    b"ray::ray_job"
                ) and _descends_from_this_process(int(entry.name)):
                    pids.append(int(entry.name))
            except OSError:  # the process ended while we looked
                continue
    return pids


@ON_RAY
@pytest.mark.slow
def test_a_killed_ray_worker_fails_its_child_and_keeps_its_episodes(ray_runner):
    sweep_id = ray_runner.submit_sweep(
        {"base": TINY, "points": [{"stage_overrides.0.episodes": 100_000}, {"seed": 9}]}
    )
    victim, survivor = (c[0] for c in _children(ray_runner, sweep_id))
    deadline = time.monotonic() + HANG_S
    while _children(ray_runner, sweep_id)[0][3] < 20 or _children(ray_runner, sweep_id)[1][1] != "succeeded":
        assert time.monotonic() < deadline, "the long child never got going"
        ray_runner.tick()
        time.sleep(0.2)
    (pid,) = _ray_task_pids()  # only the long child is still running
    # at the dashboard's niceness (the suite's), not the 15 Ray gives its workers of its own accord
    assert os.getpriority(os.PRIO_PROCESS, pid) == Settings().worker_nice == 0
    os.kill(pid, signal.SIGKILL)
    assert _wait_settled(ray_runner, sweep_id) == "failed"
    with ray_runner.factory.begin() as session:
        run = repository.get_run(session, victim)
        assert run.status == "failed" and "Ray worker died" in run.error
        indices = [e.index for e in repository.episodes(session, victim)]
        assert len(indices) >= 20 and indices == list(range(len(indices)))  # what was flushed stays
        assert repository.get_run(session, survivor).status == "succeeded"


@ON_RAY
@pytest.mark.slow
def test_cancelling_a_ray_sweep_stops_its_running_children_and_drops_the_queued(ray_runner):
    long = {"stage_overrides.0.episodes": 100_000}
    sweep_id = ray_runner.submit_sweep({"base": TINY, "points": [long, long, {"seed": 3}]})
    deadline = time.monotonic() + HANG_S
    while min(c[3] for c in _children(ray_runner, sweep_id)[:2]) < 10:  # both slots are training
        assert time.monotonic() < deadline, "the children never got going"
        ray_runner.tick()
        time.sleep(0.2)
    assert ray_runner.cancel(sweep_id) == "cancelling"
    with ray_runner.factory.begin() as session:
        assert repository.get_run(session, sweep_id).status == "cancelled"  # at once
    deadline = time.monotonic() + HANG_S
    while ray_runner.executor.active():
        assert time.monotonic() < deadline, "the running children did not stop"
        ray_runner.tick()
        time.sleep(0.2)
    ray_runner.tick()
    children = _children(ray_runner, sweep_id)
    assert [status for _, status, _, _ in children] == ["cancelled"] * 3
    assert children[2][3] == 0 and all(count >= 10 for *_, count in children[:2])
