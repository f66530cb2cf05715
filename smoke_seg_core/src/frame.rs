//! After inference, one frame's path to its messages, shared by the live node and bag replay:
//! segment (mask and regions) → temporal filter (per input) → bearings → messages.

use ndarray::ArrayView2;
use smoke_seg_infer::camera::{CameraError, CameraModel};
use smoke_seg_infer::decode::Pixels;
use smoke_seg_infer::postprocess::{segment, PostConfig, Segmentation};
use smoke_seg_infer::scenery::{FrameGeometry, ViewChange, ViewMonitor};
use smoke_seg_infer::temporal::{AlertState, TemporalConfig, TemporalFilter, TrackState};
use smoke_seg_msgs::sensor_msgs::{CameraInfo, Image};
use smoke_seg_msgs::smoke_seg_msgs::SmokeDetection;
use smoke_seg_msgs::std_msgs::Header;

use smoke_seg_geo::Mount;

use crate::locate::{locate_config, LocateConfig, Locator, PoseBuffer, PoseMissing, VehiclePose, WorldBearing};
use crate::messages::{frame_messages, BearingSource, FrameMessages, Located};
use crate::params::{NodeConfig, Tunables};

/// Everything known about one processed frame.
pub struct ProcessedFrame {
    pub segmentation: Segmentation,
    pub tracks: Vec<TrackState>,
    pub alert: AlertState,
    pub messages: FrameMessages,
    /// The frame and model-input sizes (the scenery memory's grid).
    pub geometry: FrameGeometry,
    /// The camera moved before this frame: its input's scenery memory started afresh.
    pub view_moved: bool,
    /// The view's offset in memory cells (with a pose; (0, 0) without one).
    pub view_shift: (i32, i32),
    /// Whether `~/alert` goes out for this frame: the alert changed, or `alert_period` passed.
    pub publish_alert: bool,
}

impl ProcessedFrame {
    /// The rgb8 overlay image (mask tinted, boxes; confirmed boxes yellow).
    pub fn overlay(&self, header: &Header, pixels: &Pixels<'_>) -> Image {
        let confirmed: Vec<bool> = self.tracks.iter().map(|t| t.confirmed).collect();
        let data = smoke_seg_infer::overlay::draw_overlay(pixels, &self.segmentation, &confirmed);
        let (w, h) = pixels.frame_size;
        Image {
            header: header.clone(),
            height: h as u32,
            width: w as u32,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: (w * 3) as u32,
            data,
        }
    }
}

/// The temporal filter's settings among the run-time ones.
pub fn temporal_config(t: &Tunables) -> TemporalConfig {
    TemporalConfig {
        k: t.confirm_k,
        n: t.confirm_n,
        min_overlap: t.track_min_overlap,
        clear_after_s: t.alert_clear_after,
        min_score: t.alert_min_score,
        scenery_window_s: t.scenery_window,
        habit: t.scenery_habit,
        min_novelty: t.alert_min_novelty,
        min_growth: t.alert_min_growth,
    }
}

/// The segmentation's settings among the run-time ones, with the model's threshold where the
/// parameter is unset.
fn post_config(t: &Tunables, model_threshold: f32) -> PostConfig {
    PostConfig { threshold: t.threshold_with(model_threshold), min_area_fraction: t.min_area_fraction }
}

/// Post-processing state: thresholds, one temporal filter per input, the model's name.
pub struct FrameProcessor {
    post: PostConfig,
    /// The loaded model's recommended threshold: the one in use while `threshold` is unset.
    model_threshold: f32,
    filters: Vec<TemporalFilter>,
    /// One per input: tells when its camera moved (the scenery memory then starts afresh).
    views: Vec<ViewMonitor>,
    /// One per input, with a pose: the world azimuth and elevation (radians) of the optical
    /// axis the scenery memory is keyed from.
    view_refs: Vec<Option<(f64, f64)>>,
    nominal_hfov: f64,
    camera_rectified: bool,
    /// The last camera_info refused, logged once until it changes.
    camera_error: Option<CameraError>,
    model_name: String,
    /// One per input (track ids are per input).
    locators: Vec<Locator>,
    locate: LocateConfig,
    /// One per input: its mounting from `/tf_static` / `/tf` when known (else `locate`'s, from
    /// the parameters).
    mounts: Vec<Option<Mount>>,
    /// `alert_period` in ns, and per input the last `~/alert` sent: (stamp ns, active, track).
    alert_period_ns: i64,
    alerts_sent: Vec<Option<(i64, bool, u32)>>,
}

/// An image's pose: geolocation off (no `pose_source`), none matched, or the vehicle's.
pub type PoseAt = Option<Result<VehiclePose, PoseMissing>>;

