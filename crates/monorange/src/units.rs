//! Unit conversions the house shares, so each factor is written once.

/// Kilometres per hour in one metre per second.
pub const KMH_PER_MPS: f64 = 3.6;

/// A speed in km/h as metres per second.
pub fn kmh_to_mps(kmh: f64) -> f64 {
    kmh / KMH_PER_MPS
}

/// A speed in metres per second as km/h.
pub fn mps_to_kmh(mps: f64) -> f64 {
    mps * KMH_PER_MPS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thirty_six_kmh_is_ten_metres_a_second_and_back() {
        assert!((kmh_to_mps(36.0) - 10.0).abs() < 1e-12);
        assert!((mps_to_kmh(10.0) - 36.0).abs() < 1e-12);
    }
}
