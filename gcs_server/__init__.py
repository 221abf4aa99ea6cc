"""AUSLUN ground-control station server (FastAPI, websockets, viser, SQLite).

The server shell around :mod:`auslun_core` arrives with the GCS issue; this package holds
its place in the layout so that imports and packaging are stable from the start.
"""
