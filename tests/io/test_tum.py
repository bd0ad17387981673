import numpy as np

from egoaero.geometry import se3
from egoaero.io.tum import read_tum, write_tum


def test_tum_round_trip_and_evo_reads_it(tmp_path):
    rng = np.random.default_rng(0)
    poses = se3.exp(rng.normal(0, 0.3, (6, 6)))
    stamps = np.arange(6) / 30.0
    path = tmp_path / "camera_poses.tum"
    write_tum(path, stamps, poses)
    t, back = read_tum(path)
    np.testing.assert_allclose(t, stamps)
    np.testing.assert_allclose(back, poses, atol=1e-8)
    from evo.tools import file_interface

    traj = file_interface.read_tum_trajectory_file(str(path))
    np.testing.assert_allclose(traj.poses_se3, poses, atol=1e-8)
    np.testing.assert_allclose(traj.timestamps, stamps)
