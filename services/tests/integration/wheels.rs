//! The wheel backends against emulated boards on real ptys: the real
//! protocol bytes both ways, faults injected on the line. What every
//! backend must do is written once, over the board it talks to; each
//! backend's own handshake and stop come after.

use std::time::Duration;

use services::backends::odrive::OdriveBackend;
use services::stages::actuator::WheelBackend;
use wheel_backends::emulator::{EmulatedOdrive, EmulatedRoboClaw};
use wheel_backends::odrive::errors::WATCHDOG_TIMER_EXPIRED;
use wheel_backends::odrive::{AXIS_STATE_CLOSED_LOOP_CONTROL, AXIS_STATE_IDLE};
use wheel_backends::serial::monotonic_ns;

use crate::support::wheels::{
    Board, Emulated, LIMIT, connected, drive_until, last_measurement, near,
};

/// A link at `name` in a new temporary folder.
fn link(name: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let link = dir.path().join(name);
    (dir, link)
}

/// The first cycle finds no board yet; then the wheels turn at the speeds
/// asked and the odometry measures them. Gives the folder, the board and
/// the backend for the backend's own checks.
fn the_wheels_are_driven_and_measured<E: Emulated>(
    name: &str,
) -> (tempfile::TempDir, Board<E>, E::Backend) {
    let (dir, link) = link(name);
    let board = Board::<E>::start(&link);
    let mut backend = E::backend(&link);
    assert!(
        backend.fault().is_some(),
        "not connected before the first cycle"
    );
    let mut measured = None;
    let reached = drive_until(&mut backend, (0.5, -0.25), LIMIT, |backend| {
        if let Some(m) = last_measurement(backend) {
            measured = Some(m);
        }
        E::at_speeds(&board.seen(), (0.5, -0.25))
            && measured.is_some_and(|(l, r)| (l - 0.5).abs() < 0.05 && (r + 0.25).abs() < 0.05)
    });
    assert!(reached, "board {:?}, measured {measured:?}", board.seen());
    assert_eq!(backend.fault(), None);
    (dir, board, backend)
}

/// Waits until `backend`'s line counts say `done`.
fn counted<E: Emulated>(
    backend: &mut E::Backend,
    speeds: (f64, f64),
    done: impl Fn(crate::support::wheels::LineCounts) -> bool,
) -> bool {
    drive_until(backend, speeds, LIMIT, |backend| {
        E::line_counts(backend).is_some_and(&done)
    })
}

/// Ten more replies come on the same link.
fn the_link_stays_up<E: Emulated>(backend: &mut E::Backend, speeds: (f64, f64)) {
    let replies = E::line_counts(backend).expect("connected").replies;
    assert!(counted::<E>(backend, speeds, |c| c.replies >= replies + 10));
    assert_eq!(E::links_lost(backend), 0);
}

fn a_corrupted_reply_is_counted_and_the_link_stays_up<E: Emulated>(name: &str) {
    let (_dir, link) = link(name);
    let (board, mut backend) = connected::<E>(&link, (0.1, 0.1));
    board.corrupt(1);
    let seen = counted::<E>(&mut backend, (0.1, 0.1), |c| c.bad_check == 1);
    assert!(seen, "{:?}", E::line_counts(&backend));
    the_link_stays_up::<E>(&mut backend, (0.1, 0.1));
    assert_eq!(backend.fault(), None);
}

fn garbage_on_the_line_is_dropped_without_losing_the_link<E: Emulated>(name: &str, garbage: &[u8]) {
    let (_dir, link) = link(name);
    let (board, mut backend) = connected::<E>(&link, (0.2, 0.2));
    board.send_garbage(garbage);
    let seen = counted::<E>(&mut backend, (0.2, 0.2), |c| c.bad_check + c.dropped >= 1);
    assert!(seen, "{:?}", E::line_counts(&backend));
    the_link_stays_up::<E>(&mut backend, (0.2, 0.2));
    assert!(
        E::at_speeds(&board.seen(), (0.2, 0.2)),
        "{:?}",
        board.seen()
    );
}

