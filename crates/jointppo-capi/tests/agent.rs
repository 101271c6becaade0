//! The agent API through its C signatures: a training loop with save and load, and every bad
//! input (NULL, freed and made-up handles, wrong buffer sizes, bad flags, non-finite values,
//! bad configs, calls out of order) reported as a code and a message, with nothing written.

mod common;

use std::ffi::{c_char, CString};
use std::ptr;

use common::{assert_fails, c_path, info, last_error, new_agent, stats};
use jointppo_capi::*;

const CONFIG: &str = r#"
seed = 3
total_timesteps = 64
num_envs = 2
num_steps = 4
obs_dim = 3

[action]
kind = "discrete"
heads = [3, 2]

[ppo]
num_minibatches = 2
update_epochs = 2

[network]
kind = "mlp"
hidden = [8]
"#;

/// An agent's input and output arrays for one step, sized from its info.
struct Step {
    rows: usize,
    obs: Vec<f32>,
    masks: Vec<u8>,
    actions: Vec<f32>,
    logp: Vec<f32>,
    values: Vec<f32>,
}

const UNWRITTEN: f32 = -777.0;

impl Step {
    fn new(info: AgentInfo, t: usize) -> Self {
        Self::with_rows(info, info.num_envs, t)
    }

    fn with_rows(info: AgentInfo, rows: usize, t: usize) -> Self {
        Step {
            rows,
            obs: (0..rows * info.obs_dim)
                .map(|i| ((i + t) % 5) as f32 * 0.3 - 0.5)
                .collect(),
            masks: vec![1; rows * info.mask_len],
            actions: vec![UNWRITTEN; rows * info.n_sub],
            logp: vec![UNWRITTEN; rows * info.n_sub],
            values: vec![UNWRITTEN; rows],
        }
    }

    fn act_with(
        &mut self,
        f: unsafe extern "C" fn(
            *mut Agent,
            usize,
            *const f32,
            usize,
            *const u8,
            usize,
            *mut f32,
            usize,
            *mut f32,
            usize,
            *mut f32,
            usize,
        ) -> i32,
        agent: *mut Agent,
    ) -> i32 {
        // SAFETY: every pointer is to an owned array of the length given.
        unsafe {
            f(
                agent,
                self.rows,
                self.obs.as_ptr(),
                self.obs.len(),
                self.masks.as_ptr(),
                self.masks.len(),
                self.actions.as_mut_ptr(),
                self.actions.len(),
                self.logp.as_mut_ptr(),
                self.logp.len(),
                self.values.as_mut_ptr(),
                self.values.len(),
            )
        }
    }

    fn act(&mut self, agent: *mut Agent) -> i32 {
        self.act_with(jp_agent_act, agent)
    }

    fn unwritten(&self) -> bool {
        [&self.actions, &self.logp, &self.values]
            .iter()
            .all(|v| v.iter().all(|&x| x == UNWRITTEN))
    }
}

fn observe(agent: *mut Agent, rewards: &[f32], terminated: &[u8], truncated: &[u8]) -> i32 {
    observe_updating(agent, rewards, terminated, truncated, &mut 0)
}

/// `jp_agent_observe` with next observations of the test config's shape (3 values per env);
/// writes whether it trained to `updated`.
fn observe_updating(
    agent: *mut Agent,
    rewards: &[f32],
    terminated: &[u8],
    truncated: &[u8],
    updated: &mut i32,
) -> i32 {
    assert_eq!(rewards.len(), terminated.len());
    assert_eq!(rewards.len(), truncated.len());
    let next_obs = vec![0.25f32; rewards.len() * 3];
    // SAFETY: owned arrays; the length is that of `rewards`, the others are checked to match.
    unsafe {
        jp_agent_observe(
            agent,
            rewards.as_ptr(),
            terminated.as_ptr(),
            truncated.as_ptr(),
            rewards.len(),
            next_obs.as_ptr(),
            next_obs.len(),
            ptr::null(),
            0,
            updated,
        )
    }
}

fn temp_path(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("jointppo-capi-{}-{name}", std::process::id()))
}

