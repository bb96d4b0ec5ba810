//! The optimum of a design study over two parameters
//! (`analyze::fit::fit_channels_minimum_grid`, behind `stokes report` with
//! several `--param`) on synthetic channels with a known minimum: R, G, B
//! exact quadratics in (f, h) that are all 1 at (f*, h*) = (0.103, 0.262), so
//! d = |RGB − W|/W is 0 there and V-shaped around it. Checked: exact data
//! give x* to 10⁻⁶ of a grid step; with Gaussian noise of known σ the
//! delta-method standard error of each coordinate matches the spread of x*
//! over 150 noise draws (within 25 %: the SE of an SD from 150 draws is
//! ≈ 6 %, so this is about 4 of its SDs), the mean of x* is within 4 of its
//! standard errors of the truth, and the bootstrap agrees with the delta
//! method; a grid with 2 values of a parameter is refused; a minimum beyond
//! the study is flagged; with one parameter the grid fit is the 1-D fit.
//! Seeds shift with `STOKES_TEST_SEED_OFFSET`.

use analyze::fit::{fit_channels_minimum, fit_channels_minimum_grid, ChannelSample, GridSample};
use testkit::SplitMix64;

const TRUTH: [f64; 2] = [0.103, 0.262];
const STEP: [f64; 2] = [0.02, 0.05];
const NAMES: [&str; 3] = ["R", "G", "B"];

fn normal(r: &mut SplitMix64) -> f64 {
    (-2.0 * (1.0 - r.next_f64()).ln()).sqrt() * (std::f64::consts::TAU * r.next_f64()).cos()
}

fn rgb(x: &[f64], truth: [f64; 2]) -> [f64; 3] {
    let (a, b) = ((x[0] - truth[0]) / STEP[0], (x[1] - truth[1]) / STEP[1]);
    [
        1.0 - 0.3 * a + 0.1 * b + 0.03 * a * a,
        1.0 + 0.05 * a - 0.2 * b + 0.02 * a * b,
        1.0 + 0.2 * a + 0.15 * b + 0.01 * b * b,
    ]
}

/// A deviation from white of the same kind as `stokes analyze`'s d: the norm
/// of RGB − W relative to W, with W the mean of the channels here.
fn d(v: &[f64]) -> f64 {
    let w = (v[0] + v[1] + v[2]) / 3.0;
    v.iter().map(|c| (c - w).powi(2)).sum::<f64>().sqrt() / w
}

/// The grid f = 0.08, 0.10, 0.12 (× h = 0.2, 0.25, 0.3 for `n` = 3).
fn grid(nf: usize, nh: usize, f0: f64, h0: f64) -> Vec<[f64; 2]> {
    (0..nf)
        .flat_map(|i| (0..nh).map(move |j| [f0 + STEP[0] * i as f64, h0 + STEP[1] * j as f64]))
        .collect()
}

fn samples(
    points: &[[f64; 2]],
    truth: [f64; 2],
    sigma: f64,
    rng: &mut SplitMix64,
) -> Vec<GridSample> {
    points
        .iter()
        .map(|x| GridSample {
            x: x.to_vec(),
            values: rgb(x, truth)
                .iter()
                .map(|v| v + sigma * normal(rng))
                .collect(),
            sigmas: vec![sigma; 3],
        })
        .collect()
}

#[test]
fn exact_surfaces_give_the_known_minimum() {
    let mut rng = SplitMix64(1);
    for (nf, nh) in [(3, 3), (5, 5), (3, 4)] {
        let s = samples(&grid(nf, nh, 0.08, 0.2), TRUTH, 0.0, &mut rng);
        // σ = 0 everywhere: unweighted, σ from the residuals (which are 0).
        let o = fit_channels_minimum_grid(&s, &NAMES, &d, 2, 0, 1).unwrap();
        for i in 0..2 {
            assert!(
                (o.x_opt[i] - TRUTH[i]).abs() < 1e-6 * STEP[i],
                "{nf}×{nh}: {o:?}"
            );
        }
        assert!(o.inside && o.y_opt.abs() < 1e-6, "{o:?}");
        assert_eq!(o.method, "objective_of_channel_surfaces");
        assert_eq!(
            o.channels[0].terms,
            ["1", "t0", "t1", "t0*t0", "t0*t1", "t1*t1"]
        );
        assert_eq!(o.fit_x.len(), nf.min(5) * nh.min(5));
    }
}

