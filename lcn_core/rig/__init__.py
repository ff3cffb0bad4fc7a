"""The rig: KDC101 servo controllers over APT, mirror steering, the laser and its interlock."""
