//! Bad input where the user meets it, through the real `dodger` binary:
//! broken `dodger.toml`, scenario and fuzzy rule-base files exit with status
//! 2 and a message naming the file, the key and what is allowed, before
//! anything starts; empty, truncated and corrupted recordings given to
//! `dodger run --driver replay` end with a clear error or play what came
//! before the damage. Nothing panics.
//!
//! Each test has its own shared-memory prefix and folder and cleans up on
//! drop ([`support::TestSet`]).

mod support;

use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;

use services::replay::bag_writer::{BAG_MAGIC, BagWriter, bag_time};
use support::{TestSet, output_within, processes_with, root};

/// How long a command that must fail at once may take before the test gives up.
const QUICK: Duration = Duration::from_secs(30);
/// How long a short replay may take.
const REPLAY: Duration = Duration::from_secs(60);

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// Checks that `output` is a bad-input exit (status 2, no panic) whose message
/// holds every one of `parts`.
fn assert_bad_input(output: &Output, parts: &[&str]) {
    let message = stderr(output);
    assert_eq!(output.status.code(), Some(2), "{message}");
    assert!(!message.contains("panicked"), "{message}");
    for part in parts {
        assert!(message.contains(part), "`{part}` missing in: {message}");
    }
}

/// Writes `text` to `name` in the test's folder; returns the path as text.
fn write(set: &TestSet, name: &str, text: impl AsRef<[u8]>) -> String {
    let path = set.dir.path().join(name);
    std::fs::write(&path, text).expect("a test file");
    path.to_str().expect("a UTF-8 path").to_string()
}

/// A plain `dodger <args>` in the workspace root (for the commands that take
/// no `--prefix`), with empty stdin.
fn dodger(args: &[&str]) -> Command {
    let mut command = Command::new(support::dodger());
    command
        .args(args)
        .current_dir(root())
        .env("DODGER_LOG", "warn")
        .env_remove("DODGER_CONFIG");
    command
}

// --- dodger.toml ------------------------------------------------------------

/// `dodger run --config <text as a file>`: the whole set, as a user starts it.
fn run_with_config(set: &mut TestSet, text: &str) -> Output {
    let config = write(set, "dodger.toml", text);
    set.run(&["run", "--config", &config], QUICK)
}

#[test]
fn malformed_toml_in_dodger_toml_exits_2_naming_the_file_and_the_line() {
    let mut set = TestSet::new("cfgmalformed");
    let output = run_with_config(&mut set, "[timing\ncommand_timeout_ms = 150\n");
    assert_bad_input(&output, &["dodger.toml", "key `.`", "line 1"]);
}

#[test]
fn an_unknown_key_in_dodger_toml_exits_2_naming_the_file_the_key_and_the_keys_allowed() {
    let mut set = TestSet::new("cfgunknown");
    let output = run_with_config(&mut set, "[timing]\ncommand_timeout = 150\n");
    assert_bad_input(
        &output,
        &[
            "dodger.toml",
            "key `timing.command_timeout`",
            "unknown field `command_timeout`",
            "command_timeout_ms",
        ],
    );
}

#[test]
fn a_wrong_type_in_dodger_toml_exits_2_naming_the_file_the_key_and_the_type_expected() {
    let mut set = TestSet::new("cfgtype");
    let output = run_with_config(&mut set, "[actuator]\nrate_hz = \"fast\"\n");
    assert_bad_input(
        &output,
        &["dodger.toml", "key `actuator.rate_hz`", "expected f64"],
    );
}

#[test]
fn an_out_of_range_value_in_dodger_toml_exits_2_naming_the_file_the_key_and_the_range() {
    let mut set = TestSet::new("cfgrange");
    let output = run_with_config(&mut set, "[timing]\ncommand_timeout_ms = 1\n");
    assert_bad_input(
        &output,
        &[
            "dodger.toml",
            "key `timing.command_timeout_ms` = 1",
            "allowed 10 <= value <= 10000",
        ],
    );
}

