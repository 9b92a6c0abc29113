"""The Python bindings against the command line, on the committed fixtures."""

import json
import threading

import numpy as np
import pytest

import monorange
from conftest import FIXTURES, objects_of, run_json


@pytest.fixture(scope="module")
def ranger():
    return monorange.Ranger()


def test_measure_gives_what_run_gives(ranger):
    photo = FIXTURES / "udacity" / "test1.jpg"
    image = monorange.read_image(str(photo))
    assert image.shape == (720, 1280, 3) and image.dtype == np.uint8
    record = ranger.measure(image)
    (cli,) = run_json(str(photo))
    assert objects_of(record) and objects_of(record) == objects_of(cli)
    assert (record["width"], record["height"]) == (1280, 720)


def test_run_yields_the_records_of_run_json(ranger):
    video = FIXTURES / "udacity" / "test_video.mp4"
    records = list(ranger.run(str(video)))
    cli = run_json(str(video))
    assert len(records) == len(cli) == 38
    assert [objects_of(r) for r in records] == [objects_of(r) for r in cli]


def test_keywords_are_settings_and_reach_the_pipeline():
    kitti = FIXTURES / "kitti"
    r = monorange.Ranger(camera=str(kitti / "calib" / "000010.txt"), estimator="pinhole", track=True, conf=0.4)
    record = r.measure(monorange.read_image(str(kitti / "image_2" / "000010.png")), ts_ms=0.0)
    (cli,) = run_json(str(kitti / "image_2" / "000010.png"), "--camera", str(kitti / "calib" / "000010.txt"),
                      "--estimator", "pinhole", "--track", "--conf", "0.4")
    assert objects_of(record) == objects_of(cli)
    assert all(o["method"].startswith("pinhole") for o in record["objects"])
    assert all(o["track_id"] is not None for o in record["objects"])
    s = monorange.Ranger(tracking={"fcw_ttc_s": 3.0}).settings
    assert "fcw_ttc_s = 3.0" in s.to_toml()


