use super::polar::{color_over_angle_plot, polar_intensity_plot, AngularValue};
use super::*;

fn plot() -> Plot {
    let mut p = Plot::new(
        "d vs concentration",
        "volume fraction (%)",
        "d (dimensionless)",
    );
    p.series = vec![Series::new(
        "optimum 11.93 ± 0.05 % of a long legend name",
        [200, 0, 0],
        Style::LineMarkers,
        vec![
            (0.0, 1.0, Some(0.1)),
            (10.0, 0.2, None),
            (20.0, 0.5, Some(0.05)),
        ],
    )];
    p
}

/// The rendered plot: (width, height, RGB8) at scale 1.
fn raster(svg: &str) -> (usize, usize, Vec<u8>) {
    font::rasterise(svg, 1.0, None).unwrap()
}

#[test]
fn the_png_is_the_svg_rendered_with_the_embedded_font() {
    let p = plot();
    let svg = p.to_svg();
    assert!(svg.starts_with("<svg") && svg.contains("<polyline"));
    assert_eq!(
        svg.matches("<circle").count(),
        3 + 1,
        "3 markers and the legend's"
    );
    assert!(svg.contains("font-family=\"DejaVu Sans"));
    assert!(
        svg.contains(">d vs concentration</text>"),
        "text stays text"
    );
    let (w, h, px) = raster(&svg);
    assert_eq!((w as f64, h as f64), p.size());
    // The series colour is there, and text is drawn: anti-aliased grey
    // levels (a bitmap font would give only black and white).
    assert!(px.chunks(3).any(|c| c[0] > 150 && c[1] < 60 && c[2] < 60));
    let greys = px
        .chunks(3)
        .filter(|c| c[0] == c[1] && c[1] == c[2] && (40..215).contains(&c[0]))
        .count();
    assert!(greys > 200, "{greys} anti-aliased grey pixels");
    let png = p.to_png(2.0).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

/// Nothing is cut off: a band of PAD / 2 around the edge of the canvas
/// stays white, for a long legend name, a long title and wide tick labels.
#[test]
fn text_stays_inside_the_canvas() {
    let mut p = plot();
    p.title =
        "a title far longer than the frame of the plot, so that the canvas must grow to hold it"
            .into();
    p.series[0].points.push((1.0e6, 12345.678, None));
    for svg in [p.to_svg(), plot().to_svg()] {
        let (w, h, px) = raster(&svg);
        let band = (PAD / 2.0) as usize;
        for y in 0..h {
            for x in 0..w {
                if x < band || y < band || x >= w - band || y >= h - band {
                    let c = &px[(y * w + x) * 3..][..3];
                    assert_eq!(c, [255, 255, 255], "ink at ({x}, {y}) of {w} × {h}");
                }
            }
        }
    }
    let long = text_width(&p.title, TITLE_PX);
    assert!(p.size().0 >= long + 2.0 * PAD);
}

#[test]
fn text_width_follows_the_fonts_advances() {
    // DejaVu Sans: 'i' is narrow, 'W' wide; widths scale with the size.
    let (i, w) = (text_width("iiii", 13.0), text_width("WWWW", 13.0));
    assert!(w > 2.0 * i, "{i} {w}");
    assert!((text_width("WWWW", 26.0) - 2.0 * w).abs() < 1e-3);
}

#[test]
fn ticks_are_round() {
    let t = nice_ticks(0.0, 1.0, 5);
    assert_eq!(t.len(), 6);
    assert!(
        t.iter()
            .enumerate()
            .all(|(i, v)| (v - 0.2 * i as f64).abs() < 1e-12),
        "{t:?}"
    );
    assert_eq!(fmt_tick(-0.5), "\u{2212}0.5");
}

/// A Lambertian emitter, I(θ) = I₀ cos θ, in 5° bins with 2 % errors.
fn cosine_law(i0: f64, theta_max: f64) -> Vec<AngularValue> {
    (0..(theta_max / 5.0) as usize)
        .map(|k| {
            let (a, b) = (5.0 * k as f64, 5.0 * (k + 1) as f64);
            let v = i0 * (0.5 * (a + b)).to_radians().cos().max(0.0);
            AngularValue {
                theta_min_deg: a,
                theta_max_deg: b,
                value: v,
                stderr: 0.02 * v,
            }
        })
        .collect()
}

/// The polar plot puts each bin at r ∝ I on its angle: for a cos θ law the
/// points lie on a circle through the centre (r = I₀ cos θ), so every
/// marker's distance from (cx, cy − R/2) is R/2 in pixels.
#[test]
fn polar_plot_of_a_cosine_law_is_a_circle() {
    let bins = cosine_law(100.0, 90.0);
    let p = polar_intensity_plot("Lambertian", "intensity (cd)", ("C0", &bins), None);
    assert!(!p.full_circle, "no light beyond 90°");
    let svg = p.to_svg();
    let circles: Vec<(f64, f64)> = svg
        .lines()
        .filter(|l| l.starts_with("<circle") && l.contains("r=\"2.6\""))
        .map(|l| {
            let s = |k: &str| -> f64 {
                let s = &l[l.find(k).unwrap() + k.len()..];
                s[..s.find('"').unwrap()].parse().unwrap()
            };
            (s("cx=\""), s("cy=\""))
        })
        .collect();
    assert_eq!(circles.len(), 2 * bins.len(), "both halves (mirrored)");
    // The pole: where the spokes start.
    let spoke = svg
        .lines()
        .find(|l| l.starts_with("<line") && l.contains("#c4c4c4"))
        .unwrap();
    let attr = |l: &str, k: &str| -> f64 {
        let s = &l[l.find(k).unwrap() + k.len()..];
        s[..s.find('"').unwrap()].parse().unwrap()
    };
    let (px0, py0) = (attr(spoke, "x1=\""), attr(spoke, "y1=\""));
    // r = a cos θ: the circle through the pole centred a/2 above it.
    let (x1, y1) = circles[0];
    let a = ((x1 - px0).powi(2) + (y1 - py0).powi(2)).sqrt() / 2.5f64.to_radians().cos();
    assert!(
        a > 150.0 && a <= 230.0,
        "I₀ at {a} px of the 230 px outer ring"
    );
    for (x, y) in &circles[..bins.len()] {
        let d = ((x - px0).powi(2) + (y - (py0 - 0.5 * a)).powi(2)).sqrt();
        assert!(
            (d - 0.5 * a).abs() < 0.3,
            "marker ({x}, {y}) at {d} px from the centre, want {}",
            0.5 * a
        );
    }
    // The left half mirrors the right.
    for (r, l) in circles[..bins.len()].iter().zip(&circles[bins.len()..]) {
        assert!((r.0 - px0 + l.0 - px0).abs() < 0.15 && (r.1 - l.1).abs() < 0.02);
    }
    let (w, h, px) = raster(&svg);
    assert!(w > 2 * 230 && h > 230);
    assert!(
        px.chunks(3).any(|c| c[0] > 150 && c[1] < 80 && c[2] < 80),
        "the curve is drawn"
    );
    // Light beyond 90° switches on the full circle.
    let full = cosine_law(100.0, 90.0)
        .into_iter()
        .chain([AngularValue {
            theta_min_deg: 120.0,
            theta_max_deg: 125.0,
            value: 10.0,
            stderr: 1.0,
        }])
        .collect::<Vec<_>>();
    assert!(polar_intensity_plot("t", "I (cd)", ("C0", &full), None).full_circle);
}

#[test]
fn colour_over_angle_has_error_bars_and_a_cct_axis() {
    let du: Vec<AngularValue> = (0..12)
        .map(|k| AngularValue {
            theta_min_deg: 7.5 * k as f64,
            theta_max_deg: 7.5 * (k + 1) as f64,
            value: 0.001 * k as f64,
            stderr: 0.0004,
        })
        .collect();
    let cct: Vec<AngularValue> = du
        .iter()
        .map(|b| AngularValue {
            value: 5000.0 + 1e5 * b.value,
            stderr: 30.0,
            ..*b
        })
        .collect();
    let p = color_over_angle_plot(&du, Some(&cct));
    assert_eq!(p.x_range, Some((0.0, 90.0)));
    let svg = p.to_svg();
    // One error bar per point of each series.
    assert_eq!(svg.matches("h8M").count(), 24);
    assert!(svg.contains(">CCT (K)</text>") && svg.contains("Δu′v′"));
    let (w, h, px) = raster(&svg);
    assert_eq!((w as f64, h as f64), p.size());
    assert!(
        px.chunks(3)
            .any(|c| c[0] > 180 && c[1] > 80 && c[1] < 140 && c[2] < 40),
        "CCT drawn"
    );
}
