"""Default amounts of work, owned here so that the API, the CLI, the job specs and the library
agree (they had drifted apart), and importable without loading torch."""

from __future__ import annotations

EVAL_EPISODES = 100_000  # an evaluation: 95 % intervals of about +-0.1 pp near 97 % success
CHECKPOINT_EVERY = 20_000  # env steps between training checkpoints
