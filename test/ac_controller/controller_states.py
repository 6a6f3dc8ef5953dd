"""Random crane states around the Sec. 5 reference, shared by the controller tests."""

import numpy as np

from ac_controller.performance_bound import PerformanceBound
from ac_trajectory.cycloid import CycloidTrajectory

TRAJECTORY = CycloidTrajectory()
BOUND = PerformanceBound()


def random_states(seed: int, count: int = 30, ratio: float = 0.95, speed: float = 0.02):
    """(t, q, q̇, P) with |e_i| < ratio·ϑ_i and |ė_i| < speed, t over the move and after it."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        t = float(rng.uniform(0.0, 70.0))
        ref = TRAJECTORY.sample(t)
        v, _, _ = BOUND.evaluate(t)
        q = tuple(ref.position[i] + float(rng.uniform(-ratio, ratio)) * v[i] for i in range(2))
        dq = tuple(ref.velocity[i] + float(rng.uniform(-speed, speed)) for i in range(2))
        out.append((t, q, dq, ref))
    return out
