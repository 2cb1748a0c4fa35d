"""RL-Steer (paper, "POLAMP"): roll the learned policy from a tree state towards a target
state against the obstacles' known poses ``Obs(t + k dt)``.

Planning calls the steer thousands of times, a few candidates at a time, so one call steers
a whole batch in compiled code: the observation, collision and car kernels are the batched
env's own (so a rollout here is exactly an episode of the env, started at a later time), and
the policy's MLP runs inside the same loop from weights copied out of the SB3 checkpoint.

The one rollout loop, ``_rollout_batch``, serves every steer: it asks its controller for the
step's controls by an integer kind (``planners.controllers``: the policy, a stop-and-stand hold,
the baselines' ExpStab and DWA laws with their parameter array), then drives, checks collisions
and tests the target the same way for all of them (``ControllerSteer``, the base of ``RLSteer``,
``ExpStabSteer`` and ``DWASteer``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np
from numba.typed import List

from planners import controllers, safety as safety_filter
from planners.problem import PlanningError, Problem
from polamp_env import core
from polamp_env.config import FEATURES
from scenarios.tolerance import PLAN_TOLERANCE, GoalTolerance

# outcome codes of one rollout
REACHED, COLLISION, TIMEOUT, HORIZON = 0, 1, 2, 3
OUTCOMES = ("reached", "collision", "timeout", "horizon")
_ACTIVATIONS = {"Tanh": 0, "ReLU": 1}


class PolicyNet:
    """The deterministic action of an SB3 ``MlpPolicy`` as plain arrays: PPO's Gaussian mean, or
    DDPG's actor (an MLP ending in tanh; the paper's RL-RRT steers with it). ``algo`` says which.

    ``act(obs)`` equals ``model.predict(obs, deterministic=True)`` (the tests hold it to 1e-5);
    the steer runs the same layers inside its compiled loop.
    """

    def __init__(self, model) -> None:
        import torch.nn as nn
        from stable_baselines3.common.torch_layers import FlattenExtractor

        from agents.policy import algo_of

        self.algo = algo_of(model)
        if self.algo is None:
            raise PlanningError(f"RL-Steer runs SB3 PPO and DDPG policies, not {type(model).__name__}")
        policy = model.policy
        if self.algo == "ddpg":
            actor = policy.actor
            extractor, layers = actor.features_extractor, list(actor.mu)
            # predict() maps the actor's [-1, 1] to the action space; the steer's actions are [-1, 1]
            space = model.action_space
            if not (np.allclose(space.low, -1.0) and np.allclose(space.high, 1.0)):
                raise PlanningError(f"RL-Steer needs a DDPG policy acting in [-1, 1], this one acts in {space}")
        else:
            extractor = getattr(policy, "pi_features_extractor", policy.features_extractor)
            if getattr(policy, "squash_output", False):
                raise PlanningError("RL-Steer needs a Gaussian PPO policy without squashed output")
            layers = [m for m in policy.mlp_extractor.policy_net] + [policy.action_net]
        if not isinstance(extractor, FlattenExtractor):
            raise PlanningError("RL-Steer needs an MlpPolicy (flat observation); this checkpoint has "
                                f"{type(extractor).__name__}")
        weights, biases, activations = [], [], []
        for module in layers:
            if isinstance(module, nn.Linear):
                weights.append(module.weight.detach().double().numpy().copy())
                biases.append(module.bias.detach().double().numpy().copy())
                activations.append(-1)  # identity unless an activation module follows
            elif type(module).__name__ in _ACTIVATIONS and activations:
                activations[-1] = _ACTIVATIONS[type(module).__name__]
            else:
                raise PlanningError(f"RL-Steer cannot run a policy layer {type(module).__name__} "
                                    f"(supported: Linear, {', '.join(_ACTIVATIONS)})")
        self.weights, self.biases = List(weights), List(biases)
        self.activations = np.array(activations, dtype=np.int64)
        self.n_inputs = weights[0].shape[1]
        self.n_actions = weights[-1].shape[0]
        self.observation_space, self.action_space = model.observation_space, model.action_space
        from agents.policy import trained_env_config

        self.env_config = trained_env_config(model)  # the env it was trained in, where its checkpoint says

    @functools.cached_property
    def trained_env(self) -> dict:
        """The env options it was trained with (``agents.policy.trained_env``), worked out once."""
        from agents.policy import CheckpointError, trained_env

        try:
            return trained_env(self.env_config, self.observation_space, self.action_space)
        except CheckpointError as exc:
            raise PlanningError(str(exc)) from exc

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions ``(n, 2)`` in [-1, 1] for observations ``(n, n_inputs)``."""
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float32))
        out = np.empty((len(obs), self.n_actions))
        for i in range(len(obs)):
            _forward(obs[i].astype(np.float64), self.weights, self.biases, self.activations, out[i])
        return out


