"""The HTTP API: one router per resource, and the modules they share (schemas, errors, security, views)."""
