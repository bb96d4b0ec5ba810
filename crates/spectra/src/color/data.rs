//! The published CIE tables, embedded in the binary (`data/cie/*.csv`,
//! written by `pipelines/make_cie_tables.py`; each file's header comment
//! cites its source). The core path never reads them at run time.
//!
//! # Format
//! `#` comment lines, then a header `wavelength_nm,<col>,…` (or
//! `mired,u,v,t`), then one row of numbers per wavelength (1 nm steps).

use std::sync::OnceLock;

use crate::Tabulated;

const CMF_1931: &str = include_str!("../../../../data/cie/cie1931_2deg_cmf.csv");
const D65: &str = include_str!("../../../../data/cie/cie_illuminant_d65.csv");
const ILLUMINANT_A: &str = include_str!("../../../../data/cie/cie_illuminant_a.csv");
const TCS: &str = include_str!("../../../../data/cie/cie133_tcs.csv");
const D_BASIS: &str = include_str!("../../../../data/cie/cie_d_series_basis.csv");
const CMF_1964: &str = include_str!("../../../../data/cie/cie1964_10deg_cmf.csv");
const CES99: &str = include_str!("../../../../data/cie/cie224_ces99.csv");
const ROBERTSON: &str = include_str!("../../../../data/cie/robertson1968_isotemperature.csv");

/// Columns of an embedded table (first column first). The tables are ours and
/// tested (`embedded_tables_parse`), so a parse failure is a build defect.
fn columns(text: &str, name: &str) -> Vec<Vec<f64>> {
    let mut cols: Vec<Vec<f64>> = Vec::new();
    let mut header = true;
    for line in text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
    {
        if header {
            cols = vec![Vec::new(); line.split(',').count()];
            header = false;
            continue;
        }
        for (c, f) in cols.iter_mut().zip(line.split(',')) {
            c.push(
                f.trim()
                    .parse()
                    .unwrap_or_else(|_| panic!("embedded table {name}: bad number `{f}`")),
            );
        }
    }
    cols
}

fn tabulated(cols: &[Vec<f64>], k: usize, name: &str) -> Tabulated {
    Tabulated::new(cols[0].clone(), cols[k].clone())
        .unwrap_or_else(|e| panic!("embedded table {name}: {e}"))
}

/// The CIE 1931 2° observer x̄, ȳ, z̄ (360–830 nm, 1 nm). ȳ is also V(λ).
pub struct Cmf1931 {
    /// Tabulated wavelengths, 360 to 830 nm in 1 nm steps (471 values).
    pub lambda_nm: Vec<f64>,
    /// x̄(λ), piecewise linear between the tabulated wavelengths.
    pub x_bar: Tabulated,
    /// ȳ(λ) = V(λ), the photopic luminous efficiency (1 at 555 nm).
    pub y_bar: Tabulated,
    /// z̄(λ), piecewise linear between the tabulated wavelengths.
    pub z_bar: Tabulated,
}

/// The embedded CIE 1931 2° table, parsed once on first use.
pub fn cmf_1931() -> &'static Cmf1931 {
    static T: OnceLock<Cmf1931> = OnceLock::new();
    T.get_or_init(|| {
        let c = columns(CMF_1931, "cie1931_2deg_cmf.csv");
        Cmf1931 {
            lambda_nm: c[0].clone(),
            x_bar: tabulated(&c, 1, "cmf x"),
            y_bar: tabulated(&c, 2, "cmf y"),
            z_bar: tabulated(&c, 3, "cmf z"),
        }
    })
}

/// The CIE 1964 10° observer x̄₁₀, ȳ₁₀, z̄₁₀ (360–830 nm, 1 nm).
pub fn cmf_1964() -> &'static [Tabulated; 3] {
    static T: OnceLock<[Tabulated; 3]> = OnceLock::new();
    T.get_or_init(|| {
        let c = columns(CMF_1964, "cie1964_10deg_cmf.csv");
        std::array::from_fn(|k| tabulated(&c, k + 1, "cmf 10"))
    })
}