#[test]
fn an_out_of_range_controller_value_in_dodger_toml_names_its_full_dotted_key() {
    let mut set = TestSet::new("cfgctrl");
    let output = run_with_config(&mut set, "[controller.tracking]\ngate_m = -0.5\n");
    assert_bad_input(
        &output,
        &[
            "dodger.toml",
            "key `controller.tracking.gate_m` = -0.5",
            "allowed 0 < value",
        ],
    );
}

#[test]
fn a_bad_dodger_toml_stops_dodger_run_before_any_process_or_shared_memory_exists() {
    let mut set = TestSet::new("cfgnothing");
    let output = run_with_config(&mut set, "[timing]\ncommand_timeout_ms = 1\n");
    assert_eq!(output.status.code(), Some(2), "{}", stderr(&output));
    assert!(processes_with(&set.prefix).is_empty());
    set.assert_no_shm_left();
}

#[test]
fn a_bad_set_flag_exits_2_naming_the_flag_and_the_key() {
    let mut set = TestSet::new("cfgflag");
    let output = set.run(&["run", "--set", "actuator.rate_hz=5000"], QUICK);
    assert_bad_input(
        &output,
        &[
            "flag --set actuator.rate_hz=5000",
            "key `actuator.rate_hz` = 5000",
            "allowed 1 <= value <= 2000",
        ],
    );
}

#[test]
fn the_tracker_service_exits_2_on_a_bad_dodger_toml_before_opening_shared_memory() {
    let set = TestSet::new("cfgtracker");
    let config = write(&set, "dodger.toml", "[timing]\ninput_deadline_scans = 0\n");
    let prefix = format!("prefix={:?}", set.prefix);
    let output = output_within(
        dodger(&["service", "tracker", "--config", &config, "--set", &prefix]),
        QUICK,
    );
    assert_bad_input(
        &output,
        &[
            "dodger.toml",
            "key `timing.input_deadline_scans` = 0",
            "allowed 1 <= value <= 100",
        ],
    );
    set.assert_no_shm_left();
}

// --- Scenario files -----------------------------------------------------------

/// The paper's scenario with `from` replaced by `to`, written to the test's folder.
fn scenario_replacing(set: &TestSet, from: &str, to: &str) -> String {
    let base = std::fs::read_to_string(root().join("scenarios/paper-crossing.toml"))
        .expect("the paper scenario");
    assert!(base.contains(from), "{from}");
    write(set, "bad-scenario.toml", base.replacen(from, to, 1))
}

fn sim_run(scenario: &str) -> Output {
    output_within(dodger(&["sim", "run", scenario]), QUICK)
}

#[test]
fn malformed_toml_in_a_scenario_exits_2_naming_the_file_and_the_line() {
    let set = TestSet::new("scnmalformed");
    let scenario = scenario_replacing(&set, "seed = 1", "seed = = 1");
    assert_bad_input(
        &sim_run(&scenario),
        &["bad-scenario.toml", "key `.`", "line 9"],
    );
}

#[test]
fn an_unknown_key_in_a_scenario_exits_2_naming_the_file_the_key_and_the_keys_allowed() {
    let set = TestSet::new("scnunknown");
    let scenario = scenario_replacing(&set, "rate_hz = 20.0", "rate_hz = 20.0\nrpm = 600");
    assert_bad_input(
        &sim_run(&scenario),
        &[
            "bad-scenario.toml",
            "key `lidar.rpm`",
            "unknown field `rpm`",
            "noise_std_m",
        ],
    );
}

#[test]
fn a_wrong_type_in_a_scenario_exits_2_naming_the_file_the_key_and_the_type_expected() {
    let set = TestSet::new("scntype");
    let scenario = scenario_replacing(&set, "beams = 360", "beams = \"many\"");
    assert_bad_input(
        &sim_run(&scenario),
        &["bad-scenario.toml", "key `lidar.beams`", "expected usize"],
    );
}

#[test]
fn an_out_of_range_value_in_a_scenario_exits_2_naming_the_file_the_key_and_the_range() {
    let set = TestSet::new("scnrange");
    let scenario = scenario_replacing(&set, "beams = 360", "beams = 4096");
    assert_bad_input(
        &sim_run(&scenario),
        &[
            "bad-scenario.toml",
            "key `lidar.beams` = 4096",
            "allowed 2 <= value <= 2048",
        ],
    );
}

