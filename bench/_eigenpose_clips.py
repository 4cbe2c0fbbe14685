"""Clips for the eigenpose benchmarks: JointTrajectory files given on the command line, or the
project's mocap files retargeted now (retarget.retarget_file) when none are given."""

from pathlib import Path

from hoap2_description.trajectory import JointTrajectory

MOCAP = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "mocap"
WALK_1, SIDESTEP, WALK_2 = ("cmu_07_01_walk_iclone.bvh", "cmu_06_09_sideways_iclone.bvh",
                            "cmu_07_02_walk_iclone.bvh")


def load_clips(paths: list[str], default: tuple[str, ...]) -> dict[str, JointTrajectory]:
    """name → trajectory: the .npz files in ``paths``, else ``default`` mocap files retargeted."""
    if paths:
        return {Path(p).stem: JointTrajectory.load(p) for p in paths}
    from retarget.pipeline import retarget_file  # benchmarks may use the stage above

    clips = {}
    for name in default:
        result = retarget_file(MOCAP / name)
        clips[Path(name).stem] = result[0] if isinstance(result, tuple) else result
    return clips