/// A board cut off until `stopped` says it stopped its motors (and the
/// backend named the fault), then joined again: the backend reconnects.
fn a_board_that_stops_answering_is_reconnected<E: Emulated>(
    name: &str,
    stopped: impl Fn(&E::Seen, &E::Backend) -> bool,
) {
    let (_dir, link) = link(name);
    let (board, mut backend) = connected::<E>(&link, (0.3, 0.3));
    assert!(drive_until(&mut backend, (0.3, 0.3), LIMIT, |_| {
        E::at_speeds(&board.seen(), (0.3, 0.3))
    }));
    board.cut(true);
    assert!(drive_until(&mut backend, (0.3, 0.3), LIMIT, |backend| {
        stopped(&board.seen(), backend) && backend.fault() == Some("reply timeout")
    }));
    assert_eq!(E::links_lost(&backend), 1);
    board.cut(false);
    let reconnected = drive_until(&mut backend, (0.3, 0.3), LIMIT, |backend| {
        backend.fault().is_none() && E::at_speeds(&board.seen(), (0.3, 0.3))
    });
    assert!(reconnected, "{:?} {:?}", backend.fault(), board.seen());
}

fn an_unplugged_board_is_a_hangup_and_a_board_plugged_in_again_is_reconnected<E: Emulated>(
    name: &str,
) {
    let (_dir, link) = link(name);
    let (board, mut backend) = connected::<E>(&link, (0.3, -0.3));
    assert!(drive_until(&mut backend, (0.3, -0.3), LIMIT, |_| {
        E::at_speeds(&board.seen(), (0.3, -0.3))
    }));
    board.unplug();
    assert!(drive_until(&mut backend, (0.3, -0.3), LIMIT, |backend| {
        backend.fault() == Some("device hung up")
    }));
    // While nothing is there, each attempt fails at once (no device) and
    // the fault stays.
    for _ in 0..20 {
        backend
            .apply(0.3, -0.3, monotonic_ns())
            .expect("the backend handles its faults");
    }
    assert!(backend.fault().is_some());
    let board = Board::<E>::start(&link);
    assert!(drive_until(&mut backend, (0.3, -0.3), LIMIT, |backend| {
        backend.fault().is_none() && E::at_speeds(&board.seen(), (0.3, -0.3))
    }));
    assert_eq!(E::links_lost(&backend), 1);
}

mod odrive {
    use super::*;

    #[test]
    fn the_handshake_arms_the_watchdog_and_closed_loop_and_the_wheels_are_driven_and_measured() {
        let (_dir, board, backend) = the_wheels_are_driven_and_measured::<EmulatedOdrive>("odrive");
        let seen = board.seen();
        assert_eq!(seen.watchdogs, [true, true]);
        assert!(near(seen.watchdog_timeouts_s, [0.2, 0.2]), "{seen:?}");
        assert_eq!(seen.states, [AXIS_STATE_CLOSED_LOOP_CONTROL; 2]);
        let firmware = backend.firmware().expect("read at connect");
        assert_eq!((firmware.major, firmware.minor), (0, 5));
    }

    #[test]
    fn the_axes_are_set_idle_with_their_watchdogs_off_when_the_backend_stops() {
        let (_dir, link) = link("odrive");
        let (board, backend) = connected::<EmulatedOdrive>(&link, (0.2, 0.2));
        drop(backend);
        let deadline = std::time::Instant::now() + LIMIT;
        while board.seen().states != [AXIS_STATE_IDLE; 2] {
            assert!(std::time::Instant::now() < deadline, "{:?}", board.seen());
            std::thread::sleep(Duration::from_millis(5));
        }
        let seen = board.seen();
        assert_eq!(seen.watchdogs, [false, false]);
        assert_eq!(seen.errors, [0, 0], "a clean stop is not a watchdog expiry");
        assert!(near(seen.motors_turns_s, [0.0, 0.0]));
    }

    #[test]
    fn a_corrupted_reply_is_a_checksum_error_and_the_link_stays_up() {
        a_corrupted_reply_is_counted_and_the_link_stays_up::<EmulatedOdrive>("odrive");
    }

    #[test]
    fn garbage_lines_are_dropped_without_losing_the_link() {
        garbage_on_the_line_is_dropped_without_losing_the_link::<EmulatedOdrive>(
            "odrive",
            b"1.0 2.0\r\nunknown command\r\n\x00\xff*12\r\n",
        );
    }

