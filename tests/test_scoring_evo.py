"""`hsb eval` equals evo (the independent reference, through its Python API) to a relative 1e-9.

Trajectories are generated here (noisy, drifting, in another world frame, scaled, time-shifted,
with dropped poses and jittered stamps), written to TUM / EuRoC / KITTI files, and both tools read
the same files. evo runs as evo_ape / evo_rpe do: read, sync (nearest time), align, APE or RPE.
"""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

evo_sync = pytest.importorskip("evo.core.sync")
from evo.core import metrics as evo_metrics  # noqa: E402
from evo.main_ape import ape as evo_ape  # noqa: E402
from evo.main_rpe import rpe as evo_rpe  # noqa: E402
from evo.tools import file_interface as evo_files  # noqa: E402

from harness import eval_cli  # noqa: E402
from harness.formats.euroc import write_euroc  # noqa: E402
from harness.formats.kitti import write_kitti  # noqa: E402
from harness.formats.tum import write_tum  # noqa: E402
from harness.metrics import synthetic as syn  # noqa: E402

REL = 1e-9
# Statistics that are zero by construction (the first pose after origin alignment) are rounding
# noise in both tools (1e-16 m); they are compared with this absolute floor.
ABS_FLOOR = 1e-12
STATS = ("rmse", "mean", "median", "std", "min", "max")

ALIGN_EVO = {
    "se3": dict(align=True),
    "sim3": dict(align=True, correct_scale=True),
    "origin": dict(align_origin=True),
    "none": {},
}


def ours(capsys, gt_path, est_path, *args) -> dict:
    code = eval_cli.main([str(gt_path), str(est_path), "--json", *map(str, args)])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


def evo_read(fmt: str, gt_path, est_path):
    if fmt == "tum":
        return evo_files.read_tum_trajectory_file(str(gt_path)), evo_files.read_tum_trajectory_file(str(est_path))
    if fmt == "euroc":
        return evo_files.read_euroc_csv_trajectory(str(gt_path)), evo_files.read_tum_trajectory_file(str(est_path))
    return evo_files.read_kitti_poses_file(str(gt_path)), evo_files.read_kitti_poses_file(str(est_path))


def evo_run(fmt, gt_path, est_path, align, *, n_align=-1, t_max_diff=0.01, t_offset=0.0, rpe=None):
    """(APE translation, APE angle_deg, RPE translation, RPE angle_deg) evo Results."""
    ref, est = evo_read(fmt, gt_path, est_path)
    if fmt != "kitti":
        ref, est = evo_sync.associate_trajectories(ref, est, max_diff=t_max_diff, offset_2=t_offset)
    kw = dict(ALIGN_EVO[align])
    if n_align != -1:
        kw["n_to_align"] = n_align
    rel = evo_metrics.PoseRelation
    out = [evo_ape(copy.deepcopy(ref), copy.deepcopy(est), r, **kw) for r in (rel.translation_part, rel.rotation_angle_deg)]
    delta, unit, all_pairs = rpe or (1, "f", False)
    evo_unit = evo_metrics.Unit.frames if unit == "f" else evo_metrics.Unit.meters
    out += [
        evo_rpe(copy.deepcopy(ref), copy.deepcopy(est), r, delta=delta, delta_unit=evo_unit, all_pairs=all_pairs, **kw)
        for r in (rel.translation_part, rel.rotation_angle_deg)
    ]
    return out, len(est.positions_xyz)


def assert_equal_stats(mine: dict, theirs, what: str):
    for k in STATS:
        a, b = mine[k], float(theirs.stats[k])
        assert abs(a - b) <= REL * abs(b) + ABS_FLOOR, f"{what} {k}: ours {a!r}, evo {b!r}"


def assert_matches_evo(result: dict, evo_results, n_matched: int):
    ape_t, ape_r, rpe_t, rpe_r = evo_results
    assert result["matched"] == n_matched
    assert_equal_stats(result["ate"], ape_t, "APE translation")
    assert_equal_stats(result["ate_rot_deg"], ape_r, "APE angle_deg")
    assert result["rpe"]["pairs"] == len(rpe_t.np_arrays["error_array"])
    assert_equal_stats(result["rpe"]["trans"], rpe_t, "RPE translation")
    assert_equal_stats(result["rpe"]["rot_deg"], rpe_r, "RPE angle_deg")


