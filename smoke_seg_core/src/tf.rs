//! The transforms of `/tf_static` and `/tf` (`tf2_msgs/msg/TFMessage`), and each camera's
//! mounting from them: the pose of the image's `header.frame_id` (its optical frame, REP-103: x
//! right, y down, z forward) in the vehicle's body frame (`body_frame`, REP-105's `base_link`:
//! FLU). Pure (no DDS): the node's pose thread and `smoke_seg replay` fill a [`TfBuffer`], the
//! frames ask [`TfBuffer::mount`]. Without a path between the two frames the `mount_*`
//! parameters stay the mounting.
//!
//! Like tf2, a frame has one parent; a static transform holds for all time, a dynamic one is
//! taken at the sample nearest the image's stamp (no interpolation: a gimbal's `/tf` at the
//! camera's rate is what this needs) among those kept (the last `keep` of message time).

use std::collections::{BTreeMap, VecDeque};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use smoke_seg_geo::Mount;
use smoke_seg_msgs::geometry_msgs::TransformStamped;
use smoke_seg_msgs::tf2_msgs::TFMessage;

/// The transform topics (before remapping) and whether each is `/tf_static`: the node and
/// replay read the same two.
pub const TF_TOPICS: [(&str, bool); 2] = [("/tf_static", true), ("/tf", false)];

/// Most parent links followed from a frame to its tree's root (a loop stops there).
const MAX_DEPTH: usize = 64;

/// Dynamic samples kept per frame at most, whatever `keep` says.
const MAX_SAMPLES: usize = 100_000;

/// One frame's link to its parent.
#[derive(Debug, Clone)]
struct Link {
    parent: String,
    /// The child's pose in the parent.
    pose: Isometry3<f64>,
}

/// The transform tree of `/tf_static` and `/tf`.
#[derive(Debug, Default)]
pub struct TfBuffer {
    statics: BTreeMap<String, Link>,
    /// Per child frame: (stamp ns, link), oldest first.
    dynamic: BTreeMap<String, VecDeque<(i64, Link)>>,
    /// Dynamic samples older than this (ns) behind the newest are dropped; 0: kept all.
    keep_ns: i64,
}

/// Why a transform was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TfRefused {
    #[error("a transform without a parent or child frame (parent {parent:?}, child {child:?})")]
    NoFrame { parent: String, child: String },
    #[error("{child} is its own parent")]
    SelfParent { child: String },
    #[error("the rotation of {parent} -> {child} is no rotation (quaternion norm {norm:.3})")]
    Rotation { parent: String, child: String, norm: f64 },
    #[error("the translation of {parent} -> {child} is not finite")]
    Translation { parent: String, child: String },
}

/// A frame id without tf2's optional leading slash.
fn frame(id: &str) -> &str {
    id.strip_prefix('/').unwrap_or(id)
}

fn link_of(t: &TransformStamped) -> Result<(String, Link), TfRefused> {
    let (parent, child) = (frame(&t.header.frame_id).to_string(), frame(&t.child_frame_id).to_string());
    if parent.is_empty() || child.is_empty() {
        return Err(TfRefused::NoFrame { parent, child });
    }
    if parent == child {
        return Err(TfRefused::SelfParent { child });
    }
    let (r, v) = (&t.transform.rotation, &t.transform.translation);
    let q = Quaternion::new(r.w, r.x, r.y, r.z);
    let norm = q.norm();
    if !norm.is_finite() || (norm - 1.0).abs() > 1e-3 {
        return Err(TfRefused::Rotation { parent, child, norm });
    }
    if ![v.x, v.y, v.z].iter().all(|x| x.is_finite()) {
        return Err(TfRefused::Translation { parent, child });
    }
    let pose = Isometry3::from_parts(Translation3::new(v.x, v.y, v.z), UnitQuaternion::from_quaternion(q));
    Ok((child, Link { parent, pose }))
}

impl TfBuffer {
    /// A buffer keeping `keep_s` seconds of dynamic samples (tf2's listener keeps 10; 0: all,
    /// as a bag's first pass needs).
    pub fn new(keep_s: f64) -> Self {
        TfBuffer { keep_ns: (keep_s * 1e9) as i64, ..TfBuffer::default() }
    }

    /// Adds one message's transforms (`is_static`: from `/tf_static`); the first refusal, if
    /// any (the others are added).
    pub fn add_message(&mut self, msg: &TFMessage, is_static: bool) -> Result<(), TfRefused> {
        self.add(msg, is_static).into_iter().next().map_or(Ok(()), Err)
    }

