//! Scratch (temporary): statistics of the real scene's phase tables.
use medium::PhaseFunction;

#[test]
#[ignore]
fn scratch_tables() {
    let bytes = std::fs::read("/tmp/w.spectra").unwrap();
    let o = medium::optics::decode_optics(&bytes).unwrap();
    let c = &o.components[0];
    let t0 = std::time::Instant::now();
    let r = trace::kernels::resample_to_common_nodes(&c.phase).unwrap();
    eprintln!("resample {:.3} s", t0.elapsed().as_secs_f64());
    let (mut wl1, mut wdg) = (0.0f64, 0.0f64);
    for (k, (p, q)) in c.phase.iter().zip(&r).enumerate() {
        let (PhaseFunction::Tabulated(a), PhaseFunction::Tabulated(b)) = (p, q) else { panic!() };
        let mut xs: Vec<f64> = a.cos_theta.iter().chain(&b.cos_theta).cloned().collect();
        xs.sort_by(|x, y| x.partial_cmp(y).unwrap());
        xs.dedup();
        let d: Vec<f64> = xs.iter().map(|&x| (a.pdf(x) - b.pdf(x)).abs()).collect();
        let l1: f64 = 2.0 * std::f64::consts::PI * xs.windows(2).zip(d.windows(2)).map(|(x, d)| 0.5 * (x[1] - x[0]) * (d[0] + d[1])).sum::<f64>();
        let dg = (a.g - b.g).abs();
        wl1 = wl1.max(l1);
        wdg = wdg.max(dg);
        if k % 20 == 0 {
            eprintln!("bin {k}: {} → {} nodes, L1 {l1:.2e}, dg {dg:.2e}", a.cos_theta.len(), b.cos_theta.len());
        }
    }
    eprintln!("worst L1 {wl1:.2e}, worst dg {wdg:.2e}");
}

#[test]
#[ignore]
fn scratch_bin0() {
    let bytes = std::fs::read("/tmp/w.spectra").unwrap();
    let o = medium::optics::decode_optics(&bytes).unwrap();
    let c = &o.components[0];
    let r = trace::kernels::resample_to_common_nodes(&c.phase).unwrap();
    let (PhaseFunction::Tabulated(a), PhaseFunction::Tabulated(b)) = (&c.phase[0], &r[0]) else { panic!() };
    let lens: Vec<usize> = c.phase.iter().map(|p| match p { PhaseFunction::Tabulated(t) => t.cos_theta.len(), _ => 0 }).collect();
    eprintln!("lens {:?}", &lens[..10]);
    let mut worst = (0.0, 0.0);
    for (&x, &p) in a.cos_theta.iter().zip(&a.pdf) {
        let q = b.pdf(x);
        let rel = (q - p).abs() / p;
        if rel > worst.0 { worst = (rel, x); }
    }
    eprintln!("worst rel at a's nodes {:?}", worst);
    let missing = a.cos_theta.iter().filter(|x| !b.cos_theta.contains(x)).count();
    eprintln!("a nodes missing from b: {missing}");
}

#[test]
#[ignore]
fn scratch_point() {
    let bytes = std::fs::read("/tmp/w.spectra").unwrap();
    let o = medium::optics::decode_optics(&bytes).unwrap();
    let c = &o.components[0];
    let r = trace::kernels::resample_to_common_nodes(&c.phase).unwrap();
    let (PhaseFunction::Tabulated(a), PhaseFunction::Tabulated(b)) = (&c.phase[0], &r[0]) else { panic!() };
    let x = 0.9984455942798443;
    let i = b.cos_theta.partition_point(|&c| c <= x) - 1;
    eprintln!("b interval {} {} vals {} {}", b.cos_theta[i], b.cos_theta[i+1], b.pdf[i], b.pdf[i+1]);
    eprintln!("a at ends {} {}, a at x {}", a.pdf(b.cos_theta[i]), a.pdf(b.cos_theta[i+1]), a.pdf(x));
    let j = a.cos_theta.partition_point(|&c| c <= x) - 1;
    eprintln!("a nodes {:?} {:?}", &a.cos_theta[j-2..j+3], &a.pdf[j-2..j+3]);
}
