"""A lookahead shield: the policy flies, and a short search vetoes a yaw rate that cannot end well.

A reactive policy fails by collision, and on the held-out maps nearly every miss is one: a turn started too
late beside an obstacle, or a gap tried that the turning radius (15 m at 1 rad/s) cannot take. The paper's UAV
knows every obstacle, and the transition of eq. (15) is deterministic, so each decision can be checked before
it is flown (shielding, Alshiekh et al., AAAI 2018): the policy's yaw rate is kept when some continuation of
it, one constant yaw rate from ``continuations`` for the next ``horizon - 1`` decisions, stays clear of every
obstacle and bound (or reaches the goal) for ``horizon`` decisions, the swept test of the env itself
(:func:`uav_rl.env.step.swept_events`, patrols where they will be). Otherwise the nearest yaw rate of a fan of
``fan`` over ``[-omega_max, omega_max]`` that passes the same test is flown instead; with none, the policy's.
A decision the policy gets right is flown bit for bit as without the shield.

Each decision of each UAV whose episode is running costs ``continuations`` rollouts; only the few whose yaw rate
fails the test cost ``fan x continuations`` more. Ties between two passing yaw rates go to the lower (rightward)
one. The lookahead rollouts ignore the step limit: in the last decisions before a timeout a rate can be vetoed that the env
would not have punished.

:class:`Refiner` uses the same rollouts as a local planner over the policy (``refine=true``): it flies the rate
whose safe continuation ends nearest the goal on a geodesic field, unless the policy's own is within a slack of it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Categorical, Composite
from torchrl.envs import Transform

from uav_rl.env import fields
from uav_rl.env.config import EnvConfig, GeodesicConfig
from uav_rl.env.disturbance import MEASURED_DRIFT
from uav_rl.env.dynamics import integrate
from uav_rl.env.fields import GeodesicField
from uav_rl.env.known_map import planning_world
from uav_rl.env.moving import MovingTensors
from uav_rl.env.step import StepParams, World, swept_events

SHIELDED_KEY = "shielded"  # [N, 1] bool: the shield replaced the policy's yaw rate this decision
# The field the refiner plans on over a fixed map, whatever field (if any) the policy observes: 2.5 m cells and a
# light margin, the front at a quarter speed within 2.5 m of an obstacle (docs/studies/refiner-and-distillation.md, "The refiner").
REFINE_FIELD = GeodesicConfig(resolution=2.5, inflation=2.5, inflation_speed=0.25)


def _map_world(world: World, fn: Callable[[torch.Tensor], torch.Tensor]) -> World:
    """``fn`` applied to every tensor of ``world``, the patrols' included."""
    return World(circles=fn(world.circles), rectangles=fn(world.rectangles), bounds=fn(world.bounds),
                 goal=fn(world.goal), goal_radius=fn(world.goal_radius),
                 moving=MovingTensors(*(fn(t) for t in world.moving)))


def _repeat_world(world: World, n: int, repeats: int) -> World:
    """``world`` for ``n * repeats`` rollouts: row i of the batch serves rollouts i * repeats ... (i + 1) * repeats - 1."""
    return _map_world(world, lambda t: t.expand(n, *t.shape[1:]).repeat_interleave(repeats, dim=0))


class Lookaheads(NamedTuple):
    """Where each rollout of :func:`rollouts` ends: ``[N, K, C]`` per candidate and continuation."""

    safe: torch.Tensor  # bool: reached the goal, or flew every decision clear of obstacles and bounds
    arrived: torch.Tensor  # int64: the decision (1 ... horizon) that reached the goal; 0 if none did
    position: torch.Tensor  # [N, K, C, 2] m: where it is after ``record`` decisions (or where it arrived before)


