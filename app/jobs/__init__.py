"""Background jobs: a persisted FIFO queue in the registry, one worker process per job."""
