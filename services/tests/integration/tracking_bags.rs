//! Offline tracking on the real recordings (issue 13): the annotated people
//! of `general_tracking_moving_1` scored with CLEAR MOT under the authors'
//! protocol, and the stationary demo bag, which has no odometry.

use controller::perception::{Estimator, TrackingConfig};
use ipc_types::MotionState;
use services::config::{OdometrySource, ServiceConfig};
use services::offline::clear_mot::{ClearMot, Person, Protocol, Scores, people_per_scan};
use services::offline::{OfflineOptions, track_recording};
use services::replay::Recording;

use crate::support::data_file;

fn options(odometry: OdometrySource) -> OfflineOptions {
    let config = ServiceConfig::default();
    OfflineOptions {
        tracking: people_settings(),
        robot: config.robot,
        odometry,
        odometry_gap_ns: (config.timing.odometry_timeout_ms * 1e6) as u64,
    }
}

/// The people settings of BENCHMARKS.md (issue 13).
fn people_settings() -> TrackingConfig {
    TrackingConfig {
        static_map: true,
        leg_radius_max_m: 0.15,
        estimator: Estimator::Kf,
        gate_m: 0.7,
        kf_measurement_std_m: 0.08,
        free_start_m: 0.25,
        reacquire_scans: 5,
        ..TrackingConfig::default()
    }
}

/// CLEAR MOT of the walkers (moving and stopped tracks) of `name` under
/// `options`, against its annotated people (only `person` if given).
fn score_walkers(name: &str, options: &OfflineOptions, person: Option<u32>) -> Option<Scores> {
    let path = data_file(name)?;
    let recording = Recording::open(&path).expect("the recording opens");
    let mut people = recording.people().to_vec();
    if let Some(id) = person {
        people.retain(|p| p.id == id);
    }
    let mut times_ns = Vec::new();
    let mut tracks = Vec::new();
    let summary = track_recording(recording, options, |scan| {
        times_ns.push(scan.record_time_ns);
        tracks.push(
            scan.tracks()
                .iter()
                .filter(|t| t.track_state() != MotionState::Static)
                .filter_map(|t| {
                    let p = scan.to_sensor(t.x_m, t.y_m)?;
                    Some(Person {
                        id: t.id,
                        x_m: p.x,
                        y_m: p.y,
                    })
                })
                .collect::<Vec<_>>(),
        );
    })
    .expect("the recording tracks");
    assert_eq!(summary.fault_scans, 0);
    let mut mot = ClearMot::new(Protocol::authors(Protocol::authors_window_deg(name)));
    for (truth, tracks) in people_per_scan(&people, &times_ns).iter().zip(&tracks) {
        mot.frame(truth, tracks);
    }
    Some(mot.scores())
}

#[test]
fn the_walkers_of_the_annotated_recording_are_tracked() {
    let options = options(OdometrySource::Recorded);
    let Some(scores) = score_walkers("general_tracking_moving_1.bag.zip", &options, None) else {
        return;
    };
    // The authors' frames: 133 annotated people in the -80..12 degree window.
    assert_eq!(scores.objects, 133);
    // The tracker before issue 13: MOTA -100.8 %, precision 11.9 % (155
    // false positives for 21 matches) scoring its moving tracks; these
    // settings: MOTA 9.0 %, precision 60.7 %, 34 matches, MOTP 0.144 m.
    assert!(scores.mota() > 0.0, "{scores:?}");
    assert!(scores.precision() > 0.5, "{scores:?}");
    assert!(scores.matches >= 30, "{scores:?}");
    assert!(scores.motp_m() < 0.16, "{scores:?}");
}

#[test]
fn the_followed_person_is_matched_in_most_scans() {
    // The default tracker taking up lost walkers (no static map: this
    // recording has no odometry while the robot drives, so the map would
    // hold the person as structure).
    let config = ServiceConfig::default();
    let options = OfflineOptions {
        tracking: TrackingConfig {
            reacquire_scans: 5,
            ..TrackingConfig::default()
        },
        robot: config.robot,
        odometry: OdometrySource::None,
        odometry_gap_ns: (config.timing.odometry_timeout_ms * 1e6) as u64,
    };
    let Some(scores) = score_walkers("person_following_outdoor_1.bag.zip", &options, Some(2))
    else {
        return;
    };
    assert_eq!(scores.objects, 6179);
    // 81.3 % before a lost walker was taken up again, 88.8 % with it.
    assert!(scores.recall() > 0.85, "{scores:?}");
    assert!(scores.motp_m() < 0.17, "{scores:?}");
}

#[test]
fn the_stationary_demo_bag_gives_moving_tracks_as_a_sensor_at_rest() {
    let Some(path) = data_file("demo_stationary_simple_environment.bag") else {
        return;
    };
    let recording = Recording::open(&path).expect("the recording opens");
    assert_eq!(recording.summary().odometry_samples, 0);
    let mut scans_with_a_mover = 0;
    let summary = track_recording(recording, &options(OdometrySource::None), |scan| {
        scans_with_a_mover += usize::from(scan.tracks().iter().any(|t| t.is_moving()));
    })
    .expect("the recording tracks");
    assert_eq!(summary.scans, 1265);
    assert_eq!(summary.fault_scans, 0);
    // People walk across the view throughout.
    assert!(
        scans_with_a_mover > summary.scans / 2,
        "{scans_with_a_mover}"
    );
}

#[test]
fn without_odometry_a_recording_with_none_is_all_faults() {
    // The same bag read as if odometry were expected: every scan is a
    // fault, as the issue saw it; the sensor-at-rest mode is what fixes it.
    let Some(path) = data_file("demo_stationary_simple_environment.bag") else {
        return;
    };
    let recording = Recording::open(&path).expect("the recording opens");
    let summary = track_recording(recording, &options(OdometrySource::Recorded), |_| {})
        .expect("the recording tracks");
    assert_eq!(summary.fault_scans, summary.scans);
}
