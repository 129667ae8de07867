//! Features of two sensors on the two fingers of a parallel gripper: Diff (paper eq. 4) and the
//! combined Curl.
//!
//! Sensor 1 is the reference finger; its tactile frame is x right, z up. Sensor 2 faces it, so
//! its camera sees the contact mirrored left-right: with `mirror_second` its x axis (and thus the
//! sign of its curl) is flipped into sensor 1's frame. z (up, towards the desk normal) is shared,
//! so Diff is unaffected by mirroring.

use crate::tactile::TactileFrame;

/// Two-sensor features, in sensor 1's tactile frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct PairFeatures {
    /// Diff = mean z-displacement of sensor 1 minus that of sensor 2, px (paper eq. 4).
    pub diff_px: Option<f32>,
    /// Mean of the two sensors' curls, sensor 2's mirrored when asked, dimensionless.
    pub curl: Option<f32>,
    /// Each sensor's curl as seen in sensor 1's frame, dimensionless.
    pub curl_first: Option<f32>,
    /// Sensor 2's curl in sensor 1's frame (mirrored when asked), dimensionless.
    pub curl_second: Option<f32>,
}

/// Combines two frames taken at the same time.
pub fn pair_features(
    first: &TactileFrame,
    second: &TactileFrame,
    mirror_second: bool,
) -> PairFeatures {
    let z1 = first.mean_displacement_px.map(|d| d[1]);
    let z2 = second.mean_displacement_px.map(|d| d[1]);
    let c1 = first.curl;
    let c2 = second.curl.map(|c| if mirror_second { -c } else { c });
    PairFeatures {
        diff_px: z1.zip(z2).map(|(a, b)| a - b),
        curl: match (c1, c2) {
            (Some(a), Some(b)) => Some(0.5 * (a + b)),
            (a, b) => a.or(b),
        },
        curl_first: c1,
        curl_second: c2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(dz: f32, curl: f32) -> TactileFrame {
        TactileFrame {
            mean_displacement_px: Some([0.3, dz]),
            curl: Some(curl),
            ..TactileFrame::default()
        }
    }

    #[test]
    fn diff_is_first_minus_second_and_mirroring_flips_curl_only() {
        let p = pair_features(&frame(2.0, 0.01), &frame(0.5, 0.01), true);
        assert_eq!(p.diff_px, Some(1.5));
        assert_eq!(p.curl_second, Some(-0.01));
        assert_eq!(p.curl, Some(0.0));
        let q = pair_features(&frame(2.0, 0.01), &frame(0.5, 0.01), false);
        assert_eq!(q.diff_px, Some(1.5));
        assert_eq!(q.curl, Some(0.01));
    }

    #[test]
    fn missing_sensor_gives_no_diff() {
        let empty = TactileFrame::default();
        let p = pair_features(&frame(1.0, 0.02), &empty, true);
        assert_eq!(p.diff_px, None);
        assert_eq!(p.curl, Some(0.02));
    }
}
