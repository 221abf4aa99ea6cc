"""MessageCounter (MAVLink loss by sequence numbers, per sender), the bench's routed-vs-direct
comparison and ``bench link --router``'s refusal without MAVProxy."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from auslun_core.cli import main
from auslun_core.cli.bench.mission import _link_table, _routed_vs_direct
from auslun_core.drivers.mavlink import MessageCounter


def _msg(sysid: int, compid: int, seq: int) -> SimpleNamespace:
    return SimpleNamespace(get_srcSystem=lambda: sysid, get_srcComponent=lambda: compid, get_seq=lambda: seq)


def test_counts_gaps_per_sender_across_the_wrap() -> None:
    c = MessageCounter()
    for seq in (254, 255, 0, 3):  # wraps at 256; 1 and 2 lost
        c(_msg(1, 1, seq))
    for seq in (7, 8, 9):  # another sender numbers its own: no loss
        c(_msg(1, 154, seq))
    assert (c.received, c.lost, c.out_of_order) == (7, 2, 0)
    assert c.loss == pytest.approx(2 / 9)
    assert c.as_dict() == {"received": 7, "lost": 2, "out_of_order": 0, "loss": pytest.approx(2 / 9)}


def test_a_late_or_repeated_message_is_not_counted_as_loss_again() -> None:
    c = MessageCounter()
    for seq in (10, 12, 11, 12, 12):  # 11 skipped (lost), then late; 12 again after it, then repeated
        c(_msg(1, 1, seq))
    assert (c.received, c.lost, c.out_of_order) == (5, 1, 2)


def test_only_the_given_systems_are_counted() -> None:
    c = MessageCounter({1, 2})
    c(_msg(250, 190, 0))
    c(_msg(250, 190, 100))
    assert c.received == 0 and c.loss == 0.0
    c(_msg(2, 1, 5))
    assert c.received == 1 and c.lost == 0


def _row(route: str, handoff: float | None, loss: float, found: float = 10.0) -> dict[str, object]:
    return {"transport": "onboard", "autopilot": "auslun", "route": route, "speed": 5.0, "outcome": "handoff",
            "time_to_handoff_s": handoff, "target_found_s": found, "target_error_m": 0.3, "wall_s": 30.0,
            "frames": 1600,
            "mavlink": {"sent": 100, "received": 100, "lost": 0, "out_of_order": 0, "loss": loss}}


def test_routed_vs_direct_ratio(capsys: pytest.CaptureFixture[str]) -> None:
    rows = [_row("direct", 160.0, 0.0), _row("mavproxy", 168.0, 0.01, found=40.0)]
    (c,) = _routed_vs_direct(rows)
    assert c["handoff_ratio"] == pytest.approx(1.05) and c["routed_loss"] == 0.01 and c["direct_loss"] == 0.0
    assert c["after_found_ratio"] == pytest.approx(128 / 150)
    assert _routed_vs_direct([_row("direct", 160.0, 0.0), _row("mavproxy", None, 0.0)])[0]["handoff_ratio"] is None
    assert _routed_vs_direct([_row("direct", 160.0, 0.0)]) == []
    _link_table(rows)
    out = capsys.readouterr().out.splitlines()
    assert "route" in out[0] and "msgs_lost" in out[0]
    assert out[2].split()[:3] == ["onboard", "auslun", "mavproxy"]


def test_bench_link_router_needs_mavproxy(tmp_path: object, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "link", "--router", "mavproxy", "--mavproxy", "/nonexistent/mavproxy.py"]) == 2
    assert "no mavproxy.py at /nonexistent/mavproxy.py" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["bench", "link", "--router", "mavlink-router"])
