"""The zoom controller of ``auslun_core.drivers.mavlink.zoom``: lens formulas, the shipped lens records,
operator-record validation, and the controller against simulated cameras (no link, no clock: the
simulation's time is passed in).

The simulated camera behaves as ArduPilot drives a SIYI pod (``AP_Camera::handle_mav_SET_CAMERA_ZOOM``,
``AP_Mount_Siyi``): it ACKs the zoom types it takes and DENIES the others, RANGE maps linearly onto the
multiplier (optionally truncated to tenths, as ``send_zoom_mult`` does), CONTINUOUS zooms at a rate until
0, and it reports ``zoomLevel`` = 100 (z - 1) / (z_max - 1).  Variants: a slewing, late-reporting camera;
a camera whose level refreshes only on a CONTINUOUS command (ArduPilot's SIYI driver); a camera whose
RANGE mapping is log-linear (not the model's); a lens 3 % wider than its record; a fixed CAMERA_FOV_STATUS.
"""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from auslun_core.drivers.mavlink import zoom as zm
from auslun_core.drivers.mavlink.link import mavlink
from auslun_core.drivers.mavlink.zoom import ZoomController, ZoomControllerParams
from auslun_core.lens import LensModel, lens_from_dict, load_lenses

DEG = math.pi / 180.0
TOL = 0.5 * DEG
LENSES = load_lenses()


def _f32(x: float) -> float:
    return float(struct.unpack("f", struct.pack("f", x))[0])


def _truncate_tenths(z: float) -> float:
    """The multiplier ArduPilot's ``send_zoom_mult`` gives the camera: integer part and the fraction's
    tenths truncated, in float32."""
    z = _f32(z)
    ip = math.floor(z)
    return ip + int(_f32(_f32(z - ip) * 10.0)) / 10.0


class SimCamera:
    """A zoom camera behind ArduPilot (see the module docstring).  Times in seconds."""

    def __init__(self, zoom_max: float, hfov_wide_deg: float, *, accepts: tuple[int, ...] = (
            zm.ZOOM_TYPE_RANGE, zm.ZOOM_TYPE_CONTINUOUS), step: float = 0.0, mapping: str = "linear",
            slew_log_per_s: float = math.inf, report_delay_s: float = 0.0, level_on_range: bool = True,
            level_frozen: bool = False, rate_log_per_s: float | None = None,
            fixed_fov_deg: float | None = None, drop_acks: int = 0) -> None:
        self.zmax, self.wide = zoom_max, math.radians(hfov_wide_deg)
        self.accepts, self.step, self.mapping = set(accepts), step, mapping
        self.slew, self.delay = slew_log_per_s, report_delay_s
        self.level_on_range, self.level_frozen = level_on_range, level_frozen
        self.rate = rate_log_per_s if rate_log_per_s is not None else math.log(zoom_max) / 4.0
        self.fixed_fov = None if fixed_fov_deg is None else math.radians(fixed_fov_deg)
        self.drop_acks = drop_acks  # the next so many commands get no ACK
        self.u = self.u_goal = 0.0
        self.direction = 0
        self.t = 0.0
        self.hist: list[tuple[float, float]] = [(0.0, 0.0)]
        self.reported_u = 0.0
        self.sent: list[tuple[float, int, float]] = []

    def advance(self, t: float) -> None:
        top = math.log(self.zmax)
        while self.t < t - 1e-12:
            dt = min(0.005, t - self.t)
            if self.direction:
                self.u = min(max(self.u + self.direction * self.rate * dt, 0.0), top)
            else:
                d, mv = self.u_goal - self.u, self.slew * dt
                self.u = self.u_goal if abs(d) <= mv else self.u + math.copysign(mv, d)
            self.t += dt
            self.hist.append((self.t, self.u))

    def command(self, t: float, zoom_type: int, value: float) -> int | None:
        """Apply a MAV_CMD_SET_CAMERA_ZOOM; its MAV_RESULT (None: no ACK)."""
        self.advance(t)
        self.sent.append((t, zoom_type, value))
        if zoom_type not in self.accepts:
            result: int | None = zm.MAV_RESULT_DENIED
        elif zoom_type == zm.ZOOM_TYPE_RANGE:
            z = 1 + (self.zmax - 1) * value / 100 if self.mapping == "linear" else self.zmax ** (value / 100)
            z = _truncate_tenths(z) if self.step else z
            self.u_goal, self.direction = math.log(min(max(z, 1.0), self.zmax)), 0
            result = zm.MAV_RESULT_ACCEPTED
        elif zoom_type == zm.ZOOM_TYPE_CONTINUOUS:
            self.direction = int(math.copysign(1, value)) if value else 0
            self.u_goal = self.u
            self.reported_u = self.u  # the camera's reply to a manual zoom carries its multiplier
            result = zm.MAV_RESULT_ACCEPTED
        else:  # ZOOM_TYPE_HORIZONTAL_FOV
            z = math.tan(self.wide / 2) / math.tan(math.radians(value) / 2)
            self.u_goal, self.direction = math.log(min(max(z, 1.0), self.zmax)), 0
            result = zm.MAV_RESULT_ACCEPTED
        if self.drop_acks > 0:
            self.drop_acks -= 1
            return None
        return result

    def zoom_level(self, t: float) -> float:
        self.advance(t)
        if self.level_frozen:
            return 0.0
        if self.level_on_range:
            u = next((u for tt, u in reversed(self.hist) if tt <= t - self.delay), self.hist[0][1])
        else:
            u = self.reported_u
        z = math.exp(u)
        if self.step:
            z = round(z / self.step) * self.step
        return 100 * (z - 1) / (self.zmax - 1)

    def true_hfov(self) -> float:
        return 2 * math.atan(math.tan(self.wide / 2) / math.exp(self.u))

    def fov_status(self) -> float:
        return self.fixed_fov if self.fixed_fov is not None else self.true_hfov()

    def commands(self, zoom_type: int) -> list[float]:
        return [v for _, ty, v in self.sent if ty == zoom_type]


