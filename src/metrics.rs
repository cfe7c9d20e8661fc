//! Error statistics between a GPU image and the f64 reference.
//!
//! Per channel, the error is the distance from the GPU value `g` to the reference interval
//! `[lo, hi]` (see [`crate::lighting::Shaded`]): `e = max(lo - g, g - hi, 0)`. A channel passes
//! when `e <= atol + rtol * |ref|`, with `ref` the f64 value.

use glam::DVec3;
use serde::Serialize;

use crate::lighting::Shaded;

/// `|gpu - ref| <= atol + rtol * |ref| + pow_scale * pow_err + spec_alpha_scale * spec_alpha
/// + interp_scale * vertex_max`,
/// the last two from the pixel's own terms (see [`Shaded`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Tolerance {
    pub atol: f64,
    pub rtol: f64,
    /// Multiplies the pixel's `pow` error bound (1: as Vulkan's precision rules allow).
    pub pow_scale: f64,
    /// Multiplies the pixel's specular-times-shininess (rasterization's normal perturbation
    /// amplified by a highlight); 0 for the shading-only comparison.
    pub spec_alpha_scale: f64,
    /// Multiplies a vertex-lit pixel's largest vertex colour (`Shaded::vertex_max`): the
    /// rasterizer's f32 interpolation of the colours; 0 for the shading-only comparison.
    pub interp_scale: f64,
}

impl Tolerance {
    /// This tolerance at the reference `r`, per channel.
    pub fn bound(&self, r: &Shaded) -> DVec3 {
        DVec3::splat(self.atol)
            + self.rtol * r.value.abs()
            + self.pow_scale * r.pow_err
            + self.spec_alpha_scale * r.spec_alpha
            + self.interp_scale * r.vertex_max
    }

    /// A plain `atol + rtol * |ref|` tolerance.
    pub fn plain(atol: f64, rtol: f64) -> Tolerance {
        Tolerance {
            atol,
            rtol,
            pow_scale: 0.0,
            spec_alpha_scale: 0.0,
            interp_scale: 0.0,
        }
    }
}

/// Channels whose reference is darker than this count towards `max_rel_error` not at all
/// (a relative error of a near-zero value says nothing); they are still held to `atol`.
pub const REL_ERROR_FLOOR: f64 = 1e-4;

/// One channel of one pixel held against its tolerance.
#[derive(Clone, Copy, Debug)]
pub struct Channel {
    /// Distance from the GPU value to the reference interval (infinite for NaN or Inf).
    pub error: f64,
    /// The tolerance of this channel.
    pub bound: f64,
    pub within: bool,
}

/// How far beyond its tolerance a GPU value may lie from the reference, per channel: `below`
/// (what light culling dropped, by its certified bound) and `above` (a certified far field,
/// whose Taylor remainder has either sign; 0 without one).
#[derive(Clone, Copy, Debug)]
pub struct Slack {
    pub below: DVec3,
    pub above: DVec3,
    /// A GPU channel saturated at `f32::MAX` matches a reference at or above this (f32's
    /// largest value; less for `hdr = "f16"`, which saturates at 65504).
    pub saturation: f64,
}

impl Slack {
    pub const ZERO: Slack = Slack {
        below: DVec3::ZERO,
        above: DVec3::ZERO,
        saturation: f32::MAX as f64,
    };

    /// Wider by `by` both ways (the ledger's knob terms, which err either way).
    pub fn widened(self, by: DVec3) -> Slack {
        Slack {
            below: self.below + by,
            above: self.above + by,
            ..self
        }
    }
}

/// One pixel's error bound per channel, by source, in linear output radiance
/// (docs/accuracy.md, "The error ledger"): a pixel is wrong only where its error exceeds the
/// sum (and the inputs' f32 rounding does not explain it).
#[derive(Clone, Copy, Debug, Default)]
pub struct Ledger {
    /// f32 arithmetic: the comparison's tolerance at this pixel.
    pub f32: DVec3,
    /// The reference's own interval (ambiguous tests, the hierarchical sum's enclosure).
    pub reference: DVec3,
    /// What culling certified it dropped or approximated.
    pub culling: DVec3,
    /// The lossy knobs (`crate::knob_error`).
    pub normals: DVec3,
    pub positions: DVec3,
    pub precision: DVec3,
    pub hdr: DVec3,
}

impl Ledger {
    /// The sources, in the order of [`Ledger::terms`] (the JSON keys).
    pub const SOURCES: [&'static str; 7] = [
        "f32",
        "reference",
        "culling",
        "normals",
        "positions",
        "precision",
        "hdr",
    ];