    /// Adds one message's transforms (`is_static`: from `/tf_static`); returns the refusals.
    pub fn add(&mut self, msg: &TFMessage, is_static: bool) -> Vec<TfRefused> {
        let mut refused = Vec::new();
        for t in &msg.transforms {
            match link_of(t) {
                Ok((child, link)) if is_static => {
                    self.statics.insert(child, link);
                }
                Ok((child, link)) => self.push_dynamic(child, t.header.stamp.as_nanos(), link),
                Err(e) => refused.push(e),
            }
        }
        refused
    }

    fn push_dynamic(&mut self, child: String, stamp: i64, link: Link) {
        let samples = self.dynamic.entry(child).or_default();
        let at = samples.partition_point(|(s, _)| *s <= stamp);
        samples.insert(at, (stamp, link));
        let newest = samples.back().map_or(stamp, |(s, _)| *s);
        while samples.len() > MAX_SAMPLES
            || (self.keep_ns > 0 && samples.front().is_some_and(|(s, _)| newest - *s > self.keep_ns))
        {
            samples.pop_front();
        }
    }

    /// `child`'s link at `stamp`: the static one, else the dynamic sample nearest the stamp.
    fn link(&self, child: &str, stamp: i64) -> Option<&Link> {
        if let Some(l) = self.statics.get(child) {
            return Some(l);
        }
        let samples = self.dynamic.get(child)?;
        let at = samples.partition_point(|(s, _)| *s <= stamp);
        let before = at.checked_sub(1).and_then(|i| samples.get(i));
        let after = samples.get(at);
        match (before, after) {
            (Some(b), Some(a)) if (a.0 - stamp) < (stamp - b.0) => Some(&a.1),
            (Some(b), _) => Some(&b.1),
            (None, a) => a.map(|a| &a.1),
        }
    }

    /// `frame`'s pose in its tree's root, and that root.
    fn in_root(&self, frame_id: &str, stamp: i64) -> (String, Isometry3<f64>) {
        let (mut name, mut pose) = (frame(frame_id).to_string(), Isometry3::identity());
        for _ in 0..MAX_DEPTH {
            let Some(l) = self.link(&name, stamp) else { break };
            pose = l.pose * pose;
            name = l.parent.clone();
        }
        (name, pose)
    }

    /// The pose of frame `child` in frame `target` at `stamp` (ns), when both are in one tree.
    pub fn lookup(&self, target: &str, child: &str, stamp: i64) -> Option<Isometry3<f64>> {
        let (root_t, t) = self.in_root(target, stamp);
        let (root_c, c) = self.in_root(child, stamp);
        (root_t == root_c).then(|| t.inverse() * c)
    }