def test_settings_from_toml(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text("[detector]\nconf = 0.5\n[tracking]\nenabled = true\n")
    s = monorange.Settings.from_toml(str(path))
    assert "conf = 0.5" in s.to_toml()
    r = monorange.Ranger(config=str(path))
    assert '"enabled":true' in r.settings.to_json().replace(" ", "")
    path.write_text("[detector]\nconfidence = 0.5\n")
    with pytest.raises(monorange.InputError, match="m.toml"):
        monorange.Settings.from_toml(str(path))


def test_bad_input_raises_the_right_exception_naming_the_file(ranger, tmp_path):
    with pytest.raises(monorange.InputError, match="nothing-here.mp4"):
        list(ranger.run(str(tmp_path / "nothing-here.mp4")))
    broken = tmp_path / "broken.jpg"
    broken.write_bytes(b"not a jpeg")
    with pytest.raises(monorange.InputError, match="broken.jpg"):
        monorange.read_image(str(broken))
    with pytest.raises(monorange.InputError, match="broken.jpg"):
        list(ranger.run(str(broken)))
    with pytest.raises(monorange.InputError, match="HxWx3"):
        ranger.measure(np.zeros((10, 10), dtype=np.uint8))
    with pytest.raises(monorange.InputError, match="conf"):
        monorange.Ranger(conf=2.0)
    with pytest.raises(monorange.InputError, match="unknown setting"):
        monorange.Ranger(confidence=0.5)
    with pytest.raises(monorange.Error):
        monorange.Ranger(model=str(broken))
    assert issubclass(monorange.InputError, monorange.Error)
    assert issubclass(monorange.RuntimeMissingError, monorange.Error)


def test_frames_are_processed_with_the_interpreter_released(ranger):
    # While one thread measures, another one runs Python: it could not if the
    # interpreter were held for the whole inference.
    image = monorange.read_image(str(FIXTURES / "udacity" / "test1.jpg"))
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(1)

    t = threading.Thread(target=count)
    t.start()
    for _ in range(3):
        ranger.measure(image)
    done.set()
    t.join()
    assert len(ticks) > 1000


def test_self_calibration_is_a_keyword_and_its_mount_reaches_the_records():
    drive = FIXTURES / "udacity" / "solidWhiteRight.mp4"
    records = list(monorange.Ranger(hfov=60, self_calibrate=True).run(str(drive)))
    cli = run_json(str(drive), "--hfov", "60", "--self-calibrate")
    assert [r.get("camera_mount") for r in records] == [r.get("camera_mount") for r in cli]
    mounts = [r["camera_mount"] for r in records if "camera_mount" in r]
    assert mounts and 1.0 <= mounts[-1]["height_m"] <= 2.0
    assert "camera_mount" not in records[0]


def test_a_run_is_recorded_as_mcap_with_one_image_and_record_per_frame(ranger, tmp_path):
    from mcap.reader import make_reader

    video = FIXTURES / "udacity" / "test_video.mp4"
    path = tmp_path / "run.mcap"
    records = list(ranger.run(str(video), mcap=str(path)))
    by_topic = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            by_topic.setdefault(channel.topic, []).append((schema.name, message))
    assert len(records) == 38
    assert {name for name, _ in by_topic["/camera/image"]} == {"foxglove.CompressedImage"}
    assert len(by_topic["/camera/image"]) == len(by_topic["/scene"]) == len(records)
    recorded = [json.loads(m.data) for _, m in by_topic["/monorange/frame"]]
    assert [objects_of(r) for r in recorded] == [objects_of(r) for r in records]
    assert [m.log_time for _, m in by_topic["/camera/image"]] == [round(r["ts_ms"] * 1e6) for r in records]


def test_a_headway_alert_keeps_a_clip_as_run_events_does(tmp_path):
    import subprocess

    video = FIXTURES / "udacity" / "test_video.mp4"
    corridor = tmp_path / "corridor.toml"
    corridor.write_text('[road]\ncamera_estimate = "off"\n')
    clips = tmp_path / "clips"
    r = monorange.Ranger(config=str(corridor), track=True, ego_speed_kmh=100, lane_width_m=12, hmw_alert_s=1.2,
                         events_post_s=2.0)
    records = list(r.run(str(video), events=str(clips)))
    assert len(records) == 38
    alerts = [e for rec in records for e in rec["alert_events"] if e["level"] == "alert"]
    (video_clip,) = sorted(clips.glob("*.mp4"))
    sidecar = json.loads(video_clip.with_suffix(".json").read_text())
    assert sidecar["alerts"][0] == alerts[0] and sidecar["post_s"] == 2.0
    frames = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-show_entries", "stream=nb_read_frames",
                             "-of", "csv=p=0", str(video_clip)], capture_output=True, text=True, check=True)
    assert int(frames.stdout.strip()) == 38
    assert video_clip.with_suffix(".jpg").stat().st_size > 0
    with pytest.raises(monorange.InputError, match="track"):
        list(monorange.Ranger().run(str(video), events=str(tmp_path / "none")))


def test_a_network_stream_is_read_live_and_named_without_its_credentials():
    import socket
    import subprocess

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    video = FIXTURES / "udacity" / "test_video.mp4"
    server = subprocess.Popen(
        ["ffmpeg", "-nostdin", "-v", "error", "-re", "-i", str(video), "-map", "0:v:0", "-c", "copy",
         "-f", "mpegts", f"tcp://127.0.0.1:{port}?listen=1"])
    try:
        # Until ffmpeg listens (a trial connection would be its one client).
        needle = f":{port:04X} 00000000:0000 0A"
        for _ in range(400):
            if needle in open("/proc/net/tcp").read():
                break
            threading.Event().wait(0.05)
        r = monorange.Ranger(run={"stream_timeout_s": 5})
        records = []
        with pytest.raises(monorange.InputError) as ended:
            for record in r.run(f"tcp://viewer:hunter2@127.0.0.1:{port}"):
                records.append(record)
        # A live stream's end is its loss; the frames before it came.
        assert records and all(rec["source"] == f"tcp://***@127.0.0.1:{port}" for rec in records)
        assert [rec["frame"] for rec in records] == sorted(rec["frame"] for rec in records)
        assert "hunter2" not in str(ended.value) and "***@" in str(ended.value)
    finally:
        server.kill()
        server.wait()
