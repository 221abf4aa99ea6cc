"""auslun_core.planning."""