    #[test]
    fn the_boards_watchdog_stops_the_motors_when_the_host_stops_feeding_it_and_a_reconnect_clears_it()
     {
        let (_dir, link) = link("odrive");
        let (board, mut backend) = connected::<EmulatedOdrive>(&link, (0.3, 0.3));
        assert!(drive_until(&mut backend, (0.3, 0.3), LIMIT, |_| near(
            board.seen().motors_turns_s,
            [0.6, 0.6]
        )));
        // The host hangs: no cycle for longer than the 200 ms watchdog.
        std::thread::sleep(Duration::from_millis(400));
        let seen = board.seen();
        assert!(near(seen.motors_turns_s, [0.0, 0.0]), "{seen:?}");
        assert_eq!(seen.errors, [WATCHDOG_TIMER_EXPIRED; 2]);
        assert_eq!(seen.states, [AXIS_STATE_IDLE; 2]);
        // The next cycle reads the expiry, names it, and the reconnect clears
        // it and arms the axes again.
        assert!(drive_until(&mut backend, (0.3, 0.3), LIMIT, |backend| {
            backend.fault() == Some("WATCHDOG_TIMER_EXPIRED")
        }));
        assert!(drive_until(&mut backend, (0.3, 0.3), LIMIT, |backend| {
            backend.fault().is_none() && near(board.seen().motors_turns_s, [0.6, 0.6])
        }));
        assert_eq!(board.seen().errors, [0, 0]);
        assert_eq!(backend.links_lost(), 1);
    }

    #[test]
    fn a_board_that_stops_answering_is_stopped_by_its_watchdog_and_reconnected() {
        a_board_that_stops_answering_is_reconnected::<EmulatedOdrive>("odrive", |seen, _| {
            near(seen.motors_turns_s, [0.0, 0.0]) && seen.errors == [WATCHDOG_TIMER_EXPIRED; 2]
        });
    }

    #[test]
    fn an_unplugged_board_is_a_hangup_and_a_board_plugged_in_again_is_reconnected() {
        super::an_unplugged_board_is_a_hangup_and_a_board_plugged_in_again_is_reconnected::<
            EmulatedOdrive,
        >("odrive");
    }

    #[test]
    fn another_firmware_series_is_a_named_connect_failure() {
        // A RoboClaw on the port: nothing answers in ODrive's words.
        let (_dir, link) = link("roboclaw");
        let _other = EmulatedRoboClaw::create(&link, 0x80).unwrap();
        let mut backend: OdriveBackend = EmulatedOdrive::backend(&link);
        for _ in 0..3 {
            backend.apply(0.1, 0.1, monotonic_ns()).unwrap();
        }
        assert_eq!(backend.fault(), Some("not connected yet"));
        assert_eq!(backend.links_lost(), 0);
    }
}

mod roboclaw {
    use super::*;

    #[test]
    fn the_handshake_sets_the_board_timeout_and_the_wheels_are_driven_and_measured() {
        let (_dir, board, _backend) =
            the_wheels_are_driven_and_measured::<EmulatedRoboClaw>("roboclaw");
        // 200 ms in the board's 100 ms units.
        assert_eq!(board.seen().timeout_tenths, 2);
    }

    #[test]
    fn a_corrupted_reply_is_counted_and_the_link_stays_up() {
        super::a_corrupted_reply_is_counted_and_the_link_stays_up::<EmulatedRoboClaw>("roboclaw");
    }

    #[test]
    fn garbage_on_the_line_is_resynchronised_without_losing_the_link() {
        garbage_on_the_line_is_dropped_without_losing_the_link::<EmulatedRoboClaw>(
            "roboclaw",
            &[0x80, 0x42, 0x00, 0x37, 0xAA, 0x55],
        );
    }

    #[test]
    fn a_board_that_stops_answering_stops_its_motors_by_its_timeout_and_is_reconnected() {
        // The board's own serial timeout stops the motors; the backend
        // names the fault.
        a_board_that_stops_answering_is_reconnected::<EmulatedRoboClaw>("roboclaw", |seen, _| {
            seen.motors_counts_s == [0, 0] && seen.timed_out
        });
    }

    #[test]
    fn an_unplugged_board_is_a_hangup_and_a_board_plugged_in_again_is_reconnected() {
        super::an_unplugged_board_is_a_hangup_and_a_board_plugged_in_again_is_reconnected::<
            EmulatedRoboClaw,
        >("roboclaw");
    }
}