@numba.njit(cache=True, fastmath=True)  # fastmath lets the dot products vectorise (3x)
def _forward(x, weights, biases, activations, out):
    h = x
    for layer in range(len(weights)):
        w, b = weights[layer], biases[layer]
        y = np.empty(w.shape[0])
        for r in range(w.shape[0]):
            acc = 0.0
            for c in range(w.shape[1]):
                acc += w[r, c] * h[c]
            acc += b[r]
            if activations[layer] == 0:
                acc = math.tanh(acc)
            elif activations[layer] == 1:
                acc = max(acc, 0.0)
            y[r] = acc
        h = y
    for k in range(out.shape[0]):
        out[k] = min(max(h[k], -1.0), 1.0)


@numba.njit(cache=True)
def _rollout_batch(kind, params, starts, first_steps, targets, max_steps, n_inputs, weights, biases, activations,
                   packed, npc_centers, p, spec, tolerance, safety, states, controls, lengths, outcomes):
    """Roll every candidate out under controller ``kind`` (``planners.controllers``: the policy,
    a hold, or a classical law with its ``params``); ``states[i, :lengths[i] + 1]`` and
    ``controls[i, :lengths[i]]``. After every step the car is checked against the boxes, the
    border and every NPC at its pose of that step, then (except for a hold, which "reaches"
    the end of its ``max_steps``) against the target within ``tolerance``."""
    n_npcs = npc_centers.shape[1]
    last_step = npc_centers.shape[0] - 1
    obs32 = np.empty(n_inputs, dtype=np.float32)
    obs = np.empty(n_inputs)
    action = np.empty(2)
    car = np.empty(core.RECT)
    new, wanted = np.empty((1, 5)), np.empty((1, 2))
    control = np.zeros(2)
    last = np.zeros(spec.offsets.shape[0])
    ws = safety_filter.workspace(n_npcs)
    for i in range(starts.shape[0]):
        state = starts[i].copy()
        state[3] = min(max(state[3], p[core.V_MIN]), p[core.V_MAX])
        states[i, 0] = state
        control[0], control[1] = 0.0, 0.0
        heading0 = state[2]
        outcomes[i], lengths[i] = REACHED if kind == controllers.HOLD else TIMEOUT, max_steps
        for k in range(max_steps):
            now = first_steps[i] + k
            if now + 1 > last_step:
                outcomes[i], lengths[i] = HORIZON, k
                break
            if kind == controllers.POLICY:
                core.observe(state, targets[i], heading0, control, packed, 0, npc_centers, now, n_npcs, p, spec,
                             obs32, last, k == 0)
                for m in range(n_inputs):
                    obs[m] = obs32[m]
                _forward(obs, weights, biases, activations, action)
                control[0], control[1] = action[0] * p[core.A_MAX], action[1] * p[core.OMEGA_MAX]
                if safety > 0:  # the policy proposes; the cars' known futures may overrule it
                    safety_filter.filter_control(state, control, now, safety, p, packed, npc_centers, n_npcs, ws)
            else:
                controllers.control(kind, params, state, targets[i], tolerance, now, packed, npc_centers, p, control)
            hit = core.drive(state, control[:1], control[1:], p, packed, 0, npc_centers[now + 1], n_npcs, new,
                             wanted, car)
            state = new[0].copy()
            states[i, k + 1] = state
            controls[i, k, 0], controls[i, k, 1] = control[0], control[1]
            if hit:
                outcomes[i], lengths[i] = COLLISION, k + 1
                break
            if kind != controllers.HOLD and core.goal_reached(state, targets[i], tolerance):
                outcomes[i], lengths[i] = REACHED, k + 1
                break


