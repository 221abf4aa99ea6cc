"""The 3D scene of the GCS (viser), built only from the mission, its plan and the live state.

A :class:`MissionScene` owns a ``viser.ViserServer`` on loopback (proxied under ``/viser/``
by :mod:`gcs_server.viser_proxy`).  :meth:`MissionScene.set_mission` draws the static part of a
run: the water grid, the search polygon, the planned rings (annular footprint sectors, one
colour per ring) and their sweeps (red arcs at each segment's centre range).
:meth:`MissionScene.update` moves the live part: UAV, pod frustum and its footprint on the
water, target and USV estimates with their 1-sigma ellipses, the USV track, the intercept point
with its 1-sigma circle and the navigation vector (USV to the intercept point, else to the
target).  An estimate carried forward out of view (``predicted``) is drawn faded: a paler,
half-transparent marker and, instead of the measured 1-sigma ellipse, a lighter 1-sigma ellipse
with a paler 2-sigma ring (viser's lines have no dash).  The UAV, the estimates and the intercept
point carry screen-size labels, and every line (ellipses included) is drawn a fixed number of
pixels wide, so they stay visible at any zoom; the panel has a legend of the colours.  Every
live node is created once in :meth:`MissionScene.start` and then only moved, re-shaped,
re-coloured or hidden through its handle, so a long run never adds scene nodes.  The geometry is
in :mod:`gcs_server.scene.geometry`, the read-only panel in :mod:`gcs_server.scene.panel`.

Threads: :meth:`update` and :meth:`set_mission` run in the app's event loop.  The scene has no
actions: the console is the one control surface.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np
import viser
from viser.transforms import SO3

from auslun_core import params
from auslun_core.types import FloatArray
from gcs_server.scene.geometry import (
    NO_SEGMENT,
    SIGMA_RINGS,
    UNIT_CIRCLE,
    faded,
    frustum_pose,
    nice_step,
    pod_footprint,
    polyline_segments,
    ring_colors,
    ring_drawing,
)
from gcs_server.scene.panel import ControlPanel

DEFAULT_ASPECT = params.ASPECT_RATIO
RING_COLORS = ((31, 119, 180), (44, 160, 44), (148, 103, 189), (23, 190, 207), (188, 189, 34), (140, 86, 75),
               (227, 119, 194), (127, 127, 127))
SWEEP_COLOR = (220, 20, 20)
POLYGON_COLOR = (0, 90, 200)
TARGET_COLOR = (255, 140, 0)
USV_COLOR = (0, 170, 110)
NAV_COLOR = (230, 190, 0)
POD_COLOR = (40, 40, 40)
FOOTPRINT_COLOR = (200, 0, 200)
WATER_COLOR = (170, 205, 235)
ESTIMATE_COLORS = {"target": TARGET_COLOR, "usv": USV_COLOR}
PREDICTED_FADE = 0.45  # a predicted estimate's marker and 1-sigma ellipse: this much towards white
PREDICTED_FADE_2SIGMA = 0.7  # ... and its 2-sigma ring
PREDICTED_OPACITY = 0.5  # a predicted estimate's marker
_Z_LIFT_M = 0.6  # lines drawn just above the ring footprints (which lie 0.3 m above the water)
ELLIPSE_PX = 3.0  # the estimates' sigma ellipses: this many screen pixels wide at any zoom
#: the screen-size labels of the live nodes (child nodes: they move and hide with them)
LABELS = {"uav": "UAV", "target": "target", "usv": "USV", "intercept": "intercept"}


def _swatch(color: tuple[int, int, int], line: bool = False) -> str:
    h = "3px" if line else "10px"
    return (f'<span style="display:inline-block;width:14px;height:{h};margin-right:6px;vertical-align:middle;'
            f'background:rgb{color}"></span>')


def legend_html() -> str:
    """The panel's legend: each colour of the scene and what it stands for."""
    rows = [(_swatch(POLYGON_COLOR, True), "search polygon"),
            ("".join(_swatch(c) for c in RING_COLORS[:3]), "planned rings (one colour per ring)"),
            (_swatch(SWEEP_COLOR, True), "sweeps (each segment's centre range)"),
            (_swatch((30, 30, 30)), "UAV, with its pod frustum"),
            (_swatch(FOOTPRINT_COLOR, True), "the pod's footprint on the water"),
            (_swatch(TARGET_COLOR), "target estimate, its 1σ ellipse"),
            (_swatch(USV_COLOR), "USV estimate, its 1σ ellipse and track"),
            (_swatch(faded(TARGET_COLOR, PREDICTED_FADE)), "predicted out of view: paler, 1σ and 2σ rings"),
            (_swatch(NAV_COLOR), "intercept point (1σ circle), USV command arrow")]
    items = "".join(f'<div style="margin:2px 0">{sw}{text}</div>' for sw, text in rows)
    return f'<div style="font-size:12px;line-height:1.35"><b>Legend</b>{items}</div>'


