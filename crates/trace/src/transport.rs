//! Photon transport (poly and mono). Owned by the transport work; this stub
//! fixes the signature the runner calls.

use crate::rng::Rng;
use crate::setup::TraceScene;
use crate::tally::BatchTally;
use crate::{Mode, TraceError};

/// A scene prepared for tracing (per-bin coefficients flattened, majorants…).
pub struct Transport {
    scene: TraceScene,
}

impl Transport {
    pub fn new(scene: TraceScene) -> Result<Self, TraceError> {
        Ok(Self { scene })
    }

    pub fn scene(&self) -> &TraceScene {
        &self.scene
    }

    /// Traces `photons` photons of `mode` with `rng` into `out` (which the
    /// caller cleared). Deterministic given the rng state.
    pub fn trace_batch(&self, mode: Mode, rng: &mut Rng, photons: u64, out: &mut BatchTally) {
        let _ = (mode, rng);
        out.photons += photons;
        unimplemented!("transport not written yet")
    }
}
