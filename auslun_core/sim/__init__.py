"""auslun_core.sim."""
