//! The common wavelength grid (physics §2.1).

use serde::{Deserialize, Serialize};

use crate::SpectraError;

/// The most bins a grid may have: far more than any spectrum needs (380–780
/// nm at 0.01 nm is 40 001), and checked before anything is allocated, so a
/// typo such as `step_nm = 1e-9` is an error, not petabytes of memory.
pub const MAX_BINS: usize = 100_000;

/// The longest wavelength a grid may reach, nm (100 µm, far infrared): the
/// spectral integrals (colour-matching functions, Planck and daylight
/// references) cost in proportion to the grid's span, so a grid up to
/// 10¹⁵ nm in a scene or a damaged file is refused instead of hanging.
pub const MAX_NM: f64 = 100_000.0;

/// A strictly increasing list of bin centres in nanometres.
///
/// Bin i spans `[edge(i), edge(i+1)]` where the inner edges are midpoints
/// between neighbouring centres and the outer edges are the first and last
/// centre: Δλ_i = (λ_{i+1} − λ_{i−1})/2, half-widths at the ends.
///
/// Invariant: at least two centres, strictly increasing, finite, positive,
/// at most [`MAX_BINS`] of them and none beyond [`MAX_NM`]. The field is
/// private and deserialising goes through [`WavelengthGrid::from_centers`]
/// (`serde(try_from)`), so every grid — built or read from a file — holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "GridCenters", into = "GridCenters")]
pub struct WavelengthGrid {
    centers_nm: Vec<f64>,
}

/// The serialised form of a [`WavelengthGrid`]: its centres, unchecked.
#[derive(Serialize, Deserialize)]
struct GridCenters {
    centers_nm: Vec<f64>,
}

impl TryFrom<GridCenters> for WavelengthGrid {
    type Error = SpectraError;

    fn try_from(g: GridCenters) -> Result<Self, SpectraError> {
        WavelengthGrid::from_centers(g.centers_nm)
    }
}

impl From<WavelengthGrid> for GridCenters {
    fn from(g: WavelengthGrid) -> Self {
        GridCenters {
            centers_nm: g.centers_nm,
        }
    }
}

impl WavelengthGrid {
    /// A uniform grid `min_nm, min_nm + step_nm, …, max_nm`.
    /// `max_nm - min_nm` must be a whole number of steps (to 1e-9 of a step).
    pub fn uniform(min_nm: f64, max_nm: f64, step_nm: f64) -> Result<Self, SpectraError> {
        if !(min_nm.is_finite() && max_nm.is_finite() && step_nm.is_finite()) {
            return Err(SpectraError::InvalidGrid(format!(
                "min_nm, max_nm and step_nm must be finite numbers (got {min_nm}, {max_nm}, {step_nm})"
            )));
        }
        if min_nm >= max_nm {
            return Err(SpectraError::InvalidGrid(format!(
                "min_nm ({min_nm}) must be smaller than max_nm ({max_nm})"
            )));
        }
        if step_nm <= 0.0 {
            return Err(SpectraError::InvalidGrid(format!(
                "step_nm must be positive (got {step_nm})"
            )));
        }
        if min_nm <= 0.0 {
            return Err(SpectraError::InvalidGrid(format!(
                "min_nm must be positive (got {min_nm})"
            )));
        }
        let steps = (max_nm - min_nm) / step_nm;
        if !(steps < MAX_BINS as f64) {
            return Err(SpectraError::InvalidGrid(format!(
                "min_nm = {min_nm}, max_nm = {max_nm}, step_nm = {step_nm} make {steps:.3e} bins, more than {MAX_BINS}; \
                 use a larger step_nm or a narrower range (e.g. 380 to 780 nm in steps of 5)"
            )));
        }
        if max_nm > MAX_NM {
            return Err(SpectraError::InvalidGrid(format!(
                "max_nm = {max_nm} is beyond {MAX_NM} nm (100 µm), the longest wavelength stokes handles; \
                 choose a range such as 380 to 780 nm"
            )));
        }
        let n = steps.round();
        if (steps - n).abs() > 1e-9 * steps.max(1.0) {
            return Err(SpectraError::InvalidGrid(format!(
                "max_nm - min_nm = {} is not a whole number of step_nm = {step_nm}; choose max_nm = {}",
                max_nm - min_nm,
                min_nm + n * step_nm
            )));
        }
        let n = n as usize;
        let centers_nm = (0..=n).map(|i| min_nm + i as f64 * step_nm).collect();
        Ok(Self { centers_nm })
    }

    /// A grid from explicit bin centres (at least two, strictly increasing, positive, finite).
    pub fn from_centers(centers_nm: Vec<f64>) -> Result<Self, SpectraError> {
        if centers_nm.len() > MAX_BINS {
            return Err(SpectraError::InvalidGrid(format!(
                "a grid of {} wavelengths, more than {MAX_BINS}",
                centers_nm.len()
            )));
        }
        if centers_nm.len() < 2 {
            return Err(SpectraError::InvalidGrid(format!(
                "a grid needs at least two wavelengths (got {})",
                centers_nm.len()
            )));
        }
        for (i, w) in centers_nm.windows(2).enumerate() {
            if !(w[0].is_finite() && w[1].is_finite()) || w[0] <= 0.0 {
                return Err(SpectraError::InvalidGrid(format!(
                    "wavelength {} at position {i} is not a finite positive number",
                    w[0]
                )));
            }
            if w[1] <= w[0] {
                return Err(SpectraError::InvalidGrid(format!(
                    "wavelengths must strictly increase: {} at position {} follows {}",
                    w[1],
                    i + 1,
                    w[0]
                )));
            }
        }
        let last = centers_nm[centers_nm.len() - 1];
        if last > MAX_NM {
            return Err(SpectraError::InvalidGrid(format!(
                "wavelength {last} nm is beyond {MAX_NM} nm (100 µm), the longest wavelength stokes handles"
            )));
        }
        Ok(Self { centers_nm })
    }

