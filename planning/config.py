"""Configuration of the planning process (architecture §4): the local MPC (both formulations),
the obstacle selection for its constraints, the safe stop plan, the no-progress detector and
the node's own timing.

Read with `scenario.section("planning", PlanningConfig)`; every field has units and a default.
The global planner's own section (`planning.global_planner` in a scenario) is its
`GlobalPlannerConfig`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from planning.global_planner import GlobalPlannerConfig
from planning.person_walk import WalkOffsetConfig


@dataclass(frozen=True)
class MpcWeights:
    """The cost of architecture §4:
    ||q_N - q_target||^2_Q + S_t t + sum(||u_k||^2_R + S_F F_k + S_l (l0 - l_k) + S_dF dF^2).

    The paper writes S_dF (F_{k+1} - F_k) without a square; summed over the horizon that
    telescopes to F_N - F_0, which penalises nothing, so the change is squared here."""

    q_terminal: tuple[float, float, float, float, float] = (20.0, 20.0, 2.0, 1.0, 2.0)  # Q
    r_input: tuple[float, float, float] = (0.2, 0.4, 0.1)  # R on (vx, vy, omega)
    s_time: float = 0.5  # S_t, per second of horizon [1/s]
    s_force: float = 0.005  # S_F [1/N]
    s_slack: float = 0.2  # S_l, per metre of slack leash per knot [1/m]
    # S_l of the fast formulation, whose mode schedules are fixed per solve: there the
    # schedule, not the cost, sets the modes, and S_l only shaped the slack knots' path. It
    # charges every knot nearer the person than l0, so the cheapest plan round a standing
    # person put the walk off to the horizon's end, plan after plan (12-18c: held-out
    # aces_route_01 with the hesitant person stood 200 s 0.67 m from the goal, long_corridor
    # with the offset person timed out after 22 recoveries; with 0: 119.7 s and 129.1 s).
    # Stage tracking of slack knots (weight 2) instead made paper_doorway 112.6 s [1/m]
    s_slack_scheduled: float = 0.0
    s_dforce: float = 1e-4  # S_dF [1/N^2]
    # Robot position vs the global plan's, at every knot k = 1..N-1 (the time-parameterised
    # reference; q_terminal weighs knot N) [1/m^2]. Off: with 2.0 the robot cut the corner
    # before paper_doorway's side door, its slack phase began 0.36 m early and the person
    # could not be pulled through (stalled to the timeout with and without the input-rate
    # bounds; 38.5 s to the goal with 0; bench.local_planning measures both).
    track: float = 0.0


@dataclass(frozen=True)
class ObstacleConfig:
    """Nearby occupied cells as circles for the constraints ||x - x_obs|| >= d + r + r_obs."""

    count: int = 6  # circles per footprint (robot, person) and solve [-]
    search_radius: float = 2.0  # consider cells within this of the predicted path [m]
    spacing: float = 0.3  # chosen circles are at least this far apart [m]
    margin: float = 0.05  # d, clearance beyond both radii [m]
    # Each knot also keeps clear of the blocked cell nearest to its own guessed position
    # (robot and person): the shared circles are spread apart, and a small object's cell
    # between two of them was no constraint at all (held-out Intel routes: the robot's disc
    # touched a 0.5 m object the plans passed with no margin left) [-]
    knot_nearest: bool = True
    # The person's clearance grows over the horizon by up to this much at its end (linear in
    # the knot's time): a person's position is known now and less sure later (the sim's
    # profiles are 0.15-0.18 m off the prediction 1 s ahead). Only d counts for rejecting a
    # plan [m]
    person_growth: float = 0.16
    # Penalty on the person's slack within its growth (per metre, per knot): below `penalty`,
    # so that a passage narrower than the grown person costs progress, not a standstill [1/m]
    growth_penalty: float = 50.0
    # Exact penalty on the soft constraints' slack (per metre, per knot): far above the
    # constraints' multipliers, so no slack is used while a clear plan exists; a plan using
    # more slack than `margin` touches an obstacle and is rejected [1/m]
    penalty: float = 500.0


@dataclass(frozen=True)
class LocalMpcConfig:
    """Horizon, solver budget and weights shared by both formulations. Budgets are iteration
    counts; the `*deadline_s` wall-clock limits apply in real-time (multi-process) mode only."""

    knots: int = 15  # N intervals (dt = horizon / N) [-]
    horizon_s: float = 2.5  # nominal horizon; the fixed one when free_final_time is off [s]
    min_horizon_s: float = 1.0  # free final time bounds [s]
    max_horizon_s: float = 4.0  # [s]
    free_final_time: bool = False  # fast formulation only; the paper's is always free
    # A global plan without time stamps is followed at this speed along its arc length [m/s]
    reference_speed: float = 0.6
    # "exact": IPOPT's Hessian of the Lagrangian. "gauss-newton": warm starts use the cost's
    # (constant) Hessian instead, ~1.6x less time per interpreted iteration at about the same
    # counts, but its looser optima changed paper_doorway's side-door manoeuvre: the person
    # touched the jamb on seeds 1 and 2 (exact: success, 52.3 s). Cold starts use the exact
    # one either way (the approximation needed 2-3x more iterations there)
    hessian: str = "exact"
    # Use the NLP compiled at build time (`make mpc`, build/mpc/) when there is one for this
    # NLP; without it, or False, CasADi interprets the same NLP (several times slower)
    compiled: bool = True
    max_iterations: int = 30  # solver iterations per warm-started schedule (fast) [-]
    # A warm solve may stop early, at the first of this many acceptable iterates in a row
    # (IPOPT's acceptable tolerances; cold ones need two). 10 is in effect never: warm solves
    # converge to `tol`. Stopping at the first (the setting of 12-18 morning, 1.3 iterations per
    # warm solve instead of 3.4) left the robot creeping and jittering at a slack leg's end:
    # where the pull starts is the only target, any arrival time within the horizon costs
    # alike, and one-iteration plans swung their first input (+0.12 to -0.15 m/s), where
    # converged ones all moved on (+0.03 to +0.27). With each knot's own obstacle circle
    # (`ObstacleConfig.knot_nearest`) it stalled paper_doorway seeds 0 and 14 for ~45 s; 2
    # still stalled seed 0 (70.4 s); converged: 47.5 s, and the whole suite 1.6 % faster
    # than the code of 12-18 morning. The price is solve time: 5.9 iterations per warm solve,
    # p95 10.2 ms in bench.local_planning (4.1 stopping at the first), 15-18 ms in
    # `make run-robot` (README) [-]
    warm_acceptable_iterations: int = 10
    # A warm solve's barrier starts at `warm_mu_init` and it has converged once the
    # complementarity is within `warm_complementarity_tol` (IPOPT's `tol` and constraint
    # tolerance stay 1e-4). From 1e-3 to IPOPT's 1e-4 (12-18b) the solver spent most of its
    # 5.9 iterations lowering the barrier, not moving the plan: on 10 replayed states of
    # paper_doorway's side door the first inputs agreed with those to 1e-4 within 0.01 m/s, and
    # bench.local_planning took 1.5 iterations per warm solve [-]
    warm_mu_init: float = 1e-4
    warm_complementarity_tol: float = 1e-3
    # A schedule that failed at the previous solve is tried again with this many. Fewer (5)
    # cut a 30-iteration tail seen for 2 s at the side door, but on paper_doorway seed 0 the
    # pair then passed the side door without its slack phase (success, 53.0 s): off until
    # that is understood [-]
    retry_max_iterations: int = 30
    # A cold start (first solve, or after a failure) needs more: with the input-rate bounds,
    # 37 iterations from a slack pair short of its goal and 64 to back a taut robot up
    # toward its person were measured (a 30-iteration cap once failed forever). A late cold
    # solve is not published but warm-starts the next one, so it gets its own time budget.
    cold_max_iterations: int = 100  # [-]
    cold_deadline_s: float = 0.15  # [s]
    defer_slack_after: float = 0.5  # a planned slack switch later than this share waits [-]
    # A leg of one mode is followed to its end until the robot is this near that waypoint:
    # only then does the reference go on to the next leg. A pull's end (taut -> slack) is
    # where the person stops; a repositioning's end (slack -> taut) sets the next pull's
    # direction, where nearer cost seconds of creeping (the fixed horizon's target) on the
    # slack legs: long_corridor seed 1 stood 10 s without progress and was recovered [m]
    pull_end_tolerance: float = 0.15
    pull_start_tolerance: float = 0.3
    max_schedules: int = 1  # successful schedules compared per solve (fast formulation) [-]
    deadline_s: float = 0.08  # real time only: a slower solve is late, safe plan [s]
    # The paper-faithful formulation (bonmin branch and bound over the modes): its budgets
    paper_max_iterations: int = 3000  # IPOPT iterations per node (300 left roots unsolved) [-]
    paper_node_limit: int = 200  # branch-and-bound nodes [-]
    paper_deadline_s: float = 5.0  # real time only [s]
    weights: MpcWeights = field(default_factory=MpcWeights)
    obstacles: ObstacleConfig = field(default_factory=ObstacleConfig)

    def __post_init__(self) -> None:
        if self.knots < 2:
            raise ValueError("knots must be at least 2")
        if self.warm_acceptable_iterations < 1:
            raise ValueError("warm_acceptable_iterations must be at least 1")
        if self.warm_mu_init <= 0.0 or self.warm_complementarity_tol <= 0.0:
            raise ValueError("warm_mu_init and warm_complementarity_tol must be positive")
        if self.hessian not in ("gauss-newton", "exact"):
            raise ValueError(f"hessian must be 'gauss-newton' or 'exact', got {self.hessian!r}")
        if not 0 < self.min_horizon_s <= self.horizon_s <= self.max_horizon_s:
            raise ValueError("need 0 < min_horizon_s <= horizon_s <= max_horizon_s")


@dataclass(frozen=True)
class SafePlanConfig:
    """Decelerate-to-stop plan, published whenever no trustworthy MPC plan exists."""

    decel: float = 0.8  # |dv/dt| while stopping, within the robot's ability [m/s^2]
    yaw_decel: float = 2.0  # |d omega/dt| [rad/s^2]
    dt: float = 0.1  # knot spacing [s]
    duration_s: float = 2.0  # plan length; long enough to stop from max speed [s]


@dataclass(frozen=True)
class ProgressConfig:
    """The no-progress detector and the recoveries it triggers (planning/progress.py)."""

    window_s: float = 10.0  # progress is judged over this long [s]
    min_advance_m: float = 0.1  # less than this along the plan in window_s is a stall [m]
    # The robot on the plan's final pose (within end_radius) with the goal not reached: the
    # plan has nothing left to give, so a stall is judged over end_window_s [m, s]
    end_radius: float = 0.25
    end_window_s: float = 3.0
    # The local MPC without a publishable plan (safe stops) for this long in a row: the pair
    # cannot follow the plan from where it stands, recover at once [s]
    blocked_s: float = 3.0
    back_m: float = 1.0  # the person is projected onto the plan from this far behind ...
    ahead_m: float = 2.0  # ... to this far ahead of the progress so far [m]
    avoid_radius: float = 0.5  # radius of a blocked place the next route must avoid [m]
    avoid_ahead_m: float = 1.0  # the blocked place: this far ahead of the person on the plan [m]
    max_avoid: int = 3  # blocked places remembered per goal (the oldest is forgotten) [-]

    def __post_init__(self) -> None:
        if self.window_s <= 0.0 or self.min_advance_m <= 0.0:
            raise ValueError("window_s and min_advance_m must be positive")
        if not 0.0 < self.end_window_s <= self.window_s or self.blocked_s <= 0.0:
            raise ValueError("need 0 < end_window_s <= window_s and blocked_s > 0")
        if self.avoid_ahead_m <= self.avoid_radius or self.max_avoid < 0:
            raise ValueError(
                "need avoid_ahead_m > avoid_radius (the pair is not in it), max_avoid >= 0"
            )


@dataclass(frozen=True)
class PlanningConfig:
    """The planning node: formulation, rates, staleness and replanning thresholds."""

    formulation: str = "fast"  # "fast" (default, fastest measured) or "paper"
    local_rate_hz: float = 10.0  # local replanning rate [Hz]
    path_republish_hz: float = 1.0  # global path re-publication rate [Hz]
    max_state_age_s: float = 0.3  # an older hybrid state is stale: safe plan [s]
    # Stop only with the person this far inside the goal's tolerance, so that whoever judges
    # arrival (ground truth, the person) agrees despite the tracker's few centimetres [-]
    goal_tolerance_share: float = 0.6
    replan_distance: float = 0.8  # replan the global path when the robot strays this far [m]
    local: LocalMpcConfig = field(default_factory=LocalMpcConfig)
    safe: SafePlanConfig = field(default_factory=SafePlanConfig)
    progress: ProgressConfig = field(default_factory=ProgressConfig)
    global_planner: GlobalPlannerConfig = field(default_factory=GlobalPlannerConfig)
    # The person's walk offset, estimated from the hybrid states for the local MPC's model
    walk_offset: WalkOffsetConfig = field(default_factory=WalkOffsetConfig)

    def __post_init__(self) -> None:
        if self.formulation not in ("fast", "paper"):
            raise ValueError(f"formulation must be 'fast' or 'paper', got {self.formulation!r}")
