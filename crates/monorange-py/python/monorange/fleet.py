"""Fleet-scale batch ranging on Ray.

    python -m monorange.fleet INPUT... --out DIR [--address ray://HOST:PORT | auto]
                              [--workers N] [--camera FILE] [--config FILE]

Ray Data reads the list of inputs (videos, images, folders of images), a pool of
actors each holding one Ranger (one loaded model) ranges every frame, and the results
land in DIR/objects.parquet (a row per object) and DIR/errors.parquet (a row per
input that failed, with its message); the job goes on past a failed input. Without
--address a local Ray is started on this machine; with one, the same command runs on
an existing cluster (`ray start --head`, KubeRay): actors are spread over its nodes.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any, Dict, List

OBJECT_COLUMNS = [
    ("source", "string"), ("frame", "int64"), ("ts_ms", "float64"), ("class", "string"), ("score", "float64"),
    ("x1", "float64"), ("y1", "float64"), ("x2", "float64"), ("y2", "float64"),
    ("distance_m", "float64"), ("distance_sigma_m", "float64"), ("track_id", "int64"), ("ttc_s", "float64"),
]
ERROR_COLUMNS = [("source", "string"), ("message", "string")]


def object_rows(record: Dict[str, Any]) -> List[Dict[str, Any]]:
    """The rows of one frame record: one per object."""
    rows = []
    for o in record["objects"]:
        x1, y1, x2, y2 = o["box"]
        rows.append({
            "source": record["source"], "frame": record["frame"], "ts_ms": record["ts_ms"],
            "class": o["class"], "score": o["score"], "x1": x1, "y1": y1, "x2": x2, "y2": y2,
            "distance_m": o["distance_m"], "distance_sigma_m": o["distance_sigma_m"],
            "track_id": o["track_id"], "ttc_s": o["ttc_s"],
        })
    return rows


class RangeInputs:
    """A Ray actor: one Ranger, many inputs."""

    def __init__(self, settings_json: str):
        import monorange

        self.ranger = monorange.Ranger(settings=monorange.Settings.from_json(settings_json))

    def __call__(self, batch: Dict[str, Any]) -> Dict[str, Any]:
        import monorange

        out: Dict[str, List[Any]] = {name: [] for name, _ in OBJECT_COLUMNS}
        out["kind"], out["message"] = [], []
        for path in batch["path"]:
            try:
                rows = [row for record in self.ranger.run(str(path)) for row in object_rows(record)]
                self.ranger.reset()
            except monorange.Error as e:
                rows = [{"source": str(path), "message": str(e)}]
            for row in rows:
                kind = "error" if "message" in row else "object"
                out["kind"].append(kind)
                out["message"].append(row.get("message"))
                for name, _ in OBJECT_COLUMNS:
                    out[name].append(row.get(name))
        return out


def _schema(columns):
    import pyarrow as pa

    return pa.schema([(name, getattr(pa, kind)()) for name, kind in columns])


def _write(dataset, kind: str, columns, path: str) -> int:
    """The rows of one kind as one Parquet file."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    names = [name for name, _ in columns]
    batches = [
        pa.Table.from_pydict({n: [r[n] for r in rows] for n in names}, schema=_schema(columns))
        for rows in ([r for r in chunk if r["kind"] == kind] for chunk in _chunks(dataset))
    ]
    table = pa.concat_tables(batches) if batches else _schema(columns).empty_table()
    pq.write_table(table, path)
    return table.num_rows


def _chunks(dataset, size: int = 10_000):
    chunk = []
    for row in dataset.iter_rows():
        chunk.append(row)
        if len(chunk) >= size:
            yield chunk
            chunk = []
    if chunk:
        yield chunk


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m monorange.fleet", description=__doc__.split("\n\n")[0])
    parser.add_argument("inputs", nargs="+", help="videos, images or folders of images")
    parser.add_argument("--out", required=True, help="folder for objects.parquet and errors.parquet")
    parser.add_argument("--address", help="an existing Ray cluster (ray://HOST:PORT, or auto)")
    parser.add_argument("--workers", type=int, default=1, help="actors, each with its own model (default 1)")
    parser.add_argument("--camera", help="camera TOML or KITTI calibration file")
    parser.add_argument("--config", help="settings TOML (the --config of monorange run)")
    args = parser.parse_args(argv)

    import ray

    import monorange

    keywords = {"camera": args.camera} if args.camera else {}
    # Settings only on the driver: the models load in the actors.
    settings_json = monorange._settings(args.config, None, keywords).to_json()
    if args.address:
        ray.init(address=args.address)
    else:
        ray.init(num_cpus=max(args.workers, os.cpu_count() or 1), include_dashboard=False, log_to_driver=False)
    paths = [{"path": os.path.abspath(p)} for p in args.inputs]
    ds = ray.data.from_items(paths, override_num_blocks=len(paths)).map_batches(
        RangeInputs,
        fn_constructor_kwargs={"settings_json": settings_json},
        batch_size=1,
        concurrency=args.workers,
        num_cpus=1,
    ).materialize()
    os.makedirs(args.out, exist_ok=True)
    objects = _write(ds, "object", OBJECT_COLUMNS, os.path.join(args.out, "objects.parquet"))
    errors = _write(ds, "error", ERROR_COLUMNS, os.path.join(args.out, "errors.parquet"))
    print(f"monorange.fleet: {len(paths)} input(s): {objects} object row(s), {errors} failed input(s) -> {args.out}",
          file=sys.stderr)
    ray.shutdown()
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
