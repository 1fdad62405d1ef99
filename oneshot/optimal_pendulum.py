"""How well any policy can do on Pendulum: dynamic programming on a grid (chapter 2).

Pendulum-v1's state is two numbers, the angle theta and the angular velocity,
and its dynamics are known, so its best 200-step return can be computed
rather than learned.  :func:`value_table` runs the finite-horizon Bellman
backup

    V_h(s) = max_u [ r(s, u) + V_{h-1}(f(s, u)) ],   V_0 = 0,                  (eq. 2.6)

on a grid of angles, velocities and torques, reading V_{h-1} between grid
points by bilinear interpolation; f and r are gymnasium's own step
(:func:`pendulum_step`).  :class:`GreedyPolicy` then acts in the real,
continuous environment by one step of look-ahead on V_{H-1}.  Its mean return
over the evaluation episodes is a near-optimal reference for the TRPO expert:
no policy scores much above it, and the grid's resolution is the "near".
"""

from dataclasses import dataclass

import numpy as np

G, MASS, LENGTH, DT = 10.0, 1.0, 1.0, 0.05
MAX_SPEED, MAX_TORQUE = 8.0, 2.0
HORIZON = 200
"""Pendulum-v1's episode length (its TimeLimit)."""


def pendulum_step(theta: np.ndarray, speed: np.ndarray, torque: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gymnasium's Pendulum-v1 step, for arrays: the next angle, velocity and the reward."""
    torque = np.clip(torque, -MAX_TORQUE, MAX_TORQUE)
    upright = (theta + np.pi) % (2 * np.pi) - np.pi
    reward = -(upright**2 + 0.1 * speed**2 + 0.001 * torque**2)
    speed = speed + (3 * G / (2 * LENGTH) * np.sin(theta) + 3.0 / (MASS * LENGTH**2) * torque) * DT
    speed = np.clip(speed, -MAX_SPEED, MAX_SPEED)
    return theta + speed * DT, speed, reward


@dataclass(frozen=True)
class ValueTable:
    """V_H on the grid: ``values[i, j]`` at ``angles[i]``, ``speeds[j]``; and the torques."""

    angles: np.ndarray
    speeds: np.ndarray
    torques: np.ndarray
    values: np.ndarray
    horizon: int

    def __call__(self, theta: np.ndarray, speed: np.ndarray) -> np.ndarray:
        """V between grid points: bilinear in (angle, velocity), the angle wrapped."""
        return interpolate(self.values, self.cells(theta, speed))

    def cells(self, theta: np.ndarray, speed: np.ndarray) -> tuple[np.ndarray, ...]:
        """Where each (theta, speed) falls: the lower grid indices and the weights in the cell."""
        return (*_cell((theta + np.pi) % (2 * np.pi) - np.pi, self.angles),
                *_cell(speed, self.speeds))


def interpolate(values: np.ndarray, cells: tuple[np.ndarray, ...]) -> np.ndarray:
    """Bilinear interpolation of a grid of values at the points ``cells`` locates."""
    rows, down, cols, across = cells
    return ((1 - down) * ((1 - across) * values[rows, cols] + across * values[rows, cols + 1])
            + down * ((1 - across) * values[rows + 1, cols] + across * values[rows + 1, cols + 1]))


def _cell(x: np.ndarray, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The grid cell holding each x (its lower index) and x's position in it, in [0, 1]."""
    position = np.clip((x - grid[0]) / (grid[1] - grid[0]), 0, len(grid) - 1)
    lower = np.minimum(position.astype(np.int64), len(grid) - 2)
    return lower, position - lower


def value_table(angles: int = 361, speeds: int = 321, torques: int = 41,
                horizon: int = HORIZON - 1) -> ValueTable:
    """V_horizon by ``horizon`` backups of eq. 2.9 on a grid.

    The grid is angles x speeds x torques.  The default, the optimal value
    of 199 steps to go, is what the first action of an episode looks ahead
    to.  Every backup reads all grid states under every torque.
    """
    angle_grid = np.linspace(-np.pi, np.pi, angles)
    speed_grid = np.linspace(-MAX_SPEED, MAX_SPEED, speeds)
    torque_grid = np.linspace(-MAX_TORQUE, MAX_TORQUE, torques)
    theta, speed, torque = np.meshgrid(angle_grid, speed_grid, torque_grid,
                                       indexing="ij")
    next_theta, next_speed, reward = pendulum_step(theta, speed, torque)
    values = np.zeros((angles, speeds))
    # every backup reads V at the same points: locate them once
    grid = ValueTable(angle_grid, speed_grid, torque_grid, values, 0)
    cells = grid.cells(next_theta, next_speed)
    for _ in range(horizon):
        values = (reward + interpolate(values, cells)).max(axis=-1)
    return ValueTable(angle_grid, speed_grid, torque_grid, values, horizon)


class GreedyPolicy:
    """The torque that maximises r(s, u) + V(f(s, u)), for Pendulum observations.

    A batched numpy policy (``oneshot.policies``): observations (N, 3) of
    cos theta, sin theta and the velocity, actions (N, 1).
    """

    def __init__(self, table: ValueTable):
        self.table = table

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        observations = np.asarray(observations, dtype=np.float64)
        theta = np.arctan2(observations[:, 1], observations[:, 0])[:, None]
        speed = observations[:, 2][:, None]
        torque = self.table.torques[None, :]
        next_theta, next_speed, reward = pendulum_step(theta, speed, torque)
        best = np.argmax(reward + self.table(next_theta, next_speed), axis=1)
        return self.table.torques[best][:, None].astype(np.float32)
