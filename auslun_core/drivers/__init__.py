"""Driver shells (simulated world, MAVLink, OpenCV vision) behind small Protocols.

The core never reads a clock or a socket: drivers stamp observations with their time.
"""
