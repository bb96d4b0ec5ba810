//! The `metrics.json` document (docs/reference.md): written by `stokes
//! analyze` and read back, typed, by `stokes report` ([`Metrics::from_json`]).
//! NaN (an undefined CCT, Ra …) is written as `null` and read back as NaN;
//! a number missing from an older document (a key added since) reads as NaN.

use serde::{Deserialize, Deserializer, Serialize};

use crate::image::SpotShape;

/// The `format` of a `metrics.json` this code writes and reads.
pub const METRICS_FORMAT: &str = "stokes-metrics/1";

/// A number absent from the document (written by a stokes before the key
/// existed): unknown, NaN.
pub(crate) fn nan() -> f64 {
    f64::NAN
}

/// A number that serde_json wrote as `null` because it was NaN.
pub(crate) fn nullable_f64<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

impl Metrics {
    /// A `metrics.json` document, typed. The error says what is missing or malformed.
    pub fn from_json(text: &str) -> Result<Metrics, String> {
        let m: Metrics = serde_json::from_str(text).map_err(|e| e.to_string())?;
        if m.format != METRICS_FORMAT {
            return Err(format!(
                "format `{}`, this stokes reads `{METRICS_FORMAT}`",
                m.format
            ));
        }
        Ok(m)
    }
}

/// The `metrics.json` document (docs/reference.md).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Metrics {
    /// Document format, [`METRICS_FORMAT`].
    pub format: String,
    /// The scene's `name`.
    pub scene: String,
    /// Hex SHA-256 of the resolved scene, optical data and geometry.
    pub scene_hash: String,
    /// `stokes <version>` that traced the tally.
    pub producer: String,
    /// The run's seed.
    pub seed: u64,
    /// Photons launched.
    pub photons: u64,
    /// Transport mode, `"mono"` or `"poly"`.
    pub mode: String,
    /// Volume fraction of the first particles component; `None` without one.
    pub volume_fraction: Option<f64>,
    /// Batches in the tally.
    pub batches: usize,
    /// Groups of batches the standard errors use (≥ 20 unless fewer batches).
    pub stderr_groups: usize,
    /// Where the launched photons ended.
    pub buckets: Buckets,
    /// Colour of the central zone.
    pub center: Center,
    /// Colour, power and colour rendering of all light leaving the top face.
    pub top: Top,
    /// Power balance.
    pub power: Power,
    /// Counted transport events.
    pub events: Events,
    /// Shape of the bright spot on the top face.
    pub spot: SpotShape,
    /// All light leaving the package, every face (absent in documents of a
    /// stokes before the key).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub total: Option<Total>,
    /// Colour over angle, from the far-field (only for a tally with one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle: Option<Angle>,
    /// The ANSI C78.377-2017 bin of the top face's light and the steps from
    /// the nearest nominal centre (absent when the top light has no CCT).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bin: Option<Bin>,
    /// Trace wall time from the sidecar, s; `None` without it.
    pub elapsed_s: Option<f64>,
    /// The resolved scene, every leaf under its dotted `--set` key path
    /// (`cap.height_mm`), when the tally's `<tally>.scene.json` was found
    /// (the CLI fills it in; null otherwise).
    pub scene_params: Option<std::collections::BTreeMap<String, serde_json::Value>>,
}

