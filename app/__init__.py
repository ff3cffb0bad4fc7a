"""lcn-lab's service: FastAPI routes, settings, the ``lcn`` command."""
