"""The pure batched core of the fabric environments: ``task.reset(keys)`` and ``task.step(state, action)``.

A ``FabricTask`` holds constants only (its config, the robot's ``Body``, the fabric); everything that changes
lives in the ``State`` it takes and returns, so batching, time limits and autoreset are thin shells
(``envs/base.py``). A robot is one short subclass: its config, body, fabric (``torchfabrics.presets``) and scene
sampler.

One env step of B envs, actions a (B, A) in [-1, 1], is a chain of named parts (as in Gymnasium's functional env),
each returning a named result:

    command      -> Command       "potential": target = clamp(goal + target_scale * a, workspace) and the fabric's
                                  inputs (goal = target, obstacles); "acceleration": qdd = accel_scale * a (no
                                  fabric: the baseline)
    transition   -> Transition    ``substeps`` safe integrator steps of ``dt`` (``torchfabrics.integrate``), each
                                  measured; the new state with its success hold counter
    measure      -> Measurement   a state's clearance and joint-limit margin
    termination  -> Termination   success (held within the success radius), collision, joint-limit violation
    reward       -> (B,)          -distance / workspace diagonal + bonus [success] - penalty [violation]
    observation  -> (B, obs_dim)  joint, end-effector, goal and obstacle features in [-1, 1]
    step_info    -> dict          the info of (B, ...) tensors

``step`` runs them in turn and returns a ``StepResult``; the compiled step (``envs/compiled.py``) runs
``transition(fast=True)`` and ``outcome``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import torch
from torch import Tensor

from torchfabrics.components import Spheres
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

from .config import TaskConfig, make_config
from .rng import Draws
from .scene import sphere_gaps
from .state import Scene, State

ACTION_MODES = ("potential", "acceleration")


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

    target: Tensor  # (B, d) the attractor's target (the goal in acceleration mode)
    inputs: dict  # the fabric's per-call inputs (potential mode; {} otherwise)
    accel: Tensor | None  # (B, n) the commanded acceleration (acceleration mode; None otherwise)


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
    energy: Tensor  # (B,) He + psi at the start state under this step's potential (1/2 |qd|^2 in acceleration mode)
    measurement: Measurement  # the worst over the step's substeps
    end_effector: Tensor  # (B, d) at the new state
    distance: Tensor  # (B,) end effector to goal at the new state (m)
    substeps: Tensor  # (B,) int64: integration steps taken (1 per substep unless a safe step split it)
    rejected: Tensor  # (B,) int64: proposals the safe steps rejected
    stalled: Tensor  # (B,) bool: a safe step held the row at rest
    whole: Tensor  # (B,) bool: every substep taken whole (then ``fast=True`` gives the safe step's result)


class Termination(NamedTuple):
    """Why episodes end, (B,) bool each."""

    success: Tensor  # within the success radius for hold_steps consecutive steps
    collision: Tensor  # a substep ended with clearance <= 0
    limit_violation: Tensor  # a substep ended with limit margin <= 0

    @property
    def terminated(self) -> Tensor:
        return self.success | (self.collision | self.limit_violation)


class StepResult(NamedTuple):
    """``FabricTask.step``'s result; unpacks as (state, observation, reward, terminated, info)."""

    state: State
    observation: Tensor  # (B, obs_dim)
    reward: Tensor  # (B,)
    terminated: Tensor  # (B,) bool
    info: dict  # (B, ...) tensors (see the env docstrings)


