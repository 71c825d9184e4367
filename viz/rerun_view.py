"""The browser view of a run, drawn with the Rerun SDK (optional extra `viewer`): the map, the
robot and person footprints, the leash (red taut, green slack), the global path and the current
local plan, the lidar scan in the map frame, the tracked person with its 2-sigma covariance
ellipse, the true footprints when a sim runs, the last depth frame, and time plots of the
tension against F_bar, the person's speed and the solve times.

Why Rerun: its web viewer is served from the wheel itself (`serve_web_viewer`), so the page works
offline on a fresh machine from PyPI alone; Foxglove's SDK serves only a WebSocket, and the
Foxglove app that draws it is not served offline (README, "Watching a run").

The 2-D view shows the map frame with y up: Rerun's 2-D space has y down, so every map-frame
point is drawn at (x, -y). Messages are placed on the timeline `time` at their own `utime`; the
busiest channels are thinned on that same clock (`viz.scene.Thinning`), so a replay and a live
run draw the same frames.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from domain.model import ModelParams
from domain.occupancy_map import OccupancyGrid
from viz import scene

#: utimes above this are wall-clock (µs since 1970, a real run); below, a simulated clock.
WALL_CLOCK_UTIME = 10**15
SCAN_POINT_RADIUS = 0.03  # [m]
LINE_RADIUS = 0.025  # [m]
GOAL_RADIUS = 0.15  # [m]


def _v(xy: Any) -> np.ndarray:
    """Map-frame points (N, 2) or one point -> the 2-D view's y-down coordinates."""
    pts = np.asarray(xy, dtype=np.float32)
    return pts * np.array([1.0, -1.0], dtype=np.float32)


