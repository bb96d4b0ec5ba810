//! The scene-file form of a spectrum (docs/reference.md): a number (constant), a CSV
//! path (relative to the scene file), or an inline table
//! `{ gaussian = { peak_nm, fwhm_nm, peak } }` / `{ blackbody_k = T }` /
//! `{ csv = PATH, scale = { at_nm, value } }` (a measured, possibly relative
//! shape fixed to one value at one wavelength) — and its resolution onto a
//! grid ([`SpectrumSpec::resolve`]).
//!
//! A CSV whose value column is named `relative` ([`crate::io::RELATIVE_COLUMN`])
//! holds a shape of any scale: it is accepted as it stands only where the
//! quantity's scale does not matter ([`ValueRules::relative_ok`]: emission and
//! source spectra, excitation spectra); elsewhere (k, μ_a, n, a reflectance)
//! it needs a `scale`.
//!
//! Resolution returns **bin averages** (physics §2.1): for a density-like
//! quantity (a source spectrum in W/nm, an emission spectrum per nm) that is
//! the mean density over each bin, so `value_i · Δλ_i` is the bin's share
//! (see [`crate::density_to_per_bin`]); for a coefficient (μ_a, k, n) it is
//! the coefficient's mean over the bin.

use std::fmt;
use std::path::Path;

use serde::de::{self, MapAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};

use crate::analytic::{Blackbody, Gaussian};
use crate::io::{read_spectrum_csv_labelled, RELATIVE_COLUMN};
use crate::{SpectraError, WavelengthGrid};

/// A spectrum as written in a scene file. Deserialises from a number, a
/// string (CSV path) or one of the inline tables; anything else is refused
/// with a message listing the accepted forms.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum SpectrumSpec {
    /// A value that is the same at every wavelength.
    Constant(f64),
    /// A spectrum CSV, its path relative to the scene file.
    File(String),
    /// An inline Gaussian line, `{ gaussian = { … } }`.
    Gaussian(GaussianWrapper),
    /// An inline blackbody, `{ blackbody_k = T }`.
    Blackbody(BlackbodyWrapper),
    /// A CSV with an optional `scale`, `{ csv = PATH, scale = { … } }`.
    Csv(CsvSpec),
}

/// `{ csv = "shape.csv", scale = { at_nm = 455, value = 1.8e-3 } }`: the
/// file's linear interpolant multiplied so that it equals `value` at `at_nm`
/// (f(λ) = value · g(λ) / g(at_nm)); without `scale`, the file as it stands.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CsvSpec {
    /// Path of the spectrum CSV, relative to the scene file.
    pub csv: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    /// The point the file's shape is fixed to; `None` uses the file's values as they stand.
    pub scale: Option<ScaleSpec>,
}

/// `scale = { at_nm = 455, value = 1.8e-3 }` (`k = …` is accepted for
/// `value`, as the imaginary index is written in docs/reference.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScaleSpec {
    /// Wavelength (nm) at which the scaled spectrum equals `value`; must lie
    /// inside the file's data.
    pub at_nm: f64,
    #[serde(alias = "k")]
    /// The spectrum's value at `at_nm`, in the quantity's own unit; checked by
    /// the quantity's rules, and the file must be non-zero at `at_nm`.
    pub value: f64,
}

/// The table `{ gaussian = { … } }` around a [`GaussianSpec`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaussianWrapper {
    /// The line's parameters.
    pub gaussian: GaussianSpec,
}

/// `{ gaussian = { peak_nm = 450, fwhm_nm = 20, peak = 1 } }`:
/// f(λ) = peak · exp(−(λ − peak_nm)² / (2σ²)), σ = fwhm_nm / (2√(2 ln 2)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaussianSpec {
    /// Centre wavelength λ₀ (nm).
    pub peak_nm: f64,
    /// Full width at half maximum (nm); must be > 0.
    pub fwhm_nm: f64,
    /// Peak value; absent = 1.
    #[serde(default)]
    pub peak: Option<f64>,
    /// Optional support: the Gaussian is zero below `min_nm` …
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_nm: Option<f64>,
    /// … and above `max_nm` (e.g. an absorption band that ends at 540 nm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_nm: Option<f64>,
}

