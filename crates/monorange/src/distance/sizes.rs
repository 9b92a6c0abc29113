//! Typical real sizes of road users, for triangle similarity.
//!
//! Car, truck and person figures are the means of the KITTI object labels (Geiger et
//! al., CVPR 2012): Car 1.53 m high, 1.62 m wide (sd 0.14 / 0.11 m); Truck 3.36 x
//! 2.61 m; Pedestrian 1.77 x 0.63 m. COCO's "bicycle" and "motorcycle" boxes hold the
//! vehicle without its rider, so their heights are the machine's own (about 1.05 m
//! and 1.2 m). Buses follow the common 3.2 m x 2.55 m (EU width limit). Widths are
//! seen-from-behind widths: a car seen from the side is wider in the image, which is
//! why height is the preferred cue.

use std::collections::HashMap;

/// Real size of a class, metres, with the spread between individuals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectSize {
    /// Typical height, metres.
    pub height_m: f64,
    /// Typical width, metres.
    pub width_m: f64,
    /// One-sigma spread of the height over individuals, metres.
    pub height_sd_m: f64,
    /// One-sigma spread of the width over individuals, metres.
    pub width_sd_m: f64,
}

impl ObjectSize {
    /// A size with its spreads, metres.
    pub const fn new(height_m: f64, width_m: f64, height_sd_m: f64, width_sd_m: f64) -> Self {
        ObjectSize {
            height_m,
            width_m,
            height_sd_m,
            width_sd_m,
        }
    }
}

/// Real sizes by detector class name.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassSizes {
    sizes: HashMap<String, ObjectSize>,
}

impl Default for ClassSizes {
    fn default() -> Self {
        let table = [
            ("car", ObjectSize::new(1.53, 1.62, 0.14, 0.11)),
            ("truck", ObjectSize::new(3.36, 2.61, 0.60, 0.25)),
            ("bus", ObjectSize::new(3.20, 2.55, 0.25, 0.10)),
            ("person", ObjectSize::new(1.77, 0.63, 0.13, 0.12)),
            ("bicycle", ObjectSize::new(1.05, 0.60, 0.10, 0.10)),
            ("motorcycle", ObjectSize::new(1.20, 0.80, 0.15, 0.10)),
            // Rider and machine together (see detect::riders): KITTI's Cyclist
            // boxes are 1.72 m high; a rider sits lower on a motorcycle.
            ("cyclist", ObjectSize::new(1.72, 0.57, 0.10, 0.14)),
            ("motorcyclist", ObjectSize::new(1.55, 0.80, 0.15, 0.10)),
            // A three-lamp vehicle signal's housing with its lenses (300 mm lenses
            // in the US, 200–300 mm in Europe), and a stop sign's octagon (750 mm in
            // the US on most roads, 600–900 mm in Europe).
            ("traffic light", ObjectSize::new(0.95, 0.33, 0.12, 0.05)),
            ("stop sign", ObjectSize::new(0.75, 0.75, 0.10, 0.10)),
        ];
        ClassSizes {
            sizes: table.into_iter().map(|(k, v)| (k.to_string(), v)).collect(),
        }
    }
}

impl ClassSizes {
    /// The size of a class, when known.
    pub fn get(&self, class_name: &str) -> Option<&ObjectSize> {
        self.sizes.get(class_name)
    }

    /// Sets or replaces one class's size.
    pub fn with_size(mut self, class_name: &str, size: ObjectSize) -> Self {
        self.sizes.insert(class_name.to_string(), size);
        self
    }

    /// Every class with its size.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &ObjectSize)> {
        let mut rows: Vec<(&str, &ObjectSize)> = self.sizes.iter().map(|(k, v)| (k.as_str(), v)).collect();
        rows.sort_by(|a, b| a.0.cmp(b.0));
        rows.into_iter()
    }

    /// Sets a class's height and width, keeping the relative spread of the size it
    /// replaces (of a generic object for a new class).
    pub fn with_dimensions(self, class_name: &str, height_m: f64, width_m: f64) -> Self {
        let base = self
            .get(class_name)
            .copied()
            .unwrap_or(ObjectSize::new(1.0, 1.0, 0.1, 0.1));
        if (base.height_m, base.width_m) == (height_m, width_m) {
            return self;
        }
        let size = ObjectSize::new(
            height_m,
            width_m,
            base.height_sd_m / base.height_m * height_m,
            base.width_sd_m / base.width_m * width_m,
        );
        self.with_size(class_name, size)
    }

    /// Parses an override such as `car=1.50x1.80` (height x width, metres) or
    /// `person=1.70` (height only; the width stays as it was).
    pub fn with_override(self, spec: &str) -> Result<Self, String> {
        let o = parse_size_override(spec)?;
        let width_m = o
            .width_m
            .or_else(|| self.get(&o.class).map(|s| s.width_m))
            .unwrap_or(1.0);
        Ok(self.with_dimensions(&o.class, o.height_m, width_m))
    }
}

/// A size given as text: `car=1.50x1.80` (height x width, metres) or `person=1.70`.
#[derive(Debug, Clone, PartialEq)]
pub struct SizeOverride {
    /// The class it sets.
    pub class: String,
    /// Height, metres.
    pub height_m: f64,
    /// Unset: the class keeps its width.
    pub width_m: Option<f64>,
}

/// Parses `CLASS=HEIGHTxWIDTH` or `CLASS=HEIGHT`, metres.
pub fn parse_size_override(spec: &str) -> Result<SizeOverride, String> {
    let (class, dims) = spec
        .split_once('=')
        .ok_or_else(|| format!("size '{spec}' is not CLASS=HEIGHTxWIDTH (metres)"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite() && *x > 0.0)
            .ok_or_else(|| format!("size '{spec}': '{v}' is not a positive number of metres"))
    };
    let (height_m, width_m) = match dims.split_once(['x', 'X']) {
        Some((h, w)) => (parse(h)?, Some(parse(w)?)),
        None => (parse(dims)?, None),
    };
    let class = class.trim();
    if class.is_empty() {
        return Err(format!("size '{spec}' names no class"));
    }
    Ok(SizeOverride {
        class: class.to_string(),
        height_m,
        width_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_parse() {
        let s = ClassSizes::default().with_override("car=1.50x1.80").unwrap();
        let car = s.get("car").unwrap();
        assert_eq!((car.height_m, car.width_m), (1.50, 1.80));
        let s = s.with_override("person=1.70").unwrap();
        assert_eq!(s.get("person").unwrap().width_m, 0.63);
        assert!(ClassSizes::default().with_override("car=-1").is_err());
        assert!(ClassSizes::default().with_override("car").is_err());
    }
}