def run(ctrl: ZoomController, cam: SimCamera, t0: float = 0.0, t_end: float = 60.0, dt: float = 0.02,
        level_dt: float = 0.1, fov: bool = True, until_settled: bool = True) -> float:
    """Drive ``ctrl`` and ``cam`` (CAMERA_SETTINGS and CAMERA_FOV_STATUS at 1 / ``level_dt``); the end time."""
    t, next_level = t0, t0
    while t < t_end:
        cam.advance(t)
        cmd = ctrl.next_command(t)
        if cmd is not None:
            result = cam.command(t, cmd.zoom_type, cmd.value)
            if result is not None:
                ctrl.on_ack(cmd.zoom_type, result)
        if t >= next_level - 1e-9:
            ctrl.on_zoom_level(cam.zoom_level(t), t)
            if fov:
                ctrl.on_fov_status(cam.fov_status(), t)
            next_level += level_dt
        if until_settled and ctrl.settled:
            break
        t += dt
    return t


def _plain(name: str, step: float = 0.0) -> LensModel:
    """A shipped lens with the given multiplier step."""
    lens = LENSES[name]
    return LensModel(lens.name, lens.hfov_wide_rad, lens.zoom_max, zoom_step=step)


def _targets(lens: LensModel, n: int = 12) -> list[float]:
    return [float(h) for h in np.geomspace(lens.hfov_wide_rad, lens.hfov_narrow_rad, n)]


def _camera_for(lens: LensModel, **kw: Any) -> SimCamera:
    return SimCamera(lens.zoom_max, math.degrees(lens.hfov_wide_rad), step=lens.zoom_step, **kw)


# ------------------------------------------------------------------------------------------ formulas


def test_the_mavlink_numbers_are_pymavlinks() -> None:
    for name in ("ZOOM_TYPE_STEP", "ZOOM_TYPE_CONTINUOUS", "ZOOM_TYPE_RANGE", "ZOOM_TYPE_FOCAL_LENGTH",
                 "ZOOM_TYPE_HORIZONTAL_FOV", "MAV_RESULT_ACCEPTED", "MAV_RESULT_TEMPORARILY_REJECTED",
                 "MAV_RESULT_DENIED", "MAV_RESULT_UNSUPPORTED", "MAV_RESULT_FAILED", "MAV_RESULT_IN_PROGRESS"):
        assert getattr(zm, name) == getattr(mavlink, name), name


def test_pinhole_formulas_closed_form() -> None:
    lens = LensModel("t", math.radians(90.0), 10.0)  # tan(45 deg) = 1: z = 1 / tan(H / 2)
    assert lens.hfov_for_zoom(1.0) == pytest.approx(math.radians(90.0), abs=1e-12)
    assert lens.hfov_for_zoom(2.0) == pytest.approx(2 * math.atan(0.5), abs=1e-12)
    assert lens.hfov_narrow_rad == pytest.approx(2 * math.atan(0.1), abs=1e-12)
    assert lens.zoom_for_hfov(math.radians(60.0)) == pytest.approx(math.sqrt(3.0), rel=1e-12)  # 1 / tan 30
    assert lens.percent_for_zoom(5.5) == pytest.approx(50.0)  # 100 (z - 1) / (z_max - 1)
    assert lens.zoom_for_percent(25.0) == pytest.approx(3.25)
    assert lens.percent_for_hfov(2 * math.atan(1 / 5.5)) == pytest.approx(50.0, abs=1e-9)
    assert lens.hfov_for_percent(0.0) == pytest.approx(lens.hfov_wide_rad)
    assert lens.hfov_for_percent(100.0) == pytest.approx(lens.hfov_narrow_rad)
    # clamped to the lens's range
    assert lens.zoom_for_hfov(math.radians(120.0)) == 1.0
    assert lens.zoom_for_hfov(math.radians(1.0)) == 10.0
    assert lens.hfov_for_zoom(0.5) == pytest.approx(lens.hfov_wide_rad)
    assert lens.percent_for_zoom(20.0) == 100.0


@pytest.mark.parametrize("name", sorted(LENSES))
def test_round_trips(name: str) -> None:
    lens = LENSES[name]
    for z in np.geomspace(1.0, lens.zoom_max, 25):
        assert lens.zoom_for_hfov(lens.hfov_for_zoom(z)) == pytest.approx(z, rel=1e-9)
    for p in np.linspace(0.0, 100.0, 21):
        assert lens.percent_for_hfov(lens.hfov_for_percent(p)) == pytest.approx(p, abs=1e-7)
    for h in _targets(lens, 25):
        assert lens.hfov_for_percent(lens.percent_for_hfov(h)) == pytest.approx(h, abs=1e-12)


