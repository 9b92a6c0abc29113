"""The fleet job on a local two-worker Ray: Parquet rows equal to `run --json`."""

import shutil
import subprocess
import sys

import pyarrow.parquet as pq

from conftest import FIXTURES, ROOT, run_json


def test_fleet_on_two_workers_matches_run_json_and_reports_the_damaged_input(tmp_path):
    inputs = []
    for i in range(5):
        photo = tmp_path / f"still-{i}.jpg"
        shutil.copy(FIXTURES / "udacity" / "test1.jpg", photo)
        inputs.append(photo)
    for i in range(3):
        frame = tmp_path / f"kitti-{i}.png"
        shutil.copy(sorted((FIXTURES / "kitti" / "image_2").glob("*.png"))[i], frame)
        inputs.append(frame)
    for i in range(3):
        video = tmp_path / f"clip-{i}.mp4"
        shutil.copy(FIXTURES / "udacity" / "test_video.mp4", video)
        inputs.append(video)
    damaged = tmp_path / "damaged.jpg"
    damaged.write_bytes((FIXTURES / "udacity" / "test1.jpg").read_bytes()[:300])
    inputs.append(damaged)
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "monorange.fleet", *map(str, inputs), "--out", str(out), "--workers", "2"],
        capture_output=True, text=True, cwd=ROOT,
    )
    assert done.returncode == 1, done.stderr[-3000:]  # one input failed
    objects = pq.read_table(out / "objects.parquet").to_pylist()
    errors = pq.read_table(out / "errors.parquet").to_pylist()
    assert len(errors) == 1 and errors[0]["source"].endswith("damaged.jpg"), errors
    assert "damaged.jpg" in errors[0]["message"]
    expected = []
    for path in inputs[:-1]:
        for record in run_json(str(path)):
            for o in record["objects"]:
                expected.append((str(path), record["frame"], o["class"], tuple(o["box"]), o["distance_m"]))
    got = [(r["source"], r["frame"], r["class"], (r["x1"], r["y1"], r["x2"], r["y2"]), r["distance_m"]) for r in objects]
    assert len(got) == len(expected)
    assert sorted(got) == sorted(expected)
