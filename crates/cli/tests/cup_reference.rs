//! Issue 12's exact and independent checks of the reflector cup, end to end
//! through `stokes run` (the package of docs/reference.md `[reflector]`,
//! `cap.shape = "frustum"`, `[die] thickness_mm`, `[source] faces`).
//!
//! A. **View factor.** A cap of index 1 without particles or absorption
//!    filling a black cup (wall, floor and die reflectance 0): a photon
//!    leaves through the top opening exactly when its first flight from the
//!    die points into the opening, so `exit.top` is the view factor F of the
//!    top opening (the disk r ≤ top radius at z = height) from the emitting
//!    die faces, Lambertian. F is computed here by a deterministic
//!    Gauss–Legendre quadrature of cos θ₁ cos θ₂ / (π s²) over the die face
//!    and the (visible part of the) disk; the quadrature error is estimated
//!    as |Q(n) − Q(2n)| and added to the tolerance 3σ, σ = √(F(1 − F)/N)
//!    (binomial over the N photons).
//! B. **Nothing lost.** Reflectance 1 on wall, floor and die, no absorber:
//!    every photon leaves through the top, so every bucket but `exit.top`
//!    is exactly 0 and the books (Σ buckets, `power.*`) balance to 1e-12.
//! C. **Independent ray tracer.** A clear filled cup (binder index 1.5,
//!    wall R 0.95, floor R 0.9, die R 0.6) against [`Cup::trace`], a plain
//!    ray tracer written here from the geometry alone (its own cone, plane
//!    and box intersections, Fresnel with total internal reflection at the
//!    top face from the plain reference of `plain/mod.rs`, specular or
//!    Lambertian wall, Lambertian floor and die, Lambertian source faces;
//!    `testkit::SplitMix64`). Every bucket and the far-field's fraction of
//!    the escaped photons per θ ring (`farfield.csv`, φ folded) agree within
//!    z < z*, z the difference over the two binomial errors combined, z* the
//!    3σ false-alarm rate (0.0027) Šidák-corrected over the family's
//!    comparisons (z* ≈ 3.7 for 13 comparisons).
//!
//! Every scene has one grid bin with light (a Gaussian cut to 545–555 nm on
//! the 550/560 nm grid), so every photon carries the same energy and the
//! power books are exact too. Seeds are fixed (`testkit::seed`).

mod common;
mod plain;

use std::f64::consts::PI;
use std::path::Path;

use common::{ok, stokes_in};
use testkit::SplitMix64;

/// The two-sided false-alarm rate of a 3σ normal test, 2 (1 − Φ(3)).
const THREE_SIGMA_ALPHA: f64 = 0.0027;
/// Far-field ring width (degrees) of every scene here.
const RING_DEG: f64 = 10.0;
/// Far-field rings over 0–180°.
const RINGS: usize = 18;

// ---------------------------------------------------------------------------
// The package, as the test sees it
// ---------------------------------------------------------------------------

#[derive(Clone, Copy, PartialEq, Debug)]
enum Finish {
    Specular,
    Diffuse,
}

/// A cup package: a conical wall from r = `bottom_radius_mm` at z = 0 to
/// `top_radius_mm` at z = `height_mm`, filled by a frustum cap of the same
/// dimensions (gap 0), the die centred on the floor.
#[derive(Clone, Debug)]
struct Cup {
    bottom_radius_mm: f64,
    top_radius_mm: f64,
    height_mm: f64,
    wall_reflectance: f64,
    finish: Finish,
    floor_reflectance: f64,
    die_size_mm: [f64; 2],
    /// 0: the flat die top at z = 0; > 0: a box die of this height.
    die_thickness_mm: f64,
    die_reflectance: f64,
    /// Share of the emission from the die top (the rest from the four sides).
    top_share: f64,
    index: f64,
}

/// The issue's cup (bottom 1.25 mm, top 1.6 mm, height 0.4 mm) with a flat
/// 1 mm die, the reflectances given.
fn cup(wall: f64, finish: Finish, floor: f64, die: f64, index: f64) -> Cup {
    Cup {
        bottom_radius_mm: 1.25,
        top_radius_mm: 1.6,
        height_mm: 0.4,
        wall_reflectance: wall,
        finish,
        floor_reflectance: floor,
        die_size_mm: [1.0, 1.0],
        die_thickness_mm: 0.0,
        die_reflectance: die,
        top_share: 1.0,
        index,
    }
}

/// The same cup with the 0.15 mm box die emitting 25 % from its sides.
fn with_box_die(mut c: Cup) -> Cup {
    c.die_thickness_mm = 0.15;
    c.top_share = 0.75;
    c
}

