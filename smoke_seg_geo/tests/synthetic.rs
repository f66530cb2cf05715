//! Synthetic flights with a known fire: plume-base bearings rendered from a known camera path,
//! with pixel, attitude and position noise, located again (the acceptance figures).
//! Printed with `--nocapture`; the figures are in docs/geolocation.md.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Matrix2, UnitQuaternion, Vector2, Vector3};
use rand::{rngs::StdRng, Rng, SeedableRng};
use smoke_seg_geo::{locate_on_ground, triangulate, Bearing, Mount, Pose, TriangulateConfig, Uncertainty};

/// The fire, 5 km north of the flight line's centre, on flat ground at ENU altitude 0.
const FIRE: [f64; 3] = [0.0, 5000.0, 0.0];
const ALTITUDE: f64 = 400.0;

/// Noise of the simulated measurements (one standard deviation), as `Uncertainty` states it.
fn noise() -> Uncertainty {
    Uncertainty {
        // one pixel of a 1920-wide camera with a 70-degree field of view (fx 1371 px)
        bearing_rad: 1.0 / 1371.0,
        tilt_rad: 0.05f64.to_radians(),
        heading_rad: 0.05f64.to_radians(),
        horizontal_m: 1.0,
        vertical_m: 2.0,
        ground_m: 2.0,
    }
}

fn gauss(rng: &mut StdRng) -> f64 {
    // Box-Muller
    let (u, v): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

/// A camera pitched down to the horizon's fire, on a vehicle at `x` on the flight line heading
/// north; the true pose and mount.
fn vehicle(x: f64) -> (Pose, Mount) {
    let pose = Pose {
        position: Vector3::new(x, 0.0, ALTITUDE),
        attitude: UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2),
    };
    (pose, Mount { pitch: 5f64.to_radians(), ..Mount::default() })
}

/// What the vehicle reports and measures: its pose with attitude and position noise, and the
/// fire's bearing with pixel noise.
fn measured(rng: &mut StdRng, pose: &Pose, mount: &Mount, u: &Uncertainty) -> (Pose, f64, f64) {
    let fire = Vector3::from(FIRE);
    let (az, el) = pose.bearing_to(mount, &fire);
    let turn = UnitQuaternion::from_scaled_axis(Vector3::new(
        u.tilt_rad * gauss(rng),
        u.tilt_rad * gauss(rng),
        u.heading_rad * gauss(rng),
    ));
    let reported = Pose {
        position: pose.position
            + Vector3::new(u.horizontal_m * gauss(rng), u.horizontal_m * gauss(rng), u.vertical_m * gauss(rng)),
        attitude: turn * pose.attitude,
    };
    (reported, az + u.bearing_rad * gauss(rng), el + u.bearing_rad * gauss(rng))
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((p / 100.0) * (sorted.len() - 1) as f64).round() as usize]
}

