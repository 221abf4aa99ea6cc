"""auslun_core.drivers.vehicle_sim."""
