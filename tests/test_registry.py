"""The run registry on SQLite and on a real PostgreSQL server."""

from __future__ import annotations

from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect, text

from app.db import migrate, repository
from app.db.engine import RegistryUnavailable, check_connection, make_engine, session_factory
from app.db.models import Base
from lcn_core.rl import PRESETS, GreedyTurnPolicy, StopCriteria, Trainer, evaluate, record_trajectory
from lcn_core.sim import make_config
from tests.serving import run_lcn

REPO = Path(__file__).resolve().parent.parent


def test_upgrade_gives_exactly_the_models_schema(engine):
    migrate.upgrade(engine)
    assert migrate.current_revision(engine) == migrate.head_revision(engine)
    with engine.connect() as connection:
        diff = compare_metadata(MigrationContext.configure(connection), Base.metadata)
    assert diff == []
    tables = set(inspect(engine).get_table_names())
    assert set(Base.metadata.tables) <= tables


def test_downgrade_to_base_and_upgrade_again(engine):
    migrate.upgrade(engine)
    migrate.downgrade(engine, "base")
    assert set(inspect(engine).get_table_names()) <= {"alembic_version"}
    migrate.upgrade(engine)
    assert set(Base.metadata.tables) <= set(inspect(engine).get_table_names())


def test_sqlite_uses_wal_and_foreign_keys(tmp_path):
    engine = make_engine(f"sqlite:///{tmp_path / 'r.sqlite3'}")
    with engine.connect() as connection:
        assert connection.execute(text("PRAGMA journal_mode")).scalar() == "wal"
        assert connection.execute(text("PRAGMA foreign_keys")).scalar() == 1


def test_a_late_running_mark_keeps_the_handle_and_never_revives_an_ended_run(engine):
    """The runner and its worker both mark a run running, in either order (a warm Ray worker can
    start before the runner's transaction commits)."""
    migrate.upgrade(engine)
    factory = session_factory(engine)
    with factory.begin() as session:
        run_id = repository.create_run(session, "train", "raced", {}).id
        repository.mark_running(session, run_id)  # the worker first
        repository.mark_running(session, run_id, "ray:abc")  # then the runner
        repository.mark_running(session, run_id)  # a worker's mark leaves the runner's handle
        assert repository.get_run(session, run_id).executor_handle == "ray:abc"
        repository.finish_run(session, run_id, "succeeded")
        repository.mark_running(session, run_id, "ray:late")
    with factory.begin() as session:
        run = repository.get_run(session, run_id)
        assert run.status == "succeeded" and run.executor_handle == "ray:late"


@pytest.mark.slow
def test_a_training_run_is_recorded_completely(engine, tmp_path):
    from app.db.recorder import RegistryRecorder

    migrate.upgrade(engine)
    factory = session_factory(engine)
    with factory.begin() as session:
        run = repository.create_run(session, "train", "tiny", {"preset": "thesis", "seed": 0}, tags=["test"])
        run_id = run.id
        repository.mark_running(session, run_id, "pid:1")
    recorder = RegistryRecorder(factory, run_id, flush_every=7)
    trainer = Trainer(PRESETS["thesis"], make_config(stage=1), seed=0, out_dir=tmp_path, callbacks=[recorder])
    result = trainer.train(StopCriteria(max_episodes=30))
    trainer.save_checkpoint(tmp_path / "checkpoint.pt")
    policy_path = trainer.save_policy(tmp_path / "policy_final.pt")
    evaluation = evaluate(GreedyTurnPolicy(), stage=1, episodes=50, max_steps=20)[20]
    rows = record_trajectory(GreedyTurnPolicy(), (150.0, 400.0), stage=1, max_steps=20)
    with factory.begin() as session:
        repository.add_stage(
            session, run_id, 0, "stage 1", 1, result.episodes, result.env_steps, result.reason
        )
        artifact = repository.add_artifact(session, run_id, "policy", "final", policy_path, tmp_path)
        repository.add_artifact(
            session, run_id, "checkpoint", "checkpoint", tmp_path / "checkpoint.pt", tmp_path
        )
        stored = repository.add_evaluation(session, evaluation, "greedy", {"stage": 1}, run_id, artifact.id)
        repository.add_trajectory(
            session, rows, (150.0, 400.0), 1, 20, evaluation_id=stored.id, run_id=run_id
        )
        repository.append_audit(session, "test", "set_k", {"k": 2}, "ok")
        repository.finish_run(session, run_id, "succeeded")
    with factory.begin() as session:
        run = repository.get_run(session, run_id)
        assert run.status == "succeeded" and run.heartbeat_at is not None and run.finished_at is not None
        assert run.config == {"preset": "thesis", "seed": 0} and run.tags == ["test"]
        assert repository.episode_count(session, run_id) == 30
        stored_episodes = repository.episodes(session, run_id)
        assert [e.episode_return for e in stored_episodes] == [r.episode_return for r in trainer.history]
        assert [e.q0 for e in stored_episodes] == pytest.approx([r.q0 for r in trainer.history])
        assert [a.role for a in run.artifacts] == ["final", "checkpoint"]
        assert run.artifacts[0].path == "policy_final.pt" and len(run.artifacts[0].sha256) == 64
        assert run.artifacts[0].sha256 == repository.sha256_of(policy_path)
        assert run.stages[0].episodes == 30
        [saved_eval] = repository.evaluations_of(session, run_id)
        assert (
            saved_eval.success_rate == evaluation.success_rate
            and saved_eval.policy_artifact_id == artifact.id
        )


