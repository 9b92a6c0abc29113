//! The public surface has one path to each re-exported name: a `pub use` of a name
//! appears at one place in the crate, and the frame record's types are named from
//! `frame` (and the crate root, for the entry points), never re-exported by the
//! stages that speak them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let path = entry.path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The module path of a source file: `road/lanes.rs` is `road::lanes`, `road/mod.rs`
/// is `road`, `lib.rs` the root (empty).
fn module_of(relative: &Path) -> Vec<String> {
    let mut parts: Vec<String> = relative.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    let file = parts.pop().unwrap_or_default();
    let stem = file.trim_end_matches(".rs");
    if stem != "mod" && stem != "lib" {
        parts.push(stem.to_string());
    }
    parts
}

/// Whether every module from the root down to `module` is declared `pub mod`, so that
/// what it re-exports is reachable from outside the crate.
fn reachable(root: &Path, module: &[String]) -> bool {
    (0..module.len()).all(|depth| {
        let parent = &module[..depth];
        let dir = parent.iter().fold(root.to_path_buf(), |d, p| d.join(p));
        let file = if parent.is_empty() {
            root.join("lib.rs")
        } else if dir.join("mod.rs").exists() {
            dir.join("mod.rs")
        } else {
            dir.with_extension("rs")
        };
        let text = std::fs::read_to_string(file).unwrap_or_default();
        text.lines().any(|l| l.trim() == format!("pub mod {};", module[depth]))
    })
}

/// The `pub use` statements of a file (outside comments), each as its path text.
fn public_uses(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(at) = rest.find("\npub use ") {
        let statement = &rest[at + "\npub use ".len()..];
        let end = statement.find(';').unwrap_or(statement.len());
        out.push(statement[..end].split_whitespace().collect::<Vec<_>>().join(" "));
        rest = &statement[end..];
    }
    out
}

/// The names a `pub use` path brings in: `a::b::{C, D as E}` gives C and E.
fn names(path: &str) -> Vec<String> {
    let (_, list) = match path.split_once('{') {
        Some((prefix, list)) => (prefix, list.trim_end_matches('}')),
        None => ("", path),
    };
    list.split(',')
        .map(str::trim)
        .filter(|n| !n.is_empty())
        .map(|n| {
            n.rsplit(" as ")
                .next()
                .unwrap_or(n)
                .rsplit("::")
                .next()
                .unwrap_or(n)
                .to_string()
        })
        .filter(|n| n != "self" && n != "*")
        .collect()
}

#[test]
fn each_name_is_re_exported_at_one_place_and_the_frame_types_only_from_the_root() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&root, &mut files);
    let mut places: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut frame_reexports = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        let relative = file.strip_prefix(&root).unwrap();
        let at = relative.display().to_string();
        if !reachable(&root, &module_of(relative)) {
            continue; // a private module's `pub use` is how its parent names the item
        }
        for path in public_uses(&text) {
            if path.starts_with("crate::frame::") && at != "lib.rs" {
                frame_reexports.push(format!("{at}: pub use {path}"));
            }
            for name in names(&path) {
                places.entry(name).or_default().push(at.clone());
            }
        }
    }
    let twice: Vec<String> = places
        .iter()
        .filter(|(_, at)| at.len() > 1)
        .map(|(name, at)| format!("{name}: {}", at.join(", ")))
        .collect();
    assert!(
        twice.is_empty(),
        "names re-exported at more than one place:\n{}",
        twice.join("\n")
    );
    assert!(
        frame_reexports.is_empty(),
        "the frame record's types re-exported by a stage (name them from crate::frame):\n{}",
        frame_reexports.join("\n")
    );
    // The check sees the crate: the root's entry points are among what it read.
    assert!(
        places.get("Settings").is_some_and(|at| at == &["lib.rs".to_string()]),
        "{places:?}"
    );
}
