"""Request and response bodies of the REST API, one module per resource as the routers are
(kept apart from the ORM models on purpose: the registry can change its tables without changing
what clients see). Launch bodies are the job specs of app/jobs/specs plus a name and tags."""