    /// Number of bins.
    pub fn len(&self) -> usize {
        self.centers_nm.len()
    }

    /// Always false: a grid has at least two bins.
    pub fn is_empty(&self) -> bool {
        self.centers_nm.is_empty()
    }

    /// Bin centres λ_i in nm.
    pub fn centers_nm(&self) -> &[f64] {
        &self.centers_nm
    }

    /// First bin centre λ_0 (nm), also the grid's lower edge.
    pub fn min_nm(&self) -> f64 {
        self.centers_nm[0]
    }

    /// Last bin centre λ_{n−1} (nm), also the grid's upper edge.
    pub fn max_nm(&self) -> f64 {
        *self.centers_nm.last().unwrap()
    }

    /// Bin edges (len + 1 values): λ_0, midpoints, λ_{n−1}.
    pub fn edges_nm(&self) -> Vec<f64> {
        let c = &self.centers_nm;
        let mut e = Vec::with_capacity(c.len() + 1);
        e.push(c[0]);
        for w in c.windows(2) {
            e.push(0.5 * (w[0] + w[1]));
        }
        e.push(c[c.len() - 1]);
        e
    }

    /// Δλ_i = (λ_{i+1} − λ_{i−1})/2 with half-widths at the ends, in nm.
    pub fn bin_widths_nm(&self) -> Vec<f64> {
        let e = self.edges_nm();
        e.windows(2).map(|w| w[1] - w[0]).collect()
    }

    /// Index of the bin containing `lambda_nm`, or None outside [λ_0, λ_{n−1}].
    pub fn bin_of(&self, lambda_nm: f64) -> Option<usize> {
        let e = self.edges_nm();
        if !(lambda_nm >= e[0] && lambda_nm <= e[e.len() - 1]) {
            return None;
        }
        // partition_point: first edge > λ; the bin is one before it.
        let p = e.partition_point(|&x| x <= lambda_nm);
        Some(p.saturating_sub(1).min(self.len() - 1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_grid_has_half_end_bins() {
        let g = WavelengthGrid::uniform(380.0, 780.0, 5.0).unwrap();
        assert_eq!(g.len(), 81);
        let w = g.bin_widths_nm();
        assert_eq!(w[0], 2.5);
        assert_eq!(w[40], 5.0);
        assert_eq!(w[80], 2.5);
        assert!((w.iter().sum::<f64>() - 400.0).abs() < 1e-9);
        assert_eq!(g.bin_of(450.0), Some(14));
        assert_eq!(g.bin_of(452.4), Some(14));
        assert_eq!(g.bin_of(452.6), Some(15));
        assert_eq!(g.bin_of(379.0), None);
    }

    #[test]
    fn bad_grids_are_refused() {
        assert!(WavelengthGrid::uniform(780.0, 380.0, 5.0).is_err());
        assert!(WavelengthGrid::uniform(380.0, 380.0, 5.0).is_err());
        assert!(WavelengthGrid::uniform(380.0, 781.0, 5.0).is_err());
        assert!(WavelengthGrid::uniform(380.0, 780.0, -5.0).is_err());
        assert!(WavelengthGrid::from_centers(vec![400.0, 400.0]).is_err());
    }

    #[test]
    fn deserialising_checks_the_grid_and_keeps_the_layout() {
        let g = WavelengthGrid::uniform(400.0, 700.0, 100.0).unwrap();
        let json = serde_json::to_string(&g).unwrap();
        assert_eq!(json, r#"{"centers_nm":[400.0,500.0,600.0,700.0]}"#);
        assert_eq!(serde_json::from_str::<WavelengthGrid>(&json).unwrap(), g);
        for bad in [
            r#"{"centers_nm":[500.0,400.0]}"#,
            r#"{"centers_nm":[400.0]}"#,
            r#"{"centers_nm":[-1.0,400.0]}"#,
            r#"{"centers_nm":[400.0,1e9]}"#,
        ] {
            let e = serde_json::from_str::<WavelengthGrid>(bad)
                .unwrap_err()
                .to_string();
            assert!(e.contains("invalid wavelength grid"), "{bad}: {e}");
        }
    }

    #[test]
    fn grids_too_large_to_allocate_are_refused_before_allocation() {
        // Both would need ~10^15 bins (8 PB): refused at once, with the limit.
        for (min, max, step) in [(380.0, 1e15, 1.0), (380.0, 780.0, 1e-9)] {
            let e = WavelengthGrid::uniform(min, max, step)
                .unwrap_err()
                .to_string();
            assert!(e.contains(&MAX_BINS.to_string()), "{e}");
        }
        // A grid of few bins over an absurd span is refused too (its
        // spectral integrals would take forever), in both constructors.
        let e = WavelengthGrid::uniform(380.0, 200_380.0, 1000.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("100 µm"), "{e}");
        let e = WavelengthGrid::from_centers(vec![400.0, 1e9])
            .unwrap_err()
            .to_string();
        assert!(e.contains("100 µm"), "{e}");
        // The largest allowed grid still builds.
        let g = WavelengthGrid::uniform(1.0, MAX_BINS as f64, 1.0).unwrap();
        assert_eq!(g.len(), MAX_BINS);
    }
}