def test_a_table_of_a_pinhole_lens_is_the_pinhole_model() -> None:
    pin = LensModel("p", math.radians(62.0), 30.0)
    tab = LensModel("t", pin.hfov_wide_rad, 30.0, table=tuple((z, pin.hfov_for_zoom(z)) for z in (1, 3, 10, 30)))
    for z in np.geomspace(1.0, 30.0, 40):  # exact between the points too (linear in log z / log tan)
        assert tab.hfov_for_zoom(z) == pytest.approx(pin.hfov_for_zoom(z), rel=1e-12)


def test_a_measured_table_overrides_the_pinhole_model_monotonically() -> None:
    table = [[1.0, 62.0], [2.0, 35.0], [5.0, 14.0], [10.0, 7.5], [30.0, 2.4]]
    lens = lens_from_dict({"name": "measured", "hfov_wide_deg": 62.0, "zoom_max": 30.0, "table": table})
    pin = LensModel("p", lens.hfov_wide_rad, 30.0)
    for z, h in table:
        assert lens.hfov_for_zoom(z) == pytest.approx(math.radians(h), rel=1e-12)
        assert lens.zoom_for_hfov(math.radians(h)) == pytest.approx(z, rel=1e-9)
    assert abs(lens.hfov_for_zoom(2.0) - pin.hfov_for_zoom(2.0)) > math.radians(1.0)  # not the pinhole's
    zs = np.geomspace(1.0, 30.0, 400)
    hs = [lens.hfov_for_zoom(z) for z in zs]
    assert all(b < a for a, b in zip(hs, hs[1:], strict=False))  # strictly decreasing
    for z, h in zip(zs, hs, strict=True):
        assert lens.zoom_for_hfov(h) == pytest.approx(z, rel=1e-9)
    assert lens.percent_for_hfov(math.radians(7.5)) == pytest.approx(100 * 9 / 29)


# ------------------------------------------------------------------------------------------- records


def test_the_shipped_records_match_their_cited_numbers() -> None:
    cited = {"siyi_a8_mini": (81.0, 6.0, "81 deg", "6x"), "siyi_zr10": (62.0, 30.0, "62 deg", "30x"),
             "siyi_zr30": (58.0, 30.0, "58 deg", "30x")}
    assert set(LENSES) == set(cited)
    import auslun_core.lens as lens_module

    doc = json.loads((Path(lens_module.__file__).with_name("lenses.json")).read_text())
    sources = {rec["name"]: rec["source"] for rec in doc["lenses"]}
    for name, (hfov_deg, zoom_max, hfov_text, zoom_text) in cited.items():
        lens = LENSES[name]
        assert lens.hfov_wide_rad == pytest.approx(math.radians(hfov_deg), abs=1e-12)
        assert lens.zoom_max == zoom_max
        assert lens.zoom_step == 0.1  # ArduPilot sends the multiplier in tenths
        assert lens.table is None
        assert hfov_text in sources[name]["hfov_wide_deg"] and "siyi" in sources[name]["hfov_wide_deg"].lower()
        assert zoom_text in sources[name]["zoom_max"] and "AP_Mount_Siyi.cpp" in sources[name]["zoom_max"]
    assert LENSES["siyi_zr30"].hfov_narrow_rad == pytest.approx(2 * math.atan(math.tan(math.radians(29)) / 30))


def test_load_lenses_reads_a_path_and_rejects_duplicate_names(tmp_path: Path) -> None:
    rec = {"name": "x", "hfov_wide_deg": 50.0, "zoom_max": 4.0}
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"lenses": [rec]}))
    assert load_lenses(good)["x"].zoom_max == 4.0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"lenses": [rec, rec]}))
    with pytest.raises(ValueError, match=r"lenses\[1\]\.name: duplicate name 'x'"):
        load_lenses(bad)


_OK: dict[str, Any] = {"name": "op", "hfov_wide_deg": 60.0, "zoom_max": 10.0}


@pytest.mark.parametrize(("change", "message"), [
    ({"hfov_wide_deg": 200}, "lens.hfov_wide_deg: must be in [0.05, 180), got 200"),
    ({"hfov_wide_deg": 0}, "lens.hfov_wide_deg: must be in [0.05, 180), got 0"),
    ({"hfov_wide_deg": "60"}, "lens.hfov_wide_deg: must be in [0.05, 180), got '60'"),
    ({"zoom_max": 0.5}, "lens.zoom_max: must be in [1, 1000], got 0.5"),
    ({"zoom_max": math.nan}, "lens.zoom_max: must be in [1, 1000], got nan"),
    ({"name": ""}, "lens.name: must be a non-empty string"),
    ({"name": None}, "lens.name: required"),
    ({"hfov_wide": 60.0}, "lens.hfov_wide: unknown key"),
    ({"zoom_step": -0.1}, "lens.zoom_step: must be 0 or in (0, zoom_max - 1), got -0.1"),
    ({"table": [[1, 60.0]]}, "lens.table: must be a list of 2 to 1000"),
    ({"table": [[1, 60.0], [10]]}, "lens.table[1]: must be a [zoom, hfov_deg] pair"),
    ({"table": [[1.5, 60.0], [10, 8.0]]}, "lens.table[0]: must start at zoom 1"),
    ({"table": [[1, 59.0], [10, 8.0]]}, "lens.table[0]: hfov_deg must equal hfov_wide_deg"),
    ({"table": [[1, 60.0], [5, 20.0], [4, 10.0], [10, 8.0]]}, "lens.table[2]: zoom must increase"),
    ({"table": [[1, 60.0], [5, 20.0], [7, 25.0], [10, 8.0]]}, "lens.table[2]: zoom must increase and hfov_deg"),
    ({"table": [[1, 60.0], [8, 8.0]]}, "lens.table[1]: must end at zoom_max"),
])
def test_operator_record_errors_name_the_field(change: dict[str, Any], message: str) -> None:
    rec = {k: v for k, v in {**_OK, **change}.items() if v is not None}
    with pytest.raises(ValueError) as err:
        lens_from_dict(rec)
    assert str(err.value).startswith(message), str(err.value)