impl Cup {
    /// The scene file (the `[reflector]` and frustum keys of docs/reference.md); photons and seed go on the command
    /// line (a TOML integer cannot hold every 64-bit seed).
    fn scene(&self, name: &str) -> String {
        // A box die: its height and the emission shares of its faces; a
        // flat die: neither key (absent, the die top of today's scenes).
        let (faces, thickness) = if self.die_thickness_mm > 0.0 {
            (
                format!(
                    "faces = {{ top = {}, sides = {} }}\n",
                    self.top_share,
                    1.0 - self.top_share
                ),
                format!("thickness_mm = {}\n", self.die_thickness_mm),
            )
        } else {
            (String::new(), String::new())
        };
        let finish = match self.finish {
            Finish::Specular => "specular",
            Finish::Diffuse => "diffuse",
        };
        format!(
            r#"
name = "{name}"
[grid]
min_nm = 550
max_nm = 560
step_nm = 10
[source]
shape = "square"
size_mm = [{w}, {d}]
emission = "lambertian"
spectrum = {{ gaussian = {{ peak_nm = 550, fwhm_nm = 20, min_nm = 545, max_nm = 555 }} }}
power_w = 1.0
{faces}[die]
size_mm = [{w}, {d}]
{thickness}reflectance = {rd}
[substrate]
reflectance = {rf}
[reflector]
bottom_radius_mm = {rb}
top_radius_mm = {rt}
height_mm = {h}
reflectance = {rw}
finish = "{finish}"
[cap]
shape = "frustum"
bottom_radius_mm = {rb}
top_radius_mm = {rt}
height_mm = {h}
gap_mm = 0.0
index = {n}
[tally]
pixels = 8
[farfield]
theta_step_deg = {RING_DEG}
phi_bins = 1
"#,
            w = self.die_size_mm[0],
            d = self.die_size_mm[1],
            rd = self.die_reflectance,
            rf = self.floor_reflectance,
            rb = self.bottom_radius_mm,
            rt = self.top_radius_mm,
            h = self.height_mm,
            rw = self.wall_reflectance,
            n = self.index,
        )
    }
}

// ---------------------------------------------------------------------------
// stokes' side: run the CLI, read metrics.json and farfield.csv
// ---------------------------------------------------------------------------

/// What one `stokes run` of a cup gave.
struct Run {
    photons: u64,
    metrics: serde_json::Value,
    /// Escaped power per far-field θ ring (W; rings of `RING_DEG` from +z).
    ring_w: Vec<f64>,
}

impl Run {
    fn bucket(&self, name: &str) -> f64 {
        self.metrics["buckets"][name]
            .as_f64()
            .unwrap_or_else(|| panic!("buckets.{name} missing: {}", self.metrics["buckets"]))
    }

    fn power(&self, key: &str) -> f64 {
        self.metrics["power"][key]
            .as_f64()
            .unwrap_or_else(|| panic!("power.{key} missing: {}", self.metrics["power"]))
    }

    /// Fraction of the escaped light (photons: they all carry one energy)
    /// per θ ring.
    fn ring_fractions(&self) -> Vec<f64> {
        let total: f64 = self.ring_w.iter().sum();
        self.ring_w.iter().map(|w| w / total).collect()
    }

    /// The photon books: Σ buckets = 1 (computed here and as `buckets.sum`)
    /// and, one photon energy, power out = power in × escaped fraction
    /// (`power.stokes_loss_w` = 0), each to 1e-12; nothing truncated.
    fn assert_books(&self, what: &str) {
        let b = self.metrics["buckets"].as_object().expect("buckets");
        let fractions: Vec<(&String, f64)> = b
            .iter()
            .filter(|(k, _)| !k.ends_with("_stderr") && k.as_str() != "sum")
            .map(|(k, v)| (k, v.as_f64().unwrap()))
            .collect();
        assert!(
            fractions
                .iter()
                .any(|(k, _)| k.as_str() == "absorbed.reflector"),
            "{what}: no buckets.absorbed.reflector in {b:?}"
        );
        let sum: f64 = fractions.iter().map(|(_, v)| v).sum();
        assert!((sum - 1.0).abs() <= 1e-12, "{what}: Σ buckets = {sum}");
        let stated = self.bucket("sum");
        assert!(
            (stated - 1.0).abs() <= 1e-12,
            "{what}: buckets.sum = {stated}"
        );
        assert_eq!(self.bucket("truncated"), 0.0, "{what}: truncated photons");
        let escaped =
            self.bucket("exit.top") + self.bucket("exit.side") + self.bucket("exit.bottom");
        let (p_in, p_out) = (self.power("in_w"), self.power("out_w"));
        assert!(
            (p_out - p_in * escaped).abs() <= 1e-12 * p_in,
            "{what}: power out {p_out} W, in {p_in} W × escaped {escaped}"
        );
        let loss = self.power("stokes_loss_w");
        assert!(loss.abs() <= 1e-12 * p_in, "{what}: Stokes loss {loss} W");
        // Every escape is in the far-field.
        let in_ff: f64 = self.ring_w.iter().sum();
        assert!(
            (in_ff - p_out).abs() <= 1e-8 * p_in,
            "{what}: far-field {in_ff} W, power out {p_out} W"
        );
    }
}

/// Writes the scene into `dir` and runs `stokes run` on it.
fn stokes_cup(dir: &Path, name: &str, c: &Cup, photons: u64, seed: u64) -> Run {
    std::fs::write(dir.join(format!("{name}.toml")), c.scene(name)).unwrap();
    let (photons_arg, seed_arg) = (photons.to_string(), seed.to_string());
    ok(stokes_in(
        &[
            "run",
            &format!("{name}.toml"),
            "-o",
            name,
            "--quiet",
            "--photons",
            &photons_arg,
            "--seed",
            &seed_arg,
        ],
        dir,
    ));
    let out = dir.join(name);
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let ring_w = read_rings(&out.join("farfield.csv"));
    assert_eq!(metrics["photons"].as_u64(), Some(photons));
    Run {
        photons,
        metrics,
        ring_w,
    }
}

