"""Where an imitator falls (chapter 7): why a hopping episode ended, and how far it strayed.

A Hopper-v5 episode ends early when the robot is no longer *healthy*
(gymnasium's ``Hopper-v5``): its torso below a height, tilted past an angle,
or a joint angle or velocity out of a range.  The reward pays 1 for every
healthy step, so an imitator's return is mostly how long it stays up, and
the question after a low return is which of those conditions ended the
episode and when.

:func:`play_until_it_ends` plays one episode and names the condition that
ended it, read from the environment's own ranges, not copied from its
source.  :func:`distance_to_demonstration` measures, step by step, how far a
visited state is from the nearest state of the demonstration, in units of
the demonstration's own spread per coordinate: a policy trained on the
demonstration's states alone (the paper's GAN, BC) has no reason to act well
once that distance grows.  :func:`pendulum_degrees` reads how far a
pendulum is from upright.
"""

from dataclasses import dataclass

import numpy as np

from oneshot.demos import Demonstration, play_episode
from oneshot.envs import make_env
from oneshot.errors import OneshotError
from oneshot.policies import Policy


def pendulum_degrees(observations: np.ndarray) -> np.ndarray:
    """The signed angle from upright, in degrees, of Pendulum observations (cos, sin, speed).

    One observation or an array of them; 0 is upright, ±180 hanging down.  The
    book's one reading of the angle a Pendulum observation encodes (chapters 2
    and 6 quote it; chapter 1 derives it in the open).
    """
    observations = np.asarray(observations)
    return np.degrees(np.arctan2(observations[..., 1], observations[..., 0]))


TIME_LIMIT = "time limit"
"""The ending of an episode that was never unhealthy."""


@dataclass(frozen=True)
class Ending:
    """One episode: its states s_0..s_T (the last one after the final step), its return and
    what ended it (:data:`TIME_LIMIT` or the first unhealthy condition that held)."""

    seed: int
    observations: np.ndarray
    total_return: float
    reason: str

    @property
    def steps(self) -> int:
        return len(self.observations) - 1


def unhealthy_reasons(env) -> list[str]:
    """The health conditions of a Hopper that fail in ``env``'s current state, as words."""
    hopper = env.unwrapped
    ranges = ("_healthy_z_range", "_healthy_angle_range", "_healthy_state_range")
    if not all(hasattr(hopper, name) for name in ranges):
        raise OneshotError(f"{env.spec.id} has no hopper's health conditions")
    z, angle = hopper.data.qpos[1:3]
    low_z, high_z = hopper._healthy_z_range
    low_angle, high_angle = hopper._healthy_angle_range
    low_state, high_state = hopper._healthy_state_range
    joints = hopper.state_vector()[2:]
    failed = []
    if not low_z < z < high_z:
        failed.append(f"torso height outside ({low_z:g}, {high_z:g}) m")
    if not low_angle < angle < high_angle:
        failed.append(f"torso angle outside ({low_angle:g}, {high_angle:g}) rad")
    if not np.all((low_state < joints) & (joints < high_state)):
        failed.append(f"a joint angle or velocity outside ({low_state:g}, {high_state:g})")
    return failed


def play_until_it_ends(env_id: str, policy: Policy, seed: int) -> Ending:
    """Play ``policy`` from ``reset(seed=seed)`` on a Hopper and say what ended the episode.

    The episode is ``oneshot.demos.play_episode``'s; where more than one
    condition fails at the last step, the first of height, angle and range is
    named.
    """
    env = make_env(env_id, seed=seed)
    end: list = []

    def ended(last: np.ndarray, terminated: bool) -> None:
        end.extend([last, unhealthy_reasons(env)[0] if terminated else TIME_LIMIT])

    states, _, rewards, _ = zip(*play_episode(env, policy, seed, at_end=ended), strict=True)
    env.close()
    last, reason = end
    return Ending(seed, np.asarray([*states, last], dtype=np.float32), sum(rewards, 0.0), reason)


def distance_to_demonstration(observations: np.ndarray, demo: Demonstration) -> np.ndarray:
    """Per visited state, the Euclidean distance to the demonstration's nearest state, each
    coordinate divided by its standard deviation over the demonstration (chapters 4 and 7).

    1 is one standard deviation of the demonstration in one coordinate; the
    demonstration's own states are at distance 0.
    """
    scale = demo.observations.std(axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    visited = np.asarray(observations) / scale
    reference = demo.observations / scale
    squared = ((visited[:, None, :] - reference[None, :, :]) ** 2).sum(axis=-1)
    return np.sqrt(squared.min(axis=1))
