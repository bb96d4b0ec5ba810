//! The far-field files other lighting tools read: `farfield.csv`,
//! `color_over_angle.csv`, `farfield.ies` (IES LM-63-2019) and
//! `farfield.ldt` (EULUMDAT), written only for a tally with a far-field.
//!
//! # Format
//! - `farfield.csv`: header `theta_min_deg,theta_max_deg,phi_min_deg,
//!   phi_max_deg,` then each of `intensity_w_sr, intensity_cd, x, y,
//!   u_prime, v_prime, cct_k` followed by its `_stderr` column; one row per
//!   (θ, φ) bin, θ-major (θ from +z, φ from +x towards +y; one φ bin of
//!   0–360° when the scene folds φ). Empty fields where a bin has no light.
//! - `color_over_angle.csv`: header `theta_min_deg,theta_max_deg,included,`
//!   then `delta_uv, intensity_w_sr, intensity_cd, u_prime, v_prime, cct_k,
//!   duv`, each followed by `_stderr`; one row per θ ring (all φ);
//!   `included` is 1 for the rings with ≥ 10 % of the peak ring intensity,
//!   over which `delta_uv` is measured from their flux-weighted mean colour.
//! - Photometric axes of `.ies` and `.ldt`: the package's +z axis is the
//!   vertical angle γ = 0 (the nadir of a luminaire aimed down, as LED
//!   datasheets draw it), C (horizontal) angle = φ. Angles: γ = 0°, the θ
//!   bin centres, 180°; the value at 0° (180°) is the first (last) θ ring;
//!   C = the φ bin edges 0°, Δφ, …, 360° with the mean of the two bins
//!   beside each edge (one plane C = 0° when φ is folded).
//! - `farfield.ies`: LM-63-2019, photometric type C, absolute photometry
//!   (lumens per lamp −1, candela values in cd, stated in `[FILEGENINFO]`),
//!   file generation type 1.00010 (computer simulation), dimensions 0 (a
//!   point source), units metres; input watts = the source's optical power.
//! - `farfield.ldt`: EULUMDAT, intensities in cd per 1000 lm of the lamp
//!   flux, which is the far-field's total luminous flux (so the light
//!   output ratio is 100 %); Ityp 1 and Isym 1 when φ is folded, else
//!   Ityp 3 (a point source of other symmetry) and Isym 0; downward flux
//!   fraction from the rings γ ≤ 90°; the ten direct ratios (room indices
//!   0.6 … 5) are written 0 (not computed: they depend on the room method).

use crate::farfield::{FarFieldAnalysis, BIN_VALUES, RING_VALUES};
use crate::metrics::Analysis;

use super::csv_f;

/// `farfield.csv` text.
pub fn farfield_csv(f: &FarFieldAnalysis) -> String {
    let mut s = String::from("theta_min_deg,theta_max_deg,phi_min_deg,phi_max_deg");
    for v in BIN_VALUES {
        s += &format!(",{v},{v}_stderr");
    }
    s.push('\n');
    for b in &f.bins {
        s += &format!(
            "{},{},{},{}",
            b.theta_min_deg, b.theta_max_deg, b.phi_min_deg, b.phi_max_deg
        );
        for (v, e) in b.values.iter().zip(&b.stderrs) {
            s += &format!(",{},{}", csv_f(*v), csv_f(*e));
        }
        s.push('\n');
    }
    s
}

/// `color_over_angle.csv` text.
pub fn color_over_angle_csv(f: &FarFieldAnalysis) -> String {
    let mut s = String::from("theta_min_deg,theta_max_deg,included");
    for v in RING_VALUES {
        s += &format!(",{v},{v}_stderr");
    }
    s.push('\n');
    for r in &f.rings {
        s += &format!(
            "{},{},{}",
            r.theta_min_deg,
            r.theta_max_deg,
            u8::from(r.included)
        );
        for (v, e) in r.values.iter().zip(&r.stderrs) {
            s += &format!(",{},{}", csv_f(*v), csv_f(*e));
        }
        s.push('\n');
    }
    s
}

