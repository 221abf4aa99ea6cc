"""The 3D scene of the GCS (viser), built only from the mission, its plan and the live state.

A :class:`MissionScene` owns a ``viser.ViserServer`` on loopback (proxied under ``/viser/``
by :mod:`gcs_server.viser_proxy`).  :meth:`MissionScene.set_mission` draws the static part of a
run: the water grid, the search polygon, the planned rings (annular footprint sectors, one
colour per ring) and their sweeps (red arcs at each segment's centre range).
:meth:`MissionScene.update` moves the live part: UAV, pod frustum and its footprint on the
water, target and USV estimates with their 1-sigma ellipses, the USV track and the navigation
vector.  Every live node is created once in :meth:`MissionScene.start` and then only moved or
re-shaped through its handle, so a long run never adds scene nodes.

Frames: local ENU (x east, y north, z up, water at z = 0); camera forward-left-up; pod pitch
positive down and yaw positive left relative to the body.  viser's frustum is an OpenCV camera
(+z forward, +x right, +y down) with a *vertical* FOV: :func:`frustum_pose` is the one place that
converts.  Degrees only in the dicts this module reads (mission file, plan JSON, state).

Threads: :meth:`update` and :meth:`set_mission` run in the app's event loop; the GUI buttons run
in viser's own loop and hand their callbacks over to the app's loop (captured by :meth:`start`).
"""

from __future__ import annotations

import asyncio
import hmac
import logging
import math
import time
from collections import deque
from collections.abc import Awaitable, Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import viser
from numpy.typing import NDArray
from viser.transforms import SO3

from auslun_core.camera import footprint_xy, vfov_from_hfov
from auslun_core.frames import R_L_C, rot_z
from auslun_core.types import FloatArray

if TYPE_CHECKING:
    from gcs_server.runtime import Runtime
    from gcs_server.store import Store

log = logging.getLogger(__name__)

Wxyz = tuple[float, float, float, float]

DEFAULT_ASPECT = 16.0 / 9.0
#: OpenCV camera axes (x right, y down, z forward) expressed in our forward-left-up camera frame.
R_FLU_CV = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])

RING_COLORS = ((31, 119, 180), (44, 160, 44), (148, 103, 189), (23, 190, 207), (188, 189, 34), (140, 86, 75),
               (227, 119, 194), (127, 127, 127))
SWEEP_COLOR = (220, 20, 20)
POLYGON_COLOR = (0, 90, 200)
TARGET_COLOR = (255, 140, 0)
USV_COLOR = (0, 170, 110)
NAV_COLOR = (230, 190, 0)
POD_COLOR = (40, 40, 40)
FOOTPRINT_COLOR = (200, 0, 200)
_Z_LIFT_M = 0.6  # lines drawn just above the ring footprints (which lie 0.3 m above the water)


