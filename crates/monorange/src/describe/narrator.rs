//! The template narrator: a deterministic English description of a scene, short
//! enough to be spoken. It names how many of what, where and how far each object is
//! (every measured distance exactly once), what is closing fast, and the
//! following-distance advice of the two-second rule.

use super::scene::{Scene, SceneObject, Side};

/// Closing faster than this with a TTC under `URGENT_TTC_S` is "closing fast".
const URGENT_TTC_S: f64 = 4.0;
/// Seconds of the following-distance rule.
const SAFE_HEADWAY_S: f64 = 2.0;

fn plural(class: &str, n: usize) -> String {
    let word = match class {
        "person" if n != 1 => "people".to_string(),
        "bus" if n != 1 => "buses".to_string(),
        c if n != 1 => format!("{c}s"),
        c => c.to_string(),
    };
    format!("{n} {word}")
}

fn article(class: &str) -> &'static str {
    if class.starts_with(['a', 'e', 'i', 'o', 'u']) {
        "an"
    } else {
        "a"
    }
}

/// Where an object is: its lane where lane markings say (not for lights and
/// signs), else its side.
pub fn place(o: &SceneObject, lanes_found: bool) -> String {
    let by_lane = lanes_found && !matches!(o.class.as_str(), "traffic light" | "stop sign");
    match (o.in_path, o.lane.filter(|_| by_lane), o.side) {
        (Some(true), _, _) => "in our lane".to_string(),
        (_, Some(-1), _) => "in the lane to our left".to_string(),
        (_, Some(1), _) => "in the lane to our right".to_string(),
        (_, Some(l), _) if l < 0 => format!("{} lanes to our left", -l),
        (_, Some(l), _) if l > 0 => format!("{l} lanes to our right"),
        (_, _, Side::Centre) => "ahead".to_string(),
        (_, _, side) => format!("on the {side}"),
    }
}

/// How our lane is marked, as a sentence: `Our lane is marked dashed on the left and
/// solid on the right.`
pub fn markings_sentence(scene: &Scene) -> Option<String> {
    let (left, right) = scene.markings?;
    let word = |k: crate::frame::LineKind| match k {
        crate::frame::LineKind::Solid => "solid",
        crate::frame::LineKind::Dashed => "dashed",
    };
    Some(match (left, right) {
        (Some(l), Some(r)) if l == r => format!("Our lane is marked {} on both sides.", word(l)),
        (Some(l), Some(r)) => format!(
            "Our lane is marked {} on the left and {} on the right.",
            word(l),
            word(r)
        ),
        (Some(l), None) => format!("Our lane has a {} line on the left.", word(l)),
        (None, Some(r)) => format!("Our lane has a {} line on the right.", word(r)),
        (None, None) => return None,
    })
}

/// `8.3 m`; one decimal under 20 m, whole metres beyond (the uncertainty is larger).
pub fn metres(d: f64) -> String {
    if d < 20.0 {
        format!("{d:.1} m")
    } else {
        format!("{d:.0} m")
    }
}

/// Joins `a, b and c`.
fn and_list(items: &[String]) -> String {
    match items {
        [] => String::new(),
        [one] => one.clone(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

/// The description of a scene.
pub fn narrate(scene: &Scene) -> String {
    if scene.objects.is_empty() {
        return "No vehicles or people in view.".to_string();
    }
    let mut counts: Vec<(String, usize)> = Vec::new();
    for o in &scene.objects {
        match counts.iter_mut().find(|(c, _)| *c == o.class) {
            Some((_, n)) => *n += 1,
            None => counts.push((o.class.clone(), 1)),
        }
    }
    let summary: Vec<String> = counts.iter().map(|(c, n)| plural(c, *n)).collect();
    let mut sentences = vec![format!("{} in view.", capitalise(&and_list(&summary)))];

    let measured: Vec<&SceneObject> = scene.objects.iter().filter(|o| o.distance_m.is_some()).collect();
    for (k, o) in measured.iter().enumerate() {
        let d = metres(o.distance_m.unwrap_or_default());
        let lead = if k == 0 { "Nearest is" } else { "Then" };
        let mut s = format!(
            "{lead} {} {} {}, about {d} away",
            article(&o.class),
            o.class,
            place(o, scene.lanes_found)
        );
        if let Some(ttc) = o.ttc_s.filter(|t| *t < URGENT_TTC_S) {
            s.push_str(&format!(", closing fast: {ttc:.1} s to collision"));
        }
        s.push('.');
        sentences.push(s);
    }
    sentences.extend(markings_sentence(scene));
    let unmeasured = scene.objects.len() - measured.len();
    if unmeasured > 0 {
        sentences.push(format!(
            "{} without a distance.",
            capitalise(&plural("object", unmeasured))
        ));
    }
    let lead = measured.iter().find(|o| o.lead);
    if lead.is_none() && !measured.is_empty() {
        sentences.push("Nothing is in our lane ahead.".to_string());
    }
    if let Some(lead) = lead {
        let d = lead.distance_m.unwrap_or_default();
        sentences.push(match scene.ego_speed_mps.filter(|v| *v > 1.0) {
            Some(v) => {
                let safe = v * SAFE_HEADWAY_S;
                let headway = d / v;
                if headway < SAFE_HEADWAY_S {
                    format!(
                        "At {:.0} km/h that is {headway:.1} s behind: drop back to at least {safe:.0} m.",
                        crate::units::mps_to_kmh(v)
                    )
                } else {
                    format!(
                        "At {:.0} km/h that is {headway:.1} s behind: a safe gap.",
                        crate::units::mps_to_kmh(v)
                    )
                }
            }
            None => "Keep at least two seconds behind the vehicle ahead.".to_string(),
        });
    }
    sentences.join(" ")
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().collect::<String>() + c.as_str(),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::describe::scene::RangeBand;
    use crate::frame::LineKind;

    fn object(class: &str, side: Side, d: Option<f64>, in_path: Option<bool>, ttc: Option<f64>) -> SceneObject {
        SceneObject {
            class: class.into(),
            track_id: None,
            side,
            range: RangeBand::Mid,
            distance_m: d,
            sigma_m: None,
            in_path,
            lane: in_path.map(|p| if p { 0 } else { 1 }),
            lead: in_path == Some(true),
            closing_speed_mps: None,
            ttc_s: ttc,
            bbox: [0.0; 4],
        }
    }

    #[test]
    fn counts_places_distances_and_advice() {
        let scene = Scene {
            width: 1280,
            height: 720,
            objects: vec![
                object("car", Side::Centre, Some(8.34), Some(true), Some(2.1)),
                object("person", Side::Left, Some(14.0), Some(false), None),
                object("traffic light", Side::Left, Some(18.0), Some(false), None),
                object("car", Side::Right, Some(31.6), None, None),
                object("truck", Side::Right, None, None, None),
            ],
            ego_speed_mps: Some(20.0),
            markings: Some((Some(LineKind::Dashed), Some(LineKind::Solid))),
            lanes_found: true,
        };
        assert_eq!(
            narrate(&scene),
            "2 cars, 1 person, 1 traffic light and 1 truck in view. Nearest is a car in our lane, about 8.3 m away, \
             closing fast: 2.1 s to collision. Then a person in the lane to our right, about 14.0 m away. \
             Then a traffic light on the left, about 18.0 m away. Then a car \
             on the right, about 32 m away. Our lane is marked dashed on the left and solid on the right. \
             1 object without a distance. At 72 km/h that is 0.4 s \
             behind: drop back to at least 40 m."
        );
        assert_eq!(narrate(&Scene::default()), "No vehicles or people in view.");
    }
}
