"""`visarm bench hardware`'s cold-start poses: collision-free poses of any shipped arm."""

import numpy as np
import pytest

from visarm_bench.hardware import collision_free_poses
from visarm_core.scenario import validate_scenario
from visarm_core.sim_world import World


@pytest.mark.parametrize("robot", ["iiwa", "panda"])
def test_collision_free_poses_of_an_arm_whose_links_touch_at_home(robot):
    """The Panda's hand touches its flange link and its finger at home (siblings and fixed
    links, not neighbours in the URDF's order): those pairs may touch, the others may not; the
    sampler once drew forever for it."""
    import pybullet as pb

    w = World(validate_scenario({"name": "t", "robot": robot, "duration_s": 1.0}), markers=False)
    try:
        qs = collision_free_poses(w, 3, seed=0)
        assert qs.shape == (3, w.spec.n)
        assert np.all((qs >= w.spec.lower) & (qs <= w.spec.upper))
        assert len({tuple(q) for q in qs}) == 3
        links = sorted(w.link_index.values())
        for q in qs:
            w.set_joint_positions(q)
            touching = {
                (a, b)
                for a in links
                for b in links
                if b > a + 1
                and pb.getClosestPoints(w.robot, w.robot, 0.0, a, b, physicsClientId=w.cid)
            }
            assert touching <= ({(6, 8), (8, 10)} if robot == "panda" else set()), touching
        with pytest.raises(ValueError, match="collision-free poses"):
            collision_free_poses(w, 3, seed=0, floor_m=5.0, max_draws=50)  # nothing that high
    finally:
        w.close()
