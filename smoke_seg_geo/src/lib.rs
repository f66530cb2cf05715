//! From a smoke plume's bearing to a fire on the map. Pure geometry, no ROS and no I/O:
//!
//! * [`geodesy`]: WGS84 geodetic coordinates, ECEF, and a local east-north-up frame at a datum.
//! * [`pose`]: the vehicle's pose (ENU position, body attitude in ROS's FLU convention), the
//!   camera's mounting on it, and the ray of a bearing from the camera's optical frame into ENU.
//! * [`ground`]: one view: the ray intersected with flat ground at a given altitude, and the
//!   covariance of that point from the bearing's, the attitude's, the position's and the ground
//!   altitude's uncertainties (propagated through the intersection's Jacobian).
//! * [`triangulate`]: many views: the rays of one plume from different positions intersected by
//!   weighted least squares, outliers rejected, with the position's covariance.

pub mod geodesy;
pub mod ground;
pub mod pose;
pub mod triangulate;

pub use geodesy::{EnuFrame, Geodetic};
pub use ground::{locate_on_ground, GroundEstimate, Uncertainty};
pub use pose::{Mount, Pose, Ray};
pub use triangulate::{triangulate, Bearing, Fix, TriangulateConfig, TriangulateError};
