//! Riders: a COCO detector sees a person on a bicycle as two objects, the person
//! and the machine, and their boxes give two distances (KITTI 000142: person 4.8 m,
//! bicycle 9.6 m, one cyclist). A person whose box stands on a bicycle's or a
//! motorcycle's is one road user, a `cyclist` or a `motorcyclist`, in the union of
//! the two boxes: the box KITTI labels a Cyclist with, whose bottom is the wheels'
//! ground contact and whose height is rider and machine together.

use std::sync::Arc;

use crate::frame::Detection;
use crate::geometry::BBox;

/// A person on a bicycle.
pub const CYCLIST: &str = "cyclist";
/// A person on a motorcycle.
pub const MOTORCYCLIST: &str = "motorcyclist";

/// The share of the narrower box's width the two must overlap by across.
const MIN_OVERLAP_ACROSS: f32 = 0.5;

/// The merged class of a person on this machine, if it is one.
fn rider_class(machine: &str) -> Option<&'static str> {
    match machine {
        "bicycle" => Some(CYCLIST),
        "motorcycle" => Some(MOTORCYCLIST),
        _ => None,
    }
}

/// How well `person` sits on `machine`: the overlap across (0 to 1), or `None`
/// when it does not sit on it. A rider's box starts above the machine's and ends
/// inside it (the feet on the pedals or pegs), its middle over the machine.
fn seat(person: &BBox, machine: &BBox) -> Option<f32> {
    let across = person.x2.min(machine.x2) - person.x1.max(machine.x1);
    let narrower = (person.x2 - person.x1).min(machine.x2 - machine.x1);
    let centre = (person.x1 + person.x2) / 2.0;
    let h = machine.y2 - machine.y1;
    let sits = person.y1 < machine.y1
        && person.y2 > machine.y1 + 0.2 * h
        && person.y2 <= machine.y2 + 0.15 * h
        && (machine.x1..=machine.x2).contains(&centre);
    let share = across / narrower.max(1.0);
    (sits && share >= MIN_OVERLAP_ACROSS).then_some(share)
}

/// The detections with each rider and machine made one: best-seated pairs first,
/// each box in one pair at most. Order otherwise kept; the merged ones come where
/// their machine was.
pub fn merge_riders(detections: Vec<Detection>) -> Vec<Detection> {
    let mut pairs: Vec<(f32, usize, usize)> = Vec::new();
    for (p, person) in detections
        .iter()
        .enumerate()
        .filter(|(_, d)| &*d.class_name == "person")
    {
        for (m, machine) in detections.iter().enumerate() {
            if rider_class(&machine.class_name).is_some() {
                if let Some(share) = seat(&person.bbox, &machine.bbox) {
                    pairs.push((share, p, m));
                }
            }
        }
    }
    if pairs.is_empty() {
        return detections; // most frames: nothing to merge, nothing copied
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut taken = vec![false; detections.len()];
    let mut merged: Vec<Option<Detection>> = detections.iter().cloned().map(Some).collect();
    for (_, p, m) in pairs {
        if taken[p] || taken[m] {
            continue;
        }
        taken[p] = true;
        taken[m] = true;
        let (person, machine) = (&detections[p], &detections[m]);
        let class = rider_class(&machine.class_name).unwrap_or(CYCLIST);
        merged[m] = Some(Detection {
            bbox: BBox::new(
                person.bbox.x1.min(machine.bbox.x1),
                person.bbox.y1.min(machine.bbox.y1),
                person.bbox.x2.max(machine.bbox.x2),
                person.bbox.y2.max(machine.bbox.y2),
            ),
            score: person.score.max(machine.score),
            class_id: machine.class_id,
            class_name: Arc::from(class),
        });
        merged[p] = None;
    }
    merged.into_iter().flatten().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(class: &str, x1: f32, y1: f32, x2: f32, y2: f32) -> Detection {
        Detection {
            bbox: BBox::new(x1, y1, x2, y2),
            score: 0.8,
            class_id: 0,
            class_name: Arc::from(class),
        }
    }

    #[test]
    fn a_person_on_a_bicycle_is_one_cyclist_in_the_union_box() {
        // KITTI 000142's pair, roughly: the rider's box ends at the pedals.
        let out = merge_riders(vec![
            det("car", 0.0, 0.0, 50.0, 40.0),
            det("person", 610.0, 130.0, 680.0, 290.0),
            det("bicycle", 600.0, 200.0, 700.0, 300.0),
        ]);
        assert_eq!(out.len(), 2);
        assert_eq!(&*out[1].class_name, "cyclist");
        assert_eq!(out[1].bbox, BBox::new(600.0, 130.0, 700.0, 300.0));
        let out = merge_riders(vec![
            det("motorcycle", 600.0, 200.0, 700.0, 300.0),
            det("person", 610.0, 130.0, 680.0, 290.0),
        ]);
        assert_eq!((out.len(), &*out[0].class_name), (1, "motorcyclist"));
    }

    #[test]
    fn a_person_beside_or_behind_a_bicycle_stays_a_person() {
        // Walking beside it: no overlap across.
        let beside = merge_riders(vec![
            det("person", 500.0, 130.0, 560.0, 300.0),
            det("bicycle", 600.0, 200.0, 700.0, 300.0),
        ]);
        assert_eq!(beside.len(), 2);
        // Standing behind it, farther away: feet above the bicycle's top.
        let behind = merge_riders(vec![
            det("person", 630.0, 120.0, 660.0, 195.0),
            det("bicycle", 600.0, 200.0, 700.0, 300.0),
        ]);
        assert_eq!(behind.len(), 2);
        // Two people, one bicycle: the better-seated one rides it.
        let two = merge_riders(vec![
            det("person", 560.0, 130.0, 620.0, 290.0),
            det("person", 615.0, 130.0, 685.0, 290.0),
            det("bicycle", 600.0, 200.0, 700.0, 300.0),
        ]);
        assert_eq!(two.len(), 2);
        assert_eq!(&*two[0].class_name, "person");
        assert_eq!(two[0].bbox.x1, 560.0);
    }
}
