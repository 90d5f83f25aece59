"""The pure batched core of the fabric environments: ``task.reset(keys)`` and ``task.step(state, action)``.

A ``FabricTask`` holds constants only (its config, the robot's ``Body``, the fabric, the scene ``layout``);
everything that changes lives in the ``State`` it takes and returns (moving obstacles included: the scene is
stored at the state's time), so batching, time limits and autoreset are thin shells (``envs/base.py``). A robot is
one short subclass: its config, body, fabric (``torchfabrics.presets``) and scene sampler.

Scenes speak the obstacle protocol (``torchfabrics.components.shapes``): ``Scene.obstacles`` is a tuple of obstacle
sets, one per slot group of the task's ``layout`` (``envs.scene.Slots``: kind, fixed slot count, moving or not,
role). Today's envs have one group of spheres.

One env step of B envs, actions a (B, A) in [-1, 1], is a chain of named parts (as in Gymnasium's functional env),
each returning a named result:

    command      -> Command       "target": target = clamp(goal + target_scale * a, workspace) and the fabric's
                                  inputs (goal = target, obstacles = the perceived sets); "target_gain": the
                                  same from a[:d], and a[d] sets the attractor's gain, its potential times
                                  GAIN_RANGE ** a[d] in [1/4, 4] (input ``gain``); "potential": the target
                                  and gain from a[:d + 1], and a[d + 1] the weight of the posture term (eq.
                                  161-163), its metric and forces times GAIN_RANGE ** a[d + 1] (input
                                  ``posture``, ``presets.weighted``; arms only); "joint_target": the
                                  fabric's attractor acts in joint space (``build_fabric(joint=True)``) toward
                                  q* = mid + half a (the joint limits' middle and half range; a continuous
                                  joint's: 0 and pi), the same barriers. The baselines, no fabric (a violation
                                  ends the episode with the collision penalty): "acceleration":
                                  qdd = accel_scale * a; "joint_pd": the PD law
                                  qdd = pd_gain (q* - q) - 2 sqrt(pd_gain) qd toward the same q*, saturated at
                                  +-accel_scale per joint; "ee_delta": the end-effector target
                                  x* = clamp(ee + ee_scale * a, workspace) through damped least squares,
                                  q* = q + J^T (J J^T + ik_damping^2 I)^-1 (x* - ee) at the step's start, then
                                  the same PD law
    transition   -> Transition    ``substeps`` safe integrator steps of ``dt`` (``torchfabrics.integrate``), each
                                  measured, the moving obstacles advanced by dt per substep (each substep's
                                  inputs are the obstacles at its start); the new state (its scene one step later,
                                  moving sets bounced, sensed sets refreshed) with its success hold counter
    measure      -> Measurement   a state's clearance (true body against the physical sets) and joint-limit margin
    termination  -> Termination   success (held within the success radius), collision (avoidable), struck
                                  (unavoidable: see ``FabricTask.unavoidable``), joint-limit violation
    reward       -> (B,)          -distance / workspace diagonal + bonus [success] - penalty [violation or struck]
    observation  -> (B, obs_dim)  joint, end-effector, goal and obstacle features in [-1, 1] (each perceived slot
                                  group's ``features`` in its fixed slots)
    step_info    -> dict          the info of (B, ...) tensors

``step`` runs them in turn and returns a ``StepResult``; the compiled step (``envs/compiled.py``) runs
``transition(fast=True)`` and ``outcome``.

Collision vs struck (per env step, from the worst of its substeps). A substep *hits* when its measured clearance
is <= 0. A hit is ``struck`` (the robot could not have avoided it) when the safe step reported the row overrun
(``StepReport.overrun``: a moving obstacle reached it and no proposal could get away), or when at a contact with
a *moving* obstacle (a body point with surface distance <= 0 to a moving slot) the obstacle's approach speed
n . v (n: the unit normal from the obstacle's core to the point) exceeds the robot's speed limit at that point
(``speed_limits``: the speed target times the point's distance from the base for an arm; the speed target for a
point) or the robot is pinned at a joint limit (limit margin <= ``PINNED`` rad at that substep). Every other hit is a
``collision``: the body entered a static obstacle, itself, or a moving obstacle it could have outrun.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass
from typing import NamedTuple

import torch
from torch import Tensor

from torchfabrics import tree
from torchfabrics.checks import unchecked
from torchfabrics.components import RedundancyResolution, Spheres
from torchfabrics.fabric import Fabric
from torchfabrics.integrate import (
    INTEGRATORS,
    Evaluation,
    SafeStep,
    Safety,
    StepReport,
    evaluate,
    propose,
    safe_step,
)
from torchfabrics.presets import gained, weighted

from .config import TaskConfig, make_config
from .rng import Draws, mix
from .scene import Slots, advance, bounce, fill, gaps, smallest
from .scene import empty as empty_set
from .scene import features as slot_features
from .state import Scene, State

ACTION_MODES = ("target", "target_gain", "potential", "joint_target", "acceleration", "joint_pd", "ee_delta")
TARGET_MODES = ("target", "target_gain", "potential")  # the action offsets the attractor's target from the goal
BASELINE_MODES = ("acceleration", "joint_pd", "ee_delta")  # no fabric: the action sets a control law qdd(q, qd)
GAIN_RANGE = 4.0  # "target_gain", "potential": an action a in [-1, 1] scales a term by GAIN_RANGE ** a
REDRAWS = 128  # draws of a sampled start (a reset or autoreset) before the reset says the sampler leaves no free one
# (a scene may reject most starts: 4 cameras around the shelf inflate grazing points so that 73 % of the UR5-like arm's
# starts lie inside the cloud, and 16 draws let 1 in 150 autoresets raise)
SENSED_MARGIN = 0.02  # m: a start keeps this from the sensed obstacles (nearer, the rest barriers throw the arm away)
PINNED = 0.02  # rad: a joint-limit margin this small at a contact with a moving obstacle pins the robot (struck)
FROZEN_MOTION = 1e-9  # rad or m: a stalled step that moved no joint further than this is frozen (the episode ends)


def check_action_mode(mode: str, name: str = "action_mode") -> str:
    """``mode`` if it is one of ``ACTION_MODES``, else a ValueError naming ``name``."""
    if mode not in ACTION_MODES:
        raise ValueError(f"{name} must be one of {list(ACTION_MODES)}; got {mode!r}")
    return mode


@dataclass(frozen=True)
class Body:
    """What a task's ``setup`` builds from its config, in the task's dtype and on its device (robots subclass it
    with their maps)."""

    lower: Tensor  # (n,) joint (coordinate) limits
    upper: Tensor  # (n,)
    workspace_lo: Tensor  # (d,): the box of targets and observed positions
    workspace_hi: Tensor  # (d,)
    max_radius: float  # the obstacle radius that observes as 1


class Command(NamedTuple):
    """What the actions ask of a step."""

    target: Tensor  # (B, d) the attractor's target (ee_delta: x*; the goal in the joint and acceleration modes)
    inputs: dict  # the fabric's per-call inputs (fabric modes; {} otherwise)
    control: Callable[[Tensor, Tensor], Tensor] | None  # the baselines' qdd = control(q, qd) (B, n); None: the fabric


class Measurement(NamedTuple):
    """Distances (B,) to the boundaries; <= 0 is a violation."""

    clearance: Tensor  # the smallest surface distance to an obstacle (or the floor) (m)
    limit_margin: Tensor  # the smallest distance to a joint (coordinate) limit

    def worst(self, other: Measurement) -> Measurement:
        """The elementwise smaller distances of two measurements."""
        clearance = torch.minimum(self.clearance, other.clearance)
        return Measurement(clearance, torch.minimum(self.limit_margin, other.limit_margin))


class Transition(NamedTuple):
    """One step's integration, for B envs."""

    state: State  # after the step, its hold counter updated
    command: Command
    energy: Tensor  # (B,) He + psi at the start state under this step's potential (1/2 |qd|^2 in the baseline modes)
    measurement: Measurement  # the worst over the step's substeps
    end_effector: Tensor  # (B, d) at the new state
    distance: Tensor  # (B,) end effector to goal at the new state (m)
    substeps: Tensor  # (B,) int64: integration steps taken (1 per substep unless a safe step split it)
    rejected: Tensor  # (B,) int64: proposals the safe steps rejected
    stalled: Tensor  # (B,) bool: a safe step held the row at rest
    frozen: Tensor  # (B,) bool: stalled, and no joint moved more than FROZEN_MOTION over the step
    whole: Tensor  # (B,) bool: every substep taken whole (then ``fast=True`` gives the safe step's result)
    struck: Tensor  # (B,) bool: a substep hit and the robot could not have avoided it (module docstring)