#[test]
fn one_view_on_flat_ground_errs_as_its_propagated_covariance_says() {
    let u = noise();
    let (pose, mount) = vehicle(0.0);
    let mut rng = StdRng::seed_from_u64(26);
    let fire = Vector3::from(FIRE);
    let (az, el) = pose.bearing_to(&mount, &fire);
    let truth = locate_on_ground(&pose, &mount, az, el, 0.0, &u).expect("on the ground");
    assert!((truth.point - fire).norm() < 1e-6, "noise-free: {}", truth.point);
    let predicted: Matrix2<f64> = truth.covariance.fixed_view::<2, 2>(0, 0).into();
    let inv = predicted.try_inverse().expect("invertible");
    let n = 4000;
    let (mut sum, mut inside) = (Matrix2::zeros(), 0);
    for _ in 0..n {
        let (reported, a, e) = measured(&mut rng, &pose, &mount, &u);
        let ground = u.ground_m * gauss(&mut rng);
        let Some(fix) = locate_on_ground(&reported, &mount, a, e, ground, &u) else { continue };
        let d: Vector2<f64> = (fix.point - fire).xy();
        sum += d * d.transpose();
        if (d.transpose() * inv * d)[0] <= 5.991 {
            inside += 1;
        }
    }
    let empirical = sum / f64::from(n);
    let (pe, pn) = (predicted[(0, 0)].sqrt(), predicted[(1, 1)].sqrt());
    let (ee, en) = (empirical[(0, 0)].sqrt(), empirical[(1, 1)].sqrt());
    let share = f64::from(inside) / f64::from(n);
    eprintln!("one view at 5 km: sigma east {ee:.1} m (predicted {pe:.1}), north {en:.1} m (predicted {pn:.1}); {:.1} % inside the 95 % ellipse", 100.0 * share);
    assert!((ee / pe - 1.0).abs() < 0.15 && (en / pn - 1.0).abs() < 0.15, "east {ee} vs {pe}, north {en} vs {pn}");
    assert!((0.92..0.98).contains(&share), "{share} inside the 95 % ellipse");
}

/// The horizontal errors (m) over `seeds` flights of `views` bearings spread over `baseline` m,
/// with the ground's altitude as a prior (`ground_prior`) or the rays alone.
fn flights(views: usize, baseline: f64, seeds: u64, u: &Uncertainty, ground_prior: bool) -> Vec<f64> {
    let fire = Vector3::from(FIRE);
    let sigma = (u.bearing_rad.powi(2) + u.tilt_rad.powi(2).max(u.heading_rad.powi(2))).sqrt();
    let cfg = TriangulateConfig { ground: Some((0.0, u.ground_m)), ..TriangulateConfig::default() };
    let mut errors: Vec<f64> = (0..seeds)
        .map(|seed| {
            let mut rng = StdRng::seed_from_u64(seed);
            let ground = u.ground_m * gauss(&mut rng);
            let bearings: Vec<Bearing> = (0..views)
                .map(|i| {
                    let x = -baseline / 2.0 + baseline * i as f64 / (views - 1) as f64;
                    let (pose, mount) = vehicle(x);
                    let (reported, a, e) = measured(&mut rng, &pose, &mount, u);
                    Bearing { ray: reported.ray(&mount, a, e), sigma_rad: sigma }
                })
                .collect();
            let cfg = TriangulateConfig { ground: ground_prior.then_some((ground, u.ground_m)), ..cfg };
            let fix = triangulate(&bearings, &cfg).expect("fix");
            (fix.point - fire).xy().norm()
        })
        .collect();
    errors.sort_by(f64::total_cmp);
    errors
}

#[test]
fn ten_bearings_over_500_m_at_5_km_locate_the_fire_within_50_m() {
    let u = noise();
    let hover = flights(10, 0.0, 400, &u, true);
    let errors = flights(10, 500.0, 400, &u, true);
    let rays_alone = flights(10, 500.0, 400, &u, false);
    let stats = |e: &[f64]| {
        let p = |q| percentile(e, q);
        format!("median {:.1} m, p90 {:.1}, p95 {:.1}, max {:.1}", p(50.0), p(90.0), p(95.0), e[e.len() - 1])
    };
    eprintln!("10 views from one place (hovering), 400 seeds: {}", stats(&hover));
    eprintln!("10 views over 500 m at 5 km, 400 seeds: {}", stats(&errors));
    eprintln!("the same, the rays alone (no ground prior): {}", stats(&rays_alone));
    assert!(percentile(&errors, 90.0) < 50.0, "{}", stats(&errors));
    // the baseline adds to what the ground gives: less error than hovering, and alone a fix
    assert!(percentile(&errors, 50.0) < percentile(&hover, 50.0), "{} vs {}", stats(&errors), stats(&hover));
    assert!(percentile(&rays_alone, 50.0) < 500.0, "{}", stats(&rays_alone));
}
