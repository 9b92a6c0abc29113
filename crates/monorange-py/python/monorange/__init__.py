"""monorange: how far away the cars, trucks, people and cyclists are, from one camera.

    import monorange
    r = monorange.Ranger(camera="calib.txt", estimator="learned", track=True)
    record = r.measure(image)          # HxWx3 uint8 RGB -> dict, the `run --json` schema
    for record in r.run("dashcam.mp4"):
        ...

Any setting of the `--config` file is a keyword: by its key when that names one
setting (``conf=0.3``, ``ego_speed_kmh=90``), as ``section={...}``
(``tracking={"fcw_ttc_s": 3.0}``), or from a file (``config="monorange.toml"``).
A few keywords follow the command line's flags: ``camera`` (a camera file), ``hfov``,
``track``, ``describe_every``. ``self_calibrate=True`` finds the camera's height and pitch
from the cars it sees, as `run --self-calibrate` does (records then carry ``camera_mount``).

The runtimes come with the package (the ``onnxruntime`` and ``openvino`` wheels); the
detector is the one thing to give: ``model="yolov12n.onnx"``, ``MONORANGE_MODEL``, or a
checkout's ``.monorange/`` (``scripts/setup``). ``monorange.runtime_libraries()`` says
which libraries will be loaded.
"""

from __future__ import annotations

import json
from typing import Any, Dict, Iterator, Optional

from . import _runtimes

# Before the native module reads the environment: the runtimes pip installed.
_runtimes.point_at_installed()

from . import _native  # noqa: E402
from ._native import Error, InputError, RuntimeMissingError, Settings  # noqa: E402

__all__ = ["Ranger", "Settings", "Error", "InputError", "RuntimeMissingError", "read_image", "runtime_libraries"]

runtime_libraries = _runtimes.libraries

# Keywords named after the command line's flags.
_FLAG_KEYS = {
    "camera": ("camera", "file"),
    "hfov": ("camera", "hfov_deg"),
    "track": ("tracking", "enabled"),
    "describe_every": ("describe", "every_s"),
}


def _defaults() -> Dict[str, Dict[str, Any]]:
    return json.loads(_native.default_settings_json())


def _settings(config: Optional[str], settings: Optional[Settings], keywords: Dict[str, Any]) -> Settings:
    """Settings from a file or object, with keywords over them."""
    if config is not None and settings is not None:
        raise InputError("give config (a file) or settings (an object), not both")
    base = settings if settings is not None else (Settings.from_toml(str(config)) if config is not None else None)
    tree = json.loads(base.to_json()) if base is not None else _defaults()
    sections = _defaults()
    owners: Dict[str, list] = {}
    for section, keys in sections.items():
        for key in keys:
            owners.setdefault(key, []).append(section)
    for name, value in keywords.items():
        if name in sections and isinstance(value, dict):
            tree[name].update(value)
        elif name in _FLAG_KEYS:
            section, key = _FLAG_KEYS[name]
            tree[section][key] = str(value) if key == "file" else value
        elif len(owners.get(name, [])) == 1:
            tree[owners[name][0]][name] = value
        elif name in owners:
            raise InputError(f"setting '{name}' is in several sections ({', '.join(owners[name])}): "
                             f"give it as {owners[name][0]}={{'{name}': ...}}")
        else:
            raise InputError(f"unknown setting '{name}'; the settings are: {', '.join(sorted(owners))}")
    return Settings.from_json(json.dumps(tree))


def read_image(path: str):
    """An image file as an HxWx3 uint8 RGB numpy array (EXIF orientation applied)."""
    import numpy as np

    data, height, width = _native.read_image(str(path))
    return np.frombuffer(data, dtype=np.uint8).reshape(height, width, 3)


class Ranger:
    """The monorange pipeline: a detector, a camera, a distance estimator and, when
    asked, tracking and scene descriptions. One model is loaded per Ranger."""

    def __init__(self, config: Optional[str] = None, settings: Optional[Settings] = None, **keywords: Any):
        self.settings = _settings(config, settings, keywords)
        self._native = _native.Ranger(self.settings)

    def measure(self, image, ts_ms: Optional[float] = None, source: str = "array") -> Dict[str, Any]:
        """One frame, HxWx3 uint8 RGB (a numpy array or anything numpy takes), to its
        frame record. Frames given in turn share tracks; ``ts_ms`` is the frame's
        time (default: the wall clock), which tracking uses."""
        import numpy as np

        array = np.asarray(image)
        if array.ndim != 3 or array.shape[2] != 3 or array.dtype != np.uint8:
            raise InputError(f"{source}: expected an HxWx3 uint8 RGB image, got shape {array.shape} of {array.dtype}")
        pixels = np.ascontiguousarray(array)  # no copy when it already is
        return json.loads(self._native.measure_rgb(pixels, array.shape[0], array.shape[1], ts_ms, source))

    def run(self, path: str, mcap: Optional[str] = None, events: Optional[str] = None) -> Iterator[Dict[str, Any]]:
        """Every frame record of a file, folder or camera, as it is processed. An
        input or item that cannot be read raises InputError (after the good frames).
        ``mcap="run.mcap"`` (or the ``mcap`` setting) also records the run there, as
        `run --mcap` does; ``events="clips"`` (or the ``events`` setting, with
        ``track=True``) keeps the seconds around each alert there, as `run --events`
        does (``events_pre_s``, ``events_post_s`` and ``events_max_mb`` are settings
        too). Both are complete once the iterator is exhausted."""
        for line in self._native.run(str(path), None if mcap is None else str(mcap),
                                     None if events is None else str(events)):
            yield json.loads(line)

    def reset(self) -> None:
        """Starts tracks afresh, as for a new camera or video."""
        self._native.reset()