class Termination(NamedTuple):
    """Why episodes end, (B,) bool each."""

    success: Tensor  # within the success radius for hold_steps consecutive steps
    collision: Tensor  # a substep ended with clearance <= 0 that the robot could have avoided (not struck)
    limit_violation: Tensor  # a substep ended with limit margin <= 0
    struck: Tensor  # a substep ended with clearance <= 0 that the robot could not have avoided (module docstring)

    @property
    def terminated(self) -> Tensor:
        return self.success | (self.collision | self.limit_violation) | self.struck


class StepResult(NamedTuple):
    """``FabricTask.step``'s result; unpacks as (state, observation, reward, terminated, info)."""

    state: State
    observation: Tensor  # (B, obs_dim)
    reward: Tensor  # (B,)
    terminated: Tensor  # (B,) bool
    info: dict  # (B, ...) tensors (see the env docstrings)


class FabricTask:
    """A batched goal-reaching task on a fabric that is fixed by the task; the agent sets its forcing potential.

    Subclasses set ``config_class``, ``dim`` (d), ``num_obstacles`` (K, the sphere slots of the default layout),
    ``draws`` (the ``Draws`` of a reset) and implement ``setup`` (returns the ``Body``), ``build_fabric``,
    ``end_effector``, ``body_points``, ``floor_heights`` and ``sample``; ``scene_layout`` gives other scenes.
    """

    config_class: type[TaskConfig] = TaskConfig
    dim: int = 2
    num_obstacles: int
    draws: Draws
    body: Body  # set from ``setup()``
    layout: tuple[Slots, ...]  # set from ``scene_layout()``

    def __init__(self, action_mode: str = "target", dtype=torch.float32, device="cpu", **config):
        action_mode = check_action_mode(action_mode)
        if dtype not in (torch.float32, torch.float64):
            raise TypeError(f"dtype must be torch.float32 or torch.float64; got {dtype}")
        self.action_mode, self.dtype, self.device = action_mode, dtype, torch.device(device)
        self.config = make_config(self.config_class, config)
        self.safety = Safety()
        self.body = self.setup()
        self.layout = self.scene_layout()
        fabric = self.build_fabric(joint=action_mode == "joint_target")
        if action_mode in ("target_gain", "potential"):  # the goal's potentials scaled by the input gain (B,)
            fabric = gained(fabric, "gain")
        if action_mode == "potential":  # and the posture term weighted by the input posture (B,)
            if not any(isinstance(leaf, RedundancyResolution) for leaf in fabric.leaves):
                raise ValueError(f"action_mode='potential' sets the weight of a posture term, and {type(self).__name__}"
                                 "'s fabric has none (a point has no posture): use 'target_gain'")  # fmt: skip
            fabric = weighted(fabric, RedundancyResolution, "posture")
        self.fabric = fabric.to(dtype=dtype, device=self.device)

    # robot and scene (subclasses) ------------------------------------------------------------------
    def setup(self) -> Body:
        """The robot's ``Body`` from ``self.config`` in ``self.dtype`` on ``self.device``; runs before
        ``build_fabric``."""
        raise NotImplementedError

    def build_fabric(self, joint: bool = False) -> Fabric:
        """The task's fabric with inputs ``goal`` (B, d) and ``obstacles`` (``fabric_obstacles``); ``joint``: its
        attractor and damping switch on q - goal, ``goal`` (B, n) a configuration (the "joint_target" mode)."""
        raise NotImplementedError

    def scene_layout(self) -> tuple[Slots, ...]:
        """The scenes' slot groups (``envs.scene.Slots``); default: ``num_obstacles`` static spheres, radii observed
        over ``body.max_radius``."""
        return (Slots("spheres", Spheres, self.num_obstacles, scale=self.body.max_radius),)

    def fabric_obstacles(self, sets: tuple):
        """The fabric's ``obstacles`` input from the perceived sets (default: the tuple of them)."""
        return sets

    def end_effector(self, q: Tensor) -> Tensor:
        """(B, n) -> (B, d)."""
        raise NotImplementedError

    def body_points(self, q: Tensor) -> Tensor:
        """The points that must stay out of obstacles: (B, n) -> (B, P, d)."""
        raise NotImplementedError

    def floor_heights(self, q: Tensor) -> Tensor | None:
        """Heights above the floor (B, P') of the points that must stay above it, or None (no floor)."""
        return None

    def kinematics(self, q: Tensor) -> tuple[Tensor, Tensor]:
        """Body points (B, P, d) and end effector (B, d) at q; robots override it to share one forward kinematics."""
        return self.body_points(q), self.end_effector(q)

    def sample(self, u) -> tuple[Tensor, Scene]:
        """Start configurations q0 (B, n) and scenes from the named uniform numbers ``u = self.draws.draw(keys)``."""
        raise NotImplementedError

    def skeleton(self, q: Tensor) -> Tensor:
        """Points (B, J, d) drawn as the robot's polyline by ``render``; default: the body points."""
        return self.body_points(q)

    def render_boundaries(self) -> list[tuple[str, object]]:
        """What ``render`` draws besides obstacles: ("box", ((x0, y0), (x1, y1))) and/or ("floor", height)."""
        return []

    # body and spaces -------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return self.body.lower.numel()

    @property
    def lower(self) -> Tensor:
        """(n,) joint (coordinate) limits."""
        return self.body.lower

    @property
    def upper(self) -> Tensor:
        return self.body.upper

    @property
    def workspace_lo(self) -> Tensor:
        """(d,): the box of targets and observed positions."""
        return self.body.workspace_lo

    @property
    def workspace_hi(self) -> Tensor:
        return self.body.workspace_hi

    @property
    def action_dim(self) -> int:
        dims = {"target": self.dim, "target_gain": self.dim + 1, "potential": self.dim + 2, "ee_delta": self.dim}
        return dims.get(self.action_mode, self.n)  # the joint modes and acceleration: n

    @property
    def obs_dim(self) -> int:
        slots = sum(g.count * g.width(self.dim) for g in self.layout if g.perceived)
        return 2 * self.n + 3 * self.dim + slots

    def sets(self, scene: Scene, role: str) -> tuple:
        """The scene's sets that are ``"measured"`` (physical) or ``"perceived"`` (given to the fabric, observed),
        in layout order."""
        return tuple(s for g, s in zip(self.layout, scene.obstacles, strict=True) if getattr(g, role))

    def speed_limits(self, points: Tensor) -> Tensor:
        """The robot's speed limit (B, P) (m/s) at its body points (B, P, d): how fast it can retreat there (the
        struck test, module docstring); default: the fabric's speed target ``config.speed``."""
        speed = float(getattr(self.config, "speed", 1.0))
        return torch.full(points.shape[:2], speed, dtype=points.dtype, device=points.device)

    def point_radii(self) -> Tensor | None:
        """The body points' radii (P,) (m) against the obstacles; None: bare points."""
        return None

    def fixed_points(self) -> Tensor | None:
        """(P,) bool: body points that no joint moves (no barrier, no clearance against static sets); None: none."""
        return None

    @property
    def diagonal(self) -> float:
        """Length of the workspace box's diagonal (m): the reward's distance scale."""
        return float(torch.sqrt(((self.workspace_hi - self.workspace_lo) ** 2).sum()))

    # the pure core -------------------------------------------------------------------------------
    def reset(self, keys: Tensor, options: dict | None = None) -> tuple[State, Tensor]:
        """Initial states and observations (B, obs_dim) of the episodes with keys (B,) int64.

        ``options`` fixes parts of the scene for every reset env: ``goal`` (d,) or (B, d), ``q`` (n,) or (B, n)
        (start configuration); ``centers`` (K', d) or (B, K', d) with ``radii`` (K',) or (B, K') (K' <= K): the
        spheres of the first sphere group (today's envs: all obstacles; other groups are kept); ``obstacles``: one
        obstacle set or a tuple of sets (``torchfabrics.components``) that replaces the scene's obstacles, each
        filling the next slot group of its kind in layout order (batch 1 or B, at most the group's slots; moving
        groups take velocities), every other group emptied (sensed groups are recomputed). Raises ValueError for a
        start that is not collision free (a sampled one is drawn again with a new key, up to ``REDRAWS`` draws), or a
        given goal or obstacle that puts the goal inside a static obstacle.
        """
        q, scene = self.sample(self.draws.draw(keys, self.dtype, self.device))
        if options:
            q, scene = self._apply_options(q, scene, dict(options))
        scene = self.settle(scene, q)
        bad = self._colliding(q, scene)
        for attempt in range(1, 0 if options else REDRAWS):  # a sampled start that collides: drawn again, new key
            if not bool(bad.any()):
                break
            index = torch.nonzero(bad).flatten()
            redraw = mix(keys[index] ^ attempt)
            q2, scene2 = self.sample(self.draws.draw(redraw, self.dtype, self.device))
            scene2 = self.settle(scene2, q2)
            q, scene = q.index_put((index,), q2), tree.put(scene, index, scene2)
            bad = bad.index_put((index,), self._colliding(q2, scene2))
        if bool(bad.any()):
            rows = torch.nonzero(bad).flatten()[:8].tolist()
            tried = "" if options else f" after {REDRAWS} draws (the scene sampler leaves no free start)"
            one = self._invalid(q[rows[0] : rows[0] + 1], tree.take(scene, torch.tensor(rows[:1]), q.shape[0]))
            where = f"at batch entries {rows}{tried}; entry {rows[0]}: {one}"
            raise ValueError(f"start state outside the limits or inside an obstacle/floor {where}")
        if options and {"goal", "obstacles", "centers"} & set(options):  # sampled scenes keep their goals free
            static = [s for s in self.sets(scene, "measured") if not s.moving]
            buried = smallest(gaps(static, scene.goal[:, None])) <= 0
            if bool(buried.any()):
                bad = torch.nonzero(buried).flatten()[:8].tolist()
                raise ValueError(f"options: the goal lies inside an obstacle at batch entries {bad} (unreachable)")
        zeros = torch.zeros_like(q)
        state = State(q, zeros, scene, torch.zeros(q.shape[0], dtype=torch.int64, device=self.device))
        return state, self.observation(state)

    def _invalid(self, q: Tensor, scene: Scene) -> str:
        """What is wrong with one start (q (1, n), its scene): the joint past its limit, the obstacles the body is
        inside (group and slot) and how deep, or the body's own contact (the floor, a self-collision pair)."""
        parts = []
        margins = torch.minimum(q - self.lower, self.upper - q)[0]  # (n,)
        j = int(margins.argmin())
        if float(margins[j]) <= 0:
            lo, hi = float(self.lower[j]), float(self.upper[j])
            parts.append(f"joint {j} is {float(q[0, j]):.6g}, outside its limits [{lo:.6g}, {hi:.6g}]")
        empty = tuple(tree.rebuild(s, mask=torch.zeros_like(s.active)) for s in scene.obstacles)
        alone = float(self.clearance(q, Scene(scene.goal, empty))[0])  # the floor and the body itself
        if alone <= 0:
            parts.append(f"the body is {-alone:.4g} m into the floor or into itself")
        for i, (g, s) in enumerate(zip(self.layout, scene.obstacles, strict=True)):
            for k in range(s.count) if g.measured else ():
                if bool(s.active[0, k]):
                    only = torch.zeros_like(s.active)
                    only[0, k] = True
                    sets = (*empty[:i], tree.rebuild(s, mask=only), *empty[i + 1 :])
                    depth = -float(self.clearance(q, Scene(scene.goal, sets))[0])
                    if depth >= 0 and -depth < alone:
                        parts.append(f"the body is {depth:.4g} m inside {g.name}[{k}]")
        sensed = float(self._sensed_clearance(q, scene)[0])
        if sensed < SENSED_MARGIN:
            parts.append(
                f"the body is {sensed:.4g} m from the sensed obstacles, less than {SENSED_MARGIN} (an inflated point "
                "cloud: a denser one, more points, is inflated less)"
            )
        return "; ".join(parts) or "its clearance or limit margin is not positive"

    def _colliding(self, q: Tensor, scene: Scene) -> Tensor:
        """(B,) bool: starts outside the limits or not collision free, or within ``SENSED_MARGIN`` of what the fabric
        is given in place of the physical obstacles (a sensed group: an inflated point cloud)."""
        m = self.measure(q, scene)
        return ~((m.limit_margin > 0) & (m.clearance > 0) & (self._sensed_clearance(q, scene) >= SENSED_MARGIN))

    def _sensed_clearance(self, q: Tensor, scene: Scene) -> Tensor:
        """Smallest signed surface distance (B,) of the body points to the sensed groups (+inf with none)."""
        sensed = tuple(s for g, s in zip(self.layout, scene.obstacles, strict=True) if g.role == "sensed")
        if not sensed:
            return torch.full(q.shape[:1], torch.inf, dtype=q.dtype, device=q.device)
        return smallest(gaps(sensed, self.body_points(q), self.point_radii(), self.fixed_points()))

    def settle(self, scene: Scene, q: Tensor) -> Scene:
        """``scene`` made ready for the next step from the robot's configurations q (B, n): every moving physical group
        bounced in its box (``bounce``: no position leaves it within the step), the sensed groups refreshed
        (``sense``)."""
        horizon, sets = self.config.substeps * self.config.dt, list(scene.obstacles)
        for i, g in enumerate(self.layout):
            if g.moving and g.measured and g.lo is not None:
                lo, hi = (torch.tensor(v, dtype=self.dtype, device=self.device) for v in (g.lo, g.hi))
                sets[i] = bounce(sets[i], lo, hi, horizon)
        return self.sense(Scene(scene.goal, tuple(sets)), q)

    def sense(self, scene: Scene, q: Tensor) -> Scene:
        """``scene`` with its sensed groups computed from its physical ones, seen with the robot at q (B, n) (default:
        none to compute)."""
        return scene

    @property
    def moving(self) -> bool:
        """Whether the scenes have moving obstacles."""
        return any(g.moving for g in self.layout)

    def step(self, state: State, action: Tensor) -> StepResult:
        """One env step of B envs; ``action`` (B, A) (checked: see ``check_action``)."""
        a, clipped = self.check_action(action, state.q.shape[0])
        return self.outcome(self.transition(state, a), clipped)

    def outcome(self, transition: Transition, clipped: Tensor) -> StepResult:
        """A step's result from its ``transition`` and whether each env's action was clipped (B,) bool."""
        termination = self.termination(transition)
        state = transition.state
        return StepResult(
            state,
            self.observation(state, transition.end_effector),
            self.reward(transition, termination),
            termination.terminated,
            self.step_info(transition, termination, clipped),
        )

    def command(self, state: State, a: Tensor) -> Command:
        """What actions a (B, A) in [-1, 1] command from ``state`` (module docstring); the inputs are the obstacles at
        the scene's time (the step's first substep)."""
        cfg, scene = self.config, state.scene
        if self.action_mode == "acceleration":
            accel = cfg.accel_scale * a
            return Command(scene.goal, {}, lambda q, qd: accel)
        if self.action_mode == "joint_pd":
            return Command(scene.goal, {}, self.pd_law(self.joint_target(a)))
        if self.action_mode == "ee_delta":
            ee, J = self.end_effector_jacobian(state.q)
            target = torch.maximum(torch.minimum(ee + cfg.ee_scale * a, self.workspace_hi), self.workspace_lo)
            JJ = J @ J.transpose(-1, -2) + cfg.ik_damping**2 * torch.eye(self.dim, dtype=J.dtype, device=J.device)
            step = (J.transpose(-1, -2) @ torch.linalg.solve(JJ, (target - ee).unsqueeze(-1))).squeeze(-1)
            return Command(target, {}, self.pd_law(state.q + step))
        if self.action_mode == "joint_target":  # the attractor's target in joint space; the goal stays the task's
            return Command(scene.goal, self._inputs(self.joint_target(a), scene.obstacles), None)
        target = scene.goal + cfg.target_scale * a[..., : self.dim]
        target = torch.maximum(torch.minimum(target, self.workspace_hi), self.workspace_lo)
        inputs = self._inputs(target, scene.obstacles)
        if self.action_mode in ("target_gain", "potential"):
            inputs["gain"] = GAIN_RANGE ** a[..., self.dim]
        if self.action_mode == "potential":
            inputs["posture"] = GAIN_RANGE ** a[..., self.dim + 1]
        return Command(target, inputs, None)

    def pd_law(self, target: Tensor) -> Callable[[Tensor, Tensor], Tensor]:
        """The baselines' tracking law toward joint targets q* (B, n): qdd = pd_gain (q* - q) - 2 sqrt(pd_gain) qd
        (critically damped), saturated at +-accel_scale per joint (the acceleration mode's bound)."""
        kp, bound = self.config.pd_gain, self.config.accel_scale
        kd = 2.0 * kp**0.5
        return lambda q, qd: (kp * (target - q) - kd * qd).clamp(-bound, bound)

    def end_effector_jacobian(self, q: Tensor) -> tuple[Tensor, Tensor]:
        """The end effector (B, d) at q (B, n) and its Jacobian (B, d, n) (autograd through ``end_effector``)."""
        with torch.enable_grad():
            q = q.detach().requires_grad_(True)
            ee = self.end_effector(q)
            rows = [torch.autograd.grad(ee[:, i].sum(), q, retain_graph=i + 1 < self.dim)[0] for i in range(self.dim)]
        return ee.detach(), torch.stack(rows, -2)

    def joint_range(self) -> tuple[Tensor, Tensor]:
        """The middle and half range (n,) of each joint's limits (a joint without finite limits: 0 and pi)."""
        lo, hi = self.lower, self.upper
        finite = torch.isfinite(lo) & torch.isfinite(hi)
        mid = torch.where(finite, 0.5 * (lo + hi), torch.zeros_like(lo))
        return mid, torch.where(finite, 0.5 * (hi - lo), torch.full_like(lo, torch.pi))

    def joint_target(self, a: Tensor) -> Tensor:
        """q* = mid + half a (B, n) for actions a (B, n) in [-1, 1] (``joint_range``); a = +-1 sets a limit itself
        (the barriers keep q inside)."""
        mid, half = self.joint_range()
        return mid + half * a

    def _inputs(self, target: Tensor, obstacles: tuple) -> dict:
        perceived = tuple(s for g, s in zip(self.layout, obstacles, strict=True) if g.perceived)
        return {"goal": target, "obstacles": self.fabric_obstacles(perceived)}

    def transition(self, state: State, a: Tensor, fast: bool = False) -> Transition:
        """Integrate one env step from ``state`` under actions a (B, A) in [-1, 1].

        Each substep is a safe step (``torchfabrics.integrate.safe_step``: barrier distances stay positive, energy
        does not rise; rows near a boundary substep further, ``substeps``, ``stalled``), measured after it (moving
        obstacles where they are then). ``fast=True`` takes every substep whole without retrying (pure tensor code,
        what the compiled step runs): its result equals the safe step's exactly where ``whole``."""
        cfg, scene, moving = self.config, state.scene, self.moving
        command, q, qd = self.command(state, a), state.q, state.qd
        substeps = torch.zeros(q.shape[0], dtype=torch.int64, device=q.device)
        rejected, stalled = torch.zeros_like(substeps), torch.zeros_like(substeps, dtype=torch.bool)
        whole, struck = torch.ones_like(stalled), torch.zeros_like(stalled)
        if command.control is None:
            # a moving obstacle may have reached a row in an earlier step (struck): the safe step holds it, no raise
            with unchecked() if moving else nullcontext():
                first = evaluate(self.fabric, q, qd, command.inputs)
            energy = first.energy  # He + psi at the step's start state
        else:
            first, energy = None, 0.5 * (qd * qd).sum(-1)
        measured = ee = None  # the start state was measured by the previous step (or reset)
        now = scene.obstacles  # the obstacles at the substep's start
        for k in range(cfg.substeps):
            sub = command
            if moving and command.control is None:
                inputs = {**command.inputs, **self._inputs(command.inputs["goal"], now)}  # gains kept
                sub = command._replace(inputs=inputs) if k else command
                whole = whole & (first.barriers > 0).all(-1)  # an overrun row: the eager step holds it
            q, qd, first, report = self._substep(q, qd, first, sub, fast)
            substeps, rejected = substeps + report.substeps, rejected + report.rejected
            stalled, whole = stalled | report.stalled, whole & (report.substeps == 1) & (report.rejected == 0)
            points, ee = self.kinematics(q) if k == cfg.substeps - 1 else (self.body_points(q), None)
            if moving:
                now = advance(now, cfg.dt)
                current = Scene(scene.goal, now)
                m = self.measure(q, current, points)
                struck = struck | ((m.clearance <= 0) & self.unavoidable(current, points, m))
                if report.overrun is not None:
                    struck = struck | report.overrun
            else:
                m = self.measure(q, scene, points)
            measured = m if measured is None else measured.worst(m)
        diff = ee - scene.goal
        distance = torch.sqrt((diff * diff).sum(-1))
        hold = torch.where(distance < cfg.success_radius, state.hold + 1, torch.zeros_like(state.hold))
        new = State(q, qd, self.settle(Scene(scene.goal, now), q) if moving else scene, hold)
        frozen = stalled & ((q - state.q).abs().amax(-1) <= FROZEN_MOTION)
        held = (substeps, rejected, stalled, frozen, whole, struck)
        return Transition(new, command, energy, measured, ee, distance, *held)

    def unavoidable(self, scene: Scene, points: Tensor, m: Measurement) -> Tensor:
        """(B,) bool: the body points (B, P, d) touch (surface distance <= 0) a moving physical obstacle of ``scene``
        that approaches faster than the robot's ``speed_limits`` there (n . v, n the unit normal from its core to
        the point), or touch one while the robot is pinned at a joint limit (``m.limit_margin`` <= ``PINNED``)."""
        B, P, d = points.shape
        radii, limits = self.point_radii(), self.speed_limits(points)  # (P,) or None, (B, P)
        Y = points.permute(2, 0, 1).unsqueeze(1)  # (d, 1, B, P): component-major (``Obstacles.core``)
        faster = touch = torch.zeros(B, dtype=torch.bool, device=points.device)
        for g, s in zip(self.layout, scene.obstacles, strict=True):
            if not (g.moving and g.measured) or s.velocities is None or not s.count:
                continue
            dist, n, _ = s.core(Y)  # (K, B, P), (d, K, B, P)
            gap = dist - s.sizes.T.unsqueeze(-1) - (0.0 if radii is None else radii)
            contact = (gap <= 0) & s.active.T.unsqueeze(-1)  # (K, B, P)
            approach = (n * s.velocities.permute(2, 1, 0).unsqueeze(-1)).sum(0)  # (K, B, P) m/s toward the point
            faster = faster | (contact & (approach > limits)).any(0).any(-1)
            touch = touch | contact.any(0).any(-1)
        return faster | (touch & (m.limit_margin <= PINNED))

    def _substep(self, q: Tensor, qd: Tensor, first: Evaluation | None, command: Command, fast: bool) -> SafeStep:
        """One integrator step of ``dt`` from (q, qd) with the fabric's evaluation ``first`` there (None without a
        fabric, and so in the result). A fast step counts a failed acceptance test as a rejection, without retrying."""
        cfg, once = self.config, torch.ones(q.shape[0], dtype=torch.int64, device=q.device)
        if command.control is not None:
            law = command.control
            q, qd = INTEGRATORS[cfg.method](lambda q, qd, **_: law(q, qd), q, qd, cfg.dt, {}, law(q, qd))
            report = StepReport(once, torch.zeros_like(once), torch.zeros_like(once, dtype=torch.bool))
            return SafeStep(q, qd, None, report)
        if fast:
            h = torch.full((q.shape[0],), cfg.dt, dtype=q.dtype, device=q.device)
            proposal = propose(self.fabric, q, qd, h, cfg.method, first, command.inputs, self.safety)
            report = StepReport(once, (~proposal.accepted).long(), torch.zeros_like(proposal.accepted))
            return SafeStep(proposal.q, proposal.qd, proposal.evaluation, report)
        return safe_step(self.fabric, q, qd, cfg.dt, cfg.method, self.safety, first, **command.inputs)

    def termination(self, transition: Transition) -> Termination:
        m, struck = transition.measurement, transition.struck
        hit = m.clearance <= 0
        return Termination(transition.state.hold >= self.config.hold_steps, hit & ~struck, m.limit_margin <= 0, struck)

    def reward(self, transition: Transition, termination: Termination) -> Tensor:
        """(B,), in [-1 - collision_penalty, success_bonus]: the penalty on a collision, a limit violation or a
        strike."""
        cfg = self.config
        violation = termination.collision | termination.limit_violation | termination.struck
        return (
            -transition.distance / self.diagonal
            + cfg.success_bonus * termination.success
            - (cfg.collision_penalty * violation)
        )

    def step_info(self, transition: Transition, termination: Termination, clipped: Tensor) -> dict:
        """The info dict: (B, ...) tensors (see the env docstrings)."""
        t, m = transition, transition.measurement
        return {
            "q": t.state.q,
            "qd": t.state.qd,
            "success": termination.success,
            "collision": termination.collision,
            "joint_limit_violation": termination.limit_violation,
            "struck": termination.struck,
            "min_clearance": m.clearance,
            "limit_margin": m.limit_margin,
            "energy": t.energy,
            "distance": t.distance,
            "target": t.command.target,
            "action_clipped": clipped,
            "substeps": t.substeps,
            "rejected": t.rejected,
            "stalled": t.stalled,
            "frozen": t.frozen,  # held at rest without getting anywhere: the episode ends (truncated)
        }

    def check_action(self, action: Tensor, batch: int) -> tuple[Tensor, Tensor]:
        """Actions (B, A): NaN/inf or a wrong shape raise ValueError; values outside [-1, 1] are clipped,
        flagged per env in the returned (B,) bool tensor."""
        if not isinstance(action, Tensor):
            raise TypeError(f"action must be a torch.Tensor of shape ({batch}, {self.action_dim})")
        if action.shape != (batch, self.action_dim):
            raise ValueError(f"action must have shape ({batch}, {self.action_dim}); got {tuple(action.shape)}")
        if action.is_complex() or action.dtype == torch.bool:
            raise TypeError(f"action must hold real numbers; got dtype {action.dtype}")
        # checked and clipped in its own float dtype: 1e39 is finite in float64, inf once cast to float32
        action = action.to(device=self.device, dtype=action.dtype if action.is_floating_point() else self.dtype)
        finite = torch.isfinite(action).all(-1)
        if not bool(finite.all()):
            bad = torch.nonzero(~finite).flatten()[:8].tolist()
            raise ValueError(f"action must be finite; NaN or inf at batch entries {bad}")
        clipped = (action.abs() > 1).any(-1)
        return action.clamp(-1.0, 1.0).to(self.dtype), clipped

    # measurements --------------------------------------------------------------------------------
    def observation(self, state: State, ee: Tensor | None = None) -> Tensor:
        """Observations (B, obs_dim) in [-1, 1] (layout in the env docstrings): joints, velocities, end effector, goal,
        goal - end effector, then each perceived slot group's ``envs.scene.features`` in its fixed slots (layout
        order); ``ee``: the end effector if known."""
        q, scene = state.q, state.scene
        mid, half = 0.5 * (self.workspace_hi + self.workspace_lo), 0.5 * (self.workspace_hi - self.workspace_lo)
        ee, goal = self.end_effector(q) if ee is None else ee, scene.goal
        parts = [
            self.joint_features(q),
            torch.tanh(state.qd / self.config.speed_scale),
            (ee - mid) / half,
            (goal - mid) / half,
            (goal - ee) / (2 * half),
        ]
        for g, s in zip(self.layout, scene.obstacles, strict=True):
            if g.perceived and g.count:
                parts.append(slot_features(s, g, mid, half))  # (B, K F): zeros in empty slots
        return torch.cat(parts, -1).clamp(-1.0, 1.0)

    def observation_names(self) -> list[str]:
        """The name of every observation entry (obs_dim): ``q0``.., ``qd0``.., ``ee_x``.., ``goal_x``..,
        ``goal_minus_ee_x``.., then ``<group>[<slot>].<feature>`` per perceived slot group."""
        axes = "xyzw"[: self.dim]
        names = [f"q{i}" for i in range(self.n)] + [f"qd{i}" for i in range(self.n)]
        names += [f"{part}_{c}" for part in ("ee", "goal", "goal_minus_ee") for c in axes]
        for g in self.layout:
            if g.perceived:
                names += [f"{g.name}[{k}].{f}" for k in range(g.count) for f in g.feature_names(self.dim)]
        return names

    def joint_features(self, q: Tensor) -> Tensor:
        """The observed joint angles (B, n) in [-1, 1]: 2 (q - lower) / (upper - lower) - 1."""
        return 2 * (q - self.lower) / (self.upper - self.lower) - 1

    def measure(self, q: Tensor, scene: Scene, points: Tensor | None = None) -> Measurement:
        """The ``Measurement`` at q (B, n); ``points``: ``body_points(q)`` if known."""
        return Measurement(self.clearance(q, scene, points), self.limit_margin(q))

    def clearance(self, q: Tensor, scene: Scene, points: Tensor | None = None) -> Tensor:
        """Smallest signed surface distance (B,) of the body points (B, P, d) (default: ``body_points(q)``, radii
        ``point_radii``) to the physical obstacles (``Obstacles.signed_distance``; ``fixed_points`` left out against
        static sets) and of the floor points to the floor (m); +inf with neither."""
        points = self.body_points(q) if points is None else points
        clearance = smallest(gaps(self.sets(scene, "measured"), points, self.point_radii(), self.fixed_points()))
        heights = self.floor_heights(q)
        return clearance if heights is None else torch.minimum(clearance, heights.amin(-1))

    def limit_margin(self, q: Tensor) -> Tensor:
        """Smallest distance (B,) to a joint (coordinate) limit; <= 0 is a violation."""
        return torch.minimum(q - self.lower, self.upper - q).amin(-1)

    def _apply_options(self, q: Tensor, scene: Scene, options: dict) -> tuple[Tensor, Scene]:
        valid = ["centers", "goal", "obstacles", "q", "radii"]
        unknown = sorted(set(options) - set(valid))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; valid: {valid}")
        B, d = q.shape[0], self.dim

        def batched(name: str, shape: tuple[int, ...]) -> Tensor:
            v = torch.as_tensor(options[name], dtype=self.dtype, device=self.device)
            if v.shape == shape[1:]:
                v = v.expand(shape)
            if v.shape != shape or not bool(torch.isfinite(v).all()):
                raise ValueError(f"options[{name!r}] must be finite with shape {shape[1:]} or {shape}")
            return v

        goal, sets = scene.goal, list(scene.obstacles)
        if "q" in options:
            q = batched("q", (B, self.n)).clone()
        if "goal" in options:
            goal = batched("goal", (B, d))
            if not bool(((goal >= self.workspace_lo) & (goal <= self.workspace_hi)).all()):
                raise ValueError("options['goal'] must lie inside the workspace box")
        if "obstacles" in options:
            sets = self._option_sets(options["obstacles"], B)
        if ("centers" in options) != ("radii" in options):
            raise ValueError("options 'centers' and 'radii' must be given together")
        if "centers" in options:
            group = next((i for i, g in enumerate(self.layout) if g.kind is Spheres and g.role != "sensed"), None)
            if group is None:
                raise ValueError("options 'centers' and 'radii' need a sphere slot group; this task has none")
            K = self.layout[group].count
            shape = tuple(torch.as_tensor(options["radii"]).shape)
            k = shape[-1] if shape else -1
            if not 0 <= k <= K:
                raise ValueError(f"options['radii'] must hold 0 to {K} radii, shape (K',) or (B, K'); got {shape}")
            c, r = batched("centers", (B, k, d)), batched("radii", (B, k))
            if not bool((r > 0).all()):
                raise ValueError("options['radii'] must be > 0")
            given = Spheres(c, r, torch.ones(B, k, dtype=torch.bool, device=self.device))
            g = self.layout[group]
            sets[group] = fill(g, given, B, d, self.dtype, self.device, "options['centers']")
        return q, Scene(goal, tuple(sets))

    def _option_sets(self, value, batch: int) -> list:
        """The scene's sets from ``options['obstacles']`` (see ``reset``)."""
        from torchfabrics.components import as_obstacle_sets

        given = as_obstacle_sets(value, "options['obstacles']")
        sets = [empty_set(g, batch, self.dim, self.dtype, self.device) for g in self.layout]
        used = [g.role == "sensed" for g in self.layout]
        for i, s in enumerate(given):
            name = "options['obstacles']" if len(given) == 1 else f"options['obstacles'][{i}]"
            group = next((j for j, g in enumerate(self.layout) if not used[j] and isinstance(s, g.kind)), None)
            if group is None:
                kinds = [f"{g.name}: {g.kind.__name__}" for g, u in zip(self.layout, used, strict=True) if not u]
                raise ValueError(f"{name} ({type(s).__name__}) has no free slot group of its kind; free: {kinds}")
            used[group] = True
            sets[group] = fill(self.layout[group], s, batch, self.dim, self.dtype, self.device, name)
        return sets