/// The photometric grid of the `.ies` and `.ldt` files (module `# Format`):
/// vertical angles, horizontal angles and candela `[h][v]`.
pub struct CandelaGrid {
    /// Vertical angles γ (°), 0 = +z of the package: 0, the θ-bin centres, 180.
    pub vertical_deg: Vec<f64>,
    /// Horizontal (C) angles (°): 0 alone when φ is folded, else the φ-bin
    /// edges 0 … 360 (candela there is the mean of the two bins).
    pub horizontal_deg: Vec<f64>,
    /// Luminous intensity (cd), `candela[h][v]`.
    pub candela: Vec<Vec<f64>>,
}

/// The candela grid of a far-field.
pub fn candela_grid(f: &FarFieldAnalysis) -> CandelaGrid {
    let (t, p) = (f.theta_bins, f.phi_bins);
    let cd = |it: usize, ip: usize| {
        let v = f.bins[it * p + ip].values[1];
        if v.is_finite() {
            v
        } else {
            0.0
        }
    };
    let ring = |it: usize| {
        let v = f.rings[it].values[2];
        if v.is_finite() {
            v
        } else {
            0.0
        }
    };
    let mut vertical_deg = vec![0.0];
    vertical_deg.extend((0..t).map(|it| (it as f64 + 0.5) * 180.0 / t as f64));
    vertical_deg.push(180.0);
    let horizontal_deg: Vec<f64> = if p == 1 {
        vec![0.0]
    } else {
        (0..=p).map(|i| i as f64 * 360.0 / p as f64).collect()
    };
    let candela = (0..horizontal_deg.len())
        .map(|ih| {
            let mut col = vec![ring(0)];
            for it in 0..t {
                col.push(if p == 1 {
                    cd(it, 0)
                } else {
                    let (a, b) = ((ih + p - 1) % p, ih % p);
                    0.5 * (cd(it, a) + cd(it, b))
                });
            }
            col.push(ring(t - 1));
            col
        })
        .collect();
    CandelaGrid {
        vertical_deg,
        horizontal_deg,
        candela,
    }
}

/// Numbers in lines of at most ten.
fn number_lines(v: &[f64], out: &mut String) {
    for chunk in v.chunks(10) {
        let line: Vec<String> = chunk.iter().map(|x| fmt_num(*x)).collect();
        out.push_str(&line.join(" "));
        out.push('\n');
    }
}

