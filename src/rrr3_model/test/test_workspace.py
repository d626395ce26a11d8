"""rrr3_model.workspace: reachability and singularity margins over the path and the workspace."""

import numpy as np

from rrr3_model import closed_form as cf
from rrr3_model import workspace as ws


def test_kernel_margins_equal_the_numpy_margins(model):
    home = model.params.home_pose
    m = ws.path_margins(model.params, home, 201)
    k = ws.path_min_margin(home[0], home[1], home[2], model.packed, 201)
    np.testing.assert_allclose(k, m.min(axis=0), rtol=1e-12)


def test_home_pose_keeps_both_margins_large_along_the_whole_path(model):
    m = ws.path_margins(model.params, model.params.home_pose, 2001)
    assert np.min(m) > 0.65                     # documented: 0.6566 (docs/home-pose.md)


def test_home_pose_is_a_local_maximin(model):
    home = np.array(model.params.home_pose)
    def f(h):
        return min(ws.path_min_margin(h[0], h[1], h[2], model.packed, 501))
    f0 = f(home)
    rng = np.random.default_rng(0)
    for _ in range(40):
        assert f(home + rng.normal(size=3) * [0.01, 0.01, 0.03]) < f0 + 1e-3


def test_phi_zero_is_outside_the_workspace(model):
    x0, y0, _ = model.params.home_pose
    assert ws.path_min_margin(x0, y0, 0.0, model.packed, 201) == (-1.0, -1.0)


def test_chosen_working_modes_beat_the_other_combinations_at_the_home_pose(model):
    home = model.params.home_pose
    own = min(ws.path_min_margin(*home, model.packed, 501))
    for modes in [(1, 1, -1), (1, -1, 1), (-1, 1, 1), (-1, -1, -1)]:
        p = cf.pack_params(model.params.replace(working_modes=modes))
        assert min(ws.path_min_margin(*home, p, 501)) < own
    assert ws.mode_name(model.params.working_modes) == "+++"


def test_search_reports_the_margins_of_the_final_check(model):
    # a coarse search (fast); each winner's margins are those of path_min_margin on n_verify points
    res = ws.search_home_pose(model.params, grid_step=0.1, phi_step_deg=30.0, n_coarse=11,
                              n_fine=21, n_check=51, refine=1, n_verify=777)
    assert len(res) == 8 and any(c.min_margin > 0 for c in res)
    for c in res:
        if c.min_margin <= 0:
            continue
        p = cf.pack_params(model.params.replace(working_modes=c.working_modes))
        m1, m2 = ws.path_min_margin(*c.home_pose, p, 777)
        assert (c.type1, c.type2, c.min_margin) == (m1, m2, min(m1, m2))