/// `{ blackbody_k = 2856 }`: Planck's law at T, normalised to 1 at 560 nm
/// (see [`crate::analytic::Blackbody`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlackbodyWrapper {
    /// Temperature T (K); must be > 0.
    pub blackbody_k: f64,
}

const FORMS: &str = "a number (constant), a CSV path string, { gaussian = { peak_nm = …, fwhm_nm = …, peak = …, min_nm = …, max_nm = … } }, \
                     { blackbody_k = … } or { csv = \"shape.csv\", scale = { at_nm = …, value = … } }";

struct SpecVisitor;

impl<'de> Visitor<'de> for SpecVisitor {
    type Value = SpectrumSpec;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a spectrum: {FORMS}")
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<SpectrumSpec, E> {
        Ok(SpectrumSpec::Constant(v))
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<SpectrumSpec, E> {
        Ok(SpectrumSpec::Constant(v as f64))
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<SpectrumSpec, E> {
        Ok(SpectrumSpec::Constant(v as f64))
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<SpectrumSpec, E> {
        if v.trim().is_empty() {
            return Err(E::custom(format!(
                "an empty string is not a spectrum; expected {FORMS}"
            )));
        }
        Ok(SpectrumSpec::File(v.to_string()))
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<SpectrumSpec, A::Error> {
        let Some(key) = map.next_key::<String>()? else {
            return Err(de::Error::custom(format!(
                "an empty table is not a spectrum; expected {FORMS}"
            )));
        };
        if key == "csv" || key == "scale" {
            let (mut csv, mut scale) = (None, None);
            let mut next = Some(key);
            while let Some(k) = next {
                match k.as_str() {
                    "csv" if csv.is_none() => csv = Some(map.next_value::<String>()?),
                    "scale" if scale.is_none() => scale = Some(map.next_value::<ScaleSpec>()?),
                    "csv" | "scale" => {
                        return Err(de::Error::custom(format!("`{k}` is given twice")))
                    }
                    other => {
                        return Err(de::Error::custom(format!(
                            "unexpected key `{other}` in a csv spectrum: write {{ csv = \"shape.csv\", scale = {{ at_nm = 455, value = 1.8e-3 }} }}"
                        )))
                    }
                }
                next = map.next_key::<String>()?;
            }
            let Some(csv) = csv else {
                return Err(de::Error::custom(
                    "`scale` needs the file it scales: write { csv = \"shape.csv\", scale = { at_nm = 455, value = 1.8e-3 } }",
                ));
            };
            if csv.trim().is_empty() {
                return Err(de::Error::custom(
                    "csv = \"\" is not a file; give the CSV path",
                ));
            }
            return Ok(SpectrumSpec::Csv(CsvSpec { csv, scale }));
        }
        let spec = match key.as_str() {
            "gaussian" => SpectrumSpec::Gaussian(GaussianWrapper {
                gaussian: map.next_value::<GaussianSpec>()?,
            }),
            "blackbody_k" => SpectrumSpec::Blackbody(BlackbodyWrapper {
                blackbody_k: map.next_value::<f64>()?,
            }),
            other => {
                return Err(de::Error::custom(format!(
                    "unknown spectrum form `{other}`; expected {FORMS}"
                )));
            }
        };
        if let Some(extra) = map.next_key::<String>()? {
            return Err(de::Error::custom(format!(
                "unexpected key `{extra}` beside `{key}`: a spectrum table has exactly one key; expected {FORMS}"
            )));
        }
        Ok(spec)
    }
}

impl<'de> Deserialize<'de> for SpectrumSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(SpecVisitor)
    }
}

/// What to do where a tabulated spectrum does not reach the grid's ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coverage {
    /// Refuse, naming the file, the missing range and the fix (default: for
    /// indices, reflectances, source spectra).
    Require,
    /// Take the spectrum as zero outside its samples (emission/absorption-like
    /// quantities that genuinely vanish there); the [`Resolved::note`] says so.
    ZeroExtend,
}

/// The rules a resolved spectrum must obey (checked on every CSV line and on
/// every resolved bin).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ValueRules {
    /// Values must be ≥ 0 (coefficients, spectra, reflectances).
    pub non_negative: bool,
    /// Values must be > 0 (refractive indices).
    pub positive: bool,
    /// Values must be ≤ 1 (diffuse reflectances, quantum yields).
    pub at_most_one: bool,
    /// What to do where a CSV does not cover the grid.
    pub coverage: Coverage,
    /// Only the shape matters (emission, source and excitation spectra): a
    /// relative CSV (value column `relative`) is accepted without a `scale`.
    pub relative_ok: bool,
}

