//! Many views: the bearings of one plume from different positions intersected by weighted least
//! squares. Each ray's perpendicular miss distance is weighted by its angular standard deviation
//! at the current range (iteratively reweighted); an optional ground altitude adds its prior.
//! Outliers (a bearing on another smoke column, a bad attitude) are found by consensus first, as
//! RANSAC does but over every pair: each pair's intersection counts the rays that pass it within
//! `outlier_sigmas`; the largest such set is solved, its agreement checked again, and the rest
//! reported as rejected. The covariance is the inverse of the normal matrix.

use nalgebra::{Matrix3, Vector3};

use crate::pose::Ray;

/// One bearing: its ray in ENU and the standard deviation of its direction (radians: bearing
/// and attitude together).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bearing {
    pub ray: Ray,
    pub sigma_rad: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangulateConfig {
    /// The ground's ENU altitude and its standard deviation, a prior on the fix's height (a
    /// fire burns on the ground); `None`: the rays alone.
    pub ground: Option<(f64, f64)>,
    /// A ray whose miss angle exceeds this many of its standard deviations is an outlier.
    pub outlier_sigmas: f64,
    /// Reweighting rounds per solve.
    pub iterations: usize,
}

impl Default for TriangulateConfig {
    fn default() -> Self {
        TriangulateConfig { ground: None, outlier_sigmas: 4.0, iterations: 8 }
    }
}

