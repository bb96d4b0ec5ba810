//! `report.html`: the report as one self-contained page — CSS inline, every
//! image a `data:` URI, no scripts, no network — that opens in any browser
//! from the file.

use base64::Engine;

use super::super::plot::font::escape;
use super::figures::{fmt_short, param_short};
use super::runs::RunData;
use super::{Measured, CENTER_B, CENTER_D, CENTER_G, CENTER_R, TOP_CCT, TOP_DUV, TOP_FLUX};
use crate::numfmt;

/// What the page shows.
pub(super) struct Page<'a> {
    pub params: &'a [&'a str],
    pub runs: &'a [RunData],
    /// Multiplies the first parameter for display (100: a volume fraction in %).
    pub x_scale: f64,
    /// The optimum's lines, as in the table on stdout.
    pub summary: &'a str,
    /// (file stem, caption, PNG bytes) of every plot.
    pub figures: &'a [(String, String, Vec<u8>)],
    pub montage: Option<&'a [u8]>,
    /// The run whose far field is plotted, if any.
    pub far_field_run: Option<&'a str>,
}

/// The table's measured columns: header, unit, value.
const COLUMNS: [(&str, &str, Measured); 7] = [
    ("R", "W/mm² per W", CENTER_R),
    ("G", "W/mm² per W", CENTER_G),
    ("B", "W/mm² per W", CENTER_B),
    ("d", "–", CENTER_D),
    ("CCT", "K", TOP_CCT),
    ("Duv", "–", TOP_DUV),
    ("flux", "lm", TOP_FLUX),
];