impl ValueRules {
    /// Any finite value; the data must cover the grid.
    pub const fn any() -> Self {
        Self {
            non_negative: false,
            positive: false,
            at_most_one: false,
            coverage: Coverage::Require,
            relative_ok: false,
        }
    }
    /// Finite and ≥ 0; the data must cover the grid.
    pub const fn non_negative() -> Self {
        Self {
            non_negative: true,
            positive: false,
            at_most_one: false,
            coverage: Coverage::Require,
            relative_ok: false,
        }
    }
    /// Finite and > 0 (refractive index); the data must cover the grid.
    pub const fn positive() -> Self {
        Self {
            non_negative: true,
            positive: true,
            at_most_one: false,
            coverage: Coverage::Require,
            relative_ok: false,
        }
    }
    /// Non-negative, zero outside the data, any scale (emission and source
    /// spectra, excitation spectra: only their shape matters).
    pub const fn emission() -> Self {
        Self {
            non_negative: true,
            positive: false,
            at_most_one: false,
            coverage: Coverage::ZeroExtend,
            relative_ok: true,
        }
    }
    /// In [0, 1], zero outside the data, absolute (a photon quantum yield).
    pub const fn quantum_yield() -> Self {
        Self {
            non_negative: true,
            positive: false,
            at_most_one: true,
            coverage: Coverage::ZeroExtend,
            relative_ok: false,
        }
    }
    /// In [0, 1] (a diffuse reflectance); the data must cover the grid.
    pub const fn reflectance() -> Self {
        Self {
            non_negative: true,
            positive: false,
            at_most_one: true,
            coverage: Coverage::Require,
            relative_ok: false,
        }
    }
    /// The same rules with zero-extension allowed. (Zero-extension is
    /// refused for `positive` quantities at resolve time.)
    pub const fn zero_extend(self) -> Self {
        Self {
            coverage: Coverage::ZeroExtend,
            ..self
        }
    }

    /// None if `v` obeys the rules, else what is wrong.
    pub fn check_value(&self, v: f64) -> Option<String> {
        if !v.is_finite() {
            Some("is not a finite number; give a finite value".to_string())
        } else if self.positive && v <= 0.0 {
            Some("must be positive (> 0)".to_string())
        } else if self.non_negative && v < 0.0 {
            Some("is negative; this quantity must be ≥ 0".to_string())
        } else if self.at_most_one && v > 1.0 + REFLECTANCE_ROUNDING {
            Some("exceeds 1; give a value in [0, 1]".to_string())
        } else {
            None
        }
    }
}

/// How far above 1 a value under [`ValueRules::at_most_one`] may be (bin
/// averages of a CSV at 1 can round above it).
const REFLECTANCE_ROUNDING: f64 = 1e-12;

/// A resolved spectrum: bin averages on the grid, plus a note for the user
/// when something was done to the data (zero-extension).
#[derive(Debug, Clone, PartialEq)]
pub struct Resolved {
    /// One bin average per grid bin.
    pub values: Vec<f64>,
    /// What was done to the data (zero-extension), for the user; `None` if nothing.
    pub note: Option<String>,
}

fn fmt_ranges(ranges: &[(f64, f64)]) -> String {
    ranges
        .iter()
        .map(|(a, b)| format!("{a}–{b} nm"))
        .collect::<Vec<_>>()
        .join(" and ")
}

