//! Standard errors of the spot figures (`spot.*`) and of the polar-angle
//! table (`angular.csv`) from a tally's spot blocks (section `SPOTBLKS`,
//! [`tally::spot_blocks`]), by the **delete-one-block jackknife**
//! ([`Groups::jackknife_stderrs`]).
//!
//! A block g holds the photons n_g of its batches (batch b is in block
//! b mod B), their image channel (luminance per pixel, any scale) and their
//! angular projections (photons, W, X, Y, Z per polar bin). The blocks are
//! independent (disjoint batches of independent random streams). A figure f
//! is computed from the mean s̄_(g) = (Σ S − S_g)/(N − n_g) of all blocks but
//! g, and Var f ≈ (B − 1)/B · Σ_g (f(s̄_(g)) − f̄)² (Efron & Tibshirani,
//! *An Introduction to the Bootstrap*, §11.2).
//!
//! Why the jackknife and not the delta method used for the spectra: the
//! half-maximum region (area, squareness, peak/mean) is a threshold on the
//! smoothed image, a step function of every pixel at fine scale, so
//! infinitesimal central differences see its jumps (or nothing); leaving a
//! whole block out moves it by a whole block's weight, as the sampling
//! noise does. For the linear figures (power per bin) and equal blocks it
//! is exactly batch means, and for the smooth ones (chromaticity, rms
//! radius) it agrees with the delta method to first order, so one mechanism
//! serves every figure of the spot and the table.

use tally::{from_fixed, SpotBlocks, Tally, TallyHeader};

use crate::farfield::{cct_duv, chroma};
use crate::image::{spot_shape_of_luminance, TopImage};
use crate::stats::Groups;
use crate::AnalyzeError;

/// The values of an `angular.csv` row that get a standard error, in
/// column order (each with a `<name>_stderr` column).
pub const ANGULAR_VALUES: [&str; 8] = [
    "power_w",
    "x",
    "y",
    "u_prime",
    "v_prime",
    "cct_k",
    "duv",
    "delta_uv_prime",
];

/// The projections stokes keeps per polar bin (those of the far-field:
/// photons, W, X, Y, Z) and the image channel (Y, index 3): the weights a
/// trace gives [`SpotBlocks::new`].
pub fn projection_weights(h: &TallyHeader) -> Result<(Vec<Vec<f64>>, usize), AnalyzeError> {
    Ok((crate::farfield::projection_weights(h)?, 3))
}

/// The standard errors of the spot figures and the angular table.
#[derive(Debug, Clone)]
pub struct SpotAngularErrors {
    /// Blocks with photons (the jackknife's B).
    pub blocks: usize,
    /// Of [`crate::image::SPOT_VALUES`], in order.
    pub spot: [f64; 8],
    /// Per polar bin, of [`ANGULAR_VALUES`], in order.
    pub angular: Vec<[f64; 8]>,
}

/// The errors from the `SPOTBLKS` section of `tally` (None without one, or
/// with fewer than two blocks holding photons). `image` gives the pixel
/// grid of the spot figures.
pub fn spot_angular_errors(
    tally: &Tally,
    image: &TopImage,
) -> Result<Option<SpotAngularErrors>, AnalyzeError> {
    let Some(sb) = &tally.sections.spot_blocks else {
        return Ok(None);
    };
    let bad = |m: &str| AnalyzeError::BadTally(format!("spot blocks: {m}"));
    if sb.projections() != 5 || sb.image_projection != 3 {
        return Err(bad("they do not hold stokes' five projections"));
    }
    if sb.pixels != image.pixels || sb.angle_bins != tally.header.layout.angle_bins {
        return Err(bad("their image or angle bins are not the tally's"));
    }
    if sb.photons.iter().sum::<u64>() != tally.totals.photons
        || sb.batches.iter().sum::<u64>() != tally.batches.len() as u64
    {
        return Err(bad(
            "their photons or batches are not the tally's (a damaged or edited file)",
        ));
    }
    let groups = block_groups(sb);
    if groups.len() < 2 {
        return Ok(None);
    }
    let p2 = sb.pixels * sb.pixels;
    let a = sb.angle_bins;
    let spot = groups.jackknife_stderrs(8, |s, out| {
        out.copy_from_slice(&spot_shape_of_luminance(image, &s[..p2]).values())
    });
    let ang = groups.jackknife_stderrs(a * 8, |s, out| angular_values(&s[p2..], a, out));
    Ok(Some(SpotAngularErrors {
        blocks: groups.len(),
        spot: spot.try_into().expect("8 spot figures"),
        angular: ang
            .chunks_exact(8)
            .map(|c| c.try_into().expect("8 values"))
            .collect(),
    }))
}

/// The blocks holding photons as jackknife groups: per block its photons
/// and `[image channel (P²) | angular projections (A·Q)]` in value units.
fn block_groups(sb: &SpotBlocks) -> Groups {
    let ui = sb.scales[sb.image_projection];
    let q = sb.projections();
    let mut g = Groups {
        photons: Vec::new(),
        sums: Vec::new(),
    };
    for b in (0..sb.blocks).filter(|&b| sb.photons[b] > 0) {
        let mut v: Vec<f64> = sb
            .block_image(b)
            .iter()
            .map(|&x| from_fixed(x) * ui)
            .collect();
        v.extend(
            sb.block_angular(b)
                .iter()
                .enumerate()
                .map(|(i, &x)| from_fixed(x) * sb.scales[i % q]),
        );
        g.photons.push(sb.photons[b] as f64);
        g.sums.push(v);
    }
    g
}

/// The [`ANGULAR_VALUES`] of every polar bin from the mean projections per
/// launched photon `s` (`A · 5`, index `a · 5 + q`: photons, W, X, Y, Z),
/// as `metrics::analyze` computes the table from the totals: Δu′v′ from
/// the colour of all light into the bins below 90°.
fn angular_values(s: &[f64], a: usize, out: &mut [f64]) {
    let mut fwd = [0.0; 3];
    for ai in (0..a).filter(|&ai| (ai + 1) as f64 * 180.0 / a as f64 <= 90.0 + 1e-9) {
        for c in 0..3 {
            fwd[c] += s[ai * 5 + 2 + c];
        }
    }
    let f = chroma(fwd[0], fwd[1], fwd[2]);
    for ai in 0..a {
        let o = &s[ai * 5..(ai + 1) * 5];
        let c = chroma(o[2], o[3], o[4]);
        let (cct, duv) = cct_duv(c[2], c[3]);
        let du = ((c[2] - f[2]).powi(2) + (c[3] - f[3]).powi(2)).sqrt();
        out[ai * 8..(ai + 1) * 8].copy_from_slice(&[o[1], c[0], c[1], c[2], c[3], cct, duv, du]);
    }
}