/// Fractions of launched photons per end bucket (keys with dots, docs/reference.md).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Buckets {
    /// Fraction that left through the cap's top face.
    #[serde(rename = "exit.top")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub exit_top: f64,
    /// Binomial standard error of `exit_top`, √(p(1 − p)/N).
    #[serde(rename = "exit.top_stderr")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub exit_top_stderr: f64,
    /// Fraction that left through the cap's side.
    #[serde(rename = "exit.side")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub exit_side: f64,
    /// Binomial standard error of `exit_side`.
    #[serde(rename = "exit.side_stderr")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub exit_side_stderr: f64,
    /// Fraction that left through the cap's bottom (or was lost downward, or never entered the
    /// cap).
    #[serde(rename = "exit.bottom")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub exit_bottom: f64,
    /// Binomial standard error of `exit_bottom`.
    #[serde(rename = "exit.bottom_stderr")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub exit_bottom_stderr: f64,
    /// Fraction absorbed by the die top.
    #[serde(rename = "absorbed.die")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub absorbed_die: f64,
    /// Binomial standard error of `absorbed_die`.
    #[serde(rename = "absorbed.die_stderr")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub absorbed_die_stderr: f64,
    /// Fraction absorbed by the substrate.
    #[serde(rename = "absorbed.substrate")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub absorbed_substrate: f64,
    /// Binomial standard error of `absorbed_substrate`.
    #[serde(rename = "absorbed.substrate_stderr")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub absorbed_substrate_stderr: f64,
    /// Fraction absorbed in the cap: binder absorption, non-fluorescent absorption, 1 − QY.
    #[serde(rename = "absorbed.medium")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub absorbed_medium: f64,
    /// Binomial standard error of `absorbed_medium`.
    #[serde(rename = "absorbed.medium_stderr")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub absorbed_medium_stderr: f64,
    /// Fraction absorbed by the wall of a reflector cup (0 without one).
    #[serde(rename = "absorbed.reflector")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub absorbed_reflector: f64,
    /// Binomial standard error of `absorbed_reflector`.
    #[serde(rename = "absorbed.reflector_stderr")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub absorbed_reflector_stderr: f64,
    /// Fraction ended by the event limit (a reported last resort; normally 0).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub truncated: f64,
    /// Binomial standard error of `truncated`.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub truncated_stderr: f64,
    /// Σ of all bucket fractions (1 when the books balance).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub sum: f64,
}

/// The central zone (above the die): mean linear sRGB and d.
#[allow(non_snake_case)]
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Center {
    /// A text restating the unit of R, G, B.
    pub unit: String,
    /// Full widths [w, d] of the zone, mm.
    pub zone_mm: [f64; 2],
    /// X of the zone's mean exitance M, X = Σ_i M_i x̄_i (W/mm² per W of source, CIE-weighted).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub X: f64,
    /// Y of the zone's mean exitance (W/mm² per W of source, CIE-weighted).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub Y: f64,
    /// Z of the zone's mean exitance (W/mm² per W of source, CIE-weighted).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub Z: f64,
    /// Linear sRGB red of that XYZ (IEC 61966-2-1 matrix), W/mm² per W of source.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub R: f64,
    /// Standard error of `R` (batch means).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub R_stderr: f64,
    /// Linear sRGB green, as `R`.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub G: f64,
    /// Standard error of `G` (batch means).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub G_stderr: f64,
    /// Linear sRGB blue, as `R`.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub B: f64,
    /// Standard error of `B` (batch means).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub B_stderr: f64,
    /// W = (R + G + B)/3, as `R`.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub W: f64,
    /// Standard error of `W` (batch means).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub W_stderr: f64,
    /// Deviation from white d (docs/reference.md, Formulas); independent of source power.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub d: f64,
    /// Standard error of `d` (batch means).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub d_stderr: f64,
    /// CIE 1931 chromaticity x of the zone.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub x: f64,
    /// CIE 1931 chromaticity y of the zone.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub y: f64,
    /// Photons leaving the zone per launched photon.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub photon_fraction: f64,
}

