//! `image.exr` read back in Rust (the `exr` crate), pixel by pixel and bin
//! by bin, against the tally it came from: channel `S0.<λ>nm` of file row r
//! holds tally row p − 1 − r (EXR rows run top to bottom) and
//! L = n_k/N · P_in · (λ̄/λ_k) / (A_pixel · π · Δλ_k), where n_k are the
//! tally's image photons, N the launched photons, λ̄/λ_k = E_k/⟨E⟩ the
//! power of a bin-k photon over the source's mean photon power
//! (⟨E⟩ = Σ pdf_k E_k, E = hc/λ: the constants cancel) and A_pixel in m²
//! (Lambertian-equivalent radiance from the exitance, W·m⁻²·sr⁻¹·nm⁻¹ for
//! a 1 W source). A real trace (the tiny bulk-phosphor scene), not a
//! synthetic tally; f32 values, compared to 1e-6 relative.

mod common;

use common::{stokes, TINY};
use exr::prelude::*;
use tally::from_fixed;
use tally::read_tally_file;

#[test]
fn exr_pixels_are_the_tally_image_in_radiance_units() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("tiny.toml");
    std::fs::write(&scene, TINY).unwrap();
    let out = dir.path().join("out");
    let o = stokes([
        "run".as_ref(),
        scene.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--geometry".as_ref(),
        "analytic".as_ref(),
        "-q".as_ref(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let tally = read_tally_file(&out.join("scene.tally")).unwrap();
    let h = &tally.header;
    let (p, n) = (h.layout.pixels, h.grid_nm.len());
    let photons = tally.totals.photons as f64;
    // λ̄ = 1/Σ(pdf_k/λ_k): E_k/⟨E⟩ = λ̄/λ_k.
    let inv_mean: f64 = h
        .source_photon_pdf
        .iter()
        .zip(&h.grid_nm)
        .map(|(q, l)| q / l)
        .sum();
    let [hx, hy] = h.layout.image_half_extent_mm;
    let area_m2 = (2.0 * hx / p as f64) * (2.0 * hy / p as f64) * 1e-6;
    // Bin widths: the grid is uniform (step_nm of the scene).
    let widths: Vec<f64> = (0..n)
        .map(|k| {
            if n > 1 {
                if k + 1 < n {
                    h.grid_nm[k + 1] - h.grid_nm[k]
                } else {
                    h.grid_nm[k] - h.grid_nm[k - 1]
                }
            } else {
                1.0
            }
        })
        .collect();

    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(out.join("image.exr"))
        .unwrap();
    let layer = &image.layer_data;
    assert_eq!((layer.size.0, layer.size.1), (p, p));
    let mut checked = 0usize;
    let mut nonzero = 0usize;
    for (k, &lambda) in h.grid_nm.iter().enumerate() {
        let name = analyze::output::exr::spectral_channel_name(lambda);
        let ch = layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .unwrap_or_else(|| panic!("no channel {name}"));
        let v: Vec<f32> = ch.sample_data.values_as_f32().collect();
        for r in 0..p {
            for c in 0..p {
                let px = (p - 1 - r) * p + c;
                let n_k = from_fixed(tally.totals.image[px * n + k]) / photons;
                let want = n_k * h.power_in_w
                    / (lambda * inv_mean)
                    / (area_m2 * std::f64::consts::PI * widths[k]);
                let got = v[r * p + c] as f64;
                assert!(
                    (got - want).abs() <= 1e-6 * want.abs() + 1e-30,
                    "{name} row {r} col {c}: EXR {got}, tally {want}"
                );
                checked += 1;
                nonzero += usize::from(want > 0.0);
            }
        }
    }
    assert_eq!(checked, p * p * n);
    assert!(
        nonzero > p * p,
        "the image is mostly empty: {nonzero} values"
    );
}