#[test]
fn an_out_of_range_controller_value_in_a_scenario_names_its_full_dotted_key() {
    let set = TestSet::new("scnctrl");
    let scenario = scenario_replacing(
        &set,
        "[[walls]]",
        "[controller.supervisor]\nmax_near_fraction = 1.5\n\n[[walls]]",
    );
    assert_bad_input(
        &sim_run(&scenario),
        &[
            "bad-scenario.toml",
            "key `controller.supervisor.max_near_fraction` = 1.5",
            "allowed 0 <= value <= 1",
        ],
    );
}

#[test]
fn a_recorded_scene_whose_file_is_missing_exits_2_naming_the_scenario_the_key_and_the_file() {
    let set = TestSet::new("scnrecmissing");
    let scenario = scenario_replacing(
        &set,
        "[[walls]]",
        "[[recorded]]\nfile = \"gone.txt\"\nsample_step_s = 0.4\n\n[[walls]]",
    );
    assert_bad_input(
        &sim_run(&scenario),
        &[
            "bad-scenario.toml",
            "key `recorded[0].file`",
            "gone.txt",
            "cannot read",
        ],
    );
}

#[test]
fn a_recorded_scene_with_a_malformed_or_unsorted_line_exits_2_naming_the_file_and_the_line() {
    let set = TestSet::new("scnrecbad");
    let cases = [
        ("780 1 8.46 3.59\n790 1 9.57\n", "line 2"),
        (
            "780 1 8.46 3.59\n790 1 9.57 3.79\n770 1 9.0 3.0\n",
            "line 3",
        ),
    ];
    for (index, (table, line)) in cases.into_iter().enumerate() {
        let name = format!("people-{index}.txt");
        write(&set, &name, table);
        let scenario = scenario_replacing(
            &set,
            "[[walls]]",
            &format!("[[recorded]]\nfile = \"{name}\"\nsample_step_s = 0.4\n\n[[walls]]"),
        );
        assert_bad_input(
            &sim_run(&scenario),
            &["bad-scenario.toml", "key `recorded[0].file`", &name, line],
        );
    }
}

#[test]
fn an_unknown_walker_model_in_a_scenario_exits_2_naming_the_file_and_the_key() {
    let set = TestSet::new("scnmodel");
    let scenario = scenario_replacing(
        &set,
        "mode = \"ping-pong\"",
        "mode = \"ping-pong\"\nmodel = \"zombie\"",
    );
    assert_bad_input(
        &sim_run(&scenario),
        &["bad-scenario.toml", "key `obstacles", "zombie"],
    );
}

// --- Fuzzy rule-base files ----------------------------------------------------

/// The paper's rule base with `from` replaced by `to`, written to the test's folder.
fn rule_base_replacing(set: &TestSet, from: &str, to: &str) -> String {
    let base = controller::fuzzy::PAPER_RULE_BASE;
    assert!(base.contains(from), "{from}");
    write(set, "bad-rules.toml", base.replacen(from, to, 1))
}

fn fuzzy_eval(rules: &str) -> Output {
    output_within(dodger(&["fuzzy", "eval", "--config", rules]), QUICK)
}

#[test]
fn malformed_toml_in_a_rule_base_exits_2_naming_the_file_and_the_line() {
    let set = TestSet::new("fuzmalformed");
    let rules = rule_base_replacing(&set, "and = \"min\"", "and = \"min");
    assert_bad_input(&fuzzy_eval(&rules), &["bad-rules.toml", "key `.`", "line"]);
}

#[test]
fn an_unknown_key_in_a_rule_base_exits_2_naming_the_file_the_key_and_the_keys_allowed() {
    let set = TestSet::new("fuzunknown");
    let rules = rule_base_replacing(&set, "and = \"min\"", "and = \"min\"\nor = \"max\"");
    assert_bad_input(
        &fuzzy_eval(&rules),
        &[
            "bad-rules.toml",
            "key `or`",
            "unknown field `or`",
            "aggregation",
        ],
    );
}

