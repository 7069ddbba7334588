//! The example scenarios in `scenarios/` and scenario serialization.

use std::path::{Path, PathBuf};

use lidar_driver_sim::{Scenario, World, random_scenario};

fn example_files() -> Vec<PathBuf> {
    let folder = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&folder)
        .expect("the scenarios folder exists")
        .map(|entry| entry.expect("a readable entry").path())
        .filter(|path| path.extension().is_some_and(|ext| ext == "toml"))
        .collect();
    files.sort();
    files
}

#[test]
fn every_example_scenario_parses() {
    let files = example_files();
    assert!(files.len() >= 6, "{files:?}");
    for file in files {
        let scenario = Scenario::load(&file).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            Some(scenario.name.as_str()),
            file.file_stem().and_then(|s| s.to_str()),
            "the name matches the file"
        );
    }
}

#[test]
fn no_example_scenario_starts_with_the_robot_touching_anything() {
    for file in example_files() {
        let scenario = Scenario::load(&file).expect("parses");
        let world = World::new(&scenario).expect("builds");
        assert_eq!(world.outcome().collisions, 0, "{}", file.display());
        assert!(world.outcome().min_clearance_m > 0.1, "{}", file.display());
    }
}

#[test]
fn a_scenario_written_as_toml_reads_back_the_same() {
    let scenario = random_scenario(4, 9);
    let text = toml::to_string(&scenario).expect("serializes");
    let back = Scenario::parse(&text, "written.toml").expect("parses");
    assert_eq!(back, scenario);
}

#[test]
fn the_controller_table_configures_the_controller() {
    let text = format!(
        "{}\n[controller.tracking]\nestimator = \"kf\"\n[controller.fuzzy]\nspeed_scale = 0.08\n",
        common::BASE
    );
    let scenario = Scenario::parse(&text, "test.toml").expect("parses");
    assert_eq!(
        scenario.controller.tracking.estimator,
        controller::perception::Estimator::Kf
    );
    assert_eq!(scenario.controller.fuzzy.speed_scale, 0.08);
}

#[test]
fn an_unknown_controller_key_is_rejected_with_its_path() {
    let text = format!("{}\n[controller.tracking]\ngates_m = 0.5\n", common::BASE);
    let err = Scenario::parse(&text, "test.toml").unwrap_err().to_string();
    assert!(err.contains("key `controller.tracking.gates_m`"), "{err}");
}

#[test]
fn an_out_of_range_controller_value_names_its_key() {
    let text = format!("{}\n[controller.tracking]\ngate_m = -1.0\n", common::BASE);
    let err = Scenario::parse(&text, "test.toml").unwrap_err().to_string();
    assert!(err.contains("controller.tracking.gate_m"), "{err}");
}

mod common;
