//! The typical footprint of each class on the road: how long and how wide it is.
//! The box's bottom edge is the road contact of the object's nearest corner, so the
//! distance to its centre and its place beside the axis both need these.

/// Length (along its heading) and width of a class on the road, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Length, metres.
    pub length_m: f64,
    /// Width, metres.
    pub width_m: f64,
}

impl Footprint {
    /// The footprint of a detector class; `None` for classes off the road.
    pub fn of(class_name: &str) -> Option<Footprint> {
        let (length_m, width_m) = match class_name {
            "car" => (3.9, 1.62),
            "truck" => (7.0, 2.5),
            "bus" => (11.0, 2.55),
            "person" => (0.5, 0.6),
            "bicycle" | "motorcycle" | "cyclist" | "motorcyclist" => (1.8, 0.6),
            _ => return None,
        };
        Some(Footprint { length_m, width_m })
    }
}