#[test]
fn a_wrong_type_in_a_rule_base_exits_2_naming_the_file_the_key_and_the_type_expected() {
    let set = TestSet::new("fuztype");
    let rules = rule_base_replacing(&set, "value = 0.0", "value = \"zero\"");
    assert_bad_input(
        &fuzzy_eval(&rules),
        &["bad-rules.toml", "key `outputs[0].value`", "expected f64"],
    );
}

#[test]
fn a_term_outside_its_universe_in_a_rule_base_exits_2_naming_the_file_the_key_and_the_range() {
    let set = TestSet::new("fuzrange");
    let rules = rule_base_replacing(&set, "[500.0, 1000.0, 1000.0]", "[500.0, 1000.0, 1500.0]");
    assert_bad_input(
        &fuzzy_eval(&rules),
        &[
            "bad-rules.toml",
            "key `inputs[0].terms[2].triangle` = [500, 1000, 1500]",
            "allowed corners inside the universe [0, 1000]",
        ],
    );
}

// --- Recordings -----------------------------------------------------------------

/// `dodger run --driver replay --log <log>` at ten times the recorded rate,
/// with its summary written as JSON, ended after `duration_s` at the latest.
fn replay(set: &mut TestSet, log: &str, duration_s: u32) -> (Output, Option<serde_json::Value>) {
    let summary_path = set.dir.path().join("summary.json");
    let summary_arg = summary_path.to_str().expect("a UTF-8 path").to_string();
    let duration = duration_s.to_string();
    let output = set.run(
        &[
            "run",
            "--driver",
            "replay",
            "--log",
            log,
            "--speed",
            "10",
            "--no-monitor",
            "--duration",
            &duration,
            "--summary-json",
            &summary_arg,
        ],
        REPLAY,
    );
    assert!(!stderr(&output).contains("panicked"), "{}", stderr(&output));
    let summary = std::fs::read_to_string(&summary_path)
        .ok()
        .map(|text| serde_json::from_str(&text).expect("the summary is JSON"));
    (output, summary)
}

/// Checks that a replay played the recording to its end and the tracker
/// published at least `lists` obstacle lists.
fn assert_played(output: &Output, summary: Option<&serde_json::Value>, lists: u64) {
    assert!(output.status.success(), "{}", stderr(output));
    let summary = summary.expect("a summary");
    assert_eq!(
        summary["run"]["ended_by"], "end of the recording",
        "{summary:#}"
    );
    let seen = summary["run"]["obstacle_lists"].as_u64().expect("a count");
    assert!(seen >= lists, "{seen} lists: {summary:#}");
}

/// How long a replay of an unreadable recording is given (it is refused
/// before the set starts, so the limit is never reached).
const UNREADABLE_S: u32 = 3;

/// Checks that a replay of an unreadable recording said why, naming the
/// file, without a crash, played nothing and left no process behind.
fn assert_replay_refused(
    set: &TestSet,
    output: &Output,
    summary: Option<&serde_json::Value>,
    parts: &[&str],
) {
    let message = stderr(output);
    // `dodger run` reads the recording before it starts the set.
    assert_eq!(output.status.code(), Some(2), "{message}");
    for part in parts {
        assert!(message.contains(part), "`{part}` missing in: {message}");
    }
    if let Some(summary) = summary {
        assert_eq!(summary["run"]["tracks"], 0, "{summary:#}");
    }
    assert!(set.wait_for_no_processes(Duration::from_secs(5)).is_empty());
    set.assert_no_shm_left();
}

/// A CARMEN `FLASER` line: 181 beams 2 m away but a 0.5 m object at 60 to
/// 70 degrees, the robot standing at the origin, at `time_s`.
fn flaser(time_s: f64) -> String {
    let ranges: Vec<&str> = (0..181)
        .map(|i| {
            if (150..160).contains(&i) {
                "0.5"
            } else {
                "2.0"
            }
        })
        .collect();
    format!(
        "FLASER 181 {} 0.0 0.0 0.0 0.0 0.0 0.0 {time_s:.3} host {time_s:.3}\n",
        ranges.join(" ")
    )
}

