"""Background jobs with real worker processes: queue, limit, cancel, kills, resume."""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from fastapi.testclient import TestClient

from app.config import Settings
from app.db import migrate, repository
from app.db.session import open_registry
from app.jobs.errors import RunConflict
from app.jobs.runner import JobRunner
from app.main import create_app
from lcn_core.errors import ConfigError
from lcn_core.rl import load_policy
from tests.budgets import QUICK
from tests.serving import free_port
from tests.waiting import HANG_S, eventually

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture
def jobs(tmp_path, database_url):
    """A runner on SQLite and on PostgreSQL; its workers open the same database by URL."""
    settings = Settings(data_dir=tmp_path, database_url=database_url, max_parallel_jobs=1, cancel_grace_s=15)
    engine, factory = open_registry(settings)
    migrate.upgrade(engine)  # PostgreSQL is migrated explicitly (`lcn db upgrade`); SQLite already is
    runner = JobRunner(settings, factory, poll_interval=0.2)
    yield runner
    for run_id in runner.executor.active():
        runner.executor.kill(run_id)


def status_of(runner: JobRunner, run_id: int):
    with runner.factory.begin() as session:
        run = repository.get_run(session, run_id)
        return run.status, repository.episode_count(session, run_id), run


def wait_until(predicate, runner: JobRunner | None, timeout: float = HANG_S) -> None:
    """Poll ``predicate``, ticking ``runner`` in between (None: someone else runs the jobs)."""
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        if runner is not None:
            runner.tick()
        time.sleep(0.2)


def test_bad_job_configs_are_rejected_before_queueing(jobs):
    for config, message in [
        ({"preset": "turbo"}, "preset: must be one of"),
        ({"stage": 1, "steps": -5}, "steps: must be >= 1; got -5"),
        ({"stage": 9}, "stage: must be one of 1, 2, 3 or 4; got 9"),
        ({"speed": "max"}, "speed: is not a training job setting"),
    ]:
        with pytest.raises(ConfigError, match=message):
            jobs.submit_training(config)
    with jobs.factory.begin() as session:
        assert repository.list_runs(session) == []


@pytest.mark.slow
def test_queue_order_and_parallel_limit(jobs):
    ids = [jobs.submit_training(QUICK, name=f"job {i}") for i in range(3)]
    most_running = 0

    def all_done():
        nonlocal most_running
        statuses = [status_of(jobs, i)[0] for i in ids]
        most_running = max(most_running, statuses.count("running"))
        return all(s == "succeeded" for s in statuses)

    wait_until(all_done, jobs, timeout=HANG_S)
    assert most_running == 1
    runs = [status_of(jobs, i)[2] for i in ids]
    for earlier, later in itertools.pairwise(runs):
        assert later.started_at >= earlier.finished_at  # FIFO, one at a time
    for run_id in ids:
        _, episodes, run = status_of(jobs, run_id)
        assert episodes == 20 and run.exit_code == 0
        assert (jobs.settings.data_dir / "runs" / f"run-{run_id}" / "policy_final.pt").is_file()


def _parent_of(pid: int) -> int:
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])


@pytest.mark.slow
def test_a_worker_forked_from_the_launcher_reads_as_its_own_process(tmp_path):
    """The local executor forks each worker from the launcher (app/jobs/launcher.py): its
    parent is the launcher, not the server; a kill reads as a Popen's would; and where the
    launcher is not used (no fork) the worker is a fresh process of the server's own."""
    settings = Settings(data_dir=tmp_path)
    _, factory = open_registry(settings)
    runner = JobRunner(settings, factory, poll_interval=0.05)
    long = {"preset": "fast", "stage": 4, "steps": 5_000_000, "eval_every": 10**7}
    forked = runner.submit_training(long)
    wait_until(lambda: status_of(runner, forked)[1] > 0, runner)
    pid = runner.executor.processes[forked].pid
    assert status_of(runner, forked)[2].executor_handle == f"local:pid:{pid}"
    assert _parent_of(pid) == runner.executor.launcher.start_process().pid != os.getpid()
    runner.executor.kill(forked)
    wait_until(lambda: status_of(runner, forked)[0] == "failed", runner)
    assert status_of(runner, forked)[2].exit_code == -signal.SIGKILL
    runner.executor.launcher = None  # as on a platform without fork
    fresh = runner.submit_training(QUICK)
    runner.tick()
    assert _parent_of(runner.executor.processes[fresh].pid) == os.getpid()
    runner.wait_for(fresh, ("succeeded",), timeout=HANG_S)


