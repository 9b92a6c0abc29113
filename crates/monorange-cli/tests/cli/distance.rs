//! `fit`, `eval` and `calibrate` on the real binary, with a sample of KITTI labels
//! and the committed KITTI photos.

use std::path::Path;

use serde_json::Value;

use super::common::{assert_clear_failure, fixture, monorange, stderr};

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn sample_csv() -> String {
    fixture("kitti/objects-sample.csv")
}

fn eval_json(args: &[&str]) -> Value {
    let mut all = vec!["eval"];
    all.extend_from_slice(args);
    all.push("--json");
    let o = monorange(&all);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_str(&stdout(&o)).expect("eval --json prints JSON")
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

#[test]
fn fit_prints_the_regression_statistics_and_ranks_the_forms() {
    let o = monorange(&["fit", &sample_csv(), "--form", "interaction"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    for needle in [
        "height*width",
        "std. error",
        "P>|t|",
        "adjusted R²",
        "residual std. error",
        "Breusch–Pagan",
        "VIF:",
    ] {
        assert!(text.contains(needle), "no {needle:?} in:\n{text}");
    }
    let o = monorange(&["fit", &sample_csv(), "--form", "all"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    // The table is ranked by adjusted R², highest first.
    let adj: Vec<f64> = text
        .lines()
        .filter(|l| l.contains(" d = ") || l.contains("ln d = "))
        .map(|l| l.split_whitespace().rev().nth(2).unwrap().parse().unwrap())
        .collect();
    assert_eq!(adj.len(), 5, "{text}");
    assert!(adj.windows(2).all(|w| w[0] >= w[1]), "{adj:?}");
}

#[test]
fn a_fitted_model_file_is_scored_by_eval_and_beats_the_papers_form_on_held_out_frames() {
    let dir = tempfile::tempdir().unwrap();
    let learned = dir.path().join("learned.json");
    let linear = dir.path().join("linear.json");
    let csv = sample_csv();
    let o = monorange(&[
        "fit",
        &csv,
        "--form",
        "learned",
        "--fold",
        "0/3",
        "--out",
        learned.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = monorange(&[
        "fit",
        &csv,
        "--form",
        "linear",
        "--fold",
        "0/3",
        "--out",
        linear.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (l, r) = (learned.to_str().unwrap(), linear.to_str().unwrap());
    let j = eval_json(&[
        &csv,
        "--fold",
        "0/3",
        "--estimator",
        l,
        "--estimator",
        r,
        "--estimator",
        "pinhole-height",
    ]);
    let car = |name: &str| j["estimators"][name]["by_class"]["Car"].clone();
    for name in [l, r, "pinhole-height"] {
        let c = car(name);
        assert!(c["n"].as_u64().unwrap() >= 30, "{c}");
        for key in ["abs_rel", "delta1", "rmse", "mae"] {
            assert!(c[key].is_number(), "no {key} in {c}");
        }
        assert!(j["estimators"][name]["by_range"]["20-40"]["n"].as_u64().unwrap() > 0);
        assert!(j["estimators"][name]["clean"]["overall"]["n"].as_u64().unwrap() > 0);
    }
    let abs_rel = |name: &str| car(name)["abs_rel"].as_f64().unwrap();
    assert!(
        abs_rel(l) < abs_rel(r),
        "learned {} vs linear {}",
        abs_rel(l),
        abs_rel(r)
    );
    assert!(
        abs_rel(l) < abs_rel("pinhole-height"),
        "learned {} vs pinhole {}",
        abs_rel(l),
        abs_rel("pinhole-height")
    );
}

#[test]
fn drive_folds_split_the_rows_whole_and_say_so() {
    let csv = sample_csv();
    let held = |k: u32| -> serde_json::Value {
        let fold = format!("{k}/3");
        let o = monorange(&[
            "eval",
            &csv,
            "--fold",
            &fold,
            "--group-by",
            "drive",
            "--estimator",
            "pinhole",
            "--json",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let folds: Vec<serde_json::Value> = (0..3).map(held).collect();
    assert!(folds.iter().all(|j| j["group_by"] == "drive"), "{}", folds[0]);
    let scored: Vec<u64> = folds
        .iter()
        .map(|j| j["estimators"]["pinhole"]["scored"].as_u64().unwrap())
        .collect();
    // Every row lands in one fold, and no fold is empty.
    let o = monorange(&["eval", &csv, "--estimator", "pinhole", "--json"]);
    let all: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        scored.iter().sum::<u64>(),
        all["estimators"]["pinhole"]["scored"].as_u64().unwrap()
    );
    assert!(scored.iter().all(|n| *n > 0), "{scored:?}");
}

#[test]
fn eval_without_an_estimator_scores_the_default_and_the_shipped_model_is_accurate() {
    let j = eval_json(&[&sample_csv()]);
    let names: Vec<&String> = j["estimators"].as_object().unwrap().keys().collect();
    assert_eq!(names, ["learned"]);
    // The sample is part of the training data, so this checks that the shipped model
    // loads and works, not how well it generalises (the README has the held-out table).
    let car = &j["estimators"]["learned"]["by_class"]["Car"];
    assert!(car["abs_rel"].as_f64().unwrap() < 0.085, "{car}");
    // Tram and Misc are reported but not scored.
    assert!(j["estimators"]["learned"]["by_class"].get("Tram").is_none());
    // Positions beside the axis are scored against the labels' x (every scored row
    // has one); within 10-20 m the median is a quarter of a metre.
    let lateral = &j["estimators"]["learned"]["lateral"];
    assert_eq!(lateral["n"], j["estimators"]["learned"]["estimated"], "{lateral}");
    let band = &j["estimators"]["learned"]["lateral_by_range"]["10-20"];
    assert!(band["median_abs_m"].as_f64().unwrap() < 0.35, "{band}");
    assert!(band["p90_abs_m"].as_f64().unwrap() >= band["median_abs_m"].as_f64().unwrap());
}

#[test]
fn eval_writes_every_scored_object_and_still_prints_its_figures_when_it_cannot() {
    let dir = tempfile::tempdir().unwrap();
    let objects = dir.path().join("objects.csv");
    let o = monorange(&[
        "eval",
        &sample_csv(),
        "--estimator",
        "learned",
        "--estimator",
        "pinhole",
        "--objects",
        objects.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: Value = serde_json::from_str(&stdout(&o)).unwrap();
    let text = std::fs::read_to_string(&objects).unwrap();
    let mut rows = text.lines();
    assert_eq!(
        rows.next(),
        Some("estimator,frame,class,x1,y1,x2,y2,clean,truth_m,estimate_m,sigma_m")
    );
    let rows: Vec<Vec<&str>> = rows.map(|r| r.split(',').collect()).collect();
    for name in ["learned", "pinhole"] {
        let mine: Vec<&Vec<&str>> = rows.iter().filter(|r| r[0] == name).collect();
        let report = &j["estimators"][name];
        assert_eq!(mine.len() as u64, report["scored"].as_u64().unwrap(), "{name}");
        // The file's Car rows give back the table's Car AbsRel.
        let cars: Vec<(f64, f64)> = mine
            .iter()
            .filter(|r| r[2] == "Car" && !r[9].is_empty())
            .map(|r| (r[8].parse().unwrap(), r[9].parse().unwrap()))
            .collect();
        let abs_rel = cars.iter().map(|(t, e)| (e - t).abs() / t).sum::<f64>() / cars.len() as f64;
        let want = report["by_class"]["Car"]["abs_rel"].as_f64().unwrap();
        assert!((abs_rel - want).abs() < 1e-3, "{name}: {abs_rel} against {want}");
    }
    // A folder where the file should be: the figures still come, then a failure.
    let o = monorange(&[
        "eval",
        &sample_csv(),
        "--objects",
        dir.path().to_str().unwrap(),
        "--json",
    ]);
    assert!(!o.status.success());
    assert!(stdout(&o).contains("\"by_class\""), "the figures are printed first");
    assert!(
        stderr(&o).contains("--objects") && stderr(&o).contains("cannot write"),
        "{}",
        stderr(&o)
    );
}

/// A page as headless Chromium builds it: the DOM after its scripts and styles.
fn browser_dom(page: &Path) -> String {
    let dom = std::process::Command::new("chromium")
        .args(["--headless=new", "--no-sandbox", "--disable-gpu", "--dump-dom"])
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("chromium runs (scripts/setup installs Debian's chromium)");
    String::from_utf8_lossy(&dom.stdout).into_owned()
}

/// The page's SVG plots, each checked to have marks drawn on it.
fn drawn_plots(dom: &str) -> usize {
    let plots: Vec<&str> = dom.split("<svg").skip(1).collect();
    for plot in &plots {
        let marks = plot.matches("<circle").count() + plot.matches("<rect").count() + plot.matches("<polyline").count();
        assert!(marks > 5, "a plot without marks: {}", &plot[..plot.len().min(500)]);
    }
    plots.len()
}

#[test]
fn the_report_page_loads_in_a_real_browser_with_every_plot_drawn() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    let args = [
        "eval",
        &sample_csv(),
        "--estimator",
        "learned",
        "--estimator",
        "pinhole",
    ];
    let o = monorange(&[&args[..], &["--report", report.to_str().unwrap()]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let dom = browser_dom(&report.join("index.html"));
    // Two estimators, three plots each, every one with its marks and axis titles.
    assert_eq!(drawn_plots(&dom), 6, "{}", &dom[..dom.len().min(2000)]);
    assert_eq!(dom.matches("true distance, m").count(), 2);
    assert_eq!(dom.matches("class=\"sigma\"").count(), 2, "a sigma table per estimator");
    assert!(dom.contains("within 1 sigma"));
    // The tables' numbers are eval --json's.
    let j = eval_json(&args[1..]);
    for name in ["learned", "pinhole"] {
        let figures = &j["estimators"][name];
        for (class, c) in figures["sigma_coverage"].as_object().unwrap() {
            let row = format!(
                "<td>{class}</td><td>{}</td><td>{:.1} %</td><td>{:.1} %</td>",
                c["n"],
                c["within_1_sigma"].as_f64().unwrap() * 100.0,
                c["within_2_sigma"].as_f64().unwrap() * 100.0
            );
            assert!(dom.contains(&row), "{name} {class}: {row}");
        }
        let days = figures["by_day"].as_object().unwrap();
        assert!(!days.is_empty());
        for (day, m) in days {
            let cell = format!(
                "{:.3} / {:.2} ({})",
                m["abs_rel"].as_f64().unwrap(),
                m["delta1"].as_f64().unwrap(),
                m["n"]
            );
            assert!(
                dom.contains(day.as_str()) && dom.contains(&cell),
                "{name} {day}: {cell}"
            );
        }
    }
}

#[test]
fn the_fit_page_shows_the_coefficients_printed_and_the_residual_plots() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("fit");
    let o = monorange(&[
        "fit",
        &sample_csv(),
        "--form",
        "interaction",
        "--report",
        report.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let dom = browser_dom(&report.join("index.html"));
    // Against the fitted values, against h, w and h*w, and the distribution.
    assert_eq!(drawn_plots(&dom), 5, "{}", &dom[..dom.len().min(2000)]);
    assert!(dom.contains("residuals against fitted values") && dom.contains("residuals against height*width"));
    // Every coefficient and standard error printed is in the page's table.
    let printed = stdout(&o);
    let mut rows = 0;
    for line in printed.lines().filter(|l| {
        l.starts_with("const ") || l.starts_with("height ") || l.starts_with("width ") || l.starts_with("height*width ")
    }) {
        let cells: Vec<&str> = line.split_whitespace().collect();
        let row = format!("<td>{}</td><td>{}</td><td>{}</td>", cells[0], cells[1], cells[2]);
        assert!(dom.contains(&row), "{row} not in the page");
        rows += 1;
    }
    assert_eq!(rows, 4, "{printed}");

    let all = dir.path().join("all");
    let o = monorange(&["fit", &sample_csv(), "--form", "all", "--report", all.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let dom = browser_dom(&all.join("index.html"));
    assert!(dom.contains("class=\"ranking\""));
    // Five forms: each its fitted-value and distribution plots, and one per regressor.
    assert_eq!(drawn_plots(&dom), 5 * 2 + (2 + 3 + 1 + 1 + 2));

    let o = monorange(&[
        "fit",
        &sample_csv(),
        "--form",
        "learned",
        "--out",
        "/dev/null",
        "--report",
        all.to_str().unwrap(),
    ]);
    assert_clear_failure(&o, "--report");
}

#[test]
fn eval_on_labelled_photos_scores_the_detectors_own_boxes() {
    let j = eval_json(&[&fixture("kitti"), "--estimator", "learned", "--estimator", "pinhole"]);
    let recall = &j["detection"]["by_class"]["Car"];
    assert!(recall["clear_labelled"].as_u64().unwrap() >= 5, "{recall}");
    assert!(
        recall["clear_matched"].as_u64().unwrap() * 10 >= recall["clear_labelled"].as_u64().unwrap() * 8,
        "{recall}"
    );
    let car = &j["estimators"]["learned"]["by_class"]["Car"];
    assert_eq!(car["n"], recall["matched"], "every matched car is scored");
    assert!(car["abs_rel"].as_f64().unwrap() < 0.2, "{car}");
    // The detector's boxes placed beside the axis, against the label files' x.
    let lateral = &j["estimators"]["learned"]["lateral"];
    assert!(lateral["median_abs_m"].as_f64().unwrap() < 0.6, "{lateral}");
}

#[test]
fn bad_datasets_name_the_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let cam = write(
        dir.path(),
        "cam.toml",
        "fx = 1000.0\nfy = 1000.0\ncx = 640.0\ncy = 360.0\nwidth = 1280\nheight = 720\n",
    );
    let missing = write(dir.path(), "missing.csv", "class,x1,y1,x2,distance_m\ncar,1,2,3,4\n");
    let o = monorange(&["eval", &missing, "--camera", &cam]);
    assert_clear_failure(&o, "missing.csv");
    assert!(
        stderr(&o).contains("line 1") && stderr(&o).contains("y2"),
        "{}",
        stderr(&o)
    );

    let text = write(
        dir.path(),
        "text.csv",
        "class,x1,y1,x2,y2,distance_m\ncar,1,2,30,40,5\ncar,1,2,30,forty,5\n",
    );
    let o = monorange(&["eval", &text, "--camera", &cam]);
    assert_clear_failure(&o, "text.csv");
    assert!(
        stderr(&o).contains("line 3") && stderr(&o).contains("column y2") && stderr(&o).contains("forty"),
        "{}",
        stderr(&o)
    );

    // Unusable rows are skipped, counted and named; the good rows are still scored.
    let rows = "class,x1,y1,x2,y2,distance_m\ncar,100,100,200,160,12\ncar,100,100,100,160,12\ncar,100,100,200,160,-3\nspaceship,1,1,50,50,9\ncar,300,100,380,150,20\n";
    let skips = write(dir.path(), "skips.csv", rows);
    let o = monorange(&["eval", &skips, "--camera", &cam, "--estimator", "pinhole"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("skipped 3 row(s)"), "{err}");
    for needle in [
        "line 3 column x2",
        "line 4 column distance_m",
        "line 5 column class: unknown class 'spaceship'",
    ] {
        assert!(err.contains(needle), "no {needle:?} in {err}");
    }
    assert!(stdout(&o).contains("2 rows scored"), "{}", stdout(&o));

    let no_camera = write(
        dir.path(),
        "nocam.csv",
        "class,x1,y1,x2,y2,distance_m\ncar,1,2,30,40,5\n",
    );
    assert_clear_failure(&monorange(&["eval", &no_camera]), "--camera");
}

#[test]
fn a_model_file_of_another_format_version_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("m.json");
    let o = monorange(&[
        "fit",
        &sample_csv(),
        "--form",
        "linear",
        "--out",
        model.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&model).unwrap();
    assert!(text.contains("\"version\":1"), "{text}");
    let future = write(
        dir.path(),
        "future.json",
        &text.replace("\"version\":1", "\"version\":2"),
    );
    let o = monorange(&["eval", &sample_csv(), "--estimator", &future]);
    assert_clear_failure(&o, "future.json");
    assert!(stderr(&o).contains("version 2"), "{}", stderr(&o));
    let junk = write(dir.path(), "junk.json", "{\"hello\": 1}");
    assert_clear_failure(&monorange(&["eval", &sample_csv(), "--estimator", &junk]), "junk.json");
}

/// Calibrate from a photo of a car of known height at a known distance, then measure
/// that box with the written camera: the distance comes back.
#[test]
fn calibration_round_trips_through_the_camera_file() {
    let dir = tempfile::tempdir().unwrap();
    let cam = dir.path().join("cam.toml");
    // A car box in KITTI frame 000010; 1.53 m is the pinhole estimator's car height.
    let (box_text, height_px) = ("354.43,185.52,549.52,294.49", 294.49 - 185.52);
    let true_focal_px = 721.5377;
    let distance_m = true_focal_px * 1.53 / height_px;
    let o = monorange(&[
        "calibrate",
        "--photo",
        &fixture("kitti/image_2/000010.png"),
        "--distance-m",
        &distance_m.to_string(),
        "--box",
        box_text,
        "--object-height-m",
        "1.53",
        "--out",
        cam.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let toml: toml::Value = toml::from_str(&std::fs::read_to_string(&cam).unwrap()).unwrap();
    let fx = toml["fx"].as_float().unwrap();
    assert!((fx / true_focal_px - 1.0).abs() < 0.01, "fx {fx}");
    assert_eq!(toml["width"].as_integer(), Some(1242));

    let rows = format!("class,x1,y1,x2,y2,distance_m\ncar,{box_text},{distance_m}\n");
    let csv = write(dir.path(), "one.csv", &rows);
    let j = eval_json(&[&csv, "--camera", cam.to_str().unwrap(), "--estimator", "pinhole-height"]);
    let abs_rel = j["estimators"]["pinhole-height"]["overall"]["abs_rel"]
        .as_f64()
        .unwrap();
    assert!(abs_rel < 0.01, "{abs_rel}");
}

#[test]
fn calibration_from_lens_specs_and_detected_objects() {
    let o = monorange(&["calibrate", "--focal-35mm", "29", "--resolution", "4032x3024"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let toml: toml::Value = toml::from_str(&stdout(&o)).unwrap();
    assert!((toml["fx"].as_float().unwrap() - 3378.1).abs() < 0.1);

    // Without --box the object is detected: the largest car in the photo.
    let o = monorange(&[
        "calibrate",
        "--photo",
        &fixture("kitti/image_2/000142.png"),
        "--distance-m",
        "10",
        "--object-width-m",
        "1.8",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("-> focal"), "{}", stderr(&o));

    assert_clear_failure(
        &monorange(&[
            "calibrate",
            "--photo",
            &fixture("kitti/image_2/000142.png"),
            "--object-width-m",
            "1.8",
        ]),
        "--distance-m",
    );
    assert_clear_failure(
        &monorange(&["calibrate", "--focal-35mm", "29", "--resolution", "4032"]),
        "WIDTHxHEIGHT",
    );
    assert_clear_failure(&monorange(&["calibrate"]), "--photo");
}

#[test]
fn calibrate_from_a_drive_gives_a_plausible_height_and_pitch_and_refuses_a_clip_too_short() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("dashcam.toml");
    let drive = fixture("udacity/solidWhiteRight.mp4");
    let out_arg = out.display().to_string();
    let o = monorange(&["calibrate", "--video", &drive, "--hfov", "60", "--out", &out_arg]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    // One line: how many boxes, the height and the pitch with their uncertainty.
    let line = err
        .lines()
        .find(|l| l.contains("car boxes in"))
        .unwrap_or_else(|| panic!("{err}"));
    assert!(
        line.contains("above the road (±") && line.contains("degrees down (±"),
        "{line}"
    );
    let camera: toml::Value = toml::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let height = camera["mount_height_m"].as_float().unwrap();
    let pitch = camera["pitch_deg"].as_float().unwrap();
    assert!((1.0..=2.0).contains(&height), "{height} m");
    assert!(pitch.abs() < 10.0, "{pitch} degrees");
    // With their measured spreads, which the road contact is weighed by, and what
    // was left out of the line, said.
    let height_sd = camera["mount_height_sd_m"].as_float().unwrap();
    let pitch_sd = camera["pitch_sd_deg"].as_float().unwrap();
    assert!(height_sd > 0.0 && height_sd < 0.3 * height, "{camera}");
    assert!(pitch_sd > 0.0 && pitch_sd < 3.0, "{camera}");
    assert!(
        err.lines()
            .any(|l| l.contains("left out") && l.contains("narrower than tall") && l.contains("behind a nearer car")),
        "{err}"
    );
    assert_eq!(camera["width"].as_integer(), Some(960));
    // The camera file works for the ground estimator, which needs the height.
    let still = dir.path().join("frame.png");
    let ff = std::process::Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-i", &drive, "-frames:v", "1"])
        .arg(&still)
        .status()
        .unwrap();
    assert!(ff.success());
    let still_arg = still.display().to_string();
    let o = monorange(&[
        "run",
        &still_arg,
        "--camera",
        &out_arg,
        "--estimator",
        "ground",
        "--json",
        "-",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));

    // The drive's lanes are read too, and fused with the cars into the file.
    assert!(
        err.contains("lanes: camera") && err.contains("camera file (fused)"),
        "{err}"
    );

    // 1.5 s of two cars: too few boxes for the cars' line, said plainly; the lanes
    // give the camera alone.
    let short = fixture("udacity/test_video.mp4");
    let o = monorange(&["calibrate", "--video", &short]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("too few cars") && err.contains("camera file (lanes)"),
        "{err}"
    );
    let camera: toml::Value = toml::from_str(&String::from_utf8_lossy(&o.stdout)).unwrap();
    let height = camera["mount_height_m"].as_float().unwrap();
    assert!((1.0..=1.4).contains(&height), "{height} m");

    // A clip with neither cars nor lane lines: both said, plainly.
    let blank = dir.path().join("blank.mp4");
    let ff = std::process::Command::new("ffmpeg")
        .args([
            "-v",
            "error",
            "-y",
            "-f",
            "lavfi",
            "-i",
            "testsrc=size=320x240:rate=10",
            "-t",
            "2",
        ])
        .args(["-pix_fmt", "yuv420p"])
        .arg(&blank)
        .status()
        .unwrap();
    assert!(ff.success());
    let o = monorange(&["calibrate", "--video", &blank.display().to_string()]);
    assert_clear_failure(&o, "blank.mp4");
    assert!(
        stderr(&o).contains("at least 30") && stderr(&o).contains("no lane lines"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn calibrate_from_a_drive_takes_the_settings_file_and_the_detector_flags_like_run() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("rig.toml");
    // The file's field of view and threshold; the flags' runtime and input size.
    std::fs::write(&config, "[camera]\nhfov_deg = 60.0\n\n[detector]\nconf = 0.3\n").unwrap();
    let drive = fixture("udacity/solidWhiteRight.mp4");
    let cfg = config.display().to_string();
    let flags = [
        "calibrate",
        "--video",
        &drive,
        "--backend",
        "onnxruntime",
        "--imgsz",
        "1280",
        "--config",
        &cfg,
    ];
    let o = monorange(&flags);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("detector on onnxruntime, input 736x1280 for 960x540 frames"),
        "{err}"
    );
    let camera: toml::Value = toml::from_str(&String::from_utf8_lossy(&o.stdout)).unwrap();
    // 60 degrees across 960 px: fx = 480 / tan(30 degrees).
    let fx = camera["fx"].as_float().unwrap();
    assert!((fx - 480.0 / 30f64.to_radians().tan()).abs() < 0.01, "{fx}");
    assert!(camera["mount_height_m"].as_float().is_some(), "{camera}");
    // The file is read as `run` reads it: a key it does not know is refused by name.
    std::fs::write(&config, "[detector]\nimgsize = 1280\n").unwrap();
    assert_clear_failure(&monorange(&flags), "imgsize");
    // And a flag's bad value is named by its flag, before the drive is read.
    let o = monorange(&["calibrate", "--video", &drive, "--imgsz", "12x", "--hfov", "60"]);
    assert_clear_failure(&o, "--imgsz");
}

#[test]
fn self_calibration_finds_the_mount_during_a_run_and_measures_with_it_from_then_on() {
    let drive = fixture("udacity/solidWhiteRight.mp4");
    let lines = |o: &std::process::Output| -> Vec<Value> {
        assert!(o.status.success(), "{}", stderr(o));
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    };
    let base = [
        "run",
        drive.as_str(),
        "--hfov",
        "60",
        "--json",
        "-",
        "--backend",
        "onnxruntime",
    ];
    // The plain run without the road's own estimate of the camera (which a run with
    // no camera file makes by default), so that it measures as a level 1.65 m rig.
    let dir = tempfile::tempdir().unwrap();
    let off = dir.path().join("off.toml");
    std::fs::write(&off, "[road]\ncamera_estimate = \"off\"\n").unwrap();
    let off = off.display().to_string();
    let plain = lines(&monorange(&[&base[..], &["--config", &off]].concat()));
    let calibrated = lines(&monorange(&[&base[..], &["--self-calibrate"]].concat()));
    assert_eq!(plain.len(), calibrated.len());
    let first = calibrated
        .iter()
        .position(|f| f.get("camera_mount").is_some())
        .expect("no frame carried a camera mount");
    // Not before 30 cars were sampled, and on every frame once it is there.
    assert!(first > 30, "mount after {first} frames");
    assert!(calibrated[first..].iter().all(|f| f.get("camera_mount").is_some()));
    let mount = &calibrated.last().unwrap()["camera_mount"];
    let height = mount["height_m"].as_f64().unwrap();
    assert!((1.0..=2.0).contains(&height), "{mount}");
    assert!(mount["boxes"].as_u64().unwrap() >= 30, "{mount}");
    assert!(mount["height_sd_m"].as_f64().unwrap() > 0.0, "{mount}");
    // Before the mount is known the distances are those of a plain run; after it
    // the ground cue joins in and they move.
    let distances = |f: &Value| -> Vec<f64> {
        f["objects"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|o| o["distance_m"].as_f64())
            .collect()
    };
    for k in 0..first {
        assert_eq!(distances(&plain[k]), distances(&calibrated[k]), "frame {k}");
    }
    let moved = (first..plain.len())
        .filter(|&k| distances(&plain[k]) != distances(&calibrated[k]))
        .count();
    assert!(
        moved > (plain.len() - first) / 2,
        "{moved} of {} frames moved",
        plain.len() - first
    );
}
