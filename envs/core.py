"""The pure batched core of the fabric environments: ``task.reset(keys)`` and ``task.step(state, action)``.

A ``FabricTask`` holds constants only (its config, the fabric, the robot's maps); everything that
changes lives in the ``State`` it takes and returns, so batching, time limits and autoreset are thin
shells (``envs/base.py``). A robot is one short subclass: its config, fabric, maps and scene sampler.

One env step, for a batch of B states and actions a (B, A) in [-1, 1]:

    "potential"     target = clamp(goal + target_scale * a, workspace);  qdd = fabric(q, qd, goal=target, obstacles)
    "acceleration"  qdd = accel_scale * a  (no fabric: the baseline)
    then ``substeps`` safe integrator steps of ``dt`` (``torchfabrics.integrate``); clearance and limit margins
    are measured after every substep.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
from torch import Tensor

import torchfabrics as tf
from torchfabrics.components import BarrierLeaf, BarrierPotential, Spheres
from torchfabrics.integrate import INTEGRATORS, Safety, evaluate, propose, safe_step

from .rng import uniform

ACTION_MODES = ("potential", "acceleration")
MAX_DT = 0.1  # s: the largest config dt, tested with every integrator (the safe step itself takes any dt)


@dataclass(frozen=True)
class Scene:
    """One episode's goal and obstacles (fixed K slots, padded and masked)."""

    goal: Tensor  # (B, d) end-effector goal
    centers: Tensor  # (B, K, d) obstacle centers
    radii: Tensor  # (B, K) obstacle radii (> 0 where active)
    mask: Tensor  # (B, K) bool: True for an active obstacle


@dataclass(frozen=True)
class State:
    """The state of B environments: robot state, scene and the success hold counter."""

    q: Tensor  # (B, n)
    qd: Tensor  # (B, n)
    scene: Scene
    hold: Tensor  # (B,) int64: consecutive steps with the end effector within the success radius


def tree_put(state, index: Tensor, new):
    """A copy of ``state`` (a State/Scene of tensors) with rows ``index`` replaced by ``new``'s rows."""
    values = {}
    for field in dataclasses.fields(state):
        old, fresh = getattr(state, field.name), getattr(new, field.name)
        if dataclasses.is_dataclass(old):
            values[field.name] = tree_put(old, index, fresh)
        else:
            values[field.name] = old.index_put((index,), fresh)
    return type(state)(**values)


def tree_take(state, index: Tensor):
    """Rows ``index`` of a State/Scene."""
    values = {}
    for field in dataclasses.fields(state):
        v = getattr(state, field.name)
        values[field.name] = tree_take(v, index) if dataclasses.is_dataclass(v) else v[index]
    return type(state)(**values)


@dataclass(frozen=True)
class TaskConfig:
    """Constants shared by every fabric task (robots add theirs). Units: m, s, rad."""

    dt: float  # integrator step (s)
    substeps: int  # integrator steps per env step
    method: str = "semi_implicit"  # torchfabrics integrator: "semi_implicit" = 1 fabric evaluation per substep
    target_scale: float = 1.0  # potential mode: target = goal + target_scale * a (m)
    accel_scale: float = 1.0  # acceleration mode: qdd = accel_scale * a
    speed_scale: float = 2.0  # observed velocity tanh(qd / speed_scale)
    success_radius: float = 0.1  # m
    hold_steps: int = 5  # steps within the success radius that make a success
    success_bonus: float = 5.0  # reward on the success step
    collision_penalty: float = 5.0  # reward penalty on a step with a violation
    trap_fraction: float = 0.5  # share of episodes with a trap scene
    max_episode_steps: int = 100  # truncation (gymnasium TimeLimit / vector env counter)

    def __post_init__(self) -> None:
        """Every field checked for type, finiteness and range; errors name the field (robots' configs add theirs
        with ``self.check_fields``)."""
        check_fields(
            self,
            positive=("dt", "target_scale", "accel_scale", "speed_scale", "success_radius"),
            non_negative=("success_bonus", "collision_penalty"),
            counts=("substeps", "hold_steps", "max_episode_steps"),
        )
        if self.dt > MAX_DT:
            raise ValueError(f"dt must be <= {MAX_DT} s (the largest step the guarantee tests cover); got {self.dt}")
        if not isinstance(self.method, str) or self.method not in tf.INTEGRATORS:
            raise ValueError(f"method must be one of {sorted(tf.INTEGRATORS)}; got {self.method!r}")
        if not 0.0 <= tf.checks.check_real(self.trap_fraction, "trap_fraction") <= 1.0:
            raise ValueError(f"trap_fraction must be in [0, 1]; got {self.trap_fraction}")

    def check_fields(self, **groups) -> None:
        """``check_fields(self, **groups)``, for the robots' configs' ``__post_init__``."""
        check_fields(self, **groups)


