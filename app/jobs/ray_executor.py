"""Jobs as Ray tasks (``LCN_EXECUTOR=ray``): the scale-out path for sweeps.

Each job is one Ray task that calls the same :func:`app.jobs.worker.run_job` as a local worker
process, so the registry sees the same progress, heartbeats and end states. Ray keeps its worker
processes from one task to the next, and each keeps its registry connection, so a sweep of many
short runs pays Python's and torch's start-up once per CPU, not once per run.

A cancel is ``ray.cancel``: first without force, which raises SIGINT in the task (the trainer
stops at the next step with a checkpoint, as after a local SIGTERM), then, after the grace
period, with force, which kills the Ray worker process.

Workers on other machines reach the registry and the run folders through the same settings the
server has, so a multi-machine cluster needs a database every node can reach (PostgreSQL, not
the embedded SQLite file) and ``LCN_DATA_DIR`` on storage every node mounts at the same path.
"""

from __future__ import annotations

import logging
import signal
import time
from typing import Any

from app.config import Settings
from lcn_core.errors import ConfigError

log = logging.getLogger("lcn.jobs.ray")

# one registry connection per database per Ray worker process, kept between the jobs it runs
_REGISTRIES: dict[str, Any] = {}


def ray_job(run_id: int, settings_values: dict[str, Any]) -> int:
    """The body of a job's Ray task: the worker code on the server's settings."""
    from app.db.session import open_registry
    from app.jobs.worker import run_job

    settings = Settings(**settings_values)
    url = settings.resolved_database_url()
    if url not in _REGISTRIES:
        _REGISTRIES[url] = open_registry(settings)[1]
    return run_job(run_id, settings, _REGISTRIES[url])


def require_ray() -> Any:
    """The ray module, or a ConfigError that says how to install it."""
    try:
        import ray
    except ImportError:
        raise ConfigError(
            "executor", "ray needs the ray extra: pip install 'lcn-lab[ray]' (or LCN_EXECUTOR=local)"
        ) from None
    return ray


def local_instance_options(settings: Settings, num_cpus: int | None = None) -> dict[str, Any]:
    """``ray.init``'s options for a private local instance on this computer.

    Its workers run at ``LCN_WORKER_NICE``, like the local executor's: Ray's raylet starts workers
    at niceness 15 of its own accord, which beside other work at normal priority (a shared
    machine) leaves a job a twentieth of a core, and no setting of ours could lower it again.
    """
    return {
        "num_cpus": settings.ray_num_cpus if num_cpus is None else num_cpus,
        "include_dashboard": False,
        "log_to_driver": False,
        "_system_config": {"worker_niceness": settings.worker_nice},
    }


def worker_settings(settings: Settings) -> dict[str, Any]:
    """What a Ray worker needs to reach the same registry and run folders as the server."""
    return {
        "data_dir": str(settings.data_dir.resolve()),
        "database_url": settings.resolved_database_url(),
        "worker_nice": settings.worker_nice,
    }


class RayExecutor:
    """Submits each job as a Ray task; joins ``ray_address`` or starts a private local instance."""

    def __init__(self, settings: Settings) -> None:
        ray = self.ray = require_ray()
        self.settings = settings
        self.owns_ray = not ray.is_initialized()
        if self.owns_ray:
            started = time.perf_counter()
            if settings.ray_address:  # a cluster's workers keep its niceness, or ours if higher
                ray.init(address=settings.ray_address, include_dashboard=False, log_to_driver=False)
            else:
                ray.init(**local_instance_options(settings))
            log.info("ray ready in %.1f s: %s", time.perf_counter() - started, ray.cluster_resources())
        if settings.ray_address and settings.resolved_database_url().startswith("sqlite"):
            log.warning(
                "the Ray cluster at %s writes to the SQLite registry %s, which only this computer can "
                "reach; give workers elsewhere a shared database (LCN_DATABASE_URL=postgresql+psycopg://...)",
                settings.ray_address,
                settings.resolved_database_url(),
            )
        self.task = ray.remote(num_cpus=settings.ray_job_cpus, max_retries=0)(ray_job)
        self.values = worker_settings(settings)
        self.refs: dict[int, Any] = {}
        self.codes: dict[int, int] = {}
        self.errors: dict[int, str] = {}
        self._capacity: tuple[float, int] = (0.0, 1)

    def submit(self, run_id: int) -> str:
        ref = self.task.remote(run_id, self.values)
        self.refs[run_id] = ref
        return f"ray:{ref.task_id().hex()}"

    def poll(self, run_id: int) -> int | None:
        if run_id in self.codes:
            return self.codes[run_id]
        ref = self.refs.get(run_id)
        if ref is None:
            return None
        ready, _ = self.ray.wait([ref], timeout=0)
        if not ready:
            return None
        exceptions = self.ray.exceptions
        try:
            code = int(self.ray.get(ref))
        except exceptions.TaskCancelledError:
            code, self.errors[run_id] = -signal.SIGKILL, "its Ray task was cancelled"
        except exceptions.RayTaskError as error:  # raised outside the worker's own error handling
            code, self.errors[run_id] = 1, f"its Ray task raised {error.cause!r}"
        except exceptions.RayError as error:  # the worker process or its node died
            code, self.errors[run_id] = -signal.SIGKILL, f"its Ray worker died ({type(error).__name__})"
        self.codes[run_id] = code
        return code

    def terminate(self, run_id: int) -> None:
        self._cancel(run_id, force=False)

    def kill(self, run_id: int) -> None:
        self._cancel(run_id, force=True)

    def _cancel(self, run_id: int, force: bool) -> None:
        ref = self.refs.get(run_id)
        if ref is not None and self.poll(run_id) is None:
            self.ray.cancel(ref, force=force)

    def active(self) -> list[int]:
        return [run_id for run_id in self.refs if self.poll(run_id) is None]

    def tracked(self) -> list[int]:
        return list(self.refs)

    def forget(self, run_id: int) -> None:
        self.refs.pop(run_id, None)
        self.codes.pop(run_id, None)
        self.errors.pop(run_id, None)

    def capacity(self) -> int:
        """``max_parallel_jobs`` when set; else the cluster's CPUs over each job's (asked every 10 s,
        so nodes that join are used)."""
        if "max_parallel_jobs" in self.settings.model_fields_set:
            return self.settings.max_parallel_jobs
        asked, slots = self._capacity
        if time.monotonic() - asked > 10.0:
            cpus = self.ray.cluster_resources().get("CPU", 1.0)
            slots = max(1, int(cpus // self.settings.ray_job_cpus))
            self._capacity = (time.monotonic(), slots)
        return slots

    def describe(self, run_id: int, code: int) -> str:
        from app.jobs.executor import describe_exit

        return self.errors.get(run_id) or f"the worker {describe_exit(code)}"

    def close(self) -> None:
        """Ends the private Ray instance (its workers with it); a joined cluster stays up."""
        if self.owns_ray and self.ray.is_initialized():
            self.ray.shutdown()
