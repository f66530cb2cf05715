//! Issue 26: from the node's plume bases to fires on the map, against real peers. An rclpy peer
//! flies the node (NavSatFix + Imu + images) and reads `~/fire_locations` with the colcon
//! classes; `smoke_seg replay` of the same bag gives the same estimates; three vehicles'
//! bearings fused by `smoke_seg_fuse` over DDS beat each vehicle's own.

use std::time::Duration;

use anyhow::{Context, Result};
use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use serde_json::Value;
use smoke_seg_core::bag::{BagSource, BagWriter};
use smoke_seg_core::fuse::{FuseConfig, Fuser};
use smoke_seg_geo::{EnuFrame, Geodetic, Mount, Pose};
use smoke_seg_msgs::builtin_interfaces::Time;
use smoke_seg_msgs::geometry_msgs::Quaternion;
use smoke_seg_msgs::sensor_msgs::{Image, Imu, NavSatFix, NavSatStatus};
use smoke_seg_msgs::smoke_seg_msgs::{SmokeBearing, SmokeBearingArray, SmokeLocation, SmokeLocationArray};
use smoke_seg_msgs::std_msgs::Header;
use smoke_seg_tests::{
    all_smoke_model, assert_quiet_log, cargo_bin, colcon_env, run_python_in_netns_with, scratch_dir, shared_dir,
    NO_NOVELTY_RULE,
};

/// The fire of the flight test: its ground altitude, and the orbit flown around it.
const GROUND: f64 = 100.0;
const ORBIT_M: f64 = 1500.0;
const FRAMES: usize = 8;

fn header(ns: i64, frame_id: &str) -> Header {
    Header { stamp: Time::from_nanos(ns), frame_id: frame_id.into() }
}

fn quaternion(q: &UnitQuaternion<f64>) -> Quaternion {
    Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }
}

/// The node's geolocation parameters for the flights: navsat_imu poses, the fire's ground, the
/// nominal camera, the alert's plumbing without the scenery rule (the all-smoke model).
fn flight_params() -> String {
    format!("-p pose_source:=navsat_imu -p ground_altitude:={GROUND} -p use_camera_info:=false {NO_NOVELTY_RULE}")
}

/// `tests/py/pose_peer.py` flies the node (the all-smoke model, [`flight_params`]) over `bag` in
/// a loopback-only namespace, with `extra` peer arguments: its report, and the node's log after
/// checking that it is quiet.
fn fly(dir: &std::path::Path, bag: &std::path::Path, extra: &[&str]) -> Result<(Value, String)> {
    let model = all_smoke_model()?;
    let node_args = format!("-p model_path:={} -r image_raw:=/camera/image_raw {}", model.display(), flight_params());
    let (node, log) = (cargo_bin("smoke_seg_node")?, dir.join("node.log"));
    let mut args = vec!["--node", node.to_str().context("p")?, "--node-args", &node_args];
    args.extend(["--bag", bag.to_str().context("p")?, "--log", log.to_str().context("p")?]);
    args.extend_from_slice(extra);
    let out = run_python_in_netns_with("pose_peer.py", &args, Duration::from_secs(300), &colcon_env()?)
        .with_context(|| format!("node log:\n{}", std::fs::read_to_string(&log).unwrap_or_default()))?;
    let r: Value = serde_json::from_str(out.lines().last().unwrap_or_default()).context("peer report")?;
    let node_log = std::fs::read_to_string(&log)?;
    assert_quiet_log(&node_log);
    Ok((r, node_log))
}

/// The depression of the all-smoke model's plume base (the bottom row's centre) in the nominal
/// 60-degree camera of a 960x540 frame.
fn base_elevation() -> f64 {
    let cam = smoke_seg_infer::camera::CameraModel::nominal(960, 540, 60f64.to_radians());
    cam.bearing(479.5, 539.0).1
}