/// The fix: ENU position, covariance, the bearings used and dropped, the baseline between the
/// used rays' origins (m), and the used rays' RMS miss angle (radians).
#[derive(Clone, Debug, PartialEq)]
pub struct Fix {
    pub point: Vector3<f64>,
    pub covariance: Matrix3<f64>,
    pub used: Vec<usize>,
    pub rejected: Vec<usize>,
    pub baseline_m: f64,
    pub rms_miss_rad: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TriangulateError {
    #[error("{0} bearing(s): at least two from different positions are needed")]
    TooFew(usize),
    #[error("the bearings are parallel or from one place (baseline {baseline_m:.1} m): no intersection")]
    Degenerate { baseline_m: f64 },
    #[error("no two of the {0} bearings agree on a point")]
    Disagree(usize),
}

/// The projector onto the plane normal to `d` (unit): the perpendicular part of a vector.
fn perpendicular(d: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::identity() - d * d.transpose()
}

/// A ray's range before any fix: to the ground prior where the ray descends to it, else a
/// kilometre (the weights only need the right scale).
fn initial_range(ray: &Ray, cfg: &TriangulateConfig) -> f64 {
    match cfg.ground {
        Some((z, _)) if ray.dir.z < -1e-6 && z < ray.origin.z => (z - ray.origin.z) / ray.dir.z,
        _ => 1000.0,
    }
}

/// Weighted least squares of the rays `used` (weights from the ranges to `guess`, or from
/// [`initial_range`] when `None`).
fn solve(
    bearings: &[Bearing],
    used: &[usize],
    guess: Option<&Vector3<f64>>,
    cfg: &TriangulateConfig,
) -> Option<(Vector3<f64>, Matrix3<f64>)> {
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for &i in used {
        let Bearing { ray, sigma_rad } = bearings[i];
        let range = guess.map_or_else(|| initial_range(&ray, cfg), |g| (g - ray.origin).norm()).max(1.0);
        let w = 1.0 / (sigma_rad * range).powi(2);
        let p = perpendicular(&ray.dir) * w;
        a += p;
        b += p * ray.origin;
    }
    if let Some((z, sigma)) = cfg.ground {
        let w = 1.0 / (sigma * sigma);
        a[(2, 2)] += w;
        b[2] += w * z;
    }
    let inv = a.try_inverse()?;
    // a near-singular system (parallel rays) inverts to huge numbers: refused
    let condition = a.norm() * inv.norm();
    (condition.is_finite() && condition < 1e12).then(|| (inv * b, inv))
}

/// The angle between a ray and the direction from its origin to `p` (pi when behind it).
fn miss_angle(ray: &Ray, p: &Vector3<f64>) -> f64 {
    let to = p - ray.origin;
    let cos = (to.dot(&ray.dir) / to.norm().max(1e-12)).clamp(-1.0, 1.0);
    cos.acos()
}

fn baseline(bearings: &[Bearing], used: &[usize]) -> f64 {
    let mut best = 0f64;
    for (k, &i) in used.iter().enumerate() {
        for &j in &used[k + 1..] {
            best = best.max((bearings[i].ray.origin - bearings[j].ray.origin).norm());
        }
    }
    best
}

/// The rays that pass `p` within `cfg.outlier_sigmas` of their standard deviation, in front.
fn agreeing(bearings: &[Bearing], p: &Vector3<f64>, cfg: &TriangulateConfig) -> Vec<usize> {
    (0..bearings.len())
        .filter(|&i| miss_angle(&bearings[i].ray, p) <= cfg.outlier_sigmas * bearings[i].sigma_rad)
        .collect()
}

/// The largest set of rays that agree on one pair's intersection (pairs strided beyond
/// [`MAX_PAIRS`]); ties go to the smaller sum of squared normalised misses.
fn consensus(bearings: &[Bearing], cfg: &TriangulateConfig) -> Option<Vec<usize>> {
    let n = bearings.len();
    let pairs: Vec<(usize, usize)> = (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).collect();
    let stride = pairs.len().div_ceil(MAX_PAIRS).max(1);
    let mut best: Option<(usize, f64, Vec<usize>)> = None;
    for &(i, j) in pairs.iter().step_by(stride) {
        let Some((p, _)) = refine(bearings, &[i, j], cfg) else { continue };
        let set = agreeing(bearings, &p, cfg);
        let cost: f64 = set.iter().map(|&k| (miss_angle(&bearings[k].ray, &p) / bearings[k].sigma_rad).powi(2)).sum();
        if best.as_ref().is_none_or(|(len, c, _)| set.len() > *len || (set.len() == *len && cost < *c)) {
            best = Some((set.len(), cost, set));
        }
    }
    best.map(|(_, _, set)| set)
}

/// Pairs tried for the consensus at most (all of them up to 64 bearings).
const MAX_PAIRS: usize = 2016;

/// The reweighted least-squares fix of the rays `used`.
fn refine(bearings: &[Bearing], used: &[usize], cfg: &TriangulateConfig) -> Option<(Vector3<f64>, Matrix3<f64>)> {
    let (mut point, mut cov) = solve(bearings, used, None, cfg)?;
    for _ in 0..cfg.iterations {
        (point, cov) = solve(bearings, used, Some(&point), cfg)?;
    }
    Some((point, cov))
}

/// The bearings' intersection (see the module notes).
pub fn triangulate(bearings: &[Bearing], cfg: &TriangulateConfig) -> Result<Fix, TriangulateError> {
    if bearings.len() < 2 {
        return Err(TriangulateError::TooFew(bearings.len()));
    }
    let all: Vec<usize> = (0..bearings.len()).collect();
    let degenerate = |used: &[usize]| TriangulateError::Degenerate { baseline_m: baseline(bearings, used) };
    let mut used = consensus(bearings, cfg).ok_or_else(|| degenerate(&all))?;
    if used.len() < 2 {
        return Err(TriangulateError::Disagree(bearings.len()));
    }
    let (mut point, mut cov) = refine(bearings, &used, cfg).ok_or_else(|| degenerate(&used))?;
    // the refined fix may take in rays the pair's missed, or lose some: settle the set
    for _ in 0..3 {
        let again = agreeing(bearings, &point, cfg);
        if again == used || again.len() < 2 {
            break;
        }
        used = again;
        (point, cov) = refine(bearings, &used, cfg).ok_or_else(|| degenerate(&used))?;
    }
    let rms =
        (used.iter().map(|&i| miss_angle(&bearings[i].ray, &point).powi(2)).sum::<f64>() / used.len() as f64).sqrt();
    let rejected = all.into_iter().filter(|i| !used.contains(i)).collect();
    Ok(Fix { point, covariance: cov, baseline_m: baseline(bearings, &used), used, rejected, rms_miss_rad: rms })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toward(from: Vector3<f64>, to: Vector3<f64>, sigma_rad: f64) -> Bearing {
        Bearing { ray: Ray { origin: from, dir: (to - from).normalize() }, sigma_rad }
    }

    #[test]
    fn exact_rays_meet_at_the_target_and_an_outlier_is_dropped() {
        let fire = Vector3::new(100.0, 5000.0, 0.0);
        let mut b: Vec<Bearing> =
            (0..6).map(|i| toward(Vector3::new(-250.0 + 100.0 * f64::from(i), 0.0, 400.0), fire, 1e-3)).collect();
        let fix = triangulate(&b, &TriangulateConfig::default()).expect("fix");
        assert!((fix.point - fire).norm() < 1e-6, "{}", fix.point);
        assert!((fix.baseline_m - 500.0).abs() < 1e-9 && fix.rejected.is_empty());
        // a seventh bearing toward another smoke column 800 m away
        b.push(toward(Vector3::new(0.0, 100.0, 400.0), Vector3::new(900.0, 5000.0, 0.0), 1e-3));
        let fix = triangulate(&b, &TriangulateConfig::default()).expect("fix");
        assert_eq!(fix.rejected, vec![6]);
        assert!((fix.point - fire).norm() < 1e-6, "{}", fix.point);
        // parallel rays have no intersection; one ray is too few
        let parallel = [
            toward(Vector3::zeros(), Vector3::new(0.0, 1.0, 0.0), 1e-3),
            toward(Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.0, 2.0, 0.0), 1e-3),
        ];
        assert!(matches!(
            triangulate(&parallel, &TriangulateConfig::default()),
            Err(TriangulateError::Degenerate { .. })
        ));
        assert_eq!(triangulate(&b[..1], &TriangulateConfig::default()), Err(TriangulateError::TooFew(1)));
    }
}
