"""Beam gates with a device-side timer: the Thorlabs SC10 shutter controller and the generic line
protocol (driver, I/O-free emulator models and their transports). See docs/safety.md."""
