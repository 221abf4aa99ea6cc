"""auslun_core.drivers.video."""