    /// The mounting of the camera whose optical frame is `optical` on the body `body`, from the
    /// transforms; `None` without a path between them, or with no body frame (`body_frame:=''`):
    /// the parameters' mounting then.
    pub fn mount(&self, body: &str, optical: &str, stamp: i64) -> Option<Mount> {
        if frame(body).is_empty() || frame(optical).is_empty() || frame(optical) == frame(body) {
            return None;
        }
        let pose = self.lookup(body, optical, stamp)?;
        Some(Mount::from_optical_to_body(pose.rotation.to_rotation_matrix().into_inner(), pose.translation.vector))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use smoke_seg_msgs::builtin_interfaces::Time;
    use smoke_seg_msgs::geometry_msgs::{Quaternion as Q, Transform, Vector3 as V};
    use smoke_seg_msgs::std_msgs::Header;

    fn tf(parent: &str, child: &str, sec: i32, xyz: [f64; 3], q: UnitQuaternion<f64>) -> TransformStamped {
        TransformStamped {
            header: Header { stamp: Time { sec, nanosec: 0 }, frame_id: parent.into() },
            child_frame_id: child.into(),
            transform: Transform {
                translation: V { x: xyz[0], y: xyz[1], z: xyz[2] },
                rotation: Q { x: q.i, y: q.j, z: q.k, w: q.w },
            },
        }
    }

    /// ROS's camera_link -> camera_optical_frame rotation (x right, y down, z forward).
    fn optical() -> UnitQuaternion<f64> {
        UnitQuaternion::from_euler_angles(-std::f64::consts::FRAC_PI_2, 0.0, -std::f64::consts::FRAC_PI_2)
    }

    #[test]
    fn a_urdf_chain_gives_the_same_mounting_as_the_parameters() {
        let m = Mount { roll: 0.05, pitch: 0.2, yaw: -0.4, offset: nalgebra::Vector3::new(0.3, -0.1, -0.2) };
        // base_link -> camera_link (the mounting's rotation: z-y-x Euler as the parameters) ->
        // camera_optical_frame
        let link = UnitQuaternion::from_euler_angles(m.roll, m.pitch, m.yaw);
        let msg = TFMessage {
            transforms: vec![
                tf("base_link", "camera_link", 0, [0.3, -0.1, -0.2], link),
                tf("camera_link", "/camera_optical_frame", 0, [0.0; 3], optical()),
            ],
        };
        let mut b = TfBuffer::new(10.0);
        assert!(b.add(&msg, true).is_empty());
        let got = b.mount("base_link", "camera_optical_frame", 5).expect("a path");
        assert!((got.optical_to_body() - m.optical_to_body()).norm() < 1e-9, "{got:?} vs {m:?}");
        assert!((got.offset - m.offset).norm() < 1e-12);
        assert!(b.mount("base_link", "other_frame", 5).is_none(), "no path: the parameters' mounting");
        assert!(b.mount("base_link", "", 5).is_none());
        assert!(b.mount("", "camera_optical_frame", 5).is_none(), "no body frame: the parameters");
        // the body below a common root: odom -> base_link and odom -> camera_link
        let mut b = TfBuffer::new(10.0);
        let body = tf("odom", "base_link", 0, [5.0, 1.0, 0.0], UnitQuaternion::from_euler_angles(0.0, 0.0, 1.0));
        b.add(&TFMessage { transforms: vec![body] }, false);
        let cam_in_odom = UnitQuaternion::from_euler_angles(0.0, 0.0, 1.0) * link;
        let p = UnitQuaternion::from_euler_angles(0.0, 0.0, 1.0) * nalgebra::Vector3::new(0.3, -0.1, -0.2);
        b.add(
            &TFMessage { transforms: vec![tf("odom", "camera_link", 0, [5.0 + p.x, 1.0 + p.y, p.z], cam_in_odom)] },
            false,
        );
        b.add(&TFMessage { transforms: vec![tf("camera_link", "camera_optical_frame", 0, [0.0; 3], optical())] }, true);
        let got = b.mount("base_link", "camera_optical_frame", 0).expect("via odom");
        assert!((got.optical_to_body() - m.optical_to_body()).norm() < 1e-9);
        assert!((got.offset - m.offset).norm() < 1e-9, "{:?}", got.offset);
    }

    #[test]
    fn dynamic_samples_are_taken_nearest_the_stamp_and_bad_ones_refused() {
        let mut b = TfBuffer::new(10.0);
        for (sec, yaw) in [(1, 0.0), (2, 0.5), (3, 1.0)] {
            let q = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
            b.add(&TFMessage { transforms: vec![tf("base_link", "gimbal", sec, [0.0; 3], q)] }, false);
        }
        let yaw_at = |t: i64| b.lookup("base_link", "gimbal", t).map(|p| p.rotation.euler_angles().2);
        assert!((yaw_at(2_100_000_000).unwrap_or(9.0) - 0.5).abs() < 1e-12);
        assert!((yaw_at(2_600_000_000).unwrap_or(9.0) - 1.0).abs() < 1e-12);
        assert!((yaw_at(0).unwrap_or(9.0)).abs() < 1e-12, "before the first: the first");
        let bad = TFMessage {
            transforms: vec![
                tf("a", "a", 0, [0.0; 3], UnitQuaternion::identity()),
                tf("", "b", 0, [0.0; 3], UnitQuaternion::identity()),
                TransformStamped {
                    transform: Transform { rotation: Q { x: 0.0, y: 0.0, z: 0.0, w: 2.0 }, ..Transform::default() },
                    ..tf("a", "c", 0, [0.0; 3], UnitQuaternion::identity())
                },
                tf("a", "d", 0, [f64::NAN, 0.0, 0.0], UnitQuaternion::identity()),
            ],
        };
        let refused = b.add(&bad, true);
        assert_eq!(refused.len(), 4, "{refused:?}");
        assert!(matches!(refused[2], TfRefused::Rotation { .. }), "{refused:?}");
        // a loop ends at the depth limit instead of hanging
        let mut l = TfBuffer::new(0.0);
        l.add(
            &TFMessage {
                transforms: vec![
                    tf("x", "y", 0, [0.0; 3], UnitQuaternion::identity()),
                    tf("y", "x", 0, [0.0; 3], UnitQuaternion::identity()),
                ],
            },
            true,
        );
        let _ = l.lookup("x", "y", 0);
    }
}
