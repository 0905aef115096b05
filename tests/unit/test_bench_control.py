"""The wall-slide benchmark reproduces the published claims (real PyBullet contact, Pinocchio
dynamics)."""

import numpy as np

from visarm_bench.control import WALL, run_wall_slide, summarize_wall


def test_wall_slide_projected_beats_classical_on_the_same_path():
    w = run_wall_slide(progress=lambda *_: None)
    s = summarize_wall(w)
    r = w["runs"]
    # the same motion ...
    assert s["path_difference_projected_classical_m"] < 1e-3
    assert r["projected_id"]["final_error_m"] < 1e-3 and r["classical_id"]["final_error_m"] < 1e-3
    # ... for less torque at every step, and the optimal controller lower still
    assert s["projected_below_classical_steps"] == WALL["steps"]
    assert s["projected_over_classical"] < 0.5
    assert s["oc_over_projected"] < 1.0 and s["oc"]["converged"]
    # the projected controller leans on the wall; classical ID barely touches it
    assert np.median(r["projected_id"]["force_n"]) > 5.0
    assert np.median(r["classical_id"]["force_n"]) < 1.0
    # desired contact force: within 2 % of 5 N, motion unchanged
    assert s["force"]["projected_id_force"]["mean_error_pct"] < 2.0
    assert (
        np.linalg.norm(r["projected_id_force"]["path"] - r["projected_id"]["path"], axis=1).max()
        < 1e-3
    )
