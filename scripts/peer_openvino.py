#!/usr/bin/env python3
"""The same job as `monorange run VIDEO --out OUT.mp4 --json OUT.jsonl`, written the way
a capable Python engineer would write it for speed: OpenCV decodes, letterboxes, draws
and encodes; OpenVINO runs the network in bf16 with its pre-processing built into the
graph (u8 BGR NHWC in: no numpy normalisation), two requests in flight. It is the
strong peer `scripts/bench` compares monorange to.

  peer_openvino.py MODEL VIDEO [--frames N] [--requests N] [--precision bf16|f32]

MODEL is the network at the input size monorange runs the video at (384x640 for 720p),
so that both run the same graph. Prints one JSON object: frames, wall time, FPS.
"""
import argparse
import json
import os
import tempfile
import time

import cv2
import numpy as np
import openvino as ov
from openvino.preprocess import ColorFormat, PrePostProcessor

from peer_python import postprocess  # the same decoding and NMS as the plain peer

CAR_HEIGHT_M = 1.53  # the same pinhole prior monorange uses for cars


def compile_model(path, precision, requests):
    core = ov.Core()
    model = core.read_model(path)
    ppp = PrePostProcessor(model)
    ppp.input().tensor().set_element_type(ov.Type.u8).set_layout(ov.Layout("NHWC")).set_color_format(ColorFormat.BGR)
    ppp.input().model().set_layout(ov.Layout("NCHW"))
    ppp.input().preprocess().convert_element_type(ov.Type.f32).convert_color(ColorFormat.RGB).scale(255.0)
    model = ppp.build()
    config = {"INFERENCE_PRECISION_HINT": precision}
    if requests > 1:
        config.update({"PERFORMANCE_HINT": "THROUGHPUT", "NUM_STREAMS": str(requests)})
    else:
        config["PERFORMANCE_HINT"] = "LATENCY"
    compiled = core.compile_model(model, "CPU", config)
    _, h, w, _ = compiled.input(0).shape
    return compiled, int(h), int(w)


def letterbox(bgr, h_in, w_in):
    h, w = bgr.shape[:2]
    scale = min(w_in / w, h_in / h)
    nw, nh = round(w * scale), round(h * scale)
    resized = cv2.resize(bgr, (nw, nh), interpolation=cv2.INTER_LINEAR)
    px, py = (w_in - nw) // 2, (h_in - nh) // 2
    padded = cv2.copyMakeBorder(resized, py, h_in - nh - py, px, w_in - nw - px, cv2.BORDER_CONSTANT, value=(114, 114, 114))
    return padded[None], scale, px, py


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("model")
    ap.add_argument("video")
    ap.add_argument("--frames", type=int, default=0)
    ap.add_argument("--requests", type=int, default=2)
    ap.add_argument("--precision", default="bf16")
    args = ap.parse_args()

    compiled, h_in, w_in = compile_model(args.model, args.precision, args.requests)
    requests = [compiled.create_infer_request() for _ in range(max(args.requests, 1))]
    cap = cv2.VideoCapture(args.video)
    fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
    w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    fx = (w / 2) / np.tan(np.radians(65.5) / 2)
    with tempfile.TemporaryDirectory() as tmp:
        writer = cv2.VideoWriter(os.path.join(tmp, "out.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
        jsonl = open(os.path.join(tmp, "out.jsonl"), "w")
        in_flight = []  # (request, frame, index, scale, px, py), oldest first
        frames = 0

        def finish():
            request, frame, index, scale, px, py = in_flight.pop(0)
            request.wait()
            objects = []
            for x1, y1, x2, y2, score, c in postprocess(request.get_output_tensor(0).data, scale, px, py):
                d = CAR_HEIGHT_M * fx / max(y2 - y1, 1.0)
                objects.append({"class_id": c, "score": score, "box": [x1, y1, x2, y2], "distance_m": d})
                cv2.rectangle(frame, (int(x1), int(y1)), (int(x2), int(y2)), (0, 255, 0), 2)
                cv2.putText(frame, f"{d:.1f} m", (int(x1), max(int(y1) - 4, 10)), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 255, 0), 2)
            writer.write(frame)
            jsonl.write(json.dumps({"frame": index, "objects": objects}) + "\n")

        t_start = time.perf_counter()
        while args.frames <= 0 or frames < args.frames:
            ok, frame = cap.read()
            if not ok:
                break
            tensor, scale, px, py = letterbox(frame, h_in, w_in)
            request = requests[frames % len(requests)]
            if len(in_flight) == len(requests):
                finish()
            request.set_input_tensor(ov.Tensor(tensor))
            request.start_async()
            in_flight.append((request, frame, frames, scale, px, py))
            frames += 1
        while in_flight:
            finish()
        wall = time.perf_counter() - t_start
        writer.release()
        jsonl.close()
    print(json.dumps({
        "runtime": f"OpenVINO {ov.__version__} (Python, {args.precision}, {len(requests)} requests), OpenCV {cv2.__version__}",
        "input": f"{h_in}x{w_in}",
        "frames": frames,
        "wall_s": wall,
        "frames_per_s": frames / wall,
    }))


if __name__ == "__main__":
    main()
