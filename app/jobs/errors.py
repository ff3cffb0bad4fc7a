"""What the job runner refuses: a request the run's state does not allow (the API's 409)."""

from __future__ import annotations


class RunConflict(ValueError):
    """Cancel an ended run, resume one that cannot resume, delete a running one, ..."""
