//! # tally — what a stokes trace accumulates, and its files
//!
//! The contract between the transport (`trace`, which fills tallies) and the
//! analysis (`analyze`, which reads them): neither knows the other, both know
//! this crate. A trace runs in batches; each batch accumulates a
//! [`BatchTally`] (f64, sequential), and batches are added into a [`Tally`]
//! in u64 fixed point, so the result is bitwise the same whatever the thread
//! count, sharding or interruptions.
//!
//! Code map:
//! - [`batch`]: the [`TallyLayout`], one batch's [`BatchTally`], the end
//!   [`Bucket`]s, [`ExitFace`]s and [`EventKind`]s;
//! - [`total`]: fixed point, the [`TallyTotals`], per-batch
//!   [`BatchSummary`] records, the [`TallyHeader`], the [`Tally`] and what
//!   it can hold ([`MAX_PHOTONS`], [`MAX_BATCHES`]);
//! - [`mode`]: the transport [`Mode`] (poly or mono) and its default;
//! - [`file`]: the `.tally` format (`# Format`, with a numpy recipe), its
//!   writer and its checking reader;
//! - [`sidecar`]: `<tally>.run.json`, the run's cost, read into one typed
//!   [`RunInfo`];
//! - [`atomic`]: the one atomic writer of every stokes output
//!   ([`write_atomic`], [`write_atomic_set`]) and companion file names;
//! - [`section`]: the optional parts of a tally ([`Sections`], stored as
//!   tagged sections of a version-3 file) and how a new one is added
//!   ([`TallySection`]);
//! - [`farfield`]: the optional far-field over the whole sphere
//!   ([`FarField`], section `FARFIELD`);
//! - [`reflector`]: the `REFLECTR` section, photons absorbed by a
//!   reflector cup's wall (`absorbed.reflector`, [`ReflectorAbsorbed`]);
//! - [`reweight`]: the `REWEIGHT` section, per-scale-factor tallies of a
//!   curve from one run ([`reweight::Reweight`]);
//! - [`spot_blocks`]: the `SPOTBLKS` section, the image channel and the
//!   polar-angle projections per block of batches, for the standard errors
//!   of the spot figures and the angular table ([`SpotBlocks`]);
//! - [`lock`]: one writer per tally ([`TallyLock`]);
//! - [`error`]: [`TallyFileError`], the error of every file operation here.
//!
//! Architecture invariant: this crate is a leaf (no workspace crate below
//! it) and holds the only file I/O of the tally, its sidecar and lock.
//!
//! [`file`]: mod@file

#![warn(missing_docs)]

pub mod atomic;
pub mod batch;
pub mod error;
pub mod farfield;
pub mod file;
pub mod lock;
pub mod mode;
pub mod reflector;
pub mod reweight;
pub mod section;
pub mod sidecar;
pub mod spot_blocks;
pub mod total;

pub use atomic::{
    check_writable, companion_path, stage_file, write_atomic, write_atomic_set, StagedFile,
    TEMP_PREFIX,
};
pub use batch::{
    BatchTally, Bucket, Carried, EventKind, ExitFace, TallyLayout, N_BUCKETS, N_EVENTS,
};
pub use error::TallyFileError;
pub use farfield::{BatchFarField, FarField, FarFieldBatchRecord, MAX_FARFIELD_BINS};
pub use file::{
    read_tally, read_tally_file, write_tally_bytes, write_tally_file, PREAMBLE_LEN,
    TALLY_FORMAT_VERSION, TALLY_MAGIC,
};
/// The vector type of exit points and directions ([`BatchTally::record_escape`]).
pub use glam::DVec3;
pub use lock::{lock_path, TallyLock};
pub use mode::Mode;
pub use reflector::ReflectorAbsorbed;
pub use section::{BatchSections, Sections, TallySection, Words};
pub use sidecar::{read_run_sidecar, sidecar_path, write_run_sidecar, RunInfo};
pub use spot_blocks::{SpotBlocks, MAX_SPOT_BLOCKS};
pub use total::{
    from_fixed, n_batches, to_fixed, BatchSummary, Tally, TallyError, TallyHeader, TallyTotals,
    FIXED_SCALE, MAX_BATCHES, MAX_PHOTONS,
};