class MissionScene:
    """The mission's 3D scene and its read-only panel.

    Args:
        port: viser port on ``host`` (0: a free port, see :attr:`port`).
        host: bind address (loopback: the scene is reached through the FastAPI proxy).
        max_rate_hz: :meth:`update` applies at most this many states per second (mode and status
            changes always go through); None applies every state.
        track_points: the USV track keeps the last this many points.
    """

    def __init__(self, port: int = 8080, *, host: str = "127.0.0.1", max_rate_hz: float | None = 10.0,
                 track_points: int = 500) -> None:
        self.requested_port = port
        self.host = host
        self.panel = ControlPanel()
        self.min_period_s = 0.0 if not max_rate_hz else 1.0 / max_rate_hz
        self.server: viser.ViserServer | None = None
        self.run_id: str | None = None
        self._live: dict[str, Any] = {}
        self._plan_nodes: list[Any] = []
        self._track: deque[tuple[float, float, float]] = deque(maxlen=track_points)
        self._aspect = DEFAULT_ASPECT
        self._extent_m = 100.0
        self._max_range_m = 1000.0
        self._uav_xyz = params.UAV_POSITION_M
        self._last_t = -math.inf
        self._last_key: tuple[Any, ...] = ()
        self.idle_watch: asyncio.Task[None] | None = None  # set by runtime_wiring.follow_runtime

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
        """Start viser and create the live nodes."""
        server = viser.ViserServer(host=self.host, port=self.requested_port, label="AUSLUN", verbose=False)
        self.server = server
        server.scene.set_up_direction("+z")
        # No environment map (viser's default HDRI) and no shadows: the scene is a diagram of
        # lines, rings and markers, which they hardly change, but in software WebGL (no GPU, as
        # on the 2-core test machines) the HDRI's prefiltering and the shadow passes' shaders
        # made the scene's first frames one GPU task of 5-20 s, during which the browser
        # composited nothing: the console froze.  Without them the longest is ~0.1-0.2 s.
        server.scene.configure_environment_map(None)
        server.scene.configure_default_lights(enabled=True, cast_shadow=False)
        self._add_live_nodes(server.scene)
        self.panel.build(server, legend_html())
        self._resize_markers()

    def _add_live_nodes(self, sc: viser.SceneApi) -> None:
        live = self._live
        live["water"] = sc.add_grid("/water", 200.0, 200.0, plane="xy", cell_size=10.0, section_size=50.0,
                                    plane_color=WATER_COLOR, plane_opacity=0.25, fade_distance=10000.0,
                                    shadow_opacity=0.0)
        live["uav"] = sc.add_icosphere("/live/uav", radius=1.0, color=(30, 30, 30), subdivisions=2)
        live["mast"] = sc.add_line_segments("/live/uav_mast", NO_SEGMENT, (90, 90, 90), thickness=1.5,
                                            thickness_units="screen")
        live["pod"] = sc.add_camera_frustum("/live/pod", fov=1.0, aspect=self._aspect, scale=10.0,
                                            thickness=2.0, thickness_units="screen", color=POD_COLOR,
                                            visible=False, cast_shadow=False, receive_shadow=False)
        live["footprint"] = sc.add_line_segments("/live/footprint", NO_SEGMENT, FOOTPRINT_COLOR, thickness=2.0,
                                                 thickness_units="screen", visible=False)
        n = len(UNIT_CIRCLE)
        for key, color in ESTIMATE_COLORS.items():
            live[key] = sc.add_icosphere(f"/live/{key}", radius=1.0, color=color, subdivisions=2, visible=False)
            live[f"{key}_cov"] = sc.add_line_segments(f"/live/{key}_cov", UNIT_CIRCLE, color, thickness=ELLIPSE_PX,
                                                      thickness_units="screen", visible=False)
            # out of view: a lighter 1-sigma ellipse and a paler 2-sigma ring, shown instead of the above
            live[f"{key}_cov_predicted"] = sc.add_line_segments(
                f"/live/{key}_cov_predicted", SIGMA_RINGS,
                ring_colors((n, faded(color, PREDICTED_FADE)), (n, faded(color, PREDICTED_FADE_2SIGMA))),
                thickness=ELLIPSE_PX, thickness_units="screen", visible=False)
        live["intercept"] = sc.add_icosphere("/live/intercept", radius=1.0, color=NAV_COLOR, subdivisions=2,
                                             visible=False)
        live["intercept_sigma"] = sc.add_line_segments("/live/intercept_sigma", UNIT_CIRCLE, NAV_COLOR,
                                                       thickness=2.0, thickness_units="screen", visible=False)
        live["track"] = sc.add_line_segments("/live/usv_track", NO_SEGMENT, USV_COLOR, thickness=1.5,
                                             thickness_units="screen", visible=False)
        live["nav"] = sc.add_arrows("/live/nav", np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]]), NAV_COLOR,
                                    visible=False)
        for key, text in LABELS.items():
            live[f"{key}_label"] = sc.add_label(f"/live/{key}/label", text, font_screen_scale=0.9,
                                                anchor="bottom-left", depth_test=False)

    def stop(self) -> None:
        if self.idle_watch is not None:
            self.idle_watch.cancel()
            self.idle_watch = None
        if self.server is not None:
            self.server.stop()
            self.server = None
        self._live.clear()
        self._plan_nodes.clear()
        self.panel.clear()

    # -------------------------------------------------------------------- mission
    def set_mission(self, mission: Mapping[str, Any], plan: Mapping[str, Any] | None = None) -> None:
        """Draw a mission (mission-file dict) and its plan (``ScanPlan.to_dict()``); replaces the
        previous mission's drawing and clears the track."""
        assert self.server is not None, "start() first"
        for h in self._plan_nodes:
            h.remove()
        self._plan_nodes.clear()
        self._track.clear()
        poly = np.asarray(mission["polygon"], dtype=float)
        uav = mission.get("uav") or {}
        ux, uy, uz = float(uav.get("x", 0.0)), float(uav.get("y", 0.0)), float(uav.get("z", params.UAV_POSITION_M[2]))
        self._uav_xyz = (ux, uy, uz)
        self._aspect = float((mission.get("pod") or {}).get("aspect_ratio", DEFAULT_ASPECT))
        pts = np.vstack([poly, [[ux, uy]]])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        self._extent_m = extent = float(max(hi - lo)) or 100.0
        far_m = float(np.hypot(poly[:, 0] - ux, poly[:, 1] - uy).max())
        self._max_range_m = 1.2 * far_m
        center = (float(0.5 * (lo[0] + hi[0])), float(0.5 * (lo[1] + hi[1])))
        self._draw_water(center, extent)
        self._draw_plan(poly, (plan or {}).get("rings", []), far_m)
        self._move_uav(ux, uy, uz)
        self._resize_markers()
        cam = self.server.initial_camera
        cam.near, cam.far = 0.5, 10 * extent  # depth precision: no z-fighting of the layers
        cam.look_at = (center[0], center[1], 0.0)
        cam.position = (center[0] - 0.4 * extent, center[1] - 0.9 * extent, 0.6 * extent)
        self.panel.show_mission(mission, plan)

    def _draw_water(self, center: tuple[float, float], extent: float) -> None:
        assert self.server is not None
        cell = nice_step(extent / 40)
        size = 2 * cell * math.ceil(0.6 * extent / cell)
        # re-added under the same name: viser replaces the node
        self._live["water"] = self.server.scene.add_grid(
            "/water", size, size, plane="xy", position=(center[0], center[1], 0.0), cell_size=cell,
            section_size=5 * cell, plane_color=WATER_COLOR, plane_opacity=0.25, fade_distance=10 * extent,
            shadow_opacity=0.0)

    def _draw_plan(self, poly: FloatArray, rings: list[Mapping[str, Any]], far_m: float) -> None:
        assert self.server is not None
        sc = self.server.scene
        poly3 = np.column_stack([poly, np.full(len(poly), _Z_LIFT_M)])
        self._plan_nodes.append(sc.add_line_segments("/plan/polygon", polyline_segments(poly3, closed=True),
                                                     POLYGON_COLOR, thickness=3.0, thickness_units="screen"))
        arcs: list[FloatArray] = []
        for k, ring in enumerate(rings):
            mesh, ring_arcs = ring_drawing(ring, self._uav_xyz, aspect=self._aspect, far_m=far_m,
                                           z_m=0.3 + 0.02 * k, arc_z_m=_Z_LIFT_M + 0.05)
            arcs.extend(ring_arcs)
            if mesh is not None:
                self._plan_nodes.append(sc.add_mesh_simple(
                    f"/plan/ring_{k}", mesh[0].astype(np.float32), mesh[1], color=RING_COLORS[k % len(RING_COLORS)],
                    opacity=0.3, side="double", cast_shadow=False, receive_shadow=False))
        if arcs:
            self._plan_nodes.append(sc.add_line_segments("/plan/sweeps", np.concatenate(arcs), SWEEP_COLOR,
                                                         thickness=2.5, thickness_units="screen"))

    def _resize_markers(self) -> None:
        s = max(1.0, 0.01 * self._extent_m)  # markers visible at the whole-mission view
        live = self._live
        live["uav"].radius = 0.8 * s
        live["target"].radius = live["usv"].radius = 1.2 * s
        live["intercept"].radius = 0.8 * s
        live["pod"].scale = 5 * s
        live["nav"].shaft_radius, live["nav"].head_radius, live["nav"].head_length = 0.35 * s, 1.2 * s, 3.0 * s

    def _move_uav(self, x: float, y: float, z: float) -> None:
        self._live["uav"].position = (x, y, z)
        self._live["mast"].points = np.array([[[x, y, 0.0], [x, y, z]]])

    # -------------------------------------------------------------------- live state
    def update(self, state: Mapping[str, Any]) -> None:
        """Move the live nodes to ``state`` (the StateMessage dict the runtime publishes);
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
        uav = state.get("uav") or {}
        uav_xyz = tuple(float(uav.get(k, d)) for k, d in zip(("x_m", "y_m", "z_m"), self._uav_xyz, strict=True))
        if uav:
            self._move_uav(*uav_xyz)
        self._pod(state.get("pod"), uav_xyz, float(uav.get("yaw_deg", 0.0)))
        tgt, usv = state.get("target"), state.get("usv")
        self._estimate("target", tgt)
        self._estimate("usv", usv)
        self._usv_track(usv)
        intercept = self._intercept(state.get("navigation"))
        # the USV is sent to the intercept point when there is one, else to the target estimate
        aim = intercept
        if aim is None and tgt:
            aim = (float(tgt["x_m"]), float(tgt["y_m"]))
        live = self._live
        if usv and aim is not None:
            live["nav"].points = np.array([[[usv["x_m"], usv["y_m"], 2 * _Z_LIFT_M],
                                            [aim[0], aim[1], 2 * _Z_LIFT_M]]])
        live["nav"].visible = bool(usv and aim is not None)
        self.panel.show_state(state)

    def _pod(self, pod: Mapping[str, Any] | None, uav_xyz: tuple[float, ...], body_yaw_deg: float) -> None:
        live = self._live
        if not pod:
            live["pod"].visible = live["footprint"].visible = False
            return
        wxyz, vfov = frustum_pose(pod["pitch_deg"], pod["yaw_deg"], pod["hfov_deg"], self._aspect,
                                  body_yaw_deg=body_yaw_deg)
        fr = live["pod"]
        fr.fov, fr.aspect, fr.wxyz, fr.position, fr.visible = vfov, self._aspect, wxyz, uav_xyz, True
        pts = pod_footprint(pod, uav_xyz, body_yaw_deg=body_yaw_deg, aspect=self._aspect,
                            max_range_m=self._max_range_m, z_m=_Z_LIFT_M + 0.1)
        if len(pts) >= 3:
            live["footprint"].points = polyline_segments(pts, closed=True)
        live["footprint"].visible = len(pts) >= 3

    def _usv_track(self, usv: Mapping[str, Any] | None) -> None:
        if usv:
            p = (float(usv["x_m"]), float(usv["y_m"]), _Z_LIFT_M)
            if not self._track or math.dist(p, self._track[-1]) >= max(0.2, self._extent_m / 2000):
                self._track.append(p)
                if len(self._track) >= 2:
                    self._live["track"].points = polyline_segments(np.asarray(self._track))
        self._live["track"].visible = len(self._track) >= 2

    def _intercept(self, nav: Mapping[str, Any] | None) -> tuple[float, float] | None:
        """Show the intercept point and its 1-sigma circle (hidden without one); returns the point."""
        marker, circle = self._live["intercept"], self._live["intercept_sigma"]
        xy = (nav or {}).get("intercept_xy_m")
        point = (float(xy[0]), float(xy[1])) if xy is not None and len(xy) == 2 else None
        if point is None or not all(map(math.isfinite, point)):
            marker.visible = circle.visible = False
            return None
        pos = (point[0], point[1], _Z_LIFT_M)
        marker.position, marker.visible = pos, True
        sigma = (nav or {}).get("intercept_sigma_m")
        r = float(sigma) if sigma is not None else math.nan
        if math.isfinite(r) and r > 0:
            circle.position, circle.scale = pos, (r, r, 1.0)
        circle.visible = math.isfinite(r) and r > 0
        return point

    def _estimate(self, key: str, est: Mapping[str, Any] | None) -> None:
        live = self._live
        marker, measured, predicted = live[key], live[f"{key}_cov"], live[f"{key}_cov_predicted"]
        if not est:
            marker.visible = measured.visible = predicted.visible = False
            return
        out_of_view = bool(est.get("predicted"))
        pos = (float(est["x_m"]), float(est["y_m"]), _Z_LIFT_M)
        a, b = (max(float(v), 1e-3) for v in est.get("ellipse_m", (0.0, 0.0)))
        color = ESTIMATE_COLORS[key]
        marker.position, marker.visible = pos, True
        marker.color = faded(color, PREDICTED_FADE) if out_of_view else color
        marker.opacity = PREDICTED_OPACITY if out_of_view else None
        shown, hidden = (predicted, measured) if out_of_view else (measured, predicted)
        shown.position, shown.scale = pos, (a, b, 1.0)
        shown.wxyz = SO3.from_z_radians(math.radians(float(est.get("ellipse_angle_deg", 0.0)))).wxyz
        shown.visible, hidden.visible = True, False
