//! Fluorescence: what a component re-emits of the photons it absorbs
//! (physics §2.5), resolved onto the grid as [`Fluorescence`] — a quantum yield
//! QY(k) per excitation bin and an emission distribution E(m|k) with
//! Σ_m E(m|k) = 1.
//!
//! Two sources:
//! - **Kasha's rule** ([`kasha`]): one emission spectrum for every
//!   excitation; QY may depend on the excitation wavelength.
//! - **Excitation–emission matrix** ([`Eem`]): a CSV table, value = photons
//!   emitted per nm of emission wavelength per photon absorbed at the
//!   excitation wavelength; the photon yield of a row is its integral over
//!   emission wavelength (trapezoid = exact integral of the piecewise-linear
//!   interpolant).
//!
//! Resampling (physics §2.1): emission by **bin integration** of the
//! piecewise-linear interpolant in emission wavelength (zero outside the
//! sampled range), excitation by **bin averaging** of the rows, linearly
//! interpolated in excitation wavelength, over the part of each grid bin the
//! table covers.
//!
//! Stokes rule: unless `anti_stokes`, emission below the excitation
//! wavelength is refused in the data (an EEM value > 0 at λ_em < λ_exc).
//! On the grid, the bins below the excitation bin (λ_m < λ_k) are set to
//! zero and the row renormalised: this removes the sliver that linear
//! interpolation puts between the last zero sample and the excitation
//! wavelength, and, for Kasha, the part of the one emission spectrum that
//! lies below the excitation (photons keep their number, not that part of
//! the spectrum: "truncated below λ_exc and renormalised", as the reference
//! EEM of physics §3 is defined).
//!
//! Excitation bins the EEM does not cover get QY = 0 (absorption there is
//! heat); that is refused when those bins hold more than
//! [`MAX_UNCOVERED_ABSORPTION`] of the component's absorption (summed over bins).

use spectra::WavelengthGrid;

use crate::optics::Fluorescence;
use crate::MediumError;

/// Tolerance on a photon yield above 1 (rounding in a data file).
pub const YIELD_TOLERANCE: f64 = 1e-3;
/// Largest share of the absorption (Σ over bins) allowed in bins the EEM misses.
pub const MAX_UNCOVERED_ABSORPTION: f64 = 1e-3;

/// An excitation–emission matrix as read from its CSV.
#[derive(Debug, Clone, PartialEq)]
pub struct Eem {
    /// File name for messages.
    pub file: String,
    /// Emission wavelengths of the columns, nm, strictly increasing.
    pub emission_nm: Vec<f64>,
    /// Excitation wavelength of each row, nm, strictly increasing.
    pub excitation_nm: Vec<f64>,
    /// `rows[j][c]`: photons per nm at `emission_nm[c]` per photon absorbed at `excitation_nm[j]`.
    pub rows: Vec<Vec<f64>>,
    /// 1-based line of each row in the file.
    pub lines: Vec<usize>,
    /// 1-based line of the header row in the file.
    pub header_line: usize,
}

/// Integral of the piecewise-linear interpolant of (xs, ys) from xs[0] to t
/// (zero outside [xs[0], xs[n−1]]).
fn pl_cumulative(xs: &[f64], ys: &[f64], t: f64) -> f64 {
    let n = xs.len();
    if n < 2 || t <= xs[0] {
        return 0.0;
    }
    let mut s = 0.0;
    for i in 0..n - 1 {
        let (x0, x1) = (xs[i], xs[i + 1]);
        if t >= x1 {
            s += 0.5 * (x1 - x0) * (ys[i] + ys[i + 1]);
        } else {
            let tt = (t - x0) / (x1 - x0);
            let yt = ys[i] + tt * (ys[i + 1] - ys[i]);
            s += 0.5 * (t - x0) * (ys[i] + yt);
            return s;
        }
    }
    s
}

