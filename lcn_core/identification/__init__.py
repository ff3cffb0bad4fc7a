"""Identifying a real robot from its own fires: the motion model (how one fire of each leg moves
the robot), the fires as measurements, and the fit with honest intervals (docs/identification.md)."""