/// Power per θ ring of a φ-folded `farfield.csv`: intensity (W/sr) × the
/// ring's solid angle 2π (cos θ_min − cos θ_max); an empty field is 0.
fn read_rings(path: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let (c_lo, c_hi, c_i) = (
        col("theta_min_deg"),
        col("theta_max_deg"),
        col("intensity_w_sr"),
    );
    let rings: Vec<f64> = lines
        .map(|l| {
            let cell: Vec<&str> = l.split(',').collect();
            let lo: f64 = cell[c_lo].parse().unwrap();
            let hi: f64 = cell[c_hi].parse().unwrap();
            let i: f64 = cell[c_i].parse().unwrap_or(0.0);
            i * 2.0 * PI * (lo.to_radians().cos() - hi.to_radians().cos())
        })
        .collect();
    assert_eq!(rings.len(), RINGS, "{}: one row per θ ring", path.display());
    rings
}

// ---------------------------------------------------------------------------
// A: view factors by quadrature
// ---------------------------------------------------------------------------

/// n-point Gauss–Legendre nodes and weights on [−1, 1] (Newton on the
/// three-term recurrence of P_n).
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut slope = 1.0;
            for _ in 0..100 {
                let (mut p_prev, mut p) = (1.0, x);
                for k in 2..=n {
                    let kf = k as f64;
                    let next = ((2.0 * kf - 1.0) * x * p - (kf - 1.0) * p_prev) / kf;
                    p_prev = p;
                    p = next;
                }
                slope = n as f64 * (x * p - p_prev) / (x * x - 1.0);
                let step = p / slope;
                x -= step;
                if step.abs() < 1e-16 {
                    break;
                }
            }
            (x, 2.0 / ((1.0 - x * x) * slope * slope))
        })
        .collect()
}

/// ∫_a^b f by the Gauss–Legendre rule `gl`.
fn integrate(f: impl Fn(f64) -> f64, a: f64, b: f64, gl: &[(f64, f64)]) -> f64 {
    let (mid, half) = (0.5 * (a + b), 0.5 * (b - a));
    half * gl.iter().map(|&(x, w)| w * f(mid + half * x)).sum::<f64>()
}

/// How a differential area of the die faces.
#[derive(Clone, Copy)]
enum Facing {
    /// +z (the die top), towards the plane above it: it sees the whole disk.
    Up,
    /// +x (a side face) at its own x: it sees the part of the disk beyond
    /// its plane, in the plane above it (the opening) or below it (the floor).
    Sideways,
}

/// The view factor F = ∫ cos θ₁ cos θ₂ / (π s²) dA from a differential
/// area at `p` to the disk x² + y² ≤ a² in the plane z = `zt` (the part
/// in front of the element), the foot of `p` inside the disk.
///
/// In polar coordinates (ρ, φ) about the foot (p_x, p_y), with h = |zt −
/// p_z|, s² = ρ² + h², cos θ₂ = h/s and the disk's edge at ρ = R(φ) =
/// −f·e + √((f·e)² + a² − |f|²) (f the foot, e = (cos φ, sin φ)), the
/// radial integral is closed:
/// - facing up, cos θ₁ = h/s: ∫₀^R h² ρ dρ / (ρ² + h²)² = ½ R²/(R² + h²),
///   so F = (1/2π) ∫₀^{2π} R²/(R² + h²) dφ;
/// - facing +x, cos θ₁ = ρ cos φ / s: ∫₀^R h ρ² dρ / (ρ² + h²)² =
///   ½ [atan(R/h) − R h/(R² + h²)], so F = (1/2π) ∫_{−π/2}^{π/2} cos φ
///   [atan(R/h) − R h/(R² + h²)] dφ.
///
/// The remaining integrand is analytic and the `gl` rule converges
/// exponentially.
fn view_factor_to_disk(p: [f64; 3], facing: Facing, a: f64, zt: f64, gl: &[(f64, f64)]) -> f64 {
    let h = (zt - p[2]).abs();
    let foot2 = p[0] * p[0] + p[1] * p[1];
    assert!(
        foot2 < a * a,
        "the foot of {p:?} is outside the disk of radius {a}"
    );
    let edge = |phi: f64| {
        let fe = p[0] * phi.cos() + p[1] * phi.sin();
        -fe + (fe * fe + a * a - foot2).sqrt()
    };
    match facing {
        Facing::Up => {
            integrate(
                |phi| {
                    let r = edge(phi);
                    r * r / (r * r + h * h)
                },
                0.0,
                2.0 * PI,
                gl,
            ) / (2.0 * PI)
        }
        Facing::Sideways => {
            integrate(
                |phi| {
                    let r = edge(phi);
                    phi.cos() * ((r / h).atan() - r * h / (r * r + h * h))
                },
                -0.5 * PI,
                0.5 * PI,
                gl,
            ) / (2.0 * PI)
        }
    }
}

/// The closed form for an element parallel to a coaxial disk (radius a,
/// height h above it, r off the axis): F = ½ [1 − (h² + r² − a²) /
/// √((h² + r² + a²)² − 4 r² a²)] (on the axis: a² / (a² + h²)).
fn view_factor_parallel_to_disk(r: f64, h: f64, a: f64) -> f64 {
    let (h2, r2, a2) = (h * h, r * r, a * a);
    0.5 * (1.0 - (h2 + r2 - a2) / ((h2 + r2 + a2).powi(2) - 4.0 * r2 * a2).sqrt())
}

