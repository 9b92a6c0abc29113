//! Class names: read from model metadata, with COCO-80 as the fallback, and the
//! road-user classes that distance estimation knows sizes for.

/// The 80 COCO classes in the order YOLO models trained on COCO use.
pub const COCO80: [&str; 80] = [
    "person",
    "bicycle",
    "car",
    "motorcycle",
    "airplane",
    "bus",
    "train",
    "truck",
    "boat",
    "traffic light",
    "fire hydrant",
    "stop sign",
    "parking meter",
    "bench",
    "bird",
    "cat",
    "dog",
    "horse",
    "sheep",
    "cow",
    "elephant",
    "bear",
    "zebra",
    "giraffe",
    "backpack",
    "umbrella",
    "handbag",
    "tie",
    "suitcase",
    "frisbee",
    "skis",
    "snowboard",
    "sports ball",
    "kite",
    "baseball bat",
    "baseball glove",
    "skateboard",
    "surfboard",
    "tennis racket",
    "bottle",
    "wine glass",
    "cup",
    "fork",
    "knife",
    "spoon",
    "bowl",
    "banana",
    "apple",
    "sandwich",
    "orange",
    "broccoli",
    "carrot",
    "hot dog",
    "pizza",
    "donut",
    "cake",
    "chair",
    "couch",
    "potted plant",
    "bed",
    "dining table",
    "toilet",
    "tv",
    "laptop",
    "mouse",
    "remote",
    "keyboard",
    "cell phone",
    "microwave",
    "oven",
    "toaster",
    "sink",
    "refrigerator",
    "book",
    "clock",
    "vase",
    "scissors",
    "teddy bear",
    "hair drier",
    "toothbrush",
];

/// Classes detected unless the settings (`detector.classes`) say otherwise.
pub const DEFAULT_ROAD_USERS: [&str; 8] = [
    "car",
    "truck",
    "bus",
    "motorcycle",
    "bicycle",
    "person",
    // Not road users, but what a driver is told about: ranged, never a lead.
    "traffic light",
    "stop sign",
];

/// Parses Ultralytics' `names` metadata, a Python dict literal such as
/// `{0: 'person', 1: 'bicycle'}`, or a list literal `['person', 'bicycle']`.
/// Returns names in index order, or `None` when the text is not of that form.
pub fn parse_names(text: &str) -> Option<Vec<String>> {
    let body = text.trim();
    let is_dict = body.starts_with('{');
    let body = body.strip_prefix(['{', '['])?.strip_suffix(['}', ']'])?;
    let mut entries: Vec<(usize, String)> = Vec::new();
    let mut rest = body.trim_start();
    let mut position = 0usize;
    while !rest.is_empty() {
        let index = if is_dict {
            let (key, after) = rest.split_once(':')?;
            rest = after.trim_start();
            key.trim().parse::<usize>().ok()?
        } else {
            position
        };
        let quote = rest.chars().next().filter(|c| *c == '\'' || *c == '"')?;
        let after_quote = &rest[1..];
        let end = after_quote.find(quote)?;
        entries.push((index, after_quote[..end].to_string()));
        rest = after_quote[end + 1..].trim_start();
        rest = rest.strip_prefix(',').unwrap_or(rest).trim_start();
        position += 1;
    }
    entries.sort_by_key(|(i, _)| *i);
    let contiguous = entries.iter().enumerate().all(|(k, (i, _))| k == *i);
    (contiguous && !entries.is_empty()).then(|| entries.into_iter().map(|(_, n)| n).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_dict_and_list_forms() {
        assert_eq!(
            parse_names("{0: 'person', 1: 'bicycle', 2: \"traffic light\"}").unwrap(),
            ["person", "bicycle", "traffic light"]
        );
        assert_eq!(parse_names("['a', 'b']").unwrap(), ["a", "b"]);
        assert_eq!(parse_names("{1: 'b', 0: 'a'}").unwrap(), ["a", "b"]);
        assert!(parse_names("{0: 'a', 2: 'c'}").is_none());
        assert!(parse_names("person,bicycle").is_none());
        assert!(parse_names("{}").is_none());
    }
}