@pytest.mark.slow
def test_cancel_a_running_job(jobs):
    run_id = jobs.submit_training({"preset": "fast", "stage": 4, "steps": 5_000_000, "eval_every": 10**7})
    wait_until(lambda: status_of(jobs, run_id)[1] > 0, jobs)
    assert jobs.cancel(run_id) == "cancelling"
    wait_until(lambda: status_of(jobs, run_id)[0] == "cancelled", jobs, timeout=HANG_S)
    run = status_of(jobs, run_id)[2]
    assert run.exit_code == 0  # the worker stopped itself at a step boundary, not the SIGKILL
    assert (jobs.settings.data_dir / "runs" / f"run-{run_id}" / "checkpoint.pt").is_file()
    queued = jobs.submit_training(QUICK)
    jobs.executor = type(jobs.executor)(jobs.settings)  # nothing may start it before the cancel
    with jobs.factory.begin() as session:
        assert repository.get_run(session, queued).status == "queued"
    assert jobs.cancel(queued) == "cancelled"


@pytest.mark.slow
def test_killed_worker_fails_and_resume_reaches_the_uninterrupted_result(jobs):
    config = {**QUICK, "episodes": 200, "checkpoint_every": 500}
    straight = jobs.submit_training(config, name="straight")
    jobs.wait_for(straight, ("succeeded",), timeout=HANG_S)
    victim = jobs.submit_training(config, name="victim")
    wait_until(lambda: status_of(jobs, victim)[1] >= 80, jobs)
    jobs.executor.kill(victim)
    wait_until(lambda: status_of(jobs, victim)[0] == "failed", jobs)
    _, flushed, run = status_of(jobs, victim)
    assert "killed by signal 9" in run.error and run.exit_code == -signal.SIGKILL
    assert flushed >= 80
    with jobs.factory.begin() as session:
        indices = [e.index for e in repository.episodes(session, victim)]
    assert indices == list(range(len(indices)))  # every episode up to the last flush, no gaps
    resumed = jobs.resume(victim)
    with pytest.raises(RunConflict, match=f"resumed already, as run {resumed}"):  # once per run
        jobs.resume(victim)
    jobs.wait_for(resumed, ("succeeded",), timeout=HANG_S)
    with jobs.factory.begin() as session:
        new = repository.episodes(session, resumed)
        assert repository.get_run(session, resumed).resumed_from_id == victim
    assert new[-1].index + 1 == 200  # the same final episode count as the uninterrupted run
    folder = jobs.settings.data_dir / "runs"
    a = load_policy(folder / f"run-{straight}" / "policy_final.pt").network.state_dict()
    b = load_policy(folder / f"run-{resumed}" / "policy_final.pt").network.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.slow
def test_server_killed_while_a_job_runs(tmp_path):
    settings = Settings(data_dir=tmp_path)
    _, factory = open_registry(settings)
    runner = JobRunner(settings, factory)  # used only to validate, queue and read: the server runs it
    run_id = runner.submit_training({"preset": "fast", "stage": 4, "steps": 5_000_000, "eval_every": 10**7})
    env = {"LCN_DATA_DIR": str(tmp_path), "PATH": "/usr/bin:/bin"}
    server = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--port", str(free_port())],
        cwd=REPO,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_until(lambda: status_of(runner, run_id)[1] > 0, None, timeout=HANG_S)
    finally:
        server.kill()
        server.wait()
    # the orphaned worker notices, checkpoints and exits; its flushed episodes stay
    worker_pid = int(status_of(runner, run_id)[2].executor_handle.rsplit(":", 1)[-1])
    deadline = time.monotonic() + HANG_S
    while _alive(worker_pid):
        assert time.monotonic() < deadline, "the orphaned worker did not stop"
        time.sleep(0.2)
    before = status_of(runner, run_id)[1]
    with TestClient(create_app(settings)):
        pass
    status, after, _ = status_of(runner, run_id)
    assert status == "interrupted" and after == before and after > 0
    assert (tmp_path / "runs" / f"run-{run_id}" / "checkpoint.pt").is_file()
    assert runner.resume(run_id) > run_id  # and it can be continued


def _alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie waiting for its reaper counts as gone)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, IndexError):
        return False
    return state != "Z"


@pytest.mark.slow
def test_an_evaluation_job_records_its_results(jobs):
    from lcn_core.rl import GreedyTurnPolicy, evaluate

    with pytest.raises(ConfigError, match="policy: no such file"):
        jobs.submit({"job": "evaluate", "policy": "missing.pt"})
    with pytest.raises(ConfigError, match=r"max_steps\.0: must be >= 1; got 0"):
        jobs.submit({"job": "evaluate", "policy": "greedy", "max_steps": [0]})
    run_id = jobs.submit({"job": "evaluate", "policy": "greedy:40", "episodes": 3000, "max_steps": [20, 50]})
    assert jobs.wait_for(run_id, ("succeeded", "failed")) == "succeeded"
    expected = evaluate(GreedyTurnPolicy(40), stage=4, episodes=3000, max_steps=(20, 50), seed=7)
    with jobs.factory.begin() as session:
        stored = repository.evaluations_of(session, run_id)
        assert repository.get_run(session, run_id).kind == "evaluate"
    assert [(e.max_steps, e.success_rate) for e in stored] == [
        (k, r.success_rate) for k, r in expected.items()
    ]