def blueprint(extent: tuple[float, float, float, float] | None = None) -> rrb.Blueprint:
    """The page's layout: the map on the left, the depth frame and three plots on the right."""
    bounds = None
    if extent is not None:
        x0, x1, y0, y1 = extent
        bounds = rrb.VisualBounds2D(x_range=[x0, x1], y_range=[-y1, -y0])
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(name="map", origin="/world", visual_bounds=bounds),
            rrb.Vertical(
                rrb.Spatial2DView(name="depth frame", origin="/depth"),
                rrb.TimeSeriesView(name="leash tension [N] vs F̄", origin="/plots/tension"),
                rrb.TimeSeriesView(name="person speed [m/s]", origin="/plots/person_speed"),
                rrb.TimeSeriesView(name="solve time [ms]", origin="/plots/solve_time"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


class RerunView:
    """Turns the stack's decoded messages into Rerun entities on one recording."""

    def __init__(self, recording: rr.RecordingStream, params: ModelParams | None = None) -> None:
        self.rec = recording
        self.params = params or ModelParams()
        self._thinning = scene.Thinning()
        self._pose: tuple[float, float, float] | None = None
        self._map_cells: bytes | None = None
        self.drawn = 0
        self._static_styles()

    def _static_styles(self) -> None:
        styles = {
            "plots/tension/load_cell": (scene.MAP_UNKNOWN, "load cell"),
            "plots/tension/filtered": (scene.ROBOT, "filtered (perception)"),
            "plots/tension/f_bar": (scene.LEASH_TAUT, "F̄ (taut above)"),
            "plots/person_speed/tracked": (scene.TRACK, "tracked"),
            "plots/person_speed/true": (scene.PERSON, "true (sim)"),
            "plots/solve_time/local": (scene.LOCAL_PLAN, "local MPC"),
            "plots/solve_time/global": (scene.GLOBAL_PATH, "global plan"),
        }
        for path, (colour, name) in styles.items():
            self.rec.log(path, rr.SeriesLines(colors=[colour], names=[name]), static=True)

    # --- entry --------------------------------------------------------------------------
    def handle(self, channel: str, msg: Any) -> bool:
        """Draw one message; False when it was thinned out or is not drawn."""
        draw = getattr(self, f"_draw_{channel}", None)
        utime = int(getattr(msg, "utime", 0))
        if draw is None or not self._thinning.due(channel, utime):
            return False
        if utime >= WALL_CLOCK_UTIME:
            self.rec.set_time("time", timestamp=utime * 1e-6)
        else:
            self.rec.set_time("time", duration=utime * 1e-6)
        draw(msg)
        self.drawn += 1
        return True

    # --- channels -----------------------------------------------------------------------
    def _draw_map(self, msg) -> None:
        cells = bytes(np.asarray(msg.cells, dtype=np.int8))
        if cells == self._map_cells:  # perception republishes an unchanged map every 2 s
            return
        self._map_cells = cells
        grid = OccupancyGrid.from_lcm(msg)
        x0, _, _, y1 = grid.extent
        self.rec.send_blueprint(blueprint(grid.extent), make_active=True, make_default=True)
        self.rec.log(
            "world/map",
            rr.Transform3D(translation=[x0, -y1, 0.0], scale=[grid.resolution, grid.resolution, 1]),
            rr.Image(np.flipud(scene.map_rgb(grid)), draw_order=-10.0),
        )

    def _draw_hybrid_state(self, msg) -> None:
        pair = scene.pair_from_hybrid(msg)
        self._pose = pair.robot
        p = self.params
        robot_xy = pair.robot[:2]
        self.rec.log(
            "world/leash",
            rr.LineStrips2D(
                [_v([robot_xy, pair.person])],
                radii=LINE_RADIUS,
                colors=[scene.leash_colour(pair.mode)],
                draw_order=5.0,
            ),
        )
        self.rec.log(
            "world/person",
            rr.Points2D(
                _v([pair.person]), radii=p.person_radius, colors=[scene.PERSON], draw_order=6.0
            ),
        )
        self.rec.log(
            "world/robot",
            rr.Points2D(_v([robot_xy]), radii=p.robot_radius, colors=[scene.ROBOT], draw_order=7.0),
        )
        tip = scene.heading_tip(pair.robot, p.robot_radius)
        self.rec.log(
            "world/robot_heading",
            rr.LineStrips2D(
                [_v([robot_xy, tip])], radii=LINE_RADIUS, colors=[scene.TRUTH], draw_order=8.0
            ),
        )
        self.rec.log("plots/tension/filtered", rr.Scalars(msg.tension))
        self.rec.log("plots/tension/f_bar", rr.Scalars(p.f_bar))

    def _draw_human_state(self, msg) -> None:
        if not msg.valid:
            self.rec.log("world/tracked_person", rr.Clear(recursive=True))
            return
        a, b, angle = scene.covariance_ellipse(scene.track_position_cov(msg))
        outline = scene.ellipse_outline((msg.x, msg.y), a, b, angle)
        self.rec.log(
            "world/tracked_person/covariance",
            rr.LineStrips2D(
                [_v(outline)], radii=0.5 * LINE_RADIUS, colors=[scene.TRACK], draw_order=9.0
            ),
        )
        self.rec.log(
            "world/tracked_person/mean",
            rr.Points2D(_v([(msg.x, msg.y)]), radii=0.05, colors=[scene.TRACK], draw_order=9.0),
        )
        self.rec.log("plots/person_speed/tracked", rr.Scalars(float(np.hypot(msg.vx, msg.vy))))

    def _draw_lidar_scan(self, msg) -> None:
        if self._pose is None:  # no pose yet: the scan has no place in the map
            return
        pts = scene.scan_in_map(msg, self._pose)
        self.rec.log(
            "world/scan",
            rr.Points2D(_v(pts), radii=SCAN_POINT_RADIUS, colors=[scene.SCAN], draw_order=4.0),
        )

    def _draw_depth_image(self, msg) -> None:
        depth = scene.depth_frame(msg)
        if depth is None:
            return
        meter = 1.0 / msg.depth_scale if msg.depth_scale > 0 else 1000.0
        self.rec.log("depth/frame", rr.DepthImage(depth, meter=meter, colormap="turbo"))

    def _draw_plan(self, path: str, msg, robot_colour: scene.RGB) -> None:
        robot, person = scene.plan_tracks(msg)
        self.rec.log(
            path,
            rr.LineStrips2D(
                [_v(robot), _v(person)],
                radii=[LINE_RADIUS, 0.6 * LINE_RADIUS],
                colors=[robot_colour, scene.PERSON],
                draw_order=3.0,
            ),
        )

    def _draw_global_path(self, msg) -> None:
        self._draw_plan("world/global_path", msg, scene.GLOBAL_PATH)
        self.rec.log("plots/solve_time/global", rr.Scalars(msg.plan_time_ms))

    def _draw_local_plan(self, msg) -> None:
        self._draw_plan("world/local_plan", msg, scene.LOCAL_PLAN)
        self.rec.log("plots/solve_time/local", rr.Scalars(msg.solve_time_ms))

    def _draw_leash_tension(self, msg) -> None:
        self.rec.log("plots/tension/load_cell", rr.Scalars(msg.tension))

    def _draw_sim_ground_truth(self, msg) -> None:
        p = self.params
        circles = [
            scene.ellipse_outline((msg.robot_x, msg.robot_y), p.robot_radius, p.robot_radius, 0),
            scene.ellipse_outline(
                (msg.person_x, msg.person_y), p.person_radius, p.person_radius, 0
            ),
        ]
        self.rec.log(
            "world/truth",
            rr.LineStrips2D(
                [_v(c) for c in circles],
                radii=0.3 * LINE_RADIUS,
                colors=[scene.TRUTH],
                draw_order=11.0,
            ),
        )
        self.rec.log(
            "plots/person_speed/true", rr.Scalars(float(np.hypot(msg.person_vx, msg.person_vy)))
        )

    def _draw_guide_goal(self, msg) -> None:
        ring = scene.ellipse_outline((msg.x, msg.y), msg.tolerance, msg.tolerance, 0)
        self.rec.log(
            "world/goal",
            rr.Points2D(
                _v([(msg.x, msg.y)]),
                radii=GOAL_RADIUS,
                colors=[scene.GOAL],
                labels=["goal"],
                draw_order=2.0,
            ),
        )
        self.rec.log(
            "world/goal/tolerance",
            rr.LineStrips2D(
                [_v(ring)], radii=0.5 * LINE_RADIUS, colors=[scene.GOAL], draw_order=2.0
            ),
        )
