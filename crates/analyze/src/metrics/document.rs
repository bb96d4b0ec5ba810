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
    pub format: String,
    pub scene: String,
    pub scene_hash: String,
    pub producer: String,
    pub seed: u64,
    pub photons: u64,
    pub mode: String,
    pub volume_fraction: Option<f64>,
    pub batches: usize,
    pub stderr_groups: usize,
    pub buckets: Buckets,
    pub center: Center,
    pub top: Top,
    pub power: Power,
    pub events: Events,
    pub spot: SpotShape,
    /// All light leaving the package, every face (absent in documents of a
    /// stokes before the key).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub total: Option<Total>,
    /// Colour over angle, from the far-field (only for a tally with one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle: Option<Angle>,
    pub elapsed_s: Option<f64>,
    /// The resolved scene, every leaf under its dotted `--set` key path
    /// (`cap.height_mm`), when the tally's `<tally>.scene.json` was found
    /// (the CLI fills it in; null otherwise).
    pub scene_params: Option<std::collections::BTreeMap<String, serde_json::Value>>,
}

/// Fractions of launched photons per end bucket (keys with dots, docs/reference.md).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Buckets {
    #[serde(rename = "exit.top")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub exit_top: f64,
    #[serde(rename = "exit.top_stderr")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub exit_top_stderr: f64,
    #[serde(rename = "exit.side")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub exit_side: f64,
    #[serde(rename = "exit.side_stderr")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub exit_side_stderr: f64,
    #[serde(rename = "exit.bottom")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub exit_bottom: f64,
    #[serde(rename = "exit.bottom_stderr")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub exit_bottom_stderr: f64,
    #[serde(rename = "absorbed.die")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub absorbed_die: f64,
    #[serde(rename = "absorbed.die_stderr")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub absorbed_die_stderr: f64,
    #[serde(rename = "absorbed.substrate")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub absorbed_substrate: f64,
    #[serde(rename = "absorbed.substrate_stderr")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub absorbed_substrate_stderr: f64,
    #[serde(rename = "absorbed.medium")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub absorbed_medium: f64,
    #[serde(rename = "absorbed.medium_stderr")]
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub absorbed_medium_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub truncated: f64,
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
    pub unit: String,
    pub zone_mm: [f64; 2],
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub X: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub Y: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub Z: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub R: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub R_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub G: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub G_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub B: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub B_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub W: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub W_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub d: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub d_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub x: f64,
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
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub X: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub X_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub Y: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub Y_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub Z: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub Z_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub x: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub x_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub y: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub y_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub u_prime: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub u_prime_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub v_prime: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub v_prime_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub cct_k: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub cct_k_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub duv: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub duv_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub radiant_w: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub radiant_w_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub luminous_lm: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub luminous_lm_stderr: f64,
    /// Luminous efficacy of the radiation, lm/W.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub ler_lm_per_w: f64,
    /// Colour rendering of the top-face light (see [`colour_quality`]):
    /// CIE 13.3 general index Ra and special index R9, ANSI/IES TM-30-18
    /// fidelity Rf and gamut Rg. NaN (null in JSON) where the CCT is
    /// undefined (light far from the Planckian locus, e.g. the bare blue die).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub ra: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub ra_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub r9: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub r9_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub tm30_rf: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub tm30_rf_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub tm30_rg: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub tm30_rg_stderr: f64,
}

/// Power balance, W.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Power {
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub in_w: f64,
    /// Radiant power leaving the cap (top + side + bottom).
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub out_w: f64,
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
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub mean_source_photon_energy_j: f64,
}

/// Counted transport events.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Events {
    pub scatter: u64,
    pub fluoresce: u64,
    pub interface: u64,
    pub total: u64,
    /// total / photons.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub per_photon: f64,
}

/// One polar-angle bin of the colour-over-angle table (LM-79 style).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AngularRow {
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub theta_min_deg: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub theta_max_deg: f64,
    /// Radiant power into this polar band, W.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub power_w: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub x: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub y: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub u_prime: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub v_prime: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub cct_k: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub duv: f64,
    /// Δu′v′ from the chromaticity of all light leaving into θ < 90°.
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub delta_uv_prime: f64,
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
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub radiant_w: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub radiant_w_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub luminous_lm: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub luminous_lm_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub x: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub x_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub y: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub y_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub cct_k: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub cct_k_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub duv: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub duv_stderr: f64,
}

/// Colour uniformity over angle (LM-79 style, [`crate::farfield`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Angle {
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub delta_uv_max: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub delta_uv_max_stderr: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub duv_max: f64,
    #[serde(default = "nan", deserialize_with = "nullable_f64")]
    pub duv_max_stderr: f64,
}