@pytest.mark.slow
def test_a_silent_worker_is_failed_and_a_stuck_cancel_is_killed(tmp_path):
    settings = Settings(data_dir=tmp_path, cancel_grace_s=1)
    _, factory = open_registry(settings)
    runner = JobRunner(settings, factory, poll_interval=0.2)
    long = {"preset": "fast", "stage": 4, "steps": 5_000_000, "eval_every": 10**7}
    silent = runner.submit_training(long)
    wait_until(lambda: status_of(runner, silent)[1] > 0, runner)
    settings.heartbeat_timeout_s = 3  # short only once the worker is up (imports can take seconds)
    pid = runner.executor.processes[silent].pid
    os.kill(pid, signal.SIGSTOP)  # alive but silent: no more heartbeats
    wait_until(lambda: status_of(runner, silent)[0] == "failed", runner, timeout=HANG_S)
    assert "no heartbeat" in status_of(runner, silent)[2].error
    settings.heartbeat_timeout_s = 60
    stuck = runner.submit_training(long)
    wait_until(lambda: status_of(runner, stuck)[1] > 0, runner)
    os.kill(runner.executor.processes[stuck].pid, signal.SIGSTOP)  # it cannot act on SIGTERM
    runner.cancel(stuck)
    wait_until(lambda: status_of(runner, stuck)[0] == "cancelled", runner, timeout=HANG_S)
    assert status_of(runner, stuck)[2].exit_code == -signal.SIGKILL


@pytest.mark.slow
def test_the_heartbeat_beats_while_the_job_is_busy_and_a_terminal_status_is_final(tmp_path, database_url):
    from app.jobs.heartbeat import WorkerHeartbeat

    settings = Settings(data_dir=tmp_path, database_url=database_url)
    engine, factory = open_registry(settings)
    migrate.upgrade(engine)
    with factory.begin() as session:
        run_id = repository.create_run(session, "evaluate", "busy", {"job": "evaluate"}, status="running").id

    def beat_at():
        with factory.begin() as session:
            return repository.get_run(session, run_id).heartbeat_at

    with WorkerHeartbeat(factory, run_id, watch_parent=True):
        seen = set()

        def two_beats() -> bool:  # "busy": the job itself never beats
            seen.add(beat_at())
            return len(seen - {None}) >= 2

        eventually(two_beats, what="two beats from the heartbeat's own thread", interval=0.1)

    with factory.begin() as session:
        assert repository.finish_run(session, run_id, "interrupted", error="the server stopped")
    with factory.begin() as session:
        assert not repository.finish_run(session, run_id, "succeeded", exit_code=0)  # a late worker
        run = repository.get_run(session, run_id)
        assert run.status == "interrupted" and run.error == "the server stopped"


@pytest.mark.slow
def test_a_job_whose_worker_has_not_started_is_not_failed_for_silence(tmp_path):
    """Before: the runner started a job's heartbeat clock when it handed the job over, so a
    worker slow to start on a busy machine (imports, a Ray worker to spawn) was failed with "no
    heartbeat" before it ran. The clock now starts with the worker's own first beat.

    The worker is started as its own process that stops itself before it runs (a worker the
    machine has not yet given a moment to): stopping one forked from the launcher after the
    launch raced its first beat, and on a busy machine the beat won."""
    from app.jobs import executor as executor_module

    settings = Settings(data_dir=tmp_path, heartbeat_timeout_s=0.5)
    _, factory = open_registry(settings)
    runner = JobRunner(settings, factory, poll_interval=0.05)
    runner.executor.launcher = None  # a process of its own, so it can stop before its first line

    popen = subprocess.Popen

    def stopped_before_it_runs(command, **options):  # a shell that stops itself, then execs it
        return popen(["sh", "-c", 'kill -STOP $$ && exec "$@"', "sh", *command], **options)

    run_id = runner.submit_training(QUICK)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(executor_module.subprocess, "Popen", stopped_before_it_runs)
        runner.tick()  # handed to a worker process
    pid = runner.executor.processes[run_id].pid
    eventually(lambda: Path(f"/proc/{pid}/stat").read_text().split(") ")[1][0] == "T", what="the stop")
    try:
        with factory.begin() as session:
            assert repository.get_run(session, run_id).heartbeat_at is None
        started = time.monotonic()
        while time.monotonic() - started < 10 * settings.heartbeat_timeout_s:  # many timeouts over
            runner.tick()
            assert status_of(runner, run_id)[0] == "running"
            time.sleep(0.05)
    finally:
        settings.heartbeat_timeout_s = 60  # a beat a second from here on
        os.kill(pid, signal.SIGCONT)
    runner.wait_for(run_id, ("succeeded",), timeout=HANG_S)