/// The factor that makes `tab` equal `scale.value` at `scale.at_nm`.
fn scale_factor(
    tab: &crate::Tabulated,
    scale: &ScaleSpec,
    path: &Path,
    rules: &ValueRules,
) -> Result<f64, SpectraError> {
    let bad = |m: String| Err(SpectraError::InvalidSpectrum(m));
    let ScaleSpec { at_nm, value } = *scale;
    if !(at_nm.is_finite() && at_nm >= tab.min_nm() && at_nm <= tab.max_nm()) {
        return bad(format!(
            "scale.at_nm = {at_nm} is outside the data of {} ({}–{} nm); give a wavelength inside it",
            path.display(),
            tab.min_nm(),
            tab.max_nm()
        ));
    }
    if let Some(m) = rules.check_value(value) {
        return bad(format!("scale.value = {value} {m}"));
    }
    let at = tab.value_at(at_nm);
    if !(at.abs() > 0.0) {
        return bad(format!(
            "{} is zero at scale.at_nm = {at_nm}: no factor makes it {value} there; scale it at a wavelength where it is not zero (e.g. its peak)",
            path.display()
        ));
    }
    Ok(value / at)
}

impl SpectrumSpec {
    /// Bin averages of this spectrum on `grid` (see the module doc). `base_dir`
    /// is the scene file's directory (CSV paths are relative to it); `key` is
    /// the scene key (e.g. `cap.components[0].k`), named in every error.
    pub fn resolve(
        &self,
        base_dir: &Path,
        grid: &WavelengthGrid,
        key: &str,
        rules: ValueRules,
    ) -> Result<Vec<f64>, SpectraError> {
        self.resolve_detailed(base_dir, grid, key, rules)
            .map(|r| r.values)
    }

    /// As [`resolve`](Self::resolve), also returning the note on what was done
    /// (e.g. "zero-extended over 380–400 nm") for the stage to print.
    pub fn resolve_detailed(
        &self,
        base_dir: &Path,
        grid: &WavelengthGrid,
        key: &str,
        rules: ValueRules,
    ) -> Result<Resolved, SpectraError> {
        self.resolve_inner(base_dir, grid, key, rules)
            .map_err(|e| e.with_key(key))
    }

