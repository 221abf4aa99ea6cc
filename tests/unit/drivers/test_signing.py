"""MAVLink 2 signing without sockets: the key file's forms and its refusals (the CLI's exit code
2 naming --mavlink-key), what a signed decoder drops and lets through (unsigned, badly signed,
replayed, RADIO_STATUS), the check order that keeps a forged far-future packet from locking the
real sender out, and the timestamps we sign with (monotonic, across restarts too)."""

from __future__ import annotations

import hashlib
import logging
import os
import struct
import time
from pathlib import Path
from typing import Any

import pytest

from auslun_core.cli import main
from auslun_core.drivers.mavlink import mavlink
from auslun_core.drivers.mavlink.signing import (
    EPOCH_2015_S,
    NEW_STREAM_WINDOW,
    TIMESTAMP_PER_S,
    MavlinkSigning,
    SigningKey,
    TimestampFile,
    load_key,
    parse_key,
    wall_timestamp,
)

#: SHA-256("abc"), the test vector of FIPS 180-2: the key MAVProxy's `signing setup abc` derives
ABC_SHA256 = bytes.fromhex("ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad")
KEY = bytes(range(1, 33))


class _Wire:
    """The file of a pymavlink encoder: keeps each packet written."""

    def __init__(self) -> None:
        self.packets: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.packets.append(bytes(buf))


class _Clock:
    def __init__(self, t: float) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def _signing(secret: bytes = KEY, **kw: Any) -> MavlinkSigning:
    return MavlinkSigning(SigningKey(secret, "raw", "test"), **kw)


def _heartbeat(mav: Any) -> bytes:
    wire = mav.file
    mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE)
    return bytes(wire.packets[-1])


def _timestamp(packet: bytes) -> int:
    low, high = struct.unpack("<IH", packet[-12:-6])
    return int(low + (high << 32))


def _receive(rx: Any, packet: bytes) -> Any:
    msgs = rx.parse_buffer(packet)
    assert msgs is not None and len(msgs) == 1
    return msgs[0]


# ---------------------------------------------------------------- the key file
def test_the_three_forms_of_a_key_file(tmp_path: Path) -> None:
    raw = tmp_path / "raw.key"
    raw.write_bytes(KEY)
    k = load_key(raw)
    assert (k.secret, k.form) == (KEY, "raw")
    for text in (KEY.hex() + "\n", KEY.hex().upper(), f"  {KEY.hex()}\r\n"):
        assert parse_key(text.encode()).secret == KEY and parse_key(text.encode()).form == "hex"
    # a passphrase: the key MAVProxy's `signing setup abc` sends to the vehicle
    for text in (b"abc", b"abc\n", b"abc\r\n", b"  abc  \n"):
        p = parse_key(text)
        assert (p.secret, p.form) == (ABC_SHA256, "passphrase")
    # 32 printable bytes on one line are a passphrase, not a raw key
    line = b"correct-horse-battery-staple-123"
    assert len(line) == 32
    assert parse_key(line).form == "passphrase" and parse_key(line).secret == hashlib.sha256(line).digest()
    # the key stays out of repr, logs and descriptions
    assert KEY.hex() not in repr(k) and str(KEY) not in repr(k) and KEY.hex() not in k.describe()
    assert k.fingerprint in k.describe() and len(k.fingerprint) == 8


@pytest.mark.parametrize(("data", "reason"), [
    (b"", "empty"),
    (b" \n\t\n", "only whitespace"),
    (b"one\ntwo\n", "more than one line"),
    (b"two words\n", "whitespace in it"),
    ("pässwörd\n".encode(), "binary"),
    (b"pass\x07word", "control characters"),
    (b"\x00" * 32, "all zeros"),
    (b"0" * 64, "all zeros"),
    (b"ab" * 31 + b"a", "63 hex digits"),
    (b"ab" * 33, "66 hex digits"),
    (bytes(range(33)), "control characters.*exactly 32 bytes, not 33"),
    (b"x" * 5000, "not a key file"),
])
def test_a_bad_key_file_is_refused_with_the_reason(data: bytes, reason: str) -> None:
    with pytest.raises(ValueError, match=reason):
        parse_key(data)


def test_an_unreadable_key_file_names_the_path(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="cannot read .*missing.key"):
        load_key(tmp_path / "missing.key")
    with pytest.raises(ValueError, match="is a directory"):
        load_key(tmp_path)
    empty = tmp_path / "empty.key"
    empty.write_bytes(b"")
    with pytest.raises(ValueError, match=r"empty\.key: the file is empty"):
        load_key(empty)