#[test]
fn an_agent_trains_saves_and_loads_through_the_c_api() {
    let agent = new_agent(CONFIG);
    let info = info(agent);
    assert_eq!(
        info,
        AgentInfo {
            num_envs: 2,
            obs_dim: 3,
            n_sub: 2,
            mask_len: 5,
            discrete: 1
        }
    );
    for t in 0..9 {
        let mut step = Step::new(info, t);
        // Head 0 may only pick choice 2 in env 0.
        step.masks[..2].fill(0);
        assert_eq!(step.act(agent), JP_OK, "{}", last_error());
        assert_eq!(step.actions[0], 2.0);
        assert!(step
            .actions
            .iter()
            .all(|a| a.fract() == 0.0 && *a >= 0.0 && *a < 3.0));
        assert!(step.logp.iter().all(|l| l.is_finite() && *l <= 0.0));
        assert!(step.values.iter().all(|v| v.is_finite()));
        let rewards = [step.actions[1], 1.0 - step.actions[3]];
        let ended = (t % 3 == 2) as u8;
        let mut updated = -1;
        let rc = observe_updating(agent, &rewards, &[0, ended], &[ended, 0], &mut updated);
        assert_eq!(rc, JP_OK, "{}", last_error());
        assert_eq!(
            updated,
            (t % 4 == 3) as i32,
            "observe trains at a rollout's end"
        );
    }
    let s = stats(agent);
    assert_eq!((s.global_step, s.updates), (18, 2));
    assert_eq!(s.episodes, 6);
    assert!(s.episodic_return_mean.is_finite());
    assert_eq!(s.last_update.epochs, 2);
    assert!(s.last_update.lr > 0.0);
    let by_kind = s.last_update.unclipped_sample_frac_by_kind;
    assert!(
        by_kind.iter().all(|f| (0.0..=1.0).contains(f)),
        "{by_kind:?}"
    );
    assert_eq!(
        by_kind[JP_LOSS_COMPOUND as usize],
        s.last_update.unclipped_sample_frac
    );

    let path = temp_path("roundtrip.safetensors");
    let c = c_path(&path);
    // SAFETY: a NUL-terminated path.
    assert_eq!(
        unsafe { jp_agent_save(agent, c.as_ptr()) },
        JP_OK,
        "{}",
        last_error()
    );
    let mut loaded = ptr::null_mut();
    // SAFETY: a NUL-terminated path and a writable out pointer.
    assert_eq!(
        unsafe { jp_agent_load(c.as_ptr(), &mut loaded) },
        JP_OK,
        "{}",
        last_error()
    );
    std::fs::remove_file(&path).unwrap();
    assert_ne!(loaded, agent);
    assert_eq!(stats(loaded), s);
    let (mut a, mut b) = (Step::new(info, 4), Step::new(info, 4));
    assert_eq!(a.act_with(jp_agent_act_greedy, agent), JP_OK);
    assert_eq!(b.act_with(jp_agent_act_greedy, loaded), JP_OK);
    assert_eq!((a.actions, a.logp, a.values), (b.actions, b.logp, b.values));

    assert_eq!(jp_agent_set_training(loaded, 0), JP_OK);
    for rows in [1, 2, 5] {
        let mut evaluation = Step::with_rows(info, rows, 0);
        assert_eq!(
            evaluation.act(loaded),
            JP_OK,
            "{rows} rows: {}",
            last_error()
        );
        assert!(!evaluation.unwritten());
        let mut greedy = Step::with_rows(info, rows, 0);
        assert_eq!(greedy.act_with(jp_agent_act_greedy, agent), JP_OK);
    }
    assert_eq!(
        stats(loaded).global_step,
        s.global_step,
        "acting only: no observe needed"
    );
    let mut three = Step::with_rows(info, 3, 0);
    assert_fails(three.act(agent), JP_ERR_INVALID_ARGUMENT, "num_envs = 2");
    assert!(three.unwritten());

    assert_eq!(jp_agent_free(agent), JP_OK);
    assert_eq!(jp_agent_free(loaded), JP_OK);
}

