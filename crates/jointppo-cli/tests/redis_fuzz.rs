//! A stream-entry fuzzer against a real `redis-server`: during a distributed run, a few hundred
//! forged entries (fixed seed) are added straight to the experience stream: exact replays,
//! segments with random metadata (sequence numbers, versions ahead and behind, huge shapes,
//! other fingerprints and runs), arrays cut, lengthened or filled with extreme values, and
//! truncated or mutated safetensors bytes, plus entries with missing or odd fields. Afterwards
//! the trainer has finished its run and the accounting holds: every entry the stream accepted
//! was trained on or dropped with a reason.

mod redis_server;

use std::thread::sleep;
use std::time::{Duration, Instant};

use jointppo::experience::segment::Segment;
use redis_server::*;

const CASES: usize = 400;

/// xorshift64*: a fixed, seeded stream of cases.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    fn pick<T: Copy>(&mut self, from: &[T]) -> T {
        from[self.below(from.len())]
    }
}

const SIZES: [usize; 9] = [0, 1, 3, 4, 16, 32, 4 + (1 << 62), 1 << 61, usize::MAX];
const VALUES: [f32; 9] = [
    f32::NAN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    3e38,
    -3e38,
    1e10,
    0.0,
    -1.0,
    7.5,
];

/// A segment with its metadata or one array mutated, acted by `version` unless mutated.
fn mutate_segment(rng: &mut Rng, real: &Segment, version: u64) -> Segment {
    let mut s = real.clone();
    s.version = version;
    s.incarnation = rng.next();
    s.seq = rng.next() % 4;
    match rng.below(16) {
        0 => s.n_envs = rng.pick(&SIZES),
        // Shapes that agree with the arrays, unless lengths are checked against the config.
        14 => s.n_envs = WRAPPING_N_ENVS,
        15 => {
            s = with_half_the_steps(real);
            s.version = version;
            s.incarnation = rng.next();
        }
        1 => s.steps = rng.pick(&SIZES),
        2 => s.version = rng.pick(&[u64::MAX, 1 << 40, 1000, 0]),
        3 => s.fingerprint = format!("{:016x}", rng.next()),
        4 => s.run = format!("{:016x}", rng.next()),
        5 => s.sampler = String::from_utf8_lossy(&rng.next().to_le_bytes()).into_owned(),
        6 => {
            let n = rng.below(s.columns.obs.len() + 1);
            s.columns.obs.truncate(n)
        }
        7 => s.columns.logp.push(0.0),
        8 => {
            let i = rng.below(s.columns.rewards.len());
            s.columns.rewards[i] = rng.pick(&VALUES)
        }
        9 => {
            let i = rng.below(s.columns.obs.len());
            s.columns.obs[i] = rng.pick(&VALUES)
        }
        10 => {
            let i = rng.below(s.columns.logp.len());
            s.columns.logp[i] = rng.pick(&VALUES)
        }
        11 => s.columns.truncated = vec![true; s.columns.truncated.len()],
        12 => s.episode_lengths.push(rng.pick(&VALUES)),
        // Untouched apart from its identity: trained on like any sampler's.
        _ => {}
    }
    s
}

/// The bytes of an entry, mangled.
fn mutate_bytes(rng: &mut Rng, real: &[u8]) -> Vec<u8> {
    let mut b = real.to_vec();
    match rng.below(5) {
        0 => b.truncate(rng.below(b.len())),
        1 => {
            for _ in 0..1 + rng.below(8) {
                let i = rng.below(b.len());
                b[i] ^= 1 << rng.below(8);
            }
        }
        2 => {
            // The header length.
            let n = rng.pick(&[0u64, 7, u64::MAX, 1 << 40, b.len() as u64]);
            b[..8].copy_from_slice(&n.to_le_bytes());
        }
        3 => {
            // Inside the JSON header (shapes, offsets, metadata).
            let header = u64::from_le_bytes(b[..8].try_into().unwrap()) as usize;
            let i = 8 + rng.below(header.min(b.len() - 8).max(1));
            b[i] = rng.pick(b"0123456789[],:\"{}9");
        }
        _ => b = (0..rng.below(64)).map(|_| rng.next() as u8).collect(),
    }
    b
}

#[test]
fn forged_stream_entries_never_end_the_run_and_are_all_accounted_for() {
    let dir = tmp("fuzz");
    let redis = Redis::start(&dir.join("redis"));
    let out = dir.join("run");
    // A run long enough (several times the forging's 5 s of pauses, even on a fast machine)
    // that the forged entries are judged during it, not merely counted as run_ended.
    let trainer = trainer(&redis, &out, &["--set", "total_timesteps=393216"]);
    let s1 = start_sampler(&redis, "s1", &[]);
    let s2 = start_sampler(&redis, "s2", &[]);
    let captured = redis.capture_segment();
    let real = Segment::from_bytes(&captured, "captured").unwrap();
    let mut conn = redis.client();
    let mut rng = Rng(0x6a09_e667_f3bc_c908);
    let started = Instant::now();
    let mut version = real.version;
    for case in 0..CASES {
        if case % 8 == 0 {
            // Forged segments as fresh as the samplers' (else most would merely be stale).
            version = redis::cmd("GET")
                .arg("jointppo:params:version")
                .query(&mut conn)
                .unwrap();
        }
        let segment = mutate_segment(&mut rng, &real, version).to_bytes().unwrap();
        let data = match rng.below(4) {
            0 => captured.clone(),
            1 => mutate_bytes(&mut rng, &captured),
            _ => segment,
        };
        let fields: Vec<(&str, &[u8])> = match rng.below(12) {
            0 => vec![("data", &data)],
            1 => vec![("format", b"jointppo-segment")],
            2 => vec![("format", b"jointppo-params"), ("data", &data)],
            3 => vec![
                ("format", b"jointppo-segment"),
                ("data", &data),
                ("x", b"y"),
            ],
            _ => vec![("format", b"jointppo-segment"), ("data", &data)],
        };
        redis.xadd(&mut conn, &fields);
        if case % 8 == 0 {
            sleep(Duration::from_millis(100));
        }
    }
    eprintln!("{CASES} forged entries in {:?}", started.elapsed());
    let t = finish(trainer, "trainer");
    finish(s1, "sampler s1");
    finish(s2, "sampler s2");
    let acc = assert_nothing_lost(&redis, &out);
    eprintln!("accounting {acc}, {:?} in all", started.elapsed());
    let stdout = String::from_utf8_lossy(&t.stdout);
    let steps: u64 = stdout
        .split("trained ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(steps >= 393216, "the run did not reach its total: {stdout}");
    for reason in ["malformed", "foreign", "duplicate", "from_the_future"] {
        assert!(dropped(&acc, reason) > 0, "no {reason} entries: {acc}");
    }
    let _ = std::fs::remove_dir_all(dir);
}
