//! The random stream: `rand_xoshiro`'s xoshiro256++, whose whole state is four `u64`s, so it
//! can be saved in a checkpoint (its serde form, `{"s": [..4 u64]}`) and a resumed run continues
//! the same random stream; seeded by `rand`'s SplitMix64 expansion of a `u64`.
//!
//! The draws on top of it (`below`, `normal`, `shuffle`, `categorical`) are ours, not
//! `rand_distr`'s or `rand`'s: theirs (Lemire's ranges, the ziggurat normal, weighted indices
//! over a `Uniform`) consume the stream differently, so every seed's episodes, every test's
//! numbers and every saved checkpoint's continuation would change. `uniform` is `rand`'s own
//! `[0, 1)` double (53 bits), which is the same number ours always was.

use rand::{Rng as _, RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

/// Deterministic random numbers for sampling actions, shuffling minibatches and environments.
/// A saved state of all zeros (a stream that never leaves zero) is refused when read.
#[derive(Clone, Debug, PartialEq, Eq, Deserialize)]
#[serde(try_from = "SavedState")]
pub struct Rng {
    stream: Xoshiro256PlusPlus,
}

/// Written as the stream alone (`{"s": [..]}`), as checkpoints have always held it.
impl Serialize for Rng {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.stream.serialize(serializer)
    }
}

/// An [`Rng`]'s state as a file holds it (xoshiro's serde form), checked before it becomes one.
#[derive(Deserialize)]
struct SavedState {
    s: [u64; 4],
}

impl TryFrom<SavedState> for Rng {
    type Error = String;

    fn try_from(saved: SavedState) -> Result<Self, String> {
        if saved.s == [0; 4] {
            return Err(
                "the random state is all zeros, a xoshiro256++ stream that never leaves \
                        zero"
                    .into(),
            );
        }
        // `from_seed` reads the four words back little-endian: the stream resumes at `s`.
        let mut seed = [0u8; 32];
        for (bytes, word) in seed.chunks_exact_mut(8).zip(saved.s) {
            bytes.copy_from_slice(&word.to_le_bytes());
        }
        Ok(Rng {
            stream: Xoshiro256PlusPlus::from_seed(seed),
        })
    }
}

impl Rng {
    /// A generator whose stream is fixed by `seed` (expanded with SplitMix64).
    pub fn new(seed: u64) -> Self {
        Rng {
            stream: Xoshiro256PlusPlus::seed_from_u64(seed),
        }
    }

    /// An independent generator derived from this one's next output and `stream`.
    pub fn fork(&mut self, stream: u64) -> Rng {
        Rng::new(self.next_u64() ^ stream.wrapping_mul(0xD134_2543_DE82_EF95))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.stream.next_u64()
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        self.stream.gen::<f64>()
    }

    /// Uniform integer in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n - 1)
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Fisher-Yates shuffle.
    pub fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            let j = self.below(i + 1);
            items.swap(i, j);
        }
    }

    /// Index drawn from unnormalised non-negative finite `weights` (at least one positive);
    /// never an index of weight 0, also where rounding leaves a remainder at the end.
    pub fn categorical(&mut self, weights: &[f64]) -> usize {
        let total: f64 = weights.iter().sum();
        let mut u = self.uniform() * total;
        let mut last = weights.iter().position(|&w| w > 0.0).unwrap_or(0);
        for (i, &w) in weights.iter().enumerate() {
            if w > 0.0 {
                if u < w {
                    return i;
                }
                u -= w;
                last = i;
            }
        }
        last
    }
}

/// A random number from the operating system's entropy (through `rand`'s thread-local
/// generator), for run ids (asynchronous runs, CLI run directories) and sampler incarnations.
pub fn random_u64() -> u64 {
    rand::random()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The stream and the saved state of seed 2026, as the hand-written xoshiro256++ this module
    /// held before `rand_xoshiro` gave them (the reference numbers of the xoshiro paper's C code
    /// with SplitMix64 seeding): seeds, tests and checkpoints continue bit for bit.
    #[test]
    fn seed_2026_gives_the_numbers_and_the_state_it_always_gave() {
        let mut rng = Rng::new(2026);
        let words = [rng.next_u64(), rng.next_u64(), rng.next_u64()];
        assert_eq!(
            words,
            [
                0x6d4f_f061_9c33_9b97,
                0x9d34_f449_7825_b7a7,
                0xb8d2_5ad9_6777_0acd
            ]
        );
        assert_eq!(rng.uniform(), 0.8641163769559304);
        let saved = serde_json::to_string(&rng).unwrap();
        assert_eq!(
            saved,
            r#"{"s":[4049354770899406388,14587057624802770241,11206899316933760735,14363257846568170538]}"#
        );
    }

    #[test]
    fn a_saved_state_resumes_the_same_stream_and_all_zeros_is_refused() {
        let mut rng = Rng::new(7);
        rng.next_u64();
        let mut resumed: Rng = serde_json::from_str(&serde_json::to_string(&rng).unwrap()).unwrap();
        let ahead: Vec<u64> = (0..5).map(|_| rng.next_u64()).collect();
        let again: Vec<u64> = (0..5).map(|_| resumed.next_u64()).collect();
        assert_eq!(ahead, again);
        let zeros = serde_json::from_str::<Rng>(r#"{"s":[0,0,0,0]}"#).unwrap_err();
        assert!(zeros.to_string().contains("all zeros"), "{zeros}");
    }
}