def test_an_operator_record_with_a_table_is_taken() -> None:
    lens = lens_from_dict({**_OK, "zoom_step": 0.1, "table": [[1, 60.0], [4, 16.0], [10, 6.5]],
                           "model": "operator's pod", "source": "measured on the bench"}, where="mission.pod.lens")
    assert (lens.name, lens.zoom_max, lens.zoom_step) == ("op", 10.0, 0.1)
    assert lens.hfov_narrow_rad == pytest.approx(math.radians(6.5))
    with pytest.raises(ValueError, match=r"^mission\.pod\.lens\.zoom_max"):
        lens_from_dict({**_OK, "zoom_max": 2000}, where="mission.pod.lens")


def test_a_lens_model_checks_its_radian_fields() -> None:
    with pytest.raises(ValueError, match=r"^lens\.hfov_wide_rad: must be in \(0, pi\), got 4\.0"):
        LensModel("x", 4.0, 10.0)
    with pytest.raises(ValueError, match=r"^lens\.zoom_max"):
        LensModel("x", 1.0, 0.9)
    with pytest.raises(ValueError, match=r"^lens\.table\[1\]"):
        LensModel("x", 1.0, 10.0, table=((1.0, 1.0), (10.0, 1.2)))


# ---------------------------------------------------------------------------------------- controller


@pytest.mark.parametrize("name", sorted(LENSES))
@pytest.mark.parametrize("lag", [False, True], ids=["prompt", "slewing+late"])
def test_range_settles_within_half_a_degree_in_at_most_three_rounds(name: str, lag: bool) -> None:
    """A SIYI-like camera (RANGE linear onto the multiplier), HFOV denied as by ArduPilot; the lagging
    one slews 0.8 ln-zoom/s (30x in ~4 s) and reports 0.3 s late.  Measured: 1 round for every target."""
    lens = _plain(name)
    kw: dict[str, Any] = {"slew_log_per_s": 0.8, "report_delay_s": 0.3} if lag else {}
    for target in _targets(lens):
        cam, ctrl = _camera_for(lens, **kw), ZoomController(lens)
        ctrl.set_target(target)
        run(ctrl, cam)
        assert ctrl.settled and ctrl.method == zm.METHOD_RANGE
        assert ctrl.rounds_to_settle is not None and ctrl.rounds_to_settle <= 3
        assert abs(cam.true_hfov() - target) <= TOL
        assert abs(ctrl.hfov_estimate_rad - target) <= TOL
        assert len(cam.commands(zm.ZOOM_TYPE_RANGE)) == ctrl.rounds  # one command per round: no windup on lag


@pytest.mark.parametrize("name", sorted(LENSES))
def test_range_settles_on_the_best_step_of_a_camera_taking_tenths(name: str) -> None:
    """ArduPilot truncates the multiplier to tenths: at 1.0x -> 1.1x the A8's HFOV jumps 5 deg, so
    "settled" is within 0.5 deg of the best step's HFOV.  Measured: 1 round."""
    lens = _plain(name, step=0.1)
    for target in _targets(lens, 15):
        cam, ctrl = _camera_for(lens, slew_log_per_s=0.8, report_delay_s=0.3), ZoomController(lens)
        ctrl.set_target(target)
        run(ctrl, cam)
        assert ctrl.settled and ctrl.rounds_to_settle is not None and ctrl.rounds_to_settle <= 3
        steps = np.arange(1.0, lens.zoom_max + 1e-9, 0.1)
        best = min(abs(lens.hfov_for_zoom(z) - target) for z in steps)
        assert abs(cam.true_hfov() - target) <= best + 1e-9 + 1e-6  # it sits on the nearest step
        assert abs(ctrl.hfov_estimate_rad - cam.true_hfov()) <= 1e-9


def test_a_sequence_of_targets_stays_at_one_round_each() -> None:
    lens = _plain("siyi_zr10", step=0.1)
    cam, ctrl, t = _camera_for(lens), ZoomController(lens), 0.0
    rounds = []
    for target in _targets(lens, 10) + _targets(lens, 7)[::-1]:
        ctrl.set_target(target)
        t = run(ctrl, cam, t0=t, t_end=t + 30) + 0.02
        assert ctrl.settled
        rounds.append(ctrl.rounds_to_settle)
    assert rounds == [1] * len(rounds)
    assert cam.commands(zm.ZOOM_TYPE_HORIZONTAL_FOV) == [pytest.approx(math.degrees(lens.hfov_wide_rad))]


