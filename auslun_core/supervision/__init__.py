"""auslun_core.supervision."""