def test_a_key_file_others_can_read_is_said(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    path = tmp_path / "k"
    path.write_text("abc\n")
    os.chmod(path, 0o644)
    with caplog.at_level(logging.INFO, logger="auslun_core.drivers.mavlink.signing"):
        MavlinkSigning(load_key(path))
    text = caplog.text
    assert "passphrase (SHA-256)" in text and "can be read by others" in text
    assert ABC_SHA256.hex() not in text and "abc\n" not in text
    os.chmod(path, 0o600)
    assert not load_key(path).others_can_read


def test_the_commands_exit_2_naming_mavlink_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.key"
    bad.write_text("two words\n")
    code = main(["serve", "--link", "mavlink", "--mavlink-key", str(bad), "--data-dir", str(tmp_path / "var")])
    err = capsys.readouterr().err
    assert code == 2 and "--mavlink-key" in err and "whitespace in it" in err
    code = main(["sim-vehicle", "--mavlink-key", str(tmp_path / "none.key"), "--duration", "0"])
    err = capsys.readouterr().err
    assert code == 2 and "--mavlink-key" in err and "cannot read" in err and "none.key" in err


# ---------------------------------------------------------------- receiving
def test_what_a_signed_decoder_keeps_and_drops() -> None:
    rx_sig = _signing()
    rx = rx_sig.mavlink(_Wire(), 250, 190)
    good = _signing().mavlink(_Wire(), 1, 1)
    wrong = _signing(bytes(range(2, 34))).mavlink(_Wire(), 1, 1)
    plain = mavlink.MAVLink(_Wire(), srcSystem=1, srcComponent=1)

    assert _receive(rx, _heartbeat(good)).get_type() == "HEARTBEAT"
    assert _receive(rx, _heartbeat(plain)).get_type() == "BAD_DATA"
    assert _receive(rx, _heartbeat(wrong)).get_type() == "BAD_DATA"
    # MAVLink 1 cannot be signed
    plain.send(plain.heartbeat_encode(6, 8, 0, 0, 4), force_mavlink1=True)
    assert _receive(rx, plain.file.packets[-1]).get_type() == "BAD_DATA"
    # a telemetry radio's own status passes unsigned (counted apart)
    plain.radio_status_send(200, 190, 80, 10, 8, 0, 0)
    assert _receive(rx, plain.file.packets[-1]).get_type() == "RADIO_STATUS"
    c = rx_sig.counters.as_dict()
    assert c["accepted"] == 1
    assert c["dropped"] == {"unsigned": 2, "bad_signature": 1, "replayed": 0}
    assert c["dropped_by_message"]["unsigned"] == {"HEARTBEAT": 2}
    assert c["dropped_by_message"]["bad_signature"] == {"HEARTBEAT": 1}
    assert c["allowed_unsigned"] == {"RADIO_STATUS": 1}
    assert rx_sig.status()["on"] is True and "secret" not in str(rx_sig.status())


def test_a_replayed_packet_is_dropped_and_the_next_new_one_kept() -> None:
    rx_sig = _signing()
    rx = rx_sig.mavlink(_Wire(), 250, 190)
    tx = _signing().mavlink(_Wire(), 1, 1)
    first = _heartbeat(tx)
    assert _receive(rx, first).get_type() == "HEARTBEAT"
    assert _receive(rx, first).get_type() == "BAD_DATA"  # the same bytes again
    assert _receive(rx, _heartbeat(tx)).get_type() == "HEARTBEAT"
    assert _receive(rx, first).get_type() == "BAD_DATA"  # older than the last
    assert rx_sig.counters.count("replayed", "HEARTBEAT") == 2
    assert rx_sig.counters.accepted == 2


def test_a_recording_older_than_a_minute_is_not_a_new_stream() -> None:
    now = time.time()
    rx_sig = _signing(clock=_Clock(now))
    rx = rx_sig.mavlink(_Wire(), 250, 190)
    old = _signing(clock=_Clock(now - 61)).mavlink(_Wire(), 1, 1)  # recorded 61 s ago
    recent = _signing(clock=_Clock(now - 50)).mavlink(_Wire(), 1, 154)  # a clock 50 s behind: within the minute
    assert _receive(rx, _heartbeat(old)).get_type() == "BAD_DATA"
    assert _receive(rx, _heartbeat(recent)).get_type() == "HEARTBEAT"
    assert rx_sig.counters.count("replayed") == 1
    assert NEW_STREAM_WINDOW == 60 * TIMESTAMP_PER_S


def test_after_a_restart_ahead_of_the_clock_new_streams_are_still_heard(tmp_path: Path) -> None:
    """A restart starts our timestamp at the stored bound, up to a minute ahead of the clock;
    the age of a new stream is still measured on the clock, so a component signing with a right
    clock (and a few seconds of lag) is heard at once."""
    now = time.time()
    path = tmp_path / "ts"
    path.write_text(f"{wall_timestamp(now + 60)}\n")
    rx_sig = _signing(clock=_Clock(now), timestamp_file=path)
    rx = rx_sig.mavlink(_Wire(), 250, 190)
    assert rx.signing.timestamp == wall_timestamp(now + 60)
    camera = _signing(clock=_Clock(now - 5)).mavlink(_Wire(), 1, 100)
    assert _receive(rx, _heartbeat(camera)).get_type() == "HEARTBEAT"
    assert rx_sig.counters.count("replayed") == 0


def test_a_forged_far_future_packet_does_not_lock_the_sender_out() -> None:
    """pymavlink records a stream's timestamp before checking the signature: one forged packet
    stamped a year ahead would make every real packet of that stream "old".  Ours checks the
    signature first (as the C library does)."""
    now = time.time()
    rx_sig = _signing(clock=_Clock(now))
    rx = rx_sig.mavlink(_Wire(), 250, 190)
    real = _signing(clock=_Clock(now)).mavlink(_Wire(), 1, 1)
    assert _receive(rx, _heartbeat(real)).get_type() == "HEARTBEAT"
    forger = _signing(bytes(range(2, 34)), clock=_Clock(now + 365 * 86400)).mavlink(_Wire(), 1, 1)  # same stream
    forged = _heartbeat(forger)
    assert forged[-13] == real.signing.link_id and _timestamp(forged) > _timestamp(real.file.packets[-1])
    assert _receive(rx, forged).get_type() == "BAD_DATA"
    assert _receive(rx, _heartbeat(real)).get_type() == "HEARTBEAT"  # still heard
    assert rx_sig.counters.count("bad_signature") == 1 and rx_sig.counters.count("replayed") == 0
    # plain pymavlink with the same key, the same packets: the forged one locks the sender out
    stock = mavlink.MAVLink(_Wire(), srcSystem=250, srcComponent=190)
    stock.robust_parsing = True
    stock.signing.secret_key = KEY
    stock.signing.timestamp = wall_timestamp(now)
    stream = [_heartbeat(real), forged, _heartbeat(real)]
    kinds = [_receive(stock, p).get_type() for p in stream]
    assert kinds == ["HEARTBEAT", "BAD_DATA", "BAD_DATA"], kinds  # why this module checks itself


# ---------------------------------------------------------------- sending
def test_outgoing_timestamps_grow_and_follow_the_wall_clock() -> None:
    clock = _Clock(time.time())
    sig = _signing(clock=clock)
    tx = sig.mavlink(_Wire(), 250, 190)
    stamps = [_timestamp(_heartbeat(tx)) for _ in range(5)]
    assert all(b == a + 1 for a, b in zip(stamps, stamps[1:], strict=False))  # +1 per message
    assert stamps[0] == wall_timestamp(clock.t)
    clock.t += 10.0  # idle for 10 s: brought up to the clock
    later = _timestamp(_heartbeat(tx))
    assert later == wall_timestamp(clock.t)
    clock.t -= 3600.0  # the clock steps back an hour: still growing
    assert _timestamp(_heartbeat(tx)) == later + 1
    assert wall_timestamp(EPOCH_2015_S + 1.5) == int(1.5 * TIMESTAMP_PER_S)


def test_a_larger_timestamp_received_well_signed_is_taken() -> None:
    now = time.time()
    ours = _signing(clock=_Clock(now)).mavlink(_Wire(), 250, 190)
    ahead = _signing(clock=_Clock(now + 30)).mavlink(_Wire(), 1, 1)  # a peer whose clock is 30 s ahead
    assert _receive(ours, _heartbeat(ahead)).get_type() == "HEARTBEAT"
    assert _timestamp(_heartbeat(ours)) >= wall_timestamp(now + 30)  # not behind the stream it heard
    forged = _signing(bytes(range(2, 34)), clock=_Clock(now + 3600)).mavlink(_Wire(), 1, 1)
    _receive(ours, _heartbeat(forged))  # badly signed: its timestamp is not taken
    assert _timestamp(_heartbeat(ours)) < wall_timestamp(now + 31)


def test_timestamps_never_repeat_across_restarts_even_when_the_clock_steps_back(tmp_path: Path) -> None:
    path = tmp_path / "ts"
    clock = _Clock(time.time())
    first = _signing(clock=clock, timestamp_file=path)
    tx = first.mavlink(_Wire(), 250, 190)
    sent = [_timestamp(_heartbeat(tx)) for _ in range(3)]
    bound = int(path.read_text())
    assert bound > max(sent)
    written = path.stat().st_mtime_ns
    clock.t += 30.0  # within the lease: no write
    sent.append(_timestamp(_heartbeat(tx)))
    assert path.stat().st_mtime_ns == written and int(path.read_text()) == bound
    clock.t += 40.0  # past the bound: written before the message goes
    sent.append(_timestamp(_heartbeat(tx)))
    assert int(path.read_text()) > max(sent)
    # a crash, then a restart with the clock an hour back: above everything sent
    restarted = _signing(clock=_Clock(clock.t - 3600), timestamp_file=path)
    again = _timestamp(_heartbeat(restarted.mavlink(_Wire(), 250, 190)))
    assert again > max(sent)
    # without the file the clock alone would have repeated them
    assert wall_timestamp(clock.t - 3600) < min(sent)


def test_a_bad_timestamp_file_falls_back_to_the_clock(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    path = tmp_path / "ts"
    path.write_text("garbage\n")
    with caplog.at_level(logging.WARNING):
        assert TimestampFile(path).bound == 0
    assert "not a number" in caplog.text
    blocked = tmp_path / "file"
    blocked.write_text("")
    tf = TimestampFile(blocked / "ts")  # its directory is a file: cannot be written
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        tf.reserve(100)
        tf.reserve(tf.bound + 1)
    assert caplog.text.count("cannot write the signing timestamp file") == 1  # said once, signing goes on
    assert tf.bound > 100
