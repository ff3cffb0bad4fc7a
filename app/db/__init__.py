"""The run registry: SQLAlchemy models, engines and sessions, repository functions."""