@pytest.fixture(scope="module")
def walk():
    return syn.walk(1200, rate_hz=15.0, seed=11, t0=1000.0)


def _estimate(gt, **kw):
    base = dict(seed=12, noise_m=0.02, noise_deg=0.8, T_offset=syn.random_rigid(13), drift_m_per_m=0.01,
                drop_frac=0.1, jitter_s=0.003, time_shift_s=0.002)
    base.update(kw)
    return syn.perturb(gt, **base)


RPE_CASES = [(1, "f", False), (7, "f", False), (5, "f", True), (1.0, "m", False), (0.5, "m", True)]


@pytest.mark.parametrize("align", ["se3", "sim3", "origin", "none"])
@pytest.mark.parametrize("rpe", RPE_CASES, ids=lambda r: f"{r[0]}{r[1]}{'-all' if r[2] else ''}")
def test_tum_align_and_rpe_equal_evo(tmp_path, capsys, walk, align, rpe):
    est = _estimate(walk, scale=0.6 if align == "sim3" else 1.0)
    gt_path, est_path = tmp_path / "gt.tum", tmp_path / "est.tum"
    write_tum(gt_path, walk)
    write_tum(est_path, est)
    delta, unit, all_pairs = rpe
    args = ["--align", align, "--rpe-delta", delta, "--rpe-unit", "frames" if unit == "f" else "m"]
    if all_pairs:
        args.append("--rpe-all-pairs")
    res = ours(capsys, gt_path, est_path, *args)
    evo_results, n = evo_run("tum", gt_path, est_path, align, rpe=rpe)
    assert n > 1000
    assert_matches_evo(res, evo_results, n)
    if align == "sim3":
        assert res["scale"] == pytest.approx(1 / 0.6, rel=0.02)


def test_n_align_equals_evo(tmp_path, capsys, walk):
    est = _estimate(walk, scale=1.3)
    write_tum(tmp_path / "gt.tum", walk)
    write_tum(tmp_path / "est.tum", est)
    for align in ("se3", "sim3"):
        res = ours(capsys, tmp_path / "gt.tum", tmp_path / "est.tum", "--align", align, "--n-align", 150)
        evo_results, n = evo_run("tum", tmp_path / "gt.tum", tmp_path / "est.tum", align, n_align=150)
        assert_matches_evo(res, evo_results, n)


def test_time_offset_and_max_diff_equal_evo(tmp_path, capsys, walk):
    # Estimate clock 7.5 s ahead, stamps jittered by up to 12 ms: with --t-max-diff 0.01 some poses
    # fall out, with 0.02 all match; GT thinned so the estimate is the longer file (the other branch
    # of evo's association) in the second case.
    est = _estimate(walk, time_shift_s=7.5, jitter_s=0.012, drop_frac=0.0)
    write_tum(tmp_path / "gt.tum", walk)
    write_tum(tmp_path / "est.tum", est)
    thin = syn.perturb(walk, seed=3, noise_m=0.0, noise_deg=0.0, drop_frac=0.3)
    write_tum(tmp_path / "gt_thin.tum", thin)
    counts = []
    for gt_name, max_diff in (("gt.tum", 0.01), ("gt.tum", 0.02), ("gt_thin.tum", 0.01)):
        res = ours(capsys, tmp_path / gt_name, tmp_path / "est.tum", "--t-offset", -7.5, "--t-max-diff", max_diff)
        evo_results, n = evo_run("tum", tmp_path / gt_name, tmp_path / "est.tum", "se3",
                                 t_max_diff=max_diff, t_offset=-7.5)
        assert_matches_evo(res, evo_results, n)
        counts.append(n)
    assert counts[0] < counts[1] == len(walk)  # the looser tolerance matches more
    assert counts[2] < len(walk)


def _assert_all_match_evo(capsys, fmt, gt_path, est_path, cases, n_expected):
    """For each (align, (rpe delta, "f"|"m", all_pairs)) case: hsb eval equals evo on the same files."""
    for align, rpe in cases:
        unit = "frames" if rpe[1] == "f" else "m"
        args = ["--format", fmt, "--align", align, "--rpe-delta", rpe[0], "--rpe-unit", unit]
        res = ours(capsys, gt_path, est_path, *args, *(["--rpe-all-pairs"] if rpe[2] else []))
        evo_results, n = evo_run(fmt, gt_path, est_path, align, rpe=rpe)
        assert n == n_expected
        assert_matches_evo(res, evo_results, n)