impl Eem {
    /// Parses and checks an EEM CSV.
    ///
    /// # Format
    /// Text, comma-separated. The first line that is not blank or a `#`
    /// comment is the header `excitation_nm,<λ1>,<λ2>,…` (emission
    /// wavelengths in nm, strictly increasing); then one row per excitation
    /// wavelength, `λx,v1,v2,…` (λx strictly increasing down the file;
    /// v = photons emitted per nm per photon absorbed, finite, ≥ 0). A row's
    /// photon yield ∫ v dλ (trapezoid) must not exceed 1 (+[`YIELD_TOLERANCE`]);
    /// v > 0 at λ < λx is refused unless `anti_stokes`.
    pub fn parse_csv(text: &str, file: &str, anti_stokes: bool) -> Result<Self, MediumError> {
        let err = |line: usize, m: String| MediumError::Data {
            file: file.to_string(),
            line,
            message: m,
        };
        let mut it = text.lines().enumerate().filter(|(_, l)| {
            let t = l.trim();
            !t.is_empty() && !t.starts_with('#')
        });
        let Some((hi, header)) = it.next() else {
            return Err(err(
                1,
                "empty file; expected a header `excitation_nm,<λ1>,<λ2>,…`".into(),
            ));
        };
        let header_line = hi + 1;
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        if cols.first() != Some(&"excitation_nm") || cols.len() < 3 {
            return Err(err(
                header_line,
                format!(
                    "header must be `excitation_nm,<λ1>,<λ2>,…` with at least two emission wavelengths (got `{}`)",
                    spectra::io::excerpt(header.trim())
                ),
            ));
        }
        let mut emission_nm = Vec::with_capacity(cols.len() - 1);
        for c in &cols[1..] {
            let v: f64 = c.parse().map_err(|_| {
                err(
                    header_line,
                    format!(
                        "emission wavelength `{}` in the header is not a number",
                        spectra::io::excerpt(c)
                    ),
                )
            })?;
            if !(v.is_finite() && v > 0.0) {
                return Err(err(
                    header_line,
                    format!("emission wavelength {v} must be a positive number of nm"),
                ));
            }
            if let Some(&last) = emission_nm.last() {
                if v <= last {
                    return Err(err(
                        header_line,
                        format!("emission wavelengths must strictly increase: {v} follows {last}"),
                    ));
                }
            }
            emission_nm.push(v);
        }
        let (mut excitation_nm, mut rows, mut lines) = (Vec::new(), Vec::new(), Vec::new());
        for (li, line) in it {
            let ln = li + 1;
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            if f.len() != cols.len() {
                return Err(err(
                    ln,
                    format!(
                        "expected {} values (as in the header), got {}",
                        cols.len(),
                        f.len()
                    ),
                ));
            }
            let lx: f64 = f[0].parse().map_err(|_| {
                err(
                    ln,
                    format!(
                        "excitation wavelength `{}` is not a number",
                        spectra::io::excerpt(f[0])
                    ),
                )
            })?;
            if !(lx.is_finite() && lx > 0.0) {
                return Err(err(
                    ln,
                    format!("excitation wavelength {lx} must be a positive number of nm"),
                ));
            }
            if let Some(&last) = excitation_nm.last() {
                if lx <= last {
                    return Err(err(
                        ln,
                        format!(
                            "excitation wavelengths must strictly increase: {lx} follows {last}"
                        ),
                    ));
                }
            }
            let mut row = Vec::with_capacity(emission_nm.len());
            for (c, s) in f[1..].iter().enumerate() {
                let v: f64 = s.parse().map_err(|_| {
                    err(
                        ln,
                        format!(
                            "value `{}` at emission {} nm is not a number",
                            spectra::io::excerpt(s),
                            emission_nm[c]
                        ),
                    )
                })?;
                if !v.is_finite() {
                    return Err(err(
                        ln,
                        format!("value {v} at emission {} nm is not finite", emission_nm[c]),
                    ));
                }
                if v < 0.0 {
                    return Err(err(
                        ln,
                        format!("negative value {v} at emission {} nm (excitation {lx} nm): photon yields are ≥ 0", emission_nm[c]),
                    ));
                }
                if v > 0.0 && emission_nm[c] < lx && !anti_stokes {
                    return Err(err(
                        ln,
                        format!(
                            "emission at {} nm below the excitation wavelength {lx} nm (value {v}): anti-Stokes \
                             emission is refused; set the value to 0, or set `anti_stokes = true` in the scene's \
                             fluorescence table if it is real",
                            emission_nm[c]
                        ),
                    ));
                }
                row.push(v);
            }
            let y = pl_cumulative(&emission_nm, &row, f64::INFINITY);
            if y > 1.0 + YIELD_TOLERANCE {
                return Err(err(
                    ln,
                    format!(
                        "photon yield of excitation {lx} nm is {y:.6} > 1 (the integral of the row over emission \
                         wavelength must not exceed 1 photon per absorbed photon); values must be photons per nm \
                         per absorbed photon"
                    ),
                ));
            }
            excitation_nm.push(lx);
            rows.push(row);
            lines.push(ln);
        }
        if rows.is_empty() {
            return Err(err(
                header_line,
                "the table has a header but no excitation rows".into(),
            ));
        }
        Ok(Self {
            file: file.to_string(),
            emission_nm,
            excitation_nm,
            rows,
            lines,
            header_line,
        })
    }