/// Colour of everything leaving the top face.
#[allow(non_snake_case)]
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Top {
    /// X = Σ_i Φ_i x̄_i, Φ_i the bin's power, W (CIE-weighted).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub X: f64,
    /// Standard error of `X` (batch means).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub X_stderr: f64,
    /// Y = luminous_lm / 683.002, W (CIE-weighted).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub Y: f64,
    /// Standard error of `Y` (batch means).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub Y_stderr: f64,
    /// Z = Σ_i Φ_i z̄_i, W (CIE-weighted).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub Z: f64,
    /// Standard error of `Z` (batch means).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub Z_stderr: f64,
    /// CIE 1931 chromaticity x.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub x: f64,
    /// Standard error of `x` (batch means).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub x_stderr: f64,
    /// CIE 1931 chromaticity y.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub y: f64,
    /// Standard error of `y` (batch means).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub y_stderr: f64,
    /// CIE 1976 u′.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub u_prime: f64,
    /// Standard error of `u_prime` (batch means).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub u_prime_stderr: f64,
    /// CIE 1976 v′.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub v_prime: f64,
    /// Standard error of `v_prime` (batch means).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub v_prime_stderr: f64,
    /// Correlated colour temperature, K (Ohno 2013, locus over 360–830 nm); NaN if undefined.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub cct_k: f64,
    /// Standard error of `cct_k` (batch means), K.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub cct_k_stderr: f64,
    /// Signed distance Duv to the Planckian locus in CIE 1960 uv; NaN if undefined.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub duv: f64,
    /// Standard error of `duv` (batch means).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub duv_stderr: f64,
    /// Radiant power, W.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub radiant_w: f64,
    /// Standard error of `radiant_w` (batch means), W.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub radiant_w_stderr: f64,
    /// Luminous flux, lm (683.002 lm/W · Y).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub luminous_lm: f64,
    /// Standard error of `luminous_lm` (batch means), lm.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub luminous_lm_stderr: f64,
    /// Luminous efficacy of the radiation, lm/W.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub ler_lm_per_w: f64,
    /// Colour rendering of the top-face light (see [`colour_quality`]):
    /// CIE 13.3 general index Ra and special index R9, ANSI/IES TM-30-18
    /// fidelity Rf and gamut Rg. NaN (null in JSON) where the CCT is
    /// undefined (light far from the Planckian locus, e.g. the bare blue die).
    ///
    /// [`colour_quality`]: super::colour_quality
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub ra: f64,
    /// Standard error of `ra` (jackknife over batch groups).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub ra_stderr: f64,
    /// CIE 13.3 special index R9 (saturated red).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub r9: f64,
    /// Standard error of `r9` (jackknife over batch groups).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub r9_stderr: f64,
    /// ANSI/IES TM-30-18 fidelity index Rf (0–100).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub tm30_rf: f64,
    /// Standard error of `tm30_rf` (jackknife over batch groups).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub tm30_rf_stderr: f64,
    /// TM-30-18 gamut index Rg (100 = the reference's gamut).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub tm30_rg: f64,
    /// Standard error of `tm30_rg` (jackknife over batch groups).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub tm30_rg_stderr: f64,
}

/// Power balance, W.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Power {
    /// Source power (`source.power_w`), W.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub in_w: f64,
    /// Radiant power leaving the cap (top + side + bottom).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub out_w: f64,
    /// Standard error of `out_w` (batch means), W.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub out_w_stderr: f64,
    /// P_in × (escaped photon fraction) − out_w: the power the escaping
    /// photons lost to the Stokes shift, taking the source's mean photon
    /// energy as their launch energy.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub stokes_loss_w: f64,
    /// out_w / in_w.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub efficiency: f64,
    /// Mean source photon energy ⟨E⟩ = Σ_k pdf_k · hc/λ_k, J.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub mean_source_photon_energy_j: f64,
}

/// Counted transport events.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Events {
    /// Elastic scatterings.
    pub scatter: u64,
    /// Re-emissions.
    pub fluoresce: u64,
    /// Fresnel interfaces met, and bounces off the die and the substrate.
    pub interface: u64,
    /// The sum of the three.
    pub total: u64,
    /// total / photons.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub per_photon: f64,
}

