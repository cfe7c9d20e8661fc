//! The one seeded random generator of the crate (light clouds, animation paths, the benchmark
//! scene): ChaCha8 from `rand_chacha`, whose output for a given seed is fixed across platforms
//! and releases, so the same scene file always gives the same lights.

use glam::DVec3;
use rand_chacha::rand_core::{Rng, SeedableRng};

pub struct SeededRng(rand_chacha::ChaCha8Rng);

impl SeededRng {
    pub fn new(seed: u64) -> SeededRng {
        SeededRng(rand_chacha::ChaCha8Rng::seed_from_u64(seed))
    }

    /// Uniform in [0, 1), with 53 random bits.
    pub fn unit(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in the box [lo, hi), per component.
    pub fn in_box(&mut self, lo: DVec3, hi: DVec3) -> DVec3 {
        let t = DVec3::new(self.unit(), self.unit(), self.unit());
        lo + (hi - lo) * t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_numbers_and_range() {
        let (mut a, mut b, mut c) = (SeededRng::new(7), SeededRng::new(7), SeededRng::new(8));
        let xs: Vec<f64> = (0..100).map(|_| a.unit()).collect();
        let ys: Vec<f64> = (0..100).map(|_| b.unit()).collect();
        let zs: Vec<f64> = (0..100).map(|_| c.unit()).collect();
        assert_eq!(xs, ys);
        assert_ne!(xs, zs);
        assert!(xs.iter().all(|x| (0.0..1.0).contains(x)));
        let mean = xs.iter().sum::<f64>() / 100.0;
        assert!((mean - 0.5).abs() < 0.1, "{mean}");
    }
}