/// Mean of f(u, v) over the rectangle [u0, u1] × [v0, v1] (tensor Gauss–Legendre).
fn rect_mean(f: impl Fn(f64, f64) -> f64, u: [f64; 2], v: [f64; 2], gl: &[(f64, f64)]) -> f64 {
    integrate(
        |uu| integrate(|vv| f(uu, vv), v[0], v[1], gl),
        u[0],
        u[1],
        gl,
    ) / ((u[1] - u[0]) * (v[1] - v[0]))
}

/// Where the die's light goes on its first flight, as fractions of it.
#[derive(Clone, Copy, Debug)]
struct FirstFlight {
    /// Through the top opening.
    opening: f64,
    /// Onto the floor (only a box die's sides see it).
    floor: f64,
}

impl Cup {
    /// The first flights of the die's Lambertian emission by `n`-point
    /// rules at each level. Nothing blocks a flight: the cup is convex,
    /// the die a convex box inside it, and a side face sees only what lies
    /// beyond its own plane.
    fn first_flight(&self, n: usize) -> FirstFlight {
        let gl = gauss_legendre(n);
        let (h, t) = (self.height_mm, self.die_thickness_mm);
        let (rt, rb) = (self.top_radius_mm, self.bottom_radius_mm);
        let [hw, hd] = [0.5 * self.die_size_mm[0], 0.5 * self.die_size_mm[1]];
        let top = rect_mean(
            |x, y| view_factor_to_disk([x, y, t], Facing::Up, rt, h, &gl),
            [-hw, hw],
            [-hd, hd],
            &gl,
        );
        if t == 0.0 {
            return FirstFlight {
                opening: top,
                floor: 0.0,
            };
        }
        // The face x = hx (outward +x) of half-length `along` in y, onto the
        // disk of radius a at z = zt; the ±y faces are the same with x and
        // y swapped (the disks are round), the −x face the mirror image.
        let side = |hx: f64, along: f64, a: f64, zt: f64| {
            rect_mean(
                |y, z| view_factor_to_disk([hx, y, z], Facing::Sideways, a, zt, &gl),
                [-along, along],
                [0.0, t],
                &gl,
            )
        };
        // The side share split by area: the ±x faces have length d, the ±y faces w.
        let sides =
            |a: f64, zt: f64| (hd * side(hw, hd, a, zt) + hw * side(hd, hw, a, zt)) / (hw + hd);
        let side_share = 1.0 - self.top_share;
        FirstFlight {
            opening: self.top_share * top + side_share * sides(rt, h),
            floor: side_share * sides(rb, 0.0),
        }
    }

    /// (32-point values, their quadrature error): the error bounded by the
    /// larger difference from the 16-point values (far above the 32-point
    /// rule's own error for these analytic integrands).
    fn first_flight_with_error(&self) -> (FirstFlight, f64) {
        let (fine, coarse) = (self.first_flight(32), self.first_flight(16));
        let e = (fine.opening - coarse.opening)
            .abs()
            .max((fine.floor - coarse.floor).abs());
        (fine, e)
    }
}

#[test]
fn gauss_legendre_and_the_view_factors_are_exact_where_closed_forms_exist() {
    // Exact for polynomials of degree 2n − 1.
    let gl = gauss_legendre(7);
    let w: f64 = gl.iter().map(|(_, w)| w).sum();
    assert!((w - 2.0).abs() < 1e-14, "Σw = {w}");
    let m12: f64 = gl.iter().map(|(x, w)| w * x.powi(12)).sum();
    assert!((m12 - 2.0 / 13.0).abs() < 1e-14, "∫x¹² = {m12}");
    // Facing up, against the closed form, on and off the axis (a foot at
    // 0.9 of the radius converges slowest: 64 points).
    let gl = gauss_legendre(64);
    for (x, y, h, a) in [
        (0.0, 0.0, 0.4, 1.6),
        (0.5, 0.5, 0.4, 1.6),
        (0.7, -0.2, 0.25, 1.6),
        (0.9, 0.0, 0.5, 1.0),
    ] {
        let q = view_factor_to_disk([x, y, 0.0], Facing::Up, a, h, &gl);
        let c = view_factor_parallel_to_disk((x * x + y * y).sqrt(), h, a);
        assert!(
            (q - c).abs() < 1e-10,
            "({x}, {y}), h {h}, a {a}: {q} vs closed form {c}"
        );
    }
    // Sideways (facing +x on the axis, 0.5 below a unit disk: the half disk
    // x ≥ 0), against a midpoint sum of the area integral
    // ρ cos φ · h / (π s⁴) ρ dρ dφ about the disk's centre (O(h²) error,
    // ~1e-7 here).
    let (a, h) = (1.0, 0.5);
    let q = view_factor_to_disk([0.0, 0.0, 0.0], Facing::Sideways, a, h, &gl);
    let m = 2000;
    let (d_rho, d_phi) = (a / m as f64, PI / m as f64);
    let mut brute = 0.0;
    for i in 0..m {
        let rho = (i as f64 + 0.5) * d_rho;
        for j in 0..m {
            let phi = -0.5 * PI + (j as f64 + 0.5) * d_phi;
            let s2 = rho * rho + h * h;
            brute += rho * phi.cos() * h / (PI * s2 * s2) * rho * d_rho * d_phi;
        }
    }
    assert!(
        (q - brute).abs() < 1e-6,
        "sideways: {q} vs midpoint sum {brute}"
    );
    // Just above the floor a sideways element sees half its hemisphere in
    // the floor.
    let near = view_factor_to_disk([0.5, 0.0, 1e-9], Facing::Sideways, 1.25, 0.0, &gl);
    assert!((near - 0.5).abs() < 1e-6, "{near}");
    // The die averages converge far inside the Monte Carlo tolerances.
    for c in [
        cup(0.0, Finish::Specular, 0.0, 0.0, 1.0),
        with_box_die(cup(0.0, Finish::Specular, 0.0, 0.0, 1.0)),
    ] {
        let (f, e) = c.first_flight_with_error();
        assert!(
            f.opening > 0.3 && f.opening < 1.0 && e < 1e-9,
            "{c:?}: {f:?}, error {e}"
        );
    }
}