/// One polar-angle bin of the colour-over-angle table (LM-79 style).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AngularRow {
    /// Lower edge of the polar band, degrees from +z.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub theta_min_deg: f64,
    /// Upper edge of the polar band, degrees from +z.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub theta_max_deg: f64,
    /// Radiant power into this polar band, W.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub power_w: f64,
    /// CIE 1931 chromaticity x of the band's light.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub x: f64,
    /// CIE 1931 chromaticity y of the band's light.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub y: f64,
    /// CIE 1976 u′ of the band's light.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub u_prime: f64,
    /// CIE 1976 v′ of the band's light.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub v_prime: f64,
    /// Correlated colour temperature of the band's light, K; NaN if undefined.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub cct_k: f64,
    /// Duv of the band's light; NaN if undefined.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub duv: f64,
    /// Δu′v′ from the chromaticity of all light leaving into θ < 90°.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub delta_uv_prime: f64,
    /// Standard errors of the values above from `power_w` on
    /// ([`crate::spot_errors::ANGULAR_VALUES`] order), when the tally has
    /// spot blocks.
    #[serde(skip)]
    pub stderr: Option<[f64; 8]>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_json_reads_back_to_the_same_document() {
        let tally = crate::synthetic::SyntheticLed::default().tally();
        let m = crate::metrics::analyze(&tally, None).unwrap().metrics;
        let text = serde_json::to_string_pretty(&m).unwrap();
        let back = Metrics::from_json(&text).unwrap();
        // The same document, numbers to the last bits of serde_json's float parser.
        fn same(a: &serde_json::Value, b: &serde_json::Value) -> bool {
            use serde_json::Value::*;
            match (a, b) {
                (Object(x), Object(y)) => {
                    x.len() == y.len()
                        && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same(v, w)))
                }
                (Array(x), Array(y)) => {
                    x.len() == y.len() && x.iter().zip(y).all(|(v, w)| same(v, w))
                }
                (Number(x), Number(y)) => {
                    let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
                    (x - y).abs() <= 1e-15 * x.abs().max(y.abs())
                }
                _ => a == b,
            }
        }
        let written: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert!(same(&serde_json::to_value(&back).unwrap(), &written));
        assert_eq!(back.center.d, m.center.d);
        // A key added after a document was written reads as NaN; a foreign
        // document is refused by what it lacks.
        let mut old: serde_json::Value = serde_json::from_str(&text).unwrap();
        old["top"].as_object_mut().unwrap().remove("ra");
        assert!(Metrics::from_json(&old.to_string())
            .unwrap()
            .top
            .ra
            .is_nan());
        let e = Metrics::from_json("{\"hello\": 1}").unwrap_err();
        assert!(e.contains("missing field"), "{e}");
        old["format"] = "stokes-metrics/9".into();
        assert!(Metrics::from_json(&old.to_string())
            .unwrap_err()
            .contains("stokes-metrics/1"));
    }
}

/// Everything leaving the package, every face: what an integrating sphere
/// measures.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Total {
    /// Radiant flux (W) of all escaping light; NaN (`null`) when absent.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub radiant_w: f64,
    /// Standard error of `radiant_w` (W).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub radiant_w_stderr: f64,
    /// Luminous flux (lm) of all escaping light.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub luminous_lm: f64,
    /// Standard error of `luminous_lm` (lm).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub luminous_lm_stderr: f64,
    /// CIE 1931 chromaticity x of the summed XYZ.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub x: f64,
    /// Standard error of `x`.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub x_stderr: f64,
    /// CIE 1931 chromaticity y of the summed XYZ.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub y: f64,
    /// Standard error of `y`.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub y_stderr: f64,
    /// Correlated colour temperature (K).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub cct_k: f64,
    /// Standard error of `cct_k` (K).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub cct_k_stderr: f64,
    /// Distance Duv from the Planckian locus (CIE 1960 uv, positive above it).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub duv: f64,
    /// Standard error of `duv`.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub duv_stderr: f64,
}

/// Colour uniformity over angle (LM-79 style, [`crate::farfield`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Angle {
    /// Largest Δu′v′ of an included ring from the flux-weighted mean colour; NaN (`null`) when absent.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub delta_uv_max: f64,
    /// Standard error of `delta_uv_max`.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub delta_uv_max_stderr: f64,
    /// Largest |Duv(θ) − Duv₀| over the included rings.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub duv_max: f64,
    /// Standard error of `duv_max`.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub duv_max_stderr: f64,
}

/// The chromaticity bin of the top face's light
/// ([`spectra::color::ansi`]: ANSI C78.377-2017 quadrangles, steps in the
/// quadrangle's own metric).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Bin {
    /// The nominal CCT ("2200K" … "6500K") of the quadrangle that holds the
    /// top face's (x, y), or "outside".
    pub ansi: String,
    /// The nominal CCT whose centre is nearest in steps.
    pub nearest: String,
    /// Steps from that centre: 7 · √((ΔCCT/ΔT)² + (ΔDuv/0.006)²).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub sdcm: f64,
    /// Standard error of `sdcm` (jackknife over the batch groups, the
    /// nearest centre held fixed).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub sdcm_stderr: f64,
}