@dataclass
class Segment:
    """One rollout: ``states`` (n + 1, 5) from the start state, ``controls`` (n, 2) between them,
    starting at step ``first_step`` of the plan's clock."""

    states: np.ndarray
    controls: np.ndarray
    first_step: int
    outcome: str

    @property
    def reached(self) -> bool:
        return self.outcome == "reached"

    @property
    def last_step(self) -> int:
        return self.first_step + len(self.controls)

    @property
    def end(self) -> np.ndarray:
        return self.states[-1]


class ControllerSteer:
    """Steer batches of (start state, start step, target) on ``problem``'s map with controller
    ``kind`` of ``planners.controllers`` and its ``params``: the base of RL-Steer and of the
    baselines' classical steers, which all run the one rollout loop ``_rollout_batch``.

    A rollout succeeds when the car comes within ``tolerance`` (m, rad) of the target with no
    collision (static boxes, the border, every NPC at its pose of that step), and fails on a
    collision, after ``max_steps`` steps, or at the end of the NPC horizon.
    """

    def __init__(self, problem: Problem, tolerance: tuple[float, float], max_steps: int | None, kind: int,
                 params: np.ndarray) -> None:
        if not (tolerance[0] > 0 and tolerance[1] > 0):
            raise PlanningError(f"steer tolerance must be positive, got {tolerance}")
        self.problem, self.kind = problem, kind
        self.params = np.ascontiguousarray(params, dtype=np.float64)
        self.tolerance = np.array(tolerance, dtype=np.float64)
        self.max_steps = int(max_steps if max_steps is not None else problem.env_config["max_steps"])
        self.rollouts = 0  # how many candidates were steered, for the planners' statistics
        self.safety = 0  # the safety filter's horizon in steps (RL-Steer's setting; 0: off)

    def _net(self) -> tuple:
        """The policy's input size and layers for the loop (a classical controller has none)."""
        return _no_net()

    def steer(self, starts: np.ndarray, first_steps: np.ndarray, targets: np.ndarray,
              tolerance: tuple[float, ...] | None = None, max_steps: int | None = None) -> list[Segment]:
        """One batch: ``starts`` and ``targets`` (n, 5), ``first_steps`` (n,) ints; ``tolerance``
        and ``max_steps`` override the steer's own for this batch. A tolerance is (m, rad): any
        speed, or (m, rad, m/s): the car must also be within that of the target's speed."""
        tol = GoalTolerance.of(self.tolerance if tolerance is None else tolerance).array()
        limit = self.max_steps if max_steps is None else int(max_steps)
        segments = self._roll(self.kind, self._net(), starts, first_steps, targets, limit, tol)
        self.rollouts += len(segments)
        return segments

    def hold(self, starts: np.ndarray, first_steps: np.ndarray, seconds: float) -> list[Segment]:
        """Stop and wait ``seconds`` from each start (braking, then standing), checked against the
        moving cars like a steer; "reached" means nothing hit the car."""
        steps = max(int(round(seconds / self.problem.dt)), 1)
        return self._roll(controllers.HOLD, _no_net(), starts, first_steps, starts, steps, np.zeros(3))

    def _roll(self, kind: int, net: tuple, starts, first_steps, targets, limit: int, tol: np.ndarray) -> list[Segment]:
        starts = np.ascontiguousarray(starts, dtype=np.float64).reshape(-1, 5)
        targets = np.ascontiguousarray(targets, dtype=np.float64).reshape(-1, 5)
        first_steps = np.asarray(first_steps, dtype=np.int64).reshape(-1)
        n = len(starts)
        if n == 0:
            return []
        pr = self.problem
        states = np.empty((n, limit + 1, 5))
        controls = np.empty((n, limit, 2))
        lengths = np.empty(n, dtype=np.int64)
        outcomes = np.empty(n, dtype=np.int64)
        safety = self.safety if kind == controllers.POLICY else 0
        _rollout_batch(kind, self.params, starts, first_steps, targets, limit, *net, pr.packed, pr.npc_centers,
                       pr.params, pr.obs_spec, tol, safety, states, controls, lengths, outcomes)
        return [Segment(states[i, :lengths[i] + 1].copy(), controls[i, :lengths[i]].copy(), int(first_steps[i]),
                        OUTCOMES[outcomes[i]]) for i in range(n)]


_NO_NET: list[tuple] = []


def _no_net() -> tuple:
    """A policy-less loop's (input size, layers): one dummy layer, for numba's types."""
    if not _NO_NET:
        _NO_NET.append((0, List([np.zeros((1, 1))]), List([np.zeros(1)]), np.zeros(1, dtype=np.int64)))
    return _NO_NET[0]


