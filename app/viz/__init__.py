"""The viser scene of the dashboard and its authenticated relay."""
