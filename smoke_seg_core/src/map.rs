//! The map picture of geolocation: each source's camera track, its bearings drawn
//! from the camera along the ground, and each located fire with its 95 % error ellipse, north
//! up, with a scale bar. Written by `smoke_seg replay --map` and `smoke_seg_fuse -p map_path:=`.

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_circle_mut, draw_hollow_circle_mut, draw_line_segment_mut};
use nalgebra::{Matrix2, Vector2, Vector3};
use smoke_seg_geo::{EnuFrame, Geodetic};
use smoke_seg_infer::sheet::draw_text;
use smoke_seg_msgs::smoke_seg_msgs::{SmokeBearing, SmokeLocation};

use crate::fuse::ray_of;

const SIZE: u32 = 900;
const MARGIN: f64 = 60.0;
/// Colours of the sources' tracks and bearings, in turn.
const COLOURS: [[u8; 3]; 6] =
    [[31, 119, 180], [44, 160, 44], [148, 103, 189], [140, 86, 75], [23, 190, 207], [188, 189, 34]];
const FIRE: [u8; 3] = [214, 39, 40];
/// The 95 % quantile of the chi-squared distribution with two degrees of freedom.
const CHI2_95: f64 = 5.991;

/// What a map shows: bearings by source (name, bearings), and the fires located.
pub struct MapInput<'a> {
    pub title: &'a str,
    pub sources: Vec<(String, Vec<SmokeBearing>)>,
    pub fires: Vec<SmokeLocation>,
}

/// East-north metres of the map's frame to pixels.
struct View {
    origin: Vector2<f64>,
    scale: f64,
}

impl View {
    fn px(&self, p: &Vector2<f64>) -> (f32, f32) {
        let d = (p - self.origin) * self.scale;
        ((MARGIN + d.x) as f32, (f64::from(SIZE) - MARGIN - d.y) as f32)
    }
}

fn enu_of(frame: &EnuFrame, lat: f64, lon: f64, alt: f64) -> Vector3<f64> {
    frame.to_enu(Geodetic { lat_deg: lat, lon_deg: lon, alt_m: alt })
}

/// The picture; `None` when there is nothing to draw.
pub fn map_picture(input: &MapInput<'_>) -> Option<RgbImage> {
    let first = input.sources.iter().flat_map(|(_, b)| b.first()).next();
    let datum = match (first, input.fires.first()) {
        (Some(b), _) => Geodetic { lat_deg: b.latitude, lon_deg: b.longitude, alt_m: 0.0 },
        (None, Some(f)) => Geodetic { lat_deg: f.latitude, lon_deg: f.longitude, alt_m: 0.0 },
        (None, None) => return None,
    };
    let frame = EnuFrame::new(datum);
    let cameras: Vec<Vec<Vector3<f64>>> = input
        .sources
        .iter()
        .map(|(_, bs)| bs.iter().map(|b| enu_of(&frame, b.latitude, b.longitude, b.altitude)).collect())
        .collect();
    let fires: Vec<(Vector3<f64>, Matrix2<f64>)> = input
        .fires
        .iter()
        .map(|f| {
            let c = &f.position_covariance;
            (enu_of(&frame, f.latitude, f.longitude, f.altitude), Matrix2::new(c[0], c[1], c[3], c[4]))
        })
        .collect();
    // the extent: cameras and fires with their ellipses
    let mut pts: Vec<Vector2<f64>> = cameras.iter().flatten().map(|p| p.xy()).collect();
    for (p, c) in &fires {
        let r = (CHI2_95 * c.trace().max(0.0)).sqrt();
        pts.extend([p.xy() + Vector2::new(r, r), p.xy() - Vector2::new(r, r)]);
    }
    let (lo, hi) = pts.iter().fold((pts[0], pts[0]), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
    let span = (hi - lo).max().max(100.0) * 1.1;
    let centre = (lo + hi) / 2.0;
    let scale = (f64::from(SIZE) - 2.0 * MARGIN) / span;
    let view = View { origin: centre - Vector2::new(span / 2.0, span / 2.0), scale };
    let mut img = RgbImage::from_pixel(SIZE, SIZE, Rgb([250, 250, 247]));
    let far = span * 2.0;
    // bearings end where they reach the (first) fire's altitude
    let ground = fires.first().map_or(0.0, |(p, _)| p.z);

    for (k, ((name, bearings), cams)) in input.sources.iter().zip(&cameras).enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        let faint = colour.map(|c| ((u16::from(c) + 2 * 250) / 3) as u8);
        for b in bearings {
            let ray = ray_of(b, &frame);
            // to the fire's altitude, or across the map
            let length = if ray.dir.z < -1e-6 { ((ground - ray.origin.z) / ray.dir.z).clamp(0.0, far) } else { far };
            let end = ray.origin + ray.dir * length;
            draw_line_segment_mut(&mut img, view.px(&ray.origin.xy()), view.px(&end.xy()), Rgb(faint));
        }
        // a camera track breaks where the vehicle jumped (another leg, another fire): a gap five
        // times the median one
        let mut gaps: Vec<f64> = cams.windows(2).map(|w| (w[1] - w[0]).xy().norm()).collect();
        gaps.sort_by(f64::total_cmp);
        let jump = gaps.get(gaps.len() / 2).map_or(f64::INFINITY, |g| 5.0 * g.max(1.0));
        for w in cams.windows(2).filter(|w| (w[1] - w[0]).xy().norm() < jump) {
            draw_line_segment_mut(&mut img, view.px(&w[0].xy()), view.px(&w[1].xy()), Rgb(colour));
        }
        if let Some(p) = cams.last() {
            let (x, y) = view.px(&p.xy());
            draw_filled_circle_mut(&mut img, (x as i32, y as i32), 4, Rgb(colour));
            draw_text(&mut img, x as i32 + 6, y as i32 - 4, name, colour, 1);
        }
    }
    draw_fires(&mut img, &view, &fires, &input.fires);
    draw_text(&mut img, 10, 10, input.title, [20, 20, 20], 2);
    scale_bar(&mut img, span);
    Some(img)
}

