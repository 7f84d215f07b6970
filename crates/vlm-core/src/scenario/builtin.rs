//! The scenario files shipped with vlm (the repository's `scenarios/*.json`), built into the
//! library, so that an installed `vlm` command or Python package has them without the
//! source tree: `vlm scenario NAME` prints one in full, `vlm.Scenario.builtin(NAME)` parses
//! one. The files stay the one home of their content: the texts are included at compile
//! time, and a test checks that every file of the directory is listed here.

use super::{Scenario, ScenarioError};

macro_rules! shipped {
    ($($name:literal),* $(,)?) => {
        &[$(($name, include_str!(concat!("../../../../scenarios/", $name, ".json")))),*]
    };
}

/// Name (the file stem) and text of every shipped scenario, in alphabetical order.
pub const BUILT_IN: &[(&str, &str)] = shipped![
    "eight_thrusters_dispersion_fault",
    "one_thruster",
    "open_loop_coast",
    "paper",
    "paper_energy",
    "paper_if97",
    "single_thruster_step",
    "six_thrusters",
    "sixteen_thrusters",
    "three_axis_slew",
    "two_thruster_yaw_couple",
];

/// The names of the shipped scenarios, in alphabetical order.
pub fn names() -> impl Iterator<Item = &'static str> {
    BUILT_IN.iter().map(|(name, _)| *name)
}

/// The text of a shipped scenario file, as committed.
pub fn text(name: &str) -> Option<&'static str> {
    BUILT_IN.iter().find(|(n, _)| *n == name).map(|(_, text)| *text)
}

impl Scenario {
    /// A shipped scenario (`scenarios/<name>.json`) parsed and validated; `None` for a name
    /// that is not one of [`names`]. `builtin("paper")` equals [`Scenario::paper`].
    ///
    /// # Errors
    ///
    /// None for the shipped files (a test parses each); the `Result` is
    /// [`Scenario::from_json`]'s.
    pub fn builtin(name: &str) -> Option<Result<Self, ScenarioError>> {
        text(name).map(Self::from_json)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_file_of_the_scenarios_directory_is_built_in_and_parses() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| {
                let path = e.unwrap().path();
                (path.extension()? == "json")
                    .then(|| path.file_stem().unwrap().to_string_lossy().into_owned())
            })
            .collect();
        on_disk.sort();
        assert_eq!(on_disk, names().collect::<Vec<_>>());
        for name in names() {
            let shipped = std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap();
            assert_eq!(text(name), Some(shipped.as_str()), "{name}");
            Scenario::builtin(name).unwrap().unwrap_or_else(|e| panic!("{name}: {e}"));
        }
        assert_eq!(Scenario::builtin("paper").unwrap().unwrap(), Scenario::paper());
        assert!(Scenario::builtin("nope").is_none());
    }
}