fn fmt_num(x: f64) -> String {
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// Text without line breaks for a keyword or an EULUMDAT field.
fn one_line(s: &str, max: usize) -> String {
    s.chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .take(max)
        .collect()
}

/// `farfield.ies` text (module `# Format`).
pub fn farfield_ies(a: &Analysis, f: &FarFieldAnalysis) -> String {
    let m = &a.metrics;
    let g = candela_grid(f);
    let mut s = String::from("IES:LM-63-2019\n");
    s += &format!(
        "[TEST] {} (stokes Monte Carlo far-field, {} photons)\n",
        one_line(&m.scene, 80),
        m.photons
    );
    s += "[TESTLAB] stokes simulation\n";
    s += "[ISSUEDATE] not dated (a simulation: see the tally)\n";
    s += "[MANUFAC] stokes\n";
    s += &format!("[LUMCAT] {}\n", one_line(&m.scene, 80));
    s += &format!(
        "[LUMINAIRE] phosphor-converted LED package, scene {}\n",
        one_line(&m.scene, 80)
    );
    // Lines stay under 132 characters (the LM-63 limit before 2019); [MORE]
    // continues the keyword above.
    s += "[FILEGENINFO] Absolute photometry: candela values are absolute (lumens per lamp -1).\n";
    s += &format!(
        "[MORE] Monte Carlo far field of {}; +z of the package is vertical angle 0.\n",
        one_line(&m.producer, 60)
    );
    s += "[MORE] Input watts: the optical power of the source (blue die), not electrical.\n";
    s += &format!("[_TOTAL_LUMENS] {}\n", fmt_num(f.luminous_lm));
    s += "TILT=NONE\n";
    s += &format!(
        "1 -1 1 {} {} 1 2 0 0 0\n",
        g.vertical_deg.len(),
        g.horizontal_deg.len()
    );
    s += &format!("1 1.00010 {}\n", fmt_num(m.power.in_w));
    number_lines(&g.vertical_deg, &mut s);
    number_lines(&g.horizontal_deg, &mut s);
    for col in &g.candela {
        number_lines(col, &mut s);
    }
    s
}

/// `farfield.ldt` text (module `# Format`), CRLF line ends as the format has them.
pub fn farfield_ldt(a: &Analysis, f: &FarFieldAnalysis) -> String {
    let m = &a.metrics;
    let g = candela_grid(f);
    let folded = f.phi_bins == 1;
    let flux = f.luminous_lm;
    let per_klm = if flux > 0.0 { 1000.0 / flux } else { 0.0 };
    let down: f64 = f
        .rings
        .iter()
        .filter(|r| r.theta_max_deg <= 90.0 + 1e-9)
        .map(|r| {
            let v = r.values[2];
            let om = 2.0
                * std::f64::consts::PI
                * (r.theta_min_deg.to_radians().cos() - r.theta_max_deg.to_radians().cos());
            if v.is_finite() {
                v * om
            } else {
                0.0
            }
        })
        .sum();
    let (mc, dc, planes): (usize, f64, Vec<f64>) = if folded {
        (1, 0.0, vec![0.0])
    } else {
        let p = f.phi_bins;
        (
            p,
            360.0 / p as f64,
            (0..p).map(|i| i as f64 * 360.0 / p as f64).collect(),
        )
    };
    let ng = g.vertical_deg.len();
    let name = one_line(&m.scene, 78);
    let cct = if m.top.cct_k.is_finite() {
        format!("{:.0}K", m.total.as_ref().map_or(m.top.cct_k, |t| t.cct_k))
    } else {
        "-".into()
    };
    let ra = if m.top.ra.is_finite() {
        format!("{:.0}", m.top.ra)
    } else {
        "-".into()
    };
    let mut lines: Vec<String> = vec![
        "stokes".into(),
        // Ityp: 1 point source symmetric about the vertical axis, 3 point
        // source with any other symmetry (EULUMDAT, Stockmar 1990).
        (if folded { "1" } else { "3" }).into(),
        (if folded { "1" } else { "0" }).into(),
        mc.to_string(),
        fmt_num(dc),
        ng.to_string(),
        "0".into(),
        one_line(&format!("stokes {} photons", m.photons), 78),
        name.clone(),
        name.clone(),
        "farfield.ldt".into(),
        one_line(&m.producer, 78),
        "0".into(),
        "0".into(),
        "0".into(),
        "0".into(),
        "0".into(),
        "0".into(),
        "0".into(),
        "0".into(),
        "0".into(),
        fmt_num(if flux > 0.0 { 100.0 * down / flux } else { 0.0 }),
        "100".into(),
        "1".into(),
        "0".into(),
        "1".into(),
        "1".into(),
        "phosphor-converted LED".into(),
        fmt_num(flux),
        cct,
        ra,
        fmt_num(m.power.in_w),
    ];
    lines.extend((0..10).map(|_| "0".to_string()));
    lines.extend(planes.iter().map(|c| fmt_num(*c)));
    lines.extend(g.vertical_deg.iter().map(|v| fmt_num(*v)));
    for col in g.candela.iter().take(mc) {
        lines.extend(col.iter().map(|v| fmt_num(v * per_klm)));
    }
    let mut s = lines.join("\r\n");
    s += "\r\n";
    s
}