def check_fields(
    config,
    positive=(),
    non_negative=(),
    counts=(),
    ranges=(),
    positive_ranges=(),
) -> None:
    """Check the named fields of a config dataclass, each error naming its field: ``positive`` finite numbers
    > 0, ``non_negative`` >= 0, ``counts`` integers >= 1, ``ranges`` (lo, hi) with 0 <= lo <= hi and
    ``positive_ranges`` (lo, hi) with 0 < lo <= hi. Bools and strings are not numbers (TypeError)."""
    checks = tf.checks
    for name in positive:
        checks.check_positive(getattr(config, name), name)
    for name in non_negative:
        checks.check_positive(getattr(config, name), name, allow_zero=True)
    for name in counts:
        value = getattr(config, name)
        if isinstance(value, bool) or not isinstance(value, int):
            raise TypeError(f"{name} must be a positive integer; got {value!r} ({type(value).__name__})")
        if value < 1:
            raise ValueError(f"{name} must be a positive integer; got {value!r}")
    for name in ranges:
        checks.check_interval(getattr(config, name), name, low=0.0)
    for name in positive_ranges:
        checks.check_interval(getattr(config, name), name, low=0.0, open_low=True)


def rest_barriers(leaves: list[BarrierLeaf], a1: float) -> list[tf.Forcing]:
    """Fixed repulsive forcing psi = a1 / x^2 (eq. 133's first term) on the distance spaces of barrier ``leaves``.

    The barrier geometries and energies (eq. 132-135) only act on motion: a potential that presses into a
    boundary makes the fabric creep ever closer to it (the clearance never settles), and a fixed-step
    integrator eventually steps into the stiff region (measured: raises after a few seconds in a trap).
    With this term a held action comes to rest where |d psi_attractor| = 2 a1 / x^3, i.e. at
    x >= (2 a1 / F)^(1/3) for a force bound F (in x's units). It shares the leaves' maps, so it costs one
    gradient per group. ``a1 = 0`` adds nothing.
    """
    if tf.checks.check_positive(a1, "rest_barrier", allow_zero=True) == 0:
        return []
    return [tf.Forcing(leaf.map, BarrierPotential(a1=a1, a2=0.0)) for leaf in leaves]


def sphere_gaps(points: Tensor, centers: Tensor, radii: Tensor, mask: Tensor, extra=None) -> Tensor:
    """Surface distances |p - c| - r (- extra_p) (B, P, K) of points (B, P, d) to spheres (B, K, d), radii (B, K),
    +inf where ``mask`` (B, K) is False; ``extra`` (P,): the points' own radii. Summed over d one coordinate at a
    time (a reduction over a last dim of 2 or 3 is several times slower)."""
    comp = [(points[..., i, None] - centers[:, None, :, i]) ** 2 for i in range(points.shape[-1])]  # (B, P, K) each
    gap = torch.sqrt(sum(comp[1:], comp[0])) - radii[:, None]
    gap = gap if extra is None else gap - extra[:, None]
    return torch.where(mask[:, None], gap, float("inf"))