// ---------------------------------------------------------------------------
// C: the independent ray tracer
// ---------------------------------------------------------------------------

#[derive(Clone, Copy, Debug)]
struct P3 {
    x: f64,
    y: f64,
    z: f64,
}

impl P3 {
    const fn new(x: f64, y: f64, z: f64) -> Self {
        Self { x, y, z }
    }
    fn dot(self, o: P3) -> f64 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    fn along(self, d: P3, t: f64) -> P3 {
        P3::new(self.x + t * d.x, self.y + t * d.y, self.z + t * d.z)
    }
    fn scaled(self, s: f64) -> P3 {
        P3::new(s * self.x, s * self.y, s * self.z)
    }
    fn normalized(self) -> P3 {
        self.scaled(1.0 / self.dot(self).sqrt())
    }
    /// The mirror image of a direction in the plane of unit normal `n`.
    fn mirrored(self, n: P3) -> P3 {
        self.along(n, -2.0 * self.dot(n))
    }
}

/// A cosine-distributed direction about the unit normal `n`: a uniform
/// point of the unit disk lifted to the hemisphere (Malley), in the
/// orthonormal frame of Duff et al. (2017).
fn cosine_about(n: P3, rng: &mut SplitMix64) -> P3 {
    let r2 = rng.next_f64();
    let phi = 2.0 * PI * rng.next_f64();
    let (lx, ly, lz) = (
        r2.sqrt() * phi.cos(),
        r2.sqrt() * phi.sin(),
        (1.0 - r2).sqrt(),
    );
    let sign = 1.0f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    let t1 = P3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
    let t2 = P3::new(b, sign + n.y * n.y * a, -n.y);
    t1.scaled(lx).along(t2, ly).along(n, lz).normalized()
}

/// Where a photon of the reference ended.
#[derive(Clone, Copy, PartialEq, Debug)]
enum End {
    Top,
    Die,
    Floor,
    Wall,
    Truncated,
}

const ENDS: [End; 5] = [End::Top, End::Die, End::Floor, End::Wall, End::Truncated];

/// The reference's counts.
struct Counts {
    photons: u64,
    ends: [u64; 5],
    /// Escapes per far-field θ ring (of the refracted direction).
    rings: [u64; RINGS],
}

impl Counts {
    fn fraction(&self, e: End) -> f64 {
        self.ends[ENDS.iter().position(|x| *x == e).unwrap()] as f64 / self.photons as f64
    }
}

/// What a flight meets first.
enum Hit {
    Top,
    Floor,
    Wall(P3),
    DieFace(P3),
}

const MAX_BOUNCES: u32 = 100_000;

impl Cup {
    fn slope(&self) -> f64 {
        (self.top_radius_mm - self.bottom_radius_mm) / self.height_mm
    }

    /// A photon leaving the die: the face by its share (sides by area), a
    /// uniform point on it, a cosine direction about its outward normal.
    fn emit(&self, rng: &mut SplitMix64) -> (P3, P3) {
        let [w, d] = self.die_size_mm;
        let t = self.die_thickness_mm;
        let u = |rng: &mut SplitMix64, len: f64| (rng.next_f64() - 0.5) * len;
        if t == 0.0 || rng.next_f64() < self.top_share {
            let p = P3::new(u(rng, w), u(rng, d), t);
            return (p, cosine_about(P3::new(0.0, 0.0, 1.0), rng));
        }
        let z = rng.next_f64() * t;
        // ±x faces (length d) first, then ±y (length w).
        let pick = rng.next_f64() * 2.0 * (w + d);
        let sign = if rng.next_f64() < 0.5 { 1.0 } else { -1.0 };
        let (p, n) = if pick < 2.0 * d {
            (
                P3::new(sign * 0.5 * w, u(rng, d), z),
                P3::new(sign, 0.0, 0.0),
            )
        } else {
            (
                P3::new(u(rng, w), sign * 0.5 * d, z),
                P3::new(0.0, sign, 0.0),
            )
        };
        (p, cosine_about(n, rng))
    }

    /// The nearest positive root of the cone x² + y² = (r_b + k z)² with
    /// 0 ≤ z ≤ h along p + s d, and the inward unit normal there.
    fn wall_hit(&self, p: P3, d: P3) -> Option<(f64, P3)> {
        let k = self.slope();
        let q = self.bottom_radius_mm + k * p.z;
        let a = d.x * d.x + d.y * d.y - k * k * d.z * d.z;
        let b = p.x * d.x + p.y * d.y - q * k * d.z;
        let c = p.x * p.x + p.y * p.y - q * q;
        let disc = b * b - a * c;
        if disc < 0.0 {
            return None;
        }
        // The two roots without cancellation: s₁ = m / a, s₂ = c / m.
        let m = -(b + disc.sqrt().copysign(b));
        let roots = [
            if a != 0.0 { m / a } else { f64::INFINITY },
            if m != 0.0 { c / m } else { f64::INFINITY },
        ];
        let eps = 1e-9;
        let s = roots
            .into_iter()
            .filter(|s| {
                let z = p.z + s * d.z;
                *s > eps
                    && s.is_finite()
                    && z >= -eps
                    && z <= self.height_mm + eps
                    && self.bottom_radius_mm + k * z > 0.0
            })
            .fold(f64::INFINITY, f64::min);
        if !s.is_finite() {
            return None;
        }
        let h = p.along(d, s);
        let r = (h.x * h.x + h.y * h.y).sqrt();
        Some((s, P3::new(-h.x, -h.y, k * r).normalized()))
    }