def test_a_stale_zoom_level_is_refreshed_with_a_stop() -> None:
    """ArduPilot's SIYI driver reports the multiplier of the last manual-zoom reply: after a RANGE
    command zoomLevel does not move until a CONTINUOUS command.  Without the stop the first round
    would read the old level (1x) and command a far larger zoom."""
    lens = _plain("siyi_zr10", step=0.1)
    cam, ctrl, t = _camera_for(lens, level_on_range=False), ZoomController(lens), 0.0
    for target in (math.radians(20.0), math.radians(6.0), math.radians(40.0)):
        ctrl.set_target(target)
        t = run(ctrl, cam, t0=t, t_end=t + 30) + 0.02
        assert ctrl.settled and ctrl.rounds_to_settle == 1 and not ctrl.open_loop
        assert abs(ctrl.hfov_estimate_rad - cam.true_hfov()) <= 1e-9
        assert abs(cam.true_hfov() - target) <= ctrl._tol_for(ctrl.target_hfov_rad or 0.0)
    kinds = [(ty, v) for _, ty, v in cam.sent]
    ranges = [i for i, (ty, _) in enumerate(kinds) if ty == zm.ZOOM_TYPE_RANGE]
    assert len(ranges) == 3
    for i in ranges:  # every RANGE command is followed by a stop
        assert kinds[i + 1] == (zm.ZOOM_TYPE_CONTINUOUS, 0.0)


def test_a_zoom_level_that_never_moves_leaves_the_loop_open() -> None:
    lens = _plain("siyi_zr10", step=0.1)
    cam, ctrl = _camera_for(lens, level_frozen=True), ZoomController(lens)
    target = math.radians(10.0)
    ctrl.set_target(target)
    run(ctrl, cam, t_end=30.0, until_settled=False)
    assert ctrl.open_loop and not ctrl.settled
    model_cmd = cam.commands(zm.ZOOM_TYPE_RANGE)[0]
    assert cam.commands(zm.ZOOM_TYPE_RANGE)[-1] == model_cmd  # back at the model's command
    assert abs(ctrl.hfov_estimate_rad - lens.hfov_for_percent(model_cmd)) <= 1e-12
    assert abs(cam.true_hfov() - target) <= ctrl._tol_for(target)


def test_a_camera_whose_range_mapping_is_not_the_models_still_converges() -> None:
    """RANGE log-linear (z = z_max^(p/100), as the project's simulated vehicle maps it) while the
    reported level stays linear in the multiplier.  Measured worst case: 6 rounds (ZR10, first
    target near the wide end); later targets of a sequence 1-3 rounds (the map is learnt)."""
    lens = _plain("siyi_zr10")
    worst = 0
    for target in _targets(lens, 15):
        cam, ctrl = _camera_for(lens, mapping="loglinear"), ZoomController(lens)
        ctrl.set_target(target)
        run(ctrl, cam)
        assert ctrl.settled and abs(cam.true_hfov() - target) <= TOL
        worst = max(worst, ctrl.rounds_to_settle or 99)
    assert worst <= 6
    cam, ctrl, t, rounds = _camera_for(lens, mapping="loglinear"), ZoomController(lens), 0.0, []
    for target in _targets(lens, 15):
        ctrl.set_target(target)
        t = run(ctrl, cam, t0=t, t_end=t + 60) + 0.02
        assert ctrl.settled
        rounds.append(ctrl.rounds_to_settle or 99)
    assert max(rounds[7:]) == 1 and max(rounds) <= 6


def test_a_lens_3_percent_off_its_record_settles_on_the_record_and_only_a_table_fixes_the_frames() -> None:
    """zoomLevel says where the zoom is, not what the optics do: a real wide HFOV 3 % above the record
    is invisible to the loop (it settles in 1 round on the record) and the frame HFOV is ~3 % off; a
    measured table of the real lens makes the estimate right."""
    record = _plain("siyi_zr30")
    real_wide_deg = 58.0 * 1.03
    for target in (math.radians(40.0), math.radians(12.0), math.radians(3.0)):
        cam, ctrl = SimCamera(30.0, real_wide_deg), ZoomController(record)
        ctrl.set_target(target)
        run(ctrl, cam)
        assert ctrl.settled and ctrl.rounds_to_settle == 1
        assert abs(ctrl.hfov_estimate_rad - target) <= TOL
        assert cam.true_hfov() / ctrl.hfov_estimate_rad == pytest.approx(1.03, abs=0.012)
    real = LensModel("zr30_measured", math.radians(real_wide_deg), 30.0, table=tuple(
        (z, 2 * math.atan(math.tan(math.radians(real_wide_deg) / 2) / z)) for z in (1.0, 2.0, 5.0, 12.0, 30.0)))
    for target in (math.radians(40.0), math.radians(12.0), math.radians(3.0)):
        cam, ctrl = SimCamera(30.0, real_wide_deg), ZoomController(real)
        ctrl.set_target(target)
        run(ctrl, cam)
        assert ctrl.settled and abs(cam.true_hfov() - target) <= TOL
        assert abs(ctrl.hfov_estimate_rad - cam.true_hfov()) <= 1e-9


def test_hfov_accepted_stays_in_hfov_mode() -> None:
    lens = _plain("siyi_zr10")
    cam = _camera_for(lens, accepts=(zm.ZOOM_TYPE_HORIZONTAL_FOV, zm.ZOOM_TYPE_RANGE, zm.ZOOM_TYPE_CONTINUOUS))
    ctrl, t = ZoomController(lens), 0.0
    for target_deg in (30.0, 5.0, 50.0):
        ctrl.set_target(math.radians(target_deg))
        t = run(ctrl, cam, t0=t, t_end=t + 10) + 0.02
        assert ctrl.method == zm.METHOD_HFOV and ctrl.method_confirmed and ctrl.settled
        assert ctrl.hfov_estimate_rad == pytest.approx(cam.fov_status()) and cam.fov_status() == pytest.approx(
            math.radians(target_deg))
    assert {ty for _, ty, _ in cam.sent} == {zm.ZOOM_TYPE_HORIZONTAL_FOV}
    assert cam.commands(zm.ZOOM_TYPE_HORIZONTAL_FOV) == [pytest.approx(v) for v in (30.0, 5.0, 50.0)]  # degrees
    assert ctrl.refused == frozenset()


