"""When a training run, or one curriculum stage, ends: plain data, so a curriculum is read and
checked without importing torch."""

from __future__ import annotations

from typing import Annotated, ClassVar

from lcn_core.errors import ConfigError
from lcn_core.settings import Limits, Whole, settings

Budget = Annotated[Whole | None, Limits(1)]
Return = Annotated[float | None, Limits()]  # any finite return


@settings
class StopCriteria:
    """When a training run (or one curriculum stage) ends; budgets count within the stage.

    As Program 3: save a policy whenever an episode's return reaches ``save_return_threshold``,
    and stop when the average return of the last ``average_window`` episodes reaches
    ``stop_average_return``. With several envs, episodes that end in the same step as the
    budget are all recorded, so ``max_episodes`` may be passed by fewer than ``num_envs``.
    """

    setting_kind: ClassVar[str] = "a stop criterion"
    max_episodes: Budget = None
    max_env_steps: Budget = None
    max_wall_time: Annotated[float | None, Limits(0.0, None, low_open=True)] = None
    stop_average_return: Return = None
    average_window: Annotated[Whole, Limits(1)] = 5
    save_return_threshold: Return = 100.0

    def __post_init__(self) -> None:
        if self.max_episodes is None and self.max_env_steps is None and self.max_wall_time is None:
            raise ConfigError("budget", "give at least one of max_episodes, max_env_steps, max_wall_time")
