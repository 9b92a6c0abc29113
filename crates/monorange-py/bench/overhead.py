"""What a Python call adds to the Rust pipeline, per frame: Ranger.measure() timed
from Python against the pipeline's own time for the same frame, measured in one run.

    .monorange/venv/bin/python crates/monorange-py/bench/overhead.py [FRAMES]
"""

import statistics
import sys
import time
from pathlib import Path

import monorange

root = Path(__file__).resolve().parents[3]
frames = int(sys.argv[1]) if len(sys.argv) > 1 else 200
image = monorange.read_image(str(root / "fixtures" / "udacity" / "test1.jpg"))
ranger = monorange.Ranger()
for _ in range(10):  # warm-up: compile, caches
    ranger.measure(image)
calls, inner = [], []
for i in range(frames):
    t0 = time.perf_counter()
    ranger.measure(image, ts_ms=i * 33.3)
    calls.append((time.perf_counter() - t0) * 1e3)
    inner.append(ranger._native.last_process_ms)
overhead = [c - n for c, n in zip(calls, inner)]
print(f"{frames} frames of 1280x720: measure() {statistics.median(calls):.2f} ms median, "
      f"the pipeline {statistics.median(inner):.2f} ms; the Python call adds "
      f"{statistics.median(overhead):.3f} ms median, {sorted(overhead)[int(0.99 * frames) - 1]:.3f} ms p99")
