//! The command line's conventions beyond `--help`: `--version` with what was found,
//! shell completions and man pages, all from the same definitions.

use crate::common::*;

#[test]
fn version_names_the_version_the_model_and_both_runtimes() {
    let o = monorange(&["--version"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], format!("monorange {}", env!("CARGO_PKG_VERSION")), "{text}");
    // scripts/setup installed them, so each is found, as the file it is.
    for (what, file) in [
        ("model", "yolov12n.onnx"),
        ("openvino", "libopenvino_c.so"),
        ("onnxruntime", "libonnxruntime.so"),
    ] {
        let line = lines
            .iter()
            .find(|l| l.starts_with(&format!("{what}: ")))
            .unwrap_or_else(|| panic!("no {what} line in {text}"));
        assert!(
            line.contains(file) && std::path::Path::new(&line[what.len() + 2..]).exists(),
            "{line}"
        );
    }
    // -V stays one line.
    let short = monorange(&["-V"]);
    assert_eq!(String::from_utf8_lossy(&short.stdout).trim(), lines[0]);
}

#[test]
fn completions_for_each_shell_know_the_commands_and_their_flags() {
    for shell in ["bash", "zsh", "fish"] {
        let o = monorange(&["completions", shell]);
        assert!(o.status.success(), "{shell}: {}", stderr(&o));
        let script = String::from_utf8_lossy(&o.stdout);
        for word in ["serve", "calibrate", "track", "ego-speed-kmh", "foxglove-port"] {
            assert!(script.contains(word), "{shell}'s completions lack {word}");
        }
        assert!(
            !script.contains(".monorange/"),
            "{shell}'s completions carry a path of this machine"
        );
    }
    // The bash script is a script bash reads.
    let o = monorange(&["completions", "bash"]);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("monorange.bash");
    std::fs::write(&path, &o.stdout).unwrap();
    let checked = std::process::Command::new("bash")
        .arg("-n")
        .arg(&path)
        .output()
        .unwrap();
    assert!(checked.status.success(), "{}", String::from_utf8_lossy(&checked.stderr));
    // An unknown shell is refused with the ones there are.
    let o = monorange(&["completions", "tcsh"]);
    assert!(
        !o.status.success() && stderr(&o).contains("'tcsh'") && stderr(&o).contains("fish"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn man_writes_one_page_for_the_tool_and_one_per_command() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("man");
    let o = monorange(&["man", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    for command in [
        "",
        "-run",
        "-describe",
        "-calibrate",
        "-fit",
        "-eval",
        "-bench",
        "-serve",
        "-completions",
    ] {
        let page = std::fs::read_to_string(out.join(format!("monorange{command}.1")))
            .unwrap_or_else(|e| panic!("monorange{command}.1: {e}"));
        assert!(
            page.starts_with(".ie") || page.contains(".TH"),
            "monorange{command}.1 is not a man page"
        );
    }
    let run = std::fs::read_to_string(out.join("monorange-run.1")).unwrap();
    assert!(run.contains("track") && run.contains("ego\\-speed\\-kmh"), "{run}");
    assert!(!std::fs::read_to_string(out.join("monorange.1"))
        .unwrap()
        .contains(".monorange/"));
    // A folder that cannot be made is one clear error.
    let blocked = dir.path().join("file");
    std::fs::write(&blocked, "x").unwrap();
    let o = monorange(&["man", "--out", blocked.join("sub").to_str().unwrap()]);
    assert_clear_failure(&o, "--out");
}
