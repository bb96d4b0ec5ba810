//! On-demand timings of the colorimetry kernels (not a test of correctness):
//! `cargo test --release -p spectra --test timing -- --ignored --nocapture`.

use std::time::Instant;

use spectra::analytic::Gaussian;
use spectra::color::{self, Colorimetry};
use spectra::{density_to_per_bin, WavelengthGrid};

fn time<T>(name: &str, reps: usize, mut f: impl FnMut() -> T) {
    let _ = f(); // warm (tables are built once, lazily)
    let t = Instant::now();
    for _ in 0..reps {
        std::hint::black_box(f());
    }
    println!(
        "{name:<40} {:>10.2} µs",
        t.elapsed().as_secs_f64() * 1e6 / reps as f64
    );
}

#[test]
#[ignore]
fn colorimetry_timings() {
    let g = WavelengthGrid::uniform(380.0, 780.0, 5.0).unwrap();
    let blue = Gaussian {
        peak_nm: 450.0,
        fwhm_nm: 20.0,
        peak: 1.0,
    }
    .bin_averages(&g);
    let yellow = Gaussian {
        peak_nm: 567.0,
        fwhm_nm: 120.0,
        peak: 0.45,
    }
    .bin_averages(&g);
    let p = density_to_per_bin(
        &g,
        &blue
            .iter()
            .zip(&yellow)
            .map(|(a, b)| a + b)
            .collect::<Vec<_>>(),
    );
    let c = Colorimetry::new(&g);
    let (u, v) = c.xyz(&p).uv_prime();
    time("Colorimetry::new (81 bins)", 2000, || Colorimetry::new(&g));
    time("Colorimetry::xyz (81 bins)", 200_000, || c.xyz(&p));
    time("Gaussian::bin_averages (81 bins)", 20_000, || {
        Gaussian {
            peak_nm: 450.0,
            fwhm_nm: 20.0,
            peak: 1.0,
        }
        .bin_averages(&g)
    });
    time("cct_duv_ohno", 20_000, || color::cct_duv_ohno(u, v));
    time("cct_robertson", 200_000, || color::cct_robertson(u, v));
    time("color_rendering_index (81 bins)", 2000, || {
        color::color_rendering_index(&g, &p)
    });
    time("tm30 (81 bins)", 500, || color::tm30(&g, &p));
}