def fit_circles(
    centers: Tensor, radii: Tensor, mask: Tensor, first: int, free: Tensor, bound: Tensor, config
) -> tuple[Tensor, Tensor]:
    """Shrink circles ``first``.. K-1 in turn so each keeps ``config.free_margin`` to the ``free`` points
    (B, F, d), ``config.gap`` to the active circles before it and stays within ``bound`` (B, K) (the room
    walls or floor leave); drop those below ``config.extra_radius[0]``. Returns new radii (B, K), mask (B, K).
    No narrow passages or sharp wedges between random circles (traps are the scenes' purpose, not dead ends)."""
    radii, mask = radii.clone(), mask.clone()
    for k in range(first, centers.shape[1]):
        ck = centers[:, k : k + 1]  # (B, 1, d)
        others = torch.linalg.vector_norm(centers[:, :k] - ck, dim=-1) - radii[:, :k] - config.gap  # (B, k)
        others = torch.where(mask[:, :k], others, torch.full_like(others, float("inf"))).amin(-1)
        clear = torch.linalg.vector_norm(free - ck, dim=-1).amin(-1) - config.free_margin  # (B,)
        r = torch.minimum(torch.minimum(radii[:, k], bound[:, k]), torch.minimum(others, clear))
        keep = mask[:, k] & (r >= config.extra_radius[0])
        radii[:, k], mask[:, k] = torch.where(keep, r, radii[:, k]), keep
    return radii, mask


def make_config(config_class: type[TaskConfig], overrides: dict) -> TaskConfig:
    """``config_class()`` with ``overrides``; an unknown name raises a TypeError listing the valid ones."""
    valid = [f.name for f in dataclasses.fields(config_class)]
    unknown = sorted(set(overrides) - set(valid))
    if unknown:
        raise TypeError(f"unknown config argument(s) {unknown}; valid: {sorted(valid)}")
    return config_class(**overrides)


