//! The robot an FMU is built for: `robot.toml` in the FMU's `resources` folder.

use std::path::Path;

use crate::RobotDescription;

/// File name of the robot description inside an FMU's `resources` folder.
pub const RESOURCE_FILE: &str = "robot.toml";

impl RobotDescription {
    /// The description in `resources/robot.toml`; the paper's SCARA when the importer gives no
    /// resources folder. A folder without `robot.toml` is an error (the FMU was not packaged by
    /// `build-fmu`, or the importer points at the wrong folder), as is an invalid file; messages
    /// name the file and the field.
    pub fn from_resources(resources: Option<&Path>) -> Result<Self, String> {
        let Some(folder) = resources else {
            return Ok(Self::scara());
        };
        let file = folder.join(RESOURCE_FILE);
        if !file.is_file() {
            return Err(format!(
                "the resources folder {} has no {RESOURCE_FILE}",
                folder.display()
            ));
        }
        Self::from_file(&file).map_err(|e| format!("{}: {e}", file.display()))
    }

    /// The kind of each joint of the robot in the resources folder (as [`Self::from_resources`]):
    /// what fixes a controller's or trajectory's interface.
    pub fn joint_kinds_from_resources(
        resources: Option<&Path>,
    ) -> Result<Vec<crate::JointKind>, String> {
        Ok(Self::from_resources(resources)?
            .joints
            .iter()
            .map(|j| j.kind)
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resources_give_the_packaged_robot_or_a_clear_error() {
        assert_eq!(
            RobotDescription::from_resources(None).unwrap(),
            RobotDescription::scara()
        );
        let dir = std::env::temp_dir().join(format!("fjr-resources-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let missing = RobotDescription::from_resources(Some(&dir)).unwrap_err();
        assert!(missing.contains("has no robot.toml"), "{missing}");
        std::fs::write(dir.join(RESOURCE_FILE), crate::description::PUMA560_TOML).unwrap();
        let puma = RobotDescription::from_resources(Some(&dir)).unwrap();
        assert_eq!(puma.joint_count(), 6);
        std::fs::write(dir.join(RESOURCE_FILE), "name = 1").unwrap();
        let bad = RobotDescription::from_resources(Some(&dir)).unwrap_err();
        assert!(bad.contains("robot.toml"), "{bad}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
