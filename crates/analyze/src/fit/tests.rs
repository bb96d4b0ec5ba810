use super::*;

/// d(f) = 0.05 + 40 (f − 0.118)² sampled at 0, 0.02 … 0.20 with noise of
/// known σ: the fitted optimum lies within 3 of its own standard errors
/// of 0.118, and over many noise draws the delta-method SE matches the
/// spread of x*.
#[test]
fn recovers_a_known_minimum_with_honest_errors() {
    let truth = 0.118;
    let sigma = 0.004;
    let mut rng = Normal(99);
    let mut xs = Vec::new();
    let mut ses = Vec::new();
    for rep in 0..400 {
        let pts: Vec<Point> = (0..=10)
            .map(|i| {
                let x = 0.02 * i as f64;
                Point {
                    x,
                    y: 0.05 + 40.0 * (x - truth).powi(2) + sigma * rng.z(),
                    sigma,
                }
            })
            .collect();
        let o = fit_minimum(&pts, 2, if rep == 0 { 500 } else { 0 }, 7).unwrap();
        if rep == 0 {
            assert!((o.x_opt - truth).abs() < 3.0 * o.x_opt_stderr, "{o:?}");
            assert!(o.inside && o.fit_x.len() == 5 && o.dof == 2);
            assert!(
                (o.x_opt_bootstrap_sd / o.x_opt_stderr - 1.0).abs() < 0.3,
                "{o:?}"
            );
            assert!(o.x_opt_p16 < o.x_opt && o.x_opt < o.x_opt_p84);
        }
        xs.push(o.x_opt);
        ses.push(o.x_opt_stderr);
    }
    let m = xs.iter().sum::<f64>() / xs.len() as f64;
    let sd = (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64).sqrt();
    let se = ses.iter().sum::<f64>() / ses.len() as f64;
    assert!((se / sd - 1.0).abs() < 0.15, "delta SE {se} vs spread {sd}");
    assert!((m - truth).abs() < 4.0 * sd / 20.0, "mean x* {m}");
}

#[test]
fn exact_parabola_and_refusals() {
    let pts: Vec<Point> = [0.0, 1.0, 2.0, 3.0, 4.0]
        .iter()
        .map(|&x| Point {
            x,
            y: (x - 2.7f64).powi(2),
            sigma: 0.0,
        })
        .collect();
    let o = fit_minimum(&pts, 2, 0, 1).unwrap();
    assert!((o.x_opt - 2.7).abs() < 1e-9, "{o:?}");
    let down: Vec<Point> = [0.0, 1.0, 2.0, 3.0]
        .iter()
        .map(|&x| Point {
            x,
            y: -(x * x),
            sigma: 0.1,
        })
        .collect();
    assert!(fit_minimum(&down, 2, 0, 1).is_err());
    assert!(fit_minimum(&pts[..2], 2, 0, 1).is_err());
    // One nearly exact point (σ → 0, e.g. the bare die) must not break the fit.
    let mixed: Vec<Point> = [0.0, 0.1, 0.2]
        .iter()
        .zip([1e-12, 0.01, 0.01])
        .map(|(&x, s)| Point {
            x,
            y: 1.0 - 8.0 * x + 25.0 * x * x,
            sigma: s,
        })
        .collect();
    let o = fit_minimum(&mixed, 2, 0, 1).unwrap();
    assert!((o.x_opt - 0.16).abs() < 1e-5, "{o:?}");
    assert!(o.inside);
}

/// A V-shaped minimum on a coarse grid: the parabola is the wrong model,
/// χ²/dof is large, and the stated error must then cover the model error
/// (the offset of the fitted vertex from the true minimum).
#[test]
fn a_poor_fit_states_an_error_that_covers_its_model_error() {
    let truth = 0.1247;
    let pts: Vec<Point> = (2..=10)
        .map(|i| {
            let x = 0.02 * i as f64;
            Point {
                x,
                y: 0.23 + 5.0 * (x - truth).abs(),
                sigma: 0.002,
            }
        })
        .collect();
    let o = fit_minimum(&pts, 2, 0, 1).unwrap();
    assert!(o.chi2 / o.dof as f64 > BIRGE_THRESHOLD, "{o:?}");
    assert!((o.x_opt - truth).abs() < 3.0 * o.x_opt_stderr, "{o:?}");
}

