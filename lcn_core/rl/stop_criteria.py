"""When a training run, or one curriculum stage, ends: plain data, so a curriculum is read and
checked without importing torch."""

from __future__ import annotations

from dataclasses import dataclass

from lcn_core.errors import ConfigError, require_int, require_range


@dataclass(frozen=True)
class StopCriteria:
    """When a training run (or one curriculum stage) ends; budgets count within the stage.

    As Program 3: save a policy whenever an episode's return reaches ``save_return_threshold``,
    and stop when the average return of the last ``average_window`` episodes reaches
    ``stop_average_return``. With several envs, episodes that end in the same step as the
    budget are all recorded, so ``max_episodes`` may be passed by fewer than ``num_envs``.
    """

    max_episodes: int | None = None
    max_env_steps: int | None = None
    max_wall_time: float | None = None
    stop_average_return: float | None = None
    average_window: int = 5
    save_return_threshold: float | None = 100.0

    def __post_init__(self) -> None:
        if self.max_episodes is not None:
            require_int("max_episodes", self.max_episodes, low=1)
        if self.max_env_steps is not None:
            require_int("max_env_steps", self.max_env_steps, low=1)
        if self.max_wall_time is not None:
            require_range("max_wall_time", self.max_wall_time, 0.0, None, low_open=True)
        if self.stop_average_return is not None:
            require_range("stop_average_return", self.stop_average_return)
        require_int("average_window", self.average_window, low=1)
        if self.save_return_threshold is not None:
            require_range("save_return_threshold", self.save_return_threshold)
        if self.max_episodes is None and self.max_env_steps is None and self.max_wall_time is None:
            raise ConfigError("budget", "give at least one of max_episodes, max_env_steps, max_wall_time")
