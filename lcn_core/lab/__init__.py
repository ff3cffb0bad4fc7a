"""The lab in a box: a whole rig's devices, emulated in one process over the transports the real
ones use (docs/lab.md): two KDC101s and an SC10 shutter over TCP speaking their real bytes, a
camera serving MJPEG over HTTP, and the operator's hands (grid plate, robot, target marker) as a
small HTTP interface. Behind them one :class:`lcn_core.rig.world.World`, the twin's own physics.
"""