/// 30 scans at 10 Hz.
fn carmen_log() -> String {
    (0..30).map(|k| flaser(1.0 + 0.1 * f64::from(k))).collect()
}

#[test]
fn replaying_an_empty_carmen_log_exits_with_an_error_naming_the_file() {
    let mut set = TestSet::new("rpemptylog");
    let log = write(&set, "empty.log", "");
    let (output, summary) = replay(&mut set, &log, UNREADABLE_S);
    assert_replay_refused(&set, &output, summary.as_ref(), &["empty.log", "is empty"]);
}

#[test]
fn replaying_an_empty_bag_exits_with_an_error_naming_the_file() {
    let mut set = TestSet::new("rpemptybag");
    let bag = write(&set, "empty.bag", "");
    let (output, summary) = replay(&mut set, &bag, UNREADABLE_S);
    assert_replay_refused(&set, &output, summary.as_ref(), &["empty.bag", "is empty"]);
}

#[test]
fn replaying_an_unreadable_recording_exits_at_once_with_status_2() {
    let mut set = TestSet::new("rpstatus2");
    let log = write(&set, "empty.log", "");
    let (output, summary) = replay(&mut set, &log, 30);
    assert_bad_input(&output, &["empty.log", "is empty"]);
    assert!(summary.is_none());
}

#[test]
fn replaying_a_text_file_without_scans_exits_with_an_error_saying_why() {
    let mut set = TestSet::new("rpgarbage");
    let log = write(&set, "notes.log", "this is not\na CARMEN log\n");
    let (output, summary) = replay(&mut set, &log, UNREADABLE_S);
    assert_replay_refused(
        &set,
        &output,
        summary.as_ref(),
        &["notes.log", "holds no laser scans", "line 1"],
    );
}

#[test]
fn replaying_a_carmen_log_cut_inside_its_last_line_plays_the_lines_before_it() {
    let mut set = TestSet::new("rpcutlog");
    let mut text = carmen_log();
    // Cut in the middle of the last line's ranges.
    text.truncate(text.len() - flaser(3.9).len() / 2);
    let log = write(&set, "cut.log", text);
    let (output, summary) = replay(&mut set, &log, 30);
    assert_played(&output, summary.as_ref(), 25);
}

#[test]
fn replaying_a_carmen_log_with_a_corrupted_line_skips_it_and_plays_the_rest() {
    let mut set = TestSet::new("rpbadline");
    let mut lines: Vec<String> = (0..30).map(|k| flaser(1.0 + 0.1 * f64::from(k))).collect();
    lines[10] = lines[10].replace("2.0 2.0", "2.0 \u{fffd}x");
    let log = write(&set, "corrupt-line.log", lines.concat());
    let (output, summary) = replay(&mut set, &log, 30);
    assert_played(&output, summary.as_ref(), 25);
}

#[test]
fn replaying_a_bag_that_is_not_a_bag_exits_with_an_error_at_byte_0() {
    let mut set = TestSet::new("rpnotbag");
    let bag = write(
        &set,
        "garbage.bag",
        b"\x00\x01\x02 definitely not a bag".as_slice(),
    );
    let (output, summary) = replay(&mut set, &bag, UNREADABLE_S);
    assert_replay_refused(
        &set,
        &output,
        summary.as_ref(),
        &["garbage.bag", "is corrupted at byte 0", "#ROSBAG V2.0"],
    );
}

#[test]
fn replaying_a_bag_with_a_corrupted_record_header_exits_with_an_error_at_its_offset() {
    let mut set = TestSet::new("rpbadbag");
    let mut bytes = small_bag(30);
    // The bag header record's length, right after the magic line: now huge.
    bytes[BAG_MAGIC.len() + 3] = 0x7f;
    let bag = write(&set, "corrupt.bag", bytes);
    let (output, summary) = replay(&mut set, &bag, UNREADABLE_S);
    assert_replay_refused(
        &set,
        &output,
        summary.as_ref(),
        &["corrupt.bag", "is truncated", "byte 13"],
    );
}

