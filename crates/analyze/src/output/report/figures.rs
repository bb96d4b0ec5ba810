//! The report's figures: the sweep plots, the chromaticity diagram, the
//! montage and the far-field plots of the run nearest the optimum. Every
//! figure is an SVG document; its PNG is that SVG rendered by resvg.

use super::super::plot::polar::{color_over_angle_plot, polar_intensity_plot, PolarPlot};
use super::super::plot::{font, palette, svg_open, svg_text, Plot, Series, Style, TEXT_PX};
use super::runs::{FarField, RunData};
use super::{Measured, CENTER_B, CENTER_D, CENTER_G, CENTER_R};
use crate::cie;
use crate::fit::Optimum;
use crate::numfmt;
use crate::AnalyzeError;

/// A figure of the report.
pub(super) enum Figure {
    Plot(Plot),
    Polar(PolarPlot),
}

impl Figure {
    pub(super) fn to_svg(&self) -> String {
        match self {
            Figure::Plot(p) => p.to_svg(),
            Figure::Polar(p) => p.to_svg(),
        }
    }
    pub(super) fn caption(&self) -> String {
        match self {
            Figure::Plot(p) => p.title.clone(),
            Figure::Polar(p) => p.title.clone(),
        }
    }
}

/// A run's name in legends: its parameter value for a sweep, its
/// directory name in a design study.
pub(super) fn run_label(r: &RunData, study: bool, x_scale: f64) -> String {
    if !study && r.x.is_finite() {
        fmt_short(r.x * x_scale)
    } else {
        r.name.clone()
    }
}

/// `rgbd` (or `d` for a study), `spectra`, `angular`, `chromaticity`.
pub(super) fn sweep_plots(
    runs: &[RunData],
    params: &[&str],
    optimum: &Result<Optimum, String>,
    x_label: &str,
    x_scale: f64,
) -> Vec<(&'static str, Figure)> {
    let study = params.len() > 1;
    let label = |r: &RunData| run_label(r, study, x_scale);
    let mut plots = Vec::new();
    if study {
        plots.push((
            "d",
            Figure::Plot(study_plot(runs, params, x_label, x_scale)),
        ));
    } else {
        plots.push((
            "rgbd",
            Figure::Plot(rgbd_plot(runs, optimum, x_label, x_scale)),
        ));
    }
    // One line per run, coloured in parameter order.
    let per_run = |style: Style, points: &dyn Fn(&RunData) -> Vec<(f64, f64, Option<f64>)>| {
        runs.iter()
            .enumerate()
            .map(|(i, r)| Series::new(label(r), palette(i, runs.len()), style, points(r)))
            .collect::<Vec<_>>()
    };
    let mut spectra = Plot::new(
        "top-face spectra",
        "wavelength (nm)",
        "photons per nm per launched photon",
    );
    spectra.series = per_run(Style::Line, &|r| {
        r.spectrum.iter().map(|&(l, v)| (l, v, None)).collect()
    });
    plots.push(("spectra", Figure::Plot(spectra)));
    let mut angular = Plot::new(
        "CCT over angle (light escaping into θ < 90°)",
        "polar angle θ from the package axis (°)",
        "correlated colour temperature (K)",
    );
    angular.series = per_run(Style::LineMarkers, &|r| {
        r.angular
            .iter()
            .filter(|a| a.0 < 90.0 && a.2 > 0.0)
            .map(|&(t, c, _, e)| (t, c, (e.is_finite() && e > 0.0).then_some(e)))
            .collect()
    });
    angular.x_range = Some((0.0, 90.0));
    plots.push(("angular", Figure::Plot(angular)));
    plots.push((
        "chromaticity",
        Figure::Plot(chromaticity_plot(runs, &label)),
    ));
    plots
}