def frustum_pose(pitch_deg: float, yaw_deg: float, hfov_deg: float, aspect: float, *,
                 body_yaw_deg: float = 0.0) -> tuple[Wxyz, float]:
    """viser frustum orientation and vertical FOV from our pod angles (the one conversion).

    Args:
        pitch_deg: pod pitch relative to the body, positive down (deg).
        yaw_deg: pod yaw relative to the body, positive left (deg).
        hfov_deg: horizontal FOV, edge to edge (deg).
        aspect: image width / height.
        body_yaw_deg: UAV body yaw, counter-clockwise from east (deg); the UAV is level.

    Returns:
        ``(wxyz, vertical_fov_rad)``: the quaternion of R_L_CV (OpenCV camera +z forward, +x right,
        +y down, to local ENU) and the vertical FOV tan(V/2) = tan(H/2) / aspect (rad).
    """
    R_L_cam = R_L_C(math.radians(pitch_deg), math.radians(yaw_deg), yaw_left_rad=math.radians(body_yaw_deg))
    q = SO3.from_matrix(R_L_cam @ R_FLU_CV).wxyz
    wxyz = (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
    return wxyz, vfov_from_hfov(math.radians(hfov_deg), aspect)


# ------------------------------------------------------------------------------ geometry
def annular_sector(center_xy: Sequence[float], r0_m: float, r1_m: float, a0_rad: float, a1_rad: float, *,
                   z_m: float = 0.0, step_rad: float = math.radians(1.0)) -> tuple[FloatArray, NDArray[np.uint32]]:
    """Triangle mesh (vertices (n, 3), faces (m, 3)) of the sector r0..r1, a0..a1 around ``center_xy``."""
    n = max(1, math.ceil(abs(a1_rad - a0_rad) / step_rad))
    ang = np.linspace(a0_rad, a1_rad, n + 1)
    c, s = np.cos(ang), np.sin(ang)
    inner = np.column_stack([center_xy[0] + r0_m * c, center_xy[1] + r0_m * s, np.full(n + 1, z_m)])
    outer = np.column_stack([center_xy[0] + r1_m * c, center_xy[1] + r1_m * s, np.full(n + 1, z_m)])
    verts = np.empty((2 * (n + 1), 3))
    verts[0::2], verts[1::2] = inner, outer
    k = np.arange(n, dtype=np.uint32) * 2
    faces = np.concatenate([np.column_stack([k, k + 1, k + 2]), np.column_stack([k + 1, k + 3, k + 2])])
    return verts, faces.astype(np.uint32)


def polyline_segments(points: FloatArray, *, closed: bool = False) -> FloatArray:
    """(n, 3) points to viser's (m, 2, 3) segments."""
    pts = np.asarray(points, dtype=float)
    ends = np.roll(pts, -1, axis=0) if closed else pts[1:]
    starts = pts if closed else pts[:-1]
    return np.stack([starts, ends], axis=1)


def arc_points(center_xy: Sequence[float], r_m: float, a0_rad: float, a1_rad: float, *, z_m: float,
               step_rad: float = math.radians(1.0)) -> FloatArray:
    n = max(1, math.ceil(abs(a1_rad - a0_rad) / step_rad))
    ang = np.linspace(a0_rad, a1_rad, n + 1)
    return np.column_stack([center_xy[0] + r_m * np.cos(ang), center_xy[1] + r_m * np.sin(ang), np.full(n + 1, z_m)])


_UNIT_CIRCLE = polyline_segments(arc_points((0.0, 0.0), 1.0, 0.0, 2 * math.pi, z_m=0.0, step_rad=2 * math.pi / 72))
_NO_SEGMENT = np.zeros((1, 2, 3))


def _range_of_depression(h_m: float, dep_rad: float, cap_m: float) -> float:
    if dep_rad <= 1e-9:
        return cap_m
    if dep_rad >= math.pi / 2:
        return 0.0
    return min(h_m / math.tan(dep_rad), cap_m)


def _nice_step(x: float) -> float:
    e = 10 ** math.floor(math.log10(max(x, 1e-9)))
    return next(m * e for m in (1, 2, 5, 10) if m * e >= x)


# ------------------------------------------------------------------------------ the scene
StartCallback = Callable[[int], Awaitable[object]]
AbortCallback = Callable[[], Awaitable[object]]
RecoveryCallback = Callable[[float], Awaitable[object]]


class MissionScene:
    """The mission's 3D scene and its control panel.

    Args:
        port: viser port on ``host`` (0: a free port, see :attr:`port`).
        host: bind address (loopback: the scene is reached through the FastAPI proxy).
        on_start: ``await on_start(seed)`` when the operator presses start.
        on_abort: ``await on_abort()`` for abort.
        on_recovery_test: ``await on_recovery_test(duration_s)`` for the forced visual loss.
        token: if set, the control buttons need this operator token typed in the panel (the same
            bearer token as the REST control endpoints); the scene itself stays viewable.
        max_rate_hz: :meth:`update` applies at most this many states per second (mode and status
            changes always go through); None applies every state.
        track_points: the USV track keeps the last this many points.
    """

    def __init__(self, port: int = 8080, *, host: str = "127.0.0.1", on_start: StartCallback | None = None,
                 on_abort: AbortCallback | None = None, on_recovery_test: RecoveryCallback | None = None,
                 token: str | None = None, max_rate_hz: float | None = 10.0, track_points: int = 500) -> None:
        self.requested_port = port
        self.host = host
        self.on_start, self.on_abort, self.on_recovery_test = on_start, on_abort, on_recovery_test
        self.token = token
        self.min_period_s = 0.0 if not max_rate_hz else 1.0 / max_rate_hz
        self.server: viser.ViserServer | None = None
        self.run_id: str | None = None
        self.status_text = ""
        self._loop: asyncio.AbstractEventLoop | None = None
        self._live: dict[str, Any] = {}
        self._plan_nodes: list[Any] = []
        self._gui: dict[str, Any] = {}
        self._client_tokens: dict[int, Any] = {}
        self._track: deque[tuple[float, float, float]] = deque(maxlen=track_points)
        self._aspect = DEFAULT_ASPECT
        self._extent_m = 100.0
        self._max_range_m = 1000.0
        self._uav_xyz = (0.0, 0.0, 7.5)
        self._last_t = -math.inf
        self._last_key: tuple[Any, ...] = ()
        self._panel_text = ""

    # -------------------------------------------------------------------- lifecycle
    @property
    def port(self) -> int | None:
        """The bound port (None before :meth:`start`)."""
        return None if self.server is None else self.server.get_port()

    @property
    def node_count(self) -> int:
        """Scene nodes on the server (for leak checks)."""
        return 0 if self.server is None else len(self.server.scene._handle_from_node_name)

    def start(self) -> None:
        """Start viser and create the live nodes; call from the app's event loop (the buttons'
        callbacks are run there)."""
        try:
            self._loop = asyncio.get_running_loop()
        except RuntimeError:
            self._loop = None
        server = viser.ViserServer(host=self.host, port=self.requested_port, label="AUSLUN", verbose=False)
        self.server = server
        sc = server.scene
        sc.set_up_direction("+z")
        live = self._live
        live["water"] = sc.add_grid("/water", 200.0, 200.0, plane="xy", cell_size=10.0, section_size=50.0,
                                    plane_color=(170, 205, 235), plane_opacity=0.25, fade_distance=10000.0,
                                    shadow_opacity=0.0)
        live["uav"] = sc.add_icosphere("/live/uav", radius=1.0, color=(30, 30, 30), subdivisions=2)
        live["mast"] = sc.add_line_segments("/live/uav_mast", _NO_SEGMENT, (90, 90, 90), thickness=1.5,
                                            thickness_units="screen")
        live["pod"] = sc.add_camera_frustum("/live/pod", fov=1.0, aspect=self._aspect, scale=10.0,
                                            thickness=2.0, thickness_units="screen", color=POD_COLOR,
                                            visible=False, cast_shadow=False, receive_shadow=False)
        live["footprint"] = sc.add_line_segments("/live/footprint", _NO_SEGMENT, FOOTPRINT_COLOR, thickness=2.0,
                                                 thickness_units="screen", visible=False)
        for key, color in (("target", TARGET_COLOR), ("usv", USV_COLOR)):
            live[key] = sc.add_icosphere(f"/live/{key}", radius=1.0, color=color, subdivisions=2, visible=False)
            live[f"{key}_cov"] = sc.add_line_segments(f"/live/{key}_cov", _UNIT_CIRCLE, color, thickness=2.0,
                                                      thickness_units="screen", visible=False)
        live["track"] = sc.add_line_segments("/live/usv_track", _NO_SEGMENT, USV_COLOR, thickness=1.5,
                                             thickness_units="screen", visible=False)
        live["nav"] = sc.add_arrows("/live/nav", np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]]), NAV_COLOR,
                                    visible=False)
        self._build_gui(server)
        self._resize_markers()

    def stop(self) -> None:
        if self.server is not None:
            self.server.stop()
            self.server = None
        self._live.clear()
        self._plan_nodes.clear()
        self._gui.clear()
        self._client_tokens.clear()

    # -------------------------------------------------------------------- GUI
    def _build_gui(self, server: viser.ViserServer) -> None:
        gui = self._gui
        gui["mission"] = server.gui.add_markdown("**No mission**", order=0)
        gui["mode"] = server.gui.add_markdown("Mode: idle", order=1)
        gui["seed"] = server.gui.add_number("Seed", 1, min=0, max=2**31 - 1, step=1, order=10)
        gui["start"] = server.gui.add_button("Start run", color="green", order=11)
        gui["abort"] = server.gui.add_button("Abort", color="red", order=12)
        gui["loss"] = server.gui.add_number("Loss (s)", 8.0, min=0.5, max=300.0, step=0.5, order=13,
                                            hint="duration of the forced visual loss")
        gui["recovery"] = server.gui.add_button("Trigger recovery test", order=14)
        gui["status"] = server.gui.add_markdown("", order=20)
        for action in ("start", "abort", "recovery"):
            gui[action].on_click(self._click_handler(action))
        if self.token is not None:
            @server.on_client_connect
            def _(client: viser.ClientHandle) -> None:
                # Per client, so a typed token is never broadcast to the other viewers.
                self._client_tokens[client.client_id] = client.gui.add_text(
                    "Operator token", "", order=5, hint="the token file of the server's data directory")

            @server.on_client_disconnect
            def _(client: viser.ClientHandle) -> None:
                self._client_tokens.pop(client.client_id, None)

    def _click_handler(self, action: str) -> Callable[[viser.GuiEvent[viser.GuiButtonHandle]], Awaitable[None]]:
        async def clicked(event: viser.GuiEvent[viser.GuiButtonHandle]) -> None:
            field = self._client_tokens.get(event.client_id) if event.client_id is not None else None
            await self.trigger(action, token=None if field is None else str(field.value).strip())
        return clicked

    async def trigger(self, action: str, *, token: str | None = None) -> str:
        """Run one panel action (``start``, ``abort``, ``recovery``) through its callback in the
        app's loop; the outcome (or the callback's error) is shown in the panel and returned."""
        label = {"start": "Start", "abort": "Abort", "recovery": "Recovery test"}[action]
        gui = self._gui
        cb: Callable[[], Awaitable[object]] | None = None
        if action == "start" and self.on_start is not None:
            on_start, seed = self.on_start, int(gui["seed"].value) if "seed" in gui else 1
            cb = lambda: on_start(seed)  # noqa: E731
        elif action == "abort" and self.on_abort is not None:
            cb = self.on_abort
        elif action == "recovery" and self.on_recovery_test is not None:
            on_rec, loss = self.on_recovery_test, float(gui["loss"].value) if "loss" in gui else 8.0
            cb = lambda: on_rec(loss)  # noqa: E731
        if cb is None:
            msg = f"{label}: not available on this server"
        elif self.token is not None and not hmac.compare_digest((token or "").encode(), self.token.encode()):
            msg = f"{label} refused: wrong or missing operator token"
        else:
            try:
                await self._in_app_loop(cb)
                msg = f"{label}: done"
            except Exception as exc:
                msg = f"{label} failed: {exc or type(exc).__name__}"
        self.status_text = msg
        if "status" in gui:
            gui["status"].content = msg.replace("`", "'")
        return msg

    async def _in_app_loop(self, cb: Callable[[], Awaitable[object]]) -> None:
        loop = self._loop
        if loop is None or loop is asyncio.get_running_loop():
            await cb()
            return

        async def call() -> None:
            await cb()
        fut = asyncio.run_coroutine_threadsafe(call(), loop)
        await asyncio.wait_for(asyncio.wrap_future(fut), timeout=10.0)

    # -------------------------------------------------------------------- mission
    def set_mission(self, mission: Mapping[str, Any], plan: Mapping[str, Any] | None = None) -> None:
        """Draw a mission (mission-file dict) and its plan (``ScanPlan.to_dict()``); replaces the
        previous mission's drawing and clears the track."""
        assert self.server is not None, "start() first"
        sc = self.server.scene
        for h in self._plan_nodes:
            h.remove()
        self._plan_nodes.clear()
        self._track.clear()
        poly = np.asarray(mission["polygon"], dtype=float)
        uav = mission.get("uav") or {}
        ux, uy, uz = float(uav.get("x", 0.0)), float(uav.get("y", 0.0)), float(uav.get("z", 7.5))
        self._uav_xyz = (ux, uy, uz)
        self._aspect = float((mission.get("pod") or {}).get("aspect_ratio", DEFAULT_ASPECT))
        pts = np.vstack([poly, [[ux, uy]]])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        self._extent_m = extent = float(max(hi - lo)) or 100.0
        far_m = float(np.hypot(poly[:, 0] - ux, poly[:, 1] - uy).max())
        self._max_range_m = 1.2 * far_m
        center = 0.5 * (lo + hi)

        cell = _nice_step(extent / 40)
        size = 2 * cell * math.ceil(0.6 * extent / cell)
        # re-added under the same name: viser replaces the node
        self._live["water"] = sc.add_grid(
            "/water", size, size, plane="xy", position=(float(center[0]), float(center[1]), 0.0), cell_size=cell,
            section_size=5 * cell, plane_color=(170, 205, 235), plane_opacity=0.25, fade_distance=10 * extent,
            shadow_opacity=0.0)
        poly3 = np.column_stack([poly, np.full(len(poly), _Z_LIFT_M)])
        self._plan_nodes.append(sc.add_line_segments("/plan/polygon", polyline_segments(poly3, closed=True),
                                                     POLYGON_COLOR, thickness=3.0, thickness_units="screen"))
        arcs: list[FloatArray] = []
        for k, ring in enumerate((plan or {}).get("rings", [])):
            verts, faces, nv = [], [], 0
            sweeps = ring.get("sweeps", [])
            # a chain of segments is one continuous sweep: only its two ends get the half-image margin
            ends: dict[Any, tuple[float, float]] = {}
            for sw in sweeps:
                a = sorted((float(sw["yaw_start_deg"]), float(sw["yaw_end_deg"])))
                lo0, hi0 = ends.get(sw.get("chain"), (math.inf, -math.inf))
                ends[sw.get("chain")] = (min(lo0, a[0]), max(hi0, a[1]))
            for sw in sweeps:
                pitch = math.radians(float(sw.get("pitch_deg", ring.get("pitch_deg", 0.0))))
                hfov = math.radians(float(sw.get("hfov_deg", ring.get("hfov_deg", 10.0))))
                vfov = vfov_from_hfov(hfov, self._aspect)
                a0_deg, a1_deg = float(sw["yaw_start_deg"]), float(sw["yaw_end_deg"])
                a0, a1 = math.radians(a0_deg), math.radians(a1_deg)
                chain_lo, chain_hi = ends[sw.get("chain")]
                lo_a = math.radians(min(a0_deg, a1_deg)) - (hfov / 2 if min(a0_deg, a1_deg) <= chain_lo else 0.0)
                hi_a = math.radians(max(a0_deg, a1_deg)) + (hfov / 2 if max(a0_deg, a1_deg) >= chain_hi else 0.0)
                near = _range_of_depression(uz, pitch + vfov / 2, far_m)
                far = _range_of_depression(uz, pitch - vfov / 2, 1.05 * far_m)
                v, f = annular_sector((ux, uy), near, max(far, near + 1e-3), lo_a, hi_a, z_m=0.3 + 0.02 * k)
                verts.append(v)
                faces.append(f + nv)
                nv += len(v)
                r_mid = _range_of_depression(uz, pitch, float(ring.get("range_m", far_m)))
                arcs.append(polyline_segments(arc_points((ux, uy), r_mid, a0, a1, z_m=_Z_LIFT_M + 0.05)))
            if verts:
                self._plan_nodes.append(sc.add_mesh_simple(
                    f"/plan/ring_{k}", np.vstack(verts).astype(np.float32), np.vstack(faces).astype(np.uint32),
                    color=RING_COLORS[k % len(RING_COLORS)], opacity=0.3, side="double", cast_shadow=False,
                    receive_shadow=False))
        if arcs:
            self._plan_nodes.append(sc.add_line_segments("/plan/sweeps", np.concatenate(arcs), SWEEP_COLOR,
                                                         thickness=2.5, thickness_units="screen"))
        self._move_uav(ux, uy, uz)
        self._resize_markers()
        cam = self.server.initial_camera
        cam.near, cam.far = 0.5, 10 * extent  # depth precision: no z-fighting of the layers
        cam.look_at = (float(center[0]), float(center[1]), 0.0)
        cam.position = (float(center[0]) - 0.4 * extent, float(center[1]) - 0.9 * extent, 0.6 * extent)
        n_rings = len((plan or {}).get("rings", []))
        scan = (plan or {}).get("total_time_s")
        self._gui["mission"].content = (f"**{mission.get('name', 'mission')}** · {n_rings} ring(s)"
                                        + (f" · plan {float(scan):.0f} s" if scan is not None else ""))

    def _resize_markers(self) -> None:
        s = max(1.0, 0.01 * self._extent_m)  # markers visible at the whole-mission view
        live = self._live
        live["uav"].radius = 0.8 * s
        live["target"].radius = live["usv"].radius = 1.2 * s
        live["pod"].scale = 5 * s
        live["nav"].shaft_radius, live["nav"].head_radius, live["nav"].head_length = 0.35 * s, 1.2 * s, 3.0 * s

    def _move_uav(self, x: float, y: float, z: float) -> None:
        self._live["uav"].position = (x, y, z)
        self._live["mast"].points = np.array([[[x, y, 0.0], [x, y, z]]])

    # -------------------------------------------------------------------- live state
    def update(self, state: Mapping[str, Any]) -> None:
        """Move the live nodes to ``state`` (``SimulatedMission.state()`` plus the runtime's keys);
        quick, never adds nodes.  Called from the app's event loop."""
        if self.server is None:
            return
        key = (state.get("run_id"), state.get("mode"), state.get("status"))
        now = time.monotonic()
        if key == self._last_key and now - self._last_t < self.min_period_s:
            return
        self._last_t = now
        if key[0] != self.run_id:
            self.run_id = key[0]
            self._track.clear()
        self._last_key = key
        live = self._live
        uav = state.get("uav") or {}
        ux, uy, uz = (float(uav.get(k, d)) for k, d in zip(("x_m", "y_m", "z_m"), self._uav_xyz, strict=True))
        body_yaw_deg = float(uav.get("yaw_deg", 0.0))
        if uav:
            self._move_uav(ux, uy, uz)
        pod = state.get("pod")
        if pod:
            wxyz, vfov = frustum_pose(pod["pitch_deg"], pod["yaw_deg"], pod["hfov_deg"], self._aspect,
                                      body_yaw_deg=body_yaw_deg)
            fr = live["pod"]
            fr.fov, fr.aspect, fr.wxyz, fr.position, fr.visible = vfov, self._aspect, wxyz, (ux, uy, uz), True
            fp = footprint_xy(math.radians(pod["pitch_deg"]), math.radians(pod["yaw_deg"]),
                              math.radians(pod["hfov_deg"]), aspect_ratio=self._aspect, altitude_m=uz,
                              max_range_m=self._max_range_m, R_L_B_=rot_z(math.radians(body_yaw_deg)))
            if len(fp) >= 3:
                pts = np.column_stack([fp + (ux, uy), np.full(len(fp), _Z_LIFT_M + 0.1)])
                live["footprint"].points = polyline_segments(pts, closed=True)
            live["footprint"].visible = len(fp) >= 3
        else:
            live["pod"].visible = live["footprint"].visible = False
        tgt, usv = state.get("target"), state.get("usv")
        self._estimate("target", tgt)
        self._estimate("usv", usv)
        if usv:
            p = (float(usv["x_m"]), float(usv["y_m"]), _Z_LIFT_M)
            if not self._track or math.dist(p, self._track[-1]) >= max(0.2, self._extent_m / 2000):
                self._track.append(p)
                if len(self._track) >= 2:
                    live["track"].points = polyline_segments(np.asarray(self._track))
        live["track"].visible = len(self._track) >= 2
        if tgt and usv:
            live["nav"].points = np.array([[[usv["x_m"], usv["y_m"], 2 * _Z_LIFT_M],
                                            [tgt["x_m"], tgt["y_m"], 2 * _Z_LIFT_M]]])
        live["nav"].visible = bool(tgt and usv)
        self._update_panel(state)

    def _estimate(self, key: str, est: Mapping[str, Any] | None) -> None:
        marker, cov = self._live[key], self._live[f"{key}_cov"]
        if not est:
            marker.visible = cov.visible = False
            return
        pos = (float(est["x_m"]), float(est["y_m"]), _Z_LIFT_M)
        a, b = (max(float(v), 1e-3) for v in est.get("ellipse_m", (0.0, 0.0)))
        marker.position, marker.visible = pos, True
        cov.position, cov.scale = pos, (a, b, 1.0)
        cov.wxyz = SO3.from_z_radians(math.radians(float(est.get("ellipse_angle_deg", 0.0)))).wxyz
        cov.visible = True

    def _update_panel(self, state: Mapping[str, Any]) -> None:
        mode, status = state.get("mode"), state.get("status", "idle")
        text = f"Mode: **{mode}** · {status}" if mode else f"Mode: {status}"
        if state.get("run_id"):
            text += f" · run `{state['run_id']}`"
        prog, dist = state.get("plan_progress"), state.get("usv_target_distance_m")
        extra = []
        if prog is not None:
            extra.append(f"plan {100 * float(prog):.0f} %")
        if dist is not None:
            extra.append(f"USV→target {float(dist):.0f} m")
        if extra:
            text += "  \n" + " · ".join(extra)
        if text != self._panel_text:
            self._panel_text = text
            self._gui["mode"].content = text