/// The vehicle of view `i`: on the orbit, at the height from which the plume base's bearing
/// meets the fire, facing it; in WGS84 with its attitude in ENU at its own position.
fn orbit_pose(fire: &EnuFrame, i: usize) -> (Geodetic, UnitQuaternion<f64>) {
    let phi = (i as f64 * 12.0).to_radians();
    let height = ORBIT_M * (-base_elevation()).tan();
    let at = Vector3::new(ORBIT_M * phi.cos(), ORBIT_M * phi.sin(), height);
    let yaw = (-at.y).atan2(-at.x);
    let in_fire_frame = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
    let position = fire.to_geodetic(at);
    let here = EnuFrame::new(position);
    let turn = UnitQuaternion::from_matrix(&(here.rotation() * fire.rotation().transpose()));
    // the camera's bearing through the fire exactly: pitch the body by what the Earth's curve adds
    let pose = Pose { position: Vector3::zeros(), attitude: turn * in_fire_frame };
    let to_fire = here.to_enu(fire.datum);
    let (_, el) = pose.bearing_to(&Mount::default(), &to_fire);
    // a turn of a about body y (left) lowers every direction by a
    let pitch = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), base_elevation() - el);
    (position, turn * in_fire_frame * pitch)
}

/// The flight's bag: the first frames of the rm scene, each after two NavSatFix and two Imu
/// samples 20 ms either side of its stamp; no pose near the last frame; one NavSatFix without a
/// fix before the third.
fn write_flight_bag(dir: &std::path::Path, fire: &EnuFrame) -> Result<Option<Vec<i64>>> {
    let Some(shared) = shared_dir("geolocation") else { return Ok(None) };
    let mut src = BagSource::open(&shared.join("bags/figlib_rm_raw_bgr8"))?;
    let mut frames: Vec<Image> = Vec::new();
    src.for_each(|m| {
        if frames.len() < FRAMES && m.topic == "/camera/image_raw" {
            frames.push(smoke_seg_msgs::decode(&m.data).map_err(|e| anyhow::anyhow!("{e}"))?);
        }
        Ok::<(), anyhow::Error>(())
    })??;
    let mut out = BagWriter::create(dir)?;
    let mut stamps = Vec::new();
    for (i, mut img) in frames.into_iter().enumerate() {
        let t = 1_700_000_000_000_000_000 + i as i64 * 2_000_000_000;
        img.header.stamp = Time::from_nanos(t);
        let (g, q) = orbit_pose(fire, i);
        if i == 2 {
            let no_fix = NavSatFix {
                header: header(t - 30_000_000, "gps"),
                status: NavSatStatus { status: NavSatStatus::STATUS_NO_FIX, service: 1 },
                ..Default::default()
            };
            out.write_msg("/fix", (t - 30_000_000) as u64, &no_fix)?;
        }
        if i + 1 < FRAMES {
            for dt in [-20_000_000, 20_000_000] {
                let fix = NavSatFix {
                    header: header(t + dt, "gps"),
                    latitude: g.lat_deg,
                    longitude: g.lon_deg,
                    altitude: g.alt_m,
                    ..Default::default()
                };
                let imu =
                    Imu { header: header(t + dt, "base_link"), orientation: quaternion(&q), ..Default::default() };
                out.write_msg("/fix", (t - 25_000_000 + dt / 10) as u64, &fix)?;
                out.write_msg("/imu/data", (t - 24_000_000 + dt / 10) as u64, &imu)?;
            }
        }
        out.write_msg("/camera/image_raw", t as u64, &img)?;
        stamps.push(t);
    }
    out.finish()?;
    Ok(Some(stamps))
}

fn key(ns: i64) -> String {
    format!("{}.{:09}", ns.div_euclid(1_000_000_000), ns.rem_euclid(1_000_000_000))
}

fn error_m(fire: &EnuFrame, lat: f64, lon: f64, alt: f64) -> f64 {
    fire.to_enu(Geodetic { lat_deg: lat, lon_deg: lon, alt_m: alt }).norm()
}