impl FrameProcessor {
    /// For a model whose recommended threshold is `model_threshold`, with `cfg`'s settings.
    pub fn new(cfg: &NodeConfig, model_threshold: f32, model_name: String, inputs: usize) -> Self {
        Self::with_tunables(&cfg.tunables, model_threshold, model_name, inputs)
    }

    pub fn with_tunables(t: &Tunables, model_threshold: f32, model_name: String, inputs: usize) -> Self {
        FrameProcessor {
            post: post_config(t, model_threshold),
            model_threshold,
            filters: (0..inputs.max(1)).map(|_| TemporalFilter::new(temporal_config(t))).collect(),
            views: (0..inputs.max(1)).map(|_| ViewMonitor::default()).collect(),
            view_refs: vec![None; inputs.max(1)],
            nominal_hfov: t.nominal_hfov_deg.to_radians(),
            camera_rectified: t.camera_rectified,
            camera_error: None,
            model_name,
            locators: (0..inputs.max(1)).map(|_| Locator::default()).collect(),
            locate: locate_config(t),
            mounts: vec![None; inputs.max(1)],
            alert_period_ns: (t.alert_period * 1e9) as i64,
            alerts_sent: vec![None; inputs.max(1)],
        }
    }

    /// Whether input `input`'s alert at `stamp` goes out: a change (raised, cleared, another
    /// track), `alert_period` since the last one sent, or stamps that went back (a replayed bag).
    fn alert_due(&mut self, input: usize, stamp: i64, alert: &AlertState) -> bool {
        let now = (stamp, alert.active, alert.track_id);
        let due = match self.alerts_sent[input] {
            None => true,
            Some((t, active, track)) => {
                active != alert.active || track != alert.track_id || stamp < t || stamp - t >= self.alert_period_ns
            }
        };
        if due {
            self.alerts_sent[input] = Some(now);
        }
        due
    }

    /// Input `input`'s mounting from the transforms (`None`: the `mount_*` parameters'); a
    /// change of source is logged.
    pub fn set_mount(&mut self, input: usize, mount: Option<Mount>) {
        let Some(m) = self.mounts.get_mut(input) else { return };
        if m.is_some() != mount.is_some() {
            let from = if mount.is_some() { "the transforms (/tf_static, /tf)" } else { "the mount_* parameters" };
            tracing::info!(input, "camera mounting from {from}");
        }
        *m = mount;
    }

    /// Input `input`'s location settings: the mounting from the transforms where known.
    fn locate_for(&self, input: usize) -> LocateConfig {
        match self.mounts.get(input).copied().flatten() {
            Some(mount) => LocateConfig { mount, ..self.locate },
            None => self.locate,
        }
    }

    /// Takes new run-time settings from the next frame on; the tracks carry over.
    pub fn retune(&mut self, t: &Tunables) {
        self.post = post_config(t, self.model_threshold);
        self.nominal_hfov = t.nominal_hfov_deg.to_radians();
        self.camera_rectified = t.camera_rectified;
        self.locate = locate_config(t);
        self.alert_period_ns = (t.alert_period * 1e9) as i64;
        for f in &mut self.filters {
            f.set_config(temporal_config(t));
        }
    }

    /// The pose of an image stamped `header` from `poses`, within `pose_tolerance`.
    pub fn pose_at(&self, poses: &PoseBuffer, header: &Header) -> Result<VehiclePose, PoseMissing> {
        poses.at(header.stamp.as_nanos(), self.locate.pose_tolerance_s)
    }

    pub fn model_name(&self) -> &str {
        &self.model_name
    }

    /// Processes one frame of input `input` (its probabilities at model resolution); the mask
    /// and boxes are at the camera frame's size. With a pose, the regions' bearings go into the
    /// world and the confirmed tracks are located.
    pub fn process(
        &mut self,
        input: usize,
        header: &Header,
        pixels: &Pixels<'_>,
        prob: ArrayView2<'_, f32>,
        camera_info: Option<&CameraInfo>,
        pose: &PoseAt,
    ) -> ProcessedFrame {
        let (w, h) = pixels.frame_size;
        let segmentation = segment(prob, w, h, &self.post);
        let input = input.min(self.filters.len() - 1);
        let geometry = FrameGeometry { frame: (w as u32, h as u32), model: (prob.ncols() as u32, prob.nrows() as u32) };
        let bearing = self.bearing_source(camera_info, w, h);
        let view_moved = match pose {
            Some(Ok(p)) => self.view_from_pose(input, p, &bearing, geometry),
            _ => self.view_moved(input, pixels),
        };
        let view_shift = self.filters[input].view_shift();
        let (tracks, alert) = self.filters[input].update(header.stamp.as_nanos(), geometry, &segmentation.regions);
        let messages = frame_messages(header, &segmentation, &tracks, &alert, &bearing, &self.model_name);
        let located = match pose {
            Some(Ok(pose)) => Some(self.locate(input, header, &messages.smoke_detections.detections, &bearing, pose)),
            _ => None,
        };
        let alert_location = self.locators[input].location_of(alert.track_id).filter(|_| alert.active).cloned();
        let messages = messages.with_location(located, alert_location);
        let publish_alert = self.alert_due(input, header.stamp.as_nanos(), &alert);
        ProcessedFrame { segmentation, tracks, alert, messages, geometry, view_moved, view_shift, publish_alert }
    }