def rollouts(position: torch.Tensor, heading: torch.Tensor, start_time: torch.Tensor, world: World,
             first: torch.Tensor, continuations: torch.Tensor, horizon: int, params: StepParams, *,
             record: int | None = None, drift: torch.Tensor | None = None) -> Lookaheads:
    """Fly each candidate first yaw rate ``first [N, K]`` for one decision, then each constant yaw rate of
    ``continuations [C]`` for ``horizon - 1``, with the env's own swept test.

    ``position [N, 2]``, ``heading [N, 1]``, ``start_time [N, 1]`` s: the UAVs now; ``world``: theirs (as they are:
    grown here by ``params.config.uav_radius``).
    ``record``: the decision after which ``Lookaheads.position`` is taken (default ``horizon``; safety is always
    over all ``horizon``). ``drift [N, 2]``: a wind (m/s) every rollout of a UAV flies in, held over the horizon
    (None: the nominal model, still air).
    """
    record = horizon if record is None else record
    if not 1 <= record <= horizon:
        raise ValueError(f"rollouts(record={record}): must be in [1, horizon={horizon}]")
    config = params.config
    n, k = first.shape
    c = continuations.shape[0]
    count = k * c
    position = position.repeat_interleave(count, dim=0)
    heading = heading.repeat_interleave(count, dim=0)
    time = start_time.repeat_interleave(count, dim=0)
    if drift is not None:
        drift = drift.repeat_interleave(count, dim=0)
    world = _repeat_world(world.grown(config.uav_radius), n, count)  # the obstacles the body meets
    rates = [first.unsqueeze(-1).expand(n, k, c).reshape(-1, 1),
             continuations.expand(n, k, c).reshape(-1, 1)]
    alive = torch.ones_like(heading, dtype=torch.bool)
    arrived = torch.zeros_like(alive)
    arrival = torch.zeros_like(heading, dtype=torch.int64)
    for decision in range(horizon):
        omega = rates[min(decision, 1)]
        new_position, new_heading = integrate(position, heading, omega, speed=config.speed, dt=config.dt,
                                              integrator=config.integrator, drift=drift)
        events = swept_events(position, heading, omega, new_position, time, world, speed=config.speed,
                              substep_times=params.substep_times, chord=config.dt / config.collision_substeps,
                              drift=drift)
        alive &= arrived | ~(events.collision | events.out_of_bounds)
        reached = events.success & alive & ~arrived
        arrival = torch.where(reached, decision + 1, arrival)
        arrived |= reached
        moving = ~arrived | reached  # an arrived rollout stays where it reached the goal
        position = torch.where(moving, new_position, position)
        heading, time = new_heading, time + config.dt
        if decision + 1 == record:
            recorded = position
    return Lookaheads(alive.reshape(n, k, c), arrival.reshape(n, k, c), recorded.reshape(n, k, c, 2))


def viable(position: torch.Tensor, heading: torch.Tensor, start_time: torch.Tensor, world: World,
           first: torch.Tensor, continuations: torch.Tensor, horizon: int, params: StepParams, *,
           drift: torch.Tensor | None = None) -> torch.Tensor:
    """Whether each candidate first yaw rate has a safe continuation: ``[N, K]`` bool for ``first [N, K]``
    (arguments: those of :func:`rollouts`)."""
    return rollouts(position, heading, start_time, world, first, continuations, horizon, params,
                    drift=drift).safe.any(-1)


