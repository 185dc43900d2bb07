//! A small counter-seeded random number generator (SplitMix64).
//!
//! Every sample draws from its own generator seeded by (dataset seed, split,
//! object, index), so the output does not depend on thread count or order.

#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
}

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// A generator for one item of a keyed family, e.g. (seed, split, object, index).
    pub fn keyed(keys: &[u64]) -> Self {
        let mut h = 0x6a09_e667_f3bc_c908u64;
        for &k in keys {
            h = mix(h ^ k.wrapping_mul(0x9e37_79b9_7f4a_7c15));
        }
        Self::new(h)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        mix(self.state)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }

    /// Approximately standard normal noise (Irwin-Hall sum of four uniforms,
    /// zero mean, unit variance): cheap enough for per-pixel sensor noise.
    pub fn noise(&mut self) -> f32 {
        let x = self.next_u64();
        let sum: u32 = (0..4).map(|k| ((x >> (16 * k)) & 0xffff) as u32).sum();
        (sum as f32 / 65536.0 - 2.0) * 3.0f32.sqrt()
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f32 {
        let u1 = ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
        let u2 = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
    }
}

fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A stable 64-bit hash of a string (FNV-1a), for per-object constants.
pub fn hash_str(s: &str) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for b in s.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// Smooth 3-D value noise in [-1, 1], deterministic in (seed, position).
pub fn value_noise(seed: u64, x: f32, y: f32, z: f32) -> f32 {
    let (xi, yi, zi) = (x.floor(), y.floor(), z.floor());
    let (fx, fy, fz) = (x - xi, y - yi, z - zi);
    let s = |t: f32| t * t * (3.0 - 2.0 * t);
    let (sx, sy, sz) = (s(fx), s(fy), s(fz));
    let corner = |dx: i64, dy: i64, dz: i64| -> f32 {
        let h = mix(seed
            ^ ((xi as i64 + dx) as u64).wrapping_mul(0x8da6_b343)
            ^ ((yi as i64 + dy) as u64).wrapping_mul(0xd816_3841)
            ^ ((zi as i64 + dz) as u64).wrapping_mul(0xcb1a_b31f));
        (h >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    };
    let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
    let x00 = lerp(corner(0, 0, 0), corner(1, 0, 0), sx);
    let x10 = lerp(corner(0, 1, 0), corner(1, 1, 0), sx);
    let x01 = lerp(corner(0, 0, 1), corner(1, 0, 1), sx);
    let x11 = lerp(corner(0, 1, 1), corner(1, 1, 1), sx);
    lerp(lerp(x00, x10, sy), lerp(x01, x11, sy), sz)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keyed_generators_are_reproducible_and_distinct() {
        let a: Vec<u64> = (0..4).map(|_| Rng::keyed(&[1, 2, 3]).next_u64()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        assert_ne!(Rng::keyed(&[1, 2, 3]).next_u64(), Rng::keyed(&[1, 2, 4]).next_u64());
    }

    #[test]
    fn unit_and_normal_have_the_right_moments() {
        let mut r = Rng::new(7);
        let n = 20_000;
        let u: Vec<f32> = (0..n).map(|_| r.unit()).collect();
        assert!(u.iter().all(|&x| (0.0..1.0).contains(&x)));
        let mean = u.iter().sum::<f32>() / n as f32;
        assert!((mean - 0.5).abs() < 0.01, "mean {mean}");
        let g: Vec<f32> = (0..n).map(|_| r.normal()).collect();
        let gm = g.iter().sum::<f32>() / n as f32;
        let gv = g.iter().map(|x| (x - gm) * (x - gm)).sum::<f32>() / n as f32;
        assert!(gm.abs() < 0.03 && (gv - 1.0).abs() < 0.05, "mean {gm} var {gv}");
        let q: Vec<f32> = (0..n).map(|_| r.noise()).collect();
        let qm = q.iter().sum::<f32>() / n as f32;
        let qv = q.iter().map(|x| (x - qm) * (x - qm)).sum::<f32>() / n as f32;
        assert!(qm.abs() < 0.03 && (qv - 1.0).abs() < 0.05, "mean {qm} var {qv}");
    }
}