/// The 95 % ellipse of a 2x2 east-north covariance.
fn draw_ellipse(img: &mut RgbImage, view: &View, centre: &Vector2<f64>, c: &Matrix2<f64>) {
    let eig = c.symmetric_eigen();
    let axes = eig.eigenvalues.map(|v| (v.max(0.0) * CHI2_95).sqrt());
    let mut last = None;
    for i in 0..=72 {
        let a = f64::from(i) * std::f64::consts::TAU / 72.0;
        let p = centre + eig.eigenvectors * Vector2::new(axes[0] * a.cos(), axes[1] * a.sin());
        let q = view.px(&p);
        if let Some(l) = last {
            draw_line_segment_mut(img, l, q, Rgb(FIRE));
        }
        last = Some(q);
    }
}

/// The map as GeoJSON (RFC 7946: WGS84 longitude, latitude, altitude), written beside the
/// picture: each source's camera track as a `LineString` (`kind` `camera_track`, its `source`
/// and bearing count) and each fire as a `Point` (`kind` `fire`, its track id, bearings used and
/// rejected, whether triangulated, baseline, range, and the standard deviations east, north and
/// up in metres), for GIS tools and web maps.
pub fn map_geojson(input: &MapInput<'_>) -> serde_json::Value {
    use serde_json::json;
    let mut features = Vec::new();
    for (source, bearings) in &input.sources {
        let mut line: Vec<[f64; 3]> = Vec::new();
        for b in bearings {
            let p = [b.longitude, b.latitude, b.altitude];
            if line.last() != Some(&p) {
                line.push(p);
            }
        }
        if line.is_empty() {
            continue;
        }
        let geometry = if line.len() == 1 {
            json!({"type": "Point", "coordinates": line[0]})
        } else {
            json!({"type": "LineString", "coordinates": line})
        };
        let properties = json!({"kind": "camera_track", "source": source, "bearings": bearings.len()});
        features.push(json!({"type": "Feature", "geometry": geometry, "properties": properties}));
    }
    for f in &input.fires {
        let c = &f.position_covariance;
        let properties = json!({
            "kind": "fire", "track_id": f.track_id, "bearing_count": f.bearing_count,
            "rejected_count": f.rejected_count, "triangulated": f.triangulated, "baseline_m": f.baseline,
            "range_m": f.range, "sigma_east_m": c[0].max(0.0).sqrt(), "sigma_north_m": c[4].max(0.0).sqrt(),
            "sigma_up_m": c[8].max(0.0).sqrt(), "stamp": f.header.stamp.as_secs_f64(),
        });
        let geometry = json!({"type": "Point", "coordinates": [f.longitude, f.latitude, f.altitude]});
        features.push(json!({"type": "Feature", "geometry": geometry, "properties": properties}));
    }
    json!({"type": "FeatureCollection", "name": input.title, "features": features})
}