#[test]
fn null_freed_and_made_up_handles_are_refused() {
    let freed = new_agent(CONFIG);
    let shapes = info(freed);
    assert_eq!(jp_agent_free(freed), JP_OK);
    let made_up: *mut Agent = ptr::without_provenance_mut(0xdead_beef);
    let path = c_path(&temp_path("never-written.safetensors"));
    for (handle, code, fragment) in [
        (ptr::null_mut(), JP_ERR_NULL_POINTER, "`agent` is NULL"),
        (freed, JP_ERR_INVALID_HANDLE, "is not live"),
        (made_up, JP_ERR_INVALID_HANDLE, "0xdeadbeef is not live"),
    ] {
        let mut step = Step::new(shapes, 0);
        assert_fails(step.act(handle), code, fragment);
        assert_fails(step.act_with(jp_agent_act_greedy, handle), code, fragment);
        assert!(step.unwritten());
        assert_fails(observe(handle, &[0.0; 2], &[0; 2], &[0; 2]), code, fragment);
        let mut info = AgentInfo::default();
        let mut stats = AgentStats::default();
        // SAFETY (all): owned out values, a NUL-terminated path, owned arrays.
        unsafe {
            assert_fails(jp_agent_info(handle, &mut info), code, fragment);
            assert_fails(jp_agent_stats(handle, &mut stats), code, fragment);
            assert_fails(jp_agent_save(handle, path.as_ptr()), code, fragment);
        }
        assert_eq!(info, AgentInfo::default());
        assert_eq!(stats, AgentStats::default());
        assert_fails(jp_agent_set_training(handle, 1), code, fragment);
    }
    assert_fails(
        jp_agent_free(freed),
        JP_ERR_INVALID_HANDLE,
        "jp_agent_free: agent handle",
    );
    assert_fails(jp_agent_free(made_up), JP_ERR_INVALID_HANDLE, "is not live");
    assert_eq!(
        jp_agent_free(ptr::null_mut()),
        JP_OK,
        "free(NULL) is a no-op"
    );
}

#[test]
fn wrong_buffer_sizes_bad_flags_and_non_finite_inputs_are_refused() {
    let agent = new_agent(CONFIG);
    let info = info(agent);
    /// What is spoilt, the code and message fragment expected, and the spoiling.
    type Case = (&'static str, i32, &'static str, fn(&mut Step));
    let cases: [Case; 7] = [
        (
            "obs too short",
            JP_ERR_INVALID_ARGUMENT,
            "`obs_len`: is 5, expected rows x obs_dim = 2 x 3",
            |s| {
                s.obs.pop();
            },
        ),
        (
            "masks too long",
            JP_ERR_INVALID_ARGUMENT,
            "`masks_len`: is 11, expected rows x mask_len = 2 x 5",
            |s| s.masks.push(1),
        ),
        (
            "actions too short",
            JP_ERR_INVALID_ARGUMENT,
            "`actions_len`: is 3, expected rows x n_sub = 4",
            |s| {
                s.actions.pop();
            },
        ),
        (
            "logp too long",
            JP_ERR_INVALID_ARGUMENT,
            "`logp_len`: is 5",
            |s| s.logp.push(UNWRITTEN),
        ),
        (
            "values too short",
            JP_ERR_INVALID_ARGUMENT,
            "`values_len`: is 1, expected rows = 2",
            |s| {
                s.values.pop();
            },
        ),
        (
            "mask byte 2",
            JP_ERR_INVALID_ARGUMENT,
            "`masks`: [4] is 2",
            |s| s.masks[4] = 2,
        ),
        ("NaN in obs", JP_ERR_NON_FINITE, "`obs`", |s| {
            s.obs[2] = f32::NAN
        }),
    ];
    for (case, code, fragment, spoil) in cases {
        let mut step = Step::new(info, 0);
        spoil(&mut step);
        let (actions, logp, values) = (step.actions.len(), step.logp.len(), step.values.len());
        let rc = step.act(agent);
        assert_fails(rc, code, fragment);
        assert!(
            step.actions
                .iter()
                .chain(&step.logp)
                .chain(&step.values)
                .all(|&x| x == UNWRITTEN),
            "{case}: outputs written"
        );
        assert_eq!(
            (actions, logp, values),
            (step.actions.len(), step.logp.len(), step.values.len())
        );
    }
    // The failed calls recorded nothing: the agent still expects an act.
    assert_fails(
        observe(agent, &[0.0; 2], &[0; 2], &[0; 2]),
        JP_ERR_INVALID_STATE,
        "observe called without a preceding act",
    );

    let mut step = Step::new(info, 0);
    assert_eq!(step.act(agent), JP_OK);
    let mut again = Step::new(info, 1);
    assert_fails(again.act(agent), JP_ERR_INVALID_STATE, "act called twice");
    assert!(again.unwritten());
    // A save between act and observe is allowed: the loaded agent awaits that observe too.
    let path = temp_path("mid-step.safetensors");
    let c = c_path(&path);
    let mut loaded = ptr::null_mut();
    // SAFETY: a NUL-terminated path and a writable out pointer.
    unsafe {
        assert_eq!(jp_agent_save(agent, c.as_ptr()), JP_OK, "{}", last_error());
        assert_eq!(
            jp_agent_load(c.as_ptr(), &mut loaded),
            JP_OK,
            "{}",
            last_error()
        );
    }
    std::fs::remove_file(&path).unwrap();
    assert_fails(
        Step::new(info, 1).act(loaded),
        JP_ERR_INVALID_STATE,
        "act called twice",
    );
    assert_eq!(observe(loaded, &[1.0, 0.0], &[0; 2], &[0; 2]), JP_OK);
    assert_eq!(jp_agent_free(loaded), JP_OK);
    assert_fails(
        observe(agent, &[0.0; 3], &[0; 3], &[0; 3]),
        JP_ERR_INVALID_ARGUMENT,
        "`rewards`",
    );
    assert_fails(
        observe(agent, &[f32::INFINITY, 0.0], &[0; 2], &[0; 2]),
        JP_ERR_NON_FINITE,
        "`rewards`",
    );
    assert_fails(
        observe(agent, &[0.0; 2], &[0, 3], &[0; 2]),
        JP_ERR_INVALID_ARGUMENT,
        "`terminated`: [1] is 3",
    );
    // SAFETY: owned arrays; the NULL ones come with the lengths that make them refused.
    unsafe {
        let (r, f) = ([0.0f32; 2], [0u8; 2]);
        let next_obs = [0.0f32; 6];
        let observe_with =
            |truncated: *const u8, next: (*const f32, usize), last: (*const f32, usize)| {
                let mut updated = -1;
                let rc = jp_agent_observe(
                    agent,
                    r.as_ptr(),
                    f.as_ptr(),
                    truncated,
                    2,
                    next.0,
                    next.1,
                    last.0,
                    last.1,
                    &mut updated,
                );
                assert_eq!(updated, -1, "nothing written on failure");
                rc
            };
        let next = (next_obs.as_ptr(), 6);
        let rc = observe_with(ptr::null(), next, (ptr::null(), 0));
        assert_fails(rc, JP_ERR_NULL_POINTER, "`truncated` is NULL");
        let final_obs = [0.0f32; 5];
        let rc = observe_with(f.as_ptr(), next, (final_obs.as_ptr(), 5));
        assert_fails(rc, JP_ERR_INVALID_ARGUMENT, "`final_obs`: has 5 elements");
        let rc = observe_with(f.as_ptr(), (final_obs.as_ptr(), 5), (ptr::null(), 0));
        assert_fails(rc, JP_ERR_INVALID_ARGUMENT, "`next_obs`: has 5 elements");
        let rc = observe_with(f.as_ptr(), (ptr::null(), 6), (ptr::null(), 0));
        assert_fails(rc, JP_ERR_NULL_POINTER, "`next_obs` is NULL");
    }
    assert_eq!(
        observe(agent, &[1.0, 0.0], &[0; 2], &[0; 2]),
        JP_OK,
        "{}",
        last_error()
    );
    assert_fails(
        jp_agent_set_training(agent, 2),
        JP_ERR_INVALID_ARGUMENT,
        "`training`: is 2",
    );
    assert_eq!(jp_agent_free(agent), JP_OK);
}

