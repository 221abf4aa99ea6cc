"""HTTP and websocket routes of the GCS (one module per resource; routes stay thin)."""