#[test]
fn a_flight_over_dds_locates_the_fire_and_its_bag_replays_to_the_same_estimates() -> Result<()> {
    let dir = scratch_dir("geolocation_flight")?;
    let fire = EnuFrame::new(Geodetic { lat_deg: 34.1, lon_deg: -117.2, alt_m: GROUND });
    let bag = dir.join("flight");
    let Some(stamps) = write_flight_bag(&bag, &fire)? else { return Ok(()) };
    let model = all_smoke_model()?;
    let params = flight_params();
    let (r, _) = fly(&dir, &bag, &[])?;
    assert_eq!(r["sent"].as_array().map(Vec::len), Some(FRAMES), "{r}");
    // a bearing for every frame with a pose, none for the last (its pose is 2 s away)
    for (i, t) in stamps.iter().enumerate() {
        let b = &r["bearings"][key(*t)];
        assert_eq!(b.is_array(), i + 1 < FRAMES, "frame {i}: {b}");
    }
    let first = &r["bearings"][key(stamps[0])][0];
    let (g, _) = orbit_pose(&fire, 0);
    assert!((first["latitude"].as_f64().unwrap() - g.lat_deg).abs() < 1e-9, "{first}");
    // located from the third frame (the track is confirmed in 3 of 5) to the seventh
    let locs = r["locations"].as_array().context("locations")?;
    assert_eq!(locs.len(), FRAMES - 3, "{r}");
    for (n, l) in locs.iter().enumerate() {
        assert_eq!(l["stamp"], key(stamps[n + 2]), "{l}");
        assert_eq!(l["frame_id"], "wgs84");
        assert_eq!(l["bearings"].as_u64(), Some(n as u64 + 1), "{l}");
        assert_eq!(l["triangulated"], n > 0, "{l}");
        let e = error_m(
            &fire,
            l["latitude"].as_f64().unwrap(),
            l["longitude"].as_f64().unwrap(),
            l["altitude"].as_f64().unwrap(),
        );
        assert!(e < 0.05, "location {n} is {e:.3} m from the fire: {l}");
        let c = l["position_covariance"].as_array().unwrap();
        assert!(c[0].as_f64().unwrap() > 0.0 && c[4].as_f64().unwrap() > 0.0, "{l}");
        println!("live location {n}: {e:.4} m off, {} bearings, baseline {:.0} m", l["bearings"], l["baseline"]);
        let a = &r["alert"][key(stamps[n + 2])];
        assert_eq!(a["located"], true, "the alert carries the estimate: {a}");
        assert_eq!(a["location"]["latitude"], l["latitude"], "{a}");
        // and a sensor_msgs/NavSatFix of it, for map panels
        let fix = &r["fixes"][n];
        assert_eq!((fix["frame_id"].as_str(), fix["status"].as_i64()), (Some("fire_1"), Some(0)), "{fix}");
        assert_eq!((&fix["latitude"], fix["covariance_type"].as_u64()), (&l["latitude"], Some(3)), "{fix}");
    }
    assert_eq!(r["fixes"].as_array().map(Vec::len), Some(locs.len()), "a fix per location: {r}");
    // before the track was located the alert carries no location (an empty array)
    assert_eq!(r["alert"][key(stamps[1])]["located"], false, "{r}");
    let pose = &r["pose_status"];
    assert_eq!(pose["level"], 1, "WARN: the last image had no pose: {pose}");
    assert!(
        pose["message"].as_str().unwrap_or_default().contains("orientation is")
            || pose["message"].as_str().unwrap_or_default().contains("position is"),
        "{pose}"
    );
    assert_eq!(pose["values"]["images_pose_stale"], "1", "{pose}");
    assert_eq!(pose["values"]["images_with_pose"], (FRAMES - 1).to_string(), "{pose}");
    assert_eq!(pose["values"]["pose_messages_rejected"], "1", "the NavSatFix without a fix: {pose}");

    // the same bag through `smoke_seg replay`: the same estimates
    let replayed = dir.join("replayed");
    let smoke_seg = cargo_bin("smoke_seg")?;
    let mut cmd = std::process::Command::new(&smoke_seg);
    cmd.args(["replay", bag.to_str().context("p")?, "--out", replayed.to_str().context("p")?, "--quiet"]);
    let map = dir.join("map.png");
    cmd.args(["--model", model.to_str().context("p")?, "--map", map.to_str().context("p")?]);
    for p in params.split_whitespace().filter(|p| *p != "-p") {
        cmd.args(["-p", p]);
    }
    let o = cmd.output()?;
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("fire located (track 1)"), "{stdout}");
    assert!(stdout.contains("poses: 7 images with a pose, 1 without"), "{stdout}");
    let mut from_replay: Vec<SmokeLocation> = Vec::new();
    BagSource::open(&replayed)?.for_each(|m| {
        if m.topic == "/smoke_seg_node/fire_locations" {
            let a: SmokeLocationArray = smoke_seg_msgs::decode(&m.data).map_err(|e| anyhow::anyhow!("{e}"))?;
            from_replay.extend(a.locations);
        }
        Ok::<(), anyhow::Error>(())
    })??;
    assert_eq!(from_replay.len(), locs.len());
    for (a, b) in from_replay.iter().zip(locs) {
        assert!((a.latitude - b["latitude"].as_f64().unwrap()).abs() < 1e-10, "{a:?} vs live {b}");
        assert!((a.longitude - b["longitude"].as_f64().unwrap()).abs() < 1e-10, "{a:?} vs live {b}");
        assert_eq!(u64::from(a.bearing_count), b["bearings"].as_u64().unwrap());
    }
    let picture = image::open(&map).context("the replay's map")?.to_rgb8();
    assert_eq!(picture.dimensions(), (900, 900));
    // and the same as GeoJSON beside it: the camera's track and the fire where it is
    let geo: Value = serde_json::from_slice(&std::fs::read(map.with_extension("geojson"))?)?;
    let features = geo["features"].as_array().context("features")?;
    assert!(features.iter().any(|f| f["properties"]["kind"] == "camera_track"), "{geo}");
    let fire_point = features.iter().find(|f| f["properties"]["kind"] == "fire").context("a fire")?;
    let c = &fire_point["geometry"]["coordinates"];
    let e = error_m(&fire, c[1].as_f64().unwrap(), c[0].as_f64().unwrap(), c[2].as_f64().unwrap());
    assert!(e < 0.05, "the GeoJSON fire is {e:.3} m off: {fire_point}");
    Ok(())
}