    fn resolve_inner(
        &self,
        base_dir: &Path,
        grid: &WavelengthGrid,
        key: &str,
        rules: ValueRules,
    ) -> Result<Resolved, SpectraError> {
        let bad = |m: String| Err(SpectraError::InvalidSpectrum(m));
        let mut note = None;
        let values = match self {
            SpectrumSpec::Constant(v) => {
                if let Some(m) = rules.check_value(*v) {
                    return bad(format!("the constant {v} {m}"));
                }
                vec![*v; grid.len()]
            }
            SpectrumSpec::Gaussian(GaussianWrapper { gaussian: g }) => {
                let peak = g.peak.unwrap_or(1.0);
                if !(g.peak_nm.is_finite() && g.peak_nm > 0.0) {
                    return bad(format!(
                        "gaussian.peak_nm = {} must be a positive wavelength in nm",
                        g.peak_nm
                    ));
                }
                if !(g.fwhm_nm.is_finite() && g.fwhm_nm > 0.0) {
                    return bad(format!(
                        "gaussian.fwhm_nm = {} must be a positive width in nm",
                        g.fwhm_nm
                    ));
                }
                if let Some(m) = rules.check_value(peak) {
                    return bad(format!("gaussian.peak = {peak} {m}"));
                }
                if rules.positive {
                    return bad("a Gaussian falls to zero away from its peak, but this quantity must be positive \
                                everywhere; give a constant or a CSV file"
                        .into());
                }
                let lo = g.min_nm.unwrap_or(f64::NEG_INFINITY);
                let hi = g.max_nm.unwrap_or(f64::INFINITY);
                if lo.is_nan() || hi.is_nan() || lo >= hi {
                    return bad(format!(
                        "gaussian.min_nm ({lo}) must be smaller than gaussian.max_nm ({hi})"
                    ));
                }
                let line = Gaussian {
                    peak_nm: g.peak_nm,
                    fwhm_nm: g.fwhm_nm,
                    peak,
                };
                // Exact bin average of the Gaussian truncated to [lo, hi].
                grid.edges_nm()
                    .windows(2)
                    .map(|w| {
                        let (a, b) = (w[0].max(lo), w[1].min(hi));
                        if b > a {
                            line.integral(a, b) / (w[1] - w[0])
                        } else {
                            0.0
                        }
                    })
                    .collect()
            }
            SpectrumSpec::Blackbody(BlackbodyWrapper { blackbody_k: t }) => {
                if !(t.is_finite() && *t > 0.0) {
                    return bad(format!(
                        "blackbody_k = {t} must be a positive temperature in kelvin"
                    ));
                }
                Blackbody { temperature_k: *t }.bin_averages(grid)
            }
            SpectrumSpec::File(p) | SpectrumSpec::Csv(CsvSpec { csv: p, .. }) => {
                let scale = match self {
                    SpectrumSpec::Csv(c) => c.scale,
                    _ => None,
                };
                let path = base_dir.join(p);
                // A relative shape is checked for sign only; its scaled values are checked below.
                let read_rules = if scale.is_some() {
                    ValueRules {
                        at_most_one: false,
                        positive: false,
                        ..rules
                    }
                } else {
                    rules
                };
                let (tab, column) = read_spectrum_csv_labelled(&path, &read_rules)?;
                if column == RELATIVE_COLUMN && scale.is_none() && !rules.relative_ok {
                    return bad(format!(
                        "\"{p}\" is a relative spectrum (value column `{RELATIVE_COLUMN}`) and this quantity needs absolute values; \
                         give its value at one wavelength:\n  {key} = {{ csv = \"{p}\", scale = {{ at_nm = …, value = … }} }}"
                    ));
                }
                let (lo, hi) = (grid.min_nm(), grid.max_nm());
                if !tab.covers(lo, hi) {
                    let mut missing = Vec::new();
                    if tab.min_nm() > lo + 1e-9 {
                        missing.push((lo, tab.min_nm().min(hi)));
                    }
                    if tab.max_nm() < hi - 1e-9 {
                        missing.push((tab.max_nm().max(lo), hi));
                    }
                    let zero_ok = rules.coverage == Coverage::ZeroExtend && !rules.positive;
                    if !zero_ok {
                        return Err(SpectraError::Coverage {
                            file: path,
                            data_min_nm: tab.min_nm(),
                            data_max_nm: tab.max_nm(),
                            grid_min_nm: lo,
                            grid_max_nm: hi,
                            missing: fmt_ranges(&missing),
                        });
                    }
                    note = Some(format!(
                        "{key}: {} covers {}–{} nm only; taken as zero over {} of the {lo}–{hi} nm grid",
                        path.display(),
                        tab.min_nm(),
                        tab.max_nm(),
                        fmt_ranges(&missing)
                    ));
                }
                let factor = match scale {
                    None => 1.0,
                    Some(sc) => scale_factor(&tab, &sc, &path, &rules)?,
                };
                tab.bin_averages(grid)
                    .into_iter()
                    .map(|v| v * factor)
                    .collect()
            }
        };
        if rules.positive {
            if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| **v <= 0.0) {
                return bad(format!(
                    "the value on bin {i} ({} nm) is {v}, but must be positive",
                    grid.centers_nm()[i]
                ));
            }
        }
        if rules.at_most_one {
            if let Some((i, v)) = values
                .iter()
                .enumerate()
                .find(|(_, v)| **v > 1.0 + REFLECTANCE_ROUNDING)
            {
                return bad(format!(
                    "the value on bin {i} ({} nm) is {v}, which exceeds 1; give a value in [0, 1]",
                    grid.centers_nm()[i]
                ));
            }
        }
        Ok(Resolved { values, note })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Doc {
        s: SpectrumSpec,
    }

    fn parse(t: &str) -> Result<SpectrumSpec, String> {
        toml::from_str::<Doc>(t)
            .map(|d| d.s)
            .map_err(|e| e.to_string())
    }

