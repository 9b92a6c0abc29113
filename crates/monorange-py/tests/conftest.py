import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
FIXTURES = ROOT / "fixtures"


def cli_binary() -> Path:
    path = Path(os.environ.get("MONORANGE_BIN", ROOT / "target" / "debug" / "monorange"))
    if not path.exists():
        pytest.fail(f"{path} is missing: build it with cargo build --bin monorange (scripts/test does)")
    return path


def run_json(*args: str):
    """`monorange run ... --json -` as a list of frame records."""
    out = subprocess.run([str(cli_binary()), "run", *args, "--json", "-", "-q"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return [json.loads(line) for line in out.stdout.splitlines()]


def objects_of(record):
    """What must agree: class, box and distance of every object."""
    return [(o["class"], o["box"], o["distance_m"], o["distance_sigma_m"]) for o in record["objects"]]
