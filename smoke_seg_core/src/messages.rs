//! The node's output messages from one processed frame: pure functions of the segmentation,
//! the temporal filter's verdicts and the input header.

use smoke_seg_infer::camera::CameraModel;
use smoke_seg_infer::postprocess::{Region, Segmentation};
use smoke_seg_infer::temporal::{AlertState, TrackState};
use smoke_seg_msgs::builtin_interfaces::Time;
use smoke_seg_msgs::sensor_msgs::{Image, NavSatFix, NavSatStatus, RegionOfInterest};
use smoke_seg_msgs::smoke_seg_msgs::{
    SmokeAlert, SmokeBearing, SmokeBearingArray, SmokeDetection, SmokeDetectionArray, SmokeLocation, SmokeLocationArray,
};
use smoke_seg_msgs::std_msgs::Header;
use smoke_seg_msgs::vision_msgs::{
    BoundingBox2D, Detection2D, Detection2DArray, ObjectHypothesis, ObjectHypothesisWithPose, Point2D, Pose2D,
};

/// An output topic of each input, under `~/` (`~/<input name>/` with several inputs): the one
/// list of them, which the node's publishers, replay's output bag and the help text take. A new
/// output is a variant here (its name, type and description) and its message in
/// [`FrameMessages`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Output {
    Mask,
    Detections,
    SmokeDetections,
    Alert,
    Overlay,
    Bearings,
    FireLocations,
    FireFix,
}

impl Output {
    pub const ALL: [Output; 8] = [
        Output::Mask,
        Output::Detections,
        Output::SmokeDetections,
        Output::Alert,
        Output::Overlay,
        Output::Bearings,
        Output::FireLocations,
        Output::FireFix,
    ];

    /// The topic's name under the node's (or the input's) private namespace.
    pub fn name(self) -> &'static str {
        match self {
            Output::Mask => "mask",
            Output::Detections => "detections",
            Output::SmokeDetections => "smoke_detections",
            Output::Alert => "alert",
            Output::Overlay => "overlay",
            Output::Bearings => "bearings",
            Output::FireLocations => "fire_locations",
            Output::FireFix => "fire_fix",
        }
    }

    /// The message type it carries, from the type.
    pub fn type_name(self) -> String {
        use smoke_seg_msgs::RosMessage;
        match self {
            Output::Mask | Output::Overlay => Image::type_name(),
            Output::Detections => Detection2DArray::type_name(),
            Output::SmokeDetections => SmokeDetectionArray::type_name(),
            Output::Alert => SmokeAlert::type_name(),
            Output::Bearings => SmokeBearingArray::type_name(),
            Output::FireLocations => SmokeLocationArray::type_name(),
            Output::FireFix => NavSatFix::type_name(),
        }
    }

    /// What it holds, for the help text.
    pub fn about(self) -> &'static str {
        match self {
            Output::Mask => "mono8, 255 where smoke",
            Output::Detections => "one per region, class smoke",
            Output::SmokeDetections => "the regions with their tracks and scores",
            Output::Alert => "on change and every alert_period s",
            Output::Overlay => "rgb8, only while subscribed and publish_overlay",
            Output::Bearings => "with a pose_source: each region's world bearing",
            Output::FireLocations => "with a pose_source: the confirmed tracks' locations",
            Output::FireFix => "with a pose_source: one NavSatFix per located fire",
        }
    }
}

/// Class id of every detection.
pub const SMOKE_CLASS: &str = "smoke";

/// Everything published for one frame.
#[derive(Debug, Clone)]
pub struct FrameMessages {
    pub mask: Image,
    pub detections: Detection2DArray,
    pub smoke_detections: SmokeDetectionArray,
    pub alert: SmokeAlert,
    /// With a pose: the regions' world bearings (`~/bearings`) and the confirmed tracks'
    /// locations (`~/fire_locations`, one array; `~/fire_fix`, a NavSatFix each).
    pub bearings: Option<SmokeBearingArray>,
    pub locations: Vec<SmokeLocation>,
}

/// What a frame with a pose adds.
#[derive(Debug, Clone, Default)]
pub struct Located {
    pub bearings: Vec<SmokeBearing>,
    pub locations: Vec<SmokeLocation>,
}

impl FrameMessages {
    /// Adds a frame's bearings and locations (with a pose) and the alerting track's newest
    /// location (the alert carries it while active).
    pub fn with_location(mut self, located: Option<Located>, alert_location: Option<SmokeLocation>) -> Self {
        if let Some(l) = located {
            self.bearings = Some(SmokeBearingArray { header: self.alert.header.clone(), bearings: l.bearings });
            self.locations = l.locations;
        }
        self.alert.location = alert_location.into_iter().collect();
        self
    }
}