    /// The entry into the box die |x| ≤ w/2, |y| ≤ d/2, 0 ≤ z ≤ t from
    /// outside (slabs), and the outward normal of the face entered.
    fn die_hit(&self, p: P3, d: P3) -> Option<(f64, P3)> {
        let t = self.die_thickness_mm;
        if t == 0.0 {
            return None;
        }
        let lo = [-0.5 * self.die_size_mm[0], -0.5 * self.die_size_mm[1], 0.0];
        let hi = [0.5 * self.die_size_mm[0], 0.5 * self.die_size_mm[1], t];
        let (pp, dd) = ([p.x, p.y, p.z], [d.x, d.y, d.z]);
        let (mut enter, mut leave, mut axis) = (f64::NEG_INFINITY, f64::INFINITY, 0);
        for i in 0..3 {
            if dd[i] == 0.0 {
                if pp[i] < lo[i] || pp[i] > hi[i] {
                    return None;
                }
                continue;
            }
            let (s0, s1) = ((lo[i] - pp[i]) / dd[i], (hi[i] - pp[i]) / dd[i]);
            let (near, far) = (s0.min(s1), s0.max(s1));
            if near > enter {
                enter = near;
                axis = i;
            }
            leave = leave.min(far);
        }
        if enter > 1e-9 && enter <= leave {
            let mut n = [0.0; 3];
            n[axis] = -dd[axis].signum();
            Some((enter, P3::new(n[0], n[1], n[2])))
        } else {
            None
        }
    }

    /// The first surface along p + s d from inside the binder.
    fn next_hit(&self, p: P3, d: P3) -> (f64, Hit) {
        let mut best = if d.z > 0.0 {
            ((self.height_mm - p.z) / d.z, Hit::Top)
        } else if d.z < 0.0 {
            (-p.z / d.z, Hit::Floor)
        } else {
            (f64::INFINITY, Hit::Floor)
        };
        if let Some((s, n)) = self.wall_hit(p, d) {
            if s < best.0 {
                best = (s, Hit::Wall(n));
            }
        }
        if let Some((s, n)) = self.die_hit(p, d) {
            if s < best.0 {
                best = (s, Hit::DieFace(n));
            }
        }
        best
    }

    fn end(&self, p: P3, d: P3, rng: &mut SplitMix64) -> (End, Option<usize>) {
        let (mut p, mut d) = (p, d);
        let up = P3::new(0.0, 0.0, 1.0);
        for _ in 0..MAX_BOUNCES {
            let (s, hit) = self.next_hit(p, d);
            assert!(
                s.is_finite(),
                "a flight from {p:?} along {d:?} meets nothing"
            );
            p = p.along(d, s);
            match hit {
                Hit::Top => {
                    p.z = self.height_mm;
                    let r = plain::fresnel_angle_form(d.z, self.index, 1.0);
                    if rng.next_f64() < r {
                        d.z = -d.z;
                        continue;
                    }
                    let sin2 = self.index * self.index * (1.0 - d.z * d.z);
                    let theta_deg = (1.0 - sin2).max(0.0).sqrt().acos().to_degrees();
                    return (
                        End::Top,
                        Some(((theta_deg / RING_DEG) as usize).min(RINGS - 1)),
                    );
                }
                Hit::Floor => {
                    p.z = 0.0;
                    let on_die = self.die_thickness_mm == 0.0
                        && p.x.abs() <= 0.5 * self.die_size_mm[0]
                        && p.y.abs() <= 0.5 * self.die_size_mm[1];
                    let (r, end) = if on_die {
                        (self.die_reflectance, End::Die)
                    } else {
                        (self.floor_reflectance, End::Floor)
                    };
                    if rng.next_f64() >= r {
                        return (end, None);
                    }
                    d = cosine_about(up, rng);
                }
                Hit::Wall(inward) => {
                    if rng.next_f64() >= self.wall_reflectance {
                        return (End::Wall, None);
                    }
                    d = match self.finish {
                        Finish::Specular => d.mirrored(inward),
                        Finish::Diffuse => cosine_about(inward, rng),
                    };
                }
                Hit::DieFace(outward) => {
                    if rng.next_f64() >= self.die_reflectance {
                        return (End::Die, None);
                    }
                    d = cosine_about(outward, rng);
                }
            }
        }
        (End::Truncated, None)
    }

    /// The reference: `photons` photons from the die with `seed`.
    fn trace(&self, photons: u64, seed: u64) -> Counts {
        let mut rng = SplitMix64(seed);
        let mut out = Counts {
            photons,
            ends: [0; 5],
            rings: [0; RINGS],
        };
        for _ in 0..photons {
            let (p, d) = self.emit(&mut rng);
            let (end, ring) = self.end(p, d, &mut rng);
            out.ends[ENDS.iter().position(|x| *x == end).unwrap()] += 1;
            if let Some(i) = ring {
                out.rings[i] += 1;
            }
        }
        out
    }
}

