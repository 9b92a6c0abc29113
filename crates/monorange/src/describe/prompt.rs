//! The prompt sent with the image. A template with two placeholders: `{objects}` (one
//! line per detected object with its box and measured distance) and `{count}`. Users
//! can replace it with their own file (`--prompt FILE`).

use super::narrator::metres;
use super::scene::Scene;

/// The default: the model is given the measured distances and told not to invent others.
pub const DEFAULT_TEMPLATE: &str = "You are the co-driver of a car. Describe this dashcam image for the driver in \
three or four short sentences: what is on the road, where it is, and how far away.\n\
These {count} objects were detected and their distances measured from the camera:\n\
{objects}\n\
{road}\n\
Use exactly these distances, in metres, when you mention an object. Do not estimate or \
invent any other distance; if something else matters, describe it without a number. \
End with one sentence of advice on a safe following distance.";

/// The prompt of the comparison's first half: the image alone, no measurements.
pub const PLAIN_TEMPLATE: &str = "You are the co-driver of a car. Describe this dashcam image for the driver in \
three or four short sentences: what is on the road, where it is, and how far away.";

/// One line per object: `- car on the right, box [x1, y1, x2, y2] px, 12.3 m (±1.1 m)`.
pub fn object_lines(scene: &Scene) -> String {
    let lines: Vec<String> = scene
        .objects
        .iter()
        .map(|o| {
            let b = o.bbox;
            let place = match (o.in_path, scene.lanes_found) {
                (Some(_), true) => super::narrator::place(o, true),
                (Some(true), false) => "in our lane".to_string(),
                _ => format!("{} of the image", o.side),
            };
            let distance = match (o.distance_m, o.sigma_m) {
                (Some(d), Some(s)) => format!("{} (±{:.1} m)", metres(d), s),
                (Some(d), None) => metres(d),
                (None, _) => "distance unknown".to_string(),
            };
            format!(
                "- {} {place}, box [{:.0}, {:.0}, {:.0}, {:.0}] px, {distance}",
                o.class, b[0], b[1], b[2], b[3]
            )
        })
        .collect();
    if lines.is_empty() {
        "- (none)".to_string()
    } else {
        lines.join("\n")
    }
}

/// Fills a template's placeholders.
pub fn render(template: &str, scene: &Scene) -> String {
    template
        .replace("{objects}", &object_lines(scene))
        .replace("{count}", &scene.objects.len().to_string())
        .replace("{road}", &road_line(scene))
}

/// The lane markings, and the lead's headway where our speed is known.
fn road_line(scene: &Scene) -> String {
    let mut out = super::narrator::markings_sentence(scene).unwrap_or_else(|| "No lane markings were found.".into());
    let lead = scene.objects.iter().find(|o| o.lead);
    if let (Some(lead), Some(v)) = (lead, scene.ego_speed_mps.filter(|v| *v > 1.0)) {
        if let Some(d) = lead.distance_m {
            out.push_str(&format!(
                " The {} in our lane is the vehicle we follow, {:.1} s ahead at our {:.0} km/h.",
                lead.class,
                d / v,
                crate::units::mps_to_kmh(v)
            ));
        }
    }
    out
}