def test_euroc_gt_equals_evo(tmp_path, capsys):
    # EuRoC-like: ground truth at 200 Hz in a csv with nanosecond stamps, estimate at 20 Hz in TUM.
    gt = syn.walk(2400, rate_hz=200.0, speed_mps=0.8, seed=21, t0=1403636579.763555527)
    est = syn.perturb(gt, seed=22, noise_m=0.01, noise_deg=0.5, T_offset=syn.random_rigid(23), jitter_s=0.001)
    est_20hz = type(est)(est.t[::10], est.xyz[::10], est.quat_xyzw[::10])
    write_euroc(tmp_path / "data.csv", gt)
    write_tum(tmp_path / "est.tum", est_20hz)
    cases = (("se3", (1, "f", False)), ("sim3", (0.5, "m", False)), ("origin", (3, "f", True)))
    _assert_all_match_evo(capsys, "euroc", tmp_path / "data.csv", tmp_path / "est.tum", cases, len(est_20hz))


def test_kitti_equals_evo(tmp_path, capsys, walk):
    est = _estimate(walk, drop_frac=0.0, jitter_s=0.0, scale=2.0)
    write_kitti(tmp_path / "gt.txt", walk)
    write_kitti(tmp_path / "est.txt", est)
    cases = (("se3", (10, "f", False)), ("sim3", (2.0, "m", False)), ("none", (1.0, "m", True)))
    _assert_all_match_evo(capsys, "kitti", tmp_path / "gt.txt", tmp_path / "est.txt", cases, len(walk))


def test_pairs_in_metres_equal_evo_with_stops(tmp_path, capsys):
    # A walker that stands still now and then: runs of equal path distance, where evo's all-pairs
    # search takes the first of equal candidates.
    gt = syn.walk(600, seed=31)
    hold = np.repeat(np.arange(600), np.where(np.arange(600) % 50 == 0, 8, 1))
    gt = type(gt)(np.arange(len(hold)) / 15.0, gt.xyz[hold], gt.quat_xyzw[hold])
    est = syn.perturb(gt, seed=32, noise_m=0.0, noise_deg=0.2)
    write_tum(tmp_path / "gt.tum", gt)
    write_tum(tmp_path / "est.tum", est)
    for rpe in ((0.75, "m", True), (0.75, "m", False)):
        args = ["--align", "none", "--rpe-delta", rpe[0], "--rpe-unit", "m", *(["--rpe-all-pairs"] if rpe[2] else [])]
        res = ours(capsys, tmp_path / "gt.tum", tmp_path / "est.tum", *args)
        evo_results, n = evo_run("tum", tmp_path / "gt.tum", tmp_path / "est.tum", "none", rpe=rpe)
        assert_matches_evo(res, evo_results, n)


# --- inputs as real SLAM outputs print them: rotations a little off orthonormal, quaternions off unit ---

def _write_rows(path, rows: np.ndarray, digits: int, delimiter: str = " ", header: str = "") -> None:
    """Rows printed with `digits` significant digits, as published estimates are (6-9 digits)."""
    fmt = delimiter.join([f"%.{digits}g"] * rows.shape[1])
    path.write_text(header + "\n".join(fmt % tuple(r) for r in rows.tolist()) + "\n")


def _off_unit_quaternions(traj, seed: int) -> np.ndarray:
    # norms 0.999..1.001 as a file rounded to few digits or a system that never renormalizes gives
    rng = np.random.default_rng(seed)
    return traj.quat_xyzw * rng.uniform(0.999, 1.001, (len(traj), 1))


def _off_orthonormal_matrices(traj, seed: int, eps: float = 1e-7) -> np.ndarray:
    """(N,3,4) [R | t] with every entry of R moved by up to eps: max |R^T R - I| about 2 eps."""
    from harness.metrics.so3 import quat_xyzw_to_matrix

    rng = np.random.default_rng(seed)
    R = quat_xyzw_to_matrix(traj.quat_xyzw) + rng.uniform(-eps, eps, (len(traj), 3, 3))
    return np.concatenate([R, traj.xyz[:, :, None]], axis=2)


