"""The Thorlabs APT protocol: the codec, the KDC101 driver and the KDC101 emulator."""
