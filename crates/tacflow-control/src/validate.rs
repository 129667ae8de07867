//! Checks shared by the controller and the sources: configuration errors, refused input
//! samples, and the outlier-robust mean used for every reference taken in Hold.

/// `| |q| - 1 |` above this is not a rotation: refused. 1e-6 admits quaternions renormalised
/// in f32 by a robot driver (rounding about 1e-7) and refuses a scale that would change speeds
/// by more than a millionth.
pub const UNIT_QUATERNION_TOLERANCE: f64 = 1e-6;

/// A configuration value the controller cannot run with (returned by
/// [`crate::PlacingController::new`]); nothing is clamped or fixed up silently.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// `field` holds `value`, which breaks `requirement`.
    #[error("invalid configuration: {field} = {value} ({requirement})")]
    Invalid {
        /// The field's path, e.g. `"placing.max_force_n"`.
        field: &'static str,
        /// The value given (in the field's unit).
        value: f64,
        /// What the field must satisfy, in words.
        requirement: &'static str,
    },
}

/// Why a tactile sample was not used (reported in [`crate::Command::refused`]). A refused
/// sample changes nothing: the controller keeps the newest accepted sample, which ages and
/// trips the stale watchdog when no good sample follows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SampleRefusal {
    /// Captured later than the step's time, s (clocks out of step).
    FromTheFuture {
        /// Capture stamp, s.
        stamp_s: f64,
        /// The step's time, s.
        now_s: f64,
    },
    /// Older than the source's `max_age_s` on arrival, s: too old to act on, and too old to be
    /// a reference for the pose held now.
    Stale {
        /// Age at arrival, s.
        age_s: f64,
        /// The limit, s.
        max_age_s: f64,
    },
    /// Not newer than a sample already seen (out of order or repeated), s.
    OutOfOrder {
        /// Its capture stamp, s.
        stamp_s: f64,
        /// The newest capture stamp already seen, s.
        newest_s: f64,
    },
    /// The trackers flagged a frame, or Curl or Diff is missing.
    NotUsable,
    /// A feature beyond its plausibility limit (`what` names it; units those of the feature).
    Implausible {
        /// `"curl"` (dimensionless) or `"diff_px"` (px).
        what: &'static str,
        /// The value received.
        value: f64,
        /// The plausibility limit on its magnitude.
        limit: f64,
    },
    /// Bit-identical features for longer than `frozen_after_s` while the stamps advance: a
    /// frozen camera (real camera noise never repeats the tracked field exactly), s.
    Frozen {
        /// How long the features have not changed, s.
        unchanged_s: f64,
    },
}

impl std::fmt::Display for SampleRefusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SampleRefusal::FromTheFuture { stamp_s, now_s } => write!(
                f,
                "tactile sample stamped {stamp_s:.6} s, after the step time {now_s:.6} s"
            ),
            SampleRefusal::Stale { age_s, max_age_s } => write!(
                f,
                "tactile sample {age_s:.3} s old on arrival, older than {max_age_s:.3} s"
            ),
            SampleRefusal::OutOfOrder { stamp_s, newest_s } => write!(
                f,
                "tactile sample stamped {stamp_s:.6} s, not newer than {newest_s:.6} s"
            ),
            SampleRefusal::NotUsable => write!(f, "tactile sample flagged or incomplete"),
            SampleRefusal::Implausible { what, value, limit } => {
                write!(f, "tactile {what} = {value} beyond the plausible {limit}")
            }
            SampleRefusal::Frozen { unchanged_s } => write!(
                f,
                "tactile features bit-identical for {unchanged_s:.3} s: camera frozen"
            ),
        }
    }
}

/// `Ok` when `value` is finite and satisfies `ok`.
pub(crate) fn check(
    field: &'static str,
    value: f64,
    ok: bool,
    requirement: &'static str,
) -> Result<(), ConfigError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            field,
            value,
            requirement,
        })
    }
}

/// Finite and > 0.
pub(crate) fn positive(field: &'static str, value: f64) -> Result<(), ConfigError> {
    check(field, value, value > 0.0, "finite and > 0")
}

/// Finite and >= 0.
pub(crate) fn non_negative(field: &'static str, value: f64) -> Result<(), ConfigError> {
    check(field, value, value >= 0.0, "finite and >= 0")
}

/// Finite.
pub(crate) fn finite(field: &'static str, value: f64) -> Result<(), ConfigError> {
    check(field, value, true, "finite")
}

/// Samples further from the median than this many robust standard deviations
/// (1.4826 MAD) are outliers: 6 sigma drops a Gaussian sample with probability 2e-9, so clean
/// references are the plain mean, while a single wild reading cannot move it.
pub const OUTLIER_SIGMAS: f64 = 6.0;

/// MAD to standard deviation for Gaussian data.
const MAD_TO_SIGMA: f64 = 1.4826;

/// The most samples a reference keeps (3 s of hold at 1 kHz); later ones are not added.
pub const MAX_REFERENCE_SAMPLES: usize = 4096;

/// The mean of the samples within `max(OUTLIER_SIGMAS * 1.4826 * MAD, floor)` of their median,
/// and how many were dropped. `floor` (in the samples' unit) keeps quantised or noiseless data,
/// whose MAD is 0, from losing samples one quantisation step off. `None` for no samples.
/// Summed in input order, so with no outlier it equals the plain mean bit for bit.
pub(crate) fn robust_mean(samples: &[f64], floor: f64) -> Option<(f64, usize)> {
    if samples.is_empty() {
        return None;
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        }
    };
    let mut sorted = samples.to_vec();
    let med = median(&mut sorted);
    let mut dev: Vec<f64> = samples.iter().map(|x| (x - med).abs()).collect();
    let mad = median(&mut dev);
    let band = (OUTLIER_SIGMAS * MAD_TO_SIGMA * mad).max(floor);
    let (mut sum, mut n) = (0.0, 0usize);
    for &x in samples {
        if (x - med).abs() <= band {
            sum += x;
            n += 1;
        }
    }
    // n >= 1: the median's neighbours lie within the band (|x - med| <= MAD for half of them).
    Some((sum / n.max(1) as f64, samples.len() - n))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robust_mean_is_the_mean_without_outliers_and_ignores_one() {
        let clean: Vec<f64> = (0..100)
            .map(|i| -7.5 + 0.01 * ((i * 37) % 11) as f64)
            .collect();
        let plain = clean.iter().sum::<f64>() / clean.len() as f64;
        assert_eq!(robust_mean(&clean, 0.5), Some((plain, 0)));
        let mut dirty = clean.clone();
        dirty[40] = 3000.0;
        let (m, dropped) = robust_mean(&dirty, 0.5).unwrap();
        assert_eq!(dropped, 1);
        assert!((m - plain).abs() < 0.01, "{m} vs {plain}");
        assert_eq!(robust_mean(&[], 1.0), None);
        // Noiseless: all equal, nothing dropped.
        assert_eq!(robust_mean(&[2.0; 5], 0.0), Some((2.0, 0)));
    }
}
