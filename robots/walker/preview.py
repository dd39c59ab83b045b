"""ZMP preview control on a linear inverted pendulum (Kajita et al. 2003), pure maths.

Per axis the centre of mass (CoM) state is x = (c, c_dot, c_ddot) in m, m/s, m/s^2, driven by jerk u;
the zero-moment point is p = c - (z_c / g) c_ddot. The optimal preview law is
u_k = -G_i * sum_j (p_j - p_ref_j) - G_x . x_k - sum_{j=1..N} G_d[j] p_ref_{k+j}.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from harness.physics import GRAVITY_MPS2


@dataclass(frozen=True)
class PreviewGains:
    dt: float
    z_c: float
    A: np.ndarray  # (3,3)
    B: np.ndarray  # (3,)
    C: np.ndarray  # (3,)
    G_i: float
    G_x: np.ndarray  # (3,)
    G_d: np.ndarray  # (N,) weights of p_ref[k+1 .. k+N]


def preview_gains(dt: float, z_c: float, horizon_s: float = 1.6, q_e: float = 1.0, r_u: float = 1e-6,
                  g: float = GRAVITY_MPS2) -> PreviewGains:
    """Gains for control period dt (s), CoM height z_c (m) and a preview horizon (s)."""
    A = np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    B = np.array([dt ** 3 / 6.0, dt * dt / 2.0, dt])
    C = np.array([1.0, 0.0, -z_c / g])
    # Augmented system on (integrated output error, state increment) (Katayama et al. 1985).
    A_a = np.zeros((4, 4))
    A_a[0, 0] = 1.0
    A_a[0, 1:] = C @ A
    A_a[1:, 1:] = A
    B_a = np.concatenate([[C @ B], B]).reshape(4, 1)
    Q = np.diag([q_e, 0.0, 0.0, 0.0])
    R = np.array([[r_u]])
    P = scipy.linalg.solve_discrete_are(A_a, B_a, Q, R)
    S = float(R[0, 0] + (B_a.T @ P @ B_a)[0, 0])
    K = (B_a.T @ P @ A_a).ravel() / S
    A_cl = A_a - B_a @ K.reshape(1, 4)
    n = int(round(horizon_s / dt))
    G_d = np.zeros(n)
    I_t = np.array([1.0, 0.0, 0.0, 0.0])
    X = -A_cl.T @ P @ I_t
    G_d[0] = -K[0]
    for j in range(1, n):
        G_d[j] = float(B_a.ravel() @ X) / S
        X = A_cl.T @ X
    # Past the horizon the reference is taken to stay at its last value, so the gains beyond it belong
    # to that last sample. Cutting them off instead leaves sum(G_d) != -G_x[0]: the law then reacts to
    # where the robot is, not only to the reference (a walk 18 m from the origin tipped over at once).
    tail = 0.0
    for _ in range(20 * n):
        g_j = float(B_a.ravel() @ X) / S
        tail += g_j
        X = A_cl.T @ X
        if abs(g_j) < 1e-12 * abs(G_d[0]):
            break
    G_d[-1] += tail
    return PreviewGains(dt, z_c, A, B, C, float(K[0]), K[1:].copy(), G_d)


def preview_step(g: PreviewGains, x: np.ndarray, err_sum: np.ndarray, p_ref_future: np.ndarray):
    """One control period for both axes at once.

    x: (3,2) CoM state per axis (columns x, y); err_sum: (2,) integrated ZMP error (m);
    p_ref_future: (N,2) reference ZMP at k+1 .. k+N (m). Returns (x_next, err_sum_next, p_now).
    """
    p_now = g.C @ x
    err_sum = err_sum + (p_now - p_ref_future[0])  # p_ref_future[0] stands in for p_ref_k
    u = -g.G_i * err_sum - g.G_x @ x - g.G_d @ p_ref_future
    x_next = g.A @ x + np.outer(g.B, u)
    return x_next, err_sum, p_now
