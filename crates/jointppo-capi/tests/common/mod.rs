//! What the C-signature test files share: the last error's text, asserting a failure's code and
//! message, an agent from a config, its info and stats, paths as C strings.
#![allow(dead_code)] // each test file uses its own part

use std::ffi::{CStr, CString};
use std::path::Path;
use std::ptr;

use jointppo_capi::*;

pub fn last_error() -> String {
    // SAFETY: jp_last_error never returns NULL, and the text lives until the next call.
    unsafe { CStr::from_ptr(jp_last_error()) }
        .to_string_lossy()
        .into_owned()
}

/// Asserts that `rc` is `code` and that the message names `fragment`.
#[track_caller]
pub fn assert_fails(rc: i32, code: i32, fragment: &str) {
    let message = last_error();
    assert_eq!(rc, code, "message: {message}");
    assert!(message.contains(fragment), "{message:?} lacks {fragment:?}");
}

/// Asserts that `rc` is `JP_OK`, with the message if not.
#[track_caller]
pub fn ok(rc: i32) {
    assert_eq!(rc, JP_OK, "{}", last_error());
}

pub fn new_agent(config: &str) -> *mut Agent {
    let text = CString::new(config).unwrap();
    let mut agent = ptr::null_mut();
    // SAFETY: a NUL-terminated string and a writable out pointer.
    ok(unsafe { jp_agent_new(text.as_ptr(), &mut agent) });
    agent
}

pub fn info(agent: *mut Agent) -> AgentInfo {
    let mut info = AgentInfo::default();
    // SAFETY: a writable out pointer.
    ok(unsafe { jp_agent_info(agent, &mut info) });
    info
}

pub fn stats(agent: *mut Agent) -> AgentStats {
    let mut stats = AgentStats::default();
    // SAFETY: a writable out pointer.
    ok(unsafe { jp_agent_stats(agent, &mut stats) });
    stats
}

pub fn c_path(path: &Path) -> CString {
    CString::new(path.to_str().unwrap()).unwrap()
}