const STYLE: &str = "
body { font-family: 'DejaVu Sans', 'Helvetica Neue', Arial, sans-serif; color: #1d1d1f;
       background: #fafafa; margin: 0; line-height: 1.45; }
main { max-width: 1180px; margin: 0 auto; padding: 24px 28px 48px; }
h1 { font-size: 26px; margin: 8px 0 4px; }
h2 { font-size: 19px; margin: 32px 0 10px; border-bottom: 1px solid #ddd; padding-bottom: 4px; }
.meta { color: #555; margin: 0 0 8px; }
.optimum { background: #fff6e6; border-left: 5px solid #e67800; padding: 12px 16px;
           margin: 12px 0; white-space: pre-wrap; }
table { border-collapse: collapse; background: white; font-size: 14px; }
th, td { padding: 5px 10px; border-bottom: 1px solid #e5e5e5; text-align: right;
         white-space: nowrap; font-variant-numeric: tabular-nums; }
th { background: #2b4a6f; color: white; font-weight: 600; }
tr.units th { background: #e9eef5; color: #2b4a6f; font-weight: normal; font-size: 12px; }
td.name, th.name { text-align: left; }
tr.best td { background: #fff1d6; font-weight: 600; }
.se { color: #777; font-size: 12px; }
.note { color: #555; font-size: 13px; max-width: 900px; }
figure { display: inline-block; vertical-align: top; background: white; margin: 0 16px 18px 0;
         padding: 10px; border: 1px solid #e3e3e3; border-radius: 4px; }
figure img { display: block; max-width: 100%; height: auto; }
figcaption { color: #444; font-size: 13px; margin-top: 6px; }
";

fn data_uri(png: &[u8]) -> String {
    format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(png)
    )
}

/// A PNG's size from its IHDR chunk.
fn png_size(png: &[u8]) -> (u32, u32) {
    let be = |i: usize| {
        png.get(i..i + 4)
            .map_or(0, |b| u32::from_be_bytes([b[0], b[1], b[2], b[3]]))
    };
    (be(16), be(20))
}

/// An `<img>` of a PNG drawn at `density` device pixels per CSS pixel.
fn img(id: &str, alt: &str, png: &[u8], density: u32) -> String {
    let (w, h) = png_size(png);
    format!(
        "<img id=\"{id}\" alt=\"{}\" width=\"{}\" height=\"{}\" src=\"{}\">",
        escape(alt),
        w / density,
        h / density,
        data_uri(png)
    )
}

/// The page's HTML text.
pub(super) fn page(p: &Page) -> String {
    let runs = p.runs;
    let scene = runs.first().map_or("", |r| r.metrics.scene.as_str());
    let mode = runs.first().map_or("", |r| r.metrics.mode.as_str());
    let photons: Vec<u64> = runs.iter().map(|r| r.metrics.photons).collect();
    let photons_text = match (photons.iter().min(), photons.iter().max()) {
        (Some(a), Some(b)) if a == b => format!("{} photons each", numfmt::si3(*a as f64)),
        (Some(a), Some(b)) => format!(
            "{} … {} photons",
            numfmt::si3(*a as f64),
            numfmt::si3(*b as f64)
        ),
        _ => String::new(),
    };
    let best = runs
        .iter()
        .filter(|r| r.metrics.center.d.is_finite())
        .min_by(|a, b| a.metrics.center.d.total_cmp(&b.metrics.center.d))
        .map(|r| r.name.as_str());
    let mut h = String::new();
    h += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
    h += &format!(
        "<title>stokes report — {}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<main>\n",
        escape(scene)
    );
    h += &format!("<h1>stokes report: {}</h1>\n", escape(scene));
    h += &format!(
        "<p class=\"meta\">{} runs over {}, {mode} mode, {photons_text}.</p>\n",
        runs.len(),
        p.params
            .iter()
            .map(|k| format!("<code>{}</code>", escape(k)))
            .collect::<Vec<_>>()
            .join(", "),
    );
    h += "<h2 id=\"optimum\">Optimum</h2>\n";
    h += &format!(
        "<div class=\"optimum\">{}</div>\n",
        escape(p.summary.trim_end())
    );

    // the sweep table
    h += "<h2>Runs</h2>\n<table id=\"sweep\">\n<thead>\n<tr><th class=\"name\">run</th>";
    for k in p.params {
        h += &format!("<th>{}</th>", escape(param_short(k)));
    }
    for (name, _, _) in COLUMNS {
        h += &format!("<th>{name}</th>");
    }
    h += "</tr>\n<tr class=\"units\"><th class=\"name\"></th>";
    for (i, _) in p.params.iter().enumerate() {
        let unit = if i == 0 && p.x_scale == 100.0 {
            "%"
        } else {
            ""
        };
        h += &format!("<th>{unit}</th>");
    }
    for (_, unit, _) in COLUMNS {
        h += &format!("<th>{unit}</th>");
    }
    h += "</tr>\n</thead>\n<tbody>\n";
    for r in runs {
        let class = if Some(r.name.as_str()) == best {
            "run best"
        } else {
            "run"
        };
        h += &format!(
            "<tr class=\"{class}\"><td class=\"name\">{}</td>",
            escape(&r.name)
        );
        for (i, x) in r.xs.iter().enumerate() {
            let scale = if i == 0 { p.x_scale } else { 1.0 };
            h += &format!("<td>{}</td>", fmt_short(x * scale));
        }
        for (_, _, value) in COLUMNS {
            let (v, se) = value(&r.metrics);
            let se_text = numfmt::error(se);
            h += &format!("<td>{}", numfmt::value_to_error(v, se));
            if v.is_finite() && se_text != "-" {
                h += &format!(" <span class=\"se\">± {se_text}</span>");
            }
            h += "</td>";
        }
        h += "</tr>\n";
    }
    h += "</tbody>\n</table>\n";
    h += "<p class=\"note\">Every value is rounded to its standard error (batch means). \
          R, G, B: linear sRGB of the central zone's mean exitance per watt of source power; \
          d: deviation from white; CCT, Duv and luminous flux: all light leaving the top face. \
          The highlighted row is the run with the smallest d. \
          The numbers are also in <code>sweep.csv</code> and <code>optimum.json</code> beside this page.</p>\n";

    h += "<h2>Plots</h2>\n";
    for (name, caption, png) in p.figures {
        h += &format!(
            "<figure>{}<figcaption>{} (<code>{name}.svg</code>)</figcaption></figure>\n",
            img(&format!("fig-{name}"), caption, png, 2),
            escape(caption)
        );
    }
    if let Some(run) = p.far_field_run {
        h += &format!(
            "<p class=\"note\">The far-field plots are of run {}, the run nearest the optimum.</p>\n",
            escape(run)
        );
    }
    if let Some(png) = p.montage {
        h += "<h2>Top-face images</h2>\n<figure>";
        h += &img("fig-montage", "top-face images of every run", png, 1);
        h += "<figcaption>Top row: each image normalised to its own maximum; bottom row: all on one \
              absolute scale (<code>montage.png</code>).</figcaption></figure>\n";
    }
    h += "</main>\n</body>\n</html>\n";
    h
}
