"""Missions: waypoints in order, keep-out zones and the dish's wall (docs/missions.md)."""