#[test]
fn replaying_a_bag_cut_inside_a_message_plays_the_messages_before_the_cut() {
    let mut set = TestSet::new("rpcutbag");
    let mut bytes = small_bag(30);
    // Cut in the middle of the last scan message.
    bytes.truncate(bytes.len() - 100);
    let bag = write(&set, "cut.bag", bytes);
    let (output, summary) = replay(&mut set, &bag, 30);
    assert_played(&output, summary.as_ref(), 25);
}

#[test]
fn replaying_a_bag_with_a_flipped_byte_in_a_scan_message_plays_the_scans_before_it() {
    let mut set = TestSet::new("rpflipbag");
    let mut bytes = small_bag(30);
    // The ranges array's length of the last scan: its declared size no longer fits.
    let last_count = bytes.len() - SCAN_TAIL_BYTES - 4 * SMALL_BAG_BEAMS - 4;
    bytes[last_count + 3] = 0x40;
    let bag = write(&set, "flipped.bag", bytes);
    let (output, summary) = replay(&mut set, &bag, 30);
    assert_played(&output, summary.as_ref(), 25);
}

// --- A small ROS 1 bag ---------------------------------------------------------

/// MD5 of the `sensor_msgs/LaserScan` definition.
const LASER_SCAN_MD5: &str = "90c7ef2dc6895d81024acba2ac42f369";
/// Beams of the scans [`small_bag`] writes.
const SMALL_BAG_BEAMS: usize = 181;
/// Bytes after a scan's ranges: the intensities' count (0).
const SCAN_TAIL_BYTES: usize = 4;

/// A serialised `sensor_msgs/LaserScan`: [`SMALL_BAG_BEAMS`] beams over
/// 180 degrees, 2 m away but a 0.5 m object at 60 to 70 degrees.
fn laser_scan_message(stamp_ns: u64) -> Vec<u8> {
    let mut out = 0u32.to_le_bytes().to_vec(); // header.seq
    out.extend(bag_time(stamp_ns));
    out.extend(5u32.to_le_bytes());
    out.extend(b"laser");
    let increment = std::f32::consts::PI / (SMALL_BAG_BEAMS - 1) as f32;
    let geometry = [
        -std::f32::consts::FRAC_PI_2,
        std::f32::consts::FRAC_PI_2,
        increment,
        0.0,
        0.1,
        0.05,
        10.0,
    ];
    for value in geometry {
        out.extend(value.to_le_bytes());
    }
    out.extend((SMALL_BAG_BEAMS as u32).to_le_bytes());
    for i in 0..SMALL_BAG_BEAMS {
        let range: f32 = if (150..160).contains(&i) { 0.5 } else { 2.0 };
        out.extend(range.to_le_bytes());
    }
    out.extend(0u32.to_le_bytes()); // no intensities: SCAN_TAIL_BYTES
    out
}

/// A bag of `scans` scans on `/scan` at 10 Hz in one uncompressed chunk,
/// without an index section (the reader needs none).
fn small_bag(scans: u64) -> Vec<u8> {
    let mut bag = BagWriter::new();
    bag.connection(0, "/scan", "sensor_msgs/LaserScan", LASER_SCAN_MD5);
    for k in 0..scans {
        let time_ns = 1_000_000_000 + k * 100_000_000;
        bag.message(0, time_ns, &laser_scan_message(time_ns));
    }
    bag.bytes()
}

#[test]
fn the_small_bag_replays_all_its_scans() {
    // The reference the damaged copies above are measured against.
    let mut set = TestSet::new("rpsmallbag");
    let bag = write(&set, "small.bag", small_bag(30));
    let (output, summary) = replay(&mut set, &bag, 30);
    assert_played(&output, summary.as_ref(), 28);
}

#[test]
fn the_small_bag_is_a_recording_of_30_scans() {
    let recording = services::replay::Recording::from_bag_bytes(
        Path::new("small.bag"),
        &small_bag(30),
        &services::replay::ReplayOptions::default(),
    )
    .unwrap();
    assert_eq!(recording.summary().scans, 30);
    assert!(recording.summary().complete);
}
