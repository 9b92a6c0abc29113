#!/usr/bin/env python3
"""The same job written the way most Python users would: onnxruntime with OpenCV and
numpy pre- and post-processing. It is the peer `scripts/bench` compares monorange to.

  peer_python.py MODEL VIDEO [--iterations N] [--frames N] [--out DIR]

Prints one JSON object: detector latency per stage on the video's first frame, and
the whole pipeline (OpenCV decode -> detect -> pinhole distance -> draw -> OpenCV
encode, plus JSON lines) over the video.
"""
import argparse
import json
import os
import statistics
import tempfile
import time

import cv2
import numpy as np
import onnxruntime as ort

CAR_HEIGHT_M = 1.53  # the same pinhole prior monorange uses for cars
ROAD_CLASSES = {0, 1, 2, 3, 5, 7}  # person, bicycle, car, motorcycle, bus, truck


def letterbox(bgr, size=640):
    h, w = bgr.shape[:2]
    scale = min(size / w, size / h)
    nw, nh = round(w * scale), round(h * scale)
    resized = cv2.resize(bgr, (nw, nh), interpolation=cv2.INTER_LINEAR)
    px, py = (size - nw) // 2, (size - nh) // 2
    padded = cv2.copyMakeBorder(resized, py, size - nh - py, px, size - nw - px, cv2.BORDER_CONSTANT, value=(114, 114, 114))
    rgb = cv2.cvtColor(padded, cv2.COLOR_BGR2RGB)
    tensor = np.ascontiguousarray(rgb.transpose(2, 0, 1)[None], dtype=np.float32) / 255.0
    return tensor, scale, px, py


def postprocess(out, scale, px, py, conf=0.25, iou=0.45):
    pred = out[0].T  # [8400, 84]
    scores = pred[:, 4:]
    cls = scores.argmax(1)
    best = scores[np.arange(len(cls)), cls]
    keep = (best >= conf) & np.isin(cls, list(ROAD_CLASSES))
    pred, cls, best = pred[keep], cls[keep], best[keep]
    xywh = pred[:, :4].copy()
    xywh[:, 0] -= xywh[:, 2] / 2
    xywh[:, 1] -= xywh[:, 3] / 2
    idx = cv2.dnn.NMSBoxesBatched(xywh.tolist(), best.tolist(), cls.tolist(), conf, iou) if len(best) else []
    dets = []
    for i in np.array(idx).reshape(-1):
        x, y, w, h = xywh[i]
        x1, y1 = (x - px) / scale, (y - py) / scale
        dets.append((float(x1), float(y1), float(x1 + w / scale), float(y1 + h / scale), float(best[i]), int(cls[i])))
    return dets


def quantiles(ms):
    ms = sorted(ms)
    pick = lambda q: ms[min(len(ms) - 1, int(q * len(ms)))]
    return {"median_ms": statistics.median(ms), "p90_ms": pick(0.9), "p99_ms": pick(0.99), "mean_ms": statistics.fmean(ms)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("model")
    ap.add_argument("video")
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--warmup", type=int, default=10)
    ap.add_argument("--frames", type=int, default=0)
    args = ap.parse_args()

    session = ort.InferenceSession(args.model, providers=["CPUExecutionProvider"])
    name = session.get_inputs()[0].name
    cap = cv2.VideoCapture(args.video)
    ok, first = cap.read()
    if not ok:
        raise SystemExit(f"{args.video}: no frames")
    fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
    cap.release()

    pre, inf, post, total = [], [], [], []
    for i in range(args.warmup + args.iterations):
        t0 = time.perf_counter()
        tensor, scale, px, py = letterbox(first)
        t1 = time.perf_counter()
        out = session.run(None, {name: tensor})[0]
        t2 = time.perf_counter()
        postprocess(out, scale, px, py)
        t3 = time.perf_counter()
        if i >= args.warmup:
            pre.append((t1 - t0) * 1e3); inf.append((t2 - t1) * 1e3); post.append((t3 - t2) * 1e3); total.append((t3 - t0) * 1e3)
    detector = {"preprocess": quantiles(pre), "inference": quantiles(inf), "postprocess": quantiles(post), "total": quantiles(total)}
    detector["frames_per_s"] = 1000.0 / statistics.fmean(total)

    h, w = first.shape[:2]
    fx = (w / 2) / np.tan(np.radians(65.5) / 2)
    with tempfile.TemporaryDirectory() as tmp:
        cap = cv2.VideoCapture(args.video)
        writer = cv2.VideoWriter(os.path.join(tmp, "out.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
        jsonl = open(os.path.join(tmp, "out.jsonl"), "w")
        frames = 0
        t_start = time.perf_counter()
        while args.frames <= 0 or frames < args.frames:
            ok, frame = cap.read()
            if not ok:
                break
            tensor, scale, px, py = letterbox(frame)
            out = session.run(None, {name: tensor})[0]
            objects = []
            for x1, y1, x2, y2, score, c in postprocess(out, scale, px, py):
                d = CAR_HEIGHT_M * fx / max(y2 - y1, 1.0)
                objects.append({"class_id": c, "score": score, "box": [x1, y1, x2, y2], "distance_m": d})
                cv2.rectangle(frame, (int(x1), int(y1)), (int(x2), int(y2)), (0, 255, 0), 2)
                cv2.putText(frame, f"{d:.1f} m", (int(x1), max(int(y1) - 4, 10)), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 255, 0), 2)
            writer.write(frame)
            jsonl.write(json.dumps({"frame": frames, "objects": objects}) + "\n")
            frames += 1
        wall = time.perf_counter() - t_start
        writer.release()
        jsonl.close()
    pipeline = {"frames": frames, "wall_s": wall, "frames_per_s": frames / wall}
    print(json.dumps({"runtime": f"onnxruntime {ort.__version__} (Python), OpenCV {cv2.__version__}", "detector": detector, "pipeline": pipeline}))


if __name__ == "__main__":
    main()