    pub fn terms(&self) -> [DVec3; 7] {
        [
            self.f32,
            self.reference,
            self.culling,
            self.normals,
            self.positions,
            self.precision,
            self.hdr,
        ]
    }

    /// The lossy knobs' share, which may err either way.
    pub fn knobs(&self) -> DVec3 {
        self.normals + self.positions + self.precision + self.hdr
    }

    pub fn total(&self) -> DVec3 {
        self.terms().iter().copied().sum()
    }
}

/// The ledgers of the compared pixels, summarized.
#[derive(Clone, Debug, Default)]
pub struct LedgerStats {
    pixels: u64,
    /// Per source: the largest bound of any channel, and the sum over pixels and channels.
    max: [f64; 7],
    sum: [f64; 7],
    total_max: f64,
    total_sum: f64,
}

impl LedgerStats {
    pub fn record(&mut self, l: &Ledger) {
        self.pixels += 1;
        for (k, t) in l.terms().iter().enumerate() {
            self.max[k] = self.max[k].max(t.max_element());
            self.sum[k] += t.element_sum();
        }
        let total = l.total();
        self.total_max = self.total_max.max(total.max_element());
        self.total_sum += total.element_sum();
    }

    /// Per source ([`Ledger::SOURCES`] order): its largest bound over compared pixels and
    /// channels.
    pub fn source_max(&self) -> [(&'static str, f64); 7] {
        std::array::from_fn(|k| (Ledger::SOURCES[k], self.max[k]))
    }

    /// The largest total bound of any compared pixel and channel.
    pub fn bound_max(&self) -> f64 {
        self.total_max
    }

    /// The mean total bound over compared pixels and channels.
    pub fn bound_mean(&self) -> f64 {
        if self.pixels == 0 {
            0.0
        } else {
            self.total_sum / (3 * self.pixels) as f64
        }
    }

    /// Per source: its largest bound and its share of the summed ledger.
    pub fn to_json(&self) -> serde_json::Value {
        let mut o = serde_json::Map::new();
        for (k, name) in Ledger::SOURCES.iter().enumerate() {
            let share = if self.total_sum > 0.0 {
                self.sum[k] / self.total_sum
            } else {
                0.0
            };
            o.insert(
                name.to_string(),
                serde_json::json!({"max": json_number(self.max[k]), "share": json_number(share)}),
            );
        }
        serde_json::Value::Object(o)
    }
}

/// Each colour channel of `gpu` against the reference `r` under `tol`, where the GPU value
/// may also lie up to `slack` below (or above) the reference. `error` is always the distance
/// to the reference itself.
pub fn channels(gpu: [f32; 4], r: &Shaded, tol: Tolerance, slack: Slack) -> [Channel; 3] {
    let bounds = tol.bound(r);
    std::array::from_fn(|c| {
        let g = gpu[c] as f64;
        let (error, beyond) = if gpu[c] == f32::MAX && r.hi[c] >= slack.saturation {
            (0.0, 0.0) // both beyond the output's range: the GPU saturated as documented
        } else if g.is_finite() {
            let below = r.lo[c] - g;
            let above = g - r.hi[c];
            (
                below.max(above).max(0.0),
                (below - slack.below[c])
                    .max(above - slack.above[c])
                    .max(0.0),
            )
        } else {
            (f64::INFINITY, f64::INFINITY)
        };
        let bound = bounds[c];
        // NaN bounds or errors must fail, so test for "within" and negate.
        Channel {
            error,
            bound,
            within: beyond <= bound && r.value[c].is_finite(),
        }
    })
}

/// Whether every channel of `gpu` is within tolerance of `r`, beyond it by up to `slack`
/// (no statistics kept).
pub fn within(gpu: [f32; 4], r: &Shaded, tol: Tolerance, slack: Slack) -> bool {
    channels(gpu, r, tol, slack).iter().all(|c| c.within)
}

/// Accumulates statistics pixel by pixel.
#[derive(Clone, Debug, Default)]
pub struct ErrorStats {
    pub pixels_compared: u64,
    pub pixels_excluded: u64,
    /// Pixels out of tolerance at face value: `pixels_ill_conditioned + pixels_wrong`.
    pub pixels_failed: u64,
    /// Out-of-tolerance pixels that f32 rounding of the inputs explains (the perturbed f64
    /// result reaches the GPU value; see [`crate::conditioning`]), and end to end also those
    /// whose device-visible surface is another one within the depth resolution.
    pub pixels_ill_conditioned: u64,
    /// Out-of-tolerance pixels that nothing explains: any fails the check.
    pub pixels_wrong: u64,
    /// Of `pixels_wrong`, those not tested because the classification budget was spent.
    pub pixels_unclassified: u64,
    /// Compared pixels whose reference is a true interval (a discontinuous test lay within eps
    /// of its threshold there); a large share would mean the check is weaker than it looks.
    pub pixels_interval: u64,
    pub max_abs_error: f64,
    pub max_rel_error: f64,
    sum_abs: f64,
    sum_sq: f64,
    peak: f64,
    pub nan_count: u64,
    pub inf_count: u64,
    /// Compared pixels with a channel the GPU saturated at f32's largest value (its radiance
    /// overflowed f32); they match where the f64 reference is beyond f32 too.
    pub pixels_saturated: u64,
    /// Compared pixels where the device showed a surface other than the reference's nearest
    /// but within the depth buffer's resolution of it (compared against that surface).
    pub pixels_depth_ambiguous: u64,
    /// (x, y) of the pixel with the largest error relative to its tolerance.
    pub worst_pixel: Option<(u32, u32)>,
    worst_ratio: f64,
    /// Each compared pixel's largest channel error, for percentiles.
    pixel_errors: Vec<f32>,
    /// The compared pixels' error ledgers.
    pub ledger: LedgerStats,
}

impl ErrorStats {
    /// Count NaN and Inf in a GPU pixel from its bit patterns (never trusting the shader).
    pub fn count_non_finite(&mut self, gpu: [f32; 4]) {
        for c in &gpu[..3] {
            if c.is_nan() {
                self.nan_count += 1;
            } else if c.is_infinite() {
                self.inf_count += 1;
            }
        }
    }

