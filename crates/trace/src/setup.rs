//! [`TraceScene`]: everything the transport needs, resolved and validated —
//! built by the CLI from the scene file, the `.spectra` file and the `.ply`
//! file. Owned by the transport work; fields may grow, meanings may not change.

use geometry::{Body, Cup};
use medium::OpticalData;

use crate::cap::CapGeometry;
use crate::tally::TallyLayout;

/// Shape of the emitting area on the die top (z = 0, centred on the axis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SourceShape {
    /// A rectangle |x| ≤ width/2, |y| ≤ depth/2.
    Square {
        /// Full width along x, mm.
        width_mm: f64,
        /// Full depth along y, mm.
        depth_mm: f64,
    },
    /// A disk of radius r about the axis.
    Disk {
        /// Radius, mm.
        radius_mm: f64,
    },
    /// A point at the origin.
    Point,
}

/// Angular distribution of the primary emission (upward hemisphere).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Emission {
    /// Cosine-weighted over the upward hemisphere.
    Lambertian,
    /// All photons along +z.
    Collimated,
}

/// The primary source: where on the die photons start, in which directions, and its power.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceModel {
    /// The emitting area on the die's top face.
    pub shape: SourceShape,
    /// The angular distribution of the top face's emission.
    pub emission: Emission,
    /// Optical power of the source, W (finite, ≥ 0).
    pub power_w: f64,
    /// How the emission is shared between the die's top face and its four
    /// sides (`source.faces`; [`EmissionFaces::TOP`] for the flat die).
    pub faces: EmissionFaces,
}

/// `source.faces`: the share of the photons a box die emits from its top
/// face (with the source's shape and emission) and from its four side
/// faces (uniform over their area, Lambertian about each face's normal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmissionFaces {
    /// Share emitted by the top face, in [0, 1].
    pub top: f64,
    /// Share emitted by the four side faces together, in [0, 1].
    pub sides: f64,
}

impl EmissionFaces {
    /// Everything from the top face (the default; the only choice for a
    /// flat die).
    pub const TOP: EmissionFaces = EmissionFaces {
        top: 1.0,
        sides: 0.0,
    };

    /// How far from 1 the shares may sum (rounding of decimal shares).
    pub const SUM_TOLERANCE: f64 = 1e-9;

    /// Validated shares: each finite and ≥ 0, summing to 1 within
    /// [`EmissionFaces::SUM_TOLERANCE`]. The message names `source.faces`
    /// and the fix.
    pub fn new(top: f64, sides: f64) -> Result<EmissionFaces, String> {
        for (k, v) in [("top", top), ("sides", sides)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!(
                    "source.faces.{k} = {v} must be a share in [0, 1]: give shares that are ≥ 0 and sum to 1"
                ));
            }
        }
        if (top + sides - 1.0).abs() > Self::SUM_TOLERANCE {
            return Err(format!(
                "source.faces = {{ top = {top}, sides = {sides} }} sums to {}: the shares must sum to 1 \
                 (e.g. {{ top = {}, sides = {sides} }})",
                top + sides,
                1.0 - sides
            ));
        }
        Ok(EmissionFaces { top, sides })
    }

    /// Checks the shares against the die: side emission needs a box die
    /// (`die.thickness_mm > 0`).
    pub fn check_die(&self, die: Option<&DieModel>) -> Result<(), String> {
        let is_box = die.is_some_and(|d| d.thickness_mm > 0.0);
        if self.sides > 0.0 && !is_box {
            return Err(format!(
                "source.faces.sides = {} needs a box die: a flat die (die.thickness_mm = 0) emits from \
                 its top only; give [die] thickness_mm > 0 or source.faces = {{ top = 1.0 }}",
                self.sides
            ));
        }
        Ok(())
    }
}

/// The die: a diffuse reflector of `optics.die_reflectance`, the rectangle
/// |x| ≤ w/2, |y| ≤ d/2 at z = 0 (thickness 0), or the opaque box of that
/// footprint 0 ≤ z ≤ thickness (every face that diffuse reflector).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DieModel {
    /// Footprint [w, d] in x and y, mm.
    pub size_mm: [f64; 2],
    /// Height of the box die, mm; 0 = the flat die top.
    pub thickness_mm: f64,
}

impl From<geometry::Die> for DieModel {
    fn from(d: geometry::Die) -> Self {
        DieModel {
            size_mm: d.size_mm,
            thickness_mm: d.thickness_mm,
        }
    }
}

impl DieModel {
    /// The geometry crate's die (its box intersection), validated.
    pub fn die(&self) -> Result<geometry::Die, String> {
        geometry::Die::new(self.size_mm, Some(self.thickness_mm)).map_err(|e| e.to_string())
    }
}

/// How the reflector wall returns light.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WallFinish {
    /// A mirror: reflected about the wall's normal.
    Specular,
    /// Lambertian: a cosine lobe about the wall's inward normal.
    Diffuse,
}

/// A reflector cup around the die: its conical wall (the floor is the die
/// and the substrate at z = 0), the wall's reflectance per grid bin and its
/// finish. The cap stands inside the cup ([`geometry::Cup::check_cap`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ReflectorModel {
    /// The wall.
    pub cup: Cup,
    /// R_wall(k), one value per grid bin, each in [0, 1].
    pub reflectance: Vec<f64>,
    /// Mirror or Lambertian.
    pub finish: WallFinish,
    /// The cup's surface mesh (body 2 of the scene PLY: `reflector_wall`
    /// and `substrate` faces, pointing into the cup) when the wall is
    /// traced from its triangles (`--geometry mesh`); `None`: the exact cone.
    pub wall_mesh: Option<geometry::TaggedMesh>,
}

/// A resolved, validated scene as the CLI builds it; see the module doc.
#[derive(Debug, Clone)]
pub struct TraceScene {
    /// Every spectral quantity on the scene's grid (media, die and substrate, source).
    pub optics: OpticalData,
    /// The primary source.
    pub source: SourceModel,
    /// The cap as a closed body, already placed (bottom at z = gap).
    pub cap: Body,
    /// The die top as a reflector, if the scene has a die.
    pub die: Option<DieModel>,
    /// The reflector cup, if the scene has one.
    pub reflector: Option<ReflectorModel>,
    /// The shape of the tally to record.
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
    /// Every spectral quantity on the scene's grid (media, die and substrate, source).
    pub optics: OpticalData,
    /// The primary source.
    pub source: SourceModel,
    /// The cap as the transport sees it.
    pub cap: CapGeometry,
    /// The die top as a reflector, if the scene has a die.
    pub die: Option<DieModel>,
    /// The reflector cup, if the scene has one.
    pub reflector: Option<ReflectorModel>,
    /// The shape of the tally to record.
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
            reflector: s.reflector,
            tally_layout: s.tally_layout,
            max_events: s.max_events,
        }
    }
}
