"""The sim process (architecture §2 and §5): stands in for the Mini Cheetah, its sensors and the
guided person. Subscribes to `interface` (gamepad_lcmt, the robot's command) and
`gimbal_command`; publishes `state_estimator` (500 Hz), `lidar_scan`, `depth_image`,
`leash_tension`, `gimbal_state` and, for evaluation only, `sim_ground_truth`.

Every message's utime is the world time the data refers to (the last 2 ms physics tick).
A gamepad with NaN is dropped and counted by runtime.node before it gets here; the world's command
watchdog (sim.robot) then brings the robot to a stop if no valid command follows.
"""

from __future__ import annotations

import math

from domain.model import SLACK, TAUT
from domain.scenario import Scenario
from lcmtypes.depth_image_lcmt import depth_image_lcmt
from lcmtypes.gamepad_lcmt import gamepad_lcmt
from lcmtypes.gimbal_command_lcmt import gimbal_command_lcmt
from lcmtypes.gimbal_state_lcmt import gimbal_state_lcmt
from lcmtypes.leash_tension_lcmt import leash_tension_lcmt
from lcmtypes.lidar_scan_lcmt import lidar_scan_lcmt
from lcmtypes.sim_ground_truth_lcmt import sim_ground_truth_lcmt
from runtime.input_bounds import gimbal_angles_check
from runtime.node import Node, NodeState
from sim.camera import DepthCamera
from sim.robot import command_from_gamepad
from sim.world import World

MAX_CATCH_UP_S = 0.5  # after a longer stall (process runtime) the world jumps ahead [s]


class SimNode(Node):
    main_task = "physics"

    def __init__(self, world: World) -> None:
        super().__init__("sim")
        self.world = world
        rates = world.cfg.rates
        self.subscribe("interface", self.on_interface)
        self.subscribe("gimbal_command", self.on_gimbal_command, check=gimbal_angles_check)
        self.every(rates.physics, self.physics, name="physics")
        self.every(rates.tension, self.publish_tension, name="tension")
        self.every(rates.gimbal_state, self.publish_gimbal, name="gimbal_state")
        self.every(rates.ground_truth, self.publish_ground_truth, name="ground_truth")
        self.every(rates.lidar, self.publish_scan, name="lidar")
        self.every(rates.camera, self.publish_depth, name="camera")
        self.tension_invalid = 0

    @classmethod
    def from_scenario(cls, scenario: Scenario, *, seed: int) -> SimNode:
        return cls(World.from_scenario(scenario, seed=seed))

    def on_start(self) -> None:
        self.world.utime = self.now_utime()  # the world's clock is the runtime's

    # --- inputs ----------------------------------------------------------------------------
    def on_interface(self, msg: gamepad_lcmt) -> None:
        self.world.set_command(command_from_gamepad(msg), self.now_utime())

    def on_gimbal_command(self, msg: gimbal_command_lcmt) -> None:
        if msg.valid:
            self.world.gimbal.command(msg.pan, msg.tilt)

    # --- tasks -------------------------------------------------------------------------------
    def physics(self) -> None:
        w = self.world
        behind = self.now_utime() - w.utime
        if behind > MAX_CATCH_UP_S * 1e6:
            w.utime = self.now_utime() - round(MAX_CATCH_UP_S * 1e6)
            behind = self.now_utime() - w.utime
        w.step(behind * 1e-6)
        self.publish(
            "state_estimator",
            w.odometry.message(w.roll, w.pitch, w.cfg.robot.body_height),
        )

    def publish_tension(self) -> None:
        value, valid = self.world.measured_tension()
        self.tension_invalid += not valid
        msg = leash_tension_lcmt()
        msg.utime = self.world.utime
        msg.tension = value
        msg.valid = valid
        self.publish("leash_tension", msg)

    def publish_gimbal(self) -> None:
        msg = gimbal_state_lcmt()
        msg.utime = self.world.utime
        msg.pan, msg.tilt = self.world.gimbal.pan, self.world.gimbal.tilt
        msg.valid = True
        self.publish("gimbal_state", msg)

    def publish_scan(self) -> None:
        w = self.world
        ranges = w.lidar_ranges()
        c = w.cfg.lidar
        msg = lidar_scan_lcmt()
        msg.utime = w.utime
        msg.angle_min = -math.pi
        msg.angle_increment = w.lidar.increment
        msg.range_min, msg.range_max = c.range_min, c.range_max
        msg.num_ranges = len(ranges)
        msg.ranges = ranges.tolist()
        msg.valid = True
        self.publish("lidar_scan", msg)

    def publish_depth(self) -> None:
        w = self.world
        depth, _ = w.depth_image()
        cam = w.camera
        c = w.cfg.camera
        msg = depth_image_lcmt()
        msg.utime = w.utime
        msg.width, msg.height = c.width, c.height
        msg.fx, msg.fy, msg.cx, msg.cy = cam.fx, cam.fy, cam.cx, cam.cy
        msg.depth_scale = 0.001
        msg.pan, msg.tilt = w.gimbal.pan, w.gimbal.tilt
        msg.mount_x, msg.mount_y, msg.mount_z = c.mount_x, c.mount_y, c.mount_z
        msg.png = DepthCamera.encode_png(depth)
        msg.num_bytes = len(msg.png)
        msg.valid = True
        self.publish("depth_image", msg)

    def publish_ground_truth(self) -> None:
        w = self.world
        msg = sim_ground_truth_lcmt()
        msg.utime = w.utime
        msg.robot_x, msg.robot_y, msg.robot_theta = w.robot_pose
        msg.robot_vx, msg.robot_vy, msg.robot_omega = w.robot_velocity
        msg.person_x, msg.person_y = w.person_xy
        msg.person_vx, msg.person_vy = w.person.velocity
        msg.leash_length = w.leash_distance
        msg.tension = w.tension
        msg.mode = TAUT if w.taut else SLACK
        msg.robot_collisions = len(w.robot.collisions)
        msg.person_collisions = len(w.person_body.collisions)
        last = w.collisions[-1] if w.collisions else None
        msg.last_collision_who = -1 if last is None else last.who
        msg.last_collision_utime = 0 if last is None else last.utime
        msg.last_collision_x = 0.0 if last is None else last.x
        msg.last_collision_y = 0.0 if last is None else last.y
        msg.valid = True
        self.publish("sim_ground_truth", msg)

    # --- health ------------------------------------------------------------------------------
    def state(self) -> int:
        return NodeState.DEGRADED if self.world.command_lost else NodeState.RUNNING

    def status_detail(self) -> dict:
        w = self.world
        lost = "interface silent: the robot's watchdog stops it" if w.command_lost else ""
        return {
            "reason": lost,
            "sim_time_s": w.utime * 1e-6,
            "commands": w.commands_received,
            "command_timeouts": w.command_timeouts,
            "commands_clipped": w.tracker.clipped,
            "robot_collisions": len(w.robot.collisions),
            "person_collisions": len(w.person_body.collisions),
            "tension_invalid": self.tension_invalid,
            "taut": w.taut,
        }
