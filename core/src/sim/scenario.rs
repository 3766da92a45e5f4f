//! Named scenarios: each is a set of configuration values laid under the user's file.

use std::f64::consts::PI;

use crate::config::{ConfigError, ConfigFile};

/// The experiments of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scenario {
    /// Section IV-A: lemniscate at 0.75 m/s, 4 laps, start 3 m away with a random heading.
    PaperSim,
    /// Field circle (r = 2 m) at 0.35 m/s, 1 lap.
    FieldCircle,
    /// Field rectangle (5 m x 4 m) at 0.35 m/s, 1 lap.
    FieldRectangle,
    /// Field lemniscate at 0.35 m/s, 1 lap.
    FieldLemniscate,
}

impl Scenario {
    /// Every scenario, in the order the tools list them.
    pub const ALL: [Self; 4] =
        [Self::PaperSim, Self::FieldCircle, Self::FieldRectangle, Self::FieldLemniscate];

    /// The scenario of a command-line name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// One line on what the scenario is (for help texts).
    pub fn about(self) -> &'static str {
        match self {
            Self::PaperSim => {
                "Section IV-A: lemniscate at 0.75 m/s, 4 laps, start 3 m away with a random heading"
            }
            Self::FieldCircle => "Field circle (r = 2 m) at 0.35 m/s, 1 lap",
            Self::FieldRectangle => "Field rectangle (5 m x 4 m) at 0.35 m/s, 1 lap",
            Self::FieldLemniscate => "Field lemniscate at 0.35 m/s, 1 lap",
        }
    }

    /// Command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Self::PaperSim => "paper-sim",
            Self::FieldCircle => "field-circle",
            Self::FieldRectangle => "field-rectangle",
            Self::FieldLemniscate => "field-lemniscate",
        }
    }

    /// The scenario's configuration values.
    pub fn config(self) -> Result<ConfigFile, ConfigError> {
        let field_limits = format!(
            "[limits]\nvelocity_max = [{h}, 0.5, 0.5, 0.5]\naccel_max = [{h}, 0.25, 0.25, 0.25]\n",
            h = PI / 2.0
        );
        let field = |kind: &str, centre: &str| {
            format!(
                "[controller]\nperiod_s = 0.05\n[path]\nkind = \"{kind}\"\ncentre = {centre}\nspeed_mps = 0.35\n\
                 end = \"loop\"\nlaps = 1\nz_m = 0.29\n{field_limits}[sim]\nstart = \"gaussian\"\nstart_sigma_m = 0.15\n"
            )
        };
        let text = match self {
            Self::PaperSim => format!(
                "[controller]\nperiod_s = 0.05\n[path]\nkind = \"lemniscate\"\ncentre = [0.0, 0.0]\nspeed_mps = 0.75\n\
                 end = \"loop\"\nlaps = 4\nz_m = 0.29\n[limits]\nvelocity_max = [{v}, 1.25, 1.25, 1.25]\n\
                 accel_max = [{a}, 0.25, 0.25, 0.25]\n[sim]\nstart = \"ring\"\nstart_distance_m = 3.0\n",
                v = 5.0 * PI / 4.0,
                a = PI / 2.0
            ),
            Self::FieldCircle => field("circle", "[5.5, 4.5]"),
            Self::FieldRectangle => field("rectangle", "[6.5, 4.5]"),
            Self::FieldLemniscate => field("lemniscate", "[6.5, 4.5]"),
        };
        ConfigFile::parse(&text, &format!("scenario {}", self.name()))
    }
}