def test_hfov_denied_then_range_accepted_is_range_mode() -> None:
    lens = _plain("siyi_a8_mini")
    cam, ctrl = _camera_for(lens), ZoomController(lens)
    ctrl.set_target(math.radians(40.0))
    first = ctrl.next_command(0.0)
    assert first == (zm.ZOOM_TYPE_HORIZONTAL_FOV, pytest.approx(40.0))
    assert ctrl.hfov_estimate_rad == pytest.approx(math.radians(40.0))  # before feedback: the commanded value
    ctrl.on_ack(zm.ZOOM_TYPE_HORIZONTAL_FOV, mavlink.MAV_RESULT_DENIED)
    assert ctrl.method == zm.METHOD_RANGE and not ctrl.method_confirmed
    second = ctrl.next_command(0.02)
    assert second is not None and second.zoom_type == zm.ZOOM_TYPE_RANGE
    assert lens.zoom_for_percent(second.value) == pytest.approx(lens.zoom_for_hfov(math.radians(40.0)), abs=0.1)
    assert ctrl.hfov_estimate_rad == pytest.approx(lens.hfov_for_percent(second.value))  # the commanded value
    ctrl.on_ack(zm.ZOOM_TYPE_RANGE, mavlink.MAV_RESULT_ACCEPTED)
    assert ctrl.method_confirmed and ctrl.refused == {zm.ZOOM_TYPE_HORIZONTAL_FOV}
    cam.command(0.02, *second)
    run(ctrl, cam, t0=0.04)
    assert ctrl.settled and ctrl.method == zm.METHOD_RANGE
    ctrl.set_target(math.radians(20.0))  # the refusal is remembered
    nxt = ctrl.next_command(30.0)
    assert nxt is not None and nxt.zoom_type == zm.ZOOM_TYPE_RANGE


@pytest.mark.parametrize("name", sorted(LENSES))
def test_both_denied_continuous_converges(name: str) -> None:
    """Timed pulses.  The camera sweeps its range in 4 s, 25 % faster than the controller's first
    guess (5 s), and is called every 20 ms.  Measured: at most 3 rounds, also with the level reported
    in tenths."""
    for step in (0.0, 0.1):
        lens = _plain(name, step)
        for target in _targets(lens, 10):
            cam = _camera_for(lens, accepts=(zm.ZOOM_TYPE_CONTINUOUS,))
            ctrl = ZoomController(lens)
            ctrl.set_target(target)
            run(ctrl, cam)
            assert ctrl.method == zm.METHOD_CONTINUOUS and ctrl.refused == {zm.ZOOM_TYPE_HORIZONTAL_FOV,
                                                                             zm.ZOOM_TYPE_RANGE}
            assert ctrl.settled and ctrl.rounds_to_settle is not None and ctrl.rounds_to_settle <= 3
            assert cam.direction == 0  # stopped
            assert abs(ctrl.hfov_estimate_rad - target) <= ctrl._tol_for(ctrl.target_hfov_rad or 0.0)
            assert abs(cam.true_hfov() - target) <= ctrl._tol_for(ctrl.target_hfov_rad or 0.0) + (
                0.5 * abs(lens.hfov_for_zoom(lens.zoom_for_hfov(target) + step) - target) if step else 0.0)
            if step == 0.0:
                assert abs(cam.true_hfov() - target) <= 1.0 * DEG
        values = cam.commands(zm.ZOOM_TYPE_CONTINUOUS)
        assert values[0] == 0.0 and set(values) <= {-1.0, 0.0, 1.0} and values[-1] == 0.0


def test_the_continuous_rate_is_learnt() -> None:
    lens = _plain("siyi_zr30")
    cam = _camera_for(lens, accepts=(zm.ZOOM_TYPE_CONTINUOUS,), rate_log_per_s=0.3)
    ctrl = ZoomController(lens)
    assert ctrl.zoom_rate_log_per_s == pytest.approx(math.log(30) / 5)
    ctrl.set_target(math.radians(4.0))
    run(ctrl, cam)
    assert ctrl.settled
    assert ctrl.zoom_rate_log_per_s == pytest.approx(0.3, rel=0.15)


def test_the_frame_hfov_never_comes_from_a_fixed_fov_status_in_range_mode() -> None:
    """ArduPilot's CAMERA_FOV_STATUS hfov is the CAMx_HFOV parameter: here 50 deg whatever the zoom."""
    lens = _plain("siyi_zr10")
    cam, ctrl = _camera_for(lens, fixed_fov_deg=50.0), ZoomController(lens)
    ctrl.on_fov_status(math.radians(50.0), 0.0)  # while HFOV is still being probed: not believed either
    ctrl.set_target(math.radians(8.0))
    assert ctrl.next_command(0.0) is not None
    ctrl.on_fov_status(math.radians(50.0), 0.01)
    assert ctrl.hfov_estimate_rad == pytest.approx(math.radians(8.0))
    ctrl.on_ack(zm.ZOOM_TYPE_HORIZONTAL_FOV, mavlink.MAV_RESULT_DENIED)
    t, seen = 0.02, []
    while t < 10.0:
        cam.advance(t)
        cmd = ctrl.next_command(t)
        if cmd is not None:
            result = cam.command(t, *cmd)
            assert result is not None
            ctrl.on_ack(cmd.zoom_type, result)
        if round(t / 0.02) % 5 == 0:
            ctrl.on_zoom_level(cam.zoom_level(t), t)
            ctrl.on_fov_status(cam.fov_status(), t)
        seen.append(ctrl.hfov_estimate_rad)
        t += 0.02
    assert ctrl.settled and ctrl.method == zm.METHOD_RANGE
    assert all(abs(h - math.radians(50.0)) > math.radians(5.0) for h in seen)
    assert ctrl.hfov_estimate_rad == pytest.approx(cam.true_hfov(), abs=1e-9)
    assert ctrl.hfov_estimate_rad == pytest.approx(math.radians(8.0), abs=TOL)