/// A frame's located fires as one `SmokeLocationArray` (`~/fire_locations`), stamped as its image.
pub fn location_array(header: &Header, locations: &[SmokeLocation]) -> SmokeLocationArray {
    SmokeLocationArray { header: header.clone(), locations: locations.to_vec() }
}

/// Each located fire as a `sensor_msgs/NavSatFix` (`~/fire_fix`), which map panels (Foxglove's
/// Map, rviz's satellite plugins) show with no project types: `header.frame_id` names the fire
/// (`fire_<track id>`), the covariance is the location's ENU one (NavSatFix's convention too).
pub fn fire_fixes(locations: &[SmokeLocation]) -> Vec<NavSatFix> {
    locations
        .iter()
        .map(|l| NavSatFix {
            header: Header { stamp: l.header.stamp, frame_id: format!("fire_{}", l.track_id) },
            status: NavSatStatus { status: NavSatStatus::STATUS_FIX, service: 0 },
            latitude: l.latitude,
            longitude: l.longitude,
            altitude: l.altitude,
            position_covariance: l.position_covariance,
            position_covariance_type: NavSatFix::COVARIANCE_TYPE_KNOWN,
        })
        .collect()
}

/// How bearings are computed for this frame.
pub struct BearingSource {
    pub camera: CameraModel,
    pub from_camera_info: bool,
}

/// A region as a vision_msgs detection of class [`SMOKE_CLASS`], its id the track's.
fn detection(header: &Header, r: &Region, t: &TrackState) -> Detection2D {
    let (w, h) = (r.width() as f64, r.height() as f64);
    Detection2D {
        header: header.clone(),
        results: vec![ObjectHypothesisWithPose {
            hypothesis: ObjectHypothesis { class_id: SMOKE_CLASS.into(), score: f64::from(r.score) },
            pose: Default::default(),
        }],
        bbox: BoundingBox2D {
            center: Pose2D { position: Point2D { x: r.x0 as f64 + w / 2.0, y: r.y0 as f64 + h / 2.0 }, theta: 0.0 },
            size_x: w,
            size_y: h,
        },
        id: t.track_id.to_string(),
    }
}

/// A region as the project's detection: its track, scores, box, plume base and its bearing.
fn smoke_detection(r: &Region, t: &TrackState, bearing: &BearingSource) -> SmokeDetection {
    let (az, el) = bearing.camera.bearing(f64::from(r.base.0), f64::from(r.base.1));
    SmokeDetection {
        track_id: t.track_id,
        score: r.score,
        peak: r.peak,
        bbox: RegionOfInterest {
            x_offset: r.x0,
            y_offset: r.y0,
            height: r.height(),
            width: r.width(),
            do_rectify: false,
        },
        area_pixels: r.area_pixels,
        area_fraction: r.area_fraction,
        centroid_x: r.centroid.0,
        centroid_y: r.centroid.1,
        base_x: r.base.0,
        base_y: r.base.1,
        base_azimuth: az,
        base_elevation: el,
        bearing_from_intrinsics: bearing.from_camera_info,
        frames_seen: t.frames_seen,
        first_seen: Time::from_nanos(t.first_seen_ns),
        confirmed: t.confirmed,
    }
}

/// Every message of one processed frame but the located ones (`bearings`, `locations`: the
/// caller adds them when the frame has a pose).
pub fn frame_messages(
    header: &Header,
    seg: &Segmentation,
    tracks: &[TrackState],
    alert: &AlertState,
    bearing: &BearingSource,
    model_name: &str,
) -> FrameMessages {
    let mask = Image {
        header: header.clone(),
        height: seg.height as u32,
        width: seg.width as u32,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: seg.width as u32,
        data: seg.mask.clone(),
    };
    let pairs = || seg.regions.iter().zip(tracks);
    let detections = pairs().map(|(r, t)| detection(header, r, t)).collect();
    let smoke = pairs().map(|(r, t)| smoke_detection(r, t, bearing)).collect();
    FrameMessages {
        mask,
        detections: Detection2DArray { header: header.clone(), detections },
        smoke_detections: SmokeDetectionArray {
            header: header.clone(),
            image_width: seg.width as u32,
            image_height: seg.height as u32,
            model: model_name.into(),
            detections: smoke,
        },
        alert: SmokeAlert {
            header: header.clone(),
            active: alert.active,
            confirmed_count: alert.confirmed_count,
            max_area_fraction: alert.max_area_fraction,
            seconds_since_first_confirmed: alert.seconds_since_first_confirmed,
            since: Time::from_nanos(alert.since_ns),
            confidence: alert.confidence,
            novelty: alert.novelty,
            track_id: alert.track_id,
            area_fraction: alert.area_fraction,
            start_area_fraction: alert.start_area_fraction,
            location: Vec::new(),
        },
        bearings: None,
        locations: Vec::new(),
    }
}
