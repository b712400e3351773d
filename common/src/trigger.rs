//! Send-decision primitives shared by the actuator triggers (`murmur_controller::trigger`)
//! and the sensor triggers (`murmur_plant::sensor`): the same logic, one place.

/// Periodic sending: sample `k` is sent when `k` is a multiple of `every` (≥ 1).
pub fn periodic(k: u64, every: u64) -> bool {
    k.is_multiple_of(every.max(1))
}

/// Per-component send-on-delta: true when `|current_i − last_i| ≥ delta_i` for any
/// component `i` (the three slices are zipped; extra components are ignored).
pub fn delta_exceeded(current: &[f64], last: &[f64], delta: &[f64]) -> bool {
    current
        .iter()
        .zip(last)
        .zip(delta)
        .any(|((c, l), d)| (c - l).abs() >= *d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periodic_every_n() {
        assert!((0..12).filter(|&k| periodic(k, 4)).eq([0, 4, 8]));
        assert!((0..3).all(|k| periodic(k, 1)));
        assert!(periodic(5, 0), "0 acts as 1");
    }

    #[test]
    fn delta_fires_on_any_component_at_the_threshold() {
        assert!(!delta_exceeded(&[0.9, -0.9], &[0.0, 0.0], &[1.0, 1.0]));
        assert!(delta_exceeded(&[0.0, -1.0], &[0.0, 0.0], &[1.0, 1.0]));
        assert!(delta_exceeded(&[3.0, 0.0], &[2.0, 0.0], &[1.0, 5.0]));
    }
}
