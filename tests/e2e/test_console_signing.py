"""The console's server pill on a signed MAVLink link, in a real browser against a real
``auslun serve --link mavlink --mavlink-key FILE`` (Debian's chromium via ``playwright``, as in
``test_console_live.py``): an operator reads that signing is on and how many unsigned and badly
signed messages it dropped."""

from __future__ import annotations

import hashlib
import socket
import time
from pathlib import Path
from typing import Any

from playwright.sync_api import expect, sync_playwright
from support_browser import get_json

from auslun_core.drivers.mavlink import DIALECT, mavlink, mavutil
from tests.e2e.test_console_live import _open, browser_stack, make_server

__all__ = ["browser_stack", "make_server"]


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_the_server_pill_says_signing_is_on_and_what_it_dropped(browser_stack: None, make_server: Any,
                                                                 tmp_path: Path) -> None:
    key = tmp_path / "mavlink.key"
    key.write_text("console-signing-test\n")
    key.chmod(0o600)
    udp = _free_udp_port()
    server = make_server(speed=1.0, extra=("--link", "mavlink", "--mavlink", f"udpin:127.0.0.1:{udp}",
                                           "--mavlink-key", str(key)))
    # someone on the radio network without the key: three unsigned heartbeats, two signed with another key
    unsigned = mavutil.mavlink_connection(f"udpout:127.0.0.1:{udp}", source_system=1, source_component=1,
                                          dialect=DIALECT)
    wrong = mavutil.mavlink_connection(f"udpout:127.0.0.1:{udp}", source_system=2, source_component=1,
                                       dialect=DIALECT)
    wrong.setup_signing(hashlib.sha256(b"another key").digest(), sign_outgoing=True, link_id=1)
    try:
        for _ in range(3):
            unsigned.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 4)
        for _ in range(2):
            wrong.mav.heartbeat_send(mavlink.MAV_TYPE_SURFACE_BOAT, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 4)
        deadline = time.monotonic() + 10
        while True:
            signing = get_json(server.url + "api/health")["vehicle"]["signing"]
            if signing["dropped"]["unsigned"] == 3 and signing["dropped"]["bad_signature"] == 2:
                break
            assert time.monotonic() < deadline, signing
            time.sleep(0.1)
    finally:
        unsigned.close()
        wrong.close()
    with sync_playwright() as pw:
        ctx, page, errors = _open(pw, tmp_path, "signing")
        try:
            page.goto(server.url, wait_until="domcontentloaded")
            pill = page.locator("#server-status")
            expect(pill).to_contain_text("MAVLink signing: on · 3 unsigned, 2 badly signed dropped", timeout=10_000)
            expect(pill).to_contain_text("waiting (no UAV autopilot heartbeat")  # the spoofed UAV was not taken
            assert not errors, errors
        finally:
            ctx.close()