#[test]
fn noisy_surfaces_have_honest_errors() {
    let sigma = 0.004;
    let points = grid(3, 3, 0.08, 0.2);
    let mut rng = SplitMix64(testkit::seed(4242));
    let mut xs = [Vec::new(), Vec::new()];
    let mut ses = [Vec::new(), Vec::new()];
    let reps = 150;
    for rep in 0..reps {
        let s = samples(&points, TRUTH, sigma, &mut rng);
        let o = fit_channels_minimum_grid(&s, &NAMES, &d, 2, if rep == 0 { 300 } else { 0 }, 5)
            .unwrap();
        if rep == 0 {
            for i in 0..2 {
                assert!(
                    (o.x_opt[i] - TRUTH[i]).abs() < 3.0 * o.x_opt_stderr[i],
                    "{o:?}"
                );
                assert!(
                    (o.x_opt_bootstrap_sd[i] / o.x_opt_stderr[i] - 1.0).abs() < 0.3,
                    "{o:?}"
                );
                assert!(o.x_opt_p16[i] < o.x_opt_p84[i]);
            }
            assert_eq!(o.dof, 3 * 3, "9 runs − 6 coefficients, 3 channels");
        }
        for i in 0..2 {
            xs[i].push(o.x_opt[i]);
            ses[i].push(o.x_opt_stderr[i]);
        }
    }
    for i in 0..2 {
        let n = reps as f64;
        let m = xs[i].iter().sum::<f64>() / n;
        let sd = (xs[i].iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let se = ses[i].iter().sum::<f64>() / n;
        assert!(
            (se / sd - 1.0).abs() < 0.25,
            "parameter {i}: delta SE {se} vs spread {sd}"
        );
        assert!(
            (m - TRUTH[i]).abs() < 4.0 * sd / n.sqrt(),
            "parameter {i}: mean x* {m} (sd {sd})"
        );
    }
}

#[test]
fn refuses_two_values_and_flags_a_minimum_beyond_the_study() {
    let mut rng = SplitMix64(2);
    let two = samples(&grid(2, 3, 0.08, 0.2), TRUTH, 0.004, &mut rng);
    let e = fit_channels_minimum_grid(&two, &NAMES, &d, 2, 0, 1).unwrap_err();
    assert!(e.to_string().contains("at least 3 values"), "{e}");
    // h* = 0.262 but the study stops at h = 0.20: x* sits on the box's face.
    let below = samples(&grid(3, 3, 0.08, 0.1), TRUTH, 0.0, &mut rng);
    let o = fit_channels_minimum_grid(&below, &NAMES, &d, 2, 0, 1).unwrap();
    assert!(!o.inside && (o.x_opt[1] - 0.2).abs() < 1e-9, "{o:?}");
}

#[test]
fn with_one_parameter_it_is_the_one_parameter_fit() {
    let mut rng = SplitMix64(3);
    let xs: Vec<f64> = (0..9).map(|i| 0.04 + 0.02 * i as f64).collect();
    let one: Vec<ChannelSample> = xs
        .iter()
        .map(|&x| ChannelSample {
            x,
            values: rgb(&[x, TRUTH[1]], TRUTH)
                .iter()
                .map(|v| v + 0.004 * normal(&mut rng))
                .collect(),
            sigmas: vec![0.004; 3],
        })
        .collect();
    let a = fit_channels_minimum(&one, &NAMES, &d, 2, 0, 1).unwrap();
    let grid: Vec<GridSample> = one
        .iter()
        .map(|s| GridSample {
            x: vec![s.x],
            values: s.values.clone(),
            sigmas: s.sigmas.clone(),
        })
        .collect();
    let b = fit_channels_minimum_grid(&grid, &NAMES, &d, 2, 0, 1).unwrap();
    assert!(
        (a.x_opt - b.x_opt[0]).abs() < 1e-7,
        "{} vs {}",
        a.x_opt,
        b.x_opt[0]
    );
    assert!((a.x_opt_stderr / b.x_opt_stderr[0] - 1.0).abs() < 1e-3);
    assert_eq!(a.fit_x, b.fit_x.iter().map(|x| x[0]).collect::<Vec<_>>());
}
