"""A Kalman filter over frames on the windrow's centreline in the vehicle frame.

The line is lateral(f) = offset + heading * f + curvature * f^2 / 2 in the target
frame's (lateral, forward) terms. Between frames the vehicle drives speed * dt and
turns yaw_rate * dt (odometry, or the assumed speed): the line is carried along;
what the motion does not explain is process noise per second. Each frame's rows
update it; rows too far from the prediction are outliers.
"""

from __future__ import annotations

import numpy as np

# The line before any frame: offset within 1 m, heading 0.3 rad, curvature 0.05 1/m (20 m radius).
_PRIOR_SIGMA = np.array([1.0, 0.3, 0.05])


def _design(forward: np.ndarray) -> np.ndarray:
    forward = np.asarray(forward, dtype=np.float64)
    return np.column_stack([np.ones_like(forward), forward, 0.5 * forward * forward])


class LineTracker:
    """Offset, heading and curvature of the followed line, with their covariance.

    ``lateral_sign`` is +1 where the lateral axis points right of forward (Vario base_link:
    x right, y forward), -1 where it points left (REP-103: x forward, y left); a left turn
    of the vehicle (positive yaw) turns the line towards its right.
    """

    def __init__(self, offset_noise: float, heading_noise: float, curvature_noise: float,
                 lateral_sign: float = 1.0) -> None:
        self.process_noise = np.array([offset_noise, heading_noise, curvature_noise]) ** 2
        self.lateral_sign = lateral_sign
        self.state = np.zeros(3)
        self.covariance = np.diag(_PRIOR_SIGMA**2)
        self.stamp: float | None = None

    @property
    def started(self) -> bool:
        return self.stamp is not None

    def reset(self) -> None:
        self.state = np.zeros(3)
        self.covariance = np.diag(_PRIOR_SIGMA**2)
        self.stamp = None

    def predicted(self, stamp: float, speed: float, yaw_rate: float) -> tuple[np.ndarray, np.ndarray]:
        """State and covariance carried to ``stamp`` (no change to the track)."""
        if self.stamp is None:
            return self.state.copy(), self.covariance.copy()
        dt = stamp - self.stamp  # a cloud stamped a little before the last one: carried back
        travelled = speed * dt
        transition = np.array([[1.0, travelled, 0.5 * travelled * travelled],
                               [0.0, 1.0, travelled],
                               [0.0, 0.0, 1.0]])
        state = transition @ self.state
        state[1] += self.lateral_sign * yaw_rate * dt
        covariance = transition @ self.covariance @ transition.T + np.diag(self.process_noise * abs(dt))
        return state, covariance

    def predict(self, stamp: float, speed: float, yaw_rate: float) -> None:
        self.state, self.covariance = self.predicted(stamp, speed, yaw_rate)
        self.stamp = stamp

    def gate(self, forward: np.ndarray, lateral: np.ndarray, sigma: np.ndarray, gate: float | None,
             state: np.ndarray | None = None, covariance: np.ndarray | None = None) -> np.ndarray:
        """Rows within ``gate`` standard deviations of the line (the track, or a prediction of it);
        all rows before the track has started or with no gate."""
        lateral = np.asarray(lateral, dtype=np.float64)
        if not self.started or gate is None:
            return np.ones(lateral.shape, dtype=bool)
        state = self.state if state is None else state
        covariance = self.covariance if covariance is None else covariance
        design = _design(forward)
        innovation = lateral - design @ state
        spread = np.einsum('ij,jk,ik->i', design, covariance, design) + np.asarray(sigma, dtype=np.float64) ** 2
        return np.abs(innovation) <= gate * np.sqrt(spread)

    def update(self, stamp: float, forward: np.ndarray, lateral: np.ndarray, sigma: np.ndarray,
               gate: float | None, speed: float = 0.0, yaw_rate: float = 0.0) -> np.ndarray:
        """Predict to ``stamp``, then take the rows (forward, lateral, sigma) within ``gate``
        standard deviations of the prediction (None: all). The first frame starts the track,
        ungated. Returns which rows were used."""
        initialised = not self.started
        self.predict(stamp, speed, yaw_rate)
        design = _design(forward)
        lateral = np.asarray(lateral, dtype=np.float64)
        variance = np.asarray(sigma, dtype=np.float64) ** 2
        used = self.gate(forward, lateral, sigma, None if initialised else gate)
        if used.any():
            # information form: a 3 x 3 solve whatever the number of rows
            weights = 1.0 / variance[used]
            rows = design[used]
            information = np.linalg.inv(self.covariance) + rows.T @ (rows * weights[:, None])
            covariance = np.linalg.inv(information)
            self.state = covariance @ (np.linalg.solve(self.covariance, self.state)
                                       + rows.T @ (weights * lateral[used]))
            self.covariance = 0.5 * (covariance + covariance.T)
        return used

    def lateral_at(self, forward: np.ndarray, state: np.ndarray | None = None) -> np.ndarray:
        return _design(forward) @ (self.state if state is None else state)

    def slope_at(self, forward: float) -> float:
        return float(self.state[1] + self.state[2] * forward)

    def lateral_sigma_at(self, forward: float) -> float:
        row = _design(np.array([forward]))[0]
        return float(np.sqrt(row @ self.covariance @ row))