    /// With a pose: input `input`'s view offset, in memory cells, from the direction its
    /// scenery memory is keyed from (the optical axis's world azimuth and elevation through the
    /// mounting; the cells' angles from the camera model at the image centre). A turn beyond a
    /// quarter of the view starts the memory afresh from the new direction (returns true).
    fn view_from_pose(&mut self, input: usize, pose: &VehiclePose, bearing: &BearingSource, g: FrameGeometry) -> bool {
        let at = smoke_seg_geo::pose::Pose { position: nalgebra::Vector3::zeros(), attitude: pose.attitude };
        let axis = at.ray(&self.locate_for(input).mount, 0.0, 0.0).dir;
        let (az, el) = (axis.x.atan2(axis.y), axis.z.atan2(axis.x.hypot(axis.y)));
        let Some((az0, el0)) = self.view_refs[input] else {
            self.view_refs[input] = Some((az, el));
            self.filters[input].set_view_shift((0, 0));
            return false;
        };
        let (cx, cy) = (f64::from(g.frame.0) / 2.0, f64::from(g.frame.1) / 2.0);
        let cell =
            f64::from(smoke_seg_infer::scenery::CELL_PIXELS) * f64::from(g.frame.0) / f64::from(g.model.0.max(1));
        let (a0, e0) = bearing.camera.bearing(cx, cy);
        let (a1, _) = bearing.camera.bearing(cx + cell, cy);
        let (_, e1) = bearing.camera.bearing(cx, cy + cell);
        let turned = (az - az0 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        let shift = ((turned / (a1 - a0).abs().max(1e-9)).round(), (-(el - el0) / (e1 - e0).abs().max(1e-9)).round());
        let (cols, rows) = g.grid();
        let (cols, rows) = (cols as f64, rows as f64);
        if shift.0.abs() > cols / 4.0 || shift.1.abs() > rows / 4.0 {
            tracing::info!(
                "input {input}: the camera turned {:.1} deg in azimuth, {:.1} in elevation; its scenery memory starts afresh",
                turned.to_degrees(),
                (el - el0).to_degrees()
            );
            self.view_refs[input] = Some((az, el));
            self.filters[input].restart_scenery();
            return true;
        }
        self.filters[input].set_view_shift((shift.0 as i32, shift.1 as i32));
        false
    }

    /// Without a pose: whether input `input`'s camera moved since its previous frame; if so its
    /// scenery memory starts afresh (logged: a move is an event, not a per-frame state).
    fn view_moved(&mut self, input: usize, pixels: &Pixels<'_>) -> bool {
        let Some(change) = self.views[input].moved(pixels) else {
            return false;
        };
        let why = match change {
            ViewChange::Shifted(dx, dy) => {
                let (w, _) = pixels.frame_size;
                let scale = w as f64 / smoke_seg_infer::scenery::THUMB_WIDTH as f64;
                format!("the image shifted by ({:.0}, {:.0}) px", f64::from(dx) * scale, f64::from(dy) * scale)
            }
            ViewChange::Replaced(c) => format!("the picture changed (best correlation {c:.2})"),
            ViewChange::Resized => "the image size changed".into(),
        };
        tracing::info!("input {input}: the camera moved ({why}); its scenery memory starts afresh");
        self.filters[input].restart_scenery();
        true
    }

    /// The detections' world bearings (from the plume-base bearings their messages carry) and
    /// the confirmed tracks' locations.
    fn locate(
        &mut self,
        input: usize,
        header: &Header,
        detections: &[SmokeDetection],
        bearing: &BearingSource,
        pose: &VehiclePose,
    ) -> Located {
        let cfg = self.locate_for(input);
        let sigma = cfg.pixel_sigma;
        let world: Vec<WorldBearing> = detections
            .iter()
            .map(|d| {
                let (u, v, az, el) = (f64::from(d.base_x), f64::from(d.base_y), d.base_azimuth, d.base_elevation);
                let (az_u, _) = bearing.camera.bearing(u + sigma, v);
                let (_, el_v) = bearing.camera.bearing(u, v + sigma);
                let pixel_sigma_rad = ((az_u - az).abs() + (el_v - el).abs()) / 2.0;
                WorldBearing { track_id: d.track_id, confirmed: d.confirmed, pose: *pose, az, el, pixel_sigma_rad }
            })
            .collect();
        let locator = &mut self.locators[input];
        let bearings = world.iter().map(|b| locator.bearing_message(b, &cfg)).collect();
        let locations = locator.update(header, &world, &cfg);
        Located { bearings, locations }
    }

    /// The camera model for bearings: camera_info's (raw or rectified, as `camera_rectified`
    /// says), or the nominal field of view without one; a camera_info that gives no model is
    /// logged once and bearings fall back to the nominal one (`bearing_from_intrinsics` false).
    fn bearing_source(&mut self, camera_info: Option<&CameraInfo>, w: usize, h: usize) -> BearingSource {
        match camera_info.map(|i| CameraModel::from_camera_info(i, w, h, self.camera_rectified)) {
            Some(Ok(camera)) => {
                self.camera_error = None;
                return BearingSource { camera, from_camera_info: true };
            }
            Some(Err(e)) if self.camera_error.as_ref() != Some(&e) => {
                tracing::warn!("camera_info refused, bearings from nominal_hfov_deg: {e}");
                self.camera_error = Some(e);
            }
            _ => {}
        }
        BearingSource { camera: CameraModel::nominal(w, h, self.nominal_hfov), from_camera_info: false }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;
    use smoke_seg_geo::geodesy::Geodetic;

    /// One blank 640x360 frame at yaw `yaw_deg` (ENU, positive to the left), its probabilities
    /// all zero at a 320x192 model input (20 x 12 memory cells).
    fn frame_at(p: &mut FrameProcessor, yaw_deg: f64) -> ProcessedFrame {
        let pixels = Pixels::rgb8(640, 360, vec![128; 640 * 360 * 3]);
        let prob = ndarray::Array2::<f32>::zeros((192, 320));
        let pose = VehiclePose {
            position: Geodetic { lat_deg: 34.0, lon_deg: -117.0, alt_m: 500.0 },
            attitude: UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_deg.to_radians()),
        };
        p.process(0, &Header::default(), &pixels, prob.view(), None, &Some(Ok(pose)))
    }

    #[test]
    fn the_alert_goes_out_on_change_and_every_alert_period_otherwise() {
        let args = crate::ros_args::parse(["--ros-args", "-p", "alert_period:=2.0"].map(String::from)).expect("args");
        let cfg = NodeConfig::from_args(&args).expect("cfg");
        let mut p = FrameProcessor::new(&cfg, 0.5, "test".into(), 2);
        let s = 1_000_000_000i64;
        let idle = AlertState::default();
        let raised = AlertState { active: true, track_id: 3, ..AlertState::default() };
        let due: Vec<bool> =
            [(0, &idle), (s, &idle), (2 * s, &idle), (3 * s, &raised), (4 * s, &raised), (5 * s, &raised)]
                .iter()
                .map(|(t, a)| p.alert_due(0, *t, a))
                .collect();
        assert_eq!(due, [true, false, true, true, false, true], "first, period, change, period");
        let other = AlertState { track_id: 4, ..raised.clone() };
        assert!(p.alert_due(0, 5 * s + 1, &other), "another track is a change");
        assert!(p.alert_due(1, 5 * s + 2, &idle), "each input its own");
        assert!(p.alert_due(0, 0, &other), "stamps that went back: a new replay");
        p.retune(&Tunables { alert_period: 0.0, ..cfg.tunables.clone() });
        assert!(p.alert_due(0, 1, &other) && p.alert_due(0, 2, &other), "0: every frame");
    }

    #[test]
    fn with_a_pose_the_scenery_memory_follows_the_view_and_a_large_turn_restarts_it() {
        let args = crate::ros_args::parse(std::iter::empty::<String>()).expect("args");
        let cfg = NodeConfig::from_args(&args).expect("defaults");
        let mut p = FrameProcessor::new(&cfg, 0.5, "test".into(), 1);
        let first = frame_at(&mut p, 0.0);
        assert_eq!((first.view_moved, first.view_shift), (false, (0, 0)));
        // 6 degrees to the right (the default 60-degree field of view: a cell of 32 frame pixels
        // is 3.3 degrees at the centre): the view is two cells right of where the memory started
        let turned = frame_at(&mut p, -6.0);
        assert_eq!((turned.view_moved, turned.view_shift), (false, (2, 0)));
        let back = frame_at(&mut p, 3.0);
        assert_eq!(back.view_shift, (-1, 0));
        // beyond a quarter of the view (5 cells): a fresh memory from the new direction
        let away = frame_at(&mut p, 40.0);
        assert_eq!((away.view_moved, away.view_shift), (true, (0, 0)));
        assert_eq!(frame_at(&mut p, 40.0).view_shift, (0, 0));
    }
}