# ------------------------------------------------------------------------------ wiring
def runtime_controls(store: Store, runtime: Runtime) -> dict[str, Any]:
    """The panel's callbacks on the runtime: start the mission of the latest run (else the newest
    stored mission), abort or trigger the recovery test of the active run.  Errors (RunConflict...)
    propagate to the panel."""
    from gcs_server.runtime import RunConflict

    async def on_start(seed: int) -> None:
        runs = store.list_runs()
        m = store.get_mission(runs[-1]["mission_id"]) if runs else None
        if m is None:
            missions = store.list_missions()
            if not missions:
                raise RunConflict("no stored mission: create one in the console first")
            m = store.get_mission(missions[-1]["id"])
        assert m is not None
        runtime.start(m["id"], m["mission"], seed, None)

    def active_run() -> str:
        if runtime.run_id is None or not runtime.active:
            raise RunConflict("no active run")
        return runtime.run_id

    async def on_abort() -> None:
        runtime.abort(active_run())

    async def on_recovery_test(duration_s: float) -> None:
        runtime.recovery_test(active_run(), duration_s)

    return {"on_start": on_start, "on_abort": on_abort, "on_recovery_test": on_recovery_test}


def follow_runtime(scene: MissionScene, runtime: Runtime) -> Callable[[dict[str, Any]], None]:
    """The runtime's ``on_state`` callback: draws a run's mission when it starts, then updates."""
    def on_state(state: dict[str, Any]) -> None:
        try:
            if state.get("run_id") != scene.run_id and runtime.mission_doc is not None:
                scene.set_mission(runtime.mission_doc, runtime.plan_doc)
            scene.update(state)
        except Exception:  # the scene must never break a run
            log.exception("scene update failed")
    return on_state