/// The GeoJSON file beside a map picture: `map.png` -> `map.geojson`.
pub fn geojson_path(picture: &std::path::Path) -> std::path::PathBuf {
    picture.with_extension("geojson")
}

/// Writes the picture and, beside it, the GeoJSON (each whole or not at all: a temporary file
/// renamed); `Ok(false)` when there is nothing to draw.
pub fn write_map(path: &std::path::Path, input: &MapInput<'_>) -> std::io::Result<bool> {
    let Some(img) = map_picture(input) else { return Ok(false) };
    let json = serde_json::to_vec_pretty(&map_geojson(input)).map_err(std::io::Error::other)?;
    use smoke_seg_infer::files::{write_atomic, write_bytes_atomic};
    write_atomic(path, |tmp| img.save_with_format(tmp, image::ImageFormat::Png).map_err(std::io::Error::other))?;
    write_bytes_atomic(&geojson_path(path), json)?;
    Ok(true)
}

/// Each located fire: its 95 % ellipse, a mark and its label (in full for a few fires, by
/// number for many).
fn draw_fires(img: &mut RgbImage, view: &View, fires: &[(Vector3<f64>, Matrix2<f64>)], located: &[SmokeLocation]) {
    for ((p, c), f) in fires.iter().zip(located) {
        draw_ellipse(img, view, &p.xy(), c);
        let (x, y) = view.px(&p.xy());
        draw_filled_circle_mut(img, (x as i32, y as i32), 5, Rgb(FIRE));
        draw_hollow_circle_mut(img, (x as i32, y as i32), 8, Rgb(FIRE));
        let sigma = (c.trace().max(0.0) / 2.0).sqrt();
        // a few fires are labelled in full, many by number
        let label = if located.len() <= 4 {
            format!(
                "fire {}: {:.5}, {:.5} +-{sigma:.0} m ({} bearings)",
                f.track_id, f.latitude, f.longitude, f.bearing_count
            )
        } else {
            f.track_id.to_string()
        };
        draw_text(img, x as i32 + 10, y as i32 + 6, &label, FIRE, 1);
    }
}