fn create(config: *const c_char) -> (i32, *mut Agent) {
    let mut agent = ptr::null_mut();
    // SAFETY: `config` is NULL or NUL-terminated; a writable out pointer.
    let rc = unsafe { jp_agent_new(config, &mut agent) };
    (rc, agent)
}

#[test]
fn bad_configs_and_files_are_refused_naming_the_key() {
    let bad_gamma = format!("{CONFIG}\n[loss]\nkind = \"mix-ratio\"\nclip_coef = -1.5\n");
    for (config, fragment) in [
        ("num_envs = ", "<document>"),
        ("seed = 1\ntotal_timesteps = 8\nnum_steps = 4\n", "num_envs"),
        (CONFIG.replace("obs_dim = 3", "").as_str(), "`obs_dim`"),
        (
            CONFIG.replace("heads = [3, 2]", "heads = [3, 0]").as_str(),
            "action.heads[1]",
        ),
        (
            CONFIG
                .replace("update_epochs = 2", "update_epochs = \"two\"")
                .as_str(),
            "ppo.update_epochs",
        ),
        (bad_gamma.as_str(), "loss.clip_coef"),
    ] {
        let text = CString::new(config).unwrap();
        let (rc, agent) = create(text.as_ptr());
        assert_fails(rc, JP_ERR_INVALID_CONFIG, fragment);
        assert!(agent.is_null(), "nothing written on failure");
    }
    let (rc, agent) = create(ptr::null());
    assert_fails(rc, JP_ERR_NULL_POINTER, "`config_toml` is NULL");
    assert!(agent.is_null());
    let latin1 = CString::new(b"seed = \xe9".to_vec()).unwrap();
    assert_fails(
        create(latin1.as_ptr()).0,
        JP_ERR_INVALID_ARGUMENT,
        "not UTF-8",
    );
    let text = CString::new(CONFIG).unwrap();
    // SAFETY: a NUL-terminated string; the NULL out pointer must be refused.
    let rc = unsafe { jp_agent_new(text.as_ptr(), ptr::null_mut()) };
    assert_fails(rc, JP_ERR_NULL_POINTER, "`agent_out` is NULL");

    let mut loaded = ptr::null_mut();
    let missing = c_path(&temp_path("missing.safetensors"));
    // SAFETY: NUL-terminated paths and a writable out pointer.
    unsafe {
        assert_fails(
            jp_agent_load(missing.as_ptr(), &mut loaded),
            JP_ERR_IO,
            "missing.safetensors",
        );
        let garbage = temp_path("garbage.safetensors");
        std::fs::write(&garbage, b"not a checkpoint").unwrap();
        let rc = jp_agent_load(c_path(&garbage).as_ptr(), &mut loaded);
        std::fs::remove_file(&garbage).unwrap();
        assert_fails(rc, JP_ERR_CHECKPOINT, "garbage.safetensors");
        assert_fails(
            jp_agent_load(ptr::null(), &mut loaded),
            JP_ERR_NULL_POINTER,
            "`path` is NULL",
        );
    }
    assert!(loaded.is_null());
}

