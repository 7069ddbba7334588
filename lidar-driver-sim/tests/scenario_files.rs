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
fn the_controller_table_is_kept_for_the_controller() {
    let text = format!("{}\n[controller]\nspeed_scale = 0.1\n", common::BASE);
    let scenario = Scenario::parse(&text, "test.toml").expect("parses");
    let table = scenario.controller.expect("kept");
    assert_eq!(table["speed_scale"].as_float(), Some(0.1));
}

mod common;