/// A scale bar of a round length and a north arrow, bottom left.
fn scale_bar(img: &mut RgbImage, span_m: f64) {
    let target = span_m / 4.0;
    let step = 10f64.powf(target.log10().floor());
    let metres = [1.0, 2.0, 5.0].iter().map(|m| m * step).filter(|m| *m <= target).fold(step, f64::max);
    let px = metres * (f64::from(SIZE) - 2.0 * MARGIN) / span_m;
    let y = (SIZE - 25) as f32;
    let ink = Rgb([20, 20, 20]);
    draw_line_segment_mut(img, (20.0, y), (20.0 + px as f32, y), ink);
    for x in [20.0, 20.0 + px as f32] {
        draw_line_segment_mut(img, (x, y - 5.0), (x, y + 5.0), ink);
    }
    let label = if metres >= 1000.0 { format!("{} km", metres / 1000.0) } else { format!("{metres} m") };
    draw_text(img, 24, (SIZE - 42) as i32, &label, [20, 20, 20], 1);
    let x = (SIZE - 30) as f32;
    draw_line_segment_mut(img, (x, 70.0), (x, 40.0), ink);
    draw_line_segment_mut(img, (x, 40.0), (x - 6.0, 50.0), ink);
    draw_line_segment_mut(img, (x, 40.0), (x + 6.0, 50.0), ink);
    draw_text(img, x as i32 - 3, 26, "N", [20, 20, 20], 1);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_map_shows_the_tracks_bearings_and_the_fire_where_they_are() {
        let frame = EnuFrame::new(Geodetic { lat_deg: 38.0, lon_deg: -120.0, alt_m: 0.0 });
        let fire = Vector3::new(0.0, 5000.0, 0.0);
        let bearings: Vec<SmokeBearing> = (0..5)
            .map(|i| {
                let cam = Vector3::new(f64::from(i) * 100.0, 0.0, 400.0);
                let g = frame.to_geodetic(cam);
                let d = (fire - cam).normalize();
                SmokeBearing {
                    track_id: 1,
                    confirmed: true,
                    latitude: g.lat_deg,
                    longitude: g.lon_deg,
                    altitude: g.alt_m,
                    azimuth: d.x.atan2(d.y),
                    elevation: d.z.asin(),
                    sigma: 1e-3,
                }
            })
            .collect();
        let g = frame.to_geodetic(fire);
        let located = SmokeLocation {
            latitude: g.lat_deg,
            longitude: g.lon_deg,
            position_covariance: [400.0, 0.0, 0.0, 0.0, 2500.0, 0.0, 0.0, 0.0, 1.0],
            bearing_count: 5,
            ..Default::default()
        };
        let img = map_picture(&MapInput { title: "t", sources: vec![("uav1".into(), bearings)], fires: vec![located] })
            .expect("a map");
        // the fire's red is drawn, north of the cameras' blue
        let find = |c: [u8; 3]| {
            let ys: Vec<u32> = img.enumerate_pixels().filter(|(_, _, p)| p.0 == c).map(|(_, y, _)| y).collect();
            ys.iter().sum::<u32>() as f64 / ys.len().max(1) as f64
        };
        let (fire_y, cam_y) = (find(FIRE), find(COLOURS[0]));
        assert!(fire_y > 0.0 && cam_y > 0.0);
        assert!(fire_y < cam_y, "north is up: fire at row {fire_y}, cameras at {cam_y}");
        assert!(map_picture(&MapInput { title: "t", sources: vec![], fires: vec![] }).is_none());
    }

    #[test]
    fn the_geojson_holds_each_camera_track_and_each_fire_in_lon_lat_order() {
        let b =
            |lat: f64, lon: f64| SmokeBearing { latitude: lat, longitude: lon, altitude: 400.0, ..Default::default() };
        let fire = SmokeLocation {
            track_id: 7,
            latitude: 38.05,
            longitude: -120.01,
            altitude: 12.0,
            position_covariance: [400.0, 0.0, 0.0, 0.0, 2500.0, 0.0, 0.0, 0.0, 9.0],
            bearing_count: 5,
            triangulated: true,
            ..Default::default()
        };
        let input = MapInput {
            title: "t",
            sources: vec![("uav1".into(), vec![b(38.0, -120.0), b(38.0, -120.0), b(38.001, -120.0)])],
            fires: vec![fire],
        };
        let g = map_geojson(&input);
        assert_eq!(g["type"], "FeatureCollection");
        let track = &g["features"][0];
        assert_eq!(track["geometry"]["type"], "LineString");
        assert_eq!(track["geometry"]["coordinates"].as_array().map(Vec::len), Some(2), "repeated positions once");
        assert_eq!(track["geometry"]["coordinates"][0], serde_json::json!([-120.0, 38.0, 400.0]), "longitude first");
        let f = &g["features"][1];
        assert_eq!(f["geometry"]["coordinates"], serde_json::json!([-120.01, 38.05, 12.0]));
        assert_eq!(
            (f["properties"]["track_id"].as_u64(), f["properties"]["sigma_north_m"].as_f64()),
            (Some(7), Some(50.0))
        );
        let dir = std::env::temp_dir().join(format!("smoke_seg_map_{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let png = dir.join("map.png");
        assert!(write_map(&png, &input).expect("written"));
        let back: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("map.geojson")).expect("geojson")).expect("json");
        assert_eq!(back, g);
        assert!(image::open(&png).is_ok());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