def test_runs_left_running_are_marked_interrupted(engine):
    migrate.upgrade(engine)
    factory = session_factory(engine)
    with factory.begin() as session:
        running = repository.create_run(session, "train", "a", {}, status="queued")
        done = repository.create_run(session, "train", "b", {}, status="queued")
        repository.mark_running(session, running.id)
        repository.mark_running(session, done.id)
        repository.finish_run(session, done.id, "succeeded")
    with factory.begin() as session:
        assert repository.mark_interrupted(session) == [running.id]
    with factory.begin() as session:
        assert repository.get_run(session, running.id).status == "interrupted"
        assert repository.get_run(session, done.id).status == "succeeded"
        assert [r.name for r in repository.list_runs(session, status="interrupted")] == ["a"]


def test_foreign_keys_are_enforced(engine):
    from sqlalchemy.exc import IntegrityError

    migrate.upgrade(engine)
    factory = session_factory(engine)
    with pytest.raises(IntegrityError), factory.begin() as session:
        repository.add_episodes(
            session,
            999,
            [
                {
                    "index": 0,
                    "stage": 1,
                    "episode_return": 0.0,
                    "length": 1,
                    "success": False,
                    "termination": "boundary",
                    "average_return": 0.0,
                    "q0": 0.0,
                    "epsilon": 1.0,
                    "env_steps": 1,
                    "wall_time": 0.0,
                    "saved": False,
                }
            ],
        )


def test_bad_run_fields_are_rejected(engine):
    from lcn_core.errors import ConfigError

    migrate.upgrade(engine)
    with (
        pytest.raises(ConfigError, match="kind: must be one of 'train'"),
        session_factory(engine).begin() as s,
    ):
        repository.create_run(s, "dance", "x", {})


def test_unreachable_database_gives_one_clear_error():
    engine = make_engine("postgresql+psycopg://nobody@127.0.0.1:1/none")
    with pytest.raises(RegistryUnavailable, match=r"registry database at .* cannot be reached"):
        check_connection(engine)


@pytest.mark.slow
def test_lcn_db_upgrade_creates_the_embedded_registry(tmp_path):
    env = {"LCN_DATA_DIR": str(tmp_path / "data"), "PATH": "/usr/bin:/bin"}
    result = run_lcn("db", "upgrade", env=env)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "data" / "registry.sqlite3").is_file()
    assert "at revision" in result.stdout
    bad = run_lcn(
        "db", "upgrade", env={**env, "LCN_DATABASE_URL": "postgresql+psycopg://nobody@127.0.0.1:1/none"}
    )
    assert bad.returncode == 1
    assert "cannot be reached" in bad.stderr and "Traceback" not in bad.stderr