/// One comparison of two binomial fractions: z = (a − b) / √(σ_a² + σ_b²).
struct Binomial {
    name: String,
    a: f64,
    n_a: f64,
    b: f64,
    n_b: f64,
}

impl Binomial {
    fn sigma(&self) -> f64 {
        (self.a * (1.0 - self.a) / self.n_a + self.b * (1.0 - self.b) / self.n_b).sqrt()
    }
}

/// Prints every comparison and fails on any beyond the Šidák-corrected 3σ
/// threshold for the family.
fn assert_family(what: &str, rows: &[Binomial]) {
    let alpha = testkit::sidak_alpha(THREE_SIGMA_ALPHA, rows.len());
    let z_max = testkit::normal_threshold(alpha);
    let mut failures = Vec::new();
    for r in rows {
        let sigma = r.sigma();
        let z = if sigma > 0.0 {
            (r.a - r.b) / sigma
        } else if r.a == r.b {
            0.0
        } else {
            f64::INFINITY
        };
        let line = format!(
            "{what}: {:>20}: stokes {:.6} vs reference {:.6}, σ {sigma:.1e}, z = {z:+.2} (|z| < {z_max:.2})",
            r.name, r.a, r.b
        );
        eprintln!("{line}");
        if !(z.abs() < z_max) {
            failures.push(line);
        }
    }
    assert!(
        failures.is_empty(),
        "beyond the threshold:\n{}",
        failures.join("\n")
    );
}

/// Every bucket and every far-field ring of stokes against the reference.
fn compare_with_reference(what: &str, run: &Run, reference: &Counts) {
    let n_s = run.photons as f64;
    let n_r = reference.photons as f64;
    // Buckets the cup cannot fill: nothing leaves but through the top.
    for b in ["exit.side", "exit.bottom", "absorbed.medium", "truncated"] {
        assert_eq!(run.bucket(b), 0.0, "{what}: buckets.{b}");
    }
    assert_eq!(
        reference.fraction(End::Truncated),
        0.0,
        "{what}: reference truncated"
    );
    let mut rows: Vec<Binomial> = [
        ("exit.top", End::Top),
        ("absorbed.die", End::Die),
        ("absorbed.substrate", End::Floor),
        ("absorbed.reflector", End::Wall),
    ]
    .into_iter()
    .map(|(name, end)| Binomial {
        name: name.to_string(),
        a: run.bucket(name),
        n_a: n_s,
        b: reference.fraction(end),
        n_b: n_r,
    })
    .collect();
    // The far-field, as fractions of the escaped photons per ring; nothing
    // leaves the flat top face downward.
    let escaped_s = (run.bucket("exit.top") * n_s).round();
    let escaped_r: u64 = reference.rings.iter().sum();
    let fractions = run.ring_fractions();
    for (i, f) in fractions.iter().enumerate() {
        let (lo, hi) = (i as f64 * RING_DEG, (i + 1) as f64 * RING_DEG);
        if hi > 90.0 {
            assert_eq!(*f, 0.0, "{what}: far-field light at θ {lo}–{hi}°");
            assert_eq!(
                reference.rings[i], 0,
                "{what}: reference light at θ {lo}–{hi}°"
            );
            continue;
        }
        rows.push(Binomial {
            name: format!("far-field {lo:.0}–{hi:.0}°"),
            a: *f,
            n_a: escaped_s,
            b: reference.rings[i] as f64 / escaped_r as f64,
            n_b: escaped_r as f64,
        });
    }
    assert_family(what, &rows);
}

/// A black cup's fractions through the opening and onto the floor of `n`
/// photons against the first flights `f` (quadrature error `e`): within
/// z* σ + e, σ = √(F(1 − F)/n) binomial, z* the 3σ rate Šidák-corrected
/// over the comparisons (3 for the flat die's one, ≈ 3.2 for the box
/// die's two). A flat die's light cannot reach the floor it lies in: 0
/// exactly.
fn assert_first_flight(what: &str, opening: f64, floor: f64, n: u64, f: FirstFlight, e: f64) {
    let mut rows = vec![("opening", opening, f.opening)];
    if f.floor > 0.0 {
        rows.push(("floor", floor, f.floor));
    } else {
        assert_eq!(floor, 0.0, "{what}: light on the floor");
    }
    let z_max = testkit::normal_threshold(testkit::sidak_alpha(THREE_SIGMA_ALPHA, rows.len()));
    for (name, got, want) in rows {
        let sigma = (want * (1.0 - want) / n as f64).sqrt();
        eprintln!(
            "{what}: {name} {got:.6}, view factor {want:.9} (quadrature ±{e:.1e}), σ {sigma:.1e}, z = {:+.2} (|z| < {z_max:.2})",
            (got - want) / sigma
        );
        assert!(
            (got - want).abs() <= z_max * sigma + e,
            "{what}: {name} {got} vs view factor {want} ({z_max:.2}σ = {:.2e}, quadrature {e:.1e})",
            z_max * sigma
        );
    }
}