/// R, G, B (relative to the largest W) and d against the parameter with
/// ±1 SE, d of the R, G, B fits and the optimum.
fn rgbd_plot(
    runs: &[RunData],
    optimum: &Result<Optimum, String>,
    x_label: &str,
    x_scale: f64,
) -> Plot {
    let series_of = |value: Measured, name: &str, color: [u8; 3], scale: f64| {
        Series::new(
            name,
            color,
            Style::LineMarkers,
            runs.iter()
                .map(|r| {
                    let (v, se) = value(&r.metrics);
                    (r.x * x_scale, v * scale, Some(se * scale))
                })
                .collect(),
        )
    };
    let wmax = runs
        .iter()
        .map(|r| r.metrics.center.W)
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let rgb_scale = if wmax > 0.0 { 1.0 / wmax } else { 1.0 };
    let mut rgbd = Plot::new(
        "central zone: R, G, B and the deviation from white d",
        x_label,
        "R, G, B relative to the largest W;  d (dimensionless)",
    );
    rgbd.series = vec![
        series_of(CENTER_R, "R", [220, 30, 30], rgb_scale),
        series_of(CENTER_G, "G", [30, 150, 30], rgb_scale),
        series_of(CENTER_B, "B", [30, 60, 220], rgb_scale),
        series_of(CENTER_D, "d ± 1 SE", [0, 0, 0], 1.0),
    ];
    if let Ok(o) = optimum {
        rgbd.series.push(Series::new(
            "d of the R, G, B fits",
            [120, 120, 120],
            Style::Dashed,
            o.curve
                .iter()
                .map(|p| (p[0] * x_scale, p[1], None))
                .collect(),
        ));
        rgbd.series.push(Series::new(
            format!(
                "optimum {}{}, d = {}",
                numfmt::pm(o.x_opt * x_scale, o.x_opt_stderr * x_scale),
                if x_scale == 100.0 { " %" } else { "" },
                numfmt::pm(o.y_opt, o.y_opt_stderr)
            ),
            [230, 120, 0],
            Style::Markers,
            vec![(o.x_opt * x_scale, o.y_opt, Some(o.y_opt_stderr))],
        ));
    }
    rgbd
}

/// The polar intensity plot (`polar`) and the colour-over-angle plot
/// (`color_over_angle`) of one run's far field, those whose files it has.
pub(super) fn far_field_figures(r: &RunData, f: &FarField) -> Vec<(&'static str, Figure)> {
    let mut out = Vec::new();
    if !f.intensity_right.is_empty() {
        let title = format!("luminous intensity of run {}", r.name);
        let left = (!f.intensity_left.is_empty())
            .then_some(("C180 half-plane (φ 90…270°)", f.intensity_left.as_slice()));
        out.push((
            "polar",
            Figure::Polar(polar_intensity_plot(
                &title,
                "intensity (cd)",
                ("C0 half-plane (φ −90…90°)", &f.intensity_right),
                left,
            )),
        ));
    }
    if !f.delta_uv.is_empty() {
        let mut p = color_over_angle_plot(
            &f.delta_uv,
            (!f.cct_k.is_empty()).then_some(f.cct_k.as_slice()),
        );
        p.title = format!("colour over angle of run {}", r.name);
        out.push(("color_over_angle", Figure::Plot(p)));
    }
    out
}

/// d against the first parameter, one line per combination of the others.
fn study_plot(runs: &[RunData], params: &[&str], x_label: &str, x_scale: f64) -> Plot {
    let mut groups: Vec<(Vec<f64>, Vec<(f64, f64, Option<f64>)>)> = Vec::new();
    for r in runs {
        let rest = r.xs[1..].to_vec();
        let point = (
            r.x * x_scale,
            r.metrics.center.d,
            Some(r.metrics.center.d_stderr),
        );
        match groups.iter_mut().find(|g| g.0 == rest) {
            Some(g) => g.1.push(point),
            None => groups.push((rest, vec![point])),
        }
    }
    let n = groups.len();
    let mut p = Plot::new(
        "central zone: d over the study",
        x_label,
        "d, deviation from white (dimensionless)",
    );
    p.series = groups
        .into_iter()
        .enumerate()
        .map(|(i, (rest, points))| {
            Series::new(
                params[1..]
                    .iter()
                    .zip(&rest)
                    .map(|(p, v)| format!("{} = {}", param_short(p), fmt_short(*v)))
                    .collect::<Vec<_>>()
                    .join(", "),
                palette(i, n),
                Style::LineMarkers,
                points,
            )
        })
        .collect();
    p
}

pub(super) fn fmt_short(v: f64) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

pub(super) fn param_short(p: &str) -> &str {
    if p == "volume_fraction" {
        "volume fraction"
    } else {
        p.rsplit('.').next().unwrap_or(p)
    }
}

