"""A line-by-line transcription of the thesis's Program 2 (stage 1), used only as a test oracle.

It keeps the listing's own formulation (the two-branch forward move through
``cos(deg2rad(a + 90))``, the rotated body polygon and its nose vertex, ``acos`` of the
normalised dot product and ``det([v1; v2])``), so agreement with :mod:`lcn_core.sim` checks
our reformulation, not a copy of it.
"""

from __future__ import annotations

import math

import numpy as np


class RobotEnvironment:
    def __init__(self, xt: float = 150.0, yt: float = 400.0) -> None:
        self.Lx = self.Ly = 500.0
        self.xt0, self.yt0 = xt, yt
        self.penalty_not_in_circle = -100.0
        self.d = float("nan")
        self.pre_d = 1.0

    def robot(self) -> None:
        self.w = self.Lx / 40
        self.h = self.Ly / 60
        self.xc = self.Lx / 2
        self.yc = self.Ly / 2
        self.r = min(self.Lx / 2, self.Ly / 2)

    def reset(self, pre_step: bool = True) -> list[float]:
        self.x, self.y, self.rob_rot_ang = 150.0, 200.0, -45.0
        self.xt, self.yt = self.xt0, self.yt0
        self.robot()
        if pre_step:
            self.position_control(2)
        else:
            self.measurment()
        return self.state()

    def state(self) -> list[float]:
        return [self.d, self.angle, self.x, self.y, self.rob_rot_ang, self.xt, self.yt]

    def step(self, k: int) -> tuple[list[float], float, bool]:
        self.robot()
        self.position_control(k)
        done = (not self.is_in_circle) or self.at_destination
        if not done:
            reward = self.reward()
        elif not self.is_in_circle:
            reward = self.penalty_not_in_circle
        else:
            reward = 100.0
        return self.state(), reward, done

    def position_control(self, k: int) -> None:
        if k == 1:
            self.rob_rot_ang = self.rob_rot_ang - 25
        elif k == 2:
            if self.rob_rot_ang < 0:
                self.x = self.x + 20 * math.cos(math.radians(self.rob_rot_ang + 90))
                self.y = self.y + 20 * math.sin(math.radians(self.rob_rot_ang + 90))
            else:
                self.x = self.x - 20 * math.cos(math.radians(self.rob_rot_ang + 180 + 90))
                self.y = self.y - 20 * math.sin(math.radians(self.rob_rot_ang + 180 + 90))
        elif k == 3:
            self.rob_rot_ang = self.rob_rot_ang + 25
        self.measurment()

    def measurment(self) -> None:
        self.pre_d = self.d
        self.d = math.sqrt(abs((self.xt - self.x) ** 2 + (self.yt - self.y) ** 2))
        c = math.cos(math.radians(self.rob_rot_ang))
        s = math.sin(math.radians(self.rob_rot_ang))
        T = np.array([[c, -s, self.x], [s, c, self.y], [0, 0, 1]])
        V0 = np.array(
            [
                [-self.w, self.w, self.w, 0, -self.w],
                [-self.h, -self.h, self.h, self.h * 2.5, self.h],
                [1, 1, 1, 1, 1],
            ]
        )
        V1 = T @ V0
        v1 = np.array([V1[0, 3] - self.x, V1[1, 3] - self.y])
        v2 = np.array([self.xt - self.x, self.yt - self.y])
        with np.errstate(invalid="ignore", divide="ignore"):
            rad = math.acos(max(-1.0, min(1.0, float(v1 @ v2 / (np.linalg.norm(v1) * np.linalg.norm(v2))))))
        if math.isfinite(rad):
            det = np.linalg.det(np.array([v1, v2]))
            self.angle = rad * 180 / math.pi if det <= 0 else -(rad * 180 / math.pi)
        else:
            self.angle = 0.0
        self.at_destination = self.d < 30
        self.is_in_circle = (self.x - self.xc) ** 2 + (self.y - self.yc) ** 2 <= self.r**2

    def reward(self) -> float:
        if self.d < self.pre_d:
            r1 = 5
        elif self.d > self.pre_d:
            r1 = -2
        else:
            r1 = 0
        r2 = 1 if abs(self.angle) < 25 else -5
        return float(r1 + r2 - 1)
