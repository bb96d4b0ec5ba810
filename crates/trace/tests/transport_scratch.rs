mod transport_support;
use trace::cap::CapGeometry;
use trace::fresnel::reflectance;
use trace::setup::{Emission, SourceShape};
use trace::tally::Bucket;
use trace::transport::Transport;
use trace::Mode;
use transport_support::*;
#[test]
fn scratch() {
    let lam = |mua_t: f64| { let m=200_000; let (mut a, mut b)=(0.0,0.0); for i in 0..m { let mu=(i as f64+0.5)/m as f64; let (r,ct)=reflectance(mu,1.0,1.5); let tau=(-mua_t/ct).exp(); let d=1.0-r*r*tau*tau; a+=(1.0-r).powi(2)*tau/d*2.0*mu/m as f64; b+=(r+(1.0-r).powi(2)*r*tau*tau/d)*2.0*mu/m as f64;} (a,b)};
    let (te, re) = lam(0.4);
    let t = Transport::from_setup(setup(grey_optics(1.5, 0.0, 2.0, 0.0, 0.0), source(SourceShape::Disk { radius_mm: 0.5 }, Emission::Lambertian), CapGeometry::Slab{z_bottom_mm: GAP_MM, z_top_mm: GAP_MM+0.2}, None, 1.0)).unwrap();
    for (mode, seed) in [(Mode::Mono, 77), (Mode::Poly, 78), (Mode::Poly, 79)] {
        let ts = run_batches(&t, mode, seed, 40, 500_000);
        let n = 20_000_000;
        let tt = fraction(&ts, Bucket::ExitTop); let rr = fraction(&ts, Bucket::ExitBottom);
        eprintln!("{mode:?}: T {tt:.6} vs {te:.6} z={:.2}; R {rr:.6} vs {re:.6} z={:.2}", (tt-te)/binomial_sigma(te,n), (rr-re)/binomial_sigma(re,n));
    }
}
