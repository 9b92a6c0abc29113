"""The package as a new user gets it: the wheel built, installed with pip into a fresh
virtual environment outside the checkout, no MONORANGE_* variable set. pip brings
the runtimes (the onnxruntime and openvino wheels, from the wheelhouse scripts/setup
filled, so that this needs no network); the user gives only the detector."""

import json
import os
import subprocess
import sys
from pathlib import Path

from conftest import FIXTURES, ROOT, objects_of

import monorange

PACKAGE = ROOT / "crates" / "monorange-py"
WHEELS = ROOT / ".monorange" / "wheels"
MODEL = ROOT / ".monorange" / "models" / "yolov12n.onnx"

MEASURE = """
import json, sys
import monorange
r = monorange.Ranger(model=sys.argv[1])
record = r.measure(monorange.read_image(sys.argv[2]))
print(json.dumps({"record": record, "libraries": monorange.runtime_libraries(), "module": monorange.__file__}))
"""


def clean_env(**extra):
    """The environment of a user who never ran scripts/setup."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("MONORANGE_") and k not in ("ORT_DYLIB_PATH", "VIRTUAL_ENV", "PYTHONPATH")}
    env.update(extra)
    return env


def test_the_wheel_installs_alone_and_measures_given_only_the_model(tmp_path):
    assert WHEELS.is_dir() and MODEL.is_file(), "scripts/setup fills .monorange/"
    maturin = Path(sys.executable).parent / "maturin"
    dist = tmp_path / "dist"
    built = subprocess.run([str(maturin), "build", "--release", "--quiet", "--out", str(dist)],
                           cwd=PACKAGE, capture_output=True, text=True)
    assert built.returncode == 0, built.stderr
    (wheel,) = dist.glob("monorange-*.whl")

    venv = tmp_path / "venv"
    base = getattr(sys, "_base_executable", sys.executable)
    subprocess.run([base, "-m", "venv", str(venv)], check=True, env=clean_env())
    python = venv / "bin" / "python"
    installed = subprocess.run(
        [str(python), "-m", "pip", "install", "--quiet", "--no-index", "--find-links", str(WHEELS), str(wheel)],
        capture_output=True, text=True, env=clean_env())
    assert installed.returncode == 0, installed.stderr

    photo = FIXTURES / "udacity" / "test1.jpg"
    home = tmp_path / "home"
    home.mkdir()
    out = subprocess.run([str(python), "-c", MEASURE, str(MODEL), str(photo)], cwd=home,
                         capture_output=True, text=True, env=clean_env(HOME=str(home)))
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    site = str(venv)
    assert got["module"].startswith(site), got["module"]
    # The libraries are the ones pip put in the fresh venv, not the checkout's.
    for name in ("onnxruntime", "openvino"):
        assert got["libraries"][name] and got["libraries"][name].startswith(site), got["libraries"]
    here = monorange.Ranger(model=str(MODEL)).measure(monorange.read_image(str(photo)))
    assert objects_of(got["record"]) and objects_of(got["record"]) == objects_of(here)


    # With no model named, the one thing missing is named.
    script = "import monorange\ntry:\n    monorange.Ranger()\nexcept monorange.RuntimeMissingError as e:\n    print(e)\n"
    out = subprocess.run([str(python), "-c", script], cwd=home, capture_output=True, text=True,
                         env=clean_env(HOME=str(home)))
    assert out.returncode == 0, out.stderr
    assert "yolov12n.onnx" in out.stdout and "MONORANGE_MODEL" in out.stdout, out.stdout