    pub fn exclude(&mut self) {
        self.pixels_excluded += 1;
    }

    /// Compare one pixel; returns whether it is within tolerance.
    pub fn compare(&mut self, xy: (u32, u32), gpu: [f32; 4], r: &Shaded, tol: Tolerance) -> bool {
        self.compare_short(xy, gpu, r, tol, Slack::ZERO)
    }

    /// [`Self::compare`] allowing the GPU value to lie up to `slack` below (or above) the reference
    /// (see [`channels`]); the error statistics are against the reference itself.
    pub fn compare_short(
        &mut self,
        xy: (u32, u32),
        gpu: [f32; 4],
        r: &Shaded,
        tol: Tolerance,
        slack: Slack,
    ) -> bool {
        self.pixels_compared += 1;
        if r.lo != r.hi {
            self.pixels_interval += 1;
        }
        if (0..3).any(|c| gpu[c] == f32::MAX) {
            self.pixels_saturated += 1;
        }
        let mut ok = true;
        let mut pixel_error = 0.0f64;
        for (c, ch) in channels(gpu, r, tol, slack).iter().enumerate() {
            pixel_error = pixel_error.max(ch.error);
            if !ch.within {
                ok = false;
            }
            let ratio = if ch.error.is_finite() {
                ch.error / ch.bound
            } else {
                f64::INFINITY
            };
            if ratio > self.worst_ratio || self.worst_pixel.is_none() {
                self.worst_ratio = ratio;
                self.worst_pixel = Some(xy);
            }
            let mag = r.value[c].abs();
            self.max_abs_error = self.max_abs_error.max(ch.error);
            if mag >= REL_ERROR_FLOOR {
                self.max_rel_error = self.max_rel_error.max(ch.error / mag);
            }
            self.sum_abs += ch.error;
            self.sum_sq += ch.error * ch.error;
            self.peak = self.peak.max(mag);
        }
        if !ok {
            self.pixels_failed += 1;
        }
        // Rounded up, so a percentile never reads lower than the error it stands for.
        let e = pixel_error as f32;
        self.pixel_errors.push(if (e as f64) < pixel_error {
            e.next_up()
        } else {
            e
        });
        ok
    }