#[test]
fn the_reference_tracer_meets_the_view_factor_and_loses_nothing_at_reflectance_one() {
    // The reference's own geometry checked by the exact results A and B
    // (no stokes here): black cup, index 1 → the view factor; white cup →
    // everything through the top.
    let n = 1_000_000;
    for (i, c) in [
        cup(0.0, Finish::Specular, 0.0, 0.0, 1.0),
        with_box_die(cup(0.0, Finish::Diffuse, 0.0, 0.0, 1.0)),
    ]
    .iter()
    .enumerate()
    {
        let (f, e) = c.first_flight_with_error();
        let counts = c.trace(n, testkit::seed(71 + i as u64));
        assert_first_flight(
            &format!("reference, black cup {i}"),
            counts.fraction(End::Top),
            counts.fraction(End::Floor),
            n,
            f,
            e,
        );
        assert_eq!(
            counts.fraction(End::Die),
            0.0,
            "nothing returns to a black, convex die"
        );
    }
    for (i, c) in [
        cup(1.0, Finish::Specular, 1.0, 1.0, 1.5),
        with_box_die(cup(1.0, Finish::Diffuse, 1.0, 1.0, 1.5)),
    ]
    .iter()
    .enumerate()
    {
        let counts = c.trace(50_000, testkit::seed(81 + i as u64));
        assert_eq!(counts.fraction(End::Top), 1.0, "{c:?}");
    }
}

// ---------------------------------------------------------------------------
// The checks of stokes
// ---------------------------------------------------------------------------

/// A: `exit.top` of a black cup with a cap of index 1 is the view factor.
fn check_view_factor(what: &str, c: &Cup, seed: u64) {
    let dir = tempfile::tempdir().unwrap();
    let photons = 2_000_000;
    let run = stokes_cup(dir.path(), "black", c, photons, seed);
    run.assert_books(what);
    let (f, e) = c.first_flight_with_error();
    assert_first_flight(
        what,
        run.bucket("exit.top"),
        run.bucket("absorbed.substrate"),
        photons,
        f,
        e,
    );
    // Nothing reflects: no photon comes back to the die, none leaves by another face.
    for b in [
        "absorbed.die",
        "exit.side",
        "exit.bottom",
        "absorbed.medium",
    ] {
        assert_eq!(run.bucket(b), 0.0, "{what}: buckets.{b}");
    }
}

#[test]
fn a_black_cup_passes_the_view_factor_of_its_opening_flat_die() {
    check_view_factor(
        "black cup, flat die",
        &cup(0.0, Finish::Specular, 0.0, 0.0, 1.0),
        testkit::seed(1201),
    );
}

#[test]
fn a_black_cup_passes_the_view_factor_of_its_opening_box_die_with_side_emission() {
    check_view_factor(
        "black cup, box die",
        &with_box_die(cup(0.0, Finish::Diffuse, 0.0, 0.0, 1.0)),
        testkit::seed(1202),
    );
}

/// B: reflectance 1 everywhere, no absorber: all light leaves by the top.
fn check_nothing_lost(what: &str, c: &Cup, seed: u64) {
    let dir = tempfile::tempdir().unwrap();
    let run = stokes_cup(dir.path(), "white", c, 200_000, seed);
    run.assert_books(what);
    let buckets = run.metrics["buckets"].as_object().unwrap();
    for (k, v) in buckets {
        let v = v.as_f64().unwrap();
        match k.as_str() {
            "exit.top" | "sum" => assert!((v - 1.0).abs() <= 1e-12, "{what}: buckets.{k} = {v}"),
            _ => assert_eq!(v, 0.0, "{what}: buckets.{k}"),
        }
    }
    let (p_in, p_out) = (run.power("in_w"), run.power("out_w"));
    assert!(
        (p_out - p_in).abs() <= 1e-12 * p_in,
        "{what}: out {p_out} W of {p_in} W"
    );
    let eff = run.power("efficiency");
    assert!((eff - 1.0).abs() <= 1e-12, "{what}: efficiency {eff}");
}

#[test]
fn a_white_cup_loses_nothing_but_through_the_top_flat_die_specular_wall() {
    check_nothing_lost(
        "white cup, flat die, specular",
        &cup(1.0, Finish::Specular, 1.0, 1.0, 1.5),
        testkit::seed(1203),
    );
}

#[test]
fn a_white_cup_loses_nothing_but_through_the_top_box_die_diffuse_wall() {
    check_nothing_lost(
        "white cup, box die, diffuse",
        &with_box_die(cup(1.0, Finish::Diffuse, 1.0, 1.0, 1.5)),
        testkit::seed(1204),
    );
}

/// C: a clear filled cup, stokes against the reference tracer.
fn check_against_reference(what: &str, c: &Cup, seed: u64) {
    let dir = tempfile::tempdir().unwrap();
    let run = stokes_cup(dir.path(), "clear", c, 1_000_000, seed);
    run.assert_books(what);
    let reference = c.trace(4_000_000, seed ^ 0x5EED_CAFE);
    compare_with_reference(what, &run, &reference);
}

#[test]
fn a_clear_filled_cup_matches_the_independent_ray_tracer_flat_die_specular_wall() {
    check_against_reference(
        "clear cup, flat die, specular",
        &cup(0.95, Finish::Specular, 0.9, 0.6, 1.5),
        testkit::seed(1205),
    );
}

#[test]
fn a_clear_filled_cup_matches_the_independent_ray_tracer_box_die_diffuse_wall() {
    check_against_reference(
        "clear cup, box die, diffuse",
        &with_box_die(cup(0.95, Finish::Diffuse, 0.9, 0.6, 1.5)),
        testkit::seed(1206),
    );
}