    #[test]
    fn accepted_toml_forms() {
        assert_eq!(parse("s = 0.6").unwrap(), SpectrumSpec::Constant(0.6));
        assert_eq!(parse("s = 1").unwrap(), SpectrumSpec::Constant(1.0));
        assert_eq!(
            parse("s = \"a.csv\"").unwrap(),
            SpectrumSpec::File("a.csv".into())
        );
        assert_eq!(
            parse("s = { gaussian = { peak_nm = 450, fwhm_nm = 20 } }").unwrap(),
            SpectrumSpec::Gaussian(GaussianWrapper {
                gaussian: GaussianSpec {
                    peak_nm: 450.0,
                    fwhm_nm: 20.0,
                    min_nm: None,
                    max_nm: None,
                    peak: None
                }
            })
        );
        assert_eq!(
            parse("s = { gaussian = { peak_nm = 455, fwhm_nm = 60, peak = 2e-4 } }").unwrap(),
            SpectrumSpec::Gaussian(GaussianWrapper {
                gaussian: GaussianSpec {
                    peak_nm: 455.0,
                    fwhm_nm: 60.0,
                    min_nm: None,
                    max_nm: None,
                    peak: Some(2e-4)
                }
            })
        );
        assert_eq!(
            parse("s = { blackbody_k = 2856 }").unwrap(),
            SpectrumSpec::Blackbody(BlackbodyWrapper {
                blackbody_k: 2856.0
            })
        );
        // round trip through Serialize keeps the same TOML forms
        let g = parse("s = { gaussian = { peak_nm = 450, fwhm_nm = 20 } }").unwrap();
        let v = toml::Value::try_from(&g).unwrap();
        assert_eq!(
            v.as_table().unwrap().keys().collect::<Vec<_>>(),
            vec!["gaussian"]
        );
    }

    #[test]
    fn bad_forms_are_explained() {
        let e = parse("s = { gausian = { peak_nm = 450, fwhm_nm = 20 } }").unwrap_err();
        assert!(e.contains("unknown spectrum form `gausian`"), "{e}");
        let e = parse("s = { gaussian = { peak_nm = 450, fwhm = 20 } }").unwrap_err();
        assert!(e.contains("fwhm"), "{e}");
        let e = parse("s = true").unwrap_err();
        assert!(e.contains("a spectrum"), "{e}");
        let e = parse("s = { blackbody_k = 2856, gaussian = { peak_nm = 450, fwhm_nm = 20 } }")
            .unwrap_err();
        assert!(e.contains("exactly one key"), "{e}");
    }

    fn grid() -> WavelengthGrid {
        WavelengthGrid::uniform(380.0, 780.0, 5.0).unwrap()
    }

    #[test]
    fn resolve_constant_gaussian_blackbody() {
        let d = Path::new(".");
        let g = grid();
        let c = SpectrumSpec::Constant(0.6)
            .resolve(d, &g, "die.reflectance", ValueRules::non_negative())
            .unwrap();
        assert!(c.iter().all(|&v| v == 0.6));
        let e = SpectrumSpec::Constant(-1.0)
            .resolve(d, &g, "die.reflectance", ValueRules::non_negative())
            .unwrap_err();
        assert!(e.to_string().starts_with("die.reflectance: "), "{e}");
        let e = SpectrumSpec::Constant(f64::NAN)
            .resolve(d, &g, "cap.index", ValueRules::positive())
            .unwrap_err();
        assert!(e.to_string().contains("cap.index"), "{e}");
        let s = parse("s = { gaussian = { peak_nm = 450, fwhm_nm = 20 } }").unwrap();
        let v = s
            .resolve(d, &g, "source.spectrum", ValueRules::non_negative())
            .unwrap();
        assert!((v[14] - 1.0).abs() < 0.02); // bin around 450 nm averages slightly below the peak
        let e = s
            .resolve(d, &g, "cap.index", ValueRules::positive())
            .unwrap_err();
        assert!(e.to_string().contains("cap.index"), "{e}");
        let e = parse("s = { gaussian = { peak_nm = 450, fwhm_nm = 0 } }")
            .unwrap()
            .resolve(d, &g, "source.spectrum", ValueRules::non_negative())
            .unwrap_err();
        assert!(e.to_string().contains("fwhm_nm"), "{e}");
        let b = SpectrumSpec::Blackbody(BlackbodyWrapper {
            blackbody_k: 2856.0,
        })
        .resolve(d, &g, "source.spectrum", ValueRules::non_negative())
        .unwrap();
        assert!((b[36] - 1.0).abs() < 1e-3); // 560 nm
    }

