//! The mutation engine of the fuzz tests (`tests/fuzz_inputs.rs`): seeded
//! proptest runs that mutate real, valid inputs (bit flips, byte sets,
//! "interesting" integers, truncations, insertions, deletions, splices of
//! the input into itself and tokens of the format's dictionary) and check
//! a property on each result.
//!
//! The run is reproducible: a fixed seed (`TERRANAV_FUZZ_SEED` changes it)
//! and a fixed number of cases per target (`TERRANAV_FUZZ_SCALE` multiplies
//! it, for longer runs by hand). A failing input is shrunk by proptest and
//! written to `target/fuzz-failures/TARGET-HASH.bin`; copy it into
//! `tests/data/fuzz/TARGET/` to keep it as a regression case.
#![allow(dead_code)]

use std::path::PathBuf;
use std::time::Instant;

use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{
    Config, RngAlgorithm, RngSeed, TestCaseError, TestError, TestRng, TestRunner,
};

/// Integers that often sit on a boundary of a parser: 0, 1, the largest
/// and smallest values of each width.
const INTERESTING: [u32; 10] = [
    0,
    1,
    0x7f,
    0x80,
    0xff,
    0x7fff,
    0xffff,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_ffff,
];

/// Where a mutation applies: anywhere, or (`hot`) at one of the input's
/// non-zero bytes (a base file is mostly zeroed free space, where a flip
/// changes nothing).
#[derive(Clone, Debug)]
pub struct Pos {
    ix: Index,
    hot: bool,
}

impl Pos {
    fn at(&self, data: &[u8], hot: &[usize]) -> usize {
        if self.hot && !hot.is_empty() {
            hot[self.ix.index(hot.len())].min(data.len().saturating_sub(1))
        } else {
            self.ix.index(data.len().max(1))
        }
    }
}

/// One change of the input.
#[derive(Clone, Debug)]
pub enum Mutation {
    /// Flips one bit.
    Flip(Pos, u8),
    /// Sets one byte.
    Set(Pos, u8),
    /// Writes an interesting integer of 1, 2 or 4 bytes, in either order.
    Interesting(Pos, usize, usize, bool),
    /// Cuts the input.
    Truncate(Pos),
    /// Inserts bytes.
    Insert(Pos, Vec<u8>),
    /// Removes up to this many bytes.
    Delete(Pos, usize),
    /// Copies up to this many bytes of the input from one place over another.
    Splice(Pos, Pos, usize),
    /// Inserts a token of the format's dictionary (repeated 1–64 times).
    Token(Pos, Index, u8),
    /// Replaces the word (a run of letters, digits and `.+-_`) around a
    /// position by a token of the dictionary: a number or a name of a text
    /// format becomes another.
    Word(Pos, Index),
}

fn pos() -> impl Strategy<Value = Pos> {
    (any::<Index>(), prop::bool::weighted(0.6)).prop_map(|(ix, hot)| Pos { ix, hot })
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (pos(), 0u8..8).prop_map(|(p, b)| Mutation::Flip(p, b)),
        2 => (pos(), any::<u8>()).prop_map(|(p, b)| Mutation::Set(p, b)),
        2 => (pos(), 0usize..3, 0..INTERESTING.len(), any::<bool>())
            .prop_map(|(p, w, v, be)| Mutation::Interesting(p, w, v, be)),
        1 => pos().prop_map(Mutation::Truncate),
        1 => (pos(), prop::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(p, b)| Mutation::Insert(p, b)),
        1 => (pos(), 1usize..64).prop_map(|(p, n)| Mutation::Delete(p, n)),
        1 => (pos(), pos(), 1usize..256).prop_map(|(a, b, n)| Mutation::Splice(a, b, n)),
        2 => (pos(), any::<Index>(), 1u8..65).prop_map(|(p, t, n)| Mutation::Token(p, t, n)),
        2 => (pos(), any::<Index>()).prop_map(|(p, t)| Mutation::Word(p, t)),
    ]
}

/// 1 to 6 mutations.
pub fn mutations() -> impl Strategy<Value = Vec<Mutation>> {
    prop::collection::vec(mutation(), 1..7)
}