def test_the_estimate_before_any_feedback() -> None:
    lens = _plain("siyi_a8_mini")
    ctrl = ZoomController(lens)
    assert ctrl.hfov_estimate_rad == lens.hfov_wide_rad and ctrl.next_command(0.0) is None  # no target
    no_lens = ZoomController(None)
    assert no_lens.hfov_estimate_rad == ZoomControllerParams().hfov_default_rad
    assert no_lens.method == zm.METHOD_HFOV
    no_lens.set_target(math.radians(30.0))
    assert no_lens.next_command(0.0) == (zm.ZOOM_TYPE_HORIZONTAL_FOV, pytest.approx(30.0))
    no_lens.on_ack(zm.ZOOM_TYPE_HORIZONTAL_FOV, mavlink.MAV_RESULT_UNSUPPORTED)
    assert no_lens.method is None and no_lens.next_command(1.0) is None  # nothing else without a lens


def test_every_type_refused_leaves_no_method() -> None:
    lens = _plain("siyi_zr10")
    cam, ctrl = _camera_for(lens, accepts=()), ZoomController(lens)
    ctrl.set_target(math.radians(20.0))
    run(ctrl, cam, t_end=5.0, until_settled=False)
    assert ctrl.method is None and not ctrl.settled
    assert [ty for _, ty, _ in cam.sent] == [zm.ZOOM_TYPE_HORIZONTAL_FOV, zm.ZOOM_TYPE_RANGE, zm.ZOOM_TYPE_CONTINUOUS]
    assert ctrl.hfov_estimate_rad == lens.hfov_wide_rad


def test_no_ack_after_three_sends_counts_as_a_refusal() -> None:
    lens = _plain("siyi_zr10")
    cam, ctrl = _camera_for(lens, drop_acks=3), ZoomController(lens)  # HFOV sent 3 times, never answered
    ctrl.set_target(math.radians(20.0))
    run(ctrl, cam)
    hfov_sends = [t for t, ty, _ in cam.sent if ty == zm.ZOOM_TYPE_HORIZONTAL_FOV]
    assert hfov_sends == [pytest.approx(0.0), pytest.approx(1.0), pytest.approx(2.0)]  # resend_s apart
    assert ctrl.method == zm.METHOD_RANGE and ctrl.settled
    assert zm.ZOOM_TYPE_HORIZONTAL_FOV in ctrl.refused


def test_a_failure_after_acceptance_is_retried_before_refusing() -> None:
    lens = _plain("siyi_zr10")
    ctrl = ZoomController(lens, methods=(zm.METHOD_RANGE, zm.METHOD_CONTINUOUS))
    ctrl.set_target(math.radians(20.0))
    cmd = ctrl.next_command(0.0)
    assert cmd is not None and cmd.zoom_type == zm.ZOOM_TYPE_RANGE
    ctrl.on_ack(zm.ZOOM_TYPE_RANGE, mavlink.MAV_RESULT_ACCEPTED)
    ctrl.set_target(math.radians(10.0))
    t = 0.1
    for n in range(3):
        cmd = ctrl.next_command(t)
        assert cmd is not None and cmd.zoom_type == zm.ZOOM_TYPE_RANGE, n
        ctrl.on_ack(zm.ZOOM_TYPE_RANGE, mavlink.MAV_RESULT_FAILED)
        assert ctrl.method == (zm.METHOD_RANGE if n < 2 else zm.METHOD_CONTINUOUS)
        assert ctrl.next_command(t + 0.5) is None or n == 2  # retried only after resend_s
        t += 1.0