/// CIE 224:2017 / TM-30 colour evaluation samples CES01–CES99 (380–780 nm, 1 nm).
pub fn ces99() -> &'static [Tabulated] {
    static T: OnceLock<Vec<Tabulated>> = OnceLock::new();
    T.get_or_init(|| {
        let c = columns(CES99, "cie224_ces99.csv");
        (1..c.len()).map(|k| tabulated(&c, k, "ces99")).collect()
    })
}

/// CIE standard illuminant D65, relative SPD (300–780 nm, 1 nm).
pub fn illuminant_d65() -> &'static Tabulated {
    static T: OnceLock<Tabulated> = OnceLock::new();
    T.get_or_init(|| tabulated(&columns(D65, "d65"), 1, "d65"))
}

/// CIE standard illuminant A, relative SPD (300–830 nm, 1 nm).
pub fn illuminant_a() -> &'static Tabulated {
    static T: OnceLock<Tabulated> = OnceLock::new();
    T.get_or_init(|| tabulated(&columns(ILLUMINANT_A, "A"), 1, "A"))
}

/// CIE 13.3 test colour samples TCS01–TCS14 (360–830 nm, 1 nm).
pub fn tcs_13_3() -> &'static [Tabulated; 14] {
    static T: OnceLock<[Tabulated; 14]> = OnceLock::new();
    T.get_or_init(|| {
        let c = columns(TCS, "tcs");
        std::array::from_fn(|k| tabulated(&c, k + 1, "tcs"))
    })
}

/// CIE daylight basis functions S0, S1, S2 (300–830 nm, 1 nm).
pub fn d_series_basis() -> &'static [Tabulated; 3] {
    static T: OnceLock<[Tabulated; 3]> = OnceLock::new();
    T.get_or_init(|| {
        let c = columns(D_BASIS, "d basis");
        std::array::from_fn(|k| tabulated(&c, k + 1, "d basis"))
    })
}

/// Robertson (1968) isotemperature lines: (mired, u, v, t) in CIE 1960 UCS.
pub fn robertson_lines() -> &'static [[f64; 4]] {
    static T: OnceLock<Vec<[f64; 4]>> = OnceLock::new();
    T.get_or_init(|| {
        let c = columns(ROBERTSON, "robertson");
        (0..c[0].len())
            .map(|i| [c[0][i], c[1][i], c[2][i], c[3][i]])
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_tables_parse() {
        let c = cmf_1931();
        assert_eq!(c.lambda_nm.len(), 471);
        assert_eq!((c.lambda_nm[0], c.lambda_nm[470]), (360.0, 830.0));
        // CIE 15:2004 Table T.4: ȳ(555) = 1.0000, x̄(600) = 1.0622, z̄(450) = 1.77211
        assert!((c.y_bar.value_at(555.0) - 1.0).abs() < 1e-6);
        assert!((c.x_bar.value_at(600.0) - 1.0622).abs() < 1e-4);
        assert!((c.z_bar.value_at(450.0) - 1.77211).abs() < 1e-5);
        // both illuminants are 100 at 560 nm
        assert!((illuminant_d65().value_at(560.0) - 100.0).abs() < 1e-6);
        assert!((illuminant_a().value_at(560.0) - 100.0).abs() < 1e-6);
        assert_eq!(tcs_13_3().len(), 14);
        assert_eq!(d_series_basis()[0].min_nm(), 300.0);
        assert_eq!(ces99().len(), 99);
        assert_eq!((ces99()[0].min_nm(), ces99()[0].max_nm()), (380.0, 780.0));
        // CIE 15:2004 Table T.5: ȳ₁₀(555) = 1.0 (to 4 digits: 0.99998 at 556 nm peak)
        assert!((cmf_1964()[1].value_at(555.0) - 1.0).abs() < 2e-3);
        let r = robertson_lines();
        assert_eq!(r.len(), 31);
        assert_eq!(r[30][0], 600.0);
    }
}
