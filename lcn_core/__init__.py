"""lcn-lab's domain library: simulator, learning, vision and rig. No web, no SQL."""

from lcn_core.sim import register_envs

__version__ = "0.1.0"

register_envs()
