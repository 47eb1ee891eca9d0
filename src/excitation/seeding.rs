//! Seeded random streams (docs/DESIGN.md §1).
//!
//! Every random draw in vbcv comes from a `ChaCha8Rng` whose seed is derived
//! from `(base_seed, cell, sample, purpose)` alone. Nothing depends on the
//! thread that runs a sample, on the order in which samples run or on the
//! sharding of a sweep, so results are bit-identical in every case. Each
//! purpose has its own stream, so changing the parameters (and thus the number
//! of draws) of one excitation never shifts the draws of another.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

/// What a random stream is used for. Each purpose is an independent stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Purpose {
    /// Track irregularity of one rail profile; the index selects the profile
    /// (0 = left vertical, 1 = right vertical, 2 = left lateral,
    /// 3 = right lateral), offset by `4 × line index` for two lines.
    TrackIrregularity(u32),
    /// Hunting amplitude, phase and wavelength of one wheelset (index =
    /// global wheelset number over all vehicles).
    Hunting(u32),
    /// Turbulent wind field (both components, all points).
    Wind,
    /// Synthetic ground motion.
    SyntheticGroundMotion,
    /// Random seismic onset time.
    SeismicOnset,
    /// The entry of a ground-motion list drawn for a sample
    /// (`case.seismic.record = [..]`, docs/DESIGN.md §4.4).
    GroundMotionRecord,
}

impl Purpose {
    /// A stable 64-bit code of the purpose (part of the seed derivation; never
    /// change these numbers, or committed results stop reproducing).
    pub fn code(self) -> u64 {
        match self {
            Purpose::TrackIrregularity(i) => 0x0100_0000_0000 | u64::from(i),
            Purpose::Hunting(i) => 0x0200_0000_0000 | u64::from(i),
            Purpose::Wind => 0x0300_0000_0000,
            Purpose::SyntheticGroundMotion => 0x0400_0000_0000,
            Purpose::SeismicOnset => 0x0500_0000_0000,
            Purpose::GroundMotionRecord => 0x0600_0000_0000,
        }
    }
}

/// The identity of one Monte Carlo sample: base seed, cell and sample index.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct SampleKey {
    /// The grid's base seed.
    pub base_seed: u64,
    /// Index of the cell in the planned grid.
    pub cell: u64,
    /// Index of the Monte Carlo sample within the cell.
    pub sample: u64,
}

impl SampleKey {
    /// A key for a single run (`vbcv run --sample N`): cell 0.
    pub fn single(base_seed: u64, sample: u64) -> Self {
        Self {
            base_seed,
            cell: 0,
            sample,
        }
    }

    /// The random stream for one purpose of this sample.
    pub fn stream(&self, purpose: Purpose) -> ChaCha8Rng {
        stream(self.base_seed, self.cell, self.sample, purpose)
    }
}

/// SplitMix64 finaliser: a bijective, well-mixing map of 64-bit words.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The 32-byte ChaCha seed of `(base_seed, cell, sample, purpose)`.
///
/// The four words are absorbed one after another through SplitMix64 (a
/// chained hash, so `(a, b)` and `(b, a)` differ), and four output words are
/// squeezed out.
pub fn seed_bytes(base_seed: u64, cell: u64, sample: u64, purpose: Purpose) -> [u8; 32] {
    let mut h = splitmix64(base_seed ^ 0x7662_6376_5f73_6565); // "vbcv_see"
    for word in [cell, sample, purpose.code()] {
        h = splitmix64(h ^ splitmix64(word));
    }
    let mut out = [0u8; 32];
    for (i, chunk) in out.chunks_exact_mut(8).enumerate() {
        h = splitmix64(h ^ (i as u64 + 1));
        chunk.copy_from_slice(&h.to_le_bytes());
    }
    out
}

/// The random stream for `(base_seed, cell, sample, purpose)`.
pub fn stream(base_seed: u64, cell: u64, sample: u64, purpose: Purpose) -> ChaCha8Rng {
    ChaCha8Rng::from_seed(seed_bytes(base_seed, cell, sample, purpose))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    #[test]
    fn same_key_same_stream_and_keys_differ() {
        let draw = |k: SampleKey, p: Purpose| -> Vec<u64> {
            let mut r = k.stream(p);
            (0..16).map(|_| r.random::<u64>()).collect()
        };
        let k = SampleKey {
            base_seed: 42,
            cell: 3,
            sample: 7,
        };
        assert_eq!(draw(k, Purpose::Wind), draw(k, Purpose::Wind));
        let others = [
            draw(SampleKey { sample: 8, ..k }, Purpose::Wind),
            draw(SampleKey { cell: 4, ..k }, Purpose::Wind),
            draw(SampleKey { base_seed: 43, ..k }, Purpose::Wind),
            draw(k, Purpose::TrackIrregularity(0)),
            draw(k, Purpose::TrackIrregularity(1)),
            draw(k, Purpose::GroundMotionRecord),
            draw(k, Purpose::SyntheticGroundMotion),
            draw(k, Purpose::SeismicOnset),
            draw(
                SampleKey {
                    cell: 7,
                    sample: 3,
                    ..k
                },
                Purpose::Wind,
            ),
        ];
        let base = draw(k, Purpose::Wind);
        for o in &others {
            assert_ne!(&base, o);
        }
    }

    #[test]
    fn streams_are_uncorrelated() {
        // Correlation of uniform draws between neighbouring samples: for
        // n = 20000 independent pairs, |r| < 4/sqrt(n) = 0.028 with
        // overwhelming probability.
        let n = 20_000;
        let mut a = stream(1, 0, 0, Purpose::Wind);
        let mut b = stream(1, 0, 1, Purpose::Wind);
        let xs: Vec<f64> = (0..n).map(|_| a.random::<f64>() - 0.5).collect();
        let ys: Vec<f64> = (0..n).map(|_| b.random::<f64>() - 0.5).collect();
        let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| x * y).sum();
        let sxx: f64 = xs.iter().map(|x| x * x).sum();
        let syy: f64 = ys.iter().map(|y| y * y).sum();
        let r = sxy / (sxx * syy).sqrt();
        assert!(r.abs() < 0.028, "correlation {r}");
    }

    #[test]
    fn purpose_codes_are_distinct() {
        // A new purpose must never reuse a code (its draws would be another
        // purpose's, docs/DESIGN.md §4.5).
        let codes = [
            Purpose::TrackIrregularity(0),
            Purpose::Hunting(0),
            Purpose::Wind,
            Purpose::SyntheticGroundMotion,
            Purpose::SeismicOnset,
            Purpose::GroundMotionRecord,
        ]
        .map(Purpose::code);
        let set: std::collections::BTreeSet<u64> = codes.iter().copied().collect();
        assert_eq!(set.len(), codes.len(), "{codes:x?}");
        assert_eq!(Purpose::GroundMotionRecord.code(), 0x0600_0000_0000);
    }

    #[test]
    fn seed_is_pinned() {
        // Committed results depend on this derivation: pin its first word.
        let s = seed_bytes(0, 0, 0, Purpose::Wind);
        let w = u64::from_le_bytes(s[..8].try_into().expect("8 bytes"));
        assert_eq!(w, PINNED_FIRST_WORD);
    }
    const PINNED_FIRST_WORD: u64 = 6_030_317_167_103_653_816;
}
