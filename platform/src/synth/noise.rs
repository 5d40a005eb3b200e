//! Seeded randomness for the synthesiser: a sequential generator for building scenes, and a
//! counter-based hash for per-pixel noise, so that a pixel's noise depends only on the seed, the
//! frame, the pixel and the noise stream, never on the thread that renders it.

/// The SplitMix64 finaliser: a 64-bit mixing function with full avalanche.
#[inline]
pub fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

/// The key of one noise stream of one frame (`stream` tells the RGB, depth and hole noise apart).
pub fn stream_key(seed: u64, frame: u64, stream: u64) -> u64 {
    mix(mix(seed ^ stream.wrapping_mul(0xD6E8_FEB8_6659_FD93)) ^ frame.wrapping_mul(GOLDEN))
}

/// The random 64 bits of element `index` of the stream `key`.
#[inline]
pub fn hash(key: u64, index: u64) -> u64 {
    mix(key.wrapping_add(index.wrapping_mul(GOLDEN)))
}

/// A uniform sample in `[0, 1)` from 64 random bits (their top 24).
#[inline]
pub fn uniform(bits: u64) -> f32 {
    (bits >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
}

/// An approximately standard normal sample from 64 random bits: the sum of four 16-bit uniforms
/// (Irwin-Hall), centred and scaled to unit variance; its tails end at about 3.46.
#[inline]
pub fn gaussian(bits: u64) -> f32 {
    let s = (bits & 0xFFFF) + ((bits >> 16) & 0xFFFF) + ((bits >> 32) & 0xFFFF) + (bits >> 48);
    (s as f32 - 131_070.0) * (1.0 / 37_837.7)
}

/// A small sequential generator (SplitMix64) for the deterministic parts of a scene: texture
/// layouts, trajectory phases.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator for `seed`, kept apart from other uses of the same seed by `purpose`.
    pub fn new(seed: u64, purpose: &str) -> Self {
        Rng(mix(seed ^ fnv1a(purpose)))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(GOLDEN);
        mix(self.0)
    }

    /// A uniform sample in `[0, 1)`.
    pub fn unit(&mut self) -> f32 {
        uniform(self.next_u64())
    }

    /// A uniform sample in `[lo, hi)`.
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }

    /// A uniform integer in `[0, n)` (0 when `n` is 0).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next_u64() % n as u64) as usize
        }
    }
}

/// FNV-1a of a string: a stable hash of names (material names, purposes).
pub fn fnv1a(s: &str) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for b in s.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_has_unit_variance_and_zero_mean() {
        let key = stream_key(7, 3, 1);
        let n = 200_000;
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for i in 0..n {
            let g = gaussian(hash(key, i)) as f64;
            s += g;
            s2 += g * g;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.02, "{var}");
    }

    #[test]
    fn generators_are_reproducible() {
        let mut a = Rng::new(5, "x");
        let mut b = Rng::new(5, "x");
        let mut c = Rng::new(5, "y");
        let (va, vb, vc) = (a.next_u64(), b.next_u64(), c.next_u64());
        assert_eq!(va, vb);
        assert_ne!(va, vc);
        assert!((0.0..1.0).contains(&a.unit()));
    }
}