def gear_mismatch(policy_reverses: bool, problem_reverses: bool) -> str | None:
    """What is wrong when a policy trained for one gear steers a problem of the other, or None.
    The observation's speed bound differs between them, so such a policy would steer blind."""
    if policy_reverses and not problem_reverses:
        return ("the policy was trained with reverse gear (reverse: True) and this problem drives forward only: "
                "plan with config={'reverse': True} (polamp plan --reverse)")
    if problem_reverses and not policy_reverses:
        return ("this problem allows reverse gear (reverse: True) and the policy was trained forward-only: plan "
                "with a reverse-trained policy (docs/training/reverse.md), or without reverse")
    return None


class RLSteer(ControllerSteer):
    """RL-Steer: the rollouts driven by the learned ``policy`` (its MLP inside the loop);
    ``safety_horizon`` > 0 s puts the safety filter between the policy and the car."""

    def __init__(self, policy: PolicyNet, problem: Problem, tolerance: tuple[float, float] = PLAN_TOLERANCE.pair,
                 max_steps: int | None = None, safety_horizon: float = 0.0) -> None:
        ours, theirs = problem.observation_space, policy.observation_space
        if policy.n_inputs != ours.shape[0]:
            raise PlanningError(f"the policy takes {policy.n_inputs} observations, the env gives {ours.shape[0]}")
        if policy.n_actions != 2:
            raise PlanningError(f"the policy gives {policy.n_actions} actions; RL-Steer needs 2 (a, omega)")
        v_index = len(problem.obs_spec.offsets) + FEATURES.index("v")
        if not (np.allclose(ours.low, theirs.low) and np.allclose(ours.high, theirs.high)):
            raise PlanningError(gear_mismatch(float(theirs.low[v_index]) < 0, float(ours.low[v_index]) < 0)
                                or "the policy's observation bounds differ from the env's")
        super().__init__(problem, tolerance, max_steps, controllers.POLICY, np.zeros(0))
        self.policy = policy
        # > 0: each policy step is checked against the cars' known futures (``planners.safety``)
        self.safety = safety_filter.horizon_steps(safety_horizon, problem.dt)

    def _net(self) -> tuple:
        net = self.policy
        return net.n_inputs, net.weights, net.biases, net.activations


class ExpStabSteer(ControllerSteer):
    """Steer with Astolfi's exponential stabilisation (``controllers.exp_stab``), blind to every
    obstacle: its rollouts are checked for collisions exactly like RL-Steer's. ``gains``:
    (k_rho 1/s, k_alpha 1/s, k_beta 1/s)."""

    def __init__(self, problem: Problem, gains: tuple[float, float, float],
                 tolerance: tuple[float, float] = PLAN_TOLERANCE.pair, max_steps: int | None = None) -> None:
        super().__init__(problem, tolerance, max_steps, controllers.EXP_STAB, np.array(gains, dtype=np.float64))


class DWASteer(ControllerSteer):
    """Steer with the Dynamic Window Approach (``controllers.dwa``): every step, ``n_steering``
    steering angles times ``accelerations`` (m/s^2) driven ``horizon`` s against the boxes and
    the moving cars' known poses, ``margin`` m of clearance wanted, scored with ``weights``
    (heading, clearance, speed, progress). DWA does not aim at the target's orientation, so
    its default tolerance takes any heading (success on position only)."""

    def __init__(self, problem: Problem, horizon: float, n_steering: int, accelerations: tuple[float, ...],
                 margin: float, weights: tuple[float, float, float, float],
                 tolerance: tuple[float, float] = (PLAN_TOLERANCE.distance, math.pi),
                 max_steps: int | None = None) -> None:
        head = np.zeros(controllers.DWA_FIELDS)
        head[controllers.DWA_STEPS] = max(int(round(horizon / problem.dt)), 1)
        head[controllers.DWA_MARGIN] = margin
        head[controllers.DWA_W_HEADING:controllers.DWA_W_PROGRESS + 1] = weights
        head[controllers.DWA_NPC_SPEED] = problem.npc_speed
        head[controllers.DWA_N_STEERING], head[controllers.DWA_N_ACCEL] = n_steering, len(accelerations)
        super().__init__(problem, tolerance, max_steps, controllers.DWA,
                         np.concatenate([head, np.asarray(accelerations, dtype=np.float64)]))