    #[test]
    fn coverage_policies_name_file_key_and_range() {
        let dir = std::env::temp_dir().join(format!("spectra-cov-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("short.csv"), "wavelength_nm,value\n400,1\n700,1\n").unwrap();
        let s = SpectrumSpec::File("short.csv".into());
        let g = grid();
        let e = s
            .resolve(&dir, &g, "cap.components[0].k", ValueRules::non_negative())
            .unwrap_err()
            .to_string();
        assert!(e.contains("cap.components[0].k"), "{e}");
        assert!(e.contains("short.csv"), "{e}");
        assert!(e.contains("380–400 nm and 700–780 nm"), "{e}");
        assert!(e.contains("Fix"), "{e}");
        let r = s
            .resolve_detailed(&dir, &g, "cap.components[0].k", ValueRules::emission())
            .unwrap();
        let note = r.note.unwrap();
        assert!(
            note.contains("zero") && note.contains("380–400 nm"),
            "{note}"
        );
        assert_eq!(r.values[0], 0.0);
        assert_eq!(r.values[40], 1.0);
        // zero-extension is never applied to a positive quantity
        assert!(s
            .resolve(&dir, &g, "cap.index", ValueRules::positive().zero_extend())
            .is_err());
        // bad CSV line errors carry key, file and line
        std::fs::write(
            dir.join("bad.csv"),
            "wavelength_nm,value\n380,1\n500,x\n780,1\n",
        )
        .unwrap();
        let e = SpectrumSpec::File("bad.csv".into())
            .resolve(&dir, &g, "source.spectrum", ValueRules::non_negative())
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("source.spectrum: ") && e.contains("bad.csv:3:"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}

#[cfg(test)]
mod truncation_tests {
    use super::*;

    #[derive(Debug, Deserialize)]
    struct Doc {
        s: SpectrumSpec,
    }

    /// A Gaussian with `max_nm` is zero above it, and a bin cut by the edge
    /// holds exactly the integral up to the edge.
    #[test]
    fn truncated_gaussian_is_zero_outside_and_exact_at_the_edge() {
        let g = WavelengthGrid::uniform(380.0, 780.0, 5.0).unwrap();
        let d: Doc = toml::from_str(
            "s = { gaussian = { peak_nm = 455, fwhm_nm = 60, peak = 2e-4, min_nm = 380, max_nm = 541 } }",
        )
        .unwrap();
        let v =
            d.s.resolve(Path::new("."), &g, "k", ValueRules::non_negative())
                .unwrap();
        let line = Gaussian {
            peak_nm: 455.0,
            fwhm_nm: 60.0,
            peak: 2e-4,
        };
        let edges = g.edges_nm();
        for (i, &x) in v.iter().enumerate() {
            let (a, b) = (edges[i], edges[i + 1]);
            let expect = if b <= 541.0 {
                line.integral(a, b) / (b - a)
            } else if a < 541.0 {
                line.integral(a, 541.0) / (b - a)
            } else {
                0.0
            };
            assert!(
                (x - expect).abs() <= 1e-15 + 1e-12 * expect,
                "bin {i}: {x} vs {expect}"
            );
        }
        assert!(v[g.bin_of(545.0).unwrap()] == 0.0);
        assert!(v[g.bin_of(540.0).unwrap()] > 0.0);
        let bad: Doc = toml::from_str(
            "s = { gaussian = { peak_nm = 455, fwhm_nm = 60, min_nm = 540, max_nm = 380 } }",
        )
        .unwrap();
        let e = bad
            .s
            .resolve(Path::new("."), &g, "k", ValueRules::non_negative())
            .unwrap_err();
        assert!(e.to_string().contains("min_nm"), "{e}");
    }
}