class Lookahead:
    """The veto itself, for a tensordict that already holds ``action`` (see the module docstring).

    Args:
        config: the env's config (kinematics, collision substeps, ``omega_max``).
        horizon: decisions each rollout flies (4: 60 m at 15 m/s, more than a half turn at 1 rad/s, so a UAV
            heading into a pocket can be shown a way out; 3 misses some, e.g. 2 % of the episodes on one trap map).
        fan: yaw rates tried when the policy's fails, evenly over ``[-omega_max, omega_max]``.
        continuations: constant yaw rates a rollout may continue with, evenly over the same range.
        drift: predict in the wind as the UAV estimates it from its track (the env's ``measured_drift``, with a wind
            or gusts: the mean drift of the decisions flown), held over the horizon, instead of in still air (it
            cannot know the next gust).
    """

    in_keys = ("action", "position", "heading", "step_count", "world")  # (+ the known map's keys on a sensed map)

    def __init__(self, config: EnvConfig, *, horizon: int = 4, fan: int = 9, continuations: int = 5,
                 drift: bool = False) -> None:
        if horizon < 1 or fan < 2 or continuations < 1:
            raise ValueError(f"Shield(horizon={horizon}, fan={fan}, continuations={continuations}): "
                             "needs horizon >= 1, fan >= 2, continuations >= 1")
        self.drift = drift
        self.config, self.horizon = config, horizon
        self.fan_size, self.continuation_count = fan, continuations
        self._constants: dict[torch.device, tuple[StepParams, torch.Tensor, torch.Tensor]] = {}

    def constants(self, device: torch.device) -> tuple[StepParams, torch.Tensor, torch.Tensor]:
        """The env's step constants, the continuation rates and the fan on ``device`` (made once per device)."""
        if device not in self._constants:
            w = self.config.omega_max
            rates = (torch.linspace(-w, w, self.continuation_count, device=device) if self.continuation_count > 1
                     else torch.zeros(1, device=device))  # one continuation: straight on
            fan = torch.linspace(-w, w, self.fan_size, device=device)
            self._constants[device] = (StepParams.of(self.config, device), rates, fan)
        return self._constants[device]

    def measured_drift(self, td: TensorDictBase) -> torch.Tensor | None:
        """The drift the rollouts fly in: ``td``'s ``measured_drift`` with ``drift=True`` (None without: still air,
        or an env with no wind and no gusts)."""
        return td.get(MEASURED_DRIFT, None) if self.drift else None

    def __call__(self, td: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """The yaw rate to fly ``[N, 1]`` and whether it replaced ``td["action"]`` ``[N, 1]`` bool."""
        config = self.config
        action = td.get("action")
        wanted = action.clamp(-config.omega_max, config.omega_max)
        params, rates, fan = self.constants(action.device)
        position, heading = td.get("position"), td.get("heading")
        start_time = td.get("step_count").to(position.dtype) * config.dt
        world = planning_world(td, config, decisions=self.horizon)  # sensed: what it knows
        drift = self.measured_drift(td)
        ok = viable(position, heading, start_time, world, wanted, rates, self.horizon, params, drift=drift).squeeze(-1)
        done = td.get("done", None)
        if done is not None:  # a finished episode's decisions are not flown: nothing to check
            ok |= done.squeeze(-1)
        shielded = torch.zeros_like(ok)
        rows = (~ok).nonzero().squeeze(-1)
        if rows.numel():
            candidates = fan.expand(rows.numel(), -1)
            sub_world = _map_world(world, lambda t: t[rows] if t.shape[0] > 1 else t)
            safe = viable(position[rows], heading[rows], start_time[rows], sub_world, candidates, rates,
                          self.horizon, params, drift=None if drift is None else drift[rows])
            distance = (candidates - wanted[rows]).abs().masked_fill(~safe, torch.inf)
            chosen = candidates.gather(1, distance.argmin(1, keepdim=True))
            fixable = safe.any(1)
            action = action.clone()
            action[rows[fixable]] = chosen[fixable].to(action.dtype)
            shielded[rows[fixable]] = True
        return action, shielded.unsqueeze(-1)


class Refiner(Lookahead):
    """The lookahead as a local planner over the policy (receding-horizon refinement, MPC-style).

    Each decision, the policy's yaw rate and every rate of the fan are flown with each continuation for
    ``horizon + margin`` decisions (the rollouts of :func:`rollouts`); a rollout costs the path it flew to the goal
    if it arrived within ``horizon`` decisions, else ``horizon`` decisions' flight plus the geodesic distance left
    from where it was then (the field, inflation included), and one that hits anything before its last decision
    costs infinity. The rate with the cheapest continuation is flown; the policy's own is kept when it is within
    ``slack`` metres of that. The ``margin`` decisions flown beyond the cost keep the refiner from choosing a rate
    whose safe continuation ends where the next decision has none (it flies closer to obstacles than a policy does);
    where no rate passes, the shield (:class:`Lookahead`) decides.

    Args:
        config: the env's config.
        field: returns the geodesic field of the worlds flown now (``[N|1, X, Y]``, rows as the tensordict's;
            ``uav_rl.flight.refiner_for`` gives a fixed map's marched with :data:`REFINE_FIELD`, or a pool's own).
        horizon, fan, continuations, drift: those of :class:`Lookahead` (``fan``: the candidates besides the
            policy's).
        slack: metres by which another rate must beat the policy's to replace it.
        margin: decisions flown beyond ``horizon`` for the safety test only.
    """

    def __init__(self, config: EnvConfig, field: Callable[[], GeodesicField | None], *, horizon: int = 4,
                 fan: int = 17, continuations: int = 5, slack: float = 3.0, margin: int = 1, drift: bool = False) -> None:
        super().__init__(config, horizon=horizon, fan=fan, continuations=continuations, drift=drift)
        if not slack >= 0 or margin < 0:
            raise ValueError(f"Refiner(slack={slack}, margin={margin}): needs slack >= 0 m and margin >= 0")
        self.field, self.slack, self.margin = field, slack, margin

    def __call__(self, td: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """The yaw rate to fly ``[N, 1]`` and whether it replaced ``td["action"]`` ``[N, 1]`` bool."""
        config = self.config
        field = self.field()
        if field is None:
            raise ValueError("Refiner: the env has no geodesic field to refine on")
        action = td.get("action")
        wanted = action.clamp(-config.omega_max, config.omega_max)
        params, rates, fan = self.constants(action.device)
        n = wanted.shape[0]
        candidates = torch.cat([wanted, fan.expand(n, -1).to(wanted.dtype)], dim=1)  # [N, 1 + F]: the policy's first
        position, heading = td.get("position"), td.get("heading")
        start_time = td.get("step_count").to(position.dtype) * config.dt
        world = planning_world(td, config, decisions=self.horizon + self.margin)
        flown = rollouts(position, heading, start_time, world, candidates, rates, self.horizon + self.margin, params,
                         record=self.horizon, drift=self.measured_drift(td))
        k, c = flown.safe.shape[1:]
        left = fields.sample(field, flown.position.reshape(n, k * c, 2), cap=config.geodesic.cap).reshape(n, k, c)
        step = config.speed * config.dt
        arrived = (flown.arrived > 0) & (flown.arrived <= self.horizon)
        cost = torch.where(arrived, flown.arrived * step, self.horizon * step + left)
        cost = cost.masked_fill(~flown.safe, torch.inf).amin(-1)  # [N, 1 + F]
        best = cost.argmin(1, keepdim=True)
        keep = cost[:, :1] <= cost.gather(1, best) + self.slack  # (all unsafe: inf <= inf, kept)
        done = td.get("done", None)
        if done is not None:  # a finished episode's decisions are not flown: nothing to change
            keep |= done
        refined = torch.where(keep, action, candidates.gather(1, best).to(action.dtype))
        stuck = torch.isinf(cost).all(1, keepdim=True)
        if done is not None:
            stuck &= ~done
        if bool(stuck.any()):  # nothing passes the longer test: the shield's own, over ``horizon`` decisions
            shielded, vetoed = super().__call__(td)
            refined = torch.where(stuck, shielded, refined)
            keep = torch.where(stuck, ~vetoed, keep)
        return refined, ~keep


class Shield(TensorDictModuleBase):
    """``policy`` with a lookahead veto (see the module docstring); writes ``action`` and ``shielded``.

    Args:
        policy: writes ``action`` (the yaw rate) from the env's tensordict.
        config, horizon, fan, continuations, drift: those of :class:`Lookahead`.
    """

    def __init__(self, policy: TensorDictModuleBase, config: EnvConfig, *, horizon: int = 4, fan: int = 9,
                 continuations: int = 5, drift: bool = False, lookahead: Lookahead | None = None) -> None:
        super().__init__()
        self.lookahead = lookahead or Lookahead(config, horizon=horizon, fan=fan, continuations=continuations,
                                                drift=drift)
        self.policy, self.config = policy, config
        self.in_keys = [*policy.in_keys, *Lookahead.in_keys[1:], *([MEASURED_DRIFT] if self.lookahead.drift else [])]
        self.out_keys = [*policy.out_keys, SHIELDED_KEY]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        td = self.policy(td)
        action, shielded = self.lookahead(td)
        td.set("action", action)
        td.set(SHIELDED_KEY, shielded)
        return td


class ShieldedActions(Transform):
    """The shield inside the env, for training: the base env flies the shield's yaw rate, while the tensordict
    the collector keeps holds the policy's own ``action`` (and its log-prob), so PPO learns the policy of an MDP
    whose transition includes the shield (Alshiekh et al. 2018, shielding during learning).

    ``next`` gains ``shielded`` (the base env flew another yaw rate than the policy's), and ``penalty`` is added
    to the reward of each such decision (0: none; < 0 teaches the policy to need the shield less; it is in
    ``reward``, not in ``reward_terms``). Only ``("next", "shielded")`` flags decision t: like every observation
    the flag moves to the root with ``step_mdp``, where it tells about the decision before.
    """

    def __init__(self, config: EnvConfig, *, penalty: float = 0.0, horizon: int = 4, fan: int = 9,
                 continuations: int = 5, drift: bool = False) -> None:
        super().__init__(in_keys=[], out_keys=[])
        self.lookahead = Lookahead(config, horizon=horizon, fan=fan, continuations=continuations, drift=drift)
        self.penalty = penalty

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        # ``tensordict`` is TransformedEnv's shallow copy: the collector's tensordict keeps the policy's action.
        action, shielded = self.lookahead(tensordict)
        tensordict.set("action", action)
        tensordict.set(SHIELDED_KEY, shielded)
        return tensordict

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        shielded = tensordict.get(SHIELDED_KEY)
        next_tensordict.set(SHIELDED_KEY, shielded)
        if self.penalty:
            next_tensordict.set("reward", next_tensordict.get("reward") + self.penalty * shielded)
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        tensordict_reset.set(SHIELDED_KEY, torch.zeros(*tensordict_reset.batch_size, 1, dtype=torch.bool,
                                                      device=tensordict_reset.device))
        return tensordict_reset

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        observation_spec[SHIELDED_KEY] = Categorical(2, (*observation_spec.shape, 1), dtype=torch.bool,
                                                     device=observation_spec.device)
        return observation_spec