NON_ORTHO_CASES = (("se3", (1, "f", False)), ("sim3", (1, "f", False)), ("se3", (0.5, "m", True)),
                   ("sim3", (5, "f", True)))


def test_kitti_non_orthonormal_rotations_equal_evo(tmp_path, capsys, walk):
    # evo takes every angle through scipy's Rotation.from_matrix, which first finds the nearest
    # rotation; the raw trace/skew angle of a matrix 1e-7 off orthonormal differs by ~3e-8 relative.
    est = _estimate(walk, drop_frac=0.0, jitter_s=0.0, scale=1.7)
    M_gt, M_est = _off_orthonormal_matrices(walk, 41), _off_orthonormal_matrices(est, 42)
    ortho = np.abs(np.swapaxes(M_est[:, :, :3], 1, 2) @ M_est[:, :, :3] - np.eye(3)).max()
    assert 1e-8 < ortho < 1e-6  # off orthonormal, yet within evo's is_so3 tolerance
    _write_rows(tmp_path / "gt.txt", M_gt.reshape(-1, 12), 17)
    _write_rows(tmp_path / "est.txt", M_est.reshape(-1, 12), 17)
    _assert_all_match_evo(capsys, "kitti", tmp_path / "gt.txt", tmp_path / "est.txt", NON_ORTHO_CASES, len(walk))


def test_kitti_printed_with_few_digits_equals_evo(tmp_path, capsys, walk):
    # a published KITTI estimate printed with 7 significant digits (rotations ~1e-7 off orthonormal);
    # with 6 digits the relative rotations of RPE reach 1e-6 off, and evo's is_so3 refuses them.
    est = _estimate(walk, drop_frac=0.0, jitter_s=0.0)
    M_gt, M_est = _off_orthonormal_matrices(walk, 43, 0.0), _off_orthonormal_matrices(est, 44, 0.0)
    _write_rows(tmp_path / "gt.txt", M_gt.reshape(-1, 12), 9)
    _write_rows(tmp_path / "est.txt", M_est.reshape(-1, 12), 7)
    _assert_all_match_evo(capsys, "kitti", tmp_path / "gt.txt", tmp_path / "est.txt", NON_ORTHO_CASES, len(walk))


def test_tum_non_unit_quaternions_equal_evo(tmp_path, capsys, walk):
    est = _estimate(walk)
    for name, traj, seed, digits in (("gt.tum", walk, 45, 9), ("est.tum", est, 46, 7)):
        rows = np.column_stack([traj.t, traj.xyz, _off_unit_quaternions(traj, seed)])
        _write_rows(tmp_path / name, rows, digits if name == "est.tum" else 17)
    norms = np.linalg.norm(np.loadtxt(tmp_path / "est.tum")[:, 4:8], axis=1)
    assert np.abs(norms - 1).max() > 1e-4
    _assert_all_match_evo(capsys, "tum", tmp_path / "gt.tum", tmp_path / "est.tum", NON_ORTHO_CASES, len(est))


def test_euroc_non_unit_quaternions_equal_evo(tmp_path, capsys):
    gt = syn.walk(2400, rate_hz=200.0, speed_mps=0.8, seed=51, t0=1403636579.763555527)
    est = syn.perturb(gt, seed=52, noise_m=0.01, noise_deg=0.5, T_offset=syn.random_rigid(53), jitter_s=0.001)
    est_20hz = type(est)(est.t[::10], est.xyz[::10], est.quat_xyzw[::10])
    q = _off_unit_quaternions(gt, 54)
    ns = np.rint(gt.t * 1e9).astype(np.int64)
    lines = ["#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []"]
    for k in range(len(gt)):
        vals = list(gt.xyz[k]) + list(q[k, [3, 0, 1, 2]])
        lines.append(f"{ns[k]}," + ",".join("%.9g" % v for v in vals))
    (tmp_path / "data.csv").write_text("\n".join(lines) + "\n")
    rows = np.column_stack([est_20hz.t, est_20hz.xyz, _off_unit_quaternions(est_20hz, 55)])
    _write_rows(tmp_path / "est.tum", rows, 17)
    _assert_all_match_evo(capsys, "euroc", tmp_path / "data.csv", tmp_path / "est.tum", NON_ORTHO_CASES, len(est_20hz))
