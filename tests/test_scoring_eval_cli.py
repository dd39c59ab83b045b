"""`hsb eval` as a user meets it: bad input gets one line on stderr and exit 2; outputs and writers work."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness import eval_cli
from harness.formats.errors import TrajectoryFileError
from harness.formats.euroc import read_euroc, write_euroc
from harness.formats.kitti import read_kitti, read_kitti_matrices, write_kitti
from harness.formats.tum import read_tum, write_tum
from harness.metrics import synthetic as syn
from harness.types import Trajectory

REPO = Path(__file__).resolve().parents[1]

GOOD = "\n".join(f"{k * 0.1:.1f} {k * 0.1} {k * 0.01} 0 0 0 0 1" for k in range(6)) + "\n"


def run_cli(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "harness.eval_cli", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=60)


@pytest.fixture()
def good(tmp_path) -> Path:
    gt = syn.walk(300, seed=1)
    write_tum(tmp_path / "gt.tum", gt)
    write_tum(tmp_path / "est.tum", syn.perturb(gt, seed=2))
    return tmp_path


def _bad_file(tmp_path, text: str, name="est.tum") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


TUM_LINES = GOOD.splitlines()
BAD_TUM = {
    # case: (file text, (line, words the one-line message must contain))
    "empty": ("", (None, ["no poses", "empty"])),
    "only comments": ("# t x y z qx qy qz qw\n\n", (None, ["no poses"])),
    "wrong column count": ("\n".join(TUM_LINES[:2] + ["0.2 1 2 3 0 0 1"] + TUM_LINES[3:]), (3, ["7 columns", "needs 8"])),
    "text in a number column": ("\n".join(TUM_LINES[:4] + ["0.4 1 abc 3 0 0 0 1"] + TUM_LINES[5:]), (5, ["column 3 (ty)", "'abc'", "not a number"])),
    "NaN": ("# header\n" + "\n".join(TUM_LINES[:1] + ["0.1 nan 0 0 0 0 0 1"] + TUM_LINES[2:]), (3, ["column 2 (tx)", "nan", "finite"])),
    "infinite": ("\n".join(TUM_LINES[:5] + ["0.5 0 0 inf 0 0 0 1"]), (6, ["column 4 (tz)", "inf", "finite"])),
    "zero quaternion": ("\n".join(TUM_LINES[:3] + ["0.3 0 0 0 0 0 0 0"] + TUM_LINES[4:]), (4, ["zero quaternion"])),
    "timestamps backwards": ("\n".join(TUM_LINES[:3] + ["0.1 0 0 0 0 0 0 1"] + TUM_LINES[4:]), (4, ["before the previous", "backwards"])),
}


@pytest.mark.parametrize("case", sorted(BAD_TUM))
def test_bad_tum_file_in_process(tmp_path, capsys, case):
    text, (line, words) = BAD_TUM[case]
    gt = _bad_file(tmp_path, GOOD, "gt.tum")
    est = _bad_file(tmp_path, text)
    code = eval_cli.main([str(gt), str(est)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1, err
    where = f"{est}:{line}:" if line is not None else f"{est}:"
    assert where in err, err
    for w in words:
        assert w in err, err
    assert "Traceback" not in err


@pytest.mark.parametrize("case", ["empty", "wrong column count", "NaN", "timestamps backwards"])
def test_bad_tum_file_as_a_process(tmp_path, case):
    text, (line, words) = BAD_TUM[case]
    gt = _bad_file(tmp_path, GOOD, "gt.tum")
    est = _bad_file(tmp_path, text)
    r = run_cli(gt, est, "--json")
    assert r.returncode == 2
    assert r.stdout == ""
    where = f"{est}:{line}:" if line is not None else f"{est}:"
    assert r.stderr.count("\n") == 1 and where in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_missing_file(tmp_path):
    r = run_cli(tmp_path / "nope.tum", tmp_path / "nope2.tum")
    assert r.returncode == 2
    assert r.stderr.strip() == f"hsb eval: {tmp_path / 'nope.tum'}: no such file"


def test_bad_kitti_and_euroc_files(tmp_path, capsys):
    gt = _bad_file(tmp_path, "1 0 0 0 0 1 0 0 0 0 1 0\n" * 5, "gt.txt")
    cases = [
        ("1 0 0 0 0 1 0 0 0 0 1\n", "kitti", 1, "11 columns, KITTI needs 12"),
        ("1 0 0 0 0 1 0 0 0 0 1 0\n0 0 0 0 0 0 0 0 0 0 0 0\n", "kitti", 2, "not a rotation"),
    ]
    for text, fmt, line, words in cases:
        est = _bad_file(tmp_path, text, "est.txt")
        assert eval_cli.main([str(gt), str(est), "--format", fmt]) == 2
        err = capsys.readouterr().err
        assert f"{est}:{line}:" in err and words in err, err
    csv = _bad_file(tmp_path, "#timestamp,x,y,z,qw,qx,qy,qz\n1000,0,0,0,1,0,0,0\n2000,0,0,0,1,0,0\n", "data.csv")
    assert eval_cli.main([str(csv), str(_bad_file(tmp_path, GOOD)), "--format", "euroc"]) == 2
    err = capsys.readouterr().err
    assert f"{csv}:3:" in err and "7 columns" in err and "at least 8" in err, err


def test_nothing_matches_in_time_says_counts_ranges_and_flags(tmp_path, capsys):
    gt = syn.walk(300, seed=1)
    est = syn.perturb(gt, seed=2, time_shift_s=1e9)  # another clock: stamps since the epoch
    write_tum(tmp_path / "gt.tum", gt)
    write_tum(tmp_path / "est.tum", est)
    assert eval_cli.main([str(tmp_path / "gt.tum"), str(tmp_path / "est.tum")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    for words in ("no timestamps match", "reference has 300 poses over [0.000000, 19.933333] s",
                  "estimate has 300 poses over [1000000000.000000, 1000000019.933333] s",
                  "--t-offset", "--t-max-diff"):
        assert words in err, err


def test_fewer_than_three_matches(tmp_path, capsys):
    gt = syn.walk(300, seed=1)
    est = syn.perturb(gt, seed=2)
    est2 = Trajectory(est.t[:2], est.xyz[:2], est.quat_xyzw[:2])
    write_tum(tmp_path / "gt.tum", gt)
    write_tum(tmp_path / "est.tum", est2)
    assert eval_cli.main([str(tmp_path / "gt.tum"), str(tmp_path / "est.tum")]) == 2
    err = capsys.readouterr().err
    assert "only 2 poses match" in err and "at least 3" in err and str(tmp_path / "est.tum") in err, err


def test_collinear_points_under_sim3(tmp_path, capsys):
    n = 50
    line = Trajectory(np.arange(n) * 0.1, np.column_stack([np.arange(n) * 0.05, np.zeros(n), np.zeros(n)]),
                      np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)))
    write_tum(tmp_path / "gt.tum", line)
    write_tum(tmp_path / "est.tum", line)
    assert eval_cli.main([str(tmp_path / "gt.tum"), str(tmp_path / "est.tum"), "--align", "sim3"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "collinear" in err and "--align origin" in err, err
    # origin alignment needs no spread: the same files score
    assert eval_cli.main([str(tmp_path / "gt.tum"), str(tmp_path / "est.tum"), "--align", "origin"]) == 0


def test_table_json_and_save_aligned(good, capsys):
    gt, est = good / "gt.tum", good / "est.tum"
    assert eval_cli.main([str(gt), str(est), "--save-aligned", str(good / "aligned.tum")]) == 0
    table = capsys.readouterr().out
    assert "ATE (m)" in table and "RPE rot (deg)" in table and "align se3" in table
    assert eval_cli.main([str(gt), str(est), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    for key in ("matched", "coverage", "align", "scale", "drift_pct"):
        assert key in s
    for key in ("rmse", "mean", "median", "std", "min", "max"):
        assert key in s["ate"] and key in s["ate_rot_deg"] and key in s["rpe"]["trans"] and key in s["rpe"]["rot_deg"]
    assert {"delta", "unit", "pairs"} <= set(s["rpe"]) and {"t_err_pct", "r_err_deg_per_m"} <= set(s["kitti"])
    assert s["align"] == "se3" and s["matched"] == 300 and s["coverage"] == 1.0
    # The saved estimate is already aligned: scoring it without alignment gives the same ATE.
    assert eval_cli.main([str(gt), str(good / "aligned.tum"), "--json", "--align", "none"]) == 0
    s2 = json.loads(capsys.readouterr().out)
    assert s2["ate"]["rmse"] == pytest.approx(s["ate"]["rmse"], rel=1e-12)


def test_plot_writes_a_png(good, capsys):
    pytest.importorskip("matplotlib")
    out = good / "eval.png"
    assert eval_cli.main([str(good / "gt.tum"), str(good / "est.tum"), "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_eval_path_imports_no_scipy_or_heavy_packages(good):
    code = ("import sys; from harness import eval_cli; "
            f"eval_cli.main([{str(good / 'gt.tum')!r}, {str(good / 'est.tum')!r}, '--json']); "
            "heavy = [m for m in ('scipy', 'matplotlib', 'mujoco', 'gtsam', 'typer', 'evo') if m in sys.modules]; "
            "print('HEAVY', heavy)")
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "HEAVY []" in r.stdout


def test_readers_round_trip_all_formats(tmp_path):
    traj = syn.walk(40, seed=3, t0=1403636579.0)
    write_tum(tmp_path / "a.tum", traj, header="generated")
    back = read_tum(tmp_path / "a.tum")
    assert np.array_equal(back.t, traj.t) and np.array_equal(back.xyz, traj.xyz)
    assert np.array_equal(back.quat_xyzw, traj.quat_xyzw)
    write_kitti(tmp_path / "a.txt", traj, times_path=tmp_path / "times.txt")
    k = read_kitti(tmp_path / "a.txt", tmp_path / "times.txt")
    assert np.array_equal(k.t, traj.t)
    np.testing.assert_allclose(k.xyz, traj.xyz, atol=0)
    np.testing.assert_allclose(np.abs(np.sum(k.quat_xyzw * traj.quat_xyzw, axis=1)), 1.0, atol=1e-14)
    assert read_kitti_matrices(tmp_path / "a.txt").shape == (40, 3, 4)
    write_euroc(tmp_path / "a.csv", traj)
    e = read_euroc(tmp_path / "a.csv")
    np.testing.assert_allclose(e.t, traj.t, atol=1e-6)  # integer nanoseconds
    assert np.array_equal(e.xyz, traj.xyz) and np.array_equal(e.quat_xyzw, traj.quat_xyzw)


def test_reader_error_carries_file_line_problem(tmp_path):
    p = _bad_file(tmp_path, GOOD + "0.9 1 2 3 0 0 0\n")
    with pytest.raises(TrajectoryFileError) as info:
        read_tum(p)
    assert (info.value.path, info.value.line) == (str(p), 7)
    assert "7 columns" in info.value.problem