    /// Photon yield of row j (∫ over emission wavelength).
    pub fn row_yield(&self, j: usize) -> f64 {
        pl_cumulative(&self.emission_nm, &self.rows[j], f64::INFINITY)
    }

    /// Resamples onto `grid` (see the module doc). `absorption[k]` is the
    /// component's absorption per bin (any unit: σ_abs or μ_a), used to
    /// refuse an excitation range that misses where it absorbs. Returns the
    /// fluorescence and a note for the user when some weakly absorbing bins
    /// were not covered.
    pub fn to_fluorescence(
        &self,
        grid: &WavelengthGrid,
        absorption: &[f64],
        anti_stokes: bool,
        key: &str,
    ) -> Result<(Fluorescence, Option<String>), MediumError> {
        let n = grid.len();
        let edges = grid.edges_nm();
        let centers = grid.centers_nm();
        // Emission of each row integrated over each grid bin.
        let em_rows: Vec<Vec<f64>> = self
            .rows
            .iter()
            .map(|r| {
                (0..n)
                    .map(|m| {
                        pl_cumulative(&self.emission_nm, r, edges[m + 1])
                            - pl_cumulative(&self.emission_nm, r, edges[m])
                    })
                    .collect()
            })
            .collect();
        for (j, r) in em_rows.iter().enumerate() {
            let on_grid: f64 = r.iter().sum();
            let y = self.row_yield(j);
            if y > 0.0 && on_grid < y * (1.0 - 1e-3) {
                return Err(MediumError::Data {
                    file: self.file.clone(),
                    line: self.lines[j],
                    message: format!(
                        "{:.2} % of the emission of excitation {} nm lies outside the grid {}–{} nm; extend [grid] to \
                         cover the emission ({}–{} nm)",
                        100.0 * (1.0 - on_grid / y),
                        self.excitation_nm[j],
                        grid.min_nm(),
                        grid.max_nm(),
                        self.emission_nm[0],
                        self.emission_nm[self.emission_nm.len() - 1]
                    ),
                });
            }
        }
        let (x_lo, x_hi) = (
            self.excitation_nm[0],
            self.excitation_nm[self.excitation_nm.len() - 1],
        );
        let mut qy = vec![0.0; n];
        let mut pdf = vec![0.0; n * n];
        let total_abs: f64 = absorption.iter().map(|a| a.max(0.0)).sum();
        let mut missed_abs = 0.0;
        let mut missed_bins = Vec::new();
        for k in 0..n {
            let (lo, hi) = (edges[k].max(x_lo), edges[k + 1].min(x_hi));
            let mut avg = vec![0.0; n];
            let single = self.excitation_nm.len() == 1;
            let covered = if single {
                x_lo >= edges[k] && x_lo <= edges[k + 1]
            } else {
                hi > lo
            };
            if !covered {
                if absorption[k] > 0.0 {
                    missed_abs += absorption[k];
                    missed_bins.push(centers[k]);
                }
                continue;
            }
            if single {
                avg.copy_from_slice(&em_rows[0]);
            } else {
                // ∫_lo^hi of the rows, linear between neighbouring excitation rows.
                let xs = &self.excitation_nm;
                for j in 0..xs.len() - 1 {
                    let (s, t) = (lo.max(xs[j]), hi.min(xs[j + 1]));
                    if t <= s {
                        continue;
                    }
                    let tau = (0.5 * (s + t) - xs[j]) / (xs[j + 1] - xs[j]);
                    let w = (t - s) / (hi - lo);
                    for m in 0..n {
                        avg[m] += w * ((1.0 - tau) * em_rows[j][m] + tau * em_rows[j + 1][m]);
                    }
                }
            }
            let y: f64 = avg.iter().sum();
            if !anti_stokes {
                for v in avg.iter_mut().take(k) {
                    *v = 0.0;
                }
            }
            let kept: f64 = avg.iter().sum();
            if kept > 0.0 {
                // Rows were checked against 1 + YIELD_TOLERANCE when parsed; what is
                // left above 1 here is rounding of the resampling: clamp it so the
                // transport never sees a photon yield above 1.
                qy[k] = y.min(1.0);
                for m in 0..n {
                    pdf[k * n + m] = avg[m] / kept;
                }
            }
        }
        let mut note = None;
        // Shares below 1e-9 are the rounding of σ_abs = σ_ext − σ_sca where k = 0: no note.
        let share = missed_abs / total_abs.max(1e-300);
        if missed_abs > 0.0 && share > 1e-9 {
            let (a, b) = (missed_bins[0], missed_bins[missed_bins.len() - 1]);
            if share > MAX_UNCOVERED_ABSORPTION {
                return Err(MediumError::Data {
                    file: self.file.clone(),
                    line: self.lines[0],
                    message: format!(
                        "the excitation rows (lines {}–{}) cover {x_lo}–{x_hi} nm, but {key} absorbs in grid bins \
                         {a}–{b} nm outside that range ({:.3} % of its absorption); add excitation rows for those \
                         wavelengths",
                        self.lines[0],
                        self.lines[self.lines.len() - 1],
                        100.0 * share
                    ),
                });
            }
            note = Some(format!(
                "{}: {key} absorbs weakly in grid bins {a}–{b} nm that the EEM ({x_lo}–{x_hi} nm) does not cover \
                 ({:.4} % of its absorption): that light becomes heat (QY = 0 there)",
                self.file,
                100.0 * share
            ));
        }
        Ok((
            Fluorescence {
                quantum_yield: qy,
                emission_pdf: pdf,
            },
            note,
        ))
    }
}