def test_a_temporarily_rejected_command_is_resent_and_not_refused() -> None:
    lens = _plain("siyi_zr10")
    ctrl = ZoomController(lens, methods=(zm.METHOD_RANGE,))
    ctrl.set_target(math.radians(20.0))
    first = ctrl.next_command(0.0)
    ctrl.on_ack(zm.ZOOM_TYPE_RANGE, mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
    assert ctrl.next_command(0.5) is None
    assert ctrl.next_command(1.0) == first
    assert ctrl.method == zm.METHOD_RANGE and ctrl.refused == frozenset()


def test_a_lost_stop_is_resent() -> None:
    """A continuous pulse whose stop is not acknowledged: the stop goes out again after resend_s (a
    lost stop would run the zoom to its end)."""
    lens = _plain("siyi_zr10")
    ctrl = ZoomController(lens, methods=(zm.METHOD_CONTINUOUS,))
    ctrl.set_target(math.radians(10.0))
    assert ctrl.next_command(0.0) == (zm.ZOOM_TYPE_CONTINUOUS, 0.0)  # the probe
    ctrl.on_ack(zm.ZOOM_TYPE_CONTINUOUS, mavlink.MAV_RESULT_ACCEPTED)
    for k in range(10):
        ctrl.on_zoom_level(0.0, 0.1 * k)
    pulse = ctrl.next_command(1.0)
    assert pulse == (zm.ZOOM_TYPE_CONTINUOUS, 1.0)
    ctrl.on_ack(zm.ZOOM_TYPE_CONTINUOUS, mavlink.MAV_RESULT_ACCEPTED)
    t, stop_t = 1.0, None
    while stop_t is None:
        t += 0.02
        cmd = ctrl.next_command(t)
        if cmd is not None:
            assert cmd == (zm.ZOOM_TYPE_CONTINUOUS, 0.0)
            stop_t = t
    assert stop_t - 1.0 == pytest.approx(math.log(lens.zoom_for_hfov(math.radians(10.0))) / ctrl.zoom_rate_log_per_s,
                                         abs=0.03)  # the pulse length: log-zoom error over the rate
    assert ctrl.next_command(stop_t + 0.5) is None
    assert ctrl.next_command(stop_t + 1.0) == (zm.ZOOM_TYPE_CONTINUOUS, 0.0)  # no ACK: sent again


def test_a_target_outside_the_lens_is_clamped() -> None:
    lens = _plain("siyi_a8_mini")
    cam, ctrl = _camera_for(lens), ZoomController(lens)
    ctrl.set_target(math.radians(120.0))
    assert ctrl.target_hfov_rad == pytest.approx(lens.hfov_wide_rad)
    run(ctrl, cam)
    assert ctrl.settled and cam.u == 0.0
    ctrl.set_target(math.radians(1.0))
    assert ctrl.target_hfov_rad == pytest.approx(lens.hfov_narrow_rad)
    run(ctrl, cam, t0=20.0, t_end=80.0)
    assert ctrl.settled and math.exp(cam.u) == pytest.approx(6.0)


def test_bad_inputs_are_refused() -> None:
    with pytest.raises(ValueError, match=r"^methods: unknown method 'zoom'"):
        ZoomController(None, methods=("zoom",))
    with pytest.raises(ValueError, match=r"^ZoomControllerParams\.settle_s"):
        ZoomControllerParams(settle_s=0.0)
    ctrl = ZoomController(_plain("siyi_zr10"))
    with pytest.raises(ValueError, match=r"^hfov_rad"):
        ctrl.set_target(0.0)
    ctrl.on_zoom_level(math.nan, 0.0)  # zoomLevel unknown: ignored
    ctrl.on_fov_status(math.nan, 0.0)
    assert ctrl.hfov_estimate_rad == _plain("siyi_zr10").hfov_wide_rad


def test_without_any_zoom_level_the_loop_is_open_and_the_estimate_is_the_commands() -> None:
    """A camera that streams no CAMERA_SETTINGS (or only NaN): after feedback_timeout_s the controller
    says open loop, keeps its single command, and the estimate is the model of that command; a level
    arriving later closes the loop again."""
    lens = _plain("siyi_zr10")
    cam, ctrl = _camera_for(lens), ZoomController(lens, methods=(zm.METHOD_RANGE,))
    ctrl.set_target(math.radians(12.0))
    t = 0.0
    while t < 8.0:
        cmd = ctrl.next_command(t)
        if cmd is not None:
            result = cam.command(t, *cmd)
            assert result is not None
            ctrl.on_ack(cmd.zoom_type, result)
        ctrl.on_zoom_level(math.nan, t)  # zoomLevel unknown
        assert ctrl.open_loop == (t >= ZoomControllerParams().feedback_timeout_s)
        t += 0.1
    assert not ctrl.settled and len(cam.sent) == 1
    assert ctrl.hfov_estimate_rad == pytest.approx(lens.hfov_for_percent(cam.sent[0][2]))
    run(ctrl, cam, t0=t, t_end=t + 5.0)
    assert ctrl.settled and not ctrl.open_loop and abs(cam.true_hfov() - math.radians(12.0)) <= TOL


def test_the_simulated_pod_zooms_through_the_missions_own_lens() -> None:
    """``sim-vehicle --lens`` / a mission's ``pod.lens``: the simulated camera is that lens (its
    HFOV range and multiplier), with the ArduPilot tenths where the record has no step."""
    import dataclasses

    import numpy as np

    from auslun_core.camera import ZoomModel
    from auslun_core.drivers.vehicle_sim.vehicle_commands import pod_lens
    from auslun_core.sim.scenario import load_scenario
    from auslun_core.sim.world import World, WorldParams

    sc = load_scenario("corridor", np.random.default_rng(1))
    plain = World(sc, WorldParams(), np.random.default_rng(1))
    assert pod_lens(plain).name == "simulated pod"
    a8 = dataclasses.replace(load_lenses()["siyi_a8_mini"], zoom_step=0.0)
    pod = dataclasses.replace(sc.mission.pod, zoom=ZoomModel(a8.hfov_narrow_rad, a8.hfov_wide_rad), lens=a8)
    world = World(dataclasses.replace(sc, mission=dataclasses.replace(sc.mission, pod=pod)), WorldParams(),
                  np.random.default_rng(1))
    got = pod_lens(world, zoom_step=0.1)
    assert got.name == "siyi_a8_mini" and got.zoom_max == 6.0 and got.zoom_step == 0.1
    assert got.hfov_wide_rad == pytest.approx(math.radians(81.0))