class FabricTask:
    """A batched goal-reaching task on a fabric that is fixed by the task; the agent sets its forcing potential.

    Subclasses set ``config_class``, ``dim`` (d), ``num_obstacles`` (K), ``draws`` (the ``Draws`` of a reset) and
    implement ``setup`` (returns the ``Body``), ``build_fabric``, ``end_effector``, ``body_points``,
    ``floor_heights`` and ``sample``.
    """

    config_class: type[TaskConfig] = TaskConfig
    dim: int = 2
    num_obstacles: int
    draws: Draws
    body: Body  # set from ``setup()``

    def __init__(self, action_mode: str = "potential", dtype=torch.float32, device="cpu", **config):
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {list(ACTION_MODES)}; got {action_mode!r}")
        if dtype not in (torch.float32, torch.float64):
            raise TypeError(f"dtype must be torch.float32 or torch.float64; got {dtype}")
        self.action_mode, self.dtype, self.device = action_mode, dtype, torch.device(device)
        self.config = make_config(self.config_class, config)
        self.safety = Safety()
        self.body = self.setup()
        self.fabric = self.build_fabric().to(dtype=dtype, device=self.device)

    # robot and scene (subclasses) ------------------------------------------------------------------
    def setup(self) -> Body:
        """The robot's ``Body`` from ``self.config`` in ``self.dtype`` on ``self.device``; runs before
        ``build_fabric``."""
        raise NotImplementedError

    def build_fabric(self) -> Fabric:
        """The task's fabric with inputs ``goal`` (B, d) and ``obstacles`` (Spheres)."""
        raise NotImplementedError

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
        return self.dim if self.action_mode == "potential" else self.n

    @property
    def obs_dim(self) -> int:
        return 2 * self.n + 3 * self.dim + self.num_obstacles * (self.dim + 2)

    @property
    def diagonal(self) -> float:
        """Length of the workspace box's diagonal (m): the reward's distance scale."""
        return float(torch.sqrt(((self.workspace_hi - self.workspace_lo) ** 2).sum()))

    # the pure core -------------------------------------------------------------------------------
    def reset(self, keys: Tensor, options: dict | None = None) -> tuple[State, Tensor]:
        """Initial states and observations (B, obs_dim) of the episodes with keys (B,) int64.

        ``options`` fixes parts of the scene for every reset env: ``goal`` (d,) or (B, d), ``centers``
        (K', d) or (B, K', d) with ``radii`` (K',) or (B, K') (K' <= K; replaces all obstacles) and ``q``
        (n,) or (B, n) (start configuration). Raises ValueError for a start that is not collision free.
        """
        q, scene = self.sample(self.draws.draw(keys, self.dtype, self.device))
        if options:
            q, scene = self._apply_options(q, scene, dict(options))
        m = self.measure(q, scene)
        inside = (m.limit_margin > 0) & (m.clearance > 0)
        if not bool(inside.all()):
            bad = torch.nonzero(~inside).flatten()[:8].tolist()
            raise ValueError(f"start state outside the limits or inside an obstacle/floor at batch entries {bad}")
        zeros = torch.zeros_like(q)
        state = State(q, zeros, scene, torch.zeros(q.shape[0], dtype=torch.int64, device=self.device))
        return state, self.observation(state)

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

    def command(self, scene: Scene, a: Tensor) -> Command:
        """What actions a (B, A) in [-1, 1] command in the ``scene``s (module docstring)."""
        cfg = self.config
        if self.action_mode == "acceleration":
            return Command(scene.goal, {}, cfg.accel_scale * a)
        target = torch.maximum(torch.minimum(scene.goal + cfg.target_scale * a, self.workspace_hi), self.workspace_lo)
        return Command(target, {"goal": target, "obstacles": Spheres(scene.centers, scene.radii, scene.mask)}, None)

    def transition(self, state: State, a: Tensor, fast: bool = False) -> Transition:
        """Integrate one env step from ``state`` under actions a (B, A) in [-1, 1].

        Each substep is a safe step (``torchfabrics.integrate.safe_step``: barrier distances stay positive, energy
        does not rise; rows near a boundary substep further, ``substeps``, ``stalled``), measured after it.
        ``fast=True`` takes every substep whole without retrying (pure tensor code, what the compiled step runs):
        its result equals the safe step's exactly where ``whole``."""
        cfg, scene = self.config, state.scene
        command, q, qd = self.command(scene, a), state.q, state.qd
        substeps = torch.zeros(q.shape[0], dtype=torch.int64, device=q.device)
        rejected, stalled = torch.zeros_like(substeps), torch.zeros_like(substeps, dtype=torch.bool)
        whole = torch.ones_like(stalled)
        if command.accel is None:
            first = evaluate(self.fabric, q, qd, command.inputs)
            energy = first.energy  # He + psi at the step's start state
        else:
            first, energy = None, 0.5 * (qd * qd).sum(-1)
        measured = ee = None  # the start state was measured by the previous step (or reset)
        for k in range(cfg.substeps):
            q, qd, first, report = self._substep(q, qd, first, command, fast)
            substeps, rejected = substeps + report.substeps, rejected + report.rejected
            stalled, whole = stalled | report.stalled, whole & (report.substeps == 1) & (report.rejected == 0)
            points, ee = self.kinematics(q) if k == cfg.substeps - 1 else (self.body_points(q), None)
            m = self.measure(q, scene, points)
            measured = m if measured is None else measured.worst(m)
        diff = ee - scene.goal
        distance = torch.sqrt((diff * diff).sum(-1))
        hold = torch.where(distance < cfg.success_radius, state.hold + 1, torch.zeros_like(state.hold))
        new = State(q, qd, scene, hold)
        return Transition(new, command, energy, measured, ee, distance, substeps, rejected, stalled, whole)

    def _substep(self, q: Tensor, qd: Tensor, first: Evaluation | None, command: Command, fast: bool) -> SafeStep:
        """One integrator step of ``dt`` from (q, qd) with the fabric's evaluation ``first`` there (None without a
        fabric, and so in the result). A fast step counts a failed acceptance test as a rejection, without retrying."""
        cfg, once = self.config, torch.ones(q.shape[0], dtype=torch.int64, device=q.device)
        if command.accel is not None:
            qdd = command.accel
            q, qd = INTEGRATORS[cfg.method](lambda *_: qdd, q, qd, cfg.dt, {}, qdd)
            report = StepReport(once, torch.zeros_like(once), torch.zeros_like(once, dtype=torch.bool))
            return SafeStep(q, qd, None, report)
        if fast:
            h = torch.full((q.shape[0],), cfg.dt, dtype=q.dtype, device=q.device)
            proposal = propose(self.fabric, q, qd, h, cfg.method, first, command.inputs, self.safety)
            report = StepReport(once, (~proposal.accepted).long(), torch.zeros_like(proposal.accepted))
            return SafeStep(proposal.q, proposal.qd, proposal.evaluation, report)
        return safe_step(self.fabric, q, qd, cfg.dt, cfg.method, self.safety, first, **command.inputs)

    def termination(self, transition: Transition) -> Termination:
        m = transition.measurement
        return Termination(transition.state.hold >= self.config.hold_steps, m.clearance <= 0, m.limit_margin <= 0)

    def reward(self, transition: Transition, termination: Termination) -> Tensor:
        """(B,), in [-1 - collision_penalty, success_bonus]."""
        cfg = self.config
        violation = termination.collision | termination.limit_violation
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
            "min_clearance": m.clearance,
            "limit_margin": m.limit_margin,
            "energy": t.energy,
            "distance": t.distance,
            "target": t.command.target,
            "action_clipped": clipped,
            "substeps": t.substeps,
            "rejected": t.rejected,
            "stalled": t.stalled,
        }

    def check_action(self, action: Tensor, batch: int) -> tuple[Tensor, Tensor]:
        """Actions (B, A): NaN/inf or a wrong shape raise ValueError; values outside [-1, 1] are clipped,
        flagged per env in the returned (B,) bool tensor."""
        if not isinstance(action, Tensor):
            raise TypeError(f"action must be a torch.Tensor of shape ({batch}, {self.action_dim})")
        if action.shape != (batch, self.action_dim):
            raise ValueError(f"action must have shape ({batch}, {self.action_dim}); got {tuple(action.shape)}")
        action = action.to(dtype=self.dtype, device=self.device)
        if not bool(torch.isfinite(action).all()):
            bad = torch.nonzero(~torch.isfinite(action).all(-1)).flatten()[:8].tolist()
            raise ValueError(f"action must be finite; NaN or inf at batch entries {bad}")
        clipped = (action.abs() > 1).any(-1)
        return action.clamp(-1.0, 1.0), clipped

    # measurements --------------------------------------------------------------------------------
    def observation(self, state: State, ee: Tensor | None = None) -> Tensor:
        """Observations (B, obs_dim) in [-1, 1] (layout in the env docstrings); ``ee``: the end effector if known."""
        q, scene = state.q, state.scene
        mid, half = 0.5 * (self.workspace_hi + self.workspace_lo), 0.5 * (self.workspace_hi - self.workspace_lo)
        ee, goal = self.end_effector(q) if ee is None else ee, scene.goal
        mask = scene.mask.to(q.dtype)
        radius = (scene.radii / self.body.max_radius)[..., None]
        obstacles = torch.cat([(scene.centers - mid) / half, radius, torch.ones_like(radius)], -1)
        obstacles = obstacles * mask[..., None]  # (B, K, d + 2): zeros in empty slots
        parts = [
            self.joint_features(q),
            torch.tanh(state.qd / self.config.speed_scale),
            (ee - mid) / half,
            (goal - mid) / half,
            (goal - ee) / (2 * half),
            obstacles.flatten(1),
        ]
        return torch.cat(parts, -1).clamp(-1.0, 1.0)

    def joint_features(self, q: Tensor) -> Tensor:
        """The observed joint angles (B, n) in [-1, 1]: 2 (q - lower) / (upper - lower) - 1."""
        return 2 * (q - self.lower) / (self.upper - self.lower) - 1

    def measure(self, q: Tensor, scene: Scene, points: Tensor | None = None) -> Measurement:
        """The ``Measurement`` at q (B, n); ``points``: ``body_points(q)`` if known."""
        return Measurement(self.clearance(q, scene, points), self.limit_margin(q))

    def clearance(self, q: Tensor, scene: Scene, points: Tensor | None = None) -> Tensor:
        """Smallest surface distance (B,) of the body points (B, P, d) (default: ``body_points(q)``) to the
        obstacles and of the floor points to the floor (m); +inf with neither."""
        points = self.body_points(q) if points is None else points
        clearance = sphere_gaps(points, scene.centers, scene.radii, scene.mask).flatten(1).amin(-1)
        heights = self.floor_heights(q)
        return clearance if heights is None else torch.minimum(clearance, heights.amin(-1))

    def limit_margin(self, q: Tensor) -> Tensor:
        """Smallest distance (B,) to a joint (coordinate) limit; <= 0 is a violation."""
        return torch.minimum(q - self.lower, self.upper - q).amin(-1)

    def _apply_options(self, q: Tensor, scene: Scene, options: dict) -> tuple[Tensor, Scene]:
        unknown = sorted(set(options) - {"goal", "centers", "radii", "q"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; valid: ['centers', 'goal', 'q', 'radii']")
        B, K, d = q.shape[0], self.num_obstacles, self.dim

        def batched(name: str, shape: tuple[int, ...]) -> Tensor:
            v = torch.as_tensor(options[name], dtype=self.dtype, device=self.device)
            if v.shape == shape[1:]:
                v = v.expand(shape)
            if v.shape != shape or not bool(torch.isfinite(v).all()):
                raise ValueError(f"options[{name!r}] must be finite with shape {shape[1:]} or {shape}")
            return v

        goal, centers, radii, mask = scene.goal, scene.centers, scene.radii, scene.mask
        if "q" in options:
            q = batched("q", (B, self.n)).clone()
        if "goal" in options:
            goal = batched("goal", (B, d))
            if not bool(((goal >= self.workspace_lo) & (goal <= self.workspace_hi)).all()):
                raise ValueError("options['goal'] must lie inside the workspace box")
        if ("centers" in options) != ("radii" in options):
            raise ValueError("options 'centers' and 'radii' must be given together")
        if "centers" in options:
            shape = tuple(torch.as_tensor(options["radii"]).shape)
            k = shape[-1] if shape else -1
            if not 0 <= k <= K:
                raise ValueError(f"options['radii'] must hold 0 to {K} radii, shape (K',) or (B, K'); got {shape}")
            c, r = batched("centers", (B, k, d)), batched("radii", (B, k))
            if not bool((r > 0).all()):
                raise ValueError("options['radii'] must be > 0")
            centers = torch.cat([c, torch.zeros(B, K - k, d, dtype=self.dtype, device=self.device)], 1)
            radii = torch.cat([r, torch.ones(B, K - k, dtype=self.dtype, device=self.device)], 1)
            mask = (torch.arange(K, device=self.device) < k).expand(B, K)
        return q, Scene(goal, centers, radii, mask)