/// Applies `muts` in order to a copy of `seed`.
pub fn apply(seed: &[u8], muts: &[Mutation], dict: &[&[u8]]) -> Vec<u8> {
    let mut d = seed.to_vec();
    for m in muts {
        let hot: Vec<usize> = if d.len() > 1 << 16 {
            // Sample the non-zero bytes of a large input, not all of them.
            d.iter()
                .enumerate()
                .filter(|&(i, &b)| b != 0 && i % 7 == 0)
                .map(|(i, _)| i)
                .collect()
        } else {
            d.iter()
                .enumerate()
                .filter(|&(_, &b)| b != 0)
                .map(|(i, _)| i)
                .collect()
        };
        match m {
            Mutation::Flip(p, bit) if !d.is_empty() => {
                let i = p.at(&d, &hot);
                d[i] ^= 1 << bit;
            }
            Mutation::Set(p, b) if !d.is_empty() => {
                let i = p.at(&d, &hot);
                d[i] = *b;
            }
            Mutation::Interesting(p, w, v, be) if !d.is_empty() => {
                let width = [1usize, 2, 4][*w];
                let value = INTERESTING[*v].to_le_bytes();
                let mut bytes = value[..width].to_vec();
                if *be {
                    bytes.reverse();
                }
                let i = p.at(&d, &hot);
                for (k, b) in bytes.into_iter().enumerate() {
                    if let Some(x) = d.get_mut(i + k) {
                        *x = b;
                    }
                }
            }
            Mutation::Truncate(p) => {
                let i = p.at(&d, &hot);
                d.truncate(i);
            }
            Mutation::Insert(p, bytes) => {
                let i = p.at(&d, &hot).min(d.len());
                d.splice(i..i, bytes.iter().copied());
            }
            Mutation::Delete(p, n) if !d.is_empty() => {
                let i = p.at(&d, &hot);
                let end = (i + n).min(d.len());
                d.drain(i..end);
            }
            Mutation::Splice(from, to, n) if !d.is_empty() => {
                let (a, b) = (from.at(&d, &hot), to.at(&d, &hot));
                let n = (*n).min(d.len() - a).min(d.len() - b);
                let chunk = d[a..a + n].to_vec();
                d[b..b + n].copy_from_slice(&chunk);
            }
            Mutation::Token(p, t, n) if !dict.is_empty() => {
                let token = dict[t.index(dict.len())].repeat(usize::from(*n));
                let i = p.at(&d, &hot).min(d.len());
                d.splice(i..i, token);
            }
            Mutation::Word(p, t) if !dict.is_empty() && !d.is_empty() => {
                let word = |b: u8| b.is_ascii_alphanumeric() || b".+-_".contains(&b);
                let i = p.at(&d, &hot);
                let (mut a, mut b) = (i, i);
                while a > 0 && word(d[a - 1]) {
                    a -= 1;
                }
                while b < d.len() && word(d[b]) {
                    b += 1;
                }
                d.splice(a..b, dict[t.index(dict.len())].iter().copied());
            }
            _ => {}
        }
    }
    d
}

/// Cases of a target: `base` × `TERRANAV_FUZZ_SCALE` (default 1).
pub fn cases(base: u32) -> u32 {
    let scale: f64 = std::env::var("TERRANAV_FUZZ_SCALE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1.0);
    ((f64::from(base) * scale).round() as u32).max(1)
}

/// The seeded proptest configuration: `cases`, no shrinking beyond 2000
/// steps, no regression files in the source tree (the corpus is
/// `tests/data/fuzz/`).
pub fn config(cases: u32) -> Config {
    let seed = std::env::var("TERRANAV_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(15);
    Config {
        cases,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        max_shrink_iters: 2000,
        ..Config::default()
    }
}

/// A property of an input: `Err` names what went wrong.
pub type Check = dyn Fn(&[u8]) -> Result<(), String>;

/// A fuzz target: seeds, dictionary, an optional fix-up applied to half of
/// the mutated inputs (e.g. recomputing PNG chunk CRCs so the mutation
/// reaches the decoder), and the property.
pub struct Target<'a> {
    /// Name, also of the corpus folder `tests/data/fuzz/NAME/`.
    pub name: &'a str,
    /// Valid inputs to mutate.
    pub seeds: Vec<Vec<u8>>,
    /// Tokens of the format.
    pub dict: &'a [&'a [u8]],
    /// Applied to half of the mutated inputs.
    pub fixup: Option<fn(&mut [u8])>,
    /// The property: `Err` names what went wrong.
    pub check: &'a Check,
}

impl Target<'_> {
    /// Runs `cases` mutated inputs through the property. On a failure the
    /// shrunk input is written to `target/fuzz-failures/` and the test
    /// panics naming it.
    pub fn run(&self, cases: u32) {
        for (i, s) in self.seeds.iter().enumerate() {
            if let Err(e) = (self.check)(s) {
                panic!("{}: seed {i} fails the property itself: {e}", self.name);
            }
        }
        let start = Instant::now();
        let mut runner = TestRunner::new(config(cases));
        let strategy = (0..self.seeds.len(), mutations(), any::<bool>());
        let result = runner.run(&strategy, |(s, muts, fix)| {
            let input = self.input(s, &muts, fix);
            (self.check)(&input).map_err(TestCaseError::fail)
        });
        eprintln!(
            "fuzz {}: {cases} cases in {:.2} s",
            self.name,
            start.elapsed().as_secs_f64()
        );
        if let Err(e) = result {
            match e {
                TestError::Fail(why, (s, muts, fix)) => {
                    let input = self.input(s, &muts, fix);
                    let file = save_failure(self.name, &input);
                    panic!(
                        "{}: {why}\nminimal input ({} bytes) written to {} (mutations of seed {s}: {muts:?})",
                        self.name,
                        input.len(),
                        file.display()
                    );
                }
                TestError::Abort(why) => panic!("{}: aborted: {why}", self.name),
            }
        }
    }

    fn input(&self, s: usize, muts: &[Mutation], fix: bool) -> Vec<u8> {
        let mut input = apply(&self.seeds[s], muts, self.dict);
        if fix && let Some(f) = self.fixup {
            f(&mut input);
        }
        input
    }
}

/// Writes a failing input under `target/fuzz-failures/`.
fn save_failure(name: &str, input: &[u8]) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/fuzz-failures");
    let _ = std::fs::create_dir_all(&dir);
    let hash = terranav::io::base::fnv1a64(input);
    let file = dir.join(format!("{name}-{hash:016x}.bin"));
    let _ = std::fs::write(&file, input);
    file
}

/// A seeded RNG for building seeds.
pub fn rng() -> TestRng {
    TestRng::from_seed(RngAlgorithm::ChaCha, &[15; 32])
}