    /// The `q`-quantile (0..=1) of the compared pixels' largest channel errors (nearest rank,
    /// as f32 rounded up); 0 with nothing compared.
    pub fn quantile_abs_error(&self, q: f64) -> f64 {
        if self.pixel_errors.is_empty() {
            return 0.0;
        }
        let mut v = self.pixel_errors.clone();
        let k = ((q.clamp(0.0, 1.0) * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
        let (_, x, _) = v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
        *x as f64
    }

    /// Record how an out-of-tolerance pixel was classified (see [`crate::conditioning`]):
    /// `Some(true)` ill-conditioned, `Some(false)` wrong, `None` wrong because the
    /// classification budget was spent.
    pub fn classify(&mut self, ill_conditioned: Option<bool>) {
        match ill_conditioned {
            Some(true) => self.pixels_ill_conditioned += 1,
            Some(false) => self.pixels_wrong += 1,
            None => {
                self.pixels_wrong += 1;
                self.pixels_unclassified += 1;
            }
        }
    }

    pub fn mean_abs_error(&self) -> f64 {
        if self.pixels_compared == 0 {
            0.0
        } else {
            self.sum_abs / (3 * self.pixels_compared) as f64
        }
    }

    /// `10 log10(peak^2 / MSE)` with `peak = max(1, brightest reference channel)`; infinite
    /// for an exact match.
    pub fn psnr_db(&self) -> f64 {
        if self.pixels_compared == 0 {
            return f64::INFINITY;
        }
        let mse = self.sum_sq / (3 * self.pixels_compared) as f64;
        let peak = self.peak.max(1.0);
        if mse == 0.0 {
            f64::INFINITY
        } else {
            10.0 * (peak * peak / mse).log10()
        }
    }

    /// The statistics as the JSON fields `check` prints.
    pub fn to_json(&self) -> serde_json::Value {
        let finite = json_number;
        serde_json::json!({
            "pixels_compared": self.pixels_compared,
            "pixels_excluded": self.pixels_excluded,
            "pixels_failed": self.pixels_failed,
            "pixels_ill_conditioned": self.pixels_ill_conditioned,
            "pixels_wrong": self.pixels_wrong,
            "pixels_unclassified": self.pixels_unclassified,
            "pixels_interval": self.pixels_interval,
            "max_abs_error": finite(self.max_abs_error),
            "max_rel_error": finite(self.max_rel_error),
            "mean_abs_error": finite(self.mean_abs_error()),
            "p999_abs_error": finite(self.quantile_abs_error(0.999)),
            "psnr_db": finite(self.psnr_db()),
            "nan_count": self.nan_count,
            "inf_count": self.inf_count,
            "pixels_saturated": self.pixels_saturated,
            "pixels_depth_ambiguous": self.pixels_depth_ambiguous,
            "worst_pixel": self.worst_pixel.map(|(x, y)| [x, y]),
            "error_bound_max": finite(self.ledger.bound_max()),
            "error_bound_mean": finite(self.ledger.bound_mean()),
            "ledger": self.ledger.to_json(),
        })
    }
}

/// A number for the JSON reports: infinite values (the PSNR of an exact match) as "inf",
/// NaN and -Inf as null (JSON has no non-finite numbers).
pub fn json_number(x: f64) -> serde_json::Value {
    if x.is_finite() {
        serde_json::json!(x)
    } else if x > 0.0 {
        serde_json::json!("inf")
    } else {
        serde_json::Value::Null
    }
}

/// Convenience: a plain value as a degenerate interval.
pub fn exact(v: DVec3) -> Shaded {
    Shaded {
        value: v,
        lo: v,
        hi: v,
        ..Default::default()
    }
}

/// Median and range of repeated measurements (a pass's GPU time over the repeats, in ms).
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Spread {
    pub median: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    /// Median, smallest and largest of `v` (zeros for none).
    pub fn of(v: Vec<f64>) -> Spread {
        // + 0.0: an empty f64 sum is -0.0.
        let mut v: Vec<f64> = v.into_iter().map(|x| x + 0.0).collect();
        if v.is_empty() {
            return Spread::default();
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        Spread {
            median,
            min: v[0],
            max: v[n - 1],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interval_distance_and_tolerance() {
        let mut s = ErrorStats::default();
        let r = Shaded {
            value: DVec3::splat(1.0),
            lo: DVec3::splat(0.5),
            hi: DVec3::splat(1.0),
            ..Default::default()
        };
        let tol = Tolerance::plain(0.0, 0.01);
        assert!(s.compare((0, 0), [0.7, 1.005, 0.5, 1.0], &r, tol));
        assert!(!s.compare((1, 0), [1.02, 1.0, 1.0, 1.0], &r, tol));
        assert!((s.max_abs_error - 0.02).abs() < 1e-6);
        assert_eq!(s.pixels_failed, 1);
        s.count_non_finite([f32::NAN, f32::INFINITY, 0.0, 0.0]);
        assert_eq!((s.nan_count, s.inf_count), (1, 1));
        let mut t = ErrorStats::default();
        assert!(!t.compare((0, 0), [f32::NAN, 1.0, 1.0, 1.0], &exact(DVec3::ONE), tol));
    }
}
