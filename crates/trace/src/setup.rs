//! [`TraceScene`]: everything the transport needs, resolved and validated —
//! built by the CLI from the scene file, the `.spectra` file and the `.ply`
//! file. Owned by the transport work; fields may grow, meanings may not change.

use geometry::Body;
use medium::OpticalData;

use crate::cap::CapGeometry;
use crate::tally::TallyLayout;

/// Shape of the emitting area on the die top (z = 0, centred on the axis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SourceShape {
    Square { width_mm: f64, depth_mm: f64 },
    Disk { radius_mm: f64 },
    Point,
}

/// Angular distribution of the primary emission (upward hemisphere).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Emission {
    Lambertian,
    /// All photons along +z.
    Collimated,
}

#[derive(Debug, Clone, PartialEq)]
pub struct SourceModel {
    pub shape: SourceShape,
    pub emission: Emission,
    pub power_w: f64,
}

/// The die top: a diffuse reflector of `optics.die_reflectance`, the rectangle
/// |x| ≤ w/2, |y| ≤ d/2 at z = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DieModel {
    pub size_mm: [f64; 2],
}

#[derive(Debug, Clone)]
pub struct TraceScene {
    pub optics: OpticalData,
    pub source: SourceModel,
    /// The cap as a closed body, already placed (bottom at z = gap).
    pub cap: Body,
    pub die: Option<DieModel>,
    pub tally_layout: TallyLayout,
    /// Last-resort path limit; paths cut by it land in `truncated`.
    pub max_events: u64,
}

/// What [`crate::transport::Transport`] is built from: a [`TraceScene`] with
/// the cap as a [`CapGeometry`], so validation scenes and benchmarks can use
/// the transport's own exact analytic shapes (an infinite slab, unbounded
/// medium) where a scene file would give a mesh or analytic [`Body`].
#[derive(Debug, Clone)]
pub struct TransportSetup {
    pub optics: OpticalData,
    pub source: SourceModel,
    pub cap: CapGeometry,
    pub die: Option<DieModel>,
    pub tally_layout: TallyLayout,
    /// Last-resort path limit; paths cut by it land in `truncated`.
    pub max_events: u64,
}

impl From<TraceScene> for TransportSetup {
    fn from(s: TraceScene) -> Self {
        Self {
            optics: s.optics,
            source: s.source,
            cap: CapGeometry::from_body(s.cap),
            die: s.die,
            tally_layout: s.tally_layout,
            max_events: s.max_events,
        }
    }
}