class FabricTask:
    """A batched goal-reaching task on a fabric that is fixed by the task; the agent sets its forcing potential.

    Subclasses set ``config_class``, ``num_obstacles`` (K), ``draws`` (uniform numbers per reset) and
    implement ``setup`` (which sets ``n``, the tensors ``lower``/``upper`` (n,) and ``workspace_lo``/
    ``workspace_hi`` (d,), and the float ``max_radius``: the obstacle radius that observes as 1),
    ``build_fabric``, ``end_effector``, ``body_points``, ``floor_heights`` and ``sample``.
    """

    config_class: type[TaskConfig] = TaskConfig
    n: int
    dim: int = 2
    num_obstacles: int
    draws: int

    def __init__(self, action_mode: str = "potential", dtype=torch.float32, device="cpu", **config):
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {list(ACTION_MODES)}; got {action_mode!r}")
        if dtype not in (torch.float32, torch.float64):
            raise TypeError(f"dtype must be torch.float32 or torch.float64; got {dtype}")
        self.action_mode, self.dtype, self.device = action_mode, dtype, torch.device(device)
        self.config = make_config(self.config_class, config)
        self.safety = Safety()
        self.setup()
        self.fabric = self.build_fabric().to(dtype=dtype, device=self.device)

    # robot and scene (subclasses) ------------------------------------------------------------------
    def setup(self) -> None:
        """Build the robot's maps and constant tensors (``lower``, ``upper``, ``workspace_lo/hi``, ...) from
        ``self.config`` in ``self.dtype`` on ``self.device``; runs before ``build_fabric``."""
        raise NotImplementedError

    def build_fabric(self) -> tf.Fabric:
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

    def sample(self, u: Tensor) -> tuple[Tensor, Scene]:
        """Start configurations q0 (B, n) and scenes from uniform numbers u (B, draws)."""
        raise NotImplementedError

    def skeleton(self, q: Tensor) -> Tensor:
        """Points (B, J, d) drawn as the robot's polyline by ``render``; default: the body points."""
        return self.body_points(q)

    def render_boundaries(self) -> list[tuple[str, object]]:
        """What ``render`` draws besides obstacles: ("box", ((x0, y0), (x1, y1))) and/or ("floor", height)."""
        return []

    # spaces --------------------------------------------------------------------------------------
    @property
    def action_dim(self) -> int:
        return self.dim if self.action_mode == "potential" else self.n

    @property
    def obs_dim(self) -> int:
        return 2 * self.n + 3 * self.dim + self.num_obstacles * (self.dim + 2)

    # the pure core -------------------------------------------------------------------------------
    def reset(self, keys: Tensor, options: dict | None = None) -> tuple[State, Tensor]:
        """Initial states and observations (B, obs_dim) of the episodes with keys (B,) int64.

        ``options`` fixes parts of the scene for every reset env: ``goal`` (d,) or (B, d), ``centers``
        (K', d) or (B, K', d) with ``radii`` (K',) or (B, K') (K' <= K; replaces all obstacles) and ``q``
        (n,) or (B, n) (start configuration). Raises ValueError for a start that is not collision free.
        """
        q, scene = self.sample(uniform(keys, self.draws, self.dtype, self.device))
        if options:
            q, scene = self._apply_options(q, scene, dict(options))
        margin, clearance = self.limit_margin(q), self.clearance(q, scene)
        if not bool(((margin > 0) & (clearance > 0)).all()):
            bad = torch.nonzero((margin <= 0) | (clearance <= 0)).flatten()[:8].tolist()
            raise ValueError(f"start state outside the limits or inside an obstacle/floor at batch entries {bad}")
        zeros = torch.zeros_like(q)
        state = State(q, zeros, scene, torch.zeros(q.shape[0], dtype=torch.int64, device=self.device))
        return state, self.observe(state)

    def step(self, state: State, action: Tensor) -> tuple[State, Tensor, Tensor, Tensor, dict]:
        """One env step of B envs; ``action`` (B, A) (checked: see ``check_action``).

        Returns the new state, observations (B, obs_dim), rewards (B,), terminations (B,) bool and
        info: a dict of (B, ...) tensors (see the env docstrings).
        """
        a, clipped = self.check_action(action, state.q.shape[0])
        return self.advance(state, a, clipped)[:5]

    def advance(self, state: State, a: Tensor, clipped: Tensor, fast: bool = False) -> tuple:
        """``step`` after the action check: a (B, A) in [-1, 1], clipped (B,) bool. Returns ``step``'s five values
        and whether every row took each substep whole (B,) bool.

        Each substep is a safe step (``torchfabrics.integrate.safe_step``: barrier distances stay positive, energy
        does not rise; rows near a boundary substep further, info ``"substeps"``, ``"stalled"``). ``fast=True``
        takes every substep whole without retrying (pure tensor code, what the compiled step runs): its result
        equals the safe step's exactly where the returned flag is True."""
        cfg, scene, q, qd = self.config, state.scene, state.q, state.qd
        spheres = Spheres(scene.centers, scene.radii, scene.mask)
        B = q.shape[0]
        substeps = torch.zeros(B, dtype=torch.int64, device=q.device)
        rejected = torch.zeros_like(substeps)
        stalled = torch.zeros(B, dtype=torch.bool, device=q.device)
        whole = torch.ones(B, dtype=torch.bool, device=q.device)
        whole_step = torch.full((B,), cfg.dt, dtype=q.dtype, device=q.device)  # the fast path's h per row
        if self.action_mode == "potential":
            target = scene.goal + cfg.target_scale * a
            target = torch.maximum(torch.minimum(target, self.workspace_hi), self.workspace_lo)
            inputs = {"goal": target, "obstacles": spheres}
            first = evaluate(self.fabric, q, qd, inputs)
            energy = first.energy  # He + psi at the step's start state
        else:
            target, inputs, qdd = scene.goal, {}, cfg.accel_scale * a
            energy = 0.5 * (qd * qd).sum(-1)
        clearance = margin = None  # the start state was measured by the previous step (or reset)
        for k in range(cfg.substeps):
            if self.action_mode != "potential":
                q, qd = INTEGRATORS[cfg.method](lambda *_: qdd, q, qd, cfg.dt, {}, qdd)
                substeps = substeps + 1
            elif fast:
                q, qd, first, ok = propose(self.fabric, q, qd, whole_step, cfg.method, first, inputs, self.safety)
                whole, substeps = whole & ok, substeps + 1
            else:
                q, qd, first, report = safe_step(self.fabric, q, qd, cfg.dt, cfg.method, self.safety, first, **inputs)
                substeps, stalled = substeps + report.substeps, stalled | report.stalled
                rejected = rejected + report.rejected
                whole = whole & (report.substeps == 1) & (report.rejected == 0)
            points, ee = self.kinematics(q) if k == cfg.substeps - 1 else (self.body_points(q), None)
            c, m = self.clearance(q, scene, points), self.limit_margin(q)
            clearance = c if clearance is None else torch.minimum(clearance, c)
            margin = m if margin is None else torch.minimum(margin, m)
        distance = self._distance(q, scene, ee)
        hold = torch.where(distance < cfg.success_radius, state.hold + 1, torch.zeros_like(state.hold))
        success = hold >= cfg.hold_steps
        collision, limit_violation = clearance <= 0, margin <= 0
        violation = collision | limit_violation
        reward = (
            -distance / self.diagonal + cfg.success_bonus * success - cfg.collision_penalty * violation
        )  # (B,), in [-1 - penalty, bonus]
        new = State(q, qd, scene, hold)
        info = {
            "q": q,
            "qd": qd,
            "success": success,
            "collision": collision,
            "joint_limit_violation": limit_violation,
            "min_clearance": clearance,
            "limit_margin": margin,
            "energy": energy,
            "distance": distance,
            "target": target,
            "action_clipped": clipped,
            "substeps": substeps,
            "rejected": rejected,
            "stalled": stalled,
        }
        return new, self.observe(new, ee), reward, success | violation, info, whole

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
    def observe(self, state: State, ee: Tensor | None = None) -> Tensor:
        """Observations (B, obs_dim) in [-1, 1] (layout in the env docstrings); ``ee``: the end effector if known."""
        q, scene = state.q, state.scene
        mid, half = 0.5 * (self.workspace_hi + self.workspace_lo), 0.5 * (self.workspace_hi - self.workspace_lo)
        ee, goal = self.end_effector(q) if ee is None else ee, scene.goal
        mask = scene.mask.to(q.dtype)
        radius = (scene.radii / self.max_radius)[..., None]
        obstacles = torch.cat([(scene.centers - mid) / half, radius, torch.ones_like(radius)], -1)
        obstacles = obstacles * mask[..., None]  # (B, K, d + 2): zeros in empty slots
        parts = [
            2 * (q - self.lower) / (self.upper - self.lower) - 1,
            torch.tanh(state.qd / self.config.speed_scale),
            (ee - mid) / half,
            (goal - mid) / half,
            (goal - ee) / (2 * half),
            obstacles.flatten(1),
        ]
        return torch.cat(parts, -1).clamp(-1.0, 1.0)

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

    @property
    def diagonal(self) -> float:
        """Length of the workspace box's diagonal (m): the reward's distance scale."""
        return float(torch.sqrt(((self.workspace_hi - self.workspace_lo) ** 2).sum()))

    def _distance(self, q: Tensor, scene: Scene, ee: Tensor | None = None) -> Tensor:
        diff = (self.end_effector(q) if ee is None else ee) - scene.goal
        return torch.sqrt((diff * diff).sum(-1))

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
