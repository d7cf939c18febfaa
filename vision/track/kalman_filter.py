"""Constant-velocity Kalman filter for boxes, vectorised over all tracks.

State x = (cx, cy, a, h, vcx, vcy, va, vh): box centre (px), aspect ratio
w/h, height (px) and their velocities (per frame). Measurement
z = (cx, cy, a, h). Process and measurement noise follow DeepSORT (Wojke et
al. 2017): standard deviations proportional to the box height, weights 1/20
(position) and 1/160 (velocity), except one: DeepSORT lets the aspect
ratio's velocity drift by only 1e-5 per frame (a pedestrian keeps its
shape), while a droplet growing at an inlet or squeezed into a nozzle
changes its aspect by 0.1-0.3 per frame; we allow 1e-2 (with 1e-5 the
predicted box of a droplet born as a sliver at the inlet stays a sliver,
loses the droplet, and every such droplet switched identity in the simple
channel). Every function works on stacks: means
(N, 8), covariances (N, 8, 8), so one call serves all tracks.
"""

from __future__ import annotations

import numpy as np

#: chi-square 0.95 quantiles by degrees of freedom (gating thresholds)
CHI2INV95 = {1: 3.8415, 2: 5.9915, 3: 7.8147, 4: 9.4877, 5: 11.070, 6: 12.592, 7: 14.067, 8: 15.507, 9: 16.919}

_F = np.eye(8)
_F[:4, 4:] = np.eye(4)  # x_{k+1} = x_k + v_k (dt = 1 frame)
_H = np.eye(4, 8)


class KalmanFilter:
    """DeepSORT's box Kalman filter, batched.

    Parameters
    ----------
    std_weight_position, std_weight_velocity : float
        Noise standard deviations per unit box height (DeepSORT: 1/20, 1/160).
    std_aspect, std_aspect_velocity : float
        Process noise of the aspect ratio w/h and of its velocity, per frame
        (DeepSORT: 1e-2, 1e-5; droplets deform, hence 1e-2 for the velocity).
    """

    def __init__(
        self,
        std_weight_position: float = 1 / 20,
        std_weight_velocity: float = 1 / 160,
        std_aspect: float = 1e-2,
        std_aspect_velocity: float = 1e-2,
    ):
        self.wp = std_weight_position
        self.wv = std_weight_velocity
        self.sa = std_aspect
        self.sva = std_aspect_velocity

    def initiate(self, z: np.ndarray):
        """New tracks from measurements z (M, 4): means (M, 8), covariances (M, 8, 8)."""
        z = np.atleast_2d(np.asarray(z, float))
        m = len(z)
        mean = np.concatenate([z, np.zeros((m, 4))], axis=1)
        h = z[:, 3]
        std = np.stack(
            [
                2 * self.wp * h,
                2 * self.wp * h,
                np.full(m, 1e-2),
                2 * self.wp * h,
                10 * self.wv * h,
                10 * self.wv * h,
                np.full(m, 1e-5),
                10 * self.wv * h,
            ],
            axis=1,
        )
        return mean, _diag(std**2)

    def predict(self, mean: np.ndarray, cov: np.ndarray):
        """One frame ahead: x = F x, P = F P F^T + Q (Q from the current heights)."""
        h = mean[:, 3]
        n = len(mean)
        std = np.stack(
            [
                self.wp * h,
                self.wp * h,
                np.full(n, self.sa),
                self.wp * h,
                self.wv * h,
                self.wv * h,
                np.full(n, self.sva),
                self.wv * h,
            ],
            axis=1,
        )
        mean = mean @ _F.T
        cov = _F @ cov @ _F.T + _diag(std**2)
        return mean, cov

    def project(self, mean: np.ndarray, cov: np.ndarray):
        """Measurement-space means (N, 4) and innovation covariances S = H P H^T + R (N, 4, 4)."""
        h = mean[:, 3]
        n = len(mean)
        std = np.stack([self.wp * h, self.wp * h, np.full(n, 1e-1), self.wp * h], axis=1)
        return mean[:, :4], cov[:, :4, :4] + _diag(std**2)

    def update(self, mean: np.ndarray, cov: np.ndarray, z: np.ndarray):
        """Correct N tracks with their N matched measurements z (N, 4)."""
        proj_mean, S = self.project(mean, cov)
        PHt = cov[:, :, :4]  # P H^T
        # K = P H^T S^-1, solved rather than inverted (S is SPD)
        K = np.linalg.solve(S, np.transpose(PHt, (0, 2, 1))).transpose(0, 2, 1)
        innov = np.asarray(z, float) - proj_mean
        mean = mean + np.einsum("nij,nj->ni", K, innov)
        cov = cov - K @ S @ np.transpose(K, (0, 2, 1))
        return mean, cov

    def gating_distance(self, mean: np.ndarray, cov: np.ndarray, z: np.ndarray, only_position: bool = False):
        """Squared Mahalanobis distances (N tracks, M measurements) in measurement space."""
        proj_mean, S = self.project(mean, cov)
        z = np.atleast_2d(np.asarray(z, float))
        if only_position:
            proj_mean, S, z = proj_mean[:, :2], S[:, :2, :2], z[:, :2]
        d = z[None, :, :] - proj_mean[:, None, :]  # (N, M, k)
        L = np.linalg.cholesky(S)  # (N, k, k)
        # solve L y = d^T for every track at once
        y = np.linalg.solve(L, np.transpose(d, (0, 2, 1)))  # (N, k, M)
        return np.sum(y * y, axis=1)


def _diag(v):
    out = np.zeros(v.shape + (v.shape[-1],))
    idx = np.arange(v.shape[-1])
    out[..., idx, idx] = v
    return out
