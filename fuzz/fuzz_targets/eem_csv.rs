#![no_main]
//! Fuzz target `eem_csv`: see `stokes::fuzz_entry::eem_csv` (the replay test calls the same function).

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // Ok or a clear Err are both fine; only a panic (or a hang) is a finding.
    let _ = stokes::fuzz_entry::eem_csv(data);
});
