"""Singularity-aware paths inside the trajectory bundle (the paper's central idea)."""

import numpy as np
import pytest

from prvd.learn import learn
from prvd.pipeline import load_effectors
from prvd.program.from_path import program_from_path
from prvd.robot.execute import execute_program
from prvd.robot.singular import avoid_singularities, singularity_profile
from prvd.sim import StereoRigSpec, generate_demos
from prvd.world import robot_base


@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    out = tmp_path_factory.mktemp("singular") / "set"
    dirs = generate_demos("pick_place", demos=4, seed=5, out=out, rig=StereoRigSpec(width=64, height=48),
                          progress=False)
    return learn(*load_effectors(dirs, "truth"))


def test_singular_placement_provokes_a_singularity(learned):
    near = singularity_profile(learned.path, "ur5e", robot_base("ur5e", "singular")).min_sigma
    default = singularity_profile(learned.path, "ur5e", robot_base("ur5e")).min_sigma
    assert near < 0.06 and default > 2 * near, (near, default)


def test_bundle_path_keeps_further_from_the_singularity(learned):
    base = robot_base("ur5e", "singular")
    path, before, after = avoid_singularities(learned, "ur5e", base)
    assert after.min_sigma > 1.05 * before.min_sigma, (before.min_sigma, after.min_sigma)
    # The new path stays inside the bundle: a path the demonstrations vouch for.
    assert (learned.bundle.distance_to_boundary(path.position) >= -learned.bundle.min_radius - 1e-6).all()
    assert not np.allclose(path.position, learned.path.position)
    program, _ = program_from_path(path, learned.segmentation, name="pick_place")
    report = execute_program(program, "ur5e", "pick_place", base=base, learned_path=path)
    assert report.success and report.tcp_rms_error_mm <= 2.0, report
    assert report.min_singular_value >= 0.9 * after.min_sigma
