//! Checks a model's text against the measurements: every distance it states must be
//! one that was measured. A model that writes "38.7 m" where nothing is 38.7 m away
//! has invented it, and the reply says so in the JSON.

use serde::Serialize;

use super::scene::Scene;

/// A stated distance is accepted within this share of a measured one (or 0.5 m).
const TOLERANCE: f64 = 0.05;

/// A distance a reply states.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StatedDistance {
    /// As written, such as `38.7 m` or `12 metres`.
    pub text: String,
    /// The distance, metres.
    pub meters: f64,
    /// Whether a measured object is at that distance.
    pub matches_measurement: bool,
}

/// The distances in `text`: a number followed by `m`, `meters`, `metres` (or `meter(s)`).
pub fn stated_distances(text: &str) -> Vec<(String, f64)> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let starts_number =
            chars[i].is_ascii_digit() && (i == 0 || !(chars[i - 1].is_alphanumeric() || chars[i - 1] == '.'));
        if !starts_number {
            i += 1;
            continue;
        }
        let start = i;
        while i < chars.len()
            && (chars[i].is_ascii_digit() || (chars[i] == '.' && chars.get(i + 1).is_some_and(|c| c.is_ascii_digit())))
        {
            i += 1;
        }
        let number: String = chars[start..i].iter().collect();
        let mut j = i;
        while j < chars.len() && chars[j] == ' ' {
            j += 1;
        }
        let rest: String = chars[j..chars.len().min(j + 7)]
            .iter()
            .collect::<String>()
            .to_lowercase();
        let unit_len = ["metres", "meters", "metre", "meter", "m"]
            .iter()
            .find(|u| rest.starts_with(*u))
            .map(|u| u.len());
        if let (Some(len), Ok(v)) = (unit_len, number.parse::<f64>()) {
            // `m` must end there: not `min`, `mph`, `ms`.
            let after = chars.get(j + len);
            if after.is_none_or(|c| !c.is_alphanumeric()) {
                out.push((chars[start..j + len].iter().collect(), v));
            }
        }
        i = i.max(start + 1);
    }
    out
}

/// Every distance stated in `text`, marked by whether it matches a measurement.
pub fn check_distances(text: &str, scene: &Scene) -> Vec<StatedDistance> {
    let measured: Vec<f64> = scene.objects.iter().filter_map(|o| o.distance_m).collect();
    stated_distances(text)
        .into_iter()
        .map(|(text, meters)| StatedDistance {
            matches_measurement: measured.iter().any(|m| (meters - m).abs() <= (TOLERANCE * m).max(0.5)),
            text,
            meters,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::describe::scene::SceneObject;

    #[test]
    fn finds_distances_and_flags_invented_ones() {
        let text = "A white van on the left, about 8.3 m away; a truck 38.7 metres ahead. Speed 50 mph, 3 min.";
        let found = stated_distances(text);
        assert_eq!(
            found,
            vec![("8.3 m".to_string(), 8.3), ("38.7 metres".to_string(), 38.7)]
        );
        let mut scene = Scene::default();
        for d in [8.34, 21.0] {
            scene.objects.push(SceneObject {
                class: "car".into(),
                track_id: None,
                side: crate::describe::Side::Left,
                range: crate::describe::RangeBand::Near,
                distance_m: Some(d),
                sigma_m: None,
                in_path: None,
                lane: None,
                lead: false,
                closing_speed_mps: None,
                ttc_s: None,
                bbox: [0.0; 4],
            });
        }
        let checked = check_distances(text, &scene);
        assert!(checked[0].matches_measurement);
        assert!(!checked[1].matches_measurement);
    }
}