/// A fleet's bearings of `FIRES` fires 10 km apart: three vehicles 120 degrees apart around
/// each, 5 km out at 400 m, each flying a 500 m leg across its line of sight with 10 bearings;
/// noise per bearing as the synthetic flights of docs/geolocation.md (1 pixel of a 1920-wide
/// 70-degree camera, 0.05 degrees of attitude, 1 m of position).
const FIRES: usize = 12;

fn fleet(frame: &EnuFrame, rng: &mut rand::rngs::StdRng) -> (Vec<Vector3<f64>>, Vec<Vec<SmokeBearingArray>>) {
    let pixel = (35f64.to_radians().tan() / 960.0).atan();
    let attitude = 0.05f64.to_radians();
    let sigma = pixel.hypot(attitude);
    let mut gauss = |s: f64| {
        let (u, v): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random_range(0.0..1.0));
        s * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    };
    let mut fires = Vec::new();
    let mut per_uav: Vec<Vec<SmokeBearingArray>> = vec![Vec::new(); 3];
    for f in 0..FIRES {
        let flat = Vector3::new(f as f64 * 10_000.0, 0.0, 0.0);
        let fire = frame.to_enu(Geodetic { alt_m: 0.0, ..frame.to_geodetic(flat) });
        fires.push(fire);
        for (k, uav) in per_uav.iter_mut().enumerate() {
            let theta = (k as f64 * 120.0 + f as f64 * 17.0).to_radians();
            let out = Vector3::new(theta.cos(), theta.sin(), 0.0);
            let across = Vector3::new(-theta.sin(), theta.cos(), 0.0);
            for j in 0..10 {
                let cam = fire + out * 5000.0 + across * (j as f64 * 50.0 - 225.0) + Vector3::new(0.0, 0.0, 400.0);
                let measured = cam + Vector3::new(gauss(1.0), gauss(1.0), gauss(2.0));
                let g = frame.to_geodetic(measured);
                let here = EnuFrame::new(g);
                let dir = here.rotation() * frame.rotation().transpose() * (fire - cam).normalize();
                let (az, el) = (dir.x.atan2(dir.y) + gauss(sigma), dir.z.asin() + gauss(sigma));
                let t = 1_700_000_000_000_000_000 + (f * 10 + j) as i64 * 1_000_000_000;
                uav.push(SmokeBearingArray {
                    header: header(t, "wgs84"),
                    bearings: vec![SmokeBearing {
                        track_id: f as u32 + 1,
                        confirmed: true,
                        latitude: g.lat_deg,
                        longitude: g.lon_deg,
                        altitude: g.alt_m,
                        azimuth: az,
                        elevation: el,
                        sigma,
                    }],
                });
            }
        }
    }
    (fires, per_uav)
}