/// Kasha's rule: one emission spectrum (bin averages of a density, any
/// scale) for every excitation bin, with quantum yield QY(k) per bin.
/// `absorption[k]` as for [`Eem::to_fluorescence`]; `key` names the scene
/// key of the fluorescence table in messages.
pub fn kasha(
    grid: &WavelengthGrid,
    emission_density: &[f64],
    quantum_yield: &[f64],
    absorption: &[f64],
    anti_stokes: bool,
    key: &str,
) -> Result<Fluorescence, MediumError> {
    let n = grid.len();
    let bad = |m: String| {
        Err(MediumError::Key {
            key: key.to_string(),
            message: m,
        })
    };
    for (k, q) in quantum_yield.iter().enumerate() {
        if !(q.is_finite() && *q >= 0.0) {
            return bad(format!(
                "quantum_yield {q} at {} nm must be a finite number ≥ 0",
                grid.centers_nm()[k]
            ));
        }
        if *q > 1.0 + 1e-9 {
            return bad(format!(
                "quantum_yield {q} at {} nm exceeds 1 (a photon quantum yield is at most 1)",
                grid.centers_nm()[k]
            ));
        }
    }
    let counts: Vec<f64> = emission_density
        .iter()
        .zip(grid.bin_widths_nm())
        .map(|(d, w)| d * w)
        .collect();
    if counts.iter().any(|c| !(c.is_finite() && *c >= 0.0)) {
        return bad("the emission spectrum must be finite and ≥ 0".into());
    }
    if counts.iter().sum::<f64>() <= 0.0 {
        return bad("the emission spectrum is zero over the whole grid".into());
    }
    let total_abs: f64 = absorption.iter().map(|a| a.max(0.0)).sum();
    let mut qy = quantum_yield.to_vec();
    let mut pdf = vec![0.0; n * n];
    let mut lost = 0.0;
    for k in 0..n {
        let start = if anti_stokes { 0 } else { k };
        let kept: f64 = counts[start..].iter().sum();
        if kept > 0.0 {
            for m in start..n {
                pdf[k * n + m] = counts[m] / kept;
            }
        } else {
            if qy[k] > 0.0 {
                lost += absorption[k].max(0.0);
            }
            qy[k] = 0.0;
        }
    }
    if lost > MAX_UNCOVERED_ABSORPTION * total_abs && lost > 0.0 {
        return bad(
            "the component absorbs at wavelengths above its whole emission spectrum, where it could only re-emit \
             anti-Stokes light; set `anti_stokes = true` or give an emission spectrum that reaches longer wavelengths"
                .into(),
        );
    }
    Ok(Fluorescence {
        quantum_yield: qy,
        emission_pdf: pdf,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> WavelengthGrid {
        WavelengthGrid::uniform(400.0, 500.0, 10.0).unwrap()
    }

    #[test]
    fn eem_rows_sum_to_one_and_keep_the_yield() {
        let csv = "excitation_nm,400,420,440,460,480,500\n400,0.0,0.01,0.02,0.01,0,0\n420,0,0.01,0.01,0.01,0.005,0\n";
        let e = Eem::parse_csv(csv, "t.csv", false).unwrap();
        assert!((e.row_yield(0) - 0.8).abs() < 1e-12);
        let abs = vec![1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let (f, note) = e.to_fluorescence(&grid(), &abs, false, "k").unwrap();
        assert!(note.is_none());
        // Bin 400 nm spans [400, 405]: rows 400 and 420 weighted at its middle, 402.5 nm.
        let y400 = 0.875 * 0.8 + 0.125 * e.row_yield(1);
        assert!(
            (f.quantum_yield[0] - y400).abs() < 1e-12,
            "{}",
            f.quantum_yield[0]
        );
        let n = 11;
        for k in 0..3 {
            let s: f64 = f.emission_pdf[k * n..(k + 1) * n].iter().sum();
            assert!((s - 1.0).abs() < 1e-12);
            assert!(f.emission_pdf[k * n..k * n + k].iter().all(|v| *v == 0.0));
        }
        // Bin 410 nm [405, 415] averages rows 400 and 420 halfway.
        let y410 = 0.5 * (0.8 + e.row_yield(1));
        assert!((f.quantum_yield[1] - y410).abs() < 1e-12);
    }

    #[test]
    fn bad_eems_name_file_and_line() {
        let e =
            Eem::parse_csv("excitation_nm,400,500\n400,0.02,0.02\n", "y.csv", false).unwrap_err();
        assert!(
            e.to_string().starts_with("y.csv:2:") && e.to_string().contains("yield"),
            "{e}"
        );
        let e =
            Eem::parse_csv("excitation_nm,400,500\n450,0.001,0.001\n", "s.csv", false).unwrap_err();
        assert!(
            e.to_string().starts_with("s.csv:2:") && e.to_string().contains("anti_stokes"),
            "{e}"
        );
        assert!(Eem::parse_csv("excitation_nm,400,500\n450,0.001,0.001\n", "s.csv", true).is_ok());
        let e = Eem::parse_csv(
            "# c\nexcitation_nm,400,500\n400,0,0\n410,-1,0\n",
            "n.csv",
            false,
        )
        .unwrap_err();
        assert!(
            e.to_string().starts_with("n.csv:4:") && e.to_string().contains("negative"),
            "{e}"
        );
        let e = Eem::parse_csv("excitation_nm,500,400\n", "d.csv", false).unwrap_err();
        assert!(e.to_string().starts_with("d.csv:1:"), "{e}");
        let e = Eem::parse_csv("excitation_nm,400,500\n420,0,0\n410,0,0\n", "d.csv", false)
            .unwrap_err();
        assert!(e.to_string().starts_with("d.csv:3:"), "{e}");
    }

    #[test]
    fn eem_missing_the_absorption_band_is_refused() {
        let e = Eem::parse_csv(
            "excitation_nm,400,500\n400,0,0.001\n410,0,0.001\n",
            "m.csv",
            false,
        )
        .unwrap();
        let mut abs = vec![0.0; 11];
        abs[5] = 1.0; // absorbs at 450 nm only
        let err = e
            .to_fluorescence(&grid(), &abs, false, "cap.components[0]")
            .unwrap_err();
        assert!(
            err.to_string().contains("m.csv:2:") && err.to_string().contains("450"),
            "{err}"
        );
    }

    #[test]
    fn kasha_truncates_below_excitation() {
        let g = grid();
        let em = vec![1.0; 11];
        let f = kasha(&g, &em, &[0.9; 11], &[1.0; 11], false, "k").unwrap();
        let n = 11;
        assert_eq!(f.emission_pdf[5 * n + 4], 0.0);
        let s: f64 = f.emission_pdf[5 * n..6 * n].iter().sum();
        assert!((s - 1.0).abs() < 1e-12);
        assert!(kasha(&g, &em, &[1.2; 11], &[1.0; 11], false, "k").is_err());
    }
}
