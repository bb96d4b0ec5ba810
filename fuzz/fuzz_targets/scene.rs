#![no_main]
//! Fuzz target `scene`: see `stokes::fuzz_entry::scene` (the replay test calls the same function).

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // Ok or a clear Err are both fine; only a panic (or a hang) is a finding.
    let _ = stokes::fuzz_entry::scene(data, stokes_fuzz::work_dir());
});