/// Each true fire's error: the nearest location's horizontal distance.
fn errors(frame: &EnuFrame, fires: &[Vector3<f64>], located: &[(f64, f64, f64)]) -> Vec<f64> {
    fires
        .iter()
        .map(|f| {
            located
                .iter()
                .map(|(lat, lon, alt)| {
                    (frame.to_enu(Geodetic { lat_deg: *lat, lon_deg: *lon, alt_m: *alt }) - f).xy().norm()
                })
                .fold(f64::INFINITY, f64::min)
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn three_vehicles_fused_over_dds_locate_fires_better_than_any_one_of_them() -> Result<()> {
    let frame = EnuFrame::new(Geodetic { lat_deg: 38.5, lon_deg: -121.0, alt_m: 0.0 });
    let mut rng = rand::rngs::StdRng::seed_from_u64(26);
    let (fires, per_uav) = fleet(&frame, &mut rng);
    // each vehicle alone, through the same fuser
    let cfg = FuseConfig { gate_m: 1000.0, ..FuseConfig::default() };
    let mut alone = Vec::new();
    for msgs in &per_uav {
        let mut f = Fuser::default();
        for m in msgs {
            f.add(0, m, &cfg);
        }
        let got = f.fires(&cfg);
        assert_eq!(got.locations.len(), FIRES, "one vehicle's fires");
        let at: Vec<_> = got.locations.iter().map(|l| (l.latitude, l.longitude, l.altitude)).collect();
        alone.push(median(errors(&frame, &fires, &at)));
    }
    // the three over DDS
    let dir = scratch_dir("geolocation_fleet")?;
    let mut messages = Vec::new();
    for (k, msgs) in per_uav.iter().enumerate() {
        for m in msgs {
            messages.push(serde_json::json!({
                "topic": format!("/uav{}/smoke_seg_node/bearings", k + 1),
                "sec": m.header.stamp.sec, "nanosec": m.header.stamp.nanosec,
                "t": m.header.stamp.as_nanos(),
                "bearings": m.bearings,
            }));
        }
    }
    messages.sort_by_key(|m| m["t"].as_i64());
    let input = dir.join("bearings.json");
    std::fs::write(
        &input,
        serde_json::to_vec(&serde_json::json!({ "messages": messages, "expect_bearings": FIRES * 30 }))?,
    )?;
    let fuse = cargo_bin("smoke_seg_fuse")?;
    let log = dir.join("fuse.log");
    let map = dir.join("map.png");
    let fuse_args = format!(
        "-p bearing_topics:=[/uav1/smoke_seg_node/bearings,/uav2/smoke_seg_node/bearings,/uav3/smoke_seg_node/bearings] -p gate:=1000.0 -p publish_period:=0.5 -p map_path:={}",
        map.display()
    );
    let args = [
        "--fuse",
        fuse.to_str().context("p")?,
        "--fuse-args",
        &fuse_args,
        "--input",
        input.to_str().context("p")?,
        "--log",
        log.to_str().context("p")?,
    ];
    let out = run_python_in_netns_with("fuse_peer.py", &args, Duration::from_secs(200), &colcon_env()?)
        .with_context(|| format!("fuse log:\n{}", std::fs::read_to_string(&log).unwrap_or_default()))?;
    let r: Value = serde_json::from_str(out.lines().last().unwrap_or_default()).context("peer report")?;
    assert_quiet_log(&std::fs::read_to_string(&log)?);
    assert_eq!(r["fuse_exit"], 0, "{r}");
    let last = r["last"].as_array().context("no /fire_locations")?;
    assert_eq!(last.len(), FIRES, "one fused fire each: {r}");
    let at: Vec<_> = last
        .iter()
        .map(|l| (l["latitude"].as_f64().unwrap(), l["longitude"].as_f64().unwrap(), l["altitude"].as_f64().unwrap()))
        .collect();
    let fused = errors(&frame, &fires, &at);
    for l in last {
        assert!(l["bearings"].as_u64().unwrap() >= 27, "the three vehicles' bearings in each fire: {l}");
    }
    let fused_median = median(fused.clone());
    println!("median error over {FIRES} fires: each vehicle alone {alone:.1?} m, the three fused {fused_median:.1} m");
    let best = alone.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(fused_median < best, "fused {fused_median:.1} m against the best single vehicle's {best:.1} m");
    assert!(fused.iter().all(|e| *e < 50.0), "{fused:.1?}");
    assert_eq!(image::open(&map).context("the fuse node's map")?.to_rgb8().dimensions(), (900, 900));
    let geo: Value = serde_json::from_slice(&std::fs::read(map.with_extension("geojson")).context("map.geojson")?)?;
    let kinds =
        |k: &str| geo["features"].as_array().map_or(0, |f| f.iter().filter(|f| f["properties"]["kind"] == k).count());
    assert_eq!((kinds("camera_track"), kinds("fire")), (3, FIRES), "three vehicles' tracks and every fire: {geo}");
    Ok(())
}

#[test]
fn two_namespaced_nodes_and_the_fuse_node_wire_up_by_ns_alone() -> Result<()> {
    let dir = scratch_dir("geolocation_two_uavs")?;
    let fire = EnuFrame::new(Geodetic { lat_deg: 34.1, lon_deg: -117.2, alt_m: GROUND });
    let bag = dir.join("flight");
    if write_flight_bag(&bag, &fire)?.is_none() {
        return Ok(());
    }
    let model = all_smoke_model()?;
    // no remap: each node's relative defaults (image_raw, fix, imu/data) under its namespace
    let node_args = format!(
        "-p model_path:={} -p pose_source:=navsat_imu -p ground_altitude:={GROUND} -p use_camera_info:=false {NO_NOVELTY_RULE}",
        model.display()
    );
    let (node, fuse) = (cargo_bin("smoke_seg_node")?, cargo_bin("smoke_seg_fuse")?);
    let fuse_args = format!("-p ground_altitude:={GROUND}");
    let args = [
        "--node",
        node.to_str().context("p")?,
        "--node-args",
        &node_args,
        "--fuse",
        fuse.to_str().context("p")?,
        "--fuse-args",
        &fuse_args,
        "--bag",
        bag.to_str().context("p")?,
        "--log-dir",
        dir.to_str().context("p")?,
    ];
    let logs =
        || ["uav1", "uav2", "fuse"].map(|n| std::fs::read_to_string(dir.join(format!("{n}.log"))).unwrap_or_default());
    let out = run_python_in_netns_with("fleet_peer.py", &args, Duration::from_secs(300), &colcon_env()?)
        .with_context(|| format!("logs:\n{}", logs().join("\n")))?;
    let r: Value = serde_json::from_str(out.lines().last().unwrap_or_default()).context("peer report")?;
    for log in logs() {
        assert_quiet_log(&log);
    }
    assert!(logs()[0].contains("input topic=/uav1/image_raw") && logs()[1].contains("pose input topic=/uav2/fix"));
    assert_eq!(r["images"].as_u64(), Some(FRAMES as u64), "{r}");
    for u in ["uav1", "uav2"] {
        assert_eq!(
            r["bearings"][u].as_u64(),
            Some(FRAMES as u64 - 1),
            "{u}'s ~/bearings of every frame with a pose: {r}"
        );
    }
    let fires = r["fires"].as_array().context("no /fire_locations")?;
    assert_eq!(fires.len(), 1, "both vehicles' tracks are one fire: {r}");
    let f = &fires[0];
    let e = error_m(
        &fire,
        f["latitude"].as_f64().unwrap(),
        f["longitude"].as_f64().unwrap(),
        f["altitude"].as_f64().unwrap(),
    );
    assert!(e < 1.0, "the fused fire is {e:.2} m off: {f}");
    // the confirmed bearings of both vehicles: more than one vehicle's FRAMES - 3
    assert!(f["bearings"].as_u64().unwrap_or_default() > FRAMES as u64 - 3, "{f}");
    assert_eq!(r["exits"], serde_json::json!({"uav1": 0, "uav2": 0}), "{r}");
    assert_eq!(r["fuse_exit"], 0, "{r}");
    Ok(())
}

/// Every bearing (track id, azimuth, elevation) of a replayed bag's `~/bearings`.
fn replayed_bearings(bag: &std::path::Path) -> Result<Vec<(u32, f64, f64)>> {
    let mut out = Vec::new();
    BagSource::open(bag)?.for_each(|m| {
        if m.topic == "/smoke_seg_node/bearings" {
            let b: SmokeBearingArray = smoke_seg_msgs::decode(&m.data).map_err(|e| anyhow::anyhow!("{e}"))?;
            out.extend(b.bearings.iter().map(|b| (b.track_id, b.azimuth, b.elevation)));
        }
        Ok::<(), anyhow::Error>(())
    })??;
    Ok(out)
}

/// `smoke_seg replay` of `bag` with the flight's parameters and `extra`; its output bag.
fn replay_flight(bag: &std::path::Path, out: &std::path::Path, extra: &[&str]) -> Result<std::path::PathBuf> {
    let model = all_smoke_model()?;
    let mut cmd = std::process::Command::new(cargo_bin("smoke_seg")?);
    cmd.args(["replay", bag.to_str().context("p")?, "--out", out.to_str().context("p")?, "--quiet"]);
    cmd.args(["--model", model.to_str().context("p")?]);
    let params = flight_params();
    for p in params.split_whitespace().filter(|p| *p != "-p").chain(extra.iter().copied()) {
        cmd.args(["-p", p]);
    }
    let o = cmd.output()?;
    anyhow::ensure!(o.status.success(), "replay failed: {}", String::from_utf8_lossy(&o.stderr));
    Ok(out.to_path_buf())
}

#[test]
fn the_mounting_from_a_rosbags_tf_static_gives_the_bearings_of_the_same_mounting_in_parameters() -> Result<()> {
    let dir = scratch_dir("geolocation_tf_static")?;
    let fire = EnuFrame::new(Geodetic { lat_deg: 34.1, lon_deg: -117.2, alt_m: GROUND });
    let bag = dir.join("flight");
    if write_flight_bag(&bag, &fire)?.is_none() {
        return Ok(());
    }
    // a camera pitched down 4 deg, turned 3 deg right, rolled 1 deg, 30 cm ahead and 20 cm below
    let (roll, pitch, yaw) = (1f64.to_radians(), 4f64.to_radians(), (-3f64).to_radians());
    let with_tf = dir.join("flight_tf");
    let args: Vec<String> = [roll, pitch, yaw, 0.3, 0.0, -0.2].iter().map(|v| format!("{v:.17}")).collect();
    let mut a: Vec<&std::ffi::OsStr> = vec![bag.as_os_str(), with_tf.as_os_str()];
    a.extend(args.iter().map(std::ffi::OsStr::new));
    smoke_seg_tests::run_python("tf_bag.py", &a)?;
    let params = replayed_bearings(&replay_flight(
        &bag,
        &dir.join("out_params"),
        &["mount_roll_deg:=1.0", "mount_pitch_deg:=4.0", "mount_yaw_deg:=-3.0", "mount_x:=0.3", "mount_z:=-0.2"],
    )?)?;
    let tf = replayed_bearings(&replay_flight(&with_tf, &dir.join("out_tf"), &[])?)?;
    assert_eq!(params.len(), FRAMES - 1, "a bearing per frame with a pose: {params:?}");
    assert_eq!(tf.len(), params.len(), "{tf:?}");
    for (p, t) in params.iter().zip(&tf) {
        assert_eq!(p.0, t.0);
        assert!((p.1 - t.1).abs() < 1e-9 && (p.2 - t.2).abs() < 1e-9, "parameters {p:?} vs /tf_static {t:?}");
    }
    // the transforms are what made them so: without them (body_frame '') the zero mounting
    let ignored = replayed_bearings(&replay_flight(&with_tf, &dir.join("out_no_tf"), &["body_frame:="])?)?;
    assert!((ignored[0].2 - tf[0].2).abs() > 1e-3, "{ignored:?} vs {tf:?}");
    Ok(())
}

#[test]
fn a_live_node_takes_its_mounting_from_an_rclpy_tf_static() -> Result<()> {
    let dir = scratch_dir("geolocation_live_tf")?;
    let fire = EnuFrame::new(Geodetic { lat_deg: 34.1, lon_deg: -117.2, alt_m: GROUND });
    let bag = dir.join("flight");
    let Some(stamps) = write_flight_bag(&bag, &fire)? else { return Ok(()) };
    let (roll, pitch, yaw) = (1f64.to_radians(), 4f64.to_radians(), (-3f64).to_radians());
    let q = |q: UnitQuaternion<f64>| [q.i, q.j, q.k, q.w];
    let optical = UnitQuaternion::from_euler_angles(-std::f64::consts::FRAC_PI_2, 0.0, -std::f64::consts::FRAC_PI_2);
    let tf = serde_json::json!([
        ["base_link", "camera_link", [0.3, 0.0, -0.2], q(UnitQuaternion::from_euler_angles(roll, pitch, yaw))],
        ["camera_link", "camera_optical_frame", [0.0, 0.0, 0.0], q(optical)],
    ])
    .to_string();
    let (r, node_log) = fly(&dir, &bag, &["--tf-static", &tf])?;
    assert!(node_log.contains("camera mounting from the transforms"), "{node_log}");
    // the same mounting as parameters, through replay
    let params = replayed_bearings(&replay_flight(
        &bag,
        &dir.join("out_params"),
        &["mount_roll_deg:=1.0", "mount_pitch_deg:=4.0", "mount_yaw_deg:=-3.0", "mount_x:=0.3", "mount_z:=-0.2"],
    )?)?;
    assert_eq!(params.len(), FRAMES - 1);
    let mut live = Vec::new();
    for t in stamps.iter().take(params.len()) {
        let b = &r["bearings"][key(*t)][0];
        live.push((b["azimuth"].as_f64().context("azimuth")?, b["elevation"].as_f64().context("elevation")?));
    }
    for (l, p) in live.iter().zip(&params) {
        assert!(
            (l.0 - p.1).abs() < 1e-9 && (l.1 - p.2).abs() < 1e-9,
            "live /tf_static {live:?} vs parameters {params:?}"
        );
    }
    Ok(())
}
