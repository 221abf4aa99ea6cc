"""auslun_core.drivers.mavlink."""
