"""auslun_core.cli.bench."""
