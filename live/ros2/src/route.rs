//! Routes from ROS 2 (`nav_msgs/Path` on `<ns>/route`, with `ros2.accept_routes`): checked here for
//! what a message can get wrong (frame, size, numbers), written as the waypoint file the
//! controller's `[path] csv_file` names, checked again as the controller's reload would check the
//! whole configuration (bounds, the geofence), and only then put in place and reloaded, so a bad
//! route never replaces the running one.

use std::path::{Path as FsPath, PathBuf};

use obqac_core::path::MAX_COORDINATE_M;
use obqac_core::path::csv::MAX_WAYPOINTS;
use obqac_ipc::ConfigFile;

use crate::convert::MAP_FRAME;
use crate::msgs::Path;

/// Why a route from ROS 2 was refused (published on `<ns>/route_status`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RouteError {
    /// Not in the stack's world frame.
    #[error("frame_id {0:?}: a route must be in \"map\" (the stack's ENU world)")]
    Frame(String),
    /// Fewer than two poses, or more than a waypoint file may hold.
    #[error("{0} poses: a route has 2 to {MAX_WAYPOINTS}")]
    Size(usize),
    /// A coordinate that is not a finite number or lies beyond the stack's bound.
    #[error("pose {index}: ({x}, {y}) is not a finite position within {MAX_COORDINATE_M} m of the datum")]
    Position {
        /// Index of the pose.
        index: usize,
        /// Its x, m.
        x: f64,
        /// Its y, m.
        y: f64,
    },
    /// The configuration with the new route does not pass the controller's checks.
    #[error("{0}")]
    Config(String),
    /// The route file could not be written or put in place.
    #[error("ros2.route_file {path}: {reason}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        reason: String,
    },
}

/// The waypoint file (`x,y` per line, metres in `map`) of a route message.
pub fn waypoints(route: &Path) -> Result<String, RouteError> {
    if route.header.frame_id != MAP_FRAME {
        return Err(RouteError::Frame(route.header.frame_id.clone()));
    }
    let n = route.poses.len();
    if !(2..=MAX_WAYPOINTS).contains(&n) {
        return Err(RouteError::Size(n));
    }
    let mut out = String::with_capacity(n * 24);
    for (index, p) in route.poses.iter().enumerate() {
        let (x, y) = (p.pose.position.x, p.pose.position.y);
        if !(x.is_finite() && y.is_finite() && x.abs() <= MAX_COORDINATE_M && y.abs() <= MAX_COORDINATE_M) {
            return Err(RouteError::Position { index, x, y });
        }
        out.push_str(&format!("{x},{y}\n"));
    }
    Ok(out)
}

fn io(path: &FsPath, e: std::io::Error) -> RouteError {
    RouteError::Io { path: path.to_path_buf(), reason: e.to_string() }
}

/// The file beside `route_file` that a candidate route is written to first.
pub fn candidate_path(route_file: &FsPath) -> PathBuf {
    let mut name = route_file.file_name().unwrap_or_default().to_os_string();
    name.push(".candidate");
    route_file.with_file_name(name)
}

/// Writes `text` as the candidate beside `route_file` and checks the configuration at
/// `config_path` with `[path] csv_file` pointing at it, as the controller's reload does.
pub fn stage(config_path: &FsPath, route_file: &FsPath, text: &str) -> Result<PathBuf, RouteError> {
    let candidate = candidate_path(route_file);
    std::fs::write(&candidate, text).map_err(|e| io(&candidate, e))?;
    let check = || -> Result<(), String> {
        let mut file = ConfigFile::load(config_path).map_err(|e| e.to_string())?;
        file.set("path", "csv_file", candidate.display().to_string());
        obqac_daemon::prepared::Prepared::from_file(&file, None).map(drop).map_err(|e| e.to_string())
    };
    check().map_err(|e| {
        let _ = std::fs::remove_file(&candidate);
        RouteError::Config(e)
    })?;
    Ok(candidate)
}

/// Puts the staged candidate in place of `route_file` (an atomic rename) and returns what the file
/// held before, to restore if the controller refuses the reload.
pub fn commit(candidate: &FsPath, route_file: &FsPath) -> Result<Option<Vec<u8>>, RouteError> {
    let before = std::fs::read(route_file).ok();
    std::fs::rename(candidate, route_file).map_err(|e| io(route_file, e))?;
    Ok(before)
}

/// Puts `before` back as `route_file` (atomically, through the candidate's name).
pub fn restore(route_file: &FsPath, before: &[u8]) -> Result<(), RouteError> {
    let candidate = candidate_path(route_file);
    std::fs::write(&candidate, before).map_err(|e| io(&candidate, e))?;
    std::fs::rename(&candidate, route_file).map_err(|e| io(route_file, e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::{Header, PoseStamped};

    fn route(frame: &str, xy: &[(f64, f64)]) -> Path {
        let mut p = Path { header: Header { frame_id: frame.into(), ..Header::default() }, poses: vec![] };
        for (x, y) in xy {
            let mut q = PoseStamped::default();
            q.pose.position.x = *x;
            q.pose.position.y = *y;
            p.poses.push(q);
        }
        p
    }

    #[test]
    fn a_route_becomes_waypoints_and_bad_ones_are_refused_by_name() {
        assert_eq!(waypoints(&route("map", &[(0.0, 0.0), (1.5, -2.25)])).unwrap(), "0,0\n1.5,-2.25\n");
        assert_eq!(
            waypoints(&route("odom", &[(0.0, 0.0), (1.0, 0.0)])),
            Err(RouteError::Frame("odom".into()))
        );
        assert_eq!(waypoints(&route("map", &[])), Err(RouteError::Size(0)));
        assert_eq!(waypoints(&route("map", &[(0.0, 0.0)])), Err(RouteError::Size(1)));
        let nan = waypoints(&route("map", &[(0.0, 0.0), (f64::NAN, 1.0)])).unwrap_err();
        assert!(matches!(nan, RouteError::Position { index: 1, .. }), "{nan}");
        let far = waypoints(&route("map", &[(0.0, 0.0), (2e5, 1.0)])).unwrap_err();
        assert!(far.to_string().contains("pose 1") && far.to_string().contains("100000"), "{far}");
        let huge = Path { poses: vec![PoseStamped::default(); MAX_WAYPOINTS + 1], ..route("map", &[]) };
        assert_eq!(waypoints(&huge), Err(RouteError::Size(MAX_WAYPOINTS + 1)));
    }
}
