"""The small training run the tests launch: seconds, not minutes. Its final evaluation takes
1,000 episodes, not the product's 100,000: the tests check that a run records one, not how well
it measures."""

QUICK = {
    "preset": "thesis",
    "stage": 1,
    "episodes": 20,
    "eval_every": 100_000,
    "eval_episodes": 100,
    "final_eval_episodes": 1_000,
}