/// R, G, B linear in x and equal at x₀ = 0.1247: d = |RGB − W|/W is an
/// asymmetric V with its minimum (d = 0) at x₀. On a 0.02 grid the
/// parabola through d misses x₀; d of the fitted channels finds it, and
/// with noise its delta-method error matches the spread over draws.
#[test]
fn the_minimum_of_a_v_shaped_d_from_smooth_channels() {
    let x0 = 0.1247;
    let slopes = [-8.0, -1.0, 2.0];
    let rgb = |x: f64| slopes.map(|s| 1.0 + s * (x - x0));
    let d = |v: &[f64]| crate::cie::deviation_from_white([v[0], v[1], v[2]]);
    let grid: Vec<f64> = (2..=10).map(|i| 0.02 * i as f64).collect();
    let exact: Vec<ChannelSample> = grid
        .iter()
        .map(|&x| ChannelSample {
            x,
            values: rgb(x).to_vec(),
            sigmas: vec![0.004; 3],
        })
        .collect();
    let o = fit_channels_minimum(&exact, &["R", "G", "B"], &d, 2, 0, 1).unwrap();
    assert!((o.x_opt - x0).abs() < 1e-6, "{o:?}");
    assert!(o.inside && o.y_opt.abs() < 1e-6 && o.dof == 6, "{o:?}");
    assert_eq!(o.method, "objective_of_channel_fits");
    // The parabola through d on the same points is biased by more than
    // its own stated error would allow at this noise level.
    let through_d: Vec<Point> = exact
        .iter()
        .map(|s| Point {
            x: s.x,
            y: d(&s.values),
            sigma: 0.004,
        })
        .collect();
    let p = fit_minimum(&through_d, 2, 0, 1).unwrap();
    assert!(
        (p.x_opt - x0).abs() > 2e-3,
        "parabola {} ± {} vs {x0}",
        p.x_opt,
        p.x_opt_stderr
    );

    let sigma = 0.004;
    let mut rng = Normal(11);
    let (mut xs, mut ses) = (Vec::new(), Vec::new());
    for rep in 0..200 {
        let noisy: Vec<ChannelSample> = grid
            .iter()
            .map(|&x| ChannelSample {
                x,
                values: rgb(x).iter().map(|v| v + sigma * rng.z()).collect(),
                sigmas: vec![sigma; 3],
            })
            .collect();
        let o = fit_channels_minimum(
            &noisy,
            &["R", "G", "B"],
            &d,
            2,
            if rep == 0 { 300 } else { 0 },
            5,
        )
        .unwrap();
        if rep == 0 {
            assert!((o.x_opt - x0).abs() < 3.0 * o.x_opt_stderr, "{o:?}");
            assert!(
                (o.x_opt_bootstrap_sd / o.x_opt_stderr - 1.0).abs() < 0.3,
                "{o:?}"
            );
        }
        xs.push(o.x_opt);
        ses.push(o.x_opt_stderr);
    }
    let m = xs.iter().sum::<f64>() / xs.len() as f64;
    let sd = (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64).sqrt();
    let se = ses.iter().sum::<f64>() / ses.len() as f64;
    assert!((se / sd - 1.0).abs() < 0.2, "delta SE {se} vs spread {sd}");
    assert!(
        (m - x0).abs() < 4.0 * sd / (xs.len() as f64).sqrt(),
        "mean x* {m} vs {x0} (sd {sd})"
    );
}

#[test]
fn channel_fit_refuses_too_few_runs_and_flags_an_edge_minimum() {
    let d = |v: &[f64]| crate::cie::deviation_from_white([v[0], v[1], v[2]]);
    let two: Vec<ChannelSample> = [0.1, 0.2]
        .iter()
        .map(|&x| ChannelSample {
            x,
            values: vec![1.0, 1.0 + x, 1.0 - x],
            sigmas: vec![0.01; 3],
        })
        .collect();
    assert!(fit_channels_minimum(&two, &["R", "G", "B"], &d, 2, 0, 1).is_err());
    // Minimum at x = 0, the sweep starts at 0.1: the fit stops at the data's end and says so.
    let edge: Vec<ChannelSample> = [0.1, 0.15, 0.2, 0.25]
        .iter()
        .map(|&x| ChannelSample {
            x,
            values: vec![1.0, 1.0 + x, 1.0 - x],
            sigmas: vec![0.01; 3],
        })
        .collect();
    let o = fit_channels_minimum(&edge, &["R", "G", "B"], &d, 2, 0, 1).unwrap();
    assert!(!o.inside && (o.x_opt - 0.1).abs() < 1e-9, "{o:?}");
}