fn chromaticity_plot(runs: &[RunData], label: &dyn Fn(&RunData) -> String) -> Plot {
    let grid = spectra::WavelengthGrid::uniform(380.0, 780.0, 1.0).expect("static grid");
    let col = cie::Colorimetry::new(&grid);
    let mut e = vec![0.0; grid.len()];
    let mut locus = Vec::new();
    for i in 0..grid.len() {
        e[i] = 1.0;
        let (u, v) = col.xyz(&e).uv_prime();
        e[i] = 0.0;
        if u.is_finite() && v.is_finite() {
            locus.push((u, v, None));
        }
    }
    if let Some(&first) = locus.first() {
        locus.push(first); // the line of purples
    }
    let planck: Vec<_> = (0..=60)
        .map(|i| 1000.0 * (20.0f64).powf(i as f64 / 60.0))
        .map(|t| {
            let (u, v) = cie::planck_uv_prime(t);
            (u, v, None)
        })
        .collect();
    let n = runs.len();
    let mut p = Plot::new(
        "top-face chromaticity, CIE 1976 u′v′",
        "u′ (dimensionless)",
        "v′ (dimensionless)",
    );
    p.series = vec![
        Series::new("spectral locus", [90, 90, 90], Style::Line, locus),
        Series::new(
            "Planckian locus 1000–20000 K",
            [200, 120, 0],
            Style::Line,
            planck,
        ),
    ];
    for (i, r) in runs.iter().enumerate() {
        let (u, v) = (r.metrics.top.u_prime, r.metrics.top.v_prime);
        p.series.push(Series::new(
            label(r),
            palette(i, n),
            Style::Markers,
            vec![(u, v, None)],
        ));
    }
    p.x_range = Some((0.0, 0.65));
    p.y_range = Some((0.0, 0.6));
    p.equal_aspect = true;
    p
}

/// The montage as PNG bytes: two rows of tiles, each image normalised to
/// its own maximum, then all on one absolute scale; the tiles are the
/// images' pixels, the labels an SVG overlay rendered by resvg onto them.
pub(super) fn montage(
    runs: &[RunData],
    label: &dyn Fn(&RunData) -> String,
    label_name: &str,
) -> Result<Option<Vec<u8>>, AnalyzeError> {
    let imgs: Vec<(&RunData, usize, &Vec<[f64; 3]>)> = runs
        .iter()
        .filter_map(|r| r.image.as_ref().map(|(p, px)| (r, *p, px)))
        .collect();
    if imgs.is_empty() {
        return Ok(None);
    }
    let tile = 128usize;
    let gap = 10usize;
    let widest = imgs
        .iter()
        .map(|(r, _, _)| font::text_width(&label(r), TEXT_PX))
        .fold(0.0, f64::max);
    let slot = tile.max(widest.ceil() as usize + 8);
    let head = 24usize;
    let foot = 22usize;
    let headings = [
        format!("each normalised to its own maximum; under each image: {label_name}"),
        "all on one absolute scale (the brightest pixel of all runs)".to_string(),
    ];
    let heading_w = headings
        .iter()
        .map(|h| font::text_width(h, TEXT_PX))
        .fold(0.0, f64::max)
        .ceil() as usize;
    let w = (imgs.len() * (slot + gap) + gap).max(heading_w + 2 * gap);
    let row_h = head + tile + foot;
    let h = 2 * row_h + gap;
    let mut base = vec![32u8; w * h * 3];
    let global = imgs
        .iter()
        .flat_map(|(_, _, px)| px.iter().flat_map(|c| c.iter().cloned()))
        .fold(0.0, f64::max);
    let mut svg = svg_open(w as f64, h as f64)
        .replace("<rect width=\"100%\" height=\"100%\" fill=\"white\"/>", "");
    svg = svg.replace("font-size", "fill=\"#e6e6e6\" font-size");
    for (row, heading) in headings.iter().enumerate() {
        let y = (row * row_h) as f64 + 0.5 * head as f64 + 0.36 * TEXT_PX + 2.0;
        svg += &svg_text(gap as f64, y, "start", TEXT_PX, "", heading);
    }
    for (i, (r, p, px)) in imgs.iter().enumerate() {
        let x0 = gap + i * (slot + gap) + (slot - tile) / 2;
        for (row, scale) in [(0usize, None), (1usize, Some(global))] {
            let rgb8 = super::super::png::srgb8_normalised(px, *p, scale);
            let y0 = row * row_h + head;
            for ty in 0..tile {
                for tx in 0..tile {
                    let (sx, sy) = (tx * p / tile, ty * p / tile);
                    let si = (sy * p + sx) * 3;
                    let di = ((y0 + ty) * w + x0 + tx) * 3;
                    base[di..di + 3].copy_from_slice(&rgb8[si..si + 3]);
                }
            }
            svg += &svg_text(
                (x0 + tile / 2) as f64,
                (y0 + tile) as f64 + 4.0 + TEXT_PX,
                "middle",
                TEXT_PX,
                "",
                &label(r),
            );
        }
    }
    svg += "</svg>\n";
    let (w, h, rgb) = font::rasterise(&svg, 1.0, Some(&base))?;
    super::super::png::png_bytes(&rgb, w, h).map(Some)
}