#[test]
fn calls_on_one_agent_from_several_threads_are_serialised() {
    let agent = new_agent(CONFIG);
    let info = info(agent);
    // Raw pointers are not Send; the handle is an id, so passing its value is all it takes.
    let id = agent.addr();
    let threads: Vec<_> = (0..4)
        .map(|t| {
            std::thread::spawn(move || {
                let agent: *mut Agent = ptr::without_provenance_mut(id);
                let mut step = Step::new(info, t);
                (0..10).all(|_| step.act_with(jp_agent_act_greedy, agent) == JP_OK)
            })
        })
        .collect();
    assert!(threads.into_iter().all(|t| t.join().unwrap()));
    assert_eq!(jp_agent_free(agent), JP_OK);
}

/// Inputs that used to end the host process or hang it are clean errors through the C ABI: a
/// config past the machine, a checkpoint that is a device, a FIFO or a flipped bit.
#[test]
fn configs_past_the_machine_and_special_files_are_errors_not_crashes() {
    let text = CString::new(format!("torch_threads = 100000\n{CONFIG}")).unwrap();
    let mut agent = ptr::null_mut();
    // SAFETY: a NUL-terminated string and a writable out pointer.
    let rc = unsafe { jp_agent_new(text.as_ptr(), &mut agent) };
    assert_fails(rc, JP_ERR_INVALID_CONFIG, "`torch_threads`");
    assert!(agent.is_null(), "nothing written on failure");
    let huge = CONFIG.replace("num_envs = 2", "num_envs = 1000000000");
    let text = CString::new(huge.replace("total_timesteps = 64", "total_timesteps = 100000000000"))
        .unwrap();
    let mut agent = ptr::null_mut();
    // SAFETY: as above.
    let rc = unsafe { jp_agent_new(text.as_ptr(), &mut agent) };
    assert_fails(rc, JP_ERR_INVALID_CONFIG, "memory limit");

    let dir = temp_path("special");
    std::fs::create_dir_all(&dir).unwrap();
    let fifo = dir.join("fifo");
    assert!(std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let good = new_agent(CONFIG);
    let saved = dir.join("good.safetensors");
    let c = c_path(&saved);
    // SAFETY: a NUL-terminated path.
    assert_eq!(unsafe { jp_agent_save(good, c.as_ptr()) }, JP_OK);
    let mut bytes = std::fs::read(&saved).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    let flipped = dir.join("flipped.safetensors");
    std::fs::write(&flipped, bytes).unwrap();
    for (path, fragment) in [
        (std::path::PathBuf::from("/dev/zero"), "not a regular file"),
        (fifo, "not a regular file"),
        (flipped, "is corrupted"),
    ] {
        let c = c_path(&path);
        let mut loaded = ptr::null_mut();
        // SAFETY: a NUL-terminated path and a writable out pointer.
        let rc = unsafe { jp_agent_load(c.as_ptr(), &mut loaded) };
        assert_fails(rc, JP_ERR_CHECKPOINT, fragment);
        assert!(loaded.is_null());
    }
    assert_eq!(jp_agent_free(good), JP_OK);
    std::fs::remove_dir_all(dir).unwrap();
}
