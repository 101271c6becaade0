//! What the guard around every entry point does with a panic: it becomes `JP_ERR_INTERNAL`
//! with a message, and an agent whose call panicked is refused afterwards but can be freed.

use std::ffi::{CStr, CString};
use std::ptr;

use jointppo_capi::error::guard;
use jointppo_capi::*;

fn last_error() -> String {
    // SAFETY: jp_last_error never returns NULL, and the text lives until the next call.
    unsafe { CStr::from_ptr(jp_last_error()) }
        .to_string_lossy()
        .into_owned()
}

#[test]
fn a_panic_becomes_an_internal_error_with_its_message() {
    let rc = guard("jp_test", || panic!("boom {}", 42));
    assert_eq!(rc, JP_ERR_INTERNAL);
    assert_eq!(last_error(), "jp_test: internal error (panic): boom 42");
    let rc = guard("jp_test", || Err(Error::arg("x", "has a \0 inside")));
    assert_eq!(rc, JP_ERR_INVALID_ARGUMENT);
    assert_eq!(
        last_error(),
        "jp_test: invalid argument `x`: has a \\0 inside"
    );
}

#[test]
fn an_agent_whose_call_panicked_is_refused_but_can_be_freed() {
    let config = CString::new(
        "total_timesteps = 8\nnum_envs = 1\nnum_steps = 4\nobs_dim = 2\n\
         [action]\nkind = \"continuous\"\ndim = 1\n[ppo]\nnum_minibatches = 1\n",
    )
    .unwrap();
    let mut agent = ptr::null_mut();
    // SAFETY: a NUL-terminated string and a writable out pointer.
    let rc = unsafe { jp_agent_new(config.as_ptr(), &mut agent) };
    assert_eq!(rc, JP_OK, "{}", last_error());
    let rc = guard("jp_test", || {
        with_agent(agent, |_| -> Result<()> { panic!("midway") })
    });
    assert_eq!(rc, JP_ERR_INTERNAL);
    let mut stats = AgentStats::default();
    // SAFETY: a writable out pointer.
    let rc = unsafe { jp_agent_stats(agent, &mut stats) };
    assert_eq!(rc, JP_ERR_INTERNAL);
    assert!(
        last_error().contains("state may be inconsistent"),
        "{}",
        last_error()
    );
    assert_eq!(jp_agent_free(agent), JP_OK);
    assert_eq!(jp_agent_free(agent), JP_ERR_INVALID_HANDLE);
}
